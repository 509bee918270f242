"""The 3D transfer as a :class:`~crane_ocp.problem.Problem`: the two stages of every
variant, their motor constraints, and the timed model and effort cost of the second
(lexicographic) solve. Constraint objects are cached so that problems of one structure share a
build."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_integer
from crane_ocp.lyapunov import motor_path_constraints
from crane_ocp.models import Model, Symbol
from crane_ocp.problem import Cost, FreeTime, MinimumTime, PathConstraint, Problem, Stage
from crane_ocp.problems import models
from crane_ocp.problems.crane3d.spec import (
    AXIS_NAMES,
    REQUIREMENTS,
    SPEED_STATES,
    STAGE_NAMES,
    VARIANTS,
    VOLTAGES,
    Crane3DSpec,
    crane_state,
    drive_constants,
)
from crane_ocp.solution import Solution
from crane_ocp.transcription import Guess

__all__ = [
    "crane3d_problem",
]


@functools.cache
def timed_crane() -> Model:
    """(16) with a clock state ``clock' = 1`` (s): pins the total time of the effort solve."""
    base = models.crane()
    clock = ca.SX.sym("clock")
    return Model(
        name="overhead_crane_timed",
        states=(*base.states, Symbol("clock", "s", "time since the start of the transfer")),
        inputs=base.inputs,
        parameters=base.parameters,
        x=ca.vertcat(base.x, clock),
        u=base.u,
        p=base.p,
        rhs=ca.vertcat(base.rhs, ca.SX(1.0)),
        expressions=base.expressions,
        expression_units=base.expression_units,
    )


@functools.cache
def effort_expression() -> ca.SX:
    """``sum u_v^2`` (V^2) over the motor voltages of (16): the integrand of the effort cost."""
    return ca.sumsqr(models.crane().u)


@functools.cache
def _lyapunov_constraints() -> tuple[PathConstraint, ...]:
    return motor_path_constraints(models.crane())


@functools.cache
def rate_constraint(axis: int, lower: float, upper: float, enforce: str) -> PathConstraint:
    """``lower <= x_v' <= upper`` for drive ``axis`` (cached: identical objects share a build)."""
    model = models.crane()
    index = model.state_index(SPEED_STATES[axis])
    return PathConstraint(model.rhs[index], lower=lower, upper=upper,
                          name=f"{AXIS_NAMES[axis]}_acceleration", enforce=enforce)


def stage_intervals(intervals: int) -> tuple[int, int]:
    """The intervals of both stages, ``(N - N//2, N//2)``, from ``intervals`` N >= 4."""
    total = require_integer("intervals", intervals, minimum=4)
    return total - total // 2, total // 2


def crane3d_problem(spec: Crane3DSpec, *, variant: str = "unconstrained",
                     intervals: int = 100) -> Problem:
    """The minimum-time transfer of ``spec`` as a two-stage :class:`~crane_ocp.problem.Problem`.

    Parameters
    ----------
    spec : Crane3DSpec
        The validated transfer.
    variant : {"unconstrained", "lyapunov-braking", "lyapunov-consistent"}
        See the module docstring.
    intervals : int
        Control intervals N over both stages (``N - N//2`` and ``N//2``), >= 4.

    Returns
    -------
    Problem
        On :func:`~crane_ocp.models.overhead_crane` with free stage durations.
    """
    require_choice("variant", variant, VARIANTS)
    if not isinstance(spec, Crane3DSpec):
        raise InvalidParameterError("spec", "must be a Crane3DSpec (use crane3d_spec)",
                                    type(spec).__name__)
    return rest_to_rest(spec, crane3d_stages(spec, variant, stage_intervals(intervals)))


def rest_to_rest(spec: Crane3DSpec, stages: Sequence[Stage], *, cost: Cost | None = None,
                 clock: float | None = None) -> Problem:
    """The transfer of ``spec`` from rest to rest on ``stages`` with ``cost`` (default minimum
    time): on (16), or on :func:`timed_crane` with the clock from 0 to ``clock`` (s)."""
    model, start, end = models.crane(), crane_state(spec.start), crane_state(spec.target)
    if clock is not None:
        model, start, end = timed_crane(), {**start, "clock": 0.0}, {**end, "clock": clock}
    return Problem(model, list(stages), initial_state=start, final_state=end,
                   cost=MinimumTime() if cost is None else cost,
                   parameters=dict(spec.parameters))


def crane3d_stages(spec: Crane3DSpec, variant: str, counts: Sequence[int], *,
                   durations: Sequence[float] | None = None,
                   braking_directions: Sequence[int] | None = None) -> list[Stage]:
    """The two stages of ``variant`` of ``spec`` with ``counts`` intervals and initial
    ``durations`` (s; default half of :meth:`Crane3DSpec.time_guess` each). The
    path-constraint objects are cached, so problems of one structure share a build; they are
    expressions of (16)'s symbols, which the timed model of the effort solve shares.

    ``braking_directions`` (the sign of every speed in the braking stage, known after the
    minimum-time solve) states the braking stage of ``"lyapunov-braking"`` by the linear
    constraints ``s_v x_v >= 0``, ``s_v x_v' <= 0`` (equivalent: a braked speed cannot change
    sign) instead of the products.
    """
    guess = spec.time_guess()
    durations = durations if durations is not None else (0.5 * guess, 0.5 * guess)
    lower, upper = spec.rope_length_bounds
    base_bounds: dict[str, tuple[float, float]] = {"rope_length": (lower, upper)}
    for j, limit in enumerate(spec.speed_limits):
        if limit is not None:
            base_bounds[SPEED_STATES[j]] = (-limit, limit)
    common = [rate_constraint(j, -a, a, "nodes")
              for j, a in enumerate(spec.acceleration_limits) if a is not None]
    inputs = {name: (-v, v) for name, v in zip(VOLTAGES, spec.voltage_limits, strict=True)}
    stages = []
    for s in range(2):
        bounds = dict(base_bounds)
        fixed: dict[str, float] = {}
        constraints = list(common)
        requirement = REQUIREMENTS[variant][s]
        directions: Sequence[int] | None = None
        if variant == "lyapunov-consistent":
            directions = spec.directions
        elif requirement == "brake" and braking_directions is not None:
            directions = braking_directions
        elif requirement == "brake":
            constraints += list(_lyapunov_constraints())
        if requirement is not None and directions is not None:
            for j, direction in enumerate(directions):
                if direction == 0:
                    fixed[VOLTAGES[j]] = 0.0  # an axis at rest stays at rest
                    continue
                lo, hi = bounds.get(SPEED_STATES[j], (-math.inf, math.inf))
                bounds[SPEED_STATES[j]] = (0.0, hi) if direction > 0 else (lo, 0.0)
                rising = (requirement == "accelerate") == (direction > 0)
                constraints.append(rate_constraint(j, 0.0, math.inf, "nodes") if rising
                                   else rate_constraint(j, -math.inf, 0.0, "nodes"))
        stages.append(Stage(
            duration=FreeTime(max(float(durations[s]), 1e-3)), intervals=counts[s],
            input_bounds=inputs, state_bounds=bounds, fixed_inputs=fixed,
            path_constraints=tuple(constraints), name=STAGE_NAMES[variant][s],
        ))
    return stages


def _speed_states(solution: Solution) -> np.ndarray:
    """The motor speeds (m/s) of ``solution`` at its nodes, shape (3, n_nodes)."""
    return solution.states[[models.crane().state_index(name) for name in SPEED_STATES]]


def braking_speed_signs(solution: Solution, variant: str) -> tuple[int, int, int] | None:
    """Sign of every motor speed in the braking stage of a braking-variant ``solution`` (the
    sign of its largest magnitude there), ``None`` for another ``variant``."""
    if variant != "lyapunov-braking":
        return None
    speeds = _speed_states(solution)[:, solution.intervals[0]:]
    peaks = [row[int(np.argmax(np.abs(row)))] for row in speeds]
    a, b, c = (0 if abs(peak) <= 1e-9 else int(np.sign(peak)) for peak in peaks)
    return a, b, c


def final_speed_signs(solution: Solution) -> tuple[int, int, int]:
    """Sign of every motor speed of ``solution`` at the last node before the end where it is
    not zero (0 for a motor that is at rest there): the directions in which a transfer ends."""
    out = []
    for speeds in _speed_states(solution)[:, :-1]:
        moving = np.flatnonzero(np.abs(speeds) > 1e-6)
        out.append(int(np.sign(speeds[moving[-1]])) if moving.size else 0)
    a, b, c = out
    return a, b, c


def braking_start(solution: Solution) -> float:
    """The earliest node time (s) of ``solution`` after which every motor satisfies
    ``x_v x_v' <= 0`` (30)-(32) at both ends of every interval (its own braking tail)."""
    radius, gain, tau = drive_constants(np.asarray(solution.parameters, dtype=float))
    speeds = _speed_states(solution)
    drive = (radius * gain)[:, None] * np.asarray(solution.inputs, dtype=float)
    rate_left = (drive - speeds[:, :-1]) / tau[:, None]
    rate_right = (drive - speeds[:, 1:]) / tau[:, None]
    rising = np.any(speeds[:, :-1] * rate_left > 1e-9, axis=0) | \
        np.any(speeds[:, 1:] * rate_right > 1e-9, axis=0)
    last = np.flatnonzero(rising)
    return float(solution.time[last[-1] + 1] if last.size else 0.0)


def regrid(solution: Solution, durations: Sequence[float], counts: Sequence[int]) -> Guess:
    """A guess on the grid of ``counts`` intervals per stage with stage ``durations`` (s) from
    ``solution``: its node states interpolated linearly at the new node times, and on every new
    interval the voltage of the old interval that holds its midpoint."""
    old = solution.time
    new = np.concatenate([[0.0], np.cumsum(np.repeat(np.divide(durations, counts), counts))])
    states = np.vstack([np.interp(new, old, row) for row in solution.states])
    middle = 0.5 * (new[1:] + new[:-1])
    index = np.clip(np.searchsorted(old, middle, side="right") - 1, 0,
                    solution.inputs.shape[1] - 1)
    return Guess(durations=np.asarray(durations, dtype=float), states=states,
                 inputs=np.asarray(solution.inputs)[:, index])


def structure_signature(spec: Crane3DSpec, variant: str,
                        braking_directions: Sequence[int] | None = None) -> tuple[Any, ...]:
    """What decides the NLP's structure of ``variant`` of ``spec`` (with the speed signs
    ``braking_directions`` of a linear braking stage) besides the interval counts."""
    directions = spec.directions if variant == "lyapunov-consistent" else None
    return (variant, directions, braking_directions, spec.acceleration_limits)
