"""Geometry and checks of a scene move: load position, clearance along a path, dense
re-simulation on the nonlinear hoisting pendulum."""


from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from crane_ocp.baselines import merge_arcs
from crane_ocp.models import Model, hoisting_pendulum
from crane_ocp.problems.scene.spec import Scene
from crane_ocp.simulate import PiecewiseConstant, Trajectory, simulate
from crane_ocp.solution import Solution


# ------------------------------------------------------------------------------ helpers
@functools.cache
def _hoisting(nonlinear: bool) -> Model:
    return hoisting_pendulum(nonlinear=nonlinear)


def _ramp_time(change: float, speed: float, acceleration: float) -> float:
    """Minimum rest-to-rest time (s) of a double integrator over ``|change|``."""
    change = abs(change)
    if change * acceleration >= speed**2:
        return change / speed + speed / acceleration
    return 2.0 * math.sqrt(change / acceleration)


def _hoist_profile(change: float, speed: float, acceleration: float) -> PiecewiseConstant:
    """The time-optimal (trapezoidal) rope acceleration for a signed rope change (m)."""
    if change == 0.0:
        return PiecewiseConstant([0.0], [0.0])
    sign = math.copysign(1.0, change)
    peak = min(speed, math.sqrt(abs(change) * acceleration))
    ramp = peak / acceleration
    cruise = max(abs(change) - peak * ramp, 0.0) / peak
    return merge_arcs(PiecewiseConstant([ramp, cruise, ramp],
                                        [sign * acceleration, 0.0, -sign * acceleration]))


def _rows(*parts: tuple[int, PiecewiseConstant, float]) -> PiecewiseConstant:
    """Two-input profile from single-row pieces ``(row, profile, start time s)`` (zero where
    a piece is not running)."""
    edges = {0.0}
    for _, profile, start in parts:
        edges.update((start + profile.boundaries).tolist())
    grid = np.array(sorted(edges))
    mids = 0.5 * (grid[:-1] + grid[1:])
    values = np.zeros((2, mids.size))
    for row, profile, start in parts:
        local = mids - start
        inside = (local >= 0.0) & (local < profile.total_duration)
        values[row, inside] += profile(local[inside])[0]
    keep = np.diff(grid) > 1e-12
    return merge_arcs(PiecewiseConstant(np.diff(grid)[keep], values[:, keep]), tolerance=1e-14)


def _load_xy(scene: Scene, states: np.ndarray, model: Model) -> tuple[np.ndarray, np.ndarray]:
    x = states[model.state_index("position")]
    length = states[model.state_index("rope_length")]
    phi = states[model.state_index("sway_angle")]
    return x + length * np.sin(phi), scene.rail_height_m - length * np.cos(phi)


def clearance_along(scene: Scene, load_x: np.ndarray, load_height: np.ndarray) -> float | None:
    """Smallest height of the load above any stack it passes over (m), from samples.

    Samples with ``from_m <= x <= to_m`` count, and where consecutive samples cross a stack
    edge the height at the crossing is interpolated (a load entering a stack sideways shows).

    Parameters
    ----------
    scene : Scene
        The scene whose stacks are checked.
    load_x, load_height : numpy.ndarray
        Load position samples (m).

    Returns
    -------
    float or None
        ``None`` when no sample is over a stack.
    """
    x, y = np.asarray(load_x, float), np.asarray(load_height, float)
    worst = math.inf
    for ob in scene.obstacles:
        inside = (x >= ob.from_m) & (x <= ob.to_m)
        if np.any(inside):
            worst = min(worst, float(np.min(y[inside] - ob.height_m)))
        for edge in (ob.from_m, ob.to_m):
            side = x - edge
            cross = np.flatnonzero(side[:-1] * side[1:] < 0.0)
            for k in cross:
                w = side[k] / (side[k] - side[k + 1])
                worst = min(worst, float(y[k] + w * (y[k + 1] - y[k]) - ob.height_m))
    return None if math.isinf(worst) else worst


def _residual_sway(model: Model, final: np.ndarray, gravity: float) -> float:
    omega = math.sqrt(gravity / final[model.state_index("rope_length")])
    return float(np.hypot(final[model.state_index("sway_angle")],
                          final[model.state_index("sway_rate")] / omega))


@dataclass(frozen=True)
class _Check:
    trajectory: Trajectory
    load_x: np.ndarray
    load_height: np.ndarray
    min_clearance: float | None
    residual_sway: float
    terminal_error: float


def _check(scene: Scene, profile: PiecewiseConstant, points: int = 12) -> _Check:
    """Dense re-simulation on the nonlinear hoisting model from the initial state."""
    model = _hoisting(True)
    t, h = scene.trolley, scene.hoist
    x0 = np.array([t.start_m, 0.0, h.start_rope_m, 0.0, 0.0, 0.0])
    traj = simulate(model, profile, x0, model.parameter_values(gravity=scene.gravity),
                    points_per_arc=points)
    lx, ly = _load_xy(scene, traj.states, model)
    final = traj.final_state
    target = np.array([t.end_m, 0.0, h.end_rope_m, 0.0])
    terminal = float(np.max(np.abs(final[:4] - target)))
    return _Check(traj, lx, ly, clearance_along(scene, lx, ly),
                  _residual_sway(model, final, scene.gravity), terminal)


def _grid_profile(solution: Solution) -> PiecewiseConstant:
    return PiecewiseConstant(np.maximum(solution.interval_durations, 0.0), solution.inputs)
