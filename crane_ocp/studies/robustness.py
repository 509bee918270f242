"""Robustness of the plans under real disturbances: a seeded Monte Carlo on the nonlinear
pendulum behind a lagged drive, sampled at the PLC cycle, with a wind gust.

Plans (all for the same move and limits): ``optimum`` (the time optimum of
:mod:`crane_ocp.problems.transfer`), ``robust`` (its variant with zero d(sway)/d(rope length)),
``jerk-limited`` (:mod:`crane_ocp.problems.drive`), Hong's recipe (``hong-bang-bang``, or the
first available of :data:`~crane_ocp.baselines.HONG_PATTERNS`), ``zv`` and ``zvd``.

Every plan becomes what a PLC would send: its planned speed at the cycle boundaries
``k TS``, and per cycle the held speed reference that makes the *nominal* first-order drive
``v' = (v_ref - v) / tau`` hit those speeds (:func:`~crane_ocp.problems.sampling.speed_reference`).
Each sample then draws (common random numbers for every plan, fixed seed):

* the true rope length ``l (1 + e_l)``, ``e_l`` uniform in ``[-rope_error, rope_error]``;
* the true drive time constant ``tau (1 + e_tau)``, ``e_tau`` uniform in
  ``[-tau_error, tau_error]``;
* a raised-cosine gust of peak ``+-gust`` (m/s^2, horizontal force per unit load mass, sign
  random) lasting ``gust_duration`` s, starting uniformly within the move (ending before it).

The load is integrated on the nonlinear pendulum
``l phi'' = -g sin(phi) - (a - F(t)) cos(phi)`` with ``a = (v_ref - v) / tau_true``
(:func:`~crane_ocp.models.drive.lagged_pendulum`) by classical RK4 with
:data:`SUBSTEPS` steps per PLC cycle (the reference is constant on each step, so the steps
never straddle a jump), vectorised over the samples; one sample per plan is re-simulated by
CVODES (1e-10) as an independent check of the integrator (:attr:`PlanStatistics.check`).
The residual sway is the amplitude of the free swing once the drive has settled (``SETTLE``
time constants after the last setpoint of the longest plan), from the pendulum's energy with
the true ``w = sqrt(g / l)`` (:func:`free_swing_amplitude`).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from crane_ocp.baselines import HONG_PATTERNS, Baseline
from crane_ocp.errors import (
    InvalidParameterError,
    require_in_range,
    require_integer,
    require_nonnegative,
    require_positive,
)
from crane_ocp.integrators import rk4_steps
from crane_ocp.models import GRAVITY
from crane_ocp.models.drive import gust_profile, lagged_pendulum
from crane_ocp.problems.drive import JerkLimitedResult, acceleration_from_jerk
from crane_ocp.problems.moves import unshaped_time
from crane_ocp.problems.sampling import speed_reference
from crane_ocp.results import spec_entries
from crane_ocp.simulate import PiecewiseConstant, simulate

__all__ = ["RobustnessSpec", "Plan", "PlanStatistics", "RobustnessResult", "robustness",
           "simulate_plan", "plan_setpoints", "free_swing_amplitude", "PLAN_NAMES", "SUBSTEPS",
           "CHECK_TOLERANCE_DEG"]

#: Plan names in report order.
PLAN_NAMES = ("optimum", "robust", "jerk-limited", "hong", "zv", "zvd")
#: RK4 steps per PLC cycle.
SUBSTEPS = 4
#: Largest ``|RK4 - CVODES|`` (deg) of the residual sway of the checked sample: RK4's error with
#: TS/4 steps and tau >= 0.1 s is ~1e-5 deg, far below the 3 digits the table shows.
CHECK_TOLERANCE_DEG = 1e-3
#: Drive time constants simulated after the last setpoint before the sway is measured.
SETTLE = 10.0


@dataclass(frozen=True)
class RobustnessSpec:
    """The move, the drive and the uncertainty of a robustness study (SI units).

    Attributes
    ----------
    distance, rope_length, max_speed, max_acceleration : float
        D (m), l (m), vmax (m/s), a_max (m/s^2), > 0.
    max_jerk : float
        J (m/s^3) of the jerk-limited plan, > 0.
    rope_error : float
        Relative rope-length error bound, in ``[0, 0.9]``.
    time_constant : float
        Nominal drive time constant tau (s), > 0.
    tau_error : float
        Relative time-constant mismatch bound, in ``[0, 0.9]``.
    sample_time : float
        PLC cycle TS (s), > 0 and at most 5 % of the shortest move.
    gust : float
        Peak gust force per unit load mass (m/s^2), >= 0.
    gust_duration : float
        Gust duration (s), > 0 and shorter than the shortest move.
    samples : int
        Monte Carlo samples, >= 1.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    gravity : float
        g (m/s^2).
    """

    distance: float = 50.0
    rope_length: float = 20.0
    max_speed: float = 3.0
    max_acceleration: float = 1.0
    max_jerk: float = 1.0
    rope_error: float = 0.1
    time_constant: float = 0.2
    tau_error: float = 0.25
    sample_time: float = 0.01
    gust: float = 0.05
    gust_duration: float = 3.0
    samples: int = 200
    seed: int = 0
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("distance", "rope_length", "max_speed", "max_acceleration", "max_jerk",
                     "time_constant", "sample_time", "gust_duration", "gravity"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        for name in ("rope_error", "tau_error"):
            object.__setattr__(self, name, require_in_range(name, getattr(self, name), 0.0, 0.9))
        object.__setattr__(self, "gust", require_nonnegative("gust", self.gust))
        object.__setattr__(self, "samples", require_integer("samples", self.samples,
                                                            minimum=1))
        object.__setattr__(self, "seed", require_integer("seed", self.seed, minimum=0))
        shortest = self.shortest_time
        if self.sample_time > 0.05 * shortest:
            raise InvalidParameterError("sample_time", f"must be at most 5 % of the move "
                                        f"({0.05 * shortest:.4g} s)", self.sample_time)
        if self.gust_duration >= shortest:
            raise InvalidParameterError("gust_duration", f"must be shorter than the move "
                                        f"({shortest:.4g} s)", self.gust_duration)

    @property
    def shortest_time(self) -> float:
        """The unshaped move's time (s), a lower bound of every plan's duration."""
        return unshaped_time(self.distance, self.max_speed, self.max_acceleration)


@dataclass(frozen=True)
class Plan:
    """A plan as the PLC sends it.

    Attributes
    ----------
    name : str
    time : float
        The plan's move time (s).
    speed : numpy.ndarray
        Planned speed at the cycle boundaries ``k TS``, k = 0..n (m/s).
    reference : numpy.ndarray
        Held speed reference per cycle (m/s), shape (n,), for the nominal drive.
    """

    name: str
    time: float
    speed: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)


def plan_setpoints(name: str, speed: Callable[[np.ndarray], np.ndarray], time: float,
                   sample_time: float, time_constant: float) -> Plan:
    """Sample a plan's speed ``speed(t)`` (m/s) at the PLC cycle and compensate the lag.

    Parameters
    ----------
    name : str
    speed : callable
        Planned speed at times (s); 0 after ``time``.
    time : float
        The plan's duration (s).
    sample_time, time_constant : float
        TS (s), nominal tau (s).
    """
    cycles = int(math.ceil(time / sample_time - 1e-9))
    t = sample_time * np.arange(cycles + 1)
    v = np.where(t < time, speed(np.minimum(t, time)), 0.0)
    v[0] = 0.0
    return Plan(name, float(time), v, speed_reference(v, sample_time, time_constant))


def free_swing_amplitude(sway_angle: Any, sway_rate: Any, omega: Any) -> np.ndarray:
    """Largest angle (rad) of the free nonlinear swing through ``(phi, phi')``, from its
    energy ``phi'^2 / 2 + w^2 (1 - cos phi)`` (conserved once the trolley rests):
    ``arccos(1 - E / w^2)``; ``sqrt(phi^2 + (phi'/w)^2)`` for small angles.

    Parameters
    ----------
    sway_angle : array_like
        phi (rad).
    sway_rate : array_like
        phi' (rad/s).
    omega : array_like
        w = sqrt(g / l) (rad/s).
    """
    phi, rate, w = (np.asarray(v, dtype=float) for v in (sway_angle, sway_rate, omega))
    energy = 0.5 * rate**2 + w**2 * (1.0 - np.cos(phi))
    return np.arccos(np.clip(1.0 - energy / w**2, -1.0, 1.0))


def _rk4_chunk(references: np.ndarray, sample_time: float, gravity: float, rope: np.ndarray,
               tau: np.ndarray, gust: np.ndarray, start: np.ndarray, duration: float,
               settle: float) -> np.ndarray:
    """Residual sway (rad), shape (plans, samples): classical RK4, :data:`SUBSTEPS` steps per
    cycle, vectorised over plans and samples.

    ``references`` has shape (plans, cycles) (shorter plans padded with 0); ``rope``, ``tau``,
    ``gust`` have shape (samples,), ``start`` (plans, samples).
    """
    y = np.zeros((4, references.shape[0], rope.size))  # time, speed, sway angle, sway rate
    rope, tau, gust = rope[None, :], tau[None, :], gust[None, :]

    def rhs(y: np.ndarray, r: np.ndarray) -> np.ndarray:
        t, v, phi, rate = y
        a = (r - v) / tau
        wind = gust_profile(t, gust, start, duration)
        return np.stack([np.ones_like(t), a, rate,
                         (-gravity * np.sin(phi) - (a - wind) * np.cos(phi)) / rope])

    tail = int(math.ceil(settle / sample_time))
    for r in np.hstack([references, np.zeros((references.shape[0], tail))]).T:
        y = rk4_steps(partial(rhs, r=r[:, None]), y, sample_time, SUBSTEPS)
    return free_swing_amplitude(y[2], y[3], np.sqrt(gravity / rope))


def simulate_plan(plan: Plan, *, rope_length: float, time_constant: float, gust: float,
                  gust_start: float, gust_duration: float, sample_time: float,
                  gravity: float = GRAVITY, settle: float | None = None) -> np.ndarray:
    """One sample of a plan by CVODES on :func:`~crane_ocp.models.drive.lagged_pendulum`
    (1e-10): the final state ``(position, speed, sway_angle, sway_rate)`` after settling.

    Parameters
    ----------
    plan : Plan
    rope_length, time_constant : float
        True l (m), tau (s).
    gust, gust_start, gust_duration : float
        Peak (m/s^2), start (s), duration (s) of the gust.
    sample_time : float
        TS (s).
    gravity : float
    settle : float, optional
        Time (s) after the last setpoint; default :data:`SETTLE` times ``time_constant``.
    """
    model = lagged_pendulum()
    tail = settle if settle is not None else SETTLE * time_constant
    cycles = int(math.ceil(tail / sample_time))
    levels = np.concatenate([plan.reference, np.zeros(cycles)])
    profile = PiecewiseConstant(np.full(levels.size, sample_time), levels[None, :])
    p = model.parameter_values(rope_length=rope_length, gravity=gravity,
                               time_constant=time_constant, gust_magnitude=gust,
                               gust_start=gust_start, gust_duration=gust_duration)
    return simulate(model, profile, np.zeros(4), p, points_per_arc=2, abstol=1e-10,
                    reltol=1e-10).final_state


@dataclass(frozen=True)
class PlanStatistics:
    """Residual sway of one plan over the samples.

    Attributes
    ----------
    name : str
    time : float
        Move time (s).
    sway : numpy.ndarray
        Residual sway per sample (rad).
    check : float
        ``|RK4 - CVODES|`` of the residual sway of the first sample (rad).
    """

    name: str
    time: float
    sway: np.ndarray = field(repr=False)
    check: float

    def summary(self) -> dict[str, float]:
        """Median, 95th percentile and maximum (deg)."""
        deg = np.degrees(self.sway)
        return {"median": float(np.median(deg)), "p95": float(np.percentile(deg, 95)),
                "max": float(np.max(deg))}


@dataclass(frozen=True)
class RobustnessResult:
    """The Monte Carlo: the spec, the draws, and the statistics of every plan.

    Attributes
    ----------
    spec : RobustnessSpec
    plans : mapping of str to PlanStatistics
    unavailable : mapping of str to str
        Plans that could not be built, with the reason.
    draws : mapping of str to numpy.ndarray
        ``rope_length`` (m), ``time_constant`` (s), ``gust`` (m/s^2), ``gust_fraction`` (-).
    wall_time : float
        Seconds for the whole study (plans and Monte Carlo).
    workers : int
    setpoints : mapping of str to Plan
        What the PLC sends for every plan.
    """

    spec: RobustnessSpec
    plans: Mapping[str, PlanStatistics]
    unavailable: Mapping[str, str]
    draws: Mapping[str, np.ndarray] = field(repr=False)
    wall_time: float
    workers: int
    setpoints: Mapping[str, Plan] = field(default_factory=dict, repr=False)

    @property
    def success(self) -> bool:
        """Every plan built, and every RK4 result confirmed by CVODES within
        :data:`CHECK_TOLERANCE_DEG`."""
        return not self.unavailable and all(
            math.degrees(s.check) < CHECK_TOLERANCE_DEG for s in self.plans.values())

    def as_dict(self) -> dict[str, Any]:
        """``crane-ocp robustness --json``: ``plans`` maps a plan to ``{time_s,
        residual_sway_deg: {median, p95, max}}``."""
        spec = self.spec
        return {
            "success": self.success, **spec_entries(spec), "rope_error": spec.rope_error,
            "drive_time_constant_s": spec.time_constant, "tau_error": spec.tau_error,
            "sample_time_s": spec.sample_time, "gust_m_s2": spec.gust,
            "gust_duration_s": spec.gust_duration, "samples": spec.samples,
            "seed": spec.seed, "workers": self.workers, "wall_time_s": self.wall_time,
            "plans": {name: {"time_s": s.time, "residual_sway_deg": s.summary(),
                             "integrator_check_deg": math.degrees(s.check)}
                      for name, s in self.plans.items()},
            "unavailable": dict(self.unavailable),
        }


def _plans(spec: RobustnessSpec, jerk_limited: Any = None) -> tuple[list[Plan], dict[str, str]]:
    from crane_ocp.problems.drive import solve_jerk_limited
    from crane_ocp.problems.transfer import solve_transfer

    ts, tau = spec.sample_time, spec.time_constant
    transfer = solve_transfer(distance=spec.distance, rope_length=spec.rope_length,
                              max_speed=spec.max_speed, max_acceleration=spec.max_acceleration,
                              gravity=spec.gravity, robust=spec.rope_error or 0.1,
                              nonlinear=False)
    jerk = jerk_limited if jerk_limited is not None else solve_jerk_limited(
        distance=spec.distance, rope_length=spec.rope_length, max_speed=spec.max_speed,
        max_acceleration=spec.max_acceleration, max_jerk=spec.max_jerk, gravity=spec.gravity,
        baselines=False, compare_jerk_free=True)
    variant = transfer.robust_variant
    hong = [item for item in (transfer.baselines.get(name) for name in HONG_PATTERNS)
            if isinstance(item, Baseline)]
    # Every plan's acceleration (m/s^2) as constant arcs, or why it is missing.
    profiles: dict[str, Any] = {
        "optimum": transfer.profile if transfer.success
        else f"solve failed: {transfer.status}",
        "robust": variant.profile if variant is not None and variant.success
        else "robust variant not solved",
        "jerk-limited": None if jerk.success else f"solve failed: {jerk.status}",
        "hong": hong[0].profile if hong else "no Hong recipe is valid for this move",
        **{name: item.profile if isinstance(item, Baseline) else str(item)
           for name, item in ((n, transfer.baselines.get(n)) for n in ("zv", "zvd"))}}
    plans: list[Plan] = []
    missing: dict[str, str] = {}
    for name, profile in profiles.items():
        if isinstance(profile, str):
            missing[name] = profile
        elif profile is None:  # the jerk-limited speed, in closed form
            plans.append(plan_setpoints(name, lambda t: jerk.states(t)[1], jerk.final_time,
                                        ts, tau))
        else:  # the speed is the integral of the acceleration, as the jerk's is
            plans.append(plan_setpoints(name, partial(acceleration_from_jerk, profile),
                                        profile.total_duration, ts, tau))
    return plans, missing


def robustness(spec: RobustnessSpec, *, workers: int = 1,
               executor: concurrent.futures.Executor | None = None,
               jerk_limited: JerkLimitedResult | None = None) -> RobustnessResult:
    """Build the plans and run the Monte Carlo (see the module docstring).

    Parameters
    ----------
    spec : RobustnessSpec
    workers : int
        Processes (a :class:`concurrent.futures.ProcessPoolExecutor`) when ``executor`` is
        not given; 1 runs in this process.
    executor : concurrent.futures.Executor, optional
        Runs the chunks of samples, e.g. :class:`crane_ocp.sweep.PoolExecutor` on a process
        pool (not threads: the chunks hold the GIL).
    jerk_limited : JerkLimitedResult, optional
        The jerk-limited optimum of this move and ``spec.max_jerk``, if already solved.
    """
    import time

    require_integer("workers", workers, minimum=1)
    begin = time.perf_counter()
    move = operator.attrgetter("max_jerk", "distance", "rope_length")
    if jerk_limited is not None and move(jerk_limited.spec) != move(spec):
        raise InvalidParameterError("jerk_limited", "must be the optimum of this move and "
                                    "max_jerk", jerk_limited.spec)
    plans, missing = _plans(spec, jerk_limited)
    rng = np.random.default_rng(spec.seed)
    n = spec.samples
    rope = spec.rope_length * (1.0 + rng.uniform(-spec.rope_error, spec.rope_error, n))
    tau = spec.time_constant * (1.0 + rng.uniform(-spec.tau_error, spec.tau_error, n))
    gust = spec.gust * rng.choice([-1.0, 1.0], n)
    fraction = rng.uniform(0.0, 1.0, n)
    settle = SETTLE * spec.time_constant * (1.0 + spec.tau_error)
    longest = max(p.reference.size for p in plans)
    references = np.zeros((len(plans), longest))
    for i, plan in enumerate(plans):
        references[i, :plan.reference.size] = plan.reference
    # Every plan is simulated to the same end (the longest plan, then settling); the free
    # swing's amplitude is conserved once the trolley rests, so the padding does not matter.
    horizon = longest * spec.sample_time + settle
    times = np.array([p.time for p in plans])
    start = fraction[None, :] * (times[:, None] - spec.gust_duration)
    chunks = [c for c in np.array_split(np.arange(n), workers) if c.size]
    sway = np.empty((len(plans), n))
    owned = (concurrent.futures.ProcessPoolExecutor(max_workers=workers)
             if executor is None and workers > 1 else None)
    pool = owned or executor
    with owned or contextlib.nullcontext():
        jobs = [(index, (references, spec.sample_time, spec.gravity, rope[index], tau[index],
                         gust[index], start[:, index], spec.gust_duration, settle))
                for index in chunks]
        futures = [None if pool is None else pool.submit(_rk4_chunk, *args) for _, args in jobs]
        for (index, args), future in zip(jobs, futures, strict=True):
            sway[:, index] = _rk4_chunk(*args) if future is None else future.result()
    stats = {}
    for i, plan in enumerate(plans):
        padded = Plan(plan.name, plan.time, plan.speed, references[i])
        final = simulate_plan(padded, rope_length=float(rope[0]), time_constant=float(tau[0]),
                              gust=float(gust[0]), gust_start=float(start[i, 0]),
                              gust_duration=spec.gust_duration, sample_time=spec.sample_time,
                              gravity=spec.gravity,
                              settle=horizon - longest * spec.sample_time)
        reference = float(free_swing_amplitude(final[2], final[3],
                                               math.sqrt(spec.gravity / rope[0])))
        stats[plan.name] = PlanStatistics(plan.name, plan.time, sway[i],
                                          abs(reference - float(sway[i, 0])))
    draws = {"rope_length": rope, "time_constant": tau, "gust": gust,
             "gust_fraction": fraction}
    return RobustnessResult(spec, stats, missing, draws, time.perf_counter() - begin,
                            workers, {p.name: p for p in plans})
