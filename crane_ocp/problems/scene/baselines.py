"""The moves operators make: sequential (hoist, travel, lower) and overlapped with a fixed
safety margin, each re-simulated like the optimum."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.baselines import merge_arcs
from crane_ocp.errors import InfeasibleProblemError
from crane_ocp.problem import MIN_INTERVALS_PER_PERIOD
from crane_ocp.problems.moves import hoist_profile, pendulum_period
from crane_ocp.problems.scene.checks import check_profile, ramp_time
from crane_ocp.problems.scene.spec import Scene
from crane_ocp.problems.transfer import TransferSolver
from crane_ocp.simulate import PiecewiseConstant, Trajectory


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


@dataclass(frozen=True)
class SceneBaseline:
    """A hand-made plan for a scene, re-simulated on the nonlinear hoisting model.

    Attributes
    ----------
    name : str
    profile : PiecewiseConstant
        Trolley and rope accelerations (m/s^2, two rows).
    trajectory, load_x, load_height, min_clearance, residual_sway
        Its dense re-simulation, as in :class:`~crane_ocp.problems.scene.checks.SceneCheck`.
    notes : tuple of str
    """

    name: str
    profile: PiecewiseConstant = field(repr=False)
    trajectory: Trajectory = field(repr=False)
    load_x: np.ndarray = field(repr=False)
    load_height: np.ndarray = field(repr=False)
    min_clearance: float | None
    residual_sway: float
    notes: tuple[str, ...] = ()

    @property
    def time(self) -> float:
        """Duration (s)."""
        return self.profile.total_duration

    def as_dict(self, optimum_time: float | None = None) -> dict[str, Any]:
        """JSON-ready (``time_s``, ``min_clearance_m``, ...; angles in degrees).

        Parameters
        ----------
        optimum_time : float, optional
            Time of the optimum (s); with it, the time penalty in percent is filled in.
        """
        saved = None if optimum_time is None else 100.0 * (1.0 - optimum_time / self.time)
        return {"time_s": self.time, "min_clearance_m": self.min_clearance,
                "residual_sway_deg": math.degrees(self.residual_sway),
                "optimum_saves_percent": saved, "notes": list(self.notes)}


def _baseline(scene: Scene, name: str, profile: PiecewiseConstant,
              notes: Sequence[str]) -> SceneBaseline:
    check = check_profile(scene, profile)
    return SceneBaseline(name, profile, check.trajectory, check.load_x, check.load_height,
                         check.min_clearance, check.residual_sway, tuple(notes))


def _travel(scene: Scene, rope: float, refine_structure: bool
            ) -> tuple[PiecewiseConstant, float]:
    """The constant-rope time-optimal sway-free transfer over the scene's distance."""
    unshaped = ramp_time(scene.distance, scene.trolley.max_speed_m_s,
                         scene.trolley.max_accel_m_s2)
    solver = TransferSolver(intervals=max(150, math.ceil(
        MIN_INTERVALS_PER_PERIOD * unshaped / pendulum_period(rope, scene.gravity)) + 1))
    result = solver.solve(distance=scene.distance, rope_length=rope,
                          max_speed=scene.trolley.max_speed_m_s,
                          max_acceleration=scene.trolley.max_accel_m_s2,
                          gravity=scene.gravity, refine_structure=refine_structure,
                          baselines=False, nonlinear=False)
    profile = result.profile
    return PiecewiseConstant(profile.durations, scene.direction * profile.values) if (
        scene.direction < 0) else profile, result.final_time


def _travel_rope(scene: Scene) -> tuple[list[float], str]:
    """Candidate constant rope lengths (m) for the travel phase of the sequential move."""
    h = scene.hoist
    crossed = scene.crossed()
    if not crossed:
        return sorted({h.start_rope_m, h.end_rope_m}), "no stack on the way"
    limit = min(scene.clearing_rope(ob) for _, _, ob in crossed)
    candidates = sorted({min(limit, h.start_rope_m), min(limit, h.end_rope_m)})
    return [c for c in candidates if c >= h.min_rope_m], (
        f"travel rope <= {limit:g} m clears every stack by clearance_m")


def scene_baselines(scene: Scene) -> dict[str, SceneBaseline]:
    """The sequential and the overlapped move of a scene, re-simulated.

    Parameters
    ----------
    scene : Scene
        The validated scene.

    Returns
    -------
    dict of str to SceneBaseline
        ``"sequential"`` and ``"overlapped"``.
    """
    h = scene.hoist
    candidates, why = _travel_rope(scene)
    plans = []
    for rope in candidates:
        lift = hoist_profile(rope - h.start_rope_m, h.max_speed_m_s, h.max_accel_m_s2)
        lower = hoist_profile(h.end_rope_m - rope, h.max_speed_m_s, h.max_accel_m_s2)
        plans.append((lift.total_duration + _travel(scene, rope, False)[0].total_duration
                      + lower.total_duration, rope, lift, lower))
    if not plans:  # pragma: no cover - Scene validation guarantees a candidate
        raise InfeasibleProblemError("hoist.min_rope_m", "no travel rope clears the stacks",
                                     h.min_rope_m)
    _, rope, lift, lower = min(plans, key=lambda plan: plan[0])
    travel, travel_time = _travel(scene, rope, True)
    t_lift = lift.total_duration if lift.durations.sum() > 0 else 0.0
    sequential = _rows((1, lift, 0.0), (0, travel, t_lift),
                       (1, lower, t_lift + travel_time))
    out = {"sequential": _baseline(scene, "sequential", sequential, (
        f"hoist to {rope:g} m ({t_lift:.4g} s), travel by the constant-rope optimum "
        f"({travel_time:.4g} s), lower ({lower.total_duration:.4g} s); {why}",))}
    # Overlapped: the same phases, the trolley starting before the lift ends.
    margin = scene.overlap_margin_m
    crossed = scene.crossed()
    u, dt = travel.values[0], travel.durations
    speeds = np.concatenate([[0.0], np.cumsum(dt * u)])
    places = np.concatenate([[0.0], np.cumsum(dt * (speeds[:-1] + 0.5 * u * dt))])
    edges = travel.boundaries

    def reach(target: float) -> float:
        """First time (s) the trolley's travel coordinate reaches ``target`` (bisection)."""
        if target <= 0.0:
            return 0.0
        lo_t, hi_t = 0.0, travel_time
        for _ in range(100):
            mid = 0.5 * (lo_t + hi_t)
            k = int(np.clip(np.searchsorted(edges, mid, side="right") - 1, 0, edges.size - 2))
            t = mid - edges[k]
            at = scene.direction * (places[k] + speeds[k] * t + 0.5 * u[k] * t * t)
            lo_t, hi_t = (lo_t, mid) if at >= target else (mid, hi_t)
        return hi_t

    if crossed:
        near, far = crossed[0][0] - margin, crossed[-1][1] + margin
    else:
        near, far = scene.distance, 0.0
    start = max(0.0, t_lift - reach(near))
    lowering = max(start + reach(min(far, scene.distance)), t_lift)
    overlapped = _rows((1, lift, 0.0), (0, travel, start), (1, lower, lowering))
    out["overlapped"] = _baseline(scene, "overlapped", overlapped, (
        f"the sequential phases overlapped with a {margin:g} m safety margin: the trolley "
        f"starts at {start:.4g} s so that it is {margin:g} m before the first stack when the "
        f"lift ends, lowering starts at {lowering:.4g} s, {margin:g} m past the last stack",))
    return out
