"""Benchmark section: the certified answer in milliseconds (issue 13, item 3).

Measured in one run at N = 100 on built solvers (the build is a one-off, timed apart):

(a) Hong's acceleration problem, both modes, l = 20 m: grid solve + refinement + certificate,
    cold (IPOPT from the default straight-line guess) and started from the closed form;
(b) re-solve with a new rope length (l = 19 ... 21 m), warm-started from the neighbouring
    point, certified;
(c) the 50 m transfer (l = 20 m, 3 m/s, 1 m/s^2), certified;
(d) the strong baseline measured in the same run: the expert's hand-written ``nlpsol`` on
    expanded SX (benchmarks/bench_accel.py), grid solve only.

Every row says whether the answer was certified and its error against the closed form (or the
known optimum of the transfer, 20.252228910 s, which the LP check confirms).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from bench_accel import expert_row

from crane_ocp.problems.acceleration import AccelerationSolver, analytic_switching
from crane_ocp.problems.transfer import TransferSolver

INTERVALS = 100
TRANSFER_TIME = 20.252228910  # s, certified optimum of the 50 m transfer


@dataclass
class Row:
    case: str
    mode: str
    total_ms: float
    grid_ms: float
    refine_ms: float
    grid_iterations: int
    certified: bool
    error_s: float
    repeats: int


def _median_ms(values: list[float]) -> float:
    return 1e3 * statistics.median(values)


def _acceleration_rows(mode: str, repeats: int) -> list[Row]:
    exact = analytic_switching(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                               mode=mode).final_time
    rows = []
    for label, closed_form in (("accel certified, cold start", False),
                               ("accel certified, closed-form start", True)):
        solver = AccelerationSolver(mode=mode, intervals=INTERVALS,
                                    closed_form_start=closed_form)
        solver.solve(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)  # warm caches
        total, grid, refine, result = [], [], [], None
        for _ in range(repeats):
            start = time.perf_counter()
            result = solver.solve(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
            total.append(time.perf_counter() - start)
            grid.append(result.grid_solution.solve_time)
            refine.append(result.refinement.solution.solve_time if result.refinement else 0.0)
        assert result is not None
        rows.append(Row(label, mode, _median_ms(total), _median_ms(grid), _median_ms(refine),
                        result.grid_solution.iterations, bool(result.certified),
                        abs(result.refined.final_time - exact) if result.refined else np.inf,
                        repeats))
    # Re-solve with a new rope length, warm-started from the last point.
    solver = AccelerationSolver(mode=mode, intervals=INTERVALS)
    solver.solve(rope_length=19.0, max_speed=3.0, max_acceleration=1.0)
    total, grid, refine, errors, certified = [], [], [], [], []
    iterations = []
    for rope in np.linspace(19.0, 21.0, 2 * repeats + 1)[1:]:
        start = time.perf_counter()
        result = solver.solve(rope_length=float(rope), max_speed=3.0, max_acceleration=1.0,
                              warm_start=True)
        total.append(time.perf_counter() - start)
        grid.append(result.grid_solution.solve_time)
        refine.append(result.refinement.solution.solve_time if result.refinement else 0.0)
        iterations.append(result.grid_solution.iterations)
        certified.append(bool(result.certified))
        exact = analytic_switching(rope_length=float(rope), max_speed=3.0, max_acceleration=1.0,
                                   mode=mode).final_time
        errors.append(abs(result.refined.final_time - exact) if result.refined else np.inf)
    rows.append(Row("accel re-solve, new rope length", mode, _median_ms(total),
                    _median_ms(grid), _median_ms(refine), int(np.median(iterations)),
                    all(certified), max(errors), len(total)))
    return rows


def _transfer_row(repeats: int) -> Row:
    solver = TransferSolver(intervals=INTERVALS)
    move = {"distance": 50.0, "rope_length": 20.0, "max_speed": 3.0, "max_acceleration": 1.0}
    solver.solve(**move, baselines=False, nonlinear=False)  # warm caches
    total, grid, refine, result = [], [], [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = solver.solve(**move, baselines=False, nonlinear=False)
        total.append(time.perf_counter() - start)
        grid.append(result.grid.solve_time)
        refine.append(result.refinement.solution.solve_time if result.refinement else 0.0)
    assert result is not None
    return Row("transfer 50 m certified", "-", _median_ms(total), _median_ms(grid),
               _median_ms(refine), result.grid.iterations, bool(result.certified),
               abs(result.final_time - TRANSFER_TIME), repeats)


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    """Run the section; returns rows and the ratios against the expert's grid solve."""
    repeats = 5 if quick else 15
    rows: list[Row] = []
    expert: dict[str, float] = {}
    for mode in ("bang-bang", "bang-off-bang"):
        progress(f"certified: acceleration {mode}")
        rows += _acceleration_rows(mode, repeats)
        expert[mode] = 1e3 * expert_row(mode, 20.0, INTERVALS, repeats).solve_s
    progress("certified: transfer 50 m")
    rows.append(_transfer_row(repeats))
    ratios = {f"{r.case} ({r.mode}) / expert grid solve": r.total_ms / expert[r.mode]
              for r in rows if r.mode in expert}
    return {"rows": rows, "expert_grid_solve_ms": expert, "ratios": ratios}
