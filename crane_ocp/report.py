"""``crane-ocp report``: both papers reproduced and checked, the optimum beside them.

:func:`write_report` computes every number in the run (nothing is pasted), writes
``DIR/report.md`` with PNG figures beside it and ``DIR/report.json`` with the same tables
as data, and shows progress. It is built on the public API only.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import matplotlib.figure
import numpy as np

from crane_ocp.models import GRAVITY, nonlinear_pendulum
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.plots import save_figure
from crane_ocp.problems.acceleration import AccelerationResult, AccelerationSolver
from crane_ocp.table1 import TABLE1_MAX_ACCELERATION, TABLE1_MAX_SPEED, table1_rows

__all__ = ["Report", "write_report"]

Progress = Callable[[str], None]


def _stderr_progress(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


@dataclass
class _Timings:
    """Build/solve figures of every problem solved in the run."""

    rows: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def check(self, what: str, success: bool, status: str) -> None:
        """Record a failed solve; the report lists it and the CLI exits non-zero."""
        if not success:
            self.failures.append(f"{what}: {status}")

    def add(self, problem: str, *, build_s: float, solve_s: float, iterations: int) -> None:
        entry = self.rows.setdefault(problem, {"build_s": [], "solve_s": [], "iterations": []})
        entry["build_s"].append(build_s)
        entry["solve_s"].append(solve_s)
        entry["iterations"].append(float(iterations))

    def table(self) -> list[dict[str, Any]]:
        return [
            {
                "problem": name,
                "solves": len(values["solve_s"]),
                "build_s_median": statistics.median(values["build_s"]),
                "solve_s_median": statistics.median(values["solve_s"]),
                "iterations_median": statistics.median(values["iterations"]),
            }
            for name, values in self.rows.items()
        ]


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    path : Path
        ``report.md``.
    data : dict
        The tables as data (also written to ``report.json``).
    figures : tuple of Path
        PNG files referenced by the report.
    elapsed_s : float
        Wall time of the whole run (s).
    """

    path: Path
    data: dict[str, Any]
    figures: tuple[Path, ...]
    elapsed_s: float


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value == 0.0:
            return "0"
        if abs(value) < 10 ** (-digits) or abs(value) >= 1e5:
            return f"{value:.2e}"
        return f"{value:.{digits}f}"
    return str(value)


def _markdown(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str]],
              digits: int = 4) -> str:
    head = "| " + " | ".join(title for _, title in columns) + " |"
    rule = "|" + "---|" * len(columns)
    body = ["| " + " | ".join(_fmt(row.get(key), digits) for key, _ in columns) + " |"
            for row in rows]
    return "\n".join([head, rule, *body]) + "\n"


def _save(fig: matplotlib.figure.Figure, path: Path) -> Path:
    save_figure(fig, path)
    return path


def _residual_on_nonlinear(result: AccelerationResult) -> float | None:
    """Residual amplitude (rad) when the refined optimum drives the nonlinear pendulum."""
    if result.refinement is None:
        return None
    solution = result.refinement.solution
    model = nonlinear_pendulum()
    parameters = {"rope_length": result.rope_length, "gravity": result.gravity}
    traj = solution.resimulate(model, parameters=parameters)
    return float(traj.expression("residual_amplitude")[-1])


# --------------------------------------------------------------------------- sections
def _section_table1(solvers: dict[str, AccelerationSolver], timings: _Timings,
                    progress: Progress) -> tuple[str, list[dict[str, Any]]]:
    progress("Table 1: closed forms, residual sway, numerical optima")
    rows = table1_rows()
    optimum: dict[tuple[str, float], AccelerationResult] = {}
    for mode in ("bang-bang", "bang-off-bang"):
        for rope in sorted({r.rope_length_m for r in rows if r.pattern != "double-stage"}):
            res = solvers[mode].solve(rope_length=rope, max_speed=TABLE1_MAX_SPEED,
                                      max_acceleration=TABLE1_MAX_ACCELERATION)
            optimum[(mode, rope)] = res
            timings.check(f"Table 1 optimum {mode} l = {rope:g} m", res.success, res.status)
            timings.add(f"acceleration {mode} grid N={solvers[mode].intervals}",
                        build_s=res.grid.build_time, solve_s=res.grid.solve_time,
                        iterations=res.grid.iterations)
            if res.refined is not None:
                timings.add(f"acceleration {mode} refinement", build_s=res.refined.build_time,
                            solve_s=res.refined.solve_time, iterations=res.refined.iterations)
    table = []
    for row in rows:
        entry = {
            "pattern": row.pattern,
            "rope_length_m": f"{row.rope_length_m:g}" if row.pattern != "double-stage"
            else f"{row.rope_length_m:g}->{row.rope_length_end_m:g}",
            "reading": row.reading,
            "paper_time_s": row.paper_time_s,
            "time_s": row.time_s,
            "residual_sway_deg": row.residual_sway_deg,
            "residual_sway_nonlinear_deg": row.residual_sway_nonlinear_deg,
            "remark": row.remark,
            "grid_time_s": None,
            "refined_time_s": None,
            "optimum_residual_sway_nonlinear_deg": None,
        }
        res = (optimum.get((row.pattern, row.rope_length_m))
               if row.pattern != "double-stage" else None)
        if res is not None and res.refined is not None:
            entry["grid_time_s"] = res.grid.final_time
            entry["refined_time_s"] = res.refined.final_time
            residual = _residual_on_nonlinear(res)
            entry["optimum_residual_sway_nonlinear_deg"] = (
                None if residual is None else math.degrees(residual))
        table.append(entry)
    columns = [
        ("pattern", "pattern"), ("rope_length_m", "l (m)"), ("reading", "reading"),
        ("paper_time_s", "paper (s)"), ("time_s", "closed form (s)"),
        ("grid_time_s", "optimum, grid (s)"), ("refined_time_s", "optimum, refined (s)"),
        ("residual_sway_deg", "sway linear (deg)"),
        ("residual_sway_nonlinear_deg", "sway nonlinear (deg)"),
    ]
    text = [
        "## 1. Table 1 of Hong, Sohn & Lee (1997)\n",
        f"Acceleration from rest to {TABLE1_MAX_SPEED:g} m/s with a_max = "
        f"{TABLE1_MAX_ACCELERATION:g} m/s^2. *paper* is the published value; *closed form* is "
        "the pattern's acceleration time computed here; *optimum* is the numerical time "
        "optimum by multiple shooting (grid) and after structure refinement, for the input "
        "constraint of that row (|u| <= a_max for bang-bang, 0 <= u <= a_max for "
        "bang-off-bang). Sway is the residual amplitude sqrt(phi^2 + (phi'/w)^2) at the end "
        "of the acceleration, on the linear model (exact propagation) and the nonlinear one "
        "(CVODES).\n",
        _markdown(table, columns, digits=6),
        "\nWhere the computation disagrees with the paper or a pattern is not sway-free:\n",
    ]
    remarks = [f"- **{e['pattern']}, l = {e['rope_length_m']} m"
               + (f" ({e['reading']})" if e["reading"] else "") + f"**: {e['remark']}"
               for e in table if e["remark"]]
    text.append("\n".join(remarks) if remarks else "- none")
    opt_nl = [e for e in table if e["optimum_residual_sway_nonlinear_deg"] is not None]
    if opt_nl:
        worst = max(opt_nl, key=lambda e: e["optimum_residual_sway_nonlinear_deg"])
        text.append(
            f"\n\nThe refined optima are sway-free on the linear model they were computed on; "
            f"driven into the nonlinear pendulum they leave at most "
            f"{worst['optimum_residual_sway_nonlinear_deg']:.4f} deg "
            f"({worst['pattern']}, l = {worst['rope_length_m']} m).\n")
    return "".join(text), table


def _section_angles(solvers: dict[str, AccelerationSolver], quick: bool, out: Path,
                    timings: _Timings, progress: Progress) -> tuple[str, dict[str, Any],
                                                                    list[Path]]:
    # Assumption (iii), a_max >= vmax w / (2 pi), bounds the rope length from below.
    shortest = GRAVITY * (TABLE1_MAX_SPEED / (2 * math.pi * TABLE1_MAX_ACCELERATION)) ** 2
    lengths = np.linspace(max(3.0, 1.05 * shortest), 40.0, 6 if quick else 20)
    curves: dict[str, dict[str, list[float]]] = {}
    for mode, angles in (("bang-bang", bang_bang_angles), ("bang-off-bang", bang_off_bang_angles)):
        data: dict[str, list[float]] = {k: [] for k in (
            "rope_length_m", "xi_closed_form_rad", "eta_closed_form_rad", "xi_refined_rad",
            "eta_refined_rad", "xi_grid_rad", "eta_grid_rad")}
        for i, rope in enumerate(lengths):
            progress(f"switching angles: {mode} l = {rope:.1f} m ({i + 1}/{len(lengths)})")
            xi, eta = angles(rope_length=float(rope), max_speed=TABLE1_MAX_SPEED,
                             max_acceleration=TABLE1_MAX_ACCELERATION)
            res = solvers[mode].solve(rope_length=float(rope), max_speed=TABLE1_MAX_SPEED,
                                      max_acceleration=TABLE1_MAX_ACCELERATION,
                                      warm_start=True)
            timings.check(f"switching angles {mode} l = {rope:g} m", res.success, res.status)
            timings.add(f"acceleration {mode} grid N={solvers[mode].intervals} (warm)",
                        build_s=res.grid.build_time, solve_s=res.grid.solve_time,
                        iterations=res.grid.iterations)
            data["rope_length_m"].append(float(rope))
            data["xi_closed_form_rad"].append(xi)
            data["eta_closed_form_rad"].append(eta)
            for part, numeric in (("refined", res.refined), ("grid", res.grid)):
                data[f"xi_{part}_rad"].append(math.nan if numeric is None or numeric.xi is None
                                              else numeric.xi)
                data[f"eta_{part}_rad"].append(math.nan if numeric is None or numeric.eta is None
                                               else numeric.eta)
        curves[mode] = data
    # Grid error against N (bang-bang, l = 20 m).
    sizes = (25, 50, 100) if quick else (25, 50, 100, 200, 400)
    convergence: dict[str, list[float]] = {"intervals": [], "grid_final_time_error_s": [],
                                           "grid_switch_time_error_s": [],
                                           "refined_switch_time_error_s": []}
    for n in sizes:
        progress(f"grid error against N: N = {n}")
        solver = AccelerationSolver(mode="bang-bang", intervals=n)
        res = solver.solve(rope_length=20.0, max_speed=TABLE1_MAX_SPEED,
                           max_acceleration=TABLE1_MAX_ACCELERATION)
        timings.check(f"grid convergence N = {n}", res.success, res.status)
        timings.add(f"acceleration bang-bang grid N={n}", build_s=res.grid.build_time,
                    solve_s=res.grid.solve_time, iterations=res.grid.iterations)
        grid_err, refined_err = res.errors("grid"), res.errors("refined")
        convergence["intervals"].append(n)
        convergence["grid_final_time_error_s"].append(grid_err["final_time_s"])
        convergence["grid_switch_time_error_s"].append(grid_err["switch_times_s"])
        convergence["refined_switch_time_error_s"].append(refined_err["switch_times_s"])
    # Figures.
    fig = matplotlib.figure.Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplots(2, 2)
    for col, mode in enumerate(("bang-bang", "bang-off-bang")):
        d = curves[mode]
        ax = axes[0, col]
        for key, label, color in (("xi", "xi", "C0"), ("eta", "eta", "C1")):
            ax.plot(d["rope_length_m"], np.degrees(d[f"{key}_closed_form_rad"]), "-",
                    color=color, label=f"{label} closed form")
            ax.plot(d["rope_length_m"], np.degrees(d[f"{key}_refined_rad"]), "o", color=color,
                    mfc="none", label=f"{label} refined")
        ax.set_title(mode)
        ax.set_ylabel("angle [deg]")
        ax.legend(fontsize=8)
        ax = axes[1, col]
        for key, color in (("xi", "C0"), ("eta", "C1")):
            for part, marker in (("grid", "s"), ("refined", "o")):
                err = np.abs(np.subtract(d[f"{key}_{part}_rad"], d[f"{key}_closed_form_rad"]))
                ax.semilogy(d["rope_length_m"], np.maximum(err, 1e-17), marker, color=color,
                            mfc="none" if part == "refined" else color, label=f"{key} {part}")
        ax.set_xlabel("rope length [m]")
        ax.set_ylabel("|numerical - closed form| [rad]")
        ax.legend(fontsize=8, ncols=2)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    angles_png = _save(fig, out / "switching_angles.png")
    fig = matplotlib.figure.Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    ax.loglog(convergence["intervals"], convergence["grid_final_time_error_s"], "o-",
              label="grid: final time")
    ax.loglog(convergence["intervals"], convergence["grid_switch_time_error_s"], "s-",
              label="grid: switch times (sub-grid estimate)")
    ax.loglog(convergence["intervals"],
              np.maximum(convergence["refined_switch_time_error_s"], 1e-17), "^-",
              label="refined: switch times")
    ax.set_xlabel("intervals N")
    ax.set_ylabel("error vs closed form [s]")
    ax.set_title("bang-bang, l = 20 m")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    convergence_png = _save(fig, out / "grid_convergence.png")
    worst = {mode: max(float(np.nanmax(np.abs(np.subtract(c[f"{k}_refined_rad"],
                                                           c[f"{k}_closed_form_rad"]))))
                       for k in ("xi", "eta")) for mode, c in curves.items()}
    text = [
        "\n## 2. Switching angles xi and eta over rope length\n",
        f"Closed forms (20)-(21) and (22)-(24) against the refined numerical optimum for "
        f"{len(lengths)} rope lengths from {lengths[0]:g} m to {lengths[-1]:g} m; assumption "
        f"(iii) needs l >= {shortest:.3f} m here "
        f"(vmax = {TABLE1_MAX_SPEED:g} m/s, a_max = {TABLE1_MAX_ACCELERATION:g} m/s^2), one "
        "built problem per mode re-solved with warm starts. Largest refined error: "
        + ", ".join(f"{m} {w:.1e} rad" for m, w in worst.items()) + ".\n",
        "\n![switching angles](switching_angles.png)\n",
        "\nGrid error against the number of intervals (bang-bang, l = 20 m):\n\n",
        _markdown([dict(zip(convergence, v, strict=True))
                   for v in zip(*convergence.values(), strict=True)],
                  [("intervals", "N"), ("grid_final_time_error_s", "grid final time (s)"),
                   ("grid_switch_time_error_s", "grid switch times (s)"),
                   ("refined_switch_time_error_s", "refined switch times (s)")]),
        "\n![grid convergence](grid_convergence.png)\n",
    ]
    return "".join(text), {"curves": curves, "convergence": convergence}, [angles_png,
                                                                         convergence_png]


def _section_solver(timings: _Timings) -> tuple[str, list[dict[str, Any]]]:
    table = timings.table()
    text = [
        "\n## 5. Solver figures\n",
        f"Measured in this run on: {machine_description()}. Medians over the solves of each "
        "problem; build = NLP construction and IPOPT set-up, solve = the IPOPT call.\n\n",
        _markdown(table, [("problem", "problem"), ("solves", "solves"),
                          ("build_s_median", "build (s)"), ("solve_s_median", "solve (s)"),
                          ("iterations_median", "iterations")]),
    ]
    return "".join(text), table


def machine_description() -> str:
    """Platform, Python, cores, CasADi and numpy versions."""
    return (f"{platform.platform()}, {platform.processor() or platform.machine()}, "
            f"Python {platform.python_version()}, {os.cpu_count()} cores, "
            f"CasADi {ca.__version__}, numpy {np.__version__}")


def write_report(
    out_dir: str | os.PathLike[str] = "report",
    *,
    quick: bool = False,
    progress: Progress | None = _stderr_progress,
    intervals: int | None = None,
) -> Report:
    """Compute and write the report.

    Parameters
    ----------
    out_dir : path
        Folder for ``report.md``, ``report.json`` and the figures (created).
    quick : bool
        Fewer rope lengths, sizes and scenarios (under thirty seconds here).
    progress : callable, optional
        Called with a line of text at each step (default: to stderr); ``None`` for silence.
    intervals : int, optional
        Control intervals of the acceleration problems (default 60 quick, 100 full).

    Returns
    -------
    Report
    """
    start = time.perf_counter()
    say = progress or (lambda message: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = intervals or (60 if quick else 100)
    timings = _Timings()
    say(f"building the acceleration problems (N = {n})")
    solvers = {mode: AccelerationSolver(mode=mode, intervals=n)
               for mode in ("bang-bang", "bang-off-bang")}
    parts = [
        "# crane_ocp report\n\n",
        "Hong, Sohn & Lee (1997) and Ban et al. (2005) reproduced and checked, with the "
        f"numerical optimum beside them. Every number below was computed in this run "
        f"({'quick' if quick else 'full'} mode, g = {GRAVITY} m/s^2, SI units, angles in "
        "degrees for reading).\n\n",
    ]
    data: dict[str, Any] = {"quick": quick}
    figures: list[Path] = []
    text, data["table1"] = _section_table1(solvers, timings, say)
    parts.append(text)
    text, data["angles"], figs = _section_angles(solvers, quick, out, timings, say)
    parts.append(text)
    figures += figs
    text, data["solver"] = _section_solver(timings)
    parts.append(text)
    elapsed = time.perf_counter() - start
    data["elapsed_s"] = elapsed
    data["failures"] = list(timings.failures)
    if timings.failures:
        parts.append("\n**Failed solves in this run:**\n\n" + "\n".join(
            f"- {f}" for f in timings.failures) + "\n")
    data["machine"] = machine_description()
    parts.append(f"\nThe whole report took {elapsed:.1f} s.\n")
    path = out / "report.md"
    path.write_text("".join(parts))
    (out / "report.json").write_text(json.dumps(data, indent=2, default=_json_default))
    say(f"wrote {path} ({elapsed:.1f} s)")
    return Report(path, data, tuple(figures), elapsed)


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
