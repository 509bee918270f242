"""Figures of the closed-loop Monte Carlo: the box plots of every plan, and one closed-loop
run beside the open-loop optimum (sway, trolley speed, re-plan instants, estimated rope)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.figure
import numpy as np

from crane_ocp.plots import save_figure

if TYPE_CHECKING:
    from crane_ocp.closed_loop import ClosedLoopResult

__all__ = ["plot_closed_loop", "plot_closed_loop_boxes", "plot_closed_loop_run"]


def _names(result: ClosedLoopResult) -> list[str]:
    seen: list[str] = []
    for row in result.rows:
        if row["plan"] not in seen:
            seen.append(row["plan"])
    return seen


def plot_closed_loop_boxes(result: ClosedLoopResult, axes: list | None = None, *,
                           path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Box plots (whiskers 5-95 %) of every plan's residual sway (deg) and load position
    error (mm) over the samples.

    Parameters
    ----------
    result : ClosedLoopResult
    axes : list of matplotlib.axes.Axes, optional
        Two axes to draw on (default: a new figure).
    path : str or Path, optional
        Where to save the figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if axes is None:
        figure = matplotlib.figure.Figure(figsize=(10.0, 4.2))
        axes = list(figure.subplots(1, 2))
    else:
        figure = axes[0].figure
    names = _names(result)
    labels = [f"{n}\n{result.plans.times[n]:.2f} s" for n in names]
    for ax, column, scale, unit in ((axes[0], "residual_sway_deg", 1.0, "residual sway (deg)"),
                                    (axes[1], "load_position_error_m", 1e3,
                                     "load position error (mm)")):
        data = [np.maximum(scale * result.column(n, column), 1e-6) for n in names]
        ax.boxplot(data, whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(names) + 1))
        ax.set_xticklabels(labels, fontsize=7, rotation=30)
        ax.set_yscale("log")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3, axis="y")
    axes[0].axhline(0.05, color="k", lw=0.8, ls="--")
    axes[1].axhline(50.0, color="k", lw=0.8, ls="--")
    axes[0].set_title(f"{result.spec.samples} samples (dashed: the targets)", fontsize=9)
    figure.tight_layout()
    return save_figure(figure, path)


def plot_closed_loop_run(result: ClosedLoopResult, axes: list | None = None, *,
                         path: str | Path | None = None) -> matplotlib.figure.Figure:
    """The recorded sample's closed-loop run beside the open-loop optimum on the same
    sample: sway angle, trolley speed (with the re-plan instants) and the estimated rope
    length against the true one.

    Parameters
    ----------
    result : ClosedLoopResult
        Run with a recorded sample (``export_sample``).
    axes : list of matplotlib.axes.Axes, optional
        Three axes to draw on (default: a new figure).
    path : str or Path, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if axes is None:
        figure = matplotlib.figure.Figure(figsize=(9.0, 7.5))
        axes = list(figure.subplots(3, 1, sharex=True))
    else:
        figure = axes[0].figure
    closed = result.recorded.get("closed-loop")
    optimum = result.recorded.get("optimum")
    for name, run, style in (("open-loop optimum", optimum, "C1"),
                             ("closed loop", closed, "C0")):
        if run is None:
            continue
        t = run["time_s"]
        axes[0].plot(t, np.degrees(run["sway_angle_rad"]), style, lw=1.0, label=name)
        axes[1].plot(t, run["trolley_speed_m_s"], style, lw=1.0, label=name)
    if closed is not None:
        t = closed["time_s"]
        instants = t[closed["replanned"] > 0.5]
        axes[1].plot(instants, np.zeros_like(instants), "|", color="C2", ms=6,
                     label=f"re-plans ({instants.size})")
        axes[2].plot(t, closed["estimated_rope_length_m"], "C0", lw=1.0,
                     label="estimated rope length")
        sample = next((r for r in result.rows if r["plan"] == "closed-loop"
                       and r["sample"] == result.recorded_sample), None)
        if sample is not None:
            axes[2].axhline(sample["rope_length_m"], color="k", lw=0.8, ls="--",
                            label="true rope length")
    axes[0].set_ylabel("sway (deg)")
    axes[1].set_ylabel("trolley speed (m/s)")
    axes[2].set_ylabel("rope length (m)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    figure.tight_layout()
    return save_figure(figure, path)


def plot_closed_loop(result: ClosedLoopResult, *,
                     path: str | Path | None = None) -> matplotlib.figure.Figure:
    """``crane-ocp closed-loop --plot``: the box plots of every plan and, when a sample was
    recorded, its closed-loop run beside the open-loop optimum.

    Parameters
    ----------
    result : ClosedLoopResult
    path : str or Path, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not result.recorded:
        return plot_closed_loop_boxes(result, path=path)
    figure = matplotlib.figure.Figure(figsize=(11.0, 11.0))
    grid = figure.add_gridspec(4, 2, height_ratios=[1.3, 1, 1, 1])
    boxes = [figure.add_subplot(grid[0, 0]), figure.add_subplot(grid[0, 1])]
    first = figure.add_subplot(grid[1, :])
    runs = [first, figure.add_subplot(grid[2, :], sharex=first),
            figure.add_subplot(grid[3, :], sharex=first)]
    plot_closed_loop_boxes(result, boxes)
    plot_closed_loop_run(result, runs)
    return save_figure(figure, path)
