"""Controllers of the closed loop: reference trajectories, the LQR sway feedback, and the
re-planning controller.

Every controller but the open-loop players is a *tracking* controller: a reference state
trajectory ``(position m, speed m/s, sway rad, sway rate rad/s)`` on the PLC cycle grid, its
cycle-mean acceleration as feedforward, and (optionally) the LQR feedback on the estimated
deviation from it, added to the speed reference:

* ``feedback``: the sway-unaware trapezoidal move (the rigid trolley at full acceleration
  and speed) with the LQR, as vendor anti-sway loops do;
* ``optimum+feedback``: the open-loop time optimum's exact linear-pendulum states with the
  LQR;
* ``closed-loop``: the plan of :class:`crane_ocp.planner.TransferPlanner`, re-planned every
  ``k`` cycles from the estimated state and the estimated rope length
  (:class:`Replanner`), with the LQR on the small deviation between re-plans and as the
  terminal regulator once re-planning stops near the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.errors import require_integer, require_nonnegative, require_positive
from crane_ocp.simulate import PiecewiseConstant

__all__ = ["pendulum_transition", "drive_transition", "lqr_gain", "profile_states",
           "trapezoid_states", "Replanner", "LQR_WEIGHTS", "LQR_DECAY"]

#: The LQR's scales: a deviation of this size costs 1 (position m, speed m/s, sway rad,
#: sway rate rad/s, speed reference correction m/s). Without a prescribed decay, no
#: choice of scales made the slowest mode decay faster than ~0.32 1/s.
LQR_WEIGHTS = (0.1, 0.3, math.radians(0.1), math.radians(1.0), 0.03)
#: The LQR's prescribed decay rate (1/s), 0: 0.5 1/s puts the nominal poles at >= 0.57 1/s
#: (linear analysis, l = 18-22 m, tau = 0.15-0.25 s) but its large gains go unstable in the
#: loop (the sensor delay, the estimator and the acceleration limit are not in the design).
LQR_DECAY = 0.0


def pendulum_transition(rope_length: float, gravity: float,
                        sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold transition of the linear pendulum on a trolley over one cycle.

    States ``(x, v, phi, phi')``, input the trolley acceleration ``a``: ``x' = v``, ``v' = a``,
    ``phi'' = -(g/l) phi - a/l``, solved with sin/cos.

    Parameters
    ----------
    rope_length, gravity, sample_time : float
        l (m), g (m/s^2), TS (s).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``A`` (4, 4) and ``B`` (4,).
    """
    w = math.sqrt(gravity / rope_length)
    c, s = math.cos(w * sample_time), math.sin(w * sample_time)
    h = sample_time
    a = np.array([[1.0, h, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, c, s / w],
                  [0.0, 0.0, -w * s, c]])
    b = np.array([0.5 * h * h, h, -(1.0 - c) / gravity, -s / (w * rope_length)])
    return a, b


def drive_transition(rope_length: float, gravity: float, sample_time: float,
                     time_constant: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition over one cycle of the linear pendulum on a trolley behind the drive,
    with the held *speed reference* as input.

    States ``(x, v, phi, phi')``; ``v' = (v_ref - v) / tau`` (``tau = 0``: the ideal drive,
    whose speed ramps to ``v_ref`` over the cycle), ``phi'' = -(g/l) phi - v'/l``. The
    matrix exponential of the augmented system is summed as its Taylor series (its norm is
    ``TS / tau`` at most a few tenths, so 20 terms are exact to rounding).

    Parameters
    ----------
    rope_length, gravity, sample_time : float
        l (m), g (m/s^2), TS (s).
    time_constant : float
        Nominal drive tau (s), >= 0.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``A`` (4, 4) and ``B`` (4,).
    """
    if time_constant == 0.0:
        a, b = pendulum_transition(rope_length, gravity, sample_time)
        # a = (v_ref - v) / TS held over the cycle
        return a - np.outer(b, [0.0, 1.0, 0.0, 0.0]) / sample_time, b / sample_time
    w2, k = gravity / rope_length, 1.0 / time_constant
    system = np.zeros((5, 5))
    system[0, 1] = 1.0
    system[1, 1], system[1, 4] = -k, k
    system[2, 3] = 1.0
    system[3, 2], system[3, 1], system[3, 4] = -w2, k / rope_length, -k / rope_length
    scaled = system * sample_time
    term, total = np.eye(5), np.eye(5)
    for n in range(1, 21):
        term = term @ scaled / n
        total = total + term
    return total[:4, :4], total[:4, 4]


def lqr_gain(rope_length: float, gravity: float, sample_time: float,
             time_constant: float = 0.0, weights: Sequence[float] = LQR_WEIGHTS,
             decay: float = LQR_DECAY) -> np.ndarray:
    """The discrete LQR gain ``K`` (``v_ref = v_ref,plan - K dx``) of
    :func:`drive_transition`, from the Riccati equation solved by the structure-preserving
    doubling algorithm.

    Parameters
    ----------
    rope_length, gravity, sample_time : float
        l (m), g (m/s^2), TS (s).
    time_constant : float
        Nominal drive tau (s).
    weights : sequence of float
        Bryson scales of position (m), speed (m/s), sway (rad), sway rate (rad/s) and the
        speed reference's correction (m/s).
    decay : float
        Prescribed degree of stability (1/s): the LQR of the system scaled by
        ``exp(decay TS)`` puts every nominal closed-loop pole at a decay rate >= ``decay``.

    Returns
    -------
    numpy.ndarray
        Shape (4,).
    """
    a, b = drive_transition(rope_length, gravity, sample_time, time_constant)
    scale = math.exp(require_nonnegative("decay", decay) * sample_time)
    a, b = a * scale, b * scale
    q = np.diag([1.0 / s**2 for s in weights[:4]])
    r = 1.0 / weights[4] ** 2
    g_k, h_k, a_k = np.outer(b, b) / r, q.copy(), a.copy()
    eye = np.eye(4)
    for _ in range(60):
        inverse = np.linalg.inv(eye + g_k @ h_k)
        a_next = a_k @ inverse @ a_k
        g_next = g_k + a_k @ inverse @ g_k @ a_k.T
        h_next = h_k + a_k.T @ h_k @ inverse @ a_k
        done = np.max(np.abs(h_next - h_k)) <= 1e-12 * np.max(np.abs(h_next))
        a_k, g_k, h_k = a_next, g_next, h_next
        if done:
            break
    p = h_k
    return np.asarray((b @ p @ a) / (r + b @ p @ b))  # scaled a, b: the same gain


def profile_states(profile: PiecewiseConstant, times: np.ndarray, rope_length: float,
                   gravity: float, start: Sequence[float] = (0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """Exact linear-pendulum states of an acceleration profile at ``times`` (s), arc by arc
    with sin/cos (the acceleration is 0 after the profile).

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2) on arcs.
    times : numpy.ndarray
        Increasing times (s) from the profile's start.
    rope_length, gravity : float
        l (m), g (m/s^2).
    start : sequence of float
        The state at time 0.

    Returns
    -------
    numpy.ndarray
        Shape (len(times), 4).
    """
    w = math.sqrt(gravity / rope_length)
    edges = np.concatenate([profile.boundaries, [np.inf]])
    levels = np.concatenate([profile.values[0], [0.0]])
    t = np.asarray(times, float)
    arc = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, levels.size - 1)
    # the state at every arc's start, by exact propagation
    starts = np.empty((levels.size, 4))
    state = np.asarray(start, float)
    for i in range(levels.size):
        starts[i] = state
        if i + 1 < levels.size:
            state = _advance(state, levels[i], edges[i + 1] - edges[i], w, gravity)
    local = t - edges[arc]
    return _advance(starts[arc].T, levels[arc], local, w, gravity).T


def _advance(state: Any, acceleration: Any, duration: Any, w: float, gravity: float) -> Any:
    x, v, phi, rate = state
    offset = phi + acceleration / gravity
    c, s = np.cos(w * duration), np.sin(w * duration)
    return np.array([x + v * duration + 0.5 * acceleration * duration**2,
                     v + acceleration * duration,
                     -acceleration / gravity + offset * c + rate / w * s,
                     -offset * w * s + rate * c])


def trapezoid_states(distance: float, max_speed: float, max_acceleration: float,
                     times: np.ndarray) -> np.ndarray:
    """The rigid trolley's states of the sway-unaware minimum-time move (full acceleration,
    cruise, full braking), sway 0, at ``times`` (s).

    Parameters
    ----------
    distance, max_speed, max_acceleration : float
        D (m), vmax (m/s), a_max (m/s^2).
    times : numpy.ndarray

    Returns
    -------
    numpy.ndarray
        Shape (len(times), 4).
    """
    peak = min(max_speed, math.sqrt(distance * max_acceleration))
    ramp = peak / max_acceleration
    cruise = (distance - peak * ramp) / peak
    profile = PiecewiseConstant(np.array([ramp, cruise, ramp]),
                                np.array([[max_acceleration, 0.0, -max_acceleration]]))
    t = np.asarray(times, float)
    edges = profile.boundaries
    speed = np.interp(t, edges, [0.0, peak, peak, 0.0])
    position = np.where(t <= edges[1], 0.5 * max_acceleration * t**2,
                        np.where(t <= edges[2], 0.5 * peak * ramp + peak * (t - edges[1]),
                                 distance - 0.5 * max_acceleration
                                 * np.maximum(edges[3] - t, 0.0) ** 2))
    return np.stack([position, speed, np.zeros_like(t), np.zeros_like(t)], axis=1)


@dataclass
class Replanner:
    """Re-plans the lanes of the closed-loop controller from their estimated states.

    Parameters
    ----------
    planner : object
        ``plan(state, target, rope_length=..., elapsed=..., allow_full=...)`` returning a
        plan with ``state(times)``, ``final_time``, ``path`` and ``certified``
        (:class:`crane_ocp.planner.TransferPlanner`); ``elapsed`` is the time since the
        lane's last plan was returned.
    target : callable
        ``target(time)`` (m), the target at a time (s): an operator may move it.
    lanes : int
        Closed-loop lanes.
    every : int
        Re-plan every this many PLC cycles.
    handover : float
        Stop re-planning once the current plan has less than this left (s): the LQR, as the
        terminal regulator, takes the move's tail (whose re-plans would have no slack).
    sample_time : float
        TS (s).
    max_speed : float
        The planner's speed limit (m/s): a measured speed a hair beyond it (the drive's
        overshoot) is planned from the limit.
    allow_full : bool
        Passed to the planner: whether a failed warm path may run the full pipeline (a
        target change always may).
    full_retries : int
        Without ``allow_full``: after a fallback, the lane's next re-plan may run the full
        pipeline, this many times per lane (a new structure for the warm path to follow).
    clock : callable
        The timer of a re-plan (s), :func:`time.perf_counter`.

    Attributes
    ----------
    replan_seconds : list of list of float
        Each lane's re-plan times, measured around ``planner.plan``.
    fallbacks, replans : numpy.ndarray
        Per lane: re-plans that returned the planner's fallback or no certified plan, and all
        re-plans. On a fallback the lane keeps tracking its last valid plan (with the LQR);
        the planner's own fallback (a replay or a shaped stop) is adopted only when the lane
        has no plan yet or the target has just moved (the last plan goes to the old one);
        until a certified plan to a new target comes, every re-plan may run the full
        pipeline.
    """

    planner: Any
    target: Callable[[float], float]
    lanes: int
    every: int
    handover: float
    sample_time: float
    max_speed: float = math.inf
    allow_full: bool = False
    full_retries: int = 0
    clock: Callable[[], float] = time.perf_counter
    replan_seconds: list[list[float]] = field(init=False)
    fallbacks: np.ndarray = field(init=False)
    replans: np.ndarray = field(init=False)
    plan_end: np.ndarray = field(init=False)
    plan_start: np.ndarray = field(init=False)
    last_target: float = field(init=False)
    paths: list[dict[str, int]] = field(init=False)
    retries: np.ndarray = field(init=False)
    failed: np.ndarray = field(init=False)
    pending: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        require_integer("every", self.every, minimum=1)
        require_nonnegative("handover", self.handover)
        require_positive("sample_time", self.sample_time)
        self.replan_seconds = [[] for _ in range(self.lanes)]
        self.fallbacks = np.zeros(self.lanes, dtype=int)
        self.replans = np.zeros(self.lanes, dtype=int)
        self.plan_end = np.full(self.lanes, np.inf)
        self.plan_start = np.full(self.lanes, np.nan)
        self.last_target = math.nan
        self.paths = [{} for _ in range(self.lanes)]
        self.retries = np.full(self.lanes, self.full_retries, dtype=int)
        self.failed = np.zeros(self.lanes, dtype=bool)
        self.pending = np.zeros(self.lanes, dtype=bool)

    def update(self, cycle: int, estimates: np.ndarray, rope_lengths: np.ndarray,
               table: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Re-plan where due, writing the new plans' states into ``table`` from ``cycle`` on.

        Parameters
        ----------
        cycle : int
            The PLC cycle k (time ``k TS``).
        estimates : numpy.ndarray
            Estimated states (lanes, 4): position (m), speed (m/s), sway (rad), rate (rad/s).
        rope_lengths : numpy.ndarray
            Estimated rope lengths (m), shape (lanes,).
        table : numpy.ndarray
            Reference states (tracking lanes, cycles + 1, 4), written in place.
        rows : numpy.ndarray, optional
            The row of ``table`` of each of this controller's lanes (default ``0..lanes-1``).

        Returns
        -------
        numpy.ndarray
            Bool (lanes,): which lanes re-planned.
        """
        now = cycle * self.sample_time
        target = float(self.target(now))
        moved = target != self.last_target
        self.last_target = target
        done = np.zeros(self.lanes, dtype=bool)
        rows = np.arange(self.lanes) if rows is None else np.asarray(rows, dtype=int)
        if moved and np.isfinite(self.plan_end).any():
            self.pending[:] = True  # a new target: no plan to it yet
        if not moved and cycle % self.every:
            return done
        for lane in range(self.lanes):
            if not self.pending[lane] and self.plan_end[lane] - now < self.handover:
                continue  # handed over to the terminal regulator
            state = np.array(estimates[lane], dtype=float)
            state[1] = min(max(state[1], -self.max_speed), self.max_speed)
            since = now - self.plan_start[lane]
            retry = bool(self.failed[lane] and self.retries[lane] > 0)
            options: dict[str, Any] = {
                "allow_full": self.allow_full or bool(self.pending[lane]) or retry}
            self.retries[lane] -= retry
            if math.isfinite(since):
                options["elapsed"] = since
            begin = self.clock()
            plan = self.planner.plan(state, target, rope_length=float(rope_lengths[lane]),
                                     **options)
            self.replan_seconds[lane].append(self.clock() - begin)
            self.plan_start[lane] = now
            self.replans[lane] += 1
            path = str(getattr(plan, "path", "full"))
            self.paths[lane][path] = self.paths[lane].get(path, 0) + 1
            certified = bool(getattr(plan, "certified", True))
            self.failed[lane] = path == "fallback" or not certified
            if self.failed[lane]:
                self.fallbacks[lane] += 1
            if not certified and math.isfinite(self.plan_end[lane]) and not moved:
                continue  # the fallback is the last valid plan: this lane's, tracked
            self.pending[lane] &= not certified  # on a new target, the planner's fallback
            final = float(plan.final_time)
            remaining = table.shape[1] - cycle
            count = min(int(math.ceil(final / self.sample_time - 1e-9)) + 1, remaining)
            times = self.sample_time * np.arange(count)
            states = np.asarray(plan.state(times), float).reshape(count, 4)
            table[rows[lane], cycle:cycle + count] = states
            table[rows[lane], cycle + count:] = (target, 0.0, 0.0, 0.0)
            self.plan_end[lane] = now + final
            done[lane] = True
        return done
