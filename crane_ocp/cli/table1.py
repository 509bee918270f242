"""``crane-ocp table1``: the paper's Table 1 recomputed, with the residual sway of each row."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from crane_ocp.cli.main import figure_path
from crane_ocp.export import to_json

__all__ = ["register", "run"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``table1`` subcommand to ``crane-ocp``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand collection of the ``crane-ocp`` parser.
    """
    parser = subparsers.add_parser(
        "table1",
        help="recompute Table 1 of Hong, Sohn & Lee (1997) and measure residual sway",
        description=(
            "Acceleration times of the trapezoidal, stepped #1/#2, bang-bang, bang-off-bang "
            "(l = 20 m and 7 m) and double-stage (hoisting 20 m -> 7 m) patterns for "
            "vmax = 3 m/s, a_max = 1 m/s^2: the paper's value, the computed value and the "
            "residual sway (deg) on the linear and the nonlinear pendulum."))
    parser.add_argument("--json", action="store_true",
                        help='print {"rows": [...]} as JSON instead of a table')
    parser.add_argument("--plot", metavar="FILE.png", type=figure_path, default=None,
                        help="also draw speed and sway angle versus time of every pattern into "
                        "FILE")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Handler of ``crane-ocp table1``; returns the exit code (0).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of ``crane-ocp table1``.
    """
    from crane_ocp.table1 import format_table1, table1_json, table1_rows

    rows = table1_rows()
    if args.json:
        print(to_json(table1_json(rows)))
    else:
        print(format_table1(rows))
    if args.plot:
        from crane_ocp.plots.patterns import velocity_patterns_figure

        velocity_patterns_figure(path=args.plot)
        # stderr keeps --json output on stdout parseable.
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
