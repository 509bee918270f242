"""Benchmark section: time-optimal rest-to-rest transfer and sweeps over rope lengths.

Measured in one run:

* the constant-rope transfer, D = 50 m, vmax = 3 m/s, a_max = 1 m/s^2, l = 20 m and 7 m
  (N = 150, exact propagation): build, grid solve (median of repeats, cold start), structure
  refinement, iterations, the refined final time and the time penalty of Hong's recipe
  (bang-bang pattern + cruise + mirrored deceleration) and of the other recipes against it;
* the robust variant (zero d(sway)/d(l)) and the transfer while hoisting 20 m -> 7 m;
* sweeps of the transfer problem over rope lengths on one built problem with warm starts:
  problems per second serially and in parallel (local process pool, every CPU).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.figure
import numpy as np
from timing import median_time

from crane_ocp.baselines import BASELINES, Baseline
from crane_ocp.problems.hoisting import solve_hoisting_transfer
from crane_ocp.problems.transfer import TransferSolver
from crane_ocp.sweep import SweepSettings, default_workers, sweep

DISTANCE, SPEED, ACCELERATION = 50.0, 3.0, 1.0


@dataclass
class Row:
    case: str
    rope_length: float
    intervals: int
    build_s: float
    grid_solve_s: float
    refine_s: float
    total_s: float
    iterations: int
    final_time_s: float
    sequence: str
    certified: bool
    hong_bang_bang_s: float
    hong_penalty_percent: float
    zvd_penalty_percent: float


def transfer_rows(repeats: int, progress: Callable[[str], None]) -> tuple[list[Row], dict]:
    rows: list[Row] = []
    penalties: dict[str, dict[str, float]] = {}
    optimum: dict[float, float] = {}
    for robust in (False, True):
        label = "robust" if robust else "optimum"
        start = time.perf_counter()
        solver = TransferSolver(intervals=150, robust=robust)
        build = time.perf_counter() - start
        for rope in (20.0, 7.0):
            progress(f"transfer {label} l={rope:g} m")
            kw = {"distance": DISTANCE, "rope_length": rope, "max_speed": SPEED,
                  "max_acceleration": ACCELERATION}
            grid_s, grid = median_time(lambda s=solver, kw=kw: s.solve_grid(**kw), repeats)
            start = time.perf_counter()
            result = solver.solve(**kw, baselines=not robust, nonlinear=False)
            whole_s = time.perf_counter() - start
            refine_s = max(whole_s - grid_s, 0.0)
            key = f"l={rope:g} m"
            hong = zvd = hong_penalty = float("nan")
            if robust:
                penalties[key]["robust (zero d(sway)/dl)"] = round(
                    100.0 * (result.final_time / optimum[rope] - 1.0), 3)
            else:
                optimum[rope] = result.final_time
                table = {name: item for name, item in result.baselines.items()
                         if isinstance(item, Baseline)}
                penalties[key] = {name: round(item.penalty_percent(result.final_time), 3)
                                  for name, item in table.items()}
                hong = table["hong-bang-bang"].total_time
                hong_penalty = table["hong-bang-bang"].penalty_percent(result.final_time)
                zvd = table["zvd"].penalty_percent(result.final_time)
            iterations = grid.iterations + (result.refinement.solution.iterations
                                            if result.refinement else 0)
            certified = bool(result.refinement and result.refinement.certificate.passed())
            rows.append(Row(label, rope, 150, build, grid_s, refine_s, build + grid_s + refine_s,
                            iterations, result.final_time, result.sequence, certified, hong,
                            hong_penalty, zvd))
    return rows, penalties


def hoisting_summary(progress: Callable[[str], None]) -> dict[str, float]:
    progress("transfer while hoisting 20 m -> 7 m")
    start = time.perf_counter()
    result = solve_hoisting_transfer(distance=DISTANCE, initial_rope_length=20.0,
                                     final_rope_length=7.0, max_speed=SPEED,
                                     max_acceleration=ACCELERATION, max_hoist_speed=1.0,
                                     max_hoist_acceleration=0.5, baselines=False)
    return {"final_time_s": result.final_time, "wall_s": time.perf_counter() - start,
            "grid_solve_s": result.grid.solve_time, "build_s": result.grid.build_time,
            "residual_sway_model25_deg": float(np.degrees(result.residual_sway)),
            "terminal_error": result.terminal_error}


def sweep_summary(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    lengths = np.linspace(3.0, 40.0, 8 if quick else 32)
    settings = SweepSettings(acceleration=False, transfer=True)
    out: dict[str, Any] = {"cases": len(lengths)}
    progress(f"sweep: {len(lengths)} transfers serially (warm starts)")
    serial = sweep(lengths, settings=settings)
    out["serial_problems_per_s"] = serial.problems_per_second
    cold = sweep(lengths, settings=SweepSettings(acceleration=False, transfer=True,
                                                 warm_start=False))
    out["serial_cold_problems_per_s"] = cold.problems_per_second
    workers = default_workers()
    out["workers"] = workers
    if workers > 1:
        progress(f"sweep: {len(lengths)} transfers on {workers} processes")
        parallel = sweep(lengths, settings=settings, workers=workers)
        out["parallel_problems_per_s"] = parallel.problems_per_second
        out["parallel_speedup"] = parallel.problems_per_second / serial.problems_per_second
        out["max_difference_serial_parallel_s"] = float(np.max(np.abs(
            parallel.column("transfer_optimum_s") - serial.column("transfer_optimum_s"))))
    both = sweep(lengths[: max(2, len(lengths) // 4)])
    out["acceleration_and_transfer_cases_per_s"] = both.problems_per_second
    out["cpu_count"] = os.cpu_count()
    out["times_s"] = {"rope_length_m": [round(v, 3) for v in lengths],
                      "optimum": [round(v, 4) for v in serial.column("transfer_optimum_s")],
                      **{name: [round(v, 4) for v in
                                serial.column(f"transfer_{name.replace('-', '_')}_s")]
                         for name in BASELINES}}
    return out


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    """Run the section; returns rows and summary figures."""
    repeats = 3 if quick else 9
    rows, penalties = transfer_rows(repeats, progress)
    return {"rows": rows, "penalty_percent_vs_optimum": penalties,
            "hoisting": hoisting_summary(progress), "sweep": sweep_summary(quick, progress)}


def ratios(rows: list[Row]) -> dict[str, float]:
    """Penalty of Hong's recipe (bang-bang) against the optimum, per rope length."""
    return {f"hong-bang-bang / optimum - 1, l = {r.rope_length:g} m [%]":
            round(r.hong_penalty_percent, 3) for r in rows if r.case == "optimum"}


def plot(result: dict[str, Any], path: Path) -> None:
    """Transfer time against rope length: optimum and every recipe (the sweep)."""
    series = result["sweep"]["times_s"]
    fig = matplotlib.figure.Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    x = series["rope_length_m"]
    for i, name in enumerate(BASELINES):
        ax.plot(x, series[name], "--", color=f"C{i}", label=name)
    ax.plot(x, series["optimum"], "k-o", ms=3, label="time-optimal")
    ax.set_xlabel("rope length [m]")
    ax.set_ylabel(f"transfer time, D = {DISTANCE:g} m [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=130)
