"""Figures of the double-pendulum transfer: acceleration and both angles for each plan."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.figure
import numpy as np

from crane_ocp.plots import save_figure

if TYPE_CHECKING:  # pragma: no cover
    from crane_ocp.problems.double_pendulum import DoublePendulumResult

__all__ = ["plot_double_pendulum"]

_STYLES = {"optimum": ("k", "-", 2.0), "zv-two-mode": ("C4", "-.", 1.3),
           "zv-single-mode": ("C1", "--", 1.2), "hong-bang-bang": ("C0", "--", 1.2),
           "hong-bang-off-bang": ("C2", ":", 1.2), "hong-trapezoidal": ("C5", ":", 1.2),
           "unshaped": ("0.5", ":", 1.2)}


def _style(name: str) -> dict[str, Any]:
    color, line, width = _STYLES.get(name, ("C6", "-", 1.0))
    return {"color": color, "ls": line, "lw": width}


def plot_double_pendulum(result: DoublePendulumResult, *, plans: tuple[str, ...] | None = None,
                         after_s: float = 10.0, title: str = "",
                         path: str | Path | None = None) -> matplotlib.figure.Figure:
    """Trolley acceleration, hook angle and payload angle over time for every plan.

    The angles come from the exact modal propagation of the linearised model and continue
    ``after_s`` seconds after each move, so the residual swing shows.

    Parameters
    ----------
    result : DoublePendulumResult
        E.g. :func:`~crane_ocp.problems.double_pendulum.solve_double_pendulum`.
    plans : tuple of str, optional
        Baselines to draw (default: all available).
    after_s : float
        Seconds drawn after the end of each move.
    title : str
        Figure title (empty for none).
    path : str or Path, optional
        Where to save the figure.
    """
    from crane_ocp.problems.double_pendulum import (
        DoublePendulumBaseline,
        propagate_double_pendulum,
    )

    profiles = {"optimum": result.profile}
    for name, item in result.baselines.items():
        if isinstance(item, DoublePendulumBaseline) and (plans is None or name in plans):
            profiles[name] = item.profile
    fig = matplotlib.figure.Figure(figsize=(10, 8), layout="constrained")
    ax_u, ax_1, ax_2 = fig.subplots(3, 1, sharex=True)
    for name, profile in profiles.items():
        end = profile.total_duration
        t = np.linspace(0.0, end + after_s, 1500)
        states = propagate_double_pendulum(profile, result.spec, times=t)
        u = np.where(t < end, profile(np.minimum(t, np.nextafter(end, 0.0)))[0], 0.0)
        label = f"{name} ({end:.2f} s)"
        ax_u.step(t, u, where="post", label=label, **_style(name))
        ax_1.plot(t, np.degrees(states[2]), label=label, **_style(name))
        ax_2.plot(t, np.degrees(states[4]), label=label, **_style(name))
    ax_u.set_ylabel("trolley acc. (m/s$^2$)")
    ax_1.set_ylabel("hook angle (deg)")
    ax_2.set_ylabel("payload angle (deg)")
    ax_2.set_xlabel("time (s)")
    ax_u.legend(fontsize=7, ncol=2)
    for ax in (ax_u, ax_1, ax_2):
        ax.grid(alpha=0.3)
    spec = result.spec
    fig.suptitle(title or f"double pendulum: l1 = {spec.rope_length:g} m, l2 = "
                 f"{spec.rigging_length:g} m, m2/m1 = {spec.mass_ratio:g}, D = "
                 f"{spec.distance:g} m")
    return save_figure(fig, path)
