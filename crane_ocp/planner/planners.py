"""The planner objects: one per problem family, built once, re-planning from measured states.

See :mod:`crane_ocp.planner` for the design note.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.checks import require_magnitude
from crane_ocp.errors import (
    CraneOCPError,
    InvalidParameterError,
    require_finite,
    require_integer,
    require_nonnegative,
    require_positive,
)
from crane_ocp.models import GRAVITY
from crane_ocp.planner.switching import (
    NewtonResult,
    Sequence,
    certify,
    is_built,
    newton,
    propagate,
    scales,
    switching_functions,
)
from crane_ocp.problems.acceleration import AccelerationSolver, AccelerationSpec
from crane_ocp.problems.transfer import TransferSolver, TransferSpec
from crane_ocp.structure import Structure

__all__ = ["Plan", "Planner", "TransferPlanner", "AccelerationPlanner", "PATHS",
           "FALLBACK_TOLERANCE"]

#: The paths a plan can come from.
PATHS = ("warm", "full", "fallback")

#: Largest scaled terminal error of the last valid plan replayed from a new state for it to
#: serve as the fallback (the scales of :func:`crane_ocp.planner.switching.scales`).
FALLBACK_TOLERANCE = 5e-2

#: Pendulum states of the transfer, in the order of a state vector.
TRANSFER_STATES = ("position", "speed", "sway_angle", "sway_rate")
#: States of the acceleration problem (the position is free there).
ACCELERATION_STATES = ("speed", "sway_angle", "sway_rate")


def _merged(arcs: _Arcs, keep: np.ndarray, durations: np.ndarray,
            terminal: tuple[int, ...]) -> _Arcs:
    """``arcs`` with only the ``keep`` ones (at ``durations``), equal neighbours merged."""
    levels: list[int] = []
    bounds: list[int] = []
    kept: list[float] = []
    for level, bound, duration, stays in zip(arcs.sequence.levels, arcs.sequence.bounds,
                                              durations, keep, strict=True):
        if not stays:
            continue
        if levels and levels[-1] == level and bounds[-1] == bound:
            kept[-1] += float(duration)
        else:
            levels.append(level)
            bounds.append(bound)
            kept.append(float(duration))
    return _Arcs(Sequence(tuple(levels), tuple(bounds), terminal), np.array(kept))


def _room(arcs: _Arcs, small: float) -> Iterator[_Arcs]:
    """The sequences the warm path tries, in order: the remaining arcs; without the current
    arc (it may have ended by the new state's time); and, to give a state off the plan room
    where the remaining arcs have no free duration left, one more short bang arc of the
    opposite level before the first arc or after the last (``small`` s long)."""
    sequence = arcs.sequence
    levels, bounds, terminal = sequence.levels, sequence.bounds, sequence.terminal
    yield arcs
    if len(sequence) > 1 and not bounds[0] and not bounds[1]:
        yield _Arcs(Sequence(levels[1:], bounds[1:], terminal), arcs.durations[1:],
                    arcs.multipliers)
    if not bounds[0]:
        yield _Arcs(Sequence((-levels[0], *levels), (0, *bounds), terminal),
                    np.concatenate([[small], arcs.durations]), arcs.multipliers)
    if not bounds[-1]:
        yield _Arcs(Sequence((*levels, -levels[-1]), (*bounds, 0), terminal),
                    np.concatenate([arcs.durations, [small]]), arcs.multipliers)


def _plan_sequence(plan: Plan, terminal: tuple[int, ...]) -> Sequence:
    """The arc sequence of a certified plan."""
    return Sequence(tuple(int(v) for v in np.sign(plan.levels)),
                    tuple(int(b) for b in plan.cruise_bounds), terminal)


def _variants(sequence: Sequence) -> list[Sequence]:
    """Every sequence the warm path can meet along a plan of ``sequence``: its suffixes, with
    a bang arc back to the bound before a cruise that is first, and the variants of
    :func:`_room`."""
    out: list[Sequence] = []
    for first in range(len(sequence)):
        levels, bounds = sequence.levels[first:], sequence.bounds[first:]
        heads = [(levels, bounds)]
        if bounds[0]:
            heads.append(((bounds[0], *levels), (0, *bounds)))
        for head_levels, head_bounds in heads:
            suffix = Sequence(head_levels, head_bounds, sequence.terminal)
            out.extend(trial.sequence for trial in _room(_Arcs(suffix, np.ones(len(suffix))),
                                                         1.0))
    return out


def _prebuild(sequence: Sequence) -> None:
    """Build the switching functions of every :func:`_variants` of ``sequence``, so that no
    re-plan along its plans pays for building one."""
    for variant in _variants(sequence):
        switching_functions(variant)


def _times(time: Any) -> np.ndarray:
    t = np.asarray(time, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0.0):
        raise InvalidParameterError("time", "must be finite and >= 0 (s from the plan's start)")
    return t


@dataclass(frozen=True, eq=False)
class Plan:
    """A plan: piecewise-constant trolley accelerations from a measured state.

    Attributes
    ----------
    levels : numpy.ndarray
        Trolley acceleration on each arc (m/s^2).
    switch_times : numpy.ndarray
        End of each arc (s from the plan's start); ``switch_times[-1] == final_time``.
    final_time : float
        Duration of the plan (s).
    path : {"warm", "full", "fallback"}
        ``"warm"``: switching-time Newton on the last plan's structure; ``"full"``: the
        pipeline; ``"fallback"``: no certified plan (the last valid plan or a shaped stop).
    certified : bool
        The plan is the certified time optimum from its start (never on the fallback).
    status : str
        ``"certified"`` or what happened, in words.
    iterations : int
        Newton iterations of the warm path (0 on the full path and the fallback).
    initial_state : numpy.ndarray
        ``[position, speed, sway_angle, sway_rate]`` the plan starts from (m, m/s, rad,
        rad/s; position 0 for the acceleration problem, whose position is free).
    rope_length, gravity : float
        The l (m) and g (m/s^2) the plan was made for.
    sequence : str
        Arc labels (``"+ 0* -"``; empty when the plan has no structure to warm-start from).
    cruise_bounds : numpy.ndarray
        Per arc: +1 cruise on the upper speed bound, -1 on the lower one, 0 otherwise.
    state_names : tuple of str
        The states :meth:`state` returns, in order.
    multipliers : numpy.ndarray
        KKT multipliers of the scaled conditions (terminal states, then cruise entries) the
        plan was certified with (empty on the fallback).
    """

    levels: np.ndarray
    switch_times: np.ndarray
    final_time: float
    path: str
    certified: bool
    status: str
    iterations: int
    initial_state: np.ndarray = field(default_factory=lambda: np.zeros(4))
    rope_length: float = math.nan
    gravity: float = GRAVITY
    sequence: str = ""
    cruise_bounds: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    state_names: tuple[str, ...] = TRANSFER_STATES
    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def durations(self) -> np.ndarray:
        """Duration of each arc (s)."""
        return np.diff(self.switch_times, prepend=0.0)

    def acceleration(self, time: Any) -> np.ndarray:
        """Trolley acceleration (m/s^2) at ``time`` (s from the plan's start, >= 0; any
        shape), 0 after :attr:`final_time`.

        Parameters
        ----------
        time : float or array_like
            Times (s).

        Returns
        -------
        numpy.ndarray
        """
        t = _times(time)
        arc = np.searchsorted(self.switch_times, t, side="right")
        return np.append(self.levels, 0.0)[arc]

    def state(self, time: Any) -> np.ndarray:
        """The state at ``time`` (s from the plan's start, >= 0), exact propagation of the
        linear pendulum (sin/cos) from :attr:`initial_state`, shape ``time.shape + (k,)``
        with the k :attr:`state_names` (4 for the transfer, 3 for the acceleration).

        Parameters
        ----------
        time : float or array_like
            Times (s).

        Returns
        -------
        numpy.ndarray
        """
        full = propagate(self.durations, self.levels, self.initial_state, self.rope_length,
                         self.gravity, _times(time))
        return full[..., 4 - len(self.state_names):]


@dataclass(frozen=True)
class _Arcs:
    """Arcs to re-solve: the sequence, start durations (s) and start multipliers."""

    sequence: Sequence
    durations: np.ndarray
    multipliers: np.ndarray | None = None


class Planner(abc.ABC):
    """A planner of one problem family: ``plan(state, target)`` returns the certified
    time-optimal plan from a measured state (see :mod:`crane_ocp.planner`).

    A subclass says what the family's state, target, bounds and pipeline are
    (:meth:`start`, :meth:`goal`, :meth:`parameters`, :meth:`solve_full`,
    :meth:`shaped_stop`); the warm path, the full path and the fallback are written once here.

    Parameters
    ----------
    rope_length : float
        l (m) of the plans unless a call gives another.
    max_acceleration : float
        a_max (m/s^2): ``|u| <= a_max``.
    gravity : float
        g (m/s^2).
    max_iterations : int
        Newton step cap of the warm path.
    global_check : bool
        Run the pipeline's independent global check on the full path (slower, seconds).
    """

    #: Names of the entries of a state vector of the family.
    STATES: tuple[str, ...] = TRANSFER_STATES
    #: Fixed terminal states (indices into [position, speed, sway_angle, sway_rate]).
    TERMINAL: tuple[int, ...] = (0, 1, 2, 3)

    def __init__(self, *, rope_length: float, max_acceleration: float,
                 gravity: float = GRAVITY, max_iterations: int = 8,
                 global_check: bool = False) -> None:
        self.rope_length = require_magnitude("rope_length", rope_length)
        self.max_acceleration = require_magnitude("max_acceleration", max_acceleration)
        self.gravity = require_magnitude("gravity", gravity)
        self.max_iterations = require_integer("max_iterations", max_iterations, minimum=1)
        self.global_check = bool(global_check)
        self._last: Plan | None = None  # the last plan returned
        self._valid: Plan | None = None  # the last certified plan with a structure
        self._valid_offset = 0.0  # s from the start of _valid to that of _last

    # ------------------------------------------------------------------ family hooks
    @abc.abstractmethod
    def start(self, state: Any) -> np.ndarray:
        """The validated measured state as ``[position, speed, sway_angle, sway_rate]``.

        Parameters
        ----------
        state : array_like
            The family's state vector (:attr:`STATES`).
        """

    @abc.abstractmethod
    def goal(self, target: Any) -> float:
        """The validated target (the family's unit).

        Parameters
        ----------
        target : float
            The family's target.
        """

    @abc.abstractmethod
    def parameters(self, start: np.ndarray, goal: float, rope_length: float) -> np.ndarray:
        """The parameter vector of the switching-time functions
        (:data:`~crane_ocp.planner.switching.PARAMETERS`).

        Parameters
        ----------
        start : numpy.ndarray
            ``[position, speed, sway_angle, sway_rate]``.
        goal : float
            The validated target.
        rope_length : float
            l (m).
        """

    @abc.abstractmethod
    def solve_full(self, start: np.ndarray, goal: float, rope_length: float) -> Any:
        """The pipeline's result from ``start`` (a result with ``certified``, ``status`` and
        the refined ``structure``), or raise :class:`~crane_ocp.errors.CraneOCPError`.

        Parameters
        ----------
        start : numpy.ndarray
            ``[position, speed, sway_angle, sway_rate]``.
        goal : float
            The validated target.
        rope_length : float
            l (m).
        """

    @abc.abstractmethod
    def shaped_stop(self, start: np.ndarray, goal: float,
                    rope_length: float) -> tuple[np.ndarray, np.ndarray]:
        """The safe fallback's arcs ``(durations s, accelerations m/s^2)``.

        Parameters
        ----------
        start : numpy.ndarray
            ``[position, speed, sway_angle, sway_rate]``.
        goal : float
            The validated target.
        rope_length : float
            l (m).
        """

    # ------------------------------------------------------------------ public
    @property
    def last_plan(self) -> Plan | None:
        """The last plan returned (``None`` before the first or after :meth:`reset`)."""
        return self._last

    def prepare(self, limit: int | None = None) -> int:
        """Build the switching functions the warm path may need next (tens of ms each), for
        idle time between re-plans: a warm plan on a new structure leaves the functions of its
        own variants unbuilt (the full path builds them at once).

        Parameters
        ----------
        limit : int, optional
            Build at most this many functions (default: all that are missing).

        Returns
        -------
        int
            The number of functions built.
        """
        budget = None if limit is None else require_integer("limit", limit, minimum=0)
        built = 0
        last = self._valid
        if last is None or not last.sequence:
            return 0
        sequence = _plan_sequence(last, self.TERMINAL)
        for variant in _variants(sequence):
            if budget is not None and built >= budget:
                break
            if not is_built(variant):
                switching_functions(variant)
                built += 1
        return built

    def reset(self) -> None:
        """Forget the last plan: the next :meth:`plan` takes the full path."""
        self._last = self._valid = None
        self._valid_offset = 0.0

    def plan(self, state: Any, target: Any, rope_length: float | None = None, *,
             elapsed: float | None = None, allow_full: bool = True,
             previous: Plan | None = None) -> Plan:
        """The time-optimal plan from the measured ``state`` to ``target``.

        Parameters
        ----------
        state : array_like
            The measured state (:attr:`STATES`, SI units).
        target : float
            The family's target (the transfer's position in m, the acceleration's speed in
            m/s).
        rope_length : float, optional
            l (m) to plan with (e.g. an estimate); default the planner's.
        elapsed : float, optional
            Time (s) since the start of the last plan returned; default: found by projecting
            ``state`` on the last certified plan's trajectory.
        allow_full : bool
            Whether the full pipeline may run (seconds) when the warm path fails; if not,
            the fallback is returned then.
        previous : Plan, optional
            Warm-start from this certified plan instead of the planner's last one
            (``elapsed`` then counts from its start).

        Returns
        -------
        Plan
        """
        start = self.start(state)
        goal = self.goal(target)
        rope = self.rope_length if rope_length is None else require_magnitude(
            "rope_length", rope_length)
        since = None if elapsed is None else require_nonnegative("elapsed", elapsed)
        p = self.parameters(start, goal, rope)
        why = "no previous plan"
        plan: Plan | None = None
        if previous is not None:
            if not (previous.certified and previous.sequence):
                raise InvalidParameterError("previous", "must be a certified plan with a "
                                            "structure", previous.status)
            self._valid, self._valid_offset = previous, 0.0
        valid_elapsed = None if since is None else since + self._valid_offset
        if self._valid is not None:
            if valid_elapsed is None:
                valid_elapsed = self._locate(self._valid, start)
            plan, why = self._warm(self._valid, start, p, valid_elapsed)
        if plan is None and allow_full:
            plan, why_full = self._full(start, goal, rope, p)
            why = f"{why}; {why_full}" if plan is None else why
        if plan is None:
            plan = self._fallback(start, goal, rope, p, valid_elapsed, why)
        self._remember(plan, since)
        return plan

    # ------------------------------------------------------------------ the paths
    def _remember(self, plan: Plan, since: float | None) -> None:
        if plan.certified and plan.sequence:
            self._valid, self._valid_offset = plan, 0.0
        elif self._valid is not None:
            self._valid_offset += since or 0.0
        self._last = plan

    def _locate(self, last: Plan, start: np.ndarray) -> float:
        """The time on ``last`` whose state is nearest ``start`` (scaled), on 513 points."""
        times = np.linspace(0.0, last.final_time, 513)
        states = propagate(last.durations, last.levels, last.initial_state, last.rope_length,
                           last.gravity, times)
        p = self.parameters(start, 0.0, last.rope_length)
        scale = np.asarray(scales(p))
        used = np.array(self.STATES_MASK)
        error = np.sum(((states - start) / scale)[:, used] ** 2, axis=1)
        return float(times[int(np.argmin(error))])

    #: Which of [position, speed, sway_angle, sway_rate] locate a state on a plan.
    STATES_MASK: tuple[bool, ...] = (True, True, True, True)

    def _remaining(self, last: Plan, start: np.ndarray, p: np.ndarray,
                   elapsed: float) -> _Arcs | str:
        """The last plan's arcs after ``elapsed`` (s), the current one shortened; a state in
        a cruise below its bound gets a bang arc back to the bound first."""
        ends = last.switch_times
        period = 2.0 * math.pi * math.sqrt(p[8] / p[9])
        first = int(np.searchsorted(ends, elapsed + 1e-9 * period, side="right"))
        if first >= len(ends):
            return "the last plan is finished"
        durations = ends[first:] - np.concatenate([[elapsed], ends[first:-1]])
        durations[0] = ends[first] - elapsed
        signs = np.sign(last.levels[first:]).astype(int)
        bounds = last.cruise_bounds[first:].astype(int)
        levels = tuple(int(s) for s in signs)
        held = tuple(int(b) for b in bounds)
        # the multipliers of the conditions left: the terminal ones, then the remaining
        # cruises' entries (a cruise now first has none)
        terminal = len(self.TERMINAL)
        old_entries = [i for i, b in enumerate(last.cruise_bounds) if b and i > 0]
        carried = [last.multipliers[terminal + k] for k, i in enumerate(old_entries)
                   if i > first] if len(last.multipliers) else []
        multipliers = (np.concatenate([last.multipliers[:terminal], carried])
                       if len(last.multipliers) else None)
        if held[0]:
            bound = p[13] if held[0] > 0 else p[12]
            gap = bound - start[1]
            if abs(gap) > 1e-9 * max(abs(p[12]), abs(p[13])):
                if gap * held[0] < 0.0:
                    return "the measured speed is beyond the cruise's bound"
                # back to the bound on the bang arc of the bound's side, then the cruise
                levels, held = (held[0], *levels), (0, *held)
                durations = np.concatenate([[abs(gap) / self.max_acceleration], durations])
                if multipliers is not None:
                    entry = ([last.multipliers[terminal + old_entries.index(first)]]
                             if first in old_entries else [0.0])
                    multipliers = np.concatenate([multipliers[:terminal], entry,
                                                  multipliers[terminal:]])
        return _Arcs(Sequence(levels, held, self.TERMINAL), durations, multipliers)

    def _solve_arcs(self, arcs: _Arcs, p: np.ndarray) -> tuple[NewtonResult, str]:
        held = arcs.sequence.bounds[0]
        if held:
            bound = p[13] if held > 0 else p[12]
            if abs(p[1] - bound) <= 1e-9 * max(abs(p[12]), abs(p[13])):
                p = p.copy()
                p[1] = bound  # a cruise first: on its bound (to rounding)
        functions = switching_functions(arcs.sequence)
        result = newton(functions, arcs.durations, p, self.max_iterations,
                        multipliers=arcs.multipliers)
        return result, certify(functions, result, p).reason

    def _warm(self, last: Plan, start: np.ndarray, p: np.ndarray,
              elapsed: float) -> tuple[Plan | None, str]:
        arcs = self._remaining(last, start, p, elapsed)
        if isinstance(arcs, str):
            return None, f"warm path: {arcs}"
        iterations = 0
        reasons = []
        for trial in _room(arcs, 1e-3 * 2.0 * math.pi * math.sqrt(p[8] / p[9])):
            result, reason = self._solve_arcs(trial, p)
            iterations += result.iterations
            if reason == "certified":
                return self._make(trial.sequence, result.durations, p, "warm", True,
                                  "certified", iterations, result.multipliers), "certified"
            reasons.append(f"{trial.sequence.label}: {reason}")
        return None, "warm path: " + "; ".join(reasons)

    def _make(self, sequence: Sequence, durations: np.ndarray, p: np.ndarray, path: str,
              certified: bool, status: str, iterations: int,
              multipliers: np.ndarray | None = None) -> Plan:
        levels = np.array([p[10], 0.0, p[11]])[np.array(sequence.levels) + 1]
        ends = np.cumsum(durations)
        return Plan(levels=levels, switch_times=ends,
                    final_time=float(ends[-1]), path=path, certified=certified,
                    status=status, iterations=iterations, initial_state=p[:4].copy(),
                    rope_length=float(p[8]), gravity=float(p[9]), sequence=sequence.label,
                    cruise_bounds=np.asarray(sequence.bounds, dtype=int),
                    state_names=self.STATES,
                    multipliers=np.zeros(0) if multipliers is None else multipliers.copy())

    def _full(self, start: np.ndarray, goal: float, rope: float,
              p: np.ndarray) -> tuple[Plan | None, str]:
        try:
            result = self.solve_full(start, goal, rope)
        except CraneOCPError as error:
            return None, f"full path refused: {error}"
        if not result.certified:
            return None, f"full path not certified ({result.status})"
        arcs = self._structure_arcs(result.structure, p)
        if arcs is None:
            return None, "full path: a structure the warm path cannot represent"
        # polished on exact arcs by the warm path's own Newton and certificate; arcs the
        # polish makes vanish (a dip of microseconds where the grid rounds a start on a
        # bound) are dropped and the rest polished again
        period = 2.0 * math.pi * math.sqrt(rope / self.gravity)
        for _ in range(3):
            polished, reason = self._solve_arcs(arcs, p)
            tiny = polished.durations < 1e-6 * period
            if reason == "certified" or not np.any(tiny) or np.all(tiny):
                break
            arcs = _merged(arcs, ~tiny, polished.durations, self.TERMINAL)
        ours = reason == "certified"
        _prebuild(arcs.sequence)
        durations = polished.durations if ours else arcs.durations
        status = "certified" if ours else (
            f"certified by the pipeline (the warm path's certificate: {reason})")
        return self._make(arcs.sequence, durations, p, "full", True, status, 0,
                          polished.multipliers if ours else None), "certified"

    def _structure_arcs(self, structure: Structure | None, p: np.ndarray) -> _Arcs | None:
        """The refined structure's arcs as a :class:`Sequence` with their durations."""
        if structure is None:
            return None
        levels, held, durations = [], [], []
        vscale = max(abs(p[12]), abs(p[13]))
        speed = float(p[1])  # at the start of each arc, from the arcs' mean accelerations
        for arc in structure.arcs:
            entry, speed = speed, speed + arc.values[0] * arc.duration
            if arc.duration <= 1e-12:
                continue
            speeds = [value for name, value in arc.held_states if name == "speed"]
            if not speeds and arc.levels[0] == "interior" and abs(arc.values[0]) <= (
                    1e-6 * max(abs(p[10]), abs(p[11]))):
                speeds = [entry]  # a coast: a cruise when it starts on a speed bound
            if speeds:
                if abs(speeds[0] - p[13]) <= 1e-6 * vscale:
                    held.append(1)
                elif abs(speeds[0] - p[12]) <= 1e-6 * vscale:
                    held.append(-1)
                else:
                    return None
                levels.append(0)
            elif arc.levels[0] in ("upper", "lower"):
                held.append(0)
                levels.append(1 if arc.levels[0] == "upper" else -1)
            else:
                return None
            durations.append(arc.duration)
        if not durations:
            return None
        return _Arcs(Sequence(tuple(levels), tuple(held), self.TERMINAL), np.array(durations))

    def _fallback(self, start: np.ndarray, goal: float, rope: float, p: np.ndarray,
                  elapsed: float | None, why: str) -> Plan:
        last = self._valid
        if last is not None and elapsed is not None and elapsed < last.final_time:
            durations = last.switch_times - elapsed
            keep = durations > 0.0
            durations = np.diff(np.concatenate([[0.0], durations[keep]]))
            levels = last.levels[keep]
            nodes = propagate(durations, levels, start, rope, self.gravity,
                              np.cumsum(durations))
            scale = scales(p)
            error = max(abs(nodes[-1, i] - p[4 + i]) / scale[i] for i in self.TERMINAL)
            speeds = nodes[:, 1]
            slack = 1e-6 * max(abs(p[12]), abs(p[13]))
            if error <= FALLBACK_TOLERANCE and np.all(speeds <= p[13] + slack) and np.all(
                    speeds >= p[12] - slack):
                return Plan(levels=levels, switch_times=np.cumsum(durations),
                            final_time=float(np.sum(durations)), path="fallback",
                            certified=False,
                            status=f"fallback: the last valid plan shifted by {elapsed:.3f} s "
                                   f"(scaled terminal error {error:.1e}; {why})",
                            iterations=0, initial_state=start.copy(), rope_length=rope,
                            gravity=self.gravity, state_names=self.STATES)
        durations, levels = self.shaped_stop(start, goal, rope)
        return Plan(levels=levels, switch_times=np.cumsum(durations),
                    final_time=float(np.sum(durations)), path="fallback", certified=False,
                    status=f"fallback: shaped stop ({why})", iterations=0,
                    initial_state=start.copy(), rope_length=rope, gravity=self.gravity,
                    state_names=self.STATES)

    # ------------------------------------------------------------------ shared helpers
    def _state_vector(self, state: Any) -> np.ndarray:
        """``state`` as a float vector of the family's length, finite, with a sway angle
        inside the model's range ``|phi| < pi/2``."""
        try:
            vector = np.asarray(state, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InvalidParameterError("state", "must be a sequence of real numbers "
                                        f"{self.STATES}", state) from None
        if vector.shape != (len(self.STATES),):
            raise InvalidParameterError("state", f"must have {len(self.STATES)} entries "
                                        f"{self.STATES}", state)
        if not np.all(np.isfinite(vector)):
            raise InvalidParameterError("state", "must be finite (not NaN or infinite)", state)
        sway = vector[self.STATES.index("sway_angle")]
        if abs(sway) >= math.pi / 2:
            raise InvalidParameterError("state", "sway_angle must lie within (-pi/2, pi/2) "
                                        "rad, the pendulum model's range", state)
        return vector

    def _shaped_speed_change(self, speed: float, goal_speed: float,
                             rope: float) -> tuple[np.ndarray, np.ndarray]:
        """A ZV-shaped speed change (two half-amplitude steps half a period apart): it adds
        no sway of its own to the load."""
        half = math.pi * math.sqrt(rope / self.gravity)
        change = goal_speed - speed
        if abs(change) <= 1e-12:
            return np.array([half]), np.array([0.0])
        length = abs(change) / self.max_acceleration
        edges = np.unique([0.0, length, half, half + length])
        middle = 0.5 * (edges[1:] + edges[:-1])
        covered = ((middle < length).astype(float)
                   + ((middle > half) & (middle < half + length)).astype(float))
        return np.diff(edges), 0.5 * math.copysign(self.max_acceleration, change) * covered


class TransferPlanner(Planner):
    """The transfer to a target position, from any measured state (constant rope).

    Parameters
    ----------
    rope_length : float
        l (m).
    max_speed : float
        vmax (m/s): ``|speed| <= vmax``.
    max_acceleration : float
        a_max (m/s^2): ``|u| <= a_max``.
    gravity : float
        g (m/s^2).
    max_iterations : int
        Newton step cap of the warm path.
    global_check : bool
        Run the pipeline's independent global check on the full path.

    Examples
    --------
    >>> planner = TransferPlanner(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    >>> plan = planner.plan((0.0, 0.0, 0.0, 0.0), 50.0)
    >>> plan.path, round(plan.final_time, 6)
    ('full', 20.252229)
    """

    STATES = TRANSFER_STATES
    TERMINAL = (0, 1, 2, 3)

    def __init__(self, rope_length: float, max_speed: float, max_acceleration: float,
                 gravity: float = GRAVITY, *, max_iterations: int = 8,
                 global_check: bool = False) -> None:
        super().__init__(rope_length=rope_length, max_acceleration=max_acceleration,
                         gravity=gravity, max_iterations=max_iterations,
                         global_check=global_check)
        self.max_speed = require_magnitude("max_speed", max_speed)
        self._solvers: dict[int, TransferSolver] = {}

    def start(self, state: Any) -> np.ndarray:
        vector = self._state_vector(state)
        slack = 1e-9 * self.max_speed
        if abs(vector[1]) > self.max_speed and abs(vector[1]) <= self.max_speed + slack:
            vector[1] = math.copysign(self.max_speed, vector[1])  # on the bound to rounding
        return vector

    def goal(self, target: Any) -> float:
        return require_finite("target", target)

    def parameters(self, start: np.ndarray, goal: float, rope_length: float) -> np.ndarray:
        a, v = self.max_acceleration, self.max_speed
        return np.array([*start, goal, 0.0, 0.0, 0.0, rope_length, self.gravity, -a, a, -v, v])

    def solve_full(self, start: np.ndarray, goal: float, rope_length: float) -> Any:
        # the pipeline moves from its origin to distance > 0: shift the frame (the problem
        # does not depend on where the origin is)
        distance = goal if goal > 0.0 else 1.0 + abs(goal - start[0])
        shift = distance - goal
        spec = TransferSpec(distance, rope_length, self.max_speed, self.max_acceleration,
                            self.gravity)
        intervals = spec.sized_intervals()
        solver = self._solvers.get(intervals)
        if solver is None:
            solver = self._solvers[intervals] = TransferSolver(intervals=intervals)
        initial: Mapping[str, float] = dict(zip(TRANSFER_STATES, (start[0] + shift, *start[1:]),
                                                strict=True))
        return solver.solve_spec(spec, baselines=False, nonlinear=False,
                                 global_check=self.global_check, initial_state=initial)

    def shaped_stop(self, start: np.ndarray, goal: float,
                    rope_length: float) -> tuple[np.ndarray, np.ndarray]:
        return self._shaped_speed_change(float(start[1]), 0.0, rope_length)


class AccelerationPlanner(Planner):
    """Hong's acceleration problem (bang-bang mode, ``|u| <= a_max``): reach a target speed
    sway-free in minimum time, ``0 <= speed <= target``, from a measured state.

    Parameters
    ----------
    rope_length : float
        l (m).
    max_acceleration : float
        a_max (m/s^2).
    gravity : float
        g (m/s^2).
    max_iterations : int
        Newton step cap of the warm path.
    global_check : bool
        Run the pipeline's independent global check on the full path.

    Examples
    --------
    >>> planner = AccelerationPlanner(rope_length=20.0, max_acceleration=1.0)
    >>> plan = planner.plan((0.0, 0.0, 0.0), 3.0)
    >>> plan.sequence, round(plan.final_time, 6)
    ('+ - +', 5.700637)
    """

    STATES = ACCELERATION_STATES
    TERMINAL = (1, 2, 3)
    STATES_MASK = (False, True, True, True)

    def __init__(self, rope_length: float, max_acceleration: float, gravity: float = GRAVITY,
                 *, max_iterations: int = 8, global_check: bool = False) -> None:
        super().__init__(rope_length=rope_length, max_acceleration=max_acceleration,
                         gravity=gravity, max_iterations=max_iterations,
                         global_check=global_check)
        self._solvers: dict[int, AccelerationSolver] = {}

    def start(self, state: Any) -> np.ndarray:
        return np.concatenate([[0.0], self._state_vector(state)])

    def goal(self, target: Any) -> float:
        return require_positive("target_speed", target)

    def plan(self, state: Any, target_speed: Any, rope_length: float | None = None, *,
             elapsed: float | None = None, allow_full: bool = True,
             previous: Plan | None = None) -> Plan:
        """The time-optimal acceleration from the measured ``state`` to ``target_speed``.

        Parameters
        ----------
        state : array_like
            ``(speed m/s, sway_angle rad, sway_rate rad/s)``.
        target_speed : float
            The speed to reach sway-free (m/s), > 0; also the speed bound
            ``0 <= speed <= target_speed``.
        rope_length : float, optional
            l (m) to plan with; default the planner's.
        elapsed : float, optional
            Time (s) since the start of the last plan returned (default: found by projection).
        allow_full : bool
            Whether the full pipeline may run when the warm path fails.
        previous : Plan, optional
            Warm-start from this certified plan instead of the planner's last one.

        Returns
        -------
        Plan
        """
        return super().plan(state, target_speed, rope_length, elapsed=elapsed,
                            allow_full=allow_full, previous=previous)

    def parameters(self, start: np.ndarray, goal: float, rope_length: float) -> np.ndarray:
        a = self.max_acceleration
        return np.array([*start, 0.0, goal, 0.0, 0.0, rope_length, self.gravity, -a, a,
                         0.0, goal])

    def solve_full(self, start: np.ndarray, goal: float, rope_length: float) -> Any:
        spec = AccelerationSpec(rope_length, goal, self.max_acceleration, "bang-bang",
                                self.gravity)
        intervals = spec.sized_intervals()
        solver = self._solvers.get(intervals)
        if solver is None:
            solver = self._solvers[intervals] = AccelerationSolver(mode="bang-bang",
                                                                   intervals=intervals)
        initial = dict(zip(ACCELERATION_STATES, start[1:], strict=True))
        result = solver.solve_spec(spec, global_check=self.global_check,
                                   initial_state=initial)
        return _AccelerationView(result)

    def shaped_stop(self, start: np.ndarray, goal: float,
                    rope_length: float) -> tuple[np.ndarray, np.ndarray]:
        return self._shaped_speed_change(float(start[1]), goal, rope_length)


@dataclass(frozen=True)
class _AccelerationView:
    """An acceleration result read as the planner reads a result (``certified``,
    ``status``, ``structure``)."""

    result: Any

    @property
    def certified(self) -> bool:
        return bool(self.result.certified)

    @property
    def status(self) -> str:
        return str(self.result.status)

    @property
    def structure(self) -> Structure | None:
        refinement = self.result.refinement
        return None if refinement is None else refinement.structure
