"""The closed-loop Monte Carlo: every plan and controller on the same seeded samples.

Controllers (:data:`PLAN_NAMES`): ``closed-loop`` (re-planning from the estimated state,
:mod:`crane_ocp.closed_loop.controllers`), the open-loop players ``optimum``, ``robust``,
``zv`` and ``zvd`` (the plans of :mod:`crane_ocp.problems.transfer`, sent as the
robustness study sends them: lag-compensated speed references per PLC cycle,
:func:`crane_ocp.studies.robustness.plan_setpoints`), ``feedback`` (the trapezoidal move
with the LQR sway feedback) and ``optimum+feedback``.

The draws are those of :func:`crane_ocp.studies.robustness.robustness` with the same seed
(rope length, drive time constant, gust sign, gust start as a fraction of each plan's move),
so both agree on the open-loop plans; the sensor noise of sample ``i`` comes from its own
generator ``default_rng([seed, 1, i])``, so a sample's row does not depend on which chunk or
executor ran it (local processes, Dask, Ray: anything with ``submit``).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import copy
import csv
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from crane_ocp.closed_loop.controllers import (
    Replanner,
    lqr_gain,
    profile_states,
    trapezoid_states,
)
from crane_ocp.closed_loop.estimator import SwayEstimator
from crane_ocp.closed_loop.plant import EQUATIONS, PlantLanes
from crane_ocp.closed_loop.simulator import (
    EXPORT_COLUMNS,
    SETTLED_POSITION,
    SETTLED_SWAY,
    LaneSetup,
    run_lanes,
)
from crane_ocp.errors import (
    InvalidParameterError,
    require_finite,
    require_in_range,
    require_integer,
    require_nonnegative,
    require_positive,
)
from crane_ocp.models import GRAVITY
from crane_ocp.problems.drive import acceleration_from_jerk
from crane_ocp.problems.moves import unshaped_time
from crane_ocp.simulate import PiecewiseConstant
from crane_ocp.studies.robustness import plan_setpoints

__all__ = ["PLAN_NAMES", "OPEN_LOOP", "ClosedLoopSpec", "ClosedLoopPlans", "ClosedLoopResult",
           "closed_loop_plans", "closed_loop", "run_samples", "write_export", "DEFAULT_MARGIN",
           "default_planner"]

#: Plans and controllers, in report order.
PLAN_NAMES = ("closed-loop", "optimum", "robust", "zv", "zvd", "feedback", "optimum+feedback")
#: The open-loop players among them.
OPEN_LOOP = ("optimum", "robust", "zv", "zvd")
#: The closed loop's default acceleration margin under uncertainty (relative).
DEFAULT_MARGIN = 0.05


@dataclass(frozen=True)
class ClosedLoopSpec:
    """The move, the plant's uncertainty, the sensor and the controller (SI units).

    Attributes
    ----------
    distance, rope_length, max_speed, max_acceleration : float
        D (m), design l (m), vmax (m/s), a_max (m/s^2), > 0.
    rope_error : float
        True rope length uniform within ``+-rope_error`` (relative) of the design, in
        ``[0, 0.5]``.
    time_constant : float
        Nominal drive time constant tau (s), >= 0 (0: an ideal drive).
    tau_error : float
        True tau uniform within ``+-tau_error`` (relative) of tau, in ``[0, 0.9]``.
    sample_time : float
        PLC cycle TS (s), > 0 and at most 5 % of the shortest move.
    gust, gust_duration : float
        Peak gust force per unit load mass (m/s^2, >= 0; random sign) and its duration
        (s, > 0, shorter than the move).
    sensor_noise : float
        Standard deviation of the sway sensor (rad), >= 0.
    sensor_delay : int
        Sway sensor delay (PLC cycles), >= 0.
    replan_every : int
        Re-plan every this many cycles, >= 1.
    handover : float
        Re-planning stops when the current plan has less than this left (s); the LQR is
        the terminal regulator from then on.
    allow_full : bool
        Whether a re-plan whose warm path fails may run the full pipeline (seconds, far
        beyond a PLC cycle); if not, the planner's fallback is used. A target change always
        may.
    full_retries : int
        Without ``allow_full``: after a fallback, a lane's next re-plan may run the full
        pipeline, this many times per lane.
    margin : float, optional
        The closed loop plans with ``a_max (1 - margin)``, leaving the LQR that much
        acceleration on the plan's bang arcs, in ``[0, 0.5]``. Default
        :data:`DEFAULT_MARGIN` when anything is uncertain or disturbed (rope, drive, gust,
        sensor), else 0 (:attr:`planning_margin`).
    samples : int
        Monte Carlo samples, >= 1.
    seed : int
        Seed (>= 0).
    new_target, at : float, optional
        The operator moves the closed loop's target to ``new_target`` (m) at time ``at``
        (s); both or neither.
    tail : float
        Time simulated after the longest plan (s), > 0.
    gravity : float
        g (m/s^2).
    """

    distance: float = 50.0
    rope_length: float = 20.0
    max_speed: float = 3.0
    max_acceleration: float = 1.0
    rope_error: float = 0.1
    time_constant: float = 0.2
    tau_error: float = 0.25
    sample_time: float = 0.01
    gust: float = 0.05
    gust_duration: float = 3.0
    sensor_noise: float = math.radians(0.05)
    sensor_delay: int = 1
    replan_every: int = 10
    handover: float = 1.0
    allow_full: bool = False
    full_retries: int = 0
    margin: float | None = None
    samples: int = 200
    seed: int = 0
    new_target: float | None = None
    at: float | None = None
    tail: float = 15.0
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("distance", "rope_length", "max_speed", "max_acceleration", "sample_time",
                     "gust_duration", "tail", "gravity"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        for name in ("time_constant", "gust", "sensor_noise", "handover"):
            object.__setattr__(self, name, require_nonnegative(name, getattr(self, name)))
        object.__setattr__(self, "rope_error",
                           require_in_range("rope_error", self.rope_error, 0.0, 0.5))
        object.__setattr__(self, "tau_error",
                           require_in_range("tau_error", self.tau_error, 0.0, 0.9))
        if self.margin is not None:
            object.__setattr__(self, "margin", require_in_range("margin", self.margin, 0.0, 0.5))
        for name, minimum in (("sensor_delay", 0), ("replan_every", 1), ("samples", 1),
                              ("seed", 0), ("full_retries", 0)):
            object.__setattr__(self, name,
                               require_integer(name, getattr(self, name), minimum=minimum))
        shortest = self.shortest_time
        if self.sample_time > 0.05 * shortest:
            raise InvalidParameterError("sample_time", f"must be at most 5 % of the move "
                                        f"({0.05 * shortest:.4g} s)", self.sample_time)
        if self.gust_duration >= shortest:
            raise InvalidParameterError("gust_duration", f"must be shorter than the move "
                                        f"({shortest:.4g} s)", self.gust_duration)
        if (self.new_target is None) != (self.at is None):
            missing = "at" if self.at is None else "new_target"
            raise InvalidParameterError(missing, "new_target and at go together",
                                        self.new_target if self.at is None else self.at)
        if self.new_target is not None and self.at is not None:
            object.__setattr__(self, "new_target",
                               require_positive("new_target", self.new_target))
            object.__setattr__(self, "at", require_positive("at", self.at))
            require_finite("at", self.at)

    @property
    def shortest_time(self) -> float:
        """The unshaped move's time (s), a lower bound of every plan's duration."""
        return unshaped_time(self.distance, self.max_speed, self.max_acceleration)

    @property
    def planning_margin(self) -> float:
        """The margin the closed loop plans with (see :attr:`margin`)."""
        if self.margin is not None:
            return self.margin
        uncertain = (self.rope_error > 0 or self.gust > 0 or self.sensor_noise > 0
                     or self.sensor_delay > 0 or (self.time_constant > 0 and self.tau_error > 0))
        return DEFAULT_MARGIN if uncertain else 0.0


@dataclass(frozen=True)
class ClosedLoopPlans:
    """The plans every sample runs, as numbers (picklable for the executors).

    Attributes
    ----------
    times : mapping of str to float
        Each plan's planned move time (s).
    references : mapping of str to numpy.ndarray
        Held speed references per cycle (m/s) of the open-loop plans.
    optimum_states : numpy.ndarray
        The optimum's exact linear-pendulum states on the cycle grid (cycles + 1, 4).
    trapezoid_states : numpy.ndarray
        The trapezoidal move's rigid states on the cycle grid (cycles + 1, 4).
    cycles : int
        PLC cycles simulated (the longest plan, then :attr:`ClosedLoopSpec.tail`).
    new_target_from_rest : float or None
        The time optimum from rest to the operator's new target (s).
    """

    times: Mapping[str, float]
    references: Mapping[str, np.ndarray] = field(repr=False)
    optimum_states: np.ndarray = field(repr=False)
    trapezoid_states: np.ndarray = field(repr=False)
    cycles: int
    new_target_from_rest: float | None = None


def closed_loop_plans(spec: ClosedLoopSpec) -> ClosedLoopPlans:
    """Solve the open-loop plans (time optimum, robust optimum, ZV, ZVD) and sample them.

    Parameters
    ----------
    spec : ClosedLoopSpec

    Returns
    -------
    ClosedLoopPlans

    Raises
    ------
    crane_ocp.errors.SolverFailedError
        When the optimum or its robust variant is not solved.
    """
    from crane_ocp.baselines import Baseline
    from crane_ocp.errors import SolverFailedError
    from crane_ocp.problems.transfer import solve_transfer

    move: dict[str, Any] = dict(distance=spec.distance, rope_length=spec.rope_length,
                                max_speed=spec.max_speed,
                                max_acceleration=spec.max_acceleration, gravity=spec.gravity)
    transfer = solve_transfer(robust=spec.rope_error or 0.1, nonlinear=False, **move)
    variant = transfer.robust_variant
    if not transfer.success:
        raise SolverFailedError(str(transfer.status), "the time optimum")
    if variant is None or not variant.success:
        raise SolverFailedError(str(getattr(variant, "status", "missing")), "robust variant")
    profiles: dict[str, PiecewiseConstant] = {"optimum": transfer.profile,
                                              "robust": variant.profile}
    for name in ("zv", "zvd"):
        item = transfer.baselines.get(name)
        if not isinstance(item, Baseline):
            raise SolverFailedError("unavailable", f"{name}: {item}")
        profiles[name] = item.profile
    ts = spec.sample_time
    references, times = {}, {}
    for name, profile in profiles.items():
        plan = plan_setpoints(name, partial(acceleration_from_jerk, profile),
                              profile.total_duration, ts, spec.time_constant)
        references[name], times[name] = plan.reference, plan.time
    trapezoid = unshaped_time(spec.distance, spec.max_speed, spec.max_acceleration)
    times["closed-loop"] = times["optimum+feedback"] = times["optimum"]
    times["feedback"] = trapezoid
    cycles = max(r.size for r in references.values()) + int(math.ceil(spec.tail / ts))
    grid = ts * np.arange(cycles + 1)
    optimum = profile_states(profiles["optimum"], grid, spec.rope_length, spec.gravity)
    optimum[grid >= times["optimum"]] = (spec.distance, 0.0, 0.0, 0.0)
    rest = None
    if spec.new_target is not None:
        rest = float(solve_transfer(baselines=False, nonlinear=False,
                                    **{**move, "distance": spec.new_target}).final_time)
    return ClosedLoopPlans(times, references, optimum,
                           trapezoid_states(spec.distance, spec.max_speed,
                                            spec.max_acceleration, grid), cycles, rest)


def _draws(spec: ClosedLoopSpec) -> dict[str, np.ndarray]:
    """The robustness study's draws, in its order."""
    rng = np.random.default_rng(spec.seed)
    n = spec.samples
    return {"rope_length": spec.rope_length * (1.0 + rng.uniform(-spec.rope_error,
                                                                  spec.rope_error, n)),
            "time_constant": spec.time_constant * (1.0 + rng.uniform(-spec.tau_error,
                                                                     spec.tau_error, n)),
            "gust": spec.gust * rng.choice([-1.0, 1.0], n),
            "gust_fraction": rng.uniform(0.0, 1.0, n)}


#: Planners built in this process, by (rope length, max speed, max acceleration, gravity).
_PLANNERS: dict[tuple[float, ...], Any] = {}


def default_planner(spec: ClosedLoopSpec) -> Any:
    """A :class:`crane_ocp.planner.TransferPlanner` for one lane (at the acceleration limit
    less :attr:`ClosedLoopSpec.planning_margin`), primed with the plan from rest (the
    pipeline runs once per process; every lane gets a copy, so each lane's warm path starts
    from its own last plan).

    Parameters
    ----------
    spec : ClosedLoopSpec

    Returns
    -------
    crane_ocp.planner.TransferPlanner
    """
    from crane_ocp.planner import TransferPlanner  # type: ignore[import-not-found,unused-ignore]

    acceleration = spec.max_acceleration * (1.0 - spec.planning_margin)
    key = (spec.rope_length, spec.max_speed, acceleration, spec.gravity, spec.distance)
    if key not in _PLANNERS:
        template = TransferPlanner(rope_length=spec.rope_length, max_speed=spec.max_speed,
                                   max_acceleration=acceleration, gravity=spec.gravity)
        template.plan(np.zeros(4), spec.distance)
        _PLANNERS[key] = template
    return copy.deepcopy(_PLANNERS[key])


@dataclass(frozen=True)
class ChunkResult:
    """What one chunk of samples returned.

    Attributes
    ----------
    rows : list of dict
        One per (plan, sample): the sample's draws, ``planned_end_s`` (the end of the last
        plan adopted, s; the plan's time for the open-loop ones and the baselines),
        ``time_s``, ``residual_sway_deg``, ``load_position_error_m``, ``replans``,
        ``fallbacks``.
    replan_seconds : list of float
        Every re-plan's time (s), all closed-loop lanes.
    paths : dict of str to int
        Re-plans per planner path.
    recorded : dict of str to dict of str to numpy.ndarray
        The recorded sample's runs, by plan (empty when none was recorded here).
    """

    rows: list[dict[str, Any]]
    replan_seconds: list[float]
    paths: dict[str, int]
    recorded: dict[str, dict[str, np.ndarray]]


def run_samples(spec: ClosedLoopSpec, plans: ClosedLoopPlans, samples: Sequence[int],
                draws: Mapping[str, np.ndarray], *, names: Sequence[str] = PLAN_NAMES,
                record: int | None = None,
                record_plans: Sequence[str] = ("closed-loop", "optimum"),
                planner_factory: Callable[[ClosedLoopSpec], Any] | None = None,
                progress: Callable[[int, int], None] | None = None) -> ChunkResult:
    """Run the chosen plans on some samples, vectorised (the task a campaign submits).

    Parameters
    ----------
    spec : ClosedLoopSpec
    plans : ClosedLoopPlans
    samples : sequence of int
        Sample indices.
    draws : mapping of str to numpy.ndarray
        All samples' draws (see :func:`closed_loop`).
    names : sequence of str
        Plans to run (of :data:`PLAN_NAMES`).
    record : int, optional
        A sample whose runs of ``record_plans`` are recorded step by step.
    record_plans : sequence of str
        The plans recorded (default the closed loop and the open-loop optimum).
    planner_factory : callable, optional
        ``planner_factory(spec)`` -> planner (default :func:`default_planner`).
    progress : callable, optional
        ``progress(cycle, cycles)``.

    Returns
    -------
    ChunkResult
    """
    index = np.asarray(samples, dtype=int)
    names = [n for n in PLAN_NAMES if n in names]
    per = index.size
    lanes = per * len(names)
    plan_of = np.repeat(np.arange(len(names)), per)
    sample_of = np.tile(index, len(names))
    rope = draws["rope_length"][sample_of]
    tau = draws["time_constant"][sample_of]
    gust = draws["gust"][sample_of]
    times = np.array([plans.times[n] for n in names])[plan_of]
    start = draws["gust_fraction"][sample_of] * (times - spec.gust_duration)
    plant = PlantLanes.at_rest(rope, tau, gust, start, np.full(lanes, spec.gust_duration),
                               spec.gravity)
    cycles = plans.cycles
    open_loop = np.zeros((lanes, cycles))
    for i, name in enumerate(names):
        if name in OPEN_LOOP:
            reference = plans.references[name]
            open_loop[plan_of == i, :reference.size] = reference
    tracking_names = [i for i, n in enumerate(names) if n not in OPEN_LOOP]
    tracking = np.flatnonzero(np.isin(plan_of, tracking_names))
    table = np.zeros((tracking.size, cycles + 1, 4))
    for position, lane in enumerate(tracking.tolist()):
        name = names[plan_of[lane]]
        table[position] = (plans.trapezoid_states if name == "feedback"
                           else plans.optimum_states)
    feedback = np.ones(tracking.size, dtype=bool)
    noise = np.zeros((tracking.size, cycles + 1))
    for position, lane in enumerate(tracking.tolist()):
        generator = np.random.default_rng([spec.seed, 1, int(sample_of[lane])])
        noise[position] = spec.sensor_noise * generator.standard_normal(cycles + 1)
    closed = np.flatnonzero([names[plan_of[lane]] == "closed-loop" for lane in tracking])
    replanner = None
    if closed.size:
        factory = planner_factory or default_planner
        planners = [factory(spec) for _ in closed]
        change = (spec.new_target, spec.at)

        def target(now: float) -> float:
            if change[0] is not None and change[1] is not None and now >= change[1] - 1e-12:
                return change[0]
            return spec.distance

        replanner = Replanner(_PerLane(planners), target, closed.size, spec.replan_every,
                              spec.handover, spec.sample_time, spec.max_speed,
                              allow_full=spec.allow_full, full_retries=spec.full_retries)
    estimator = SwayEstimator(max(tracking.size, 1), rope_length=spec.rope_length,
                              rope_error=spec.rope_error, noise=spec.sensor_noise,
                              delay=spec.sensor_delay, sample_time=spec.sample_time,
                              gravity=spec.gravity, disturbance=spec.gust) \
        if tracking.size else None
    record_lanes: dict[str, int] = {}
    if record is not None and record in set(index.tolist()):
        for name in record_plans:
            if name in names:
                record_lanes[name] = int(np.flatnonzero((sample_of == record)
                                                        & (plan_of == names.index(name)))[0])
    setup = LaneSetup(plant, np.full(lanes, spec.distance), open_loop, tracking, table,
                      feedback, lqr_gain(spec.rope_length, spec.gravity, spec.sample_time,
                                        spec.time_constant),
                      estimator, noise, spec.sensor_delay, spec.sample_time,
                      spec.time_constant, spec.max_speed, spec.max_acceleration, replanner,
                      closed, None if spec.new_target is None or spec.at is None
                      else (spec.new_target, spec.at), record_lanes)
    window = 2.0 * math.pi * math.sqrt(float(np.max(rope)) / spec.gravity)
    outcome = run_lanes(setup, cycles, window, progress)
    rows = []
    replans = np.zeros(lanes, dtype=int)
    fallbacks = np.zeros(lanes, dtype=int)
    planned_end = times.copy()
    seconds: list[float] = []
    paths: dict[str, int] = {}
    if replanner is not None:
        lanes_closed = tracking[closed]
        replans[lanes_closed] = replanner.replans
        fallbacks[lanes_closed] = replanner.fallbacks
        planned_end[lanes_closed] = replanner.plan_end
        for lane_seconds, lane_paths in zip(replanner.replan_seconds, replanner.paths,
                                            strict=True):
            seconds += lane_seconds
            for path, number in lane_paths.items():
                paths[path] = paths.get(path, 0) + number
    for lane in range(lanes):
        rows.append({"plan": names[plan_of[lane]], "sample": int(sample_of[lane]),
                     "rope_length_m": float(rope[lane]), "drive_time_constant_s": float(tau[lane]),
                     "gust_m_s2": float(gust[lane]), "gust_start_s": float(start[lane]),
                     "planned_end_s": float(planned_end[lane]),
                     "time_s": float(outcome.time[lane]),
                     "residual_sway_deg": math.degrees(float(outcome.residual_sway[lane])),
                     "load_position_error_m": float(outcome.load_position_error[lane]),
                     "replans": int(replans[lane]), "fallbacks": int(fallbacks[lane])})
    rows.sort(key=lambda row: (PLAN_NAMES.index(row["plan"]), row["sample"]))
    return ChunkResult(rows, seconds, paths, outcome.recorded)


@dataclass
class _PerLane:
    """One planner per closed-loop lane behind one ``plan`` call: the replanner calls it
    lane by lane, in order, so the lane is the call's position in the round."""

    planners: list[Any]
    position: int = 0

    def plan(self, state: np.ndarray, target: float, rope_length: float | None = None,
             **options: Any) -> Any:
        planner = self.planners[self.position % len(self.planners)]
        self.position += 1
        return planner.plan(np.asarray(state, float), target, rope_length=rope_length,
                            **options)


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class ClosedLoopResult:
    """The Monte Carlo of every plan and controller.

    Attributes
    ----------
    spec : ClosedLoopSpec
    plans : ClosedLoopPlans
    rows : tuple of dict
        One per (plan, sample), sorted by plan then sample (whichever executor ran them).
    replan_seconds : numpy.ndarray
        Every re-plan's time (s), measured in the loop.
    paths : dict of str to int
        Re-plans per planner path (``warm``, ``full``, ``fallback``).
    recorded : dict of str to dict of str to numpy.ndarray
        The recorded sample's runs by plan (``closed-loop`` and ``optimum``), empty when no
        sample was recorded.
    wall_time : float
        Seconds for the whole campaign.
    workers : int
    executor : str
    recorded_sample : int or None
        The sample of :attr:`recorded`.
    """

    spec: ClosedLoopSpec
    plans: ClosedLoopPlans
    rows: tuple[dict[str, Any], ...]
    replan_seconds: np.ndarray = field(repr=False)
    paths: dict[str, int]
    recorded: dict[str, dict[str, np.ndarray]] = field(repr=False)
    wall_time: float
    workers: int
    executor: str
    recorded_sample: int | None = None

    def column(self, plan: str, name: str) -> np.ndarray:
        """One column of one plan's rows, in sample order.

        Parameters
        ----------
        plan, name : str

        Returns
        -------
        numpy.ndarray
        """
        return np.array([row[name] for row in self.rows if row["plan"] == plan], dtype=float)

    def summary(self, plan: str) -> dict[str, Any]:
        """The JSON entry of one plan (see :meth:`as_dict`).

        Parameters
        ----------
        plan : str

        Returns
        -------
        dict
        """
        times = self.column(plan, "time_s")
        sway = self.column(plan, "residual_sway_deg")
        error = self.column(plan, "load_position_error_m")
        with np.errstate(invalid="ignore"):  # inf (never settled) in the times
            median, p95 = float(np.median(times)), float(np.percentile(times, 95))
        entry: dict[str, Any] = {
            "planned_time_s": self.plans.times[plan],
            "time_s": {"median": _finite(median), "p95": _finite(p95)},
            "settled_fraction": float(np.mean(np.isfinite(times))),
            "residual_sway_deg": {"median": float(np.median(sway)),
                                  "p95": float(np.percentile(sway, 95)),
                                  "max": float(np.max(sway))},
            "load_position_error_m": {"p95": float(np.percentile(error, 95)),
                                      "max": float(np.max(error))}}
        if plan == "closed-loop":
            ms = 1e3 * self.replan_seconds
            entry["replan_ms"] = ({"median": float(np.median(ms)),
                                   "p99": float(np.percentile(ms, 99)),
                                   "max": float(np.max(ms))} if ms.size
                                  else {"median": None, "p99": None, "max": None})
            entry["fallbacks"] = int(self.column(plan, "fallbacks").sum())
            entry["replans"] = int(self.column(plan, "replans").sum())
            entry["paths"] = dict(self.paths)
        return entry

    def as_dict(self) -> dict[str, Any]:
        """``crane-ocp closed-loop --json``: ``nominal_optimum_s`` and ``plans`` mapping each
        plan to ``time_s`` {median, p95} (``None`` when the load never settles),
        ``residual_sway_deg`` {median, p95, max}, ``load_position_error_m`` {p95, max}; the
        closed loop also ``replan_ms`` {median, p99, max} and ``fallbacks``."""
        spec = self.spec
        names = [n for n in PLAN_NAMES if any(r["plan"] == n for r in self.rows)]
        data: dict[str, Any] = {
            "nominal_optimum_s": self.plans.times["optimum"],
            "plans": {name: self.summary(name) for name in names},
            "distance_m": spec.distance, "rope_length_m": spec.rope_length,
            "max_speed_m_s": spec.max_speed, "max_acceleration_m_s2": spec.max_acceleration,
            "rope_error": spec.rope_error, "drive_time_constant_s": spec.time_constant,
            "tau_error": spec.tau_error, "sample_time_s": spec.sample_time,
            "gust_m_s2": spec.gust, "gust_duration_s": spec.gust_duration,
            "sensor_noise_deg": math.degrees(spec.sensor_noise),
            "sensor_delay_cycles": spec.sensor_delay, "replan_every": spec.replan_every,
            "handover_s": spec.handover, "planning_margin": spec.planning_margin,
            "samples": spec.samples, "seed": spec.seed,
            "settled_within_m": SETTLED_POSITION,
            "settled_within_deg": math.degrees(SETTLED_SWAY),
            "workers": self.workers, "executor": self.executor,
            "wall_time_s": self.wall_time}
        if spec.new_target is not None:
            times = data["plans"]["closed-loop"]["time_s"]
            data["operator_change"] = {
                "new_target_m": spec.new_target, "at_s": spec.at,
                "closed_loop_time_s": dict(times),
                "from_rest_optimum_s": self.plans.new_target_from_rest}
        return data


def closed_loop(spec: ClosedLoopSpec, *, workers: int = 1,
                executor: concurrent.futures.Executor | None = None,
                names: Sequence[str] = PLAN_NAMES, export_sample: int | None = None,
                planner_factory: Callable[[ClosedLoopSpec], Any] | None = None,
                progress: Callable[[int, int], None] | None = None,
                plans: ClosedLoopPlans | None = None) -> ClosedLoopResult:
    """Build the plans and run the Monte Carlo (see the module docstring).

    Parameters
    ----------
    spec : ClosedLoopSpec
    workers : int
        Processes when ``executor`` is not given; 1 runs here.
    executor : concurrent.futures.Executor, optional
        Anything with ``submit`` returning futures (process pools, Dask's
        ``client.get_executor()``, :class:`crane_ocp.sweep.PoolExecutor` on a Ray pool).
    names : sequence of str
        Plans to run (default all of :data:`PLAN_NAMES`).
    export_sample : int, optional
        Record this sample's closed-loop run (:func:`write_export`).
    planner_factory : callable, optional
        ``planner_factory(spec)`` -> a planner for one lane (picklable for executors);
        default :func:`default_planner`.
    progress : callable, optional
        ``progress(done, total)``: PLC cycles simulated when running here, samples done
        when an executor runs the chunks.
    plans : ClosedLoopPlans, optional
        The plans, if already built for this spec.

    Returns
    -------
    ClosedLoopResult
    """
    require_integer("workers", workers, minimum=1)
    unknown = [n for n in names if n not in PLAN_NAMES]
    if unknown:
        raise InvalidParameterError("names", f"must be among {', '.join(PLAN_NAMES)}", unknown)
    if export_sample is not None:
        require_integer("export_sample", export_sample, minimum=0)
        if export_sample >= spec.samples:
            raise InvalidParameterError("export_sample", f"must be < samples ({spec.samples})",
                                        export_sample)
    begin = time.perf_counter()
    plans = plans if plans is not None else closed_loop_plans(spec)
    draws = _draws(spec)
    n = spec.samples
    count = max(1, min(n, 4 * workers if executor is not None or workers > 1 else 1))
    chunks = [c for c in np.array_split(np.arange(n), count) if c.size]
    owned = (concurrent.futures.ProcessPoolExecutor(max_workers=workers)
             if executor is None and workers > 1 else None)
    pool = owned or executor
    results: list[ChunkResult] = []
    with owned or contextlib.nullcontext():
        task = partial(run_samples, spec, plans, draws=draws, names=tuple(names),
                       record=export_sample, planner_factory=planner_factory)
        if pool is None:
            for chunk in chunks:
                results.append(task(chunk.tolist(), progress=progress))
        else:
            futures = [pool.submit(task, chunk.tolist()) for chunk in chunks]
            done = 0
            for future, chunk in zip(futures, chunks, strict=True):
                results.append(future.result())
                done += chunk.size
                if progress is not None:
                    progress(done, n)
    rows = sorted((row for r in results for row in r.rows),
                  key=lambda row: (PLAN_NAMES.index(row["plan"]), row["sample"]))
    seconds = np.array([s for r in results for s in r.replan_seconds])
    paths: dict[str, int] = {}
    for r in results:
        for path, value in r.paths.items():
            paths[path] = paths.get(path, 0) + value
    recorded = next((r.recorded for r in results if r.recorded), {})
    kind = ("in process" if pool is None else "local processes" if owned
            else type(pool).__name__)
    return ClosedLoopResult(spec, plans, tuple(rows), seconds, paths, recorded,
                            time.perf_counter() - begin, workers, kind,
                            export_sample if recorded else None)


def write_export(result: ClosedLoopResult, path: str | Path, sample: int) -> Path:
    """Write the recorded closed-loop run as CSV (:data:`EXPORT_COLUMNS`, one row per
    simulator step) and, beside it, ``<stem>.json`` with the sample's true rope length,
    gravity, sample time and the plant's equations in words.

    Parameters
    ----------
    result : ClosedLoopResult
        Run with ``export_sample``.
    path : str or Path
        The ``.csv`` file.
    sample : int
        The recorded sample.

    Returns
    -------
    Path
        The JSON file written beside.
    """
    if "closed-loop" not in result.recorded:
        raise InvalidParameterError("export_sample", "no closed-loop run was recorded", sample)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    columns = result.recorded["closed-loop"]
    with target.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(EXPORT_COLUMNS)
        for i in range(columns["time_s"].size):
            writer.writerow([repr(float(columns[name][i])) if name != "replanned"
                             else int(columns[name][i]) for name in EXPORT_COLUMNS])
    row = next(r for r in result.rows if r["plan"] == "closed-loop" and r["sample"] == sample)
    spec = result.spec
    meta = {"sample": sample, "rope_length_m": row["rope_length_m"],
            "gravity_m_s2": spec.gravity, "sample_time_s": spec.sample_time,
            "simulator_step_s": float(columns["time_s"][1] - columns["time_s"][0])
            if columns["time_s"].size > 1 else spec.sample_time,
            "drive_time_constant_s": row["drive_time_constant_s"],
            "design_rope_length_m": spec.rope_length, "target_m": spec.distance
            if spec.new_target is None else spec.new_target,
            "equations": EQUATIONS, "columns": list(EXPORT_COLUMNS)}
    side = target.with_suffix(".json")
    side.write_text(json.dumps(meta, indent=2))
    return side
