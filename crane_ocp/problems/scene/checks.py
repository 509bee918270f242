"""Geometry and checks of a scene move: load position, clearance along a path, dense
re-simulation on the nonlinear hoisting pendulum."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from crane_ocp.models import Model
from crane_ocp.problems import models
from crane_ocp.problems.moves import unshaped_time
from crane_ocp.problems.scene.spec import Scene
from crane_ocp.simulate import PiecewiseConstant, Trajectory, simulate
from crane_ocp.solution import Solution


def ramp_time(change: float, speed: float, acceleration: float) -> float:
    """Minimum rest-to-rest time (s) of a double integrator over ``|change|`` (m)."""
    return unshaped_time(abs(change), speed, acceleration)


def load_xy(scene: Scene, states: np.ndarray, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Load position ``(x, height)`` (m) of ``states`` (columns) of a hoisting ``model`` in
    ``scene`` (heights above the ground, the rail at ``scene.rail_height_m``)."""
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


@dataclass(frozen=True)
class SceneCheck:
    """The dense re-simulation of a scene move on the nonlinear hoisting pendulum.

    Attributes
    ----------
    trajectory : Trajectory
        The re-simulation.
    load_x, load_height : numpy.ndarray
        Load position along it (m).
    min_clearance : float or None
        Smallest height above a stack (m); ``None`` without stacks on the way.
    residual_sway : float
        ``sqrt(phi^2 + (phi'/w)^2)`` at the end (rad).
    terminal_error : float
        Largest error of trolley position, speed, rope length and rope speed at the end
        (m, m/s).
    """

    trajectory: Trajectory
    load_x: np.ndarray
    load_height: np.ndarray
    min_clearance: float | None
    residual_sway: float
    terminal_error: float

    @property
    def max_sway(self) -> float:
        """Largest ``|sway angle|`` (rad) at the dense points (the transfer only)."""
        return float(np.max(np.abs(self.trajectory.state("sway_angle"))))


def resimulate(scene: Scene, profile: PiecewiseConstant, model: Model,
               points: int = 12, initial_state: Mapping[str, float] | None = None
               ) -> Trajectory:
    """``profile`` simulated on a hoisting ``model`` from the scene's initial state, at rest
    or with the speeds, sway and sway rate of ``initial_state`` (by state name, SI units)
    (CVODES, ``points`` per arc)."""
    start = {"position": scene.trolley.start_m, "rope_length": scene.hoist.start_rope_m,
             **(initial_state or {})}
    x0 = np.array([float(start.get(name, 0.0)) for name in model.state_names])
    return simulate(model, profile, x0, model.parameter_values(gravity=scene.gravity),
                    points_per_arc=points)


def check_profile(scene: Scene, profile: PiecewiseConstant, points: int = 12,
                  initial_state: Mapping[str, float] | None = None) -> SceneCheck:
    """Dense re-simulation of ``profile`` (trolley and rope accelerations, m/s^2) in ``scene``
    on the nonlinear hoisting model from the initial state (at rest, or ``initial_state``:
    see :func:`resimulate`), ``points`` per arc."""
    model = models.hoisting(True)
    t, h = scene.trolley, scene.hoist
    traj = resimulate(scene, profile, model, points, initial_state)
    lx, ly = load_xy(scene, traj.states, model)
    final = traj.final_state
    omega = math.sqrt(scene.gravity / final[model.state_index("rope_length")])
    sway = float(np.hypot(final[model.state_index("sway_angle")],
                          final[model.state_index("sway_rate")] / omega))
    terminal = float(np.max(np.abs(final[:4] - np.array([t.end_m, 0.0, h.end_rope_m, 0.0]))))
    return SceneCheck(traj, lx, ly, clearance_along(scene, lx, ly), sway, terminal)


def grid_profile(solution: Solution) -> PiecewiseConstant:
    """The inputs of ``solution`` as a piecewise-constant profile on its grid (s)."""
    return PiecewiseConstant(np.maximum(solution.interval_durations, 0.0), solution.inputs)
