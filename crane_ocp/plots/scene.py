"""Figures of container-terminal scenes: the load path over the stacks and the inputs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.figure
import matplotlib.patches

from crane_ocp.plots import save_figure

if TYPE_CHECKING:  # pragma: no cover
    from crane_ocp.problems.scene import SceneResult

__all__ = ["plot_scene"]

_STYLES = {"optimum": ("k", "-", 2.0), "sequential": ("C0", "--", 1.4),
           "overlapped": ("C1", "-.", 1.4)}


def _style(name: str) -> dict[str, Any]:
    color, line, width = _STYLES.get(name, ("C2", ":", 1.2))
    return {"color": color, "ls": line, "lw": width}


def plot_scene(result: SceneResult, *, title: str = "",
               path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Load path over the stacks (with the clearance band) and both inputs over time.

    Every plan is drawn from its dense re-simulation on the nonlinear hoisting model.

    Parameters
    ----------
    result : SceneResult
        E.g. :func:`~crane_ocp.problems.scene.solve_scene`.
    title : str
        Figure title (empty for none).
    path : str or Path, optional
        Where to save the figure.
    """
    scene = result.scene
    fig = matplotlib.figure.Figure(figsize=(10, 9), layout="constrained")
    ax_path, ax_u, ax_h, ax_l = fig.subplots(4, 1, gridspec_kw={"height_ratios":
                                                                   [2.2, 1, 1, 1]})
    for ob in scene.obstacles:
        ax_path.add_patch(matplotlib.patches.Rectangle(
            (ob.from_m, 0.0), ob.to_m - ob.from_m, ob.height_m, facecolor="0.75",
            edgecolor="0.3"))
        ax_path.add_patch(matplotlib.patches.Rectangle(
            (ob.from_m, ob.height_m), ob.to_m - ob.from_m, scene.clearance_m,
            facecolor="none", edgecolor="C3", hatch="///", lw=0.6))
    ax_path.axhline(scene.rail_height_m, color="0.2", lw=2.5)
    ax_path.axhline(0.0, color="0.2", lw=1.0)
    plans = {"optimum": (result.profile, result.dense, result.load_x, result.load_height),
             **{name: (b.profile, b.trajectory, b.load_x, b.load_height)
                for name, b in result.baselines.items()}}
    for name, (profile, traj, lx, ly) in plans.items():
        label = f"{name} ({profile.total_duration:.2f} s)"
        ax_path.plot(lx, ly, label=label, **_style(name))
        edges = profile.boundaries
        ax_u.stairs(profile.values[0], edges, label=label, **_style(name))
        ax_h.stairs(profile.values[1], edges, label=label, **_style(name))
        ax_l.plot(traj.time, traj.state("rope_length"), label=label, **_style(name))
    ax_path.set_xlabel("load x (m)")
    ax_path.set_ylim(-0.5, scene.rail_height_m + 1.0)
    ax_path.legend(fontsize=8, loc="lower center")
    ax_l.set_xlabel("time (s)")
    for ax, label in zip((ax_path, ax_u, ax_h, ax_l), ("load height (m)",
                         "trolley acc. (m/s$^2$)", "rope acc. (m/s$^2$)", "rope (m)"),
                         strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    clearance = result.min_clearance
    fig.suptitle(title or (f"scene: optimum {result.final_time:.2f} s, min clearance "
                           + ("-" if clearance is None else f"{clearance:.4f} m")
                           + f" (required {scene.clearance_m:g} m, hatched band)"))
    return save_figure(fig, path)
