"""Figures of the time-optimal 3D transfers and of the link to Hong's pendulum problem.

Every function returns a :class:`matplotlib.figure.Figure` and saves it when given a path
(:func:`crane_ocp.plots.save_figure`). Angles are plotted in degrees, everything else in SI
units.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from crane_ocp.errors import InvalidParameterError
from crane_ocp.plots import save_figure
from crane_ocp.problems.crane3d import (
    Crane3DComparison,
    Crane3DResult,
    PendulumLink,
)

__all__ = ["transfer_figure", "link_figure", "link_study_figure"]

_COLOURS = {"unconstrained": "tab:gray", "lyapunov-braking": "tab:blue",
            "lyapunov-consistent": "tab:red"}
_AXES = (("trolley", "trolley_speed", "-"), ("girder", "girder_speed", "--"),
         ("hoist", "rope_speed", ":"))


def _results(result: Crane3DComparison | Crane3DResult | Sequence[Crane3DResult]
             ) -> list[Crane3DResult]:
    if isinstance(result, Crane3DComparison):
        return list(result.results)
    if isinstance(result, Crane3DResult):
        return [result]
    items = list(result)
    if not items or not all(isinstance(r, Crane3DResult) for r in items):
        raise InvalidParameterError("result", "must be a Crane3DComparison, a Crane3DResult "
                                    "or a sequence of Crane3DResult", type(result).__name__)
    return items


def _steps(axis: Axes, durations: np.ndarray, values: np.ndarray, **style: Any) -> None:
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    axis.stairs(values, edges, baseline=None, **style)


def transfer_figure(
    result: Crane3DComparison | Crane3DResult | Sequence[Crane3DResult],
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Voltages, motor speeds, swing angle and ``V`` (28) of one or more transfer variants.

    Panels: (a)-(c) trolley, girder and hoist voltage (V, as applied: projected onto the motor
    constraints); (d) motor speeds (m/s); (e) total swing angle (deg) on (16) (solid) and on
    the spherical model (dotted), including the free period after the transfer; (f)
    ``V = (x2^2 + x4^2 + x6^2)/2`` (m^2/s^2). Dashed vertical lines mark the stage boundary.

    Parameters
    ----------
    result : Crane3DComparison, Crane3DResult or sequence of Crane3DResult
        Solved 3D transfers, e.g. :func:`~crane_ocp.problems.crane3d.compare_crane3d`.
    path : path-like, optional
        Where to save the PNG; ``None`` saves nothing.

    Returns
    -------
    matplotlib.figure.Figure
    """
    results = _results(result)
    figure = Figure(figsize=(15, 8), layout="constrained")
    grid = figure.subplots(2, 3)
    for r in results:
        colour = _COLOURS.get(r.variant, "black")
        label = f"{r.variant} (T = {r.final_time:.4f} s)"
        profile = r.voltages
        for j in range(len(_AXES)):
            _steps(grid[0, j], profile.durations, profile.values[j], color=colour, label=label)
        trajectory, spherical = r.trajectory, r.spherical_trajectory
        for name, state, dash in _AXES:
            grid[1, 0].plot(trajectory.time, trajectory.state(state), color=colour,
                            linestyle=dash, label=f"{name}, {r.variant}")
        swing = r.swing_histories()
        grid[1, 1].plot(trajectory.time, np.degrees(swing["small"]), color=colour,
                        label=f"{r.variant}, (16)")
        grid[1, 1].plot(spherical.time, np.degrees(swing["nonlinear"]), color=colour,
                        linestyle=":", label=f"{r.variant}, spherical")
        grid[1, 2].plot(trajectory.time, r.lyapunov_history(), color=colour, label=r.variant)
        boundary = r.stage_durations[0]
        for axis in grid.ravel():
            axis.axvline(boundary, color=colour, linestyle="--", linewidth=0.8, alpha=0.6)
        grid[1, 1].axvline(r.final_time, color=colour, linestyle="-.", linewidth=0.8, alpha=0.6)
    for j, (name, _, _) in enumerate(_AXES):
        grid[0, j].set_title(f"({'abc'[j]}) {name} voltage")
        grid[0, j].set_ylabel("u (V)")
    grid[0, 0].legend(fontsize="small")
    grid[1, 0].set_title("(d) motor speeds: trolley -, girder --, rope :")
    grid[1, 0].set_ylabel("speed (m/s)")
    grid[1, 1].set_title("(e) swing angle; free swing after the transfer")
    grid[1, 1].set_ylabel("theta (deg)")
    grid[1, 1].legend(fontsize="x-small")
    grid[1, 2].set_title("(f) Lyapunov function V (28), a = b = c = 1")
    grid[1, 2].set_ylabel("V (m^2/s^2)")
    for axis in grid.ravel():
        axis.set_xlabel("time (s)")
        axis.grid(True, alpha=0.3)
    first = results[0].spec
    figure.suptitle(f"3D transfer {first.start} -> {first.target} (x m, y m, l m); dashed: "
                    "stage boundary")
    return save_figure(figure, path)


def _link_curves(link: PendulumLink, refined: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), trolley acceleration (m/s^2) and voltage (V) of the grid or refined solution."""
    solution = link.refined if refined else link.grid
    if solution is None:
        raise InvalidParameterError("link", "has no refined solution", None)
    t, x, u = solution.dense(8)
    model = solution.model
    p = np.repeat(solution.parameters[:, None], t.size, axis=1)
    acceleration = np.asarray(model.function(model.rhs[1])(x, u, p)).ravel()
    return t, acceleration, u[0]


def _link_axes(acceleration_label: str, voltage_label: str) -> tuple[Figure, Axes, Axes]:
    """Acceleration (left) and voltage (right) panels over time, labelled and gridded."""
    figure = Figure(figsize=(12, 4.2), layout="constrained")
    left, right = figure.subplots(1, 2)
    for axis, label in ((left, acceleration_label), (right, voltage_label)):
        axis.set_ylabel(label)
        axis.set_xlabel("time (s)")
        axis.grid(True, alpha=0.3)
    return figure, left, right


def link_figure(link: PendulumLink, path: str | os.PathLike[str] | None = None) -> Figure:
    """Trolley acceleration and voltage of the pendulum link: grid, refined, Hong's switches.

    Parameters
    ----------
    link : PendulumLink
        E.g. :func:`~crane_ocp.problems.crane3d.pendulum_link`.
    path : path-like, optional
        Where to save the PNG; ``None`` saves nothing.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(link, PendulumLink):
        raise InvalidParameterError("link", "must be a PendulumLink", type(link).__name__)
    figure, left, right = _link_axes("trolley acceleration x'' (m/s^2)", "trolley voltage (V)")
    t, a, u = _link_curves(link, refined=False)
    n = sum(link.grid.intervals)
    left.plot(t, a, color="tab:gray", label=f"grid, N = {n} (T = {link.grid.final_time:.4f} s)")
    right.plot(t, u, color="tab:gray", label="grid (piecewise-constant voltage)")
    if link.refined is not None:
        t, a, u = _link_curves(link, refined=True)
        left.plot(t, a, color="tab:blue",
                  label=f"refined {link.refined_sequence} (T = {link.refined.final_time:.6f} s)")
        right.plot(t, u, color="tab:blue", label="refined")
    if link.hong is not None:
        xi, eta = link.hong
        for k, angle in enumerate((xi, xi + eta)):
            for axis in (left, right):
                axis.axvline(angle / link.omega, color="tab:red", linestyle="--", linewidth=0.8,
                             label=f"Hong's switches (T = {link.hong_final_time:.6f} s)"
                             if k == 0 and axis is left else None)
    right.axhline(link.voltage_limit, color="black", linewidth=0.8, linestyle=":",
                  label=f"voltage limit {link.voltage_limit:.3g} V")
    for axis in (left, right):
        axis.legend(fontsize="small")
    figure.suptitle(
        f"Link to the pendulum ({link.mode}): l = {link.rope_length:g} m, vmax = "
        f"{link.max_speed:g} m/s, a_max = {link.max_acceleration:g} m/s^2, tau = "
        f"{link.time_constant:g} s")
    return save_figure(figure, path)


def link_study_figure(links: Sequence[PendulumLink],
                      path: str | os.PathLike[str] | None = None) -> Figure:
    """Refined acceleration and voltage of several pendulum-link cases (tau, voltage limit).

    Parameters
    ----------
    links : sequence of PendulumLink
        With refined solutions (cases without one are skipped).
    path : path-like, optional
        Where to save the PNG; ``None`` saves nothing.

    Returns
    -------
    matplotlib.figure.Figure
    """
    items = [link for link in links if isinstance(link, PendulumLink)]
    if not items:
        raise InvalidParameterError("links", "must hold PendulumLink results", links)
    figure, left, right = _link_axes("x'' (m/s^2)", "u (V)")
    for i, link in enumerate(items):
        if link.refined is None:
            continue
        t, a, u = _link_curves(link, refined=True)
        label = (f"tau = {link.time_constant:g} s, U = {link.voltage_limit:.3g} V: "
                 f"{link.refined_sequence}, T = {link.refined.final_time:.4f} s")
        left.plot(t, a, color=f"C{i}", label=label)
        right.plot(t, u, color=f"C{i}")
    hong = next((link.hong_final_time for link in items if link.hong_final_time is not None),
                math.nan)
    left.set_title(f"trolley acceleration (Hong's optimum T = {hong:.4f} s)")
    right.set_title("trolley voltage")
    left.legend(fontsize="x-small")
    return save_figure(figure, path)
