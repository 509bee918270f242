"""PLC-sampled setpoints: a plan exact on the PLC cycle, with the drive lag compensated.

A PLC writes one acceleration (or speed) setpoint per cycle ``TS`` (s) and holds it (zero-order
hold). The continuous optimum switches between cycles, so it is re-planned on the cycle grid:
a fixed horizon of ``n TS`` with the trolley acceleration constant on every cycle, exact
propagation of the linear pendulum (1) (ZOH *is* piecewise-constant input on that grid, so the
plan is exact, not approximate), terminal conditions as equalities, and ``n`` the smallest
whole number of cycles that is feasible, searched upward from ``ceil(T* / TS)``. With a jerk
limit ``J`` the acceleration may change by at most ``J TS`` from one cycle to the next (from
and to rest included): a model state ``previous_acceleration`` carries the last cycle's
setpoint (two path constraints on the nodes). A plan may start from a measured state
(``initial_state``: position, speed, sway angle and rate, and the acceleration the jerk limit
starts from); the exact ZOH check propagates from it.

Drive lag: a speed loop ``v' = (v_ref - v) / tau`` reproduces the planned speed at every cycle
boundary when ``v_ref`` on cycle k is ``(v_{k+1} - e v_k) / (1 - e)`` with ``e = exp(-TS/tau)``
(the exact first-order response to a held reference); for the continuous plan the reference is
``v + tau a``. :attr:`SampledPlan.peak_speed_reference` is the largest reference the drive must
accept.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import (
    InvalidParameterError,
    require_integer,
    require_nonnegative,
    require_positive,
)
from crane_ocp.models import GRAVITY, Model, Symbol, custom_model
from crane_ocp.models.base import GRAVITY_PARAMETER
from crane_ocp.models.pendulum import PENDULUM_STATES, ROPE_LENGTH_PARAMETER
from crane_ocp.problem import Mayer, PathConstraint, Problem, Stage
from crane_ocp.solution import Solution
from crane_ocp.transcription import Exact, Guess, MultipleShooting, SolverOptions, build

__all__ = ["LARGEST_SAMPLE_FRACTION", "SampledPlan", "sampled_model", "sample_plan",
           "propagate_zoh", "speed_reference", "check_sample_time", "check_time_constant"]

#: The sample time may be at most this fraction of the continuous move's duration.
LARGEST_SAMPLE_FRACTION = 0.05
#: Extra cycles tried beyond ``ceil(T* / TS)`` before giving up.
EXTRA_CYCLES = 8
#: Largest terminal error (m, m/s, rad, rad/s) of the independent ZOH propagation of a plan.
TERMINAL_TOLERANCE = 1e-8


def check_sample_time(sample_time: float, move_time: float | None = None) -> float:
    """``TS`` (s) > 0, finite, and at most :data:`LARGEST_SAMPLE_FRACTION` of ``move_time``.

    Parameters
    ----------
    sample_time : float
        The PLC cycle TS (s).
    move_time : float, optional
        A lower bound of the move's duration (s).

    Raises
    ------
    InvalidParameterError
        Naming ``--sample-time`` and the rule.
    """
    ts = require_positive("--sample-time", sample_time)
    if move_time is not None and ts > LARGEST_SAMPLE_FRACTION * move_time:
        raise InvalidParameterError(
            "--sample-time", f"must be at most {LARGEST_SAMPLE_FRACTION:g} of the move "
            f"({LARGEST_SAMPLE_FRACTION * move_time:.4g} s for a move of at least "
            f"{move_time:.4g} s)", sample_time)
    return ts


def check_time_constant(time_constant: float) -> float:
    """``tau`` (s) >= 0 and finite, else InvalidParameterError naming ``--drive-time-constant``.

    Parameters
    ----------
    time_constant : float
        The drive's speed-loop time constant (s).
    """
    return require_nonnegative("--drive-time-constant", time_constant)


@functools.cache
def sampled_model() -> Model:
    """Linear pendulum (Hong et al. eq. (1)) with the last cycle's setpoint as a state.

    States ``[position (m), speed (m/s), sway_angle (rad), sway_rate (rad/s),
    previous_acceleration (m/s^2)]``, inputs ``acceleration`` (m/s^2, held on a cycle) and
    ``previous_rate`` (m/s^3, a helper that moves ``previous_acceleration`` to this cycle's
    setpoint by the cycle's end), parameters ``rope_length`` (m) and ``gravity`` (m/s^2).
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g = p[0], p[1]
        return [x[1], u[0], x[3], -(g / l) * x[2] - u[0] / l, u[1]]

    states = (*PENDULUM_STATES,
              Symbol("previous_acceleration", "m/s^2", "setpoint of the previous cycle"))
    inputs = (Symbol("acceleration", "m/s^2", "trolley acceleration setpoint (held)"),
              Symbol("previous_rate", "m/s^3", "rate of previous_acceleration (helper)"))
    return custom_model("sampled_pendulum", states, inputs, f,
                        (ROPE_LENGTH_PARAMETER, GRAVITY_PARAMETER))


def propagate_zoh(acceleration: Any, sample_time: float, rope_length: float,
                  gravity: float = GRAVITY, initial_state: Any = None) -> np.ndarray:
    """Exact propagation of the linear pendulum under a zero-order-held acceleration.

    Closed form per cycle (acceleration ``a`` constant): the sway swings about ``-a / g``,
    the trolley is a double integrator.

    Parameters
    ----------
    acceleration : array_like
        One setpoint per cycle (m/s^2).
    sample_time, rope_length, gravity : float
        TS (s), l (m), g (m/s^2).
    initial_state : array_like, optional
        ``(position, speed, sway_angle, sway_rate)`` at the start, default rest at 0.

    Returns
    -------
    numpy.ndarray
        States ``(position, speed, sway_angle, sway_rate)`` at every cycle boundary, shape
        (4, n + 1), from ``initial_state``.
    """
    a = np.asarray(acceleration, dtype=float).ravel()
    w = math.sqrt(gravity / rope_length)
    c, s = math.cos(w * sample_time), math.sin(w * sample_time)
    h = sample_time
    out = np.zeros((4, a.size + 1))
    if initial_state is not None:
        out[:, 0] = np.asarray(initial_state, dtype=float).ravel()
    x, v, phi, rate = map(float, out[:, 0])
    for k, ak in enumerate(a):
        e = phi + ak / gravity
        x, v = x + v * h + 0.5 * ak * h * h, v + ak * h
        phi, rate = -ak / gravity + e * c + rate / w * s, -e * w * s + rate * c
        out[:, k + 1] = (x, v, phi, rate)
    return out


def speed_reference(speed: Any, sample_time: float, time_constant: float) -> np.ndarray:
    """The held speed reference per cycle that makes ``v' = (v_ref - v) / tau`` hit ``speed``
    at every cycle boundary: ``(v_{k+1} - e v_k) / (1 - e)``, ``e = exp(-TS / tau)``
    (``v_{k+1}`` when ``tau = 0``).

    Parameters
    ----------
    speed : array_like
        Planned speed at the n + 1 cycle boundaries (m/s).
    sample_time, time_constant : float
        TS (s) > 0, tau (s) >= 0.

    Returns
    -------
    numpy.ndarray
        Shape (n,) (m/s).
    """
    v = np.asarray(speed, dtype=float).ravel()
    if time_constant == 0.0:
        return v[1:].copy()
    e = math.exp(-sample_time / time_constant)
    return (v[1:] - e * v[:-1]) / (1.0 - e)


@dataclass(frozen=True)
class SampledPlan:
    """A plan exact on the PLC cycle, verified by independent ZOH propagation.

    Attributes
    ----------
    kind : {"transfer", "accel"}
    sample_time, continuous_time : float
        TS (s) and T* of the continuous optimum (s).
    acceleration : numpy.ndarray
        One setpoint per cycle (m/s^2), shape (n,).
    states : numpy.ndarray
        ``(position, speed, sway_angle, sway_rate)`` at the n + 1 cycle boundaries (exact
        ZOH propagation of :attr:`acceleration`, independent of the solver).
    speed_reference : numpy.ndarray
        Drive speed reference per cycle (m/s), shape (n,).
    time_constant : float
        tau (s) of the drive's speed loop (0: no lag).
    distance, rope_length, max_speed, max_acceleration, gravity : float
        The move: D (m), l (m), vmax (m/s), a_max (m/s^2), g (m/s^2).
    max_jerk : float or None
        J (m/s^3); ``|a_{k+1} - a_k| <= J TS``.
    solution : Solution
        The feasibility solve on the cycle grid.
    tried : tuple of int
        Cycle counts tried, in order.
    initial_state : mapping of str to float
        The measured state the plan starts from (``position``, ``speed``, ``sway_angle``,
        ``sway_rate``, and ``acceleration``, the setpoint before the first cycle; SI units;
        empty: rest).
    """

    kind: str
    sample_time: float
    continuous_time: float
    acceleration: np.ndarray = field(repr=False)
    states: np.ndarray = field(repr=False)
    speed_reference: np.ndarray = field(repr=False)
    time_constant: float
    distance: float
    rope_length: float
    max_speed: float
    max_acceleration: float
    gravity: float
    max_jerk: float | None
    solution: Solution = field(repr=False)
    tried: tuple[int, ...] = ()
    initial_state: Mapping[str, float] = field(default_factory=dict)

    @property
    def cycles(self) -> int:
        """Number of cycles n."""
        return int(self.acceleration.size)

    @property
    def final_time(self) -> float:
        """``n TS`` (s)."""
        return self.cycles * self.sample_time

    @property
    def extra_time(self) -> float:
        """``n TS - T*`` (s)."""
        return self.final_time - self.continuous_time

    @property
    def time(self) -> np.ndarray:
        """Cycle boundaries (s), shape (n + 1,)."""
        return self.sample_time * np.arange(self.cycles + 1)

    @property
    def peak_speed_reference(self) -> float:
        """``max |v_ref|`` (m/s): the largest reference the drive must accept."""
        return float(np.max(np.abs(self.speed_reference)))

    @property
    def residual_sway(self) -> float:
        """``sqrt(phi^2 + (phi'/w)^2)`` at the end (rad), exact ZOH propagation."""
        w = math.sqrt(self.gravity / self.rope_length)
        return float(math.hypot(self.states[2, -1], self.states[3, -1] / w))

    @property
    def terminal_error(self) -> float:
        """Largest deviation of the final state from its target (m, m/s, rad, rad/s)."""
        final = self.states[:, -1]
        if self.kind == "transfer":
            target, index = np.array([self.distance, 0.0, 0.0, 0.0]), slice(0, 4)
        else:
            target, index = np.array([self.max_speed, 0.0, 0.0]), slice(1, 4)
        return float(np.max(np.abs(final[index] - target)))

    @property
    def largest_jerk(self) -> float:
        """``max |a_{k+1} - a_k| / TS`` over the cycles, from the initial acceleration and to
        rest (m/s^3)."""
        start = self.initial_state.get("acceleration", 0.0)
        steps = np.diff(np.concatenate([[start], self.acceleration, [0.0]]))
        return float(np.max(np.abs(steps))) / self.sample_time

    @property
    def success(self) -> bool:
        """Solved, and the independent propagation ends on target within
        :data:`TERMINAL_TOLERANCE` inside every limit."""
        tol = 1e-9
        limits = bool(np.all(np.abs(self.acceleration) <= self.max_acceleration * (1 + tol))
                      and np.all(np.abs(self.states[1]) <= self.max_speed * (1 + 1e-7)))
        if self.max_jerk is not None:
            limits = limits and self.largest_jerk <= self.max_jerk * (1 + 1e-6)
        return bool(self.solution.success and limits
                    and self.terminal_error <= TERMINAL_TOLERANCE)

    def table(self) -> dict[str, np.ndarray]:
        """One row per cycle plus the final rest row: ``time_s, position_m, speed_m_s,
        acceleration_m_s2, speed_reference_m_s, sway_angle_rad`` (the setpoints of row k hold
        on ``[t_k, t_k + TS)``; the last row is the move's end, at rest)."""
        return {
            "time_s": self.time,
            "position_m": self.states[0],
            "speed_m_s": self.states[1],
            "acceleration_m_s2": np.concatenate([self.acceleration, [0.0]]),
            "speed_reference_m_s": np.concatenate([self.speed_reference,
                                                   [self.states[1, -1]]]),
            "sway_angle_rad": self.states[2],
        }

    def metadata(self) -> dict[str, Any]:
        """Units, sample time, limits, model, rope length, drive time constant."""
        return {
            "units": {"time_s": "s", "position_m": "m", "speed_m_s": "m/s",
                      "acceleration_m_s2": "m/s^2", "speed_reference_m_s": "m/s",
                      "sway_angle_rad": "rad"},
            "hold": "zero-order hold: the setpoints of row k hold from time_s[k] to "
                    "time_s[k + 1]",
            "problem": self.kind,
            "sample_time_s": self.sample_time,
            "cycles": self.cycles,
            "final_time_s": self.final_time,
            "continuous_time_s": self.continuous_time,
            "distance_m": self.distance if self.kind == "transfer" else None,
            "limits": {"max_speed_m_s": self.max_speed,
                       "max_acceleration_m_s2": self.max_acceleration,
                       "max_jerk_m_s3": self.max_jerk},
            "model": "linear pendulum phi'' = -(g/l) phi - a/l (Hong et al. 1997, eq. (1)); "
                     "drive speed loop v' = (v_ref - v)/tau",
            "rope_length_m": self.rope_length,
            "gravity_m_s2": self.gravity,
            "drive_time_constant_s": self.time_constant,
            "peak_speed_reference_m_s": self.peak_speed_reference,
            **({"initial_state": dict(self.initial_state)} if self.initial_state else {}),
        }

    def as_dict(self) -> dict[str, Any]:
        """The sampling entries of the CLI's JSON."""
        return {
            "sample_time_s": self.sample_time,
            "sampled_success": self.success,
            "sampled_cycles": self.cycles,
            "sampled_final_time_s": self.final_time,
            "sampled_extra_time_s": self.extra_time,
            "sampled_extra_cycles": self.extra_time / self.sample_time,
            "sampled_cycles_tried": list(self.tried),
            "sampled_terminal_error": self.terminal_error,
            "sampled_residual_sway_deg": math.degrees(self.residual_sway),
            "drive_time_constant_s": self.time_constant,
            "peak_speed_reference_m_s": self.peak_speed_reference,
        }


def _problem(kind: str, cycles: int, sample_time: float, distance: float, max_speed: float,
             max_acceleration: float, max_jerk: float | None, rope_length: float,
             gravity: float, start: Mapping[str, float]) -> Problem:
    model = sampled_model()
    a, v = max_acceleration, max_speed
    x, u = model.x, model.u
    paths: tuple[PathConstraint, ...] = ()
    step = math.inf if max_jerk is None else max_jerk * sample_time
    if max_jerk is not None:
        paths = (PathConstraint(u[0] - x[4], -step, step, name="jerk limit", enforce="nodes"),
                 PathConstraint(x[4] + sample_time * u[1] - u[0], 0.0, 0.0,
                                name="previous setpoint", enforce="nodes"))
    rate = 2.0 * a / sample_time
    stage = Stage(duration=cycles * sample_time, intervals=cycles,
                  input_bounds={"acceleration": (-a, a), "previous_rate": (-rate, rate)},
                  state_bounds={"speed": (-v, v) if kind == "transfer" else (0.0, v)},
                  path_constraints=paths, name="PLC cycles")
    initial = {name: start.get(name, 0.0) for name in ("position", "speed", "sway_angle",
                                                       "sway_rate")}
    initial["previous_acceleration"] = start.get("acceleration", 0.0)
    final: dict[str, float | tuple[float, float]] = {"speed": 0.0 if kind == "transfer" else v,
                                                     "sway_angle": 0.0, "sway_rate": 0.0}
    if kind == "transfer":
        final["position"] = distance
    if max_jerk is not None:
        final["previous_acceleration"] = (-step, step)
    # A feasibility problem: the horizon is fixed, so any feasible plan is time-optimal for it.
    return Problem(model, [stage], initial_state=initial, final_state=final,
                   cost=Mayer(0.0 * x[0]),
                   parameters={"rope_length": rope_length, "gravity": gravity})


def sample_plan(
    acceleration: Any,
    continuous_time: float,
    *,
    sample_time: float,
    kind: str = "transfer",
    distance: float = 0.0,
    rope_length: float,
    max_speed: float,
    max_acceleration: float,
    max_jerk: float | None = None,
    gravity: float = GRAVITY,
    time_constant: float = 0.0,
    max_extra_cycles: int = EXTRA_CYCLES,
    options: SolverOptions | None = None,
    initial_state: Mapping[str, float] | None = None,
) -> SampledPlan:
    """The continuous optimum re-planned on the PLC cycle (see the module docstring).

    Parameters
    ----------
    acceleration : callable
        ``acceleration(times) -> numpy.ndarray`` (m/s^2) of the continuous optimum (the
        initial guess, sampled at the cycle midpoints).
    continuous_time : float
        T* (s) of the continuous optimum.
    sample_time : float
        TS (s), > 0, at most :data:`LARGEST_SAMPLE_FRACTION` of T*.
    kind : {"transfer", "accel"}
    distance, rope_length, max_speed, max_acceleration, gravity : float
        The move (m, m, m/s, m/s^2, m/s^2).
    max_jerk : float, optional
        J (m/s^3): ``|a_{k+1} - a_k| <= J TS``, from and to rest.
    time_constant : float
        tau (s) >= 0 of the drive's speed loop (lag compensation).
    max_extra_cycles : int
        Cycle counts tried: ``ceil(T*/TS)`` up to that plus this.
    options : SolverOptions, optional
    initial_state : mapping of str to float, optional
        The measured state (:attr:`SampledPlan.initial_state`; default: rest); ``acceleration``
        is the setpoint before the first cycle, from which the jerk limit counts.

    Returns
    -------
    SampledPlan
        The first feasible cycle count's plan, or the last one tried (``success`` False).
    """
    t_star = require_positive("continuous_time", continuous_time)
    ts = check_sample_time(sample_time, t_star)
    tau = check_time_constant(time_constant)
    require_integer("max_extra_cycles", max_extra_cycles, minimum=0)
    first = max(int(math.ceil(t_star / ts - 1e-9)), 2)
    options = options or SolverOptions(tolerance=1e-10, constraint_tolerance=1e-11)
    start = {name: float(value) for name, value in (initial_state or {}).items()}
    x0 = [start.get(name, 0.0) for name in ("position", "speed", "sway_angle", "sway_rate")]
    for cycles in range(first, first + max_extra_cycles + 1):  # at least once
        problem = _problem(kind, cycles, ts, distance, max_speed, max_acceleration, max_jerk,
                           rope_length, gravity, start)
        mids = (np.arange(cycles) + 0.5) * ts * t_star / (cycles * ts)
        guess_a = np.clip(np.asarray(acceleration(mids), dtype=float), -max_acceleration,
                          max_acceleration)
        previous = np.concatenate([[start.get("acceleration", 0.0)], guess_a])
        guess = Guess(durations=[cycles * ts], inputs=np.vstack([guess_a, np.diff(previous) / ts]),
                      states=np.vstack([propagate_zoh(guess_a, ts, rope_length, gravity, x0),
                                        previous]))
        solution = build(problem, MultipleShooting(Exact()), options=options).solve(
            initial_guess=guess)
        setpoints = np.asarray(solution.inputs[0], dtype=float).copy()
        exact = propagate_zoh(setpoints, ts, rope_length, gravity, x0)
        plan = SampledPlan(kind, ts, t_star, setpoints, exact,
                           speed_reference(exact[1], ts, tau), tau, distance, rope_length,
                           max_speed, max_acceleration, gravity, max_jerk, solution,
                           tuple(range(first, cycles + 1)), start)
        if plan.success:
            break
    return plan
