"""Figures of transfers, their baselines, rope-length sensitivity, hoisting and sweeps."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.figure
import numpy as np

from crane_ocp.baselines import SensitivityCurve
from crane_ocp.plots import save_figure
from crane_ocp.sweep import BASELINE_COLUMNS, PATTERN_COLUMNS, SweepResult

if TYPE_CHECKING:  # pragma: no cover
    from crane_ocp.problems.hoisting import HoistingTransferResult
    from crane_ocp.problems.transfer import TransferResult

__all__ = ["plot_transfer", "plot_sensitivity", "plot_hoisting_transfer", "plot_sweep_times",
           "plot_sweep_angles", "write_sweep_figures"]

_STYLES = {"optimum": ("k", "-", 2.0), "robust": ("C3", "-", 1.6),
           "hong-bang-bang": ("C0", "--", 1.2), "hong-bang-off-bang": ("C1", "--", 1.2),
           "hong-trapezoidal": ("C2", "--", 1.2), "unshaped": ("0.5", ":", 1.2),
           "zv": ("C4", "-.", 1.2), "zvd": ("C5", "-.", 1.2)}


def _style(name: str) -> dict[str, Any]:
    color, line, width = _STYLES.get(name, ("C6", "-", 1.0))
    return {"color": color, "ls": line, "lw": width}


def plot_transfer(result: TransferResult, *, baselines: tuple[str, ...] | None = None,
                  title: str = "", path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Acceleration, speed and sway of the optimal transfer beside the recipes.

    Parameters
    ----------
    result : TransferResult
        E.g. :func:`~crane_ocp.problems.transfer.solve_transfer`.
    baselines : tuple of str, optional
        Recipes to draw (default: all available).
    path : str or Path, optional
        Where to save the PNG.
    title : str
        Figure title (empty for none).
    """
    fig = matplotlib.figure.Figure(figsize=(10, 9), layout="constrained")
    ax_u, ax_v, ax_phi, ax_t = fig.subplots(4, 1, gridspec_kw={"height_ratios": [1, 1, 1.2, 1]})
    l = result.rope_length
    responses = result.responses(baselines)
    for name, (profile, t, states) in responses.items():
        style = _style(name)
        label = f"{name} ({profile.total_duration:.2f} s)"
        ax_v.plot(t, states[1], label=label, **style)
        ax_phi.plot(t, np.degrees(states[2]), **style)
        if name in ("optimum", "robust"):
            edges = profile.boundaries
            ax_u.step(np.append(edges[:-1], edges[-1]), np.append(profile.values[0],
                      profile.values[0, -1]), where="post", label=name, **style)
    # The optimum on the nonlinear pendulum.
    trajectory = result.nonlinear_response()
    ax_phi.plot(trajectory.time, np.degrees(trajectory.state("sway_angle")), color="k",
                ls=":", lw=1.0, label="optimum, nonlinear pendulum")
    ax_u.set_ylabel("acceleration [m/s^2]")
    ax_v.set_ylabel("speed [m/s]")
    ax_phi.set_ylabel("sway angle [deg]")
    ax_phi.set_xlabel("time [s]")
    ax_v.legend(fontsize=7, ncol=2, loc="lower center")
    ax_u.legend(fontsize=7)
    ax_phi.legend(fontsize=7)
    for ax in (ax_u, ax_v, ax_phi):
        for ts in result.switch_times:
            ax.axvline(ts, color="k", lw=0.4, alpha=0.4)
        ax.grid(True, alpha=0.3)
    names = list(responses)
    times = [responses[n][0].total_duration for n in names]
    bars = ax_t.barh(names, times, color=[_style(n)["color"] for n in names])
    for bar, value in zip(bars, times, strict=True):
        penalty = 100.0 * (value / result.final_time - 1.0)
        ax_t.text(value, bar.get_y() + bar.get_height() / 2, f" {value:.2f} s ({penalty:+.1f} %)",
                  va="center", fontsize=7)
    ax_t.set_xlabel("move time [s]")
    ax_t.set_xlim(0, 1.25 * max(times))
    ax_t.invert_yaxis()
    fig.suptitle(title or f"Transfer D = {result.distance:g} m, l = {l:g} m, "
                 f"vmax = {result.max_speed:g} m/s, a_max = {result.max_acceleration:g} m/s^2")
    return save_figure(fig, path)


def plot_sensitivity(curves: Mapping[str, SensitivityCurve], *,
                     rope_length_error: float | None = None, title: str = "",
                     path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Residual sway against the true/design rope length (the shapers' sensitivity plot).

    Parameters
    ----------
    curves : mapping of str to SensitivityCurve
        E.g. :meth:`TransferResult.sensitivity`.
    rope_length_error : float, optional
        Shade ``+-`` this relative error.
    title : str
        Figure title (empty for none).
    path : str or Path, optional
        Where to save the PNG.
    """
    fig = matplotlib.figure.Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    for name, curve in curves.items():
        ax.plot(1.0 + curve.relative_errors, np.degrees(curve.residual_sway), label=name,
                **_style(name))
    if rope_length_error:
        ax.axvspan(1 - rope_length_error, 1 + rope_length_error, color="0.9", zorder=0)
    ax.set_xlabel("true rope length / design rope length")
    ax.set_ylabel("residual sway amplitude [deg]")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title(title or "Sensitivity to the rope length (linear pendulum, exact)")
    return save_figure(fig, path)


def plot_hoisting_transfer(result: HoistingTransferResult, *, title: str = "",
                           path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Inputs, speed, rope length and sway of the time-optimal transfer while hoisting.

    Parameters
    ----------
    result : HoistingTransferResult
        E.g. :func:`~crane_ocp.problems.hoisting.solve_hoisting_transfer`.
    title : str
        Figure title (empty for none).
    path : str or Path, optional
        Where to save the PNG.
    """
    solution = result.solution
    fig = matplotlib.figure.Figure(figsize=(9, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    t, states, inputs = solution.dense(10)
    model = solution.model
    for name, ax in (("acceleration", axes[0]), ("hoist_acceleration", axes[0])):
        ts, values = solution.sample(name, grid="control")
        ax.step(np.append(ts, solution.final_time), np.append(values, values[-1]), where="post",
                label=name)
    axes[0].set_ylabel("inputs [m/s^2]")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, states[model.state_index("speed")], label="trolley speed")
    axes[1].plot(t, states[model.state_index("rope_speed")], label="rope speed")
    axes[1].set_ylabel("speed [m/s]")
    axes[1].legend(fontsize=8)
    axes[2].plot(t, states[model.state_index("rope_length")])
    axes[2].set_ylabel("rope length [m]")
    axes[3].plot(t, np.degrees(states[model.state_index("sway_angle")]))
    axes[3].set_ylabel("sway angle [deg]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or f"Transfer {result.distance:g} m while hoisting "
                 f"{result.initial_rope_length:g} m -> {result.final_rope_length:g} m: "
                 f"{result.final_time:.3f} s")
    return save_figure(fig, path)


def _sweep_grid(result: SweepResult, panels: int, width: float) -> tuple[
        matplotlib.figure.Figure, np.ndarray, list[tuple[float, float, np.ndarray, np.ndarray]]]:
    """A row of ``panels`` axes per ``(vmax, a_max)`` of the sweep, ``width`` inches wide; per
    row ``vmax``, ``a_max``, the case indices by rope length and those rope lengths (m)."""
    speeds, accels = result.column("max_speed"), result.column("max_acceleration")
    length = result.column("rope_length")
    groups = []
    for v, a in dict.fromkeys(zip(speeds.tolist(), accels.tolist(), strict=True)):
        index = np.flatnonzero((speeds == v) & (accels == a))
        order = index[np.argsort(length[index])]
        groups.append((v, a, order, length[order]))
    fig = matplotlib.figure.Figure(figsize=(width, 3.8 * len(groups)), layout="constrained")
    return fig, np.atleast_2d(fig.subplots(len(groups), panels, squeeze=False)), groups


def plot_sweep_times(result: SweepResult, *, path: str | Path | None = None
                     ) -> matplotlib.figure.Figure:
    """Acceleration and transfer times against rope length: patterns, recipes, optima.

    Parameters
    ----------
    result : SweepResult
        E.g. :func:`~crane_ocp.sweep.sweep`.
    path : str or Path, optional
        Where to save the PNG.
    """
    panels = [p for p in ("acceleration", "transfer") if getattr(result.settings, p)]
    fig, axes, groups = _sweep_grid(result, len(panels), 6 * len(panels))
    for row, (v, a, order, x) in enumerate(groups):
        for col, panel in enumerate(panels):
            ax = axes[row, col]
            if panel == "acceleration":
                for i, column in enumerate(PATTERN_COLUMNS):
                    ax.plot(x, result.column(f"accel_{column}_s")[order], color=f"C{i}",
                            ls="--", label=f"{column} (closed form)")
                for mode, marker in (("bang_bang", "o"), ("bang_off_bang", "s")):
                    ax.plot(x, result.column(f"accel_optimum_{mode}_s")[order], "k" + marker,
                            ms=4, mfc="none", label=f"optimum {mode} (numerical)")
                ax.set_ylabel("acceleration time [s]")
            else:
                for i, (column, name) in enumerate(BASELINE_COLUMNS.items()):
                    ax.plot(x, result.column(f"transfer_{column}_s")[order], color=f"C{i}",
                            ls="--", label=name)
                ax.plot(x, result.column("transfer_optimum_s")[order], "k-o", ms=3,
                        label="time-optimal transfer")
                ax.set_ylabel(f"transfer time, D = {result.settings.distance:g} m [s]")
            ax.set_xlabel("rope length [m]")
            ax.set_title(f"vmax = {v:g} m/s, a_max = {a:g} m/s^2", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
    return save_figure(fig, path)


def plot_sweep_angles(result: SweepResult, *, path: str | Path | None = None
                      ) -> matplotlib.figure.Figure:
    """xi and eta against rope length: closed forms (20)-(24) against the refined optima.

    Parameters
    ----------
    result, path
        As for :func:`plot_sweep_times`.
    """
    fig, axes, groups = _sweep_grid(result, 2, 11)
    for row, (v, a, order, x) in enumerate(groups):
        for col, mode in enumerate(("bang_bang", "bang_off_bang")):
            ax = axes[row, col]
            for angle, color in (("xi", "C0"), ("eta", "C3")):
                closed = result.column(f"{angle}_{mode}_closed")[order]
                numeric = result.column(f"{angle}_{mode}_numeric")[order]
                ax.plot(x, np.degrees(closed), color=color, label=f"{angle} closed form")
                ax.plot(x, np.degrees(numeric), "o", color=color, mfc="none", ms=5,
                        label=f"{angle} numerical (refined)")
            ax.set_xlabel("rope length [m]")
            ax.set_ylabel("angle [deg]")
            ax.set_title(f"{mode.replace('_', '-')}, vmax = {v:g} m/s, a_max = {a:g} m/s^2",
                         fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    return save_figure(fig, path)


def write_sweep_figures(result: SweepResult, directory: str | Path, *,
                        stem: str = "sweep") -> dict[str, Path]:
    """Save ``<stem>_times.png`` (:func:`plot_sweep_times`) and, when the acceleration
    problem was swept, ``<stem>_angles.png`` (:func:`plot_sweep_angles`) into ``directory``.

    Parameters
    ----------
    result : SweepResult
        E.g. :func:`~crane_ocp.sweep.sweep`.
    directory : str or Path
        Folder to write into (created if needed).
    stem : str
        File name stem.

    Returns
    -------
    dict of str to Path
        ``"times"`` and (with the acceleration problem) ``"angles"``.
    """
    directory = Path(directory)
    out = {"times": directory / f"{stem}_times.png"}
    plot_sweep_times(result, path=out["times"])
    if result.settings.acceleration:
        out["angles"] = directory / f"{stem}_angles.png"
        plot_sweep_angles(result, path=out["angles"])
    return out
