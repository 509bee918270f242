"""Entry point of the ``crane-ocp`` command."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from crane_ocp.errors import CraneOCPError, SolverFailedError

# Subcommand modules of crane_ocp.cli, in the order ``crane-ocp --help`` lists them.
_COMMAND_MODULES: tuple[str, ...] = ("table1", "accel", "simulate3d", "crane3d", "report",
                                     "transfer", "sweep")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="crane-ocp",
        description="Time-optimal sway-free crane motion: closed forms and numerical optima.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        importlib.import_module(f"crane_ocp.cli.{name}").register(subparsers)
    return parser


def outcome(command: str, success: bool, status: str, certified: bool | None = None) -> int:
    """Exit code of a solving command, with the message on standard error: 1 when the solver
    failed or the refined solution's certificate did not pass, else 0."""
    if not success:
        print(f"crane-ocp {command}: solver failed: {status}", file=sys.stderr)
        return 1
    if certified is False:
        print(f"crane-ocp {command}: check failed: the refined solution does not pass its "
              "certificate (minimum principle and terminal conditions): it may be a local "
              "optimum, or the grid too coarse to show the structure; try more "
              "--intervals", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``crane-ocp``; returns the process exit code.

    Exit codes: 0 success, 1 a solver failed or a check did not pass, 2 invalid input.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except SolverFailedError as error:
        print(f"crane-ocp {args.command}: {error}", file=sys.stderr)
        return 1
    except CraneOCPError as error:
        print(f"crane-ocp {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
