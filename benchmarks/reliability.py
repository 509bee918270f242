"""Reliability benchmark: random cases and bad inputs, cross-checked independently.

``python benchmarks/reliability.py [--quick] [--seed S] [--out FILE.md]``

- **acceleration**: random cases of Hong's problem, both modes, inside and outside the closed
  forms' validity (rope 0.5-40 m, target speed 0.3-5 m/s, a_max 0.1-3 m/s^2, log-uniform),
  solved and refined on built problems (N sized for the case). Reference: the closed form
  (20)-(24) where it is valid, else the independent solver of
  :mod:`crane_ocp.global_check` (LP bisection with HiGHS and switching-time Newton; no IPOPT,
  nothing of crane_ocp's engine).
- **transfer**: random rest-to-rest moves (distance 2-120 m, rope 3-40 m, speed 0.5-4 m/s,
  acceleration 0.2-2 m/s^2, uniform) through :func:`~crane_ocp.problems.transfer.solve_transfer`
  with the global check (as ``crane-ocp transfer`` runs them), against the independent solver.
- **bad inputs**: every class of the issue, through ``crane-ocp`` in this process, with the
  exit code each must give.

Writes a Markdown table (cases, success, certified, largest error against the reference, wall
time per case) to ``benchmarks/results/reliability.md`` (or ``--out``) and prints it. The test
suite runs a fixed-seed sample of it (``tests/test_reliability.py``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crane_ocp.cli.main import main
from crane_ocp.errors import InvalidParameterError
from crane_ocp.problem import FreeTime, Stage
from crane_ocp.problems.acceleration import (
    AccelerationSolver,
    AccelerationSpec,
    solve_acceleration,
)
from crane_ocp.problems.transfer import TransferSpec, solve_transfer

#: Largest accepted |T - closed form| (s) inside the closed forms' validity.
CLOSED_FORM_TOLERANCE = 1e-8
#: Largest accepted |T - independent optimum| (s).
INDEPENDENT_TOLERANCE = 1e-6


@dataclass
class Tally:
    """Counts of one family of cases."""

    name: str
    cases: int = 0
    success: int = 0
    certified: int = 0
    within: int = 0
    largest_error: float = 0.0
    wall: float = 0.0
    failures: list[str] = field(default_factory=list)

    def add(self, *, success: bool, certified: bool, error: float | None, tolerance: float,
            wall: float, label: str) -> None:
        self.cases += 1
        self.success += bool(success)
        self.certified += bool(certified)
        self.wall += wall
        if error is not None and math.isfinite(error):
            self.largest_error = max(self.largest_error, error)
        ok = success and certified and error is not None and error <= tolerance
        self.within += ok
        if not ok:
            self.failures.append(f"{label}: success {success}, certified {certified}, error "
                                 f"{error}")

    def row(self) -> str:
        per_case = self.wall / self.cases if self.cases else math.nan
        return (f"| {self.name} | {self.cases} | {self.success} | {self.certified} | "
                f"{self.within} | {self.largest_error:.2e} | {per_case:.2f} |")


# ------------------------------------------------------------------------------- cases
def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def acceleration_cases(rng: np.random.Generator, n: int) -> list[AccelerationSpec]:
    """``n`` random acceleration problems (both modes)."""
    return [AccelerationSpec(_log_uniform(rng, 0.5, 40.0), _log_uniform(rng, 0.3, 5.0),
                             _log_uniform(rng, 0.1, 3.0),
                             ("bang-bang", "bang-off-bang")[int(rng.integers(2))])
            for _ in range(n)]


def transfer_cases(rng: np.random.Generator, n: int) -> list[TransferSpec]:
    """``n`` random transfers in the issue's ranges."""
    return [TransferSpec(float(rng.uniform(2.0, 120.0)), float(rng.uniform(3.0, 40.0)),
                         float(rng.uniform(0.5, 4.0)), float(rng.uniform(0.2, 2.0)))
            for _ in range(n)]


# ---------------------------------------------------------------------------- runners
def run_acceleration(cases: Sequence[AccelerationSpec]) -> tuple[Tally, Tally]:
    """Inside and outside the closed forms' validity: solve, refine, compare."""
    inside, outside = Tally("acceleration, closed form valid"), Tally(
        "acceleration, outside validity")
    solvers: dict[tuple[str, int], AccelerationSolver] = {}
    for spec in cases:
        start = time.perf_counter()
        n = spec.sized_intervals()
        key = (spec.mode, n)
        if key not in solvers:
            solvers[key] = AccelerationSolver(mode=spec.mode, intervals=n)
        result = solvers[key].solve_spec(spec)
        label = (f"{spec.mode} l={spec.rope_length!r} v={spec.max_speed!r} "
                 f"a={spec.max_acceleration!r}")
        if result.analytic is not None:
            time_found = result.refined.final_time if result.refined else math.nan
            error = abs(time_found - result.analytic.final_time)
            inside.add(success=result.success, certified=bool(result.certified), error=error,
                       tolerance=CLOSED_FORM_TOLERANCE, wall=time.perf_counter() - start,
                       label=label)
            continue
        # outside validity: as the CLI solves it (global check, retries on finer grids)
        result = solve_acceleration(rope_length=spec.rope_length, max_speed=spec.max_speed,
                                    max_acceleration=spec.max_acceleration, mode=spec.mode,
                                    intervals=n, global_check=True)
        figures = result.global_check or {}
        error = abs(figures["difference_s"]) if figures.get("converged") else None
        outside.add(success=result.success, certified=bool(result.certified), error=error,
                    tolerance=INDEPENDENT_TOLERANCE, wall=time.perf_counter() - start,
                    label=label)
    return inside, outside


def run_transfers(cases: Sequence[TransferSpec], log: Path | None = None,
                  first: int = 0) -> Tally:
    """Solve each transfer as the CLI does, compare with the independent solver; one line
    per case appended to ``log`` as it finishes (numbered from ``first``)."""
    tally = Tally("transfer")
    for index, spec in enumerate(cases, start=first):
        start = time.perf_counter()
        result = solve_transfer(distance=spec.distance, rope_length=spec.rope_length,
                                max_speed=spec.max_speed,
                                max_acceleration=spec.max_acceleration,
                                intervals=spec.sized_intervals(), baselines=False,
                                nonlinear=False, global_check=True)
        figures = result.global_check or {}
        error = abs(figures["difference_s"]) if figures.get("converged") else None
        tally.add(success=result.success, certified=bool(result.certified), error=error,
                  tolerance=INDEPENDENT_TOLERANCE, wall=time.perf_counter() - start,
                  label=f"D={spec.distance!r} l={spec.rope_length!r} v={spec.max_speed!r} "
                        f"a={spec.max_acceleration!r}")
        if log is not None:
            with log.open("a") as out:
                out.write(f"{index} D={spec.distance!r} l={spec.rope_length!r} "
                          f"v={spec.max_speed!r} a={spec.max_acceleration!r} success "
                          f"{result.success} certified {result.certified} error {error} "
                          f"wall {time.perf_counter() - start:.1f}\n")
    return tally


def _exit_code(argv: Sequence[str]) -> int:
    """``crane-ocp argv`` in this process, output swallowed; argparse errors give 2."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        try:
            return main(list(argv))
        except SystemExit as stop:
            return int(stop.code or 0)


def _api_exit(call: Callable[[], Any]) -> int:
    try:
        call()
    except InvalidParameterError:
        return 2
    return 0


#: The bad-input classes: (what, how, expected exit code). Exit 1 means the command
#: refused to call a result it could not confirm successful or certified.
BAD_INPUTS: tuple[tuple[str, Callable[[], int], int], ...] = (
    ("micrometre transfer, no refine", lambda: _exit_code(
        ["transfer", "--rope-length", "20", "--distance", "1e-6", "--max-speed", "3",
         "--max-accel", "1", "--no-refine", "--json"]), 0),
    ("0.1 mm transfer", lambda: _exit_code(["transfer", "--distance", "1e-4", "--json"]), 0),
    ("a_max 1e4 bang-off-bang", lambda: _exit_code(
        ["accel", "--max-accel", "1e4", "--mode", "bang-off-bang", "--json"]), 0),
    ("target speed 1e-6 m/s", lambda: _exit_code(["accel", "--max-speed", "1e-6", "--json"]),
     0),
    ("acceleration longer than the automatic grid", lambda: _exit_code(
        ["accel", "--rope-length", "0.05", "--max-speed", "100", "--max-accel", "1e-3"]), 2),
    ("rope 0.3 m transfer", lambda: _exit_code(["transfer", "--rope-length", "0.3",
                                                 "--json"]), 0),
    ("rope 1e300 m", lambda: _exit_code(["accel", "--rope-length", "1e300"]), 2),
    ("simulate3d 1e9 s", lambda: _exit_code(["simulate3d", "--duration", "1e9"]), 2),
    ("--hoist-speed without --hoist-to", lambda: _exit_code(
        ["transfer", "--hoist-speed", "2"]), 2),
    ("--plot into /proc", lambda: _exit_code(["accel", "--plot", "/proc/x.png"]), 2),
    ("explicit N too small", lambda: _exit_code(
        ["transfer", "--distance", "120", "--rope-length", "3", "--intervals", "20"]), 2),
    ("intervals=100.0 (API)", lambda: _api_exit(
        lambda: Stage(FreeTime(1.0), intervals=100.0)), 0),
    ("intervals=100.5 (API)", lambda: _api_exit(
        lambda: Stage(FreeTime(1.0), intervals=100.5)), 2),
)


def run_bad_inputs() -> list[tuple[str, int, int]]:
    """``(class, exit code, expected)`` for every bad-input class."""
    return [(name, run(), expected) for name, run, expected in BAD_INPUTS]


def table(tallies: Sequence[Tally], bad: Sequence[tuple[str, int, int]],
          command: str) -> str:
    """The Markdown report."""
    lines = [f"Reliability benchmark: `{command}`", "",
             "| family | cases | success | certified | certified and within tolerance | "
             "largest error (s) | wall time per case (s) |",
             "|---|---|---|---|---|---|---|"]
    lines += [t.row() for t in tallies]
    lines += ["", f"Tolerances: closed form {CLOSED_FORM_TOLERANCE:g} s, independent solver "
              f"{INDEPENDENT_TOLERANCE:g} s.", "",
              "| bad input | exit code | expected |", "|---|---|---|"]
    lines += [f"| {name} | {code} | {expected} |" for name, code, expected in bad]
    failures = [f for t in tallies for f in t.failures[:20]]
    if failures:
        lines += ["", "Cases not certified within tolerance:", ""]
        lines += [f"- {f}" for f in failures]
    return "\n".join(lines) + "\n"


def run(accel: int, transfers: int, seed: int, bad: bool = True,
        log: Path | None = None, cases: slice = slice(None)) -> tuple[list[Tally], list[Any]]:
    rng = np.random.default_rng(seed)
    a_cases = acceleration_cases(rng, accel)
    t_cases = transfer_cases(rng, transfers)
    inside, outside = run_acceleration(a_cases)
    tallies = [inside, outside, run_transfers(t_cases[cases], log,
                                              cases.indices(len(t_cases))[0])]
    return tallies, run_bad_inputs() if bad else []


def main_benchmark(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 accelerations, 20 transfers")
    parser.add_argument("--seed", type=int, default=9)
    parser.add_argument("--accel", type=int, help="acceleration cases (default 1000)")
    parser.add_argument("--transfers", type=int, help="transfer cases (default 200)")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"
                                             / "reliability.md"))
    parser.add_argument("--no-bad-inputs", action="store_true",
                        help="skip the bad-input classes")
    parser.add_argument("--log", help="append one line per transfer to this file as it "
                        "finishes (progress of a long run)")
    parser.add_argument("--transfer-cases", default=":", metavar="A:B",
                        help="run only the transfers A to B-1 of the drawn ones (e.g. 0:100 "
                        "and 100:200 in two processes; the log numbers them as drawn)")
    args = parser.parse_args(argv)
    try:
        a, b = (int(x) if x else None for x in args.transfer_cases.split(":"))
    except ValueError:
        parser.error("--transfer-cases must be A:B")
    accel = args.accel if args.accel is not None else (100 if args.quick else 1000)
    transfers = args.transfers if args.transfers is not None else (20 if args.quick else 200)
    command = ("python benchmarks/reliability.py"
               + (" --quick" if args.quick else "") + f" --seed {args.seed}"
               + (f" --accel {args.accel}" if args.accel is not None else "")
               + (f" --transfers {args.transfers}" if args.transfers is not None else "")
               + (" --no-bad-inputs" if args.no_bad_inputs else "")
               + (f" --transfer-cases {args.transfer_cases}"
                  if args.transfer_cases != ":" else ""))
    tallies, bad = run(accel, transfers, args.seed, bad=not args.no_bad_inputs,
                       log=Path(args.log) if args.log else None, cases=slice(a, b))
    text = table(tallies, bad, command)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return 0 if all(code == expected for _, code, expected in bad) else 1


if __name__ == "__main__":
    raise SystemExit(main_benchmark())
