"""Figures of numerical optima: inputs, states and switching functions."""

from __future__ import annotations

from pathlib import Path

import matplotlib.figure
import numpy as np

from crane_ocp.plots import save_figure
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement

__all__ = ["plot_refinement"]


def _steps(solution: Solution, name: str) -> tuple[np.ndarray, np.ndarray]:
    t, u = solution.sample(name, grid="control")
    return np.append(t, solution.final_time), np.append(u, u[-1])


def plot_refinement(refinement: Refinement, *, states: tuple[str, ...] = ("speed", "sway_angle"),
                    analytic_switch_times: tuple[float, ...] | None = None, title: str = "",
                    path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Grid and refined inputs, chosen states (dense) and the switching function.

    Parameters
    ----------
    refinement : Refinement
        E.g. :func:`~crane_ocp.structure.refine`.
    states : tuple of str
        States (or model expressions) to draw; angles in rad are drawn in degrees.
    analytic_switch_times : tuple of float, optional
        Closed-form switching times (s), drawn as vertical lines.
    path : str or Path, optional
        Where to save the PNG.
    title : str
        Figure title (empty for none).
    """
    grid, refined = refinement.grid, refinement.solution
    model = refined.model
    rows = model.nu + len(states) + 1
    fig = matplotlib.figure.Figure(figsize=(8, 2.1 * rows), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True)
    for j, name in enumerate(model.input_names):
        ax = axes[j]
        for sol, label, style in ((grid, f"grid N={grid.inputs.shape[1]}", "C0-"),
                                  (refined, "refined", "C3--")):
            t, u = _steps(sol, name)
            ax.step(t, u, style, where="post", label=label)
        ax.set_ylabel(f"{name} [{model.unit(name)}]")
    for i, name in enumerate(states):
        ax = axes[model.nu + i]
        t, v = refined.sample(name, grid="dense")
        unit = model.unit(name)
        scale, shown = (180 / np.pi, "deg") if unit == "rad" else (1.0, unit)
        ax.plot(t, scale * v, "C3-", label="refined (dense)")
        tg, vg = grid.sample(name, grid="node")
        ax.plot(tg, scale * vg, "C0.", ms=3, label="grid nodes")
        ax.set_ylabel(f"{name} [{shown}]")
    ax = axes[-1]
    sigma = refinement.certificate.switching_function
    t_end = refined.time[1:]
    for j, name in enumerate(model.input_names):
        scale = np.max(np.abs(sigma[j])) or 1.0
        ax.plot(t_end, sigma[j] / scale, "o-", ms=3, label=f"sigma[{name}] (normalised)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("switching fn")
    ax.set_xlabel("time [s]")
    for ax in axes:
        for ts in refinement.switch_times:
            ax.axvline(ts, color="C3", lw=0.5, alpha=0.6)
        for ts in analytic_switch_times or ():
            ax.axvline(ts, color="k", ls=":", lw=0.8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
