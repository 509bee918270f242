"""Figures of the 3D crane of Ban et al. (2005): Fig. 3/4 responses and the Lyapunov function.

Every function takes a :class:`~crane_ocp.studies.ban_simulation.BanSimulation`, returns the
:class:`matplotlib.figure.Figure` and saves it when given a path. Angles are plotted in
degrees, everything else in SI units.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from crane_ocp.errors import InvalidParameterError
from crane_ocp.plots import save_figure
from crane_ocp.studies.ban_simulation import BanRun, BanSimulation

__all__ = ["response_figure", "lyapunov_figure", "summary_figure"]

_STYLE = {
    False: {"color": "tab:red", "label": "raw voltages (Fig. 3)"},
    True: {"color": "tab:blue", "label": "limited by (33)-(35) (Fig. 4)"},
}
_PANELS = (
    ("trolley_position", "(a) Position of trolley", "x (m)"),
    ("girder_position", "(b) Position of girder", "y (m)"),
    ("rope_length", "(c) Length of rope", "l (m)"),
)


def _runs(result: BanSimulation, spherical: bool) -> list[tuple[BanRun, dict, bool]]:
    if not isinstance(result, BanSimulation):
        raise InvalidParameterError("result", "must be a BanSimulation", type(result).__name__)
    out = [(result.run(c), _STYLE[c], False) for c in (False, True)]
    if spherical:
        out += [(result.run(c, spherical=True), _STYLE[c], True) for c in (False, True)]
    return out


def _draw_response(axes: np.ndarray, result: BanSimulation, spherical: bool) -> None:
    for run, style, is_spherical in _runs(result, spherical):
        line = {"color": style["color"], "linewidth": 1.0 if is_spherical else 1.6,
                "linestyle": ":" if is_spherical else "-",
                "label": style["label"] + (", spherical model" if is_spherical else "")}
        for axis, (state, _, _) in zip(axes[:3], _PANELS, strict=True):
            axis.plot(run.time, run.trajectory.state(state), **line)
        axes[3].plot(run.time, np.degrees(run.swing), **line)
    for axis, (_, title, unit) in zip(axes[:3], _PANELS, strict=True):
        axis.set_title(title)
        axis.set_ylabel(unit)
    axes[3].set_title("(d) Swing angle of object")
    axes[3].set_ylabel("theta (deg)")
    for axis in axes[:4]:
        axis.set_xlabel("time (s)")
        axis.grid(True, alpha=0.3)


def _draw_lyapunov(axis: Axes, result: BanSimulation) -> None:
    for run, style, _ in _runs(result, False):
        axis.plot(run.time, run.lyapunov.value, color=style["color"], label=style["label"])
    axis.set_title("Lyapunov function V (28), a = b = c = 1")
    axis.set_xlabel("time (s)")
    axis.set_ylabel("V (m^2/s^2)")
    axis.grid(True, alpha=0.3)


def response_figure(
    result: BanSimulation,
    path: str | os.PathLike[str] | None = None,
    *,
    spherical: bool = False,
) -> Figure:
    """Fig. 3/4: trolley position, girder position, rope length and swing angle against time.

    Raw (Fig. 3) and limited (Fig. 4) voltages on the same axes.

    Parameters
    ----------
    result : BanSimulation
        E.g. :func:`~crane_ocp.studies.ban_simulation.simulate_ban`.
    path : path-like, optional
        Where to save the figure (format from the suffix); ``None`` saves nothing.
    spherical : bool
        Also draw the runs of the spherical model (dotted).

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure = Figure(figsize=(11, 7.5), layout="constrained")
    axes = figure.subplots(2, 2).ravel()
    _draw_response(axes, result, spherical)
    axes[0].legend(fontsize="small")
    figure.suptitle("3D overhead crane, Ban et al. (2005) Fig. 3 and Fig. 4")
    return save_figure(figure, path)


def lyapunov_figure(
    result: BanSimulation, path: str | os.PathLike[str] | None = None
) -> Figure:
    """``V`` (28) against time with raw and with limited voltages.

    Parameters
    ----------
    result, path
        As for :func:`response_figure`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure = Figure(figsize=(7, 4), layout="constrained")
    axis = figure.subplots()
    _draw_lyapunov(axis, result)
    axis.legend(fontsize="small")
    return save_figure(figure, path)


def summary_figure(
    result: BanSimulation,
    path: str | os.PathLike[str] | None = None,
    *,
    spherical: bool = True,
) -> Figure:
    """Fig. 3/4 panels, the motor speeds and ``V`` on one page (used by ``crane-ocp simulate3d``).

    Parameters
    ----------
    result, path
        As for :func:`response_figure`.
    spherical : bool
        Also draw the spherical-model runs in the position and swing panels (dotted).

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure = Figure(figsize=(15, 8), layout="constrained")
    grid = figure.subplots(2, 3)
    axes = np.array([grid[0, 0], grid[0, 1], grid[0, 2], grid[1, 0]])
    _draw_response(axes, result, spherical)
    speeds = grid[1, 1]
    for run, style, _ in _runs(result, False):
        for state, dash in (("trolley_speed", "-"), ("girder_speed", "--"), ("rope_speed", ":")):
            speeds.plot(run.time, run.trajectory.state(state), color=style["color"],
                        linestyle=dash, label=f"{state.replace('_', ' ')}, "
                        + ("limited" if run.constrained else "raw"))
    speeds.set_title("Motor speeds x2, x4, x6")
    speeds.set_xlabel("time (s)")
    speeds.set_ylabel("speed (m/s)")
    speeds.grid(True, alpha=0.3)
    speeds.legend(fontsize="x-small", ncol=2)
    _draw_lyapunov(grid[1, 2], result)
    axes[0].legend(fontsize="small")
    figure.suptitle(
        f"Ban et al. (2005) Fig. 3/4: RK4, h = {result.time_step:g} s, "
        f"{result.limiter} limiter"
    )
    return save_figure(figure, path)
