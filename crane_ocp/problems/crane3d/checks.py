"""Checks of a solved 3D transfer: the projection of the voltages onto the motor
constraints along the exact drive motion, dense CVODES re-simulation on (16) and on the
spherical crane, the Lyapunov inequalities, bounds and terminal errors; :func:`analyse` turns
a solve into a :class:`~crane_ocp.problems.crane3d.results.Crane3DResult`."""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from crane_ocp.lyapunov import limit_voltage, motor_constraints, motor_speed_after
from crane_ocp.models import Model
from crane_ocp.problems import models
from crane_ocp.problems.ban_simulation import swing_angle
from crane_ocp.problems.crane3d.results import Crane3DResult, axis_structure
from crane_ocp.problems.crane3d.spec import (
    CHECK_TOLERANCE,
    REQUIREMENTS,
    SPEED_STATES,
    Crane3DSpec,
    crane_state,
    drive_constants,
    spherical_state,
)
from crane_ocp.simulate import PiecewiseConstant, Trajectory, simulate
from crane_ocp.solution import Solution

__all__: list[str] = []


@functools.cache
def _motor_product_function() -> ca.Function:
    model = models.crane()
    products = ca.vertcat(*(c.expression for c in motor_constraints(model)))
    return ca.Function("motor_products", [model.x, model.u, model.p], [products])


# ---------------------------------------------------------------------------- checks
def _project(durations: np.ndarray, voltages: np.ndarray, stage_of: np.ndarray,
             requirements: tuple[str | None, str | None],
             parameters: np.ndarray) -> tuple[np.ndarray, float]:
    """Project the voltages onto the motor constraints of each stage along the exact drive
    motion (module docstring); returns the voltages (3, K) and the largest change (V)."""
    radius, gain, tau = drive_constants(parameters)
    factor = radius * gain
    out = np.array(voltages, dtype=float)
    speed = np.zeros(3)
    for k, h in enumerate(durations):
        requirement = requirements[stage_of[k]]
        for j in range(3):
            u, x = out[j, k], speed[j]
            if requirement == "brake" and h > 0:
                u = float(limit_voltage(x, u, radius[j], gain[j], tau[j], sample_time=float(h)))
            elif requirement == "accelerate":
                hold = x / factor[j]
                u = max(u, hold) if x > 0 else (min(u, hold) if x < 0 else u)
            out[j, k] = u
        if h > 0:
            speed = np.asarray(motor_speed_after(speed, out[:, k], radius, gain, tau, float(h)))
    return out, float(np.max(np.abs(out - voltages), initial=0.0))


def _simulate_with_rest(model: Model, profile: PiecewiseConstant, x0: np.ndarray,
                        parameters: np.ndarray, rest: float, points: int) -> Trajectory:
    full = profile.then(PiecewiseConstant([rest], np.zeros((3, 1))))
    return simulate(model, full, x0, parameters, points_per_arc=points,
                    abstol=CHECK_TOLERANCE, reltol=CHECK_TOLERANCE)


def _lyapunov_check(trajectory: Trajectory, arc_stage: np.ndarray, points: int,
                    requirements: tuple[str | None, str | None]) -> tuple[float, float | None]:
    """Largest violation of each stage's motor inequality and the largest increase of V in
    the braking stage, at the dense points of the transfer (arcs before the rest arc)."""
    n = arc_stage.size * points
    states, inputs = trajectory.states[:, :n], trajectory.inputs[:, :n]
    p = np.repeat(np.asarray(trajectory.parameters, float)[:, None], n, axis=1)
    products = np.asarray(_motor_product_function()(states, inputs, p), dtype=float)
    stage = np.repeat(arc_stage, points)
    worst = 0.0
    increase: float | None = None
    for s, requirement in enumerate(requirements):
        mask = stage == s
        if requirement is None or not np.any(mask):
            continue
        values = products[:, mask]
        worst = max(worst, float(np.max(values if requirement == "brake" else -values)))
        if requirement == "brake":
            model = trajectory.model
            speeds = states[[model.state_index(n) for n in SPEED_STATES]][:, mask]
            v = 0.5 * np.sum(speeds**2, axis=0)
            increase = float(np.max(np.diff(v), initial=-math.inf)) if v.size > 1 else 0.0
    return max(worst, 0.0), increase


def _bound_violations(spec: Crane3DSpec, trajectory: Trajectory, n: int) -> dict[str, float]:
    states = trajectory.states[:, :n]
    inputs = trajectory.inputs[:, :n]
    model = trajectory.model
    p = np.repeat(np.asarray(trajectory.parameters, float)[:, None], n, axis=1)
    rates = np.asarray(model.function(model.rhs)(states, inputs, p), dtype=float)
    speed, accel = 0.0, 0.0
    for j, name in enumerate(SPEED_STATES):
        index = model.state_index(name)
        if spec.speed_limits[j] is not None:
            speed = max(speed, float(np.max(np.abs(states[index]) - spec.speed_limits[j])))
        if spec.acceleration_limits[j] is not None:
            accel = max(accel, float(np.max(np.abs(rates[index])
                                            - spec.acceleration_limits[j])))
    lower, upper = spec.rope_length_bounds
    length = states[model.state_index("rope_length")]
    rope = max(float(np.max(lower - length)), float(np.max(length - upper)))
    return {"speed_m_s": max(speed, 0.0), "acceleration_m_s2": max(accel, 0.0),
            "rope_length_m": max(rope, 0.0)}


def analyse(spec: Crane3DSpec, variant: str, first: Solution, reported: Solution,
            refined: bool, effort_status: str | None, points: int) -> Crane3DResult:
    """Check the solve of ``variant`` of ``spec`` and make its result: ``first`` is the
    minimum-time solution, ``reported`` the one reported (the effort solve's when ``refined``;
    ``effort_status`` is that solve's IPOPT status), re-simulated with ``points`` dense points
    per interval."""
    model = models.crane()
    p = reported.parameters
    durations = np.asarray(reported.interval_durations)
    stage_of = reported.interval_stage
    requirements = REQUIREMENTS[variant]
    raw = np.asarray(reported.inputs)
    keep = durations > 0
    corrected, change = _project(durations, raw, stage_of, requirements, p)
    gravity = float(p[model.parameter_index("gravity")])
    period = 2 * math.pi * math.sqrt(spec.target[2] / gravity)
    x0 = np.array([crane_state(spec.start)[n] for n in model.state_names])
    profile = PiecewiseConstant(durations[keep], corrected[:, keep])
    trajectory = _simulate_with_rest(model, profile, x0, p, period, points)
    exact = _simulate_with_rest(models.spherical(), profile, spherical_state(x0), p, period,
                                points)
    arc_stage = stage_of[keep]
    n = arc_stage.size * points
    if requirements == (None, None):
        violation = unprojected = increase = None
    else:
        violation, increase = _lyapunov_check(trajectory, arc_stage, points, requirements)
        raw_traj = simulate(model, PiecewiseConstant(durations[keep], raw[:, keep]), x0, p,
                            points_per_arc=points, abstol=CHECK_TOLERANCE,
                            reltol=CHECK_TOLERANCE)
        unprojected, _ = _lyapunov_check(raw_traj, arc_stage, points, requirements)
    final = trajectory.states[:, n - 1]
    target = crane_state(spec.target)
    position_error = max(abs(final[model.state_index(k)] - target[k]) for k in
                         ("trolley_position", "girder_position", "rope_length", "load_x",
                          "load_y"))
    speed_error = max(abs(final[model.state_index(k)]) for k in
                      ("trolley_speed", "girder_speed", "rope_speed", "load_x_speed",
                       "load_y_speed"))
    small, nonlinear = swing_angle(trajectory), swing_angle(exact)
    swing = {"max_small": float(np.max(small[:n])), "max_nonlinear": float(np.max(nonlinear[:n])),
             "residual_small": float(np.max(small[n:])),
             "residual_nonlinear": float(np.max(nonlinear[n:]))}
    structure = axis_structure(reported)
    for array in (trajectory.states, exact.states, small, nonlinear):
        array.setflags(write=False)
    return Crane3DResult(
        variant=variant, spec=spec, minimum_time=first, solution=reported,
        effort_refined=refined, effort_status=effort_status, voltages=profile,
        voltage_correction=change, trajectory=trajectory, spherical_trajectory=exact,
        free_duration=period, structure=structure, lyapunov_violation=violation,
        lyapunov_violation_unprojected=unprojected, lyapunov_increase=increase,
        violations=_bound_violations(spec, trajectory, n),
        terminal_error={"position_m": float(position_error), "speed_m_s": float(speed_error)},
        swing=swing,
    )


