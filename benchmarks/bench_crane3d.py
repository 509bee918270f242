"""Benchmark section: time-optimal 3D transfer of Ban et al.'s crane (16).

The move (0, 0, 20) -> (20, 10, 12) (x m, y m, l m) at rest, +-10 V, RK4 with 2 steps per
interval, N = 50, 100, 200 intervals over the two stages, for every variant:

* build: transcription and IPOPT set-up of the minimum-time NLP (once per variant and N);
* solve: median wall time of repeated minimum-time solves on the built NLP (cold start);
* iterations, final time, and the final-time error against the closed-form minimum time of
  the hoist, which decides this move (bang-bang -10 V / +10 V of a first-order drive:
  ``T = |dl| / c + 2 tau ln(2 - exp(-t1 / tau))`` with ``c = r K U``, ``t1 = T - tau ln(...)``);
* the lexicographic second solve (minimum effort at the minimum time) and the complete
  comparison of the three variants with checks (one figure each, at N = 100).

Target of issue 5: a 3D transfer at N = 100 solves in under one second.

The 3D table (issue 13, item 4; printed, and returned as ``table_3d``): the standard move
(0, 0, 15) -> (30, 5, 15) at N = 100, the minimum-time phase of
:meth:`~crane_ocp.problems.crane3d.Crane3DSolver.compare` with a fresh solver per repeat, per
variant: build time (its NLP, once), solve time (every solve run for it: the unconstrained
variant's first solve and its re-solve from a faster variant; the consistent variant's
multi-start under ``"previous"``), iterations (summed over those solves) and the reported final
time; medians of the repeats, for the strategies ``"warm"`` and ``"previous"`` and their ratio.
Targets: build + solve <= 0.3 s per variant, the consistent variant in <= 60 iterations.

The rows are independent cold-start solves: the grid problem has local optima (IPOPT may or
may not put a node on the hoist's switch), visible as a larger ``hoist_bound_error_s``;
:meth:`~crane_ocp.problems.crane3d.Crane3DSolver.compare` (the summary's comparison) re-solves
the unconstrained problem from a faster constrained variant.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.figure
from timing import median_time

from crane_ocp.models import overhead_crane
from crane_ocp.problems.crane3d import VARIANTS, Crane3DSolver, crane3d_spec
from crane_ocp.problems.crane3d.solver import STRATEGIES

START = (0.0, 0.0, 20.0)
TARGET = (20.0, 10.0, 12.0)
VOLTAGE = 10.0


@dataclass
class Row:
    variant: str
    intervals: int
    build_s: float
    solve_s: float
    build_plus_solve_s: float
    iterations: int
    final_time_s: float
    hoist_bound_error_s: float
    effort_solve_s: float
    effort_iterations: int
    success: bool


def hoist_minimum_time(rope_change: float, speed: float, time_constant: float) -> float:
    """Rest-to-rest minimum time (s) of a drive ``l'' = (c u - l')/tau``, ``|u| <= 1``.

    Bang-bang: full voltage for ``t1``, reversed for ``t2 = tau ln(2 - exp(-t1/tau))``; the
    distance is ``c (t1 - t2)``. Solved for ``t1`` by fixed-point iteration.
    """
    t1 = abs(rope_change) / speed
    for _ in range(100):
        t2 = time_constant * math.log(2.0 - math.exp(-t1 / time_constant))
        t1 = abs(rope_change) / speed + t2
    return t1 + t2


def _reference_time() -> float:
    model = overhead_crane()
    p = model.parameter_values()
    speed = p[model.parameter_index("hoist_radius")] * p[model.parameter_index("hoist_gain")]
    tau = p[model.parameter_index("hoist_time_constant")]
    return hoist_minimum_time(TARGET[2] - START[2], speed * VOLTAGE, tau)


STANDARD_START = (0.0, 0.0, 15.0)
STANDARD_TARGET = (30.0, 5.0, 15.0)


@dataclass
class Row3D:
    strategy: str
    variant: str
    build_s: float
    solve_s: float
    total_s: float
    solves: int
    iterations: int
    final_time_s: float
    success: bool


def table_3d(repeats: int, progress: Callable[[str], None]) -> list[Row3D]:
    """The 3D table: medians over ``repeats`` fresh solvers per strategy (module docstring)."""
    spec = crane3d_spec(start=STANDARD_START, target=STANDARD_TARGET)
    rows = []
    for strategy in STRATEGIES:
        samples: dict[str, list[tuple[float, float, int, int, float, bool]]] = {
            v: [] for v in VARIANTS}
        for k in range(repeats):
            progress(f"crane3d 3D table {strategy} {k + 1}/{repeats}")
            solver = Crane3DSolver(intervals=100, strategy=strategy)
            firsts, _, solves = solver.minimum_times(spec, VARIANTS)
            for v in VARIANTS:
                build = solves[v][0].build_time  # one NLP per variant, built by its first solve
                solve = sum(s.solve_time for s in solves[v])
                samples[v].append((build, solve, len(solves[v]),
                                   sum(s.iterations for s in solves[v]),
                                   firsts[v].final_time, firsts[v].success))
        for v in VARIANTS:
            values = samples[v]
            build = statistics.median(x[0] for x in values)
            solve = statistics.median(x[1] for x in values)
            rows.append(Row3D(strategy, v, build, solve,
                              statistics.median(x[0] + x[1] for x in values),
                              values[-1][2], int(statistics.median(x[3] for x in values)),
                              statistics.median(x[4] for x in values),
                              all(x[5] for x in values)))
    return rows


def print_table_3d(rows: list[Row3D]) -> None:
    """Print the 3D table and the ratios ``previous / warm`` of total time and iterations."""
    print("3D table: (0, 0, 15) -> (30, 5, 15), N = 100, minimum-time phase of compare "
          "(medians)")
    print(f"{'strategy':9} {'variant':20} {'build s':>8} {'solve s':>8} {'total s':>8} "
          f"{'solves':>6} {'iter':>5} {'final time s':>14} ok")
    for r in rows:
        print(f"{r.strategy:9} {r.variant:20} {r.build_s:8.3f} {r.solve_s:8.3f} "
              f"{r.total_s:8.3f} {r.solves:6d} {r.iterations:5d} {r.final_time_s:14.9f} "
              f"{r.success}")
    by = {(r.strategy, r.variant): r for r in rows}
    for v in VARIANTS:
        warm, old = by.get(("warm", v)), by.get(("previous", v))
        if warm and old:
            print(f"ratio previous/warm {v:20} total {old.total_s / warm.total_s:5.2f}  "
                  f"iterations {old.iterations / max(warm.iterations, 1):5.2f}  "
                  f"final time {warm.final_time_s - old.final_time_s:+.6f} s")


def headline(result: dict[str, Any]) -> str:
    """The 3D table (as :func:`print_table_3d` prints it), for the benchmark's headline."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        print_table_3d([Row3D(**row) for row in result["table_3d"]])
    return buffer.getvalue().rstrip()


def rows_for(intervals: int, repeats: int, progress: Callable[[str], None]) -> list[Row]:
    spec = crane3d_spec(start=START, target=TARGET, voltage_limits=VOLTAGE)
    reference = _reference_time()
    solver = Crane3DSolver(intervals=intervals)
    rows = []
    for variant in VARIANTS:
        progress(f"crane3d N={intervals} {variant}")
        build = solver.minimum_time(spec, variant).build_time  # builds, then solves once
        solve, first = median_time(lambda v=variant: solver.minimum_time(spec, v), repeats)
        solver.minimum_effort(spec, variant, first)  # builds the effort NLP
        effort_s, effort = median_time(lambda v=variant, f=first: solver.minimum_effort(spec, v, f),
                                       repeats)
        rows.append(Row(variant, intervals, build, solve, build + solve, first.iterations,
                        first.final_time, abs(first.final_time - reference),
                        effort_s, effort.iterations, first.success and effort.success))
    return rows


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    """Run the section; returns rows and summary figures."""
    repeats = 2 if quick else 7
    table = table_3d(repeats if quick else 5, progress)
    print_table_3d(table)
    rows: list[Row] = []
    for n in (50, 100, 200):
        rows += rows_for(n, repeats, progress)
    progress("crane3d: complete comparison at N = 100")
    solver = Crane3DSolver(intervals=100)
    start = time.perf_counter()
    comparison = solver.compare(start=START, target=TARGET)
    compare_s = time.perf_counter() - start
    reference = {r.variant: r for r in rows if r.intervals == 100}["unconstrained"]
    summary = {
        "hoist_closed_form_time_s": _reference_time(),
        "unconstrained_N100_solve_s": reference.solve_s,
        "unconstrained_N100_build_plus_solve_s": reference.build_plus_solve_s,
        "target_N100_solve_under_1s": reference.solve_s < 1.0,
        "target_N100_build_plus_solve_under_1s": reference.build_plus_solve_s < 1.0,
        "comparison_N100_wall_s": compare_s,
        "comparison_time_costs_s": comparison.time_costs(),
        "comparison_lyapunov_max_violation": {
            r.variant: r.lyapunov_violation for r in comparison.results},
        "comparison_residual_swing_nonlinear_deg": {
            r.variant: math.degrees(r.swing["residual_nonlinear"]) for r in comparison.results},
    }
    return {"rows": rows, "summary": summary,
            "table_3d": [dataclasses.asdict(r) for r in table]}


def plot(result: dict[str, Any], path: Path) -> None:
    """Solve time and iterations against N per variant."""
    rows = result["rows"]
    fig = matplotlib.figure.Figure(figsize=(11, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for i, variant in enumerate(VARIANTS):
        sel = [r for r in rows if r.variant == variant]
        n = [r.intervals for r in sel]
        ax1.loglog(n, [r.solve_s for r in sel], marker="o", color=f"C{i}",
                   label=f"{variant} solve")
        ax1.loglog(n, [r.build_s for r in sel], marker="s", linestyle="--", color=f"C{i}",
                   label=f"{variant} build")
        ax2.semilogx(n, [r.iterations for r in sel], marker="o", color=f"C{i}", label=variant)
    ax1.axhline(1.0, color="black", linewidth=0.8, linestyle=":", label="1 s target")
    ax1.set_xlabel("intervals N")
    ax1.set_ylabel("wall time (median) [s]")
    ax2.set_xlabel("intervals N")
    ax2.set_ylabel("IPOPT iterations (minimum time)")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("3D transfer (0, 0, 20) -> (20, 10, 12), minimum time")
    fig.savefig(path, dpi=130)


if __name__ == "__main__":
    import sys

    def _progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    print_table_3d(table_3d(int(sys.argv[1]) if len(sys.argv) > 1 else 5, _progress))
