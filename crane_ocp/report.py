"""``crane-ocp report``: both papers reproduced and checked, the optimum beside them.

:func:`write_report` computes every number in the run (nothing is pasted), writes
``DIR/report.md`` with PNG figures beside it and ``DIR/report.json`` with the same tables
as data, and shows progress. It is built on the public API only. The report is the
:class:`Section` objects of :data:`SECTIONS`, numbered in their order: each computes its
:class:`Part` (data, figures) from a :class:`ReportRun`, then renders it as markdown.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import casadi as ca
import matplotlib.figure
import numpy as np

from crane_ocp.baselines import SensitivityCurve
from crane_ocp.errors import InvalidParameterError
from crane_ocp.export import to_json
from crane_ocp.models import GRAVITY, nonlinear_pendulum
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.plots import save_figure
from crane_ocp.plots.crane3d import lyapunov_figure, response_figure
from crane_ocp.plots.crane3d_transfer import transfer_figure
from crane_ocp.plots.posed import exact_response, plot_posed_moves
from crane_ocp.plots.transfer import plot_hoisting_transfer, plot_sensitivity, plot_transfer
from crane_ocp.problems.acceleration import AccelerationResult, AccelerationSolver
from crane_ocp.problems.crane3d import Crane3DComparison, Crane3DSolver, pendulum_link
from crane_ocp.problems.double_pendulum import double_pendulum_report_section
from crane_ocp.problems.hoisting import solve_hoisting_transfer
from crane_ocp.problems.hoisting_acceleration import hoisting_acceleration
from crane_ocp.problems.scene import scene_report_section
from crane_ocp.problems.transfer import TransferResult, TransferSpec, solve_transfer
from crane_ocp.report_drive import DRIVE_TITLE, drive_example, drive_text
from crane_ocp.report_terminal import double_pendulum_example, scene_example
from crane_ocp.results import spec_entries
from crane_ocp.studies.ban_simulation import simulate_ban
from crane_ocp.table1 import TABLE1_MAX_ACCELERATION, TABLE1_MAX_SPEED, table1_rows

__all__ = ["SECTIONS", "Part", "Report", "ReportRun", "Section", "headline",
           "update_readme", "write_report"]

Progress = Callable[[str], None]

#: Transfers: the distance (m), both rope lengths (m) and the relative rope-length error of
#: the sensitivity curves and of the robust variant.
_TRANSFER_DISTANCE_M = 50.0
_TRANSFER_ROPE_LENGTHS_M = (20.0, 7.0)
_ROPE_LENGTH_ERROR = 0.3
#: Transfers, hoisting: rope 20 m -> 7 m, hoist speed (m/s) and hoist acceleration (m/s^2).
_HOIST_ROPE_LENGTHS_M = (20.0, 7.0)
_HOIST_SPEED_M_S = 1.0
_HOIST_ACCELERATION_M_S2 = 0.5
#: Moves posed beyond rest: the transfer from a swinging start (position m, speed m/s, sway
#: angle deg, sway rate deg/s), and the sway-limited 35 m move on a 12 m rope (2.5 m/s,
#: 0.8 m/s^2) whose free optimum swings 9.2 deg, at these limits (deg).
_SWINGING_START = (0.0, 0.0, 3.0, -1.0)
_SWAY_MOVE = (35.0, 12.0, 2.5, 0.8)
_SWAY_LIMITS_DEG = (12.0, 5.0, 3.0)
#: The 3D crane: (start, target) as (x m, y m, l m); the second move in the full report only.
_CRANE3D_MOVES: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 20.0), (20.0, 10.0, 12.0)),
    ((0.0, 0.0, 15.0), (30.0, 5.0, 15.0)))


def _stderr_progress(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


@dataclass
class ReportRun:
    """One run of the report, handed to every section; it records the sections' solves.

    Attributes
    ----------
    out : Path
        The output folder (figures are written into it).
    quick : bool
        The quick report.
    intervals : int
        Control intervals of the acceleration problems.
    progress : callable
        Called with a line of text at each step.
    solves : dict
        The figures of every solve, ``{problem: {"build_s": [...], "solve_s": [...],
        "iterations": [...]}}`` (s).
    failures : list of str
        The failed solves, listed by the report (the CLI then exits non-zero).
    """

    out: Path
    quick: bool
    intervals: int
    progress: Progress
    solves: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def check(self, what: str, success: bool, status: str) -> None:
        """Record the solve ``what`` as failed, with its ``status``, unless ``success``.

        Parameters
        ----------
        what, success, status
            The solve's name in the report, whether it succeeded, its status.
        """
        if not success:
            self.failures.append(f"{what}: {status}")

    def record(self, problem: str, solve: Any) -> None:
        """Add the figures of ``solve`` (``build_time``, ``solve_time`` in s, ``iterations``,
        e.g. a :class:`~crane_ocp.solution.Solution`) to the row ``problem``.

        Parameters
        ----------
        problem, solve
            See above.
        """
        entry = self.solves.setdefault(problem, {"build_s": [], "solve_s": [], "iterations": []})
        entry["build_s"].append(solve.build_time)
        entry["solve_s"].append(solve.solve_time)
        entry["iterations"].append(float(solve.iterations))

    def solver_table(self) -> list[dict[str, Any]]:
        """The medians of :attr:`solves` per problem, one row (a dict) each."""
        return [
            {"problem": name, "solves": len(values["solve_s"]),
             "build_s_median": statistics.median(values["build_s"]),
             "solve_s_median": statistics.median(values["solve_s"]),
             "iterations_median": statistics.median(values["iterations"])}
            for name, values in self.solves.items()]

    @functools.cached_property
    def solvers(self) -> dict[str, AccelerationSolver]:
        """The acceleration problems of both modes, built once per run (N = ``intervals``)."""
        self.progress(f"building the acceleration problems (N = {self.intervals})")
        return {mode: AccelerationSolver(mode=mode, intervals=self.intervals)
                for mode in ("bang-bang", "bang-off-bang")}


@dataclass(frozen=True)
class Part:
    """What a section computed.

    Attributes
    ----------
    data : object
        JSON-ready; written to ``report.json`` under the section's key.
    figures : list of Path
        The figures it wrote.
    facts : dict
        Further values its rendering formats (not written to ``report.json``).
    """

    data: Any
    figures: list[Path] = field(default_factory=list)
    facts: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Section:
    """One section of the report; :func:`write_report` numbers them in the order of
    :data:`SECTIONS`.

    Attributes
    ----------
    title : str
        The heading (without its number).
    key : str
        Where its data goes in ``report.json``; ``"a.b"`` is key ``b`` of the object at ``a``.
    compute : callable
        ``compute(run) -> Part``: solves through the public API and draws the figures.
    render : callable
        ``render(part, run) -> str``: the markdown below the heading (formatting only).
    """

    title: str
    key: str
    compute: Callable[[ReportRun], Part]
    render: Callable[[Part, ReportRun], str]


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


def _signed(value: float, digits: int = 4) -> str:
    """:func:`_fmt` with an explicit sign (``+`` for zero too)."""
    return ("" if value < 0 else "+") + _fmt(value, digits)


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


def _record_transfer(run: ReportRun, kind: str, result: TransferResult, intervals: int,
                     what: str) -> None:
    run.check(what, result.success, result.status)
    run.record(f"{kind} grid N={intervals}", result.grid)
    if result.refinement is not None:
        run.record(f"{kind} refinement", result.refinement.solution)


# --------------------------------------------------------------------------- sections
def _table1(run: ReportRun) -> Part:
    """Table 1: the closed forms beside the numerical optima of the same rows."""
    solvers = run.solvers
    run.progress("Table 1: closed forms, residual sway, numerical optima")
    rows = table1_rows()
    optimum: dict[tuple[str, float], AccelerationResult] = {}
    res: AccelerationResult | None
    for mode in ("bang-bang", "bang-off-bang"):
        for rope in sorted({r.rope_length_m for r in rows if r.pattern != "double-stage"}):
            res = solvers[mode].solve(rope_length=rope, max_speed=TABLE1_MAX_SPEED,
                                      max_acceleration=TABLE1_MAX_ACCELERATION)
            optimum[(mode, rope)] = res
            run.check(f"Table 1 optimum {mode} l = {rope:g} m", res.success, res.status)
            run.record(f"acceleration {mode} grid N={solvers[mode].intervals}", res.grid)
            if res.refined is not None:
                run.record(f"acceleration {mode} refinement", res.refined)
    table: list[dict[str, Any]] = []
    for row in rows:
        entry = {"pattern": row.pattern,
                 "rope_length_m": f"{row.rope_length_m:g}" if row.pattern != "double-stage"
                 else f"{row.rope_length_m:g}->{row.rope_length_end_m:g}",
                 **{key: getattr(row, key) for key in (
                     "reading", "paper_time_s", "time_s", "residual_sway_deg",
                     "residual_sway_nonlinear_deg", "remark")},
                 "grid_time_s": None, "refined_time_s": None,
                 "optimum_residual_sway_nonlinear_deg": None}
        res = (optimum.get((row.pattern, row.rope_length_m))
               if row.pattern != "double-stage" else None)
        if res is not None and res.refined is not None:
            entry["grid_time_s"] = res.grid.final_time
            entry["refined_time_s"] = res.refined.final_time
            residual = _residual_on_nonlinear(res)
            entry["optimum_residual_sway_nonlinear_deg"] = (
                None if residual is None else math.degrees(residual))
        table.append(entry)
    return Part(table)


def _table1_text(part: Part, run: ReportRun) -> str:
    table = part.data
    columns = [
        ("pattern", "pattern"), ("rope_length_m", "l (m)"), ("reading", "reading"),
        ("paper_time_s", "paper (s)"), ("time_s", "closed form (s)"),
        ("grid_time_s", "optimum, grid (s)"), ("refined_time_s", "optimum, refined (s)"),
        ("residual_sway_deg", "sway linear (deg)"),
        ("residual_sway_nonlinear_deg", "sway nonlinear (deg)")]
    text = [
        f"Acceleration from rest to {TABLE1_MAX_SPEED:g} m/s with a_max = "
        f"{TABLE1_MAX_ACCELERATION:g} m/s^2. *paper* is the published value; *closed form* is "
        "the pattern's acceleration time computed here; *optimum* is the numerical time "
        "optimum by multiple shooting (grid) and after structure refinement, for the input "
        "constraint of that row (|u| <= a_max for bang-bang, 0 <= u <= a_max for "
        "bang-off-bang). Sway is the residual amplitude sqrt(phi^2 + (phi'/w)^2) at the end "
        "of the acceleration, on the linear model (exact propagation) and the nonlinear one "
        "(CVODES).\n",
        _markdown(table, columns, digits=6),
        "\nWhere the computation disagrees with the paper or a pattern is not sway-free:\n"]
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
    return "".join(text)


def _angles(run: ReportRun) -> Part:
    """The switching angles over rope length and the grid error against N."""
    solvers, progress, quick, out = run.solvers, run.progress, run.quick, run.out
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
            run.check(f"switching angles {mode} l = {rope:g} m", res.success, res.status)
            run.record(f"acceleration {mode} grid N={solvers[mode].intervals} (warm)", res.grid)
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
        run.check(f"grid convergence N = {n}", res.success, res.status)
        run.record(f"acceleration bang-bang grid N={n}", res.grid)
        # Hong's closed form exists for bang-bang, so both errors are dicts here.
        grid_err = cast("dict[str, float]", res.errors("grid"))
        refined_err = cast("dict[str, float]", res.errors("refined"))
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
    return Part({"curves": curves, "convergence": convergence}, [angles_png, convergence_png],
                {"lengths": lengths, "shortest": shortest, "worst": worst})


def _angles_text(part: Part, run: ReportRun) -> str:
    lengths, shortest, worst = (part.facts[k] for k in ("lengths", "shortest", "worst"))
    convergence = part.data["convergence"]
    text = [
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
        "\n![grid convergence](grid_convergence.png)\n"]
    return "".join(text)


def _transfer_rows(result: TransferResult, curves: dict[str, SensitivityCurve]
                   ) -> list[dict[str, Any]]:
    """Table rows of one rope length: optimum, robust optimum, baselines."""
    data = result.as_dict()
    robust = data["robust"]

    def row(move: str, source: dict[str, Any], penalty: float | None) -> dict[str, Any]:
        curve = curves.get(move)
        return {
            "rope_length_m": result.rope_length,
            "move": move,
            "time_s": source.get("final_time_s", source.get("time_s")),
            "penalty_percent": penalty,
            "residual_sway_deg": source["residual_sway_deg"],
            "residual_sway_nonlinear_deg": source["residual_sway_nonlinear_deg"],
            "worst_sway_10_percent_deg": None if curve is None else math.degrees(curve.worst(0.1)),
            "worst_sway_30_percent_deg": None if curve is None else math.degrees(
                curve.worst(_ROPE_LENGTH_ERROR)),
            "structure": source.get("sequence", ""),
            "notes": source.get("notes") or ([source["reason"]] if "reason" in source else [])}

    rows = [row("optimum", data, 0.0), row("robust", robust, robust["penalty_percent"])]
    rows += [row(name, item, item["penalty_percent"]) for name, item in data["baselines"].items()]
    return rows


def _transfers(run: ReportRun) -> Part:
    """The transfers, their robust variants and recipes; accelerating and moving while
    hoisting."""
    quick, out, progress = run.quick, run.out, run.progress
    n = 100 if quick else 150
    distance, speed, accel = _TRANSFER_DISTANCE_M, TABLE1_MAX_SPEED, TABLE1_MAX_ACCELERATION
    errors = np.linspace(-_ROPE_LENGTH_ERROR, _ROPE_LENGTH_ERROR, 31 if quick else 61)
    rows: list[dict[str, Any]] = []
    curves: dict[str, Any] = {}
    figures: list[Path] = []
    optimum: dict[float, TransferResult] = {}
    for rope in _TRANSFER_ROPE_LENGTHS_M:
        progress(f"transfer D = {distance:g} m, l = {rope:g} m: optimum, robust variant and "
                 f"baselines (N = {n})")
        result = solve_transfer(distance=distance, rope_length=rope, max_speed=speed,
                                max_acceleration=accel, intervals=n, robust=_ROPE_LENGTH_ERROR)
        optimum[rope] = result
        _record_transfer(run, "transfer", result, n, f"transfer l = {rope:g} m")
        if result.robust_variant is not None:
            _record_transfer(run, "robust transfer", result.robust_variant, n,
                             f"robust transfer l = {rope:g} m")
        sensitivity = result.sensitivity(errors)
        rows += _transfer_rows(result, sensitivity)
        curves[f"{rope:g}"] = {name: curve.as_dict() for name, curve in sensitivity.items()}
        figures.append(_save(plot_transfer(result), out / f"transfer_l{rope:g}m.png"))
        figures.append(_save(plot_sensitivity(
            sensitivity, rope_length_error=_ROPE_LENGTH_ERROR,
            title=f"Sensitivity to the rope length, design l = {rope:g} m, D = {distance:g} m"),
            out / f"sensitivity_l{rope:g}m.png"))
    # Hong's hoisting case: accelerate while the rope shortens at a constant speed.
    (l0, l1), n_hoist = _HOIST_ROPE_LENGTHS_M, 60 if quick else 100
    progress(f"accelerating to {speed:g} m/s while hoisting {l0:g} -> {l1:g} m: optimum on "
             f"(25) (N = {n_hoist}) and the double stage")
    hoist = hoisting_acceleration(initial_rope_length=l0, final_rope_length=l1,
                                  hoist_speed=_HOIST_SPEED_M_S, max_speed=speed,
                                  max_acceleration=accel, intervals=n_hoist)
    run.check("acceleration while hoisting", hoist.success, hoist.status)
    run.record(f"acceleration while hoisting grid N={n_hoist}", hoist.grid)
    if hoist.refinement is not None:
        run.record("acceleration while hoisting refinement", hoist.refinement.solution)
    hoist_data = hoist.as_dict()
    stage = hoist_data["double_stage"]
    hoist_rows = [
        {"move": "optimum on (25)", "time_s": hoist_data["optimal_acceleration_time_s"],
         "penalty_percent": 0.0, "sway_model25_deg": hoist_data["residual_sway_deg"],
         "sway_nonlinear_deg": hoist_data["residual_sway_nonlinear_deg"],
         "sway_model30_deg": None},
        {"move": "double stage (Hong, Table 1 reading)",
         "time_s": stage.get("acceleration_time_s"),
         "penalty_percent": stage.get("time_penalty_percent"),
         "sway_model25_deg": stage.get("residual_sway_model25_deg"),
         "sway_nonlinear_deg": stage.get("residual_sway_nonlinear_deg"),
         "sway_model30_deg": stage.get("residual_sway_damped_model30_deg")}]
    # The transfer with hoisting (full report only).
    hoisting_transfer: dict[str, Any] | None = None
    hoisting_rows: list[dict[str, Any]] = []
    if not quick:
        progress(f"transfer D = {distance:g} m while hoisting {l0:g} -> {l1:g} m (N = 150)")
        moved = solve_hoisting_transfer(
            distance=distance, initial_rope_length=l0, final_rope_length=l1, max_speed=speed,
            max_acceleration=accel, max_hoist_speed=_HOIST_SPEED_M_S,
            max_hoist_acceleration=_HOIST_ACCELERATION_M_S2, intervals=150)
        run.check("transfer while hoisting", moved.success, moved.status)
        run.record("transfer while hoisting grid N=150", moved.grid)
        hoisting_transfer = moved.as_dict()
        hoisting_rows = [{"move": "optimum (grid, re-simulated on (25))",
                          "time_s": moved.final_time, "penalty_percent": 0.0,
                          "residual_sway_deg": hoisting_transfer["residual_sway_deg"],
                          "residual_sway_nonlinear_deg":
                              hoisting_transfer["residual_sway_nonlinear_deg"],
                          "notes": ""}]
        hoisting_rows += [{"move": name, "time_s": item.get("time_s"),
                           "penalty_percent": item.get("penalty_percent"),
                           "residual_sway_deg": item.get("residual_sway_deg"),
                           "residual_sway_nonlinear_deg": None,
                           "notes": "; ".join(item.get("notes", [])) or item.get("reason", "")}
                          for name, item in hoisting_transfer["baselines"].items()]
        figures.append(_save(plot_hoisting_transfer(moved), out / "hoisting_transfer.png"))
    data = {"distance_m": distance, "max_speed_m_s": speed, "max_acceleration_m_s2": accel,
            "intervals": n, "rope_length_error": _ROPE_LENGTH_ERROR, "table": rows,
            "sensitivity": curves, "hoisting_acceleration": hoist_data,
            "hoisting_acceleration_table": hoist_rows, "hoisting_transfer": hoisting_transfer,
            "hoisting_transfer_table": hoisting_rows}
    return Part(data, figures, {"optimum_times": {r: o.final_time for r, o in optimum.items()},
                                "samples": errors.size, "hoist_intervals": n_hoist,
                                "hoist_time": hoist.final_time})


def _transfers_text(part: Part, run: ReportRun) -> str:
    data, facts = part.data, part.facts
    distance, speed, accel, n = (data[k] for k in ("distance_m", "max_speed_m_s",
                                                   "max_acceleration_m_s2", "intervals"))
    rows, hoist_data, hoist_rows = (data[k] for k in ("table", "hoisting_acceleration",
                                                      "hoisting_acceleration_table"))
    hoisting_transfer, hoisting_rows = data["hoisting_transfer"], data["hoisting_transfer_table"]
    stage = hoist_data["double_stage"]
    (l0, l1), n_hoist = _HOIST_ROPE_LENGTHS_M, facts["hoist_intervals"]
    columns = [("rope_length_m", "l (m)"), ("move", "move"), ("time_s", "time (s)"),
               ("penalty_percent", "penalty (%)"), ("residual_sway_deg", "sway linear (deg)"),
               ("residual_sway_nonlinear_deg", "sway nonlinear (deg)"),
               ("worst_sway_10_percent_deg", "worst sway, l +-10 % (deg)"),
               ("worst_sway_30_percent_deg",
                f"worst sway, l +-{100 * _ROPE_LENGTH_ERROR:g} % (deg)"),
               ("structure", "structure")]
    headline = []
    for rope, final_time in facts["optimum_times"].items():
        by_name = {r["move"]: r for r in rows if r["rope_length_m"] == rope}
        hong = min((r for name, r in by_name.items() if name.startswith("hong-")
                    and r["time_s"] is not None), key=lambda r: r["time_s"])
        headline.append(
            f"l = {rope:g} m: optimum {final_time:.4f} s; fastest Hong recipe "
            f"{hong['move']} {hong['time_s']:.4f} s ({hong['penalty_percent']:+.2f} %); ZVD "
            f"{by_name['zvd']['time_s']:.4f} s ({by_name['zvd']['penalty_percent']:+.2f} %); "
            f"unshaped {by_name['unshaped']['time_s']:.4f} s leaving "
            f"{by_name['unshaped']['residual_sway_deg']:.3f} deg; robust optimum "
            f"{by_name['robust']['time_s']:.4f} s ({by_name['robust']['penalty_percent']:+.2f} "
            f"%), worst sway within +-{100 * _ROPE_LENGTH_ERROR:g} % "
            f"{by_name['robust']['worst_sway_30_percent_deg']:.4f} deg against "
            f"{by_name['optimum']['worst_sway_30_percent_deg']:.4f} deg for the optimum")
    notes = sorted({f"- **{r['move']}, l = {r['rope_length_m']:g} m**: {note}"
                    for r in rows if r["move"] not in ("optimum", "robust")
                    for note in r["notes"]})
    text = [
        f"Rest-to-rest transfers over D = {distance:g} m with vmax = {speed:g} m/s and a_max = "
        f"{accel:g} m/s^2 for both rope lengths: the time optimum (multiple shooting, N = {n}, "
        "exact propagation, then structure refinement), its robust variant (also zero "
        "d(sway)/d(l) at the end), Hong et al.'s recipe with each acceleration pattern (sway-free "
        "acceleration, cruise, mirrored deceleration), the unshaped move, and the unshaped move "
        "through ZV and ZVD shapers. *penalty* is the time against the optimum; sway is the "
        "residual amplitude sqrt(phi^2 + (phi'/w)^2) at the end on the linear pendulum (exact) "
        "and on the nonlinear one (CVODES); *worst sway* is its largest value when the true "
        "rope length differs from the design length by up to the given relative error "
        f"(linear pendulum, {facts['samples']} sampled lengths). In *structure*, `0*` is a "
        "cruise on the speed limit.\n\n",
        "".join(f"- {line}.\n" for line in headline), "\n",
        _markdown([{**r, "rope_length_m": f"{r['rope_length_m']:g}"} for r in rows], columns),
        "\nNotes on the recipes:\n\n" + "\n".join(notes) + "\n" if notes else "",
        *(f"\n![transfer l = {rope:g} m](transfer_l{rope:g}m.png)\n"
          for rope in _TRANSFER_ROPE_LENGTHS_M),
        "\nRope-length sensitivity (the shaded band is the robust variant's design range):\n",
        *(f"\n![sensitivity l = {rope:g} m](sensitivity_l{rope:g}m.png)\n"
          for rope in _TRANSFER_ROPE_LENGTHS_M),
        f"\n### Accelerating while hoisting {l0:g} m -> {l1:g} m\n\n",
        f"From rest to {speed:g} m/s (|u| <= {accel:g} m/s^2) while the rope shortens at "
        f"{_HOIST_SPEED_M_S:g} m/s: the time optimum on the exact time-varying model (25) "
        f"(N = {n_hoist}, refined on CVODES; switch times "
        + ", ".join(f"{t:.4f}" for t in hoist_data["switch_times_s"]) + " s) beside Hong's "
        "double-stage pattern, which is sway-free on the damped time-invariant model (30) it "
        "was designed on but not on (25).\n\n",
        _markdown(hoist_rows, [("move", "move"), ("time_s", "acceleration time (s)"),
                               ("penalty_percent", "penalty (%)"),
                               ("sway_model25_deg", "sway on (25) (deg)"),
                               ("sway_nonlinear_deg", "sway nonlinear (deg)"),
                               ("sway_model30_deg", "sway on (30) (deg)")])]
    if stage.get("available"):
        text.append(
            f"\nThe double stage takes {stage['acceleration_time_s']:.4f} s "
            f"({stage['time_penalty_percent']:+.2f} % against the optimum's "
            f"{facts['hoist_time']:.4f} s) and leaves {stage['residual_sway_model25_deg']:.4f} deg "
            "of sway on (25).\n")
    else:
        text.append(f"\nThe double stage is not available here: {stage['reason']}\n")
    text.append(f"\n### Transfer while hoisting {l0:g} m -> {l1:g} m\n\n")
    if hoisting_transfer is None:
        text.append("Skipped in quick mode (run the full report for it).\n")
    else:
        text += [
            f"D = {distance:g} m while the rope goes from {l0:g} m to {l1:g} m, hoist |l'| <= "
            f"{_HOIST_SPEED_M_S:g} m/s and |l''| <= {_HOIST_ACCELERATION_M_S2:g} m/s^2: the "
            "grid optimum (RK4 multiple shooting on (25), N = 150) re-simulated on (25) by "
            "CVODES (terminal error "
            f"{hoisting_transfer['terminal_error']:.1e}), beside hoisting first or last "
            "(*sequential*) and the constant-rope recipes designed for the mean rope length "
            "while the hoist runs its time-optimal trapezoid (sway measured on (25)).\n\n",
            _markdown(hoisting_rows, [("move", "move"), ("time_s", "time (s)"),
                                      ("penalty_percent", "penalty (%)"),
                                      ("residual_sway_deg", "sway on (25) (deg)"),
                                      ("residual_sway_nonlinear_deg", "sway nonlinear (deg)"),
                                      ("notes", "notes")]),
            "\n![hoisting transfer](hoisting_transfer.png)\n"]
    return "".join(text)


def _crane3d_rows(comparison: Crane3DComparison, move: str) -> list[dict[str, Any]]:
    return [{"move": move, "variant": variant["variant"], "time_s": variant["final_time_s"],
             "time_cost_s": variant["time_cost_s"],
             "time_cost_percent": 100.0 * variant["time_cost_relative"],
             **{axis: variant["structure"][axis]["sequence"]
                for axis in ("trolley", "girder", "hoist")},
             **{key: variant[key] for key in ("lyapunov_max_violation", "max_swing_deg",
                                              "residual_swing_deg",
                                              "residual_swing_nonlinear_deg")}}
            for variant in comparison.as_dict()["variants"]]


def _crane3d(run: ReportRun) -> Part:
    """Ban et al.'s Fig. 3/4, the three variants of the 3D transfer and the link to Hong."""
    quick, out, progress = run.quick, run.out, run.progress
    progress("Fig. 3/4: the 3D crane with raw and with limited voltages (RK4)")
    ban = simulate_ban()
    runs = {"fig3": ban.summary(False), "fig4": ban.summary(True)}
    # The summaries' entries, two of them renamed to the report's units.
    renamed = {"max_final_speed_m_s": "max_final_speed_m_per_s",
               "max_motor_constraint_m2_s3": "max_motor_constraint_m2_per_s3"}
    ban_rows = [{"figure": f"{summary['figure']} ({'limited' if summary['limiter'] else 'raw'})",
                 **{key: summary[renamed.get(key, key)] for key in (
                     "max_final_speed_m_s", "tail_travel_m", "relative_lyapunov_increase",
                     "max_motor_constraint_m2_s3", "max_swing_deg", "final_swing_amplitude_deg",
                     "spherical_max_swing_deg", "model_difference_swing_deg")}}
                for summary in runs.values()]
    claims = ban.claims
    figures = [_save(response_figure(ban, spherical=True), out / "ban_fig3_fig4.png"),
               _save(lyapunov_figure(ban), out / "ban_lyapunov.png")]
    # The three variants of the time-optimal 3D transfer.
    n = 60 if quick else 100
    solver = Crane3DSolver(intervals=n)
    moves = _CRANE3D_MOVES[:1] if quick else _CRANE3D_MOVES
    rows: list[dict[str, Any]] = []
    comparisons = []
    for k, (start, target) in enumerate(moves):
        move = f"{start} -> {target}".replace(".0", "")
        progress(f"3D transfer {move}: three variants (N = {n})")
        comparison = solver.compare(start=start, target=target)
        for result in comparison.results:
            run.check(f"3D transfer {move} {result.variant}", result.success, result.status)
            run.record(f"3D {result.variant} minimum time N={n}", result.minimum_time)
            if result.effort_refined:
                run.record(f"3D {result.variant} minimum effort N={n}", result.solution)
        rows += _crane3d_rows(comparison, move)
        comparisons.append(comparison.as_dict())
        name = "crane3d_transfer.png" if k == 0 else f"crane3d_transfer_{k + 1}.png"
        figures.append(_save(transfer_figure(comparison), out / name))
    # The link to Hong's acceleration problem.
    links = []
    for mode in ("bang-bang", "bang-off-bang"):
        progress(f"link to the pendulum: Hong's {mode} acceleration on (16) (N = {n})")
        link = pendulum_link(mode=mode, rope_length=20.0, max_speed=TABLE1_MAX_SPEED,
                             max_acceleration=TABLE1_MAX_ACCELERATION, intervals=n)
        run.check(f"pendulum link {mode}", link.success, link.status)
        run.record(f"pendulum link {mode} grid N={n}", link.grid)
        if link.refined is not None:
            run.record(f"pendulum link {mode} refinement", link.refined)
        errors = link.errors("refined") or {}
        angles = link.angles("refined") or (None, None)
        links.append({"mode": mode, "hong_time_s": link.hong_final_time,
                      "grid_time_s": link.grid.final_time,
                      "refined_time_s": None if link.refined is None else link.refined.final_time,
                      "refined_sequence": link.refined_sequence,
                      "xi_rad": angles[0], "eta_rad": angles[1],
                      "xi_error_rad": errors.get("xi_rad"),
                      "eta_error_rad": errors.get("eta_rad")})
    data = {"ban": {**runs, "claims": claims}, "ban_table": ban_rows, "intervals": n,
            "table": rows, "comparisons": comparisons, "link": links}
    return Part(data, figures, {"time_step": ban.time_step, "duration": ban.duration,
                                "limiter": ban.limiter})


def _crane3d_text(part: Part, run: ReportRun) -> str:
    data, facts, quick = part.data, part.facts, run.quick
    rows, ban_rows, claims, n = data["table"], data["ban_table"], data["ban"]["claims"], (
        data["intervals"])
    headline = []
    for move in dict.fromkeys(r["move"] for r in rows):
        reference, *others = [r for r in rows if r["move"] == move]
        headline.append(f"- {move}: unconstrained {reference['time_s']:.6f} s; " + ", ".join(
            f"{r['variant']} {r['time_s']:.6f} s ({_signed(r['time_cost_s'])} s, "
            f"{_signed(r['time_cost_percent'])} %)" for r in others) + ".\n")
    text = [
        "\n### Fig. 3 and Fig. 4: raw and limited voltages\n\n",
        f"Model (16) integrated by RK4 (h = {facts['time_step']:g} s, {facts['duration']:g} s) "
        "from a cruising crane, once with the raw voltages and once limited by (33)-(35) "
        f"({facts['limiter']} limiter), each repeated on the spherical crane (no small-angle "
        "assumption). *relative V increase* is the largest rise of the Lyapunov function (28) "
        "between samples over max V; *motor constraint* the largest sampled x_v x_v' "
        "(m^2/s^3, <= 0 is (30)-(32)); the final swing amplitude is the largest swing in the "
        "last quarter of the run.\n\n",
        _markdown(ban_rows, [("figure", "run"), ("max_final_speed_m_s", "final speed (m/s)"),
                             ("tail_travel_m", "travel, last quarter (m)"),
                             ("relative_lyapunov_increase", "relative V increase"),
                             ("max_motor_constraint_m2_s3", "motor constraint"),
                             ("max_swing_deg", "max swing (deg)"),
                             ("final_swing_amplitude_deg", "final swing amplitude (deg)"),
                             ("spherical_max_swing_deg", "max swing, spherical (deg)"),
                             ("model_difference_swing_deg", "(16) vs spherical (deg)")]),
        "\nThe paper's claims, checked on these numbers:\n\n",
        "".join(f"- {name.replace('_', ' ')}: **{'yes' if ok else 'NO'}**\n"
                for name, ok in claims.items()),
        "\n![Fig. 3/4](ban_fig3_fig4.png)\n",
        "\nThe Lyapunov function V (28) over time:\n",
        "\n![Lyapunov function](ban_lyapunov.png)\n",
        "\n### Time-optimal 3D transfers: three variants\n\n",
        f"Rest to rest with the load still, all drives at once, |u| <= 10 V, N = {n} (two "
        "stages); *unconstrained*, *lyapunov-braking* ((30)-(32) in the braking stage) and "
        "*lyapunov-consistent* (speeds rise, then fall). Time cost against the unconstrained "
        "optimum; the voltage structure per axis is that of the minimum-effort solve at the "
        "minimum time (`+`/`-` on a bound, `0` inside, `=` fixed: an axis that must not move); "
        "*Lyapunov violation* is the largest violation of the stage's motor inequalities under "
        "dense re-simulation (m^2/s^3); "
        "residual swing is the largest swing in one free period after the move, on (16) and on "
        "the nonlinear spherical crane."
        + ("" if not quick else " The quick report solves the first move only.") + "\n\n",
        *headline, "\n",
        _markdown(rows, [("move", "move"), ("variant", "variant"), ("time_s", "time (s)"),
                         ("time_cost_s", "cost (s)"), ("time_cost_percent", "cost (%)"),
                         ("trolley", "trolley"), ("girder", "girder"), ("hoist", "hoist"),
                         ("lyapunov_max_violation", "Lyapunov violation"),
                         ("max_swing_deg", "max swing (deg)"),
                         ("residual_swing_deg", "residual swing (16) (deg)"),
                         ("residual_swing_nonlinear_deg", "residual swing spherical (deg)")],
                  digits=6),
        *(f"\n![3D transfer {m}]({f.name})\n" for m, f in zip(
            dict.fromkeys(r["move"] for r in rows), part.figures[2:], strict=True)),
        "\n### Link to Hong's acceleration problem\n\n",
        "The trolley alone on (16) from rest to vmax with zero swing and |x''| <= a_max "
        f"(l = 20 m, vmax = {TABLE1_MAX_SPEED:g} m/s, a_max = {TABLE1_MAX_ACCELERATION:g} "
        "m/s^2; the voltage does not bind) is Hong's problem: grid, refined, and Hong's closed "
        "form.\n\n",
        _markdown(data["link"], [("mode", "mode"), ("hong_time_s", "Hong (s)"),
                          ("grid_time_s", "grid on (16) (s)"),
                          ("refined_time_s", "refined on (16) (s)"),
                          ("refined_sequence", "arcs"), ("xi_error_rad", "xi error (rad)"),
                          ("eta_error_rad", "eta error (rad)")], digits=6)]
    return "".join(text)


def _solver_text(part: Part, run: ReportRun) -> str:
    table = part.data
    text = [
        f"Measured in this run on: {machine_description()}. Medians over the solves of each "
        "problem; build = NLP construction and IPOPT set-up, solve = the IPOPT call.\n\n",
        _markdown(table, [("problem", "problem"), ("solves", "solves"),
                          ("build_s_median", "build (s)"), ("solve_s_median", "solve (s)"),
                          ("iterations_median", "iterations")])]
    return "".join(text)


def machine_description() -> str:
    """Platform, Python, cores, CasADi and numpy versions."""
    return (f"{platform.platform()}, {platform.processor() or platform.machine()}, "
            f"Python {platform.python_version()}, {os.cpu_count()} cores, "
            f"CasADi {ca.__version__}, numpy {np.__version__}")


def _scene(run: ReportRun) -> Part:
    result, figure = scene_example(run.out, quick=run.quick, progress=run.progress)
    return Part(result.as_dict(), [figure], {"result": result})


def _double_pendulum(run: ReportRun) -> Part:
    result, figure = double_pendulum_example(run.out, progress=run.progress)
    return Part(result.as_dict(), [figure], {"result": result})


def _below_heading(markdown: str) -> str:
    """``markdown`` without its first line when that is a ``##`` heading."""
    first, _, rest = markdown.partition("\n")
    return rest if first.startswith("## ") else markdown


#: The report's sections, in order; :func:`write_report` numbers them 1, 2, ...
def _posed(run: ReportRun) -> Part:
    """The transfer from a swinging start beside the one from rest, and the sway-limited
    moves beside the free optimum."""
    move = TransferSpec(_TRANSFER_DISTANCE_M, _TRANSFER_ROPE_LENGTHS_M[0], TABLE1_MAX_SPEED,
                        TABLE1_MAX_ACCELERATION)
    sway_move = TransferSpec(*_SWAY_MOVE)

    def solved(spec: TransferSpec, **posed: Any) -> TransferResult:
        return solve_transfer(**dataclasses.asdict(spec), baselines=False, **posed)

    x0, v0, phi0, rate0 = _SWINGING_START
    run.progress(f"transfer D = {move.distance:g} m from rest and from a {phi0:g} deg "
                 "swing (global check from the measured state)")
    start = {"position": x0, "speed": v0, "sway_angle": math.radians(phi0),
             "sway_rate": math.radians(rate0)}
    swinging = {"from rest": solved(move, global_check=True),
                f"from a {phi0:g} deg swing": solved(move, global_check=True,
                                                     initial_state=start)}
    run.progress(f"transfer D = {sway_move.distance:g} m: free and sway-limited to "
                 + ", ".join(f"{d:g}" for d in _SWAY_LIMITS_DEG) + " deg")
    limited = {"free": solved(sway_move)}
    for degrees in _SWAY_LIMITS_DEG:
        limited[f"sway <= {degrees:g} deg"] = solved(sway_move,
                                                       sway_limit=math.radians(degrees))
    rows = []
    for group, results in (("swinging start", swinging), ("sway limit", limited)):
        for label, result in results.items():
            _record_transfer(run, "posed transfer", result, 150, f"{group}: {label}")
            _, states = exact_response(result, 64)
            check = result.global_check or {}
            rows.append({"group": group, "move": label, "time_s": result.final_time,
                         "certified": result.certified, "global_check": check.get("passed"),
                         "largest_sway_deg": math.degrees(float(np.max(np.abs(states[2])))),
                         "sway_limit_deg": result.as_dict()["sway_limit_deg"],
                         "structure": result.sequence})
    figures = [_save(plot_posed_moves(swinging, title=(
        f"D = {move.distance:g} m, l = {move.rope_length:g} m: from rest and from a "
        f"{phi0:g} deg swing ({rate0:g} deg/s)")), run.out / "posed_swinging_start.png"),
        _save(plot_posed_moves(limited, sway_limits=True, title=(
            f"D = {sway_move.distance:g} m, l = {sway_move.rope_length:g} m: free "
            "and sway-limited")), run.out / "posed_sway_limit.png")]
    return Part({"swinging_start": dict(zip(("position_m", "speed_m_s", "sway_angle_deg",
                                              "sway_rate_deg_s"), _SWINGING_START,
                                             strict=True)),
                 "sway_move": spec_entries(sway_move),
                 "table": rows}, figures)


def _posed_text(part: Part, run: ReportRun) -> str:
    rows = part.data["table"]
    columns = [("group", "case"), ("move", "move"), ("time_s", "time (s)"),
               ("certified", "certified"), ("global_check", "global check"),
               ("largest_sway_deg", "largest sway, exact (deg)"),
               ("sway_limit_deg", "limit (deg)"), ("structure", "structure")]
    return "\n\n".join([
        "Every problem starts from a measured state and may limit the sway on the way: both "
        "are posed once in the shared pipeline (`crane_ocp.problems.pipeline.Pose`). From a "
        "moving or swinging state the global check solves its LP from the same state, with the "
        "target as an equality; the sway limit is a state bound of order 2, whose touch points "
        "and boundary arcs the structure refinement resolves and the certificate checks (the LP "
        "check knows no sway limit). The largest sway is the plan's exact re-simulation from its "
        "own initial state (64 points per arc). CLI: `crane-ocp transfer --initial-position M "
        "--initial-speed M_S --initial-sway-deg DEG --initial-sway-rate-deg-s DEG_S` and "
        "`--max-sway-deg DEG`.",
        _markdown(rows, columns, 6),
        *(f"![{f.stem}]({f.name})" for f in part.figures)]) + "\n"


#: The closed-loop Monte Carlo: samples of the full and the quick report (the quick one also
#: re-plans less often), on the issue's move (D = 50 m, l = 20 m +-10 %, 3 m/s, 1 m/s^2).
_CLOSED_LOOP_SAMPLES = (40, 2)


def _closed_loop(run: ReportRun) -> Part:
    from crane_ocp.closed_loop import ClosedLoopSpec, closed_loop
    from crane_ocp.plots.closed_loop import plot_closed_loop_boxes, plot_closed_loop_run
    from crane_ocp.sweep import default_workers

    samples = _CLOSED_LOOP_SAMPLES[1 if run.quick else 0]
    spec = ClosedLoopSpec(samples=samples, replan_every=20 if run.quick else 10)
    run.progress(f"closed loop: Monte Carlo of {samples} samples, every plan")
    result = closed_loop(spec, workers=min(default_workers(), samples), export_sample=0)
    boxes, trace = run.out / "closed_loop_boxes.png", run.out / "closed_loop_run.png"
    plot_closed_loop_boxes(result, path=boxes)
    plot_closed_loop_run(result, path=trace)
    return Part(result.as_dict(), [boxes, trace], {"result": result})


def _closed_loop_text(part: Part, run: ReportRun) -> str:
    data = part.data
    rows = []
    for name, item in data["plans"].items():
        t, sway = item["time_s"], item["residual_sway_deg"]
        rows.append({"plan": name, "time": "never" if t["median"] is None else t["median"],
                     "p95": "never" if t["p95"] is None else t["p95"],
                     "sway": sway["median"], "sway_p95": sway["p95"], "sway_max": sway["max"],
                     "error": 1e3 * item["load_position_error_m"]["p95"]})
    columns = [("plan", "plan"), ("time", "time median (s)"), ("p95", "time p95 (s)"),
               ("sway", "sway median (deg)"), ("sway_p95", "sway p95 (deg)"),
               ("sway_max", "sway max (deg)"), ("error", "load error p95 (mm)")]
    closed = data["plans"]["closed-loop"]
    ms = closed["replan_ms"]
    timing = ("" if ms["median"] is None else
              f" Re-plans took {ms['median']:.2f} ms median, {ms['p99']:.2f} ms p99 and "
              f"{ms['max']:.2f} ms at most, measured in the loop; {closed['fallbacks']} of "
              f"{closed['replans']} re-plans fell back (the warm path cannot certify a plan "
              "from the move's last arcs, '+ 0* -', which leave no free parameter for the "
              "sway; the lane then keeps tracking its last valid plan with the LQR).")
    return "\n".join([
        f"The issue's move (D = {data['distance_m']:g} m, l = {data['rope_length_m']:g} m "
        f"+-{100 * data['rope_error']:g} %, drive lag {data['drive_time_constant_s']:g} s "
        f"+-{100 * data['tau_error']:g} %, PLC cycle {data['sample_time_s']:g} s, a "
        f"{data['gust_duration_s']:g} s gust of +-{data['gust_m_s2']:g} m/s^2, a sway sensor "
        f"with {data['sensor_noise_deg']:g} deg noise and {data['sensor_delay_cycles']} "
        f"cycle of delay), {data['samples']} samples with common random numbers: the closed "
        f"loop (an extended Kalman filter on the sway that learns the rope length, the "
        f"certified planner re-planning every {data['replan_every']} cycles at "
        f"{100 * (1 - data['planning_margin']):g} % of the acceleration limit, the LQR on the "
        "deviation and as the terminal regulator), the open-loop plans, and the LQR sway "
        "feedback on the trapezoidal move and on the optimum. Time: until the load stays "
        "within 50 mm of the target and 0.05 deg of the vertical ('never' within the "
        f"simulated tail); nominal optimum {data['nominal_optimum_s']:.3f} s.{timing} CLI: "
        "`crane-ocp closed-loop` (defaults: 200 samples).",
        "",
        _markdown(rows, columns, 4),
        *(f"![{f.stem}]({f.name})" for f in part.figures)]) + "\n"


SECTIONS: tuple[Section, ...] = (
    Section("Table 1 of Hong, Sohn & Lee (1997)", "table1", _table1, _table1_text),
    Section("Switching angles xi and eta over rope length", "angles", _angles, _angles_text),
    Section("Transfers", "transfers", _transfers, _transfers_text),
    Section("The 3D crane of Ban et al. (2005)", "crane3d", _crane3d, _crane3d_text),
    Section("Container-terminal scene: hoisting over the stacks", "terminal.scene", _scene,
            lambda part, run: _below_heading(scene_report_section(
                part.facts["result"], figure=part.figures[0].name))),
    Section("Moves from a measured state, and a sway limit", "posed", _posed, _posed_text),
    Section("Double pendulum: heavy hook and payload", "terminal.double_pendulum",
            _double_pendulum,
            lambda part, run: _below_heading(double_pendulum_report_section(
                part.facts["result"])) + f"\n![double pendulum]({part.figures[0].name})\n"),
    Section(DRIVE_TITLE, "drive",
            lambda run: Part(*drive_example(run.out, quick=run.quick, progress=run.progress)),
            lambda part, run: drive_text(part.facts)),
    Section("Closed loop: re-planning from the estimated state", "closed_loop", _closed_loop,
            _closed_loop_text),
    Section("Solver figures", "solver", lambda run: Part(run.solver_table()), _solver_text))


def write_report(out_dir: str | os.PathLike[str] = "report", *, quick: bool = False,
                 progress: Progress | None = _stderr_progress, intervals: int | None = None,
                 sections: Sequence[Section] | None = None) -> Report:
    """Compute and write the report: each section computed, then all of them rendered under
    their numbered headings.

    Parameters
    ----------
    out_dir : path
        Folder for ``report.md``, ``report.json`` and the figures (created).
    quick : bool
        Fewer rope lengths, sizes and scenarios, smaller N; no transfer while hoisting and
        one 3D move only (under thirty seconds here).
    progress : callable, optional
        Called with a line of text at each step (default: to stderr); ``None`` for silence.
    intervals : int, optional
        Control intervals of the acceleration problems (default 60 quick, 100 full).
    sections : sequence of Section, optional
        The sections, in order (default :data:`SECTIONS`).

    Returns
    -------
    Report
    """
    start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = ReportRun(out, quick, intervals or (60 if quick else 100),
                    progress or (lambda message: None))
    chosen = SECTIONS if sections is None else tuple(sections)
    data: dict[str, Any] = {"quick": quick}
    parts = []
    for section in chosen:
        part = section.compute(run)
        *parents, key = section.key.split(".")
        target = data
        for name in parents:
            target = target.setdefault(name, {})
        target[key] = part.data
        parts.append(part)
    text = [
        "# crane_ocp report\n\n",
        "Hong, Sohn & Lee (1997) and Ban et al. (2005) reproduced and checked, with the "
        f"numerical optimum beside them. Every number below was computed in this run "
        f"({'quick' if quick else 'full'} mode, g = {GRAVITY} m/s^2, SI units, angles in "
        "degrees for reading).\n",
        *(f"\n## {number}. {section.title}\n{section.render(part, run)}"
          for number, (section, part) in enumerate(zip(chosen, parts, strict=True), 1))]
    elapsed = time.perf_counter() - start
    failures = run.failures
    data.update(elapsed_s=elapsed, failures=list(failures), machine=machine_description())
    if failures:
        text.append("\n**Failed solves in this run:**\n\n" + "\n".join(
            f"- {f}" for f in failures) + "\n")
    text.append(f"\nThe whole report took {elapsed:.1f} s.\n")
    path = out / "report.md"
    path.write_text("".join(text))
    (out / "report.json").write_text(to_json(data))
    run.progress(f"wrote {path} ({elapsed:.1f} s)")
    return Report(path, data, tuple(f for part in parts for f in part.figures), elapsed)


def headline(data: dict[str, Any], figures_folder: str = "") -> str:
    """The headline results of a report (markdown): Table 1 against the optimum, the
    transfer penalties and the 3D variants, from ``Report.data``.

    Parameters
    ----------
    data : dict
        ``Report.data`` of :func:`write_report`.
    figures_folder : str
        Prefix of the two figure links (e.g. ``"docs/"``); empty for none.
    """
    rows = [e for e in data["table1"] if e["pattern"] in ("bang-bang", "bang-off-bang",
                                                          "stepped-2")]
    lines = [
        _markdown(rows, [("pattern", "Hong et al. Table 1"), ("rope_length_m", "l (m)"),
                         ("paper_time_s", "paper (s)"), ("time_s", "closed form (s)"),
                         ("refined_time_s", "numerical optimum (s)"),
                         ("residual_sway_deg", "residual sway (deg)")], digits=6),
        "\n"]
    transfers = [{**e, "rope_length_m": f"{e['rope_length_m']:g}"}
                 for e in data["transfers"]["table"]
                 if e["move"] in ("optimum", "hong-bang-bang", "zvd", "unshaped")]
    lines.append(_markdown(
        transfers, [("rope_length_m", f"transfer {data['transfers']['distance_m']:g} m, l (m)"),
                    ("move", "move"), ("time_s", "time (s)"),
                    ("penalty_percent", "vs optimum (%)"),
                    ("residual_sway_deg", "residual sway (deg)")], digits=4))
    lines.append("\n")
    lines.append(_markdown(data["crane3d"]["table"],
                           [("move", "3D crane move (x, y, l in m)"), ("variant", "variant"),
                            ("time_s", "time (s)"), ("time_cost_s", "cost (s)"),
                            ("lyapunov_max_violation", "Lyapunov violation")], digits=6))
    if figures_folder:
        lines.append(f"\n![switching angles]({figures_folder}switching_angles.png)\n"
                     f"![transfer at l = 20 m]({figures_folder}transfer_l20m.png)\n")
    return "".join(lines)


_HEADLINE_MARKERS = ("<!-- headline:start -->", "<!-- headline:end -->")


def check_readme(readme: str | os.PathLike[str]) -> str:
    """Return the text of ``readme``, or raise :class:`InvalidParameterError` when it is not a
    readable file with a ``<!-- headline:start -->`` ... ``<!-- headline:end -->`` block
    (checked by ``crane-ocp report --readme`` before the run)."""
    path = Path(readme)
    if not path.is_file():
        raise InvalidParameterError("readme", "must be an existing file", str(path))
    text = path.read_text()
    start, end = _HEADLINE_MARKERS
    if start not in text or end not in text:
        raise InvalidParameterError("readme", f"has no {start} ... {end} block", str(path))
    return text


def update_readme(readme: str | os.PathLike[str], data: dict[str, Any],
                  figures_folder: str) -> None:
    """Replace the block between ``<!-- headline:start -->`` and ``<!-- headline:end -->``
    of ``readme`` with :func:`headline` of ``data``.

    Parameters
    ----------
    readme : str or os.PathLike
        The README file, rewritten in place.
    data : dict
        ``Report.data`` of :func:`write_report`.
    figures_folder : str
        Prefix of the figure links (e.g. ``"docs/"``).
    """
    path = Path(readme)
    text = check_readme(path)
    start, end = _HEADLINE_MARKERS
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    block = (f"{start}\nGenerated by `crane-ocp report --out docs --readme README.md` "
             f"({'quick' if data['quick'] else 'full'} run; the whole report is "
             f"[docs/report.md](docs/report.md)).\n\n{headline(data, figures_folder)}{end}")
    path.write_text(head + block + tail)

