"""Figures of the velocity patterns: speed and sway versus time, and the phase plane (angles
shown in degrees; the API computes in rad)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import cast

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from crane_ocp.errors import InvalidParameterError, require_positive
from crane_ocp.models import GRAVITY
from crane_ocp.patterns import ConstantRopePattern, DoubleStage, VelocityPattern
from crane_ocp.plots import save_figure
from crane_ocp.simulate import PiecewiseConstant
from crane_ocp.table1 import phase_arcs, sway_history, table1_patterns

__all__ = ["velocity_patterns_figure", "phase_plane_figure", "sway_history"]

PathLike = str | os.PathLike[str]
_LINE_STYLES = ("-", "--", "-.", ":")


def _label(pattern: VelocityPattern) -> str:
    if isinstance(pattern, DoubleStage):
        return f"{pattern.name} ({pattern.reading})"
    return pattern.name


def velocity_patterns_figure(patterns: Sequence[VelocityPattern] | None = None, *,
                             path: PathLike | None = None) -> Figure:
    """Speed and sway angle versus time of velocity patterns, side by side.

    One column per rope length (constant-rope patterns) plus one for the hoisting patterns;
    top row speed (m/s), bottom row sway angle (deg) through the acceleration and a cruise
    after it, so that residual sway shows.

    Parameters
    ----------
    patterns : sequence of VelocityPattern, optional
        Defaults to the patterns of Table 1 (:func:`crane_ocp.table1.table1_patterns`).
    path : str or path-like, optional
        Where to save the figure (format from the extension).
    """
    if patterns is None:
        patterns = table1_patterns()
    groups: dict[str, list[VelocityPattern]] = {}
    for pattern in patterns:
        if isinstance(pattern, ConstantRopePattern):
            key = f"rope length {pattern.rope_length:g} m"
        elif isinstance(pattern, DoubleStage):
            key = (
                f"hoisting {pattern.initial_rope_length:g} m -> {pattern.final_rope_length:g} m "
                f"at {pattern.hoist_speed:g} m/s")
        else:
            raise InvalidParameterError("patterns", "must hold VelocityPattern objects", pattern)
        groups.setdefault(key, []).append(pattern)
    if not groups:
        raise InvalidParameterError("patterns", "must hold at least one pattern", patterns)

    figure = Figure(figsize=(5.2 * len(groups), 6.4))
    axes = figure.subplots(2, len(groups), sharex="col", squeeze=False)
    for column, (title, members) in enumerate(groups.items()):
        end = 1.6 * max(p.acceleration_time for p in members)
        speed_axis, sway_axis = axes[0, column], axes[1, column]
        for index, pattern in enumerate(members):
            # Later lines are wider and drawn below the earlier ones, so that coinciding
            # patterns (stepped #1 and bang-off-bang) both show.
            style = {"label": _label(pattern), "linestyle": _LINE_STYLES[index % len(_LINE_STYLES)],
                     "linewidth": 1.4 + 0.6 * index, "zorder": 10 - index}
            time, angle = sway_history(pattern, end)
            speed_axis.plot(time, pattern.speed(time), **style)
            sway_axis.plot(time, np.degrees(angle), **style)
        speed_axis.set_title(title)
        speed_axis.set_ylabel("trolley speed (m/s)")
        sway_axis.set_ylabel("sway angle (deg)")
        sway_axis.set_xlabel("time (s)")
        for axis in (speed_axis, sway_axis):
            axis.grid(True, alpha=0.3)
        speed_axis.legend(fontsize="small", loc="lower right")
    figure.suptitle("Velocity patterns of Hong, Sohn & Lee (1997): acceleration, then cruise")
    figure.tight_layout()
    return save_figure(figure, path)


def phase_plane_figure(pattern: ConstantRopePattern | PiecewiseConstant, *,
                       rope_length: float | None = None, gravity: float = GRAVITY,
                       path: PathLike | None = None, ax: Axes | None = None,
                       samples_per_arc: int = 200) -> Figure:
    """Phase plane ``phi`` versus ``phi'/w`` of an acceleration profile (Fig. 6 and Fig. 7),
    from :func:`crane_ocp.table1.phase_arcs`.

    On each arc of constant acceleration u the state turns clockwise on a circle about the
    arc centre ``(phi_c, 0)``, ``phi_c = -u/g`` (eq. (19)); the centres are marked with
    crosses, the switching points with dots. A sway-free profile ends at the origin.

    Parameters
    ----------
    pattern : ConstantRopePattern or PiecewiseConstant
        A constant-rope pattern, or any trolley acceleration profile (m/s^2).
    rope_length : float, optional
        l (m); required for a bare profile, taken from a pattern otherwise.
    gravity : float
        g (m/s^2) for a bare profile.
    path : str or path-like, optional
        Where to save the figure.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    samples_per_arc : int
        Points drawn on each arc.
    """
    if isinstance(pattern, ConstantRopePattern):
        profile, length, g = pattern.profile, pattern.rope_length, pattern.gravity
        title = f"{pattern.name}, l = {length:g} m"
    elif isinstance(pattern, PiecewiseConstant):
        if rope_length is None:
            raise InvalidParameterError("rope_length", "is required with a bare profile", None)
        profile = pattern
        length = require_positive("rope_length", rope_length)
        g = require_positive("gravity", gravity)
        title = f"profile, l = {length:g} m"
    else:
        raise InvalidParameterError(
            "pattern", "must be a constant-rope pattern or a PiecewiseConstant", type(pattern))
    omega = math.sqrt(g / length)
    if ax is None:
        figure = Figure(figsize=(6.0, 5.6))
        ax = figure.subplots()
    else:
        figure = cast(Figure, ax.figure)  # an Axes of a Figure (not of a SubFigure)
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    centres_seen: dict[float, str] = {}
    for arc, level, _, states in phase_arcs(profile, length, g, samples_per_arc):
        colour = centres_seen.setdefault(level, colours[len(centres_seen) % len(colours)])
        ax.plot(np.degrees(states[2]), np.degrees(states[3] / omega), color=colour,
                label=f"arc {arc + 1}: u = {level:+.3g} m/s^2")
        ax.plot(np.degrees(states[2, -1]), np.degrees(states[3, -1] / omega), "o", color=colour)
    for level, colour in centres_seen.items():
        ax.plot(np.degrees(-level / g), 0.0, "x", color=colour, markersize=10, mew=2)
        ax.annotate(f"centre -u/g\n(u = {level:+.3g})", (np.degrees(-level / g), 0.0),
                    textcoords="offset points", xytext=(4, 6), fontsize="x-small", color=colour)
    ax.plot(0.0, 0.0, "ks", markersize=5, label="origin (rest, no sway)")
    ax.axhline(0.0, color="0.7", linewidth=0.8)
    ax.axvline(0.0, color="0.7", linewidth=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("sway angle phi (deg)")
    ax.set_ylabel("phi' / w (deg)")
    ax.set_title(f"Phase plane: {title}")
    ax.legend(fontsize="x-small", loc="best")
    ax.grid(True, alpha=0.3)
    return save_figure(figure, path)
