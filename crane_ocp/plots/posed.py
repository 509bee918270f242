"""Figures of moves posed beyond rest: from a measured (swinging, moving) state, and with a
sway limit. Each curve is the plan re-simulated exactly from its own initial state
(:func:`crane_ocp.checks.pendulum_states`, sin/cos), not the solver's grid."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.figure
import numpy as np

from crane_ocp.checks import pendulum_states
from crane_ocp.global_check import LinearMove
from crane_ocp.plots import save_figure

if TYPE_CHECKING:  # pragma: no cover
    from crane_ocp.problems.transfer import TransferResult

__all__ = ["exact_response", "plot_posed_moves"]


def exact_response(result: TransferResult, points_per_arc: int = 40
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and states ``[position, speed, sway_angle, sway_rate]`` of a transfer's plan,
    propagated exactly from its initial state.

    Parameters
    ----------
    result : TransferResult
        A solved transfer (from rest or a measured state).
    points_per_arc : int
        Points inside every arc.
    """
    profile = result.profile
    durations = np.asarray(profile.durations)
    start = [result.initial_state[name] for name in LinearMove.STATES]
    states = pendulum_states(durations, np.asarray(profile.values).ravel(), result.rope_length,
                             result.gravity, start, points_per_arc=points_per_arc)
    inner = (np.arange(1, points_per_arc + 2) / (points_per_arc + 1))
    ends = np.concatenate([[0.0], np.cumsum(durations)])
    times = np.concatenate([[0.0], *[a + (b - a) * inner for a, b in zip(ends[:-1], ends[1:],
                                                                          strict=True)]])
    return times, states


def plot_posed_moves(results: Mapping[str, TransferResult], *, sway_limits: bool = False,
                     title: str = "", path: str | Path | None = None
                     ) -> matplotlib.figure.Figure:
    """Position, speed and sway of transfers beside each other (e.g. from rest and from a
    swinging start, or free and sway-limited), each with its time in the legend.

    Parameters
    ----------
    results : mapping of str to TransferResult
        Label to plan.
    sway_limits : bool
        Draw each plan's sway limit (:attr:`~crane_ocp.results.RefinedResult.sway_limit`) as
        dashed lines in its colour.
    title : str
        Figure title (empty for none).
    path : str or Path, optional
        Where to save the PNG.
    """
    fig = matplotlib.figure.Figure(figsize=(10, 8), layout="constrained")
    ax_x, ax_v, ax_phi = fig.subplots(3, 1, sharex=True)
    for k, (label, result) in enumerate(results.items()):
        color = f"C{k}"
        t, states = exact_response(result)
        name = f"{label} ({result.final_time:.3f} s{'' if result.certified else ', not certified'})"
        ax_x.plot(t, states[0], color=color, label=name)
        ax_v.plot(t, states[1], color=color)
        ax_phi.plot(t, np.degrees(states[2]), color=color)
        limit = result.sway_limit
        if sway_limits and limit is not None:
            for sign in (-1.0, 1.0):
                ax_phi.axhline(sign * math.degrees(limit), color=color, ls="--", lw=0.8)
    ax_x.axhline(next(iter(results.values())).distance, color="0.6", ls=":", lw=0.8)
    ax_x.set_ylabel("position (m)")
    ax_v.set_ylabel("speed (m/s)")
    ax_phi.set_ylabel("sway angle (deg)")
    ax_phi.set_xlabel("time (s)")
    ax_x.legend(loc="lower right", fontsize=8)
    for ax in (ax_x, ax_v, ax_phi):
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
