"""Switching structure: arc detection, refinement, and a certificate from the minimum principle.

A grid solution of a time-optimal problem is only as good as its grid: the switching times
fall inside control intervals. This module

1. detects the arc sequence of every input (on its upper bound, its lower bound, or strictly
   inside) and estimates each switching time below the grid spacing from the input's area on
   the interval that contains the switch (:func:`detect_structure`); an interior arc on which
   a state sits on its bound (a cruise at the speed limit) is a *state-constrained* arc
   (:attr:`Arc.held_states`), and short excursions off the bound inside it become bound arcs;
2. re-solves the problem as a multi-stage problem with one stage per arc, inputs on bound arcs
   fixed to the bound, states of state-constrained arcs held on their bound, and the arc
   durations free, propagated exactly for a linear model and by CVODES at tight tolerance
   otherwise (:func:`refine`); boundary arcs too short for the grid are tried where a switch
   meets a state bound;
3. verifies the refined solution (:class:`Certificate`): terminal conditions by independent
   re-simulation, and the switching function ``sigma_j = lambda^T df/du_j`` of the minimum
   principle (Hong et al. eq. (16)-(17)) from the costates, which must vanish at every
   switching time and have the sign that selects the bound on every bound arc.

The same mechanism serves any model and any multi-stage problem: arcs are found per stage
and per input, and the arcs of all inputs are merged.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.adjoint import (
    DenseCostates,
    cost_key,
    dense_costates,
    exact_step,
    propagate_exact,
    propagate_piecewise,
)
from crane_ocp.errors import SolverFailedError, require_choice
from crane_ocp.problem import DurationSum, FreeTime, Lagrange, MinimumTime, Problem, Stage
from crane_ocp.simulate import PiecewiseConstant, simulate
from crane_ocp.solution import Solution
from crane_ocp.transcription import (
    CVODES,
    Exact,
    Guess,
    MultipleShooting,
    SolverOptions,
    TranscribedProblem,
    build,
    interval_bound,
    structure_key,
)

__all__ = ["Arc", "Structure", "Certificate", "Refinement", "detect_structure", "refine",
           "certify", "repaired_structure"]

UPPER, LOWER, INTERIOR, FIXED = "upper", "lower", "interior", "fixed"
#: Level of an input held by a path constraint: ``"path:<constraint index>:<upper|lower>"``.
PATH = "path"
_SIGN = {UPPER: "+", LOWER: "-", INTERIOR: "0", FIXED: "="}


def _sign(level: str) -> str:
    """One character for a level: ``>`` (``<``) for an input that holds a path constraint on
    its upper (lower) bound."""
    if level.startswith(PATH):
        return ">" if level.endswith(UPPER) else "<"
    return _SIGN[level]


def _path_level(index: int, side: str) -> str:
    return f"{PATH}:{index}:{side}"


def _parse_path_level(level: str) -> tuple[int, str]:
    _, index, side = level.split(":")
    return int(index), side


@dataclass(frozen=True)
class Arc:
    """A time span on which every input keeps its level.

    Attributes
    ----------
    stage : int
        Index of the stage of the original problem the arc lies in.
    start, end : float
        Times (s).
    levels : tuple of str
        Per input: ``"upper"``, ``"lower"``, ``"interior"`` or ``"fixed"``.
    values : tuple of float
        Per input: the bound value on a bound arc, the mean input otherwise.
    held_states : tuple of (str, float)
        States that stay on one of their bounds throughout the arc, with that bound (in the
        state's unit): the arc is *state-constrained* (e.g. a cruise at the speed limit).
        Empty for an unconstrained arc.
    """

    stage: int
    start: float
    end: float
    levels: tuple[str, ...]
    values: tuple[float, ...]
    held_states: tuple[tuple[str, float], ...] = ()

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def label(self) -> str:
        """One character per input: ``+`` upper, ``-`` lower, ``0`` interior, ``=`` fixed,
        ``>``/``<`` holding a path constraint on its upper/lower bound (the input follows that
        constraint's law)."""
        return "".join(_sign(level) for level in self.levels)


@dataclass(frozen=True)
class Structure:
    """The arc sequence of a solution.

    Attributes
    ----------
    arcs : tuple of Arc
    input_names : tuple of str
    """

    arcs: tuple[Arc, ...]
    input_names: tuple[str, ...]

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s) at which some input changes level inside a stage."""
        return tuple(b.start for a, b in zip(self.arcs[:-1], self.arcs[1:], strict=True)
                     if a.stage == b.stage and a.levels != b.levels)

    def input_switch_times(self, name: str) -> tuple[float, ...]:
        """Times (s) at which input ``name`` changes level.

        Parameters
        ----------
        name : str
            Name of an input of the model.
        """
        j = self.input_names.index(name)
        return tuple(b.start for a, b in zip(self.arcs[:-1], self.arcs[1:], strict=True)
                     if a.levels[j] != b.levels[j])

    def input_arcs(self, name: str) -> tuple[tuple[str, float, float], ...]:
        """Arcs of input ``name`` alone: ``(sign, start, end)`` with the signs of
        :attr:`Arc.label` (``+ - 0 =``), consecutive arcs of one level merged, empty arcs
        dropped (times in s).

        Parameters
        ----------
        name : str
            Name of an input of the model.
        """
        j = self.input_names.index(name)
        merged: list[list] = []
        for arc in self.arcs:
            if arc.duration <= 0.0:
                continue
            sign = _sign(arc.levels[j])
            if merged and merged[-1][0] == sign:
                merged[-1][2] = arc.end
            else:
                merged.append([sign, arc.start, arc.end])
        return tuple((str(a), float(b), float(c)) for a, b, c in merged)

    @property
    def sequence(self) -> str:
        """Arc labels joined by spaces, e.g. ``"+ - +"`` for bang-bang with one input."""
        return " ".join(a.label for a in self.arcs)

    @property
    def durations(self) -> np.ndarray:
        return np.array([a.duration for a in self.arcs])

    def nonempty(self, tolerance: float = 1e-9) -> Structure:
        """The arcs longer than ``tolerance`` times the total duration (at least ``tolerance``
        s), neighbours of one stage with equal levels merged: the structure as people read it.
        (The arcs no longer match the stages of a refined solution one to one.)

        Parameters
        ----------
        tolerance : float
            Relative length below which an arc is dropped.
        """
        if not self.arcs:
            return self
        total = self.arcs[-1].end - self.arcs[0].start
        shortest = tolerance * max(total, 1.0)
        kept: list[Arc] = []
        for arc in self.arcs:
            if arc.duration <= shortest:
                continue
            last = kept[-1] if kept else None
            if (last is not None and last.stage == arc.stage and last.levels == arc.levels
                    and last.held_states == arc.held_states):
                kept[-1] = Arc(last.stage, last.start, arc.end, last.levels, last.values,
                               last.held_states)
            else:
                kept.append(arc)
        return Structure(tuple(kept), self.input_names)

    # ----------------------------------------------------- readers' views of the arcs
    def without_empty(self, tolerance: float = 1e-12) -> Structure:
        """The arcs longer than ``tolerance`` (s), in order, nothing merged (unlike
        :meth:`nonempty`, neighbours with equal levels stay apart).

        Parameters
        ----------
        tolerance : float
            Shortest kept duration (s).

        Returns
        -------
        Structure
        """
        return Structure(tuple(a for a in self.arcs if a.duration > tolerance),
                         self.input_names)

    @property
    def boundaries(self) -> tuple[float, ...]:
        """Start times (s) of every arc after the first: where one arc ends and the next
        begins, whether or not a level changes (compare :attr:`switch_times`)."""
        return tuple(float(a.start) for a in self.arcs[1:])

    def angles(self, omega: float) -> tuple[float, ...]:
        """Arc durations as pendulum angles ``omega * duration`` (rad), one per arc.

        Parameters
        ----------
        omega : float
            Natural frequency ``sqrt(g / l)`` (rad/s).

        Returns
        -------
        tuple of float
            For the bang-bang optimum ``+ - +`` of Hong et al., ``(xi, eta, xi)``.
        """
        return tuple(float(omega * a.duration) for a in self.arcs)

    def switching_angles(self, omega: float, outer: str = "+") -> tuple[float, float] | None:
        """Hong et al.'s ``(xi, eta)`` (rad) of a three-arc structure whose first and last arcs
        have the label ``outer``, else ``None``.

        Parameters
        ----------
        omega : float
            ``sqrt(g / l)`` (rad/s).
        outer : str
            :attr:`Arc.label` of the first and last arc.

        Returns
        -------
        tuple of 2 floats or None
        """
        if len(self.arcs) != 3 or not self.arcs[0].label == self.arcs[2].label == outer:
            return None
        xi, eta, _ = self.angles(omega)
        return xi, eta

    def marked_sequence(self, marker: str = "*") -> str:
        """:attr:`sequence` with ``marker`` after every state-constrained arc, e.g.
        ``"+ 0* - + 0* -"`` (``0*``: a cruise on the speed limit).

        Parameters
        ----------
        marker : str
            Appended to the label of every state-constrained arc.
        """
        return " ".join(a.label + (marker if a.held_states else "") for a in self.arcs)

    def relabel(self, name: str, mapping: dict[str, str],
                default: str | None = None) -> tuple[tuple[str, float, float], ...]:
        """The arcs of input ``name`` (:meth:`input_arcs`) under other labels.

        Parameters
        ----------
        name : str
            Input name.
        mapping : dict of str to str
            New label by sign of :attr:`Arc.label` (``+ - 0 = > <``).
        default : str, optional
            Label of the signs missing from ``mapping``; ``None`` keeps the sign.

        Returns
        -------
        tuple of (str, float, float)
            ``(label, start, end)`` with times in s.
        """
        return tuple((mapping.get(sign, sign if default is None else default), start, end)
                     for sign, start, end in self.input_arcs(name))


def _bounds_of(stage: Stage, name: str) -> tuple[float, float]:
    return stage.input_bounds.get(name, (-math.inf, math.inf))


def _input_arcs(
    t: np.ndarray, u: np.ndarray, lo: float, hi: float, tolerance: float, max_transition: int,
    path_labels: Sequence[str] | None = None,
) -> list[tuple[float, float, str]]:
    """Arcs (start, end, level) of one input on one stage from its interval values;
    ``path_labels`` names, per interval, the path-constraint level that holds the input there
    (empty where none does)."""
    span = hi - lo if math.isfinite(hi - lo) else 1.0
    tol = tolerance * span
    labels = np.where(u >= hi - tol, UPPER, np.where(u <= lo + tol, LOWER, INTERIOR)).tolist()
    if path_labels is not None:
        labels = [held if lab == INTERIOR and held else lab
                  for lab, held in zip(labels, path_labels, strict=True)]
    runs: list[list] = []  # [label, first, last] interval indices
    for k, lab in enumerate(labels):
        if runs and runs[-1][0] == lab:
            runs[-1][2] = k
        else:
            runs.append([lab, k, k])
    value = {UPPER: hi, LOWER: lo}
    h = np.diff(t)
    arcs: list[tuple[float, float, str]] = []
    for r, (lab, a, b) in enumerate(runs):
        start, end = t[a], t[b + 1]
        short = (b - a + 1) <= max_transition
        before = runs[r - 1][0] if r > 0 else None
        after = runs[r + 1][0] if r + 1 < len(runs) else None
        held = [x for x in (before, after) if x is not None and x.startswith(PATH)]
        if lab == INTERIOR and short and held and before is not None and after is not None \
                and INTERIOR not in (before, after):
            # Between arcs held by a path constraint (or a bound): split in the middle; the
            # refinement moves the junction to its optimum.
            middle = 0.5 * (start + end)
            arcs += [(start, middle, before), (middle, end, after)]
        elif lab == INTERIOR and short and (before in value or after in value):
            area = float(np.sum(h[a:b + 1] * u[a:b + 1]))
            if before in value and after in value and before != after:
                # One switch inside: area(u) = (ts - start) v_before + (end - ts) v_after.
                vb, va = value[before], value[after]
                ts = start + (area - (end - start) * va) / (vb - va)
                ts = float(np.clip(ts, start, end))
                arcs.append((start, ts, before))
                arcs.append((ts, end, after))
            elif before in value and after in value:
                # A short opposite arc (a notch) centred in the run.
                vs = value[before]
                vo = value[LOWER if before == UPPER else UPPER]
                d = float(np.clip((area - (end - start) * vs) / (vo - vs), 0.0, end - start))
                centre = float(np.sum(h[a:b + 1] * t[a:b + 1] + h[a:b + 1] ** 2 / 2) /
                               (end - start))
                lo_t = float(np.clip(centre - d / 2, start, end - d))
                other = LOWER if before == UPPER else UPPER
                arcs += [(start, lo_t, before), (lo_t, lo_t + d, other),
                         (lo_t + d, end, before)]
            else:
                # At a stage edge: the neighbouring bound level with a shortened duration.
                level = before if before in value else after  # one of them is a bound
                arcs.append((start, end, level if level is not None else lab))
        else:
            arcs.append((start, end, lab))
    merged: list[tuple[float, float, str]] = []
    for start, end, lab in arcs:
        if merged and merged[-1][2] == lab:
            merged[-1] = (merged[-1][0], end, lab)
        else:
            merged.append((start, end, lab))
    return merged


def _path_labels(solution: Solution, stage: int, tolerance: float) -> list[list[str]]:
    """Per input and interval of ``stage``: the level ``path:<j>:<side>`` where path
    constraint ``j`` is on its bound ``side`` at the points where it is imposed and is affine
    in that input, which alone of the inputs it involves; ``""`` elsewhere."""
    model, spec = solution.model, solution.problem.stages[stage]
    first = int(np.sum(solution.intervals[:stage]))
    count = solution.intervals[stage]
    labels = [[""] * count for _ in range(model.nu)]
    if spec.input_laws:
        return labels
    ks = np.arange(first, first + count)
    p = np.repeat(solution.parameters[:, None], count, axis=1)
    for index, pc in enumerate(spec.path_constraints):
        involved = [j for j in range(model.nu) if ca.depends_on(pc.expression, model.u[j])]
        if len(involved) != 1:
            continue
        j = involved[0]
        slope = ca.jacobian(pc.expression, model.u[j])
        if ca.depends_on(slope, model.u):
            continue  # not affine in the input: no law to hold it
        g = model.time_function(pc.expression)
        t = solution.time
        values = [np.asarray(g(t[None, ks], solution.states[:, ks], solution.inputs[:, ks],
                               p)).ravel()]
        if pc.enforce == "intervals":
            values.append(np.asarray(g(t[None, ks + 1], solution.states[:, ks + 1],
                                       solution.inputs[:, ks], p)).ravel())
        finite = [b for b in (pc.lower, pc.upper) if math.isfinite(b)]
        scale = tolerance * max([1.0, *map(abs, finite)]
                                + ([pc.upper - pc.lower] if len(finite) == 2 else []))
        for side, bound in (("upper", pc.upper), ("lower", pc.lower)):
            if not math.isfinite(bound):
                continue
            reached = np.max(values, axis=0) if side == "upper" else np.min(values, axis=0)
            for k in np.flatnonzero(np.abs(reached - bound) <= scale):
                labels[j][k] = labels[j][k] or _path_level(index, side)
    return labels


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the runs of True in a boolean array."""
    runs: list[tuple[int, int]] = []
    for k, flag in enumerate(mask):
        if flag and runs and runs[-1][1] == k - 1:
            runs[-1] = (runs[-1][0], k)
        elif flag:
            runs.append((k, k))
    return runs


def _bound_scale(lo: float, hi: float) -> float:
    """The scale of a state's bounds: their distance when both are finite, else the finite
    one's size (at least 1); a tolerance relative to it is scaled to the problem (a speed
    limit of 1e-6 m/s is not within 1e-6 of zero)."""
    if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
        return hi - lo
    finite = [abs(b) for b in (lo, hi) if math.isfinite(b)]
    return max([1.0, *finite])


def _held_bound(solution: Solution, stage: Stage, nodes: np.ndarray, tolerance: float,
                max_gap: int) -> tuple[str, float, np.ndarray] | None:
    """The first state bound of ``stage`` on which ``nodes`` lie, allowing the first and the
    last node off the bound (junction intervals) and gaps of at most ``max_gap`` nodes inside.

    Returns ``(state name, bound, mask of the nodes on the bound)`` or ``None``.
    """
    model = solution.model
    for name, pair in stage.state_bounds.items():
        x = solution.states[model.state_index(name), nodes]
        scale = _bound_scale(*pair)
        for bound in pair:
            if not math.isfinite(bound):
                continue
            on = np.abs(x - bound) <= tolerance * scale
            core = on[1:-1]
            if core.size < 2 or not (core[0] and core[-1]):
                continue
            if all(b - a + 1 <= max_gap for a, b in _runs(~core)):
                return name, float(bound), on
    return None


def _junction(h: float, inside: float, bound: float, constrained: float, at_start: bool
              ) -> float | None:
    """Offset (s) of a bound-arc / state-constrained-arc junction inside an interval of length
    ``h`` whose input is ``inside``: the input's area is ``bound`` on one part and
    ``constrained`` (the input that keeps the state on its bound) on the other."""
    if abs(bound - constrained) <= 1e-12 * max(1.0, abs(bound)):
        return None
    fraction = (inside - constrained) / (bound - constrained)
    fraction = float(np.clip(fraction, 0.0, 1.0))
    return fraction * h if at_start else (1.0 - fraction) * h


def _entry_arc(stage: Stage, name: str, arc: Arc, values: Sequence[float], j: int, k: int,
               t: np.ndarray, inputs: np.ndarray, at_start: bool) -> Arc | None:
    """The bound arc of input ``j`` inside interval ``k`` that leads onto (``at_start``) or
    off a state-constrained arc at the start or end of a stage, where no bound arc of the
    grid is beside it: the bound on the side of the grid input from the on-bound input
    ``values[j]``, for the share of the interval that gives the grid input's area
    (:func:`_junction`). ``None`` when that bound is infinite or the input is on-bound."""
    lo, hi = _bounds_of(stage, name)
    inside = float(inputs[j, k])
    level, bound = (UPPER, hi) if inside > values[j] else (LOWER, lo)
    if not math.isfinite(bound):
        return None
    h = float(t[k + 1] - t[k])
    offset = _junction(h, inside, bound, values[j], at_start=at_start)
    if offset is None or offset <= 0.0 or offset >= h:
        return None
    levels, arc_values = list(arc.levels), list(values)
    levels[j], arc_values[j] = level, bound
    begin, finish = (float(t[k]), float(t[k] + offset)) if at_start else (float(t[k] + offset),
                                                                          float(t[k + 1]))
    return Arc(arc.stage, begin, finish, tuple(levels), tuple(arc_values))


def _dip(solution: Solution, stage: Stage, arc: Arc, values: Sequence[float], name: str,
         bound: float, g0: int, g1: int) -> list[Arc] | None:
    """Two bound arcs for a short excursion off a state bound between on-bound nodes
    ``g0 - 1`` and ``g1 + 1`` (global node indices): an interior input goes to the bound that
    takes the state off its bound (read off the grid input), then to the other one. Their
    durations follow from the largest deviation ``delta`` of the state at the nodes, taking
    the state's rate to change with the input's distance from its on-bound value ``v_c``:
    ``d1 = delta / |L1 - v_c|`` and ``d2 = d1 |L1 - v_c| / |L2 - v_c|``; centred on the node of
    largest deviation. A guess for the refinement, not a result."""
    model = solution.model
    t, inputs = solution.time, solution.inputs
    x = solution.states[model.state_index(name), g0:g1 + 1]
    deepest = g0 + int(np.argmax(np.abs(x - bound)))
    delta = float(np.max(np.abs(x - bound)))
    first_levels, first_values = list(arc.levels), list(values)
    second_levels, second_values = list(arc.levels), list(values)
    rates: tuple[float, float] | None = None
    for j, (input_name, level) in enumerate(zip(solution.model.input_names, arc.levels,
                                                strict=True)):
        if level != INTERIOR:
            continue
        lo, hi = _bounds_of(stage, input_name)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        low_first = inputs[j, g0 - 1] < values[j]
        (l1, v1), (l2, v2) = ((LOWER, lo), (UPPER, hi)) if low_first else ((UPPER, hi),
                                                                          (LOWER, lo))
        first_levels[j], first_values[j] = l1, v1
        second_levels[j], second_values[j] = l2, v2
        if rates is None:
            rates = (abs(v1 - values[j]), abs(v2 - values[j]))
    if rates is None or min(rates) <= 0.0:
        return None
    d1 = delta / rates[0]
    d2 = d1 * rates[0] / rates[1]
    left, right = float(t[g0 - 1]), float(t[g1 + 1])
    if d1 + d2 > right - left:
        scale = (right - left) / (d1 + d2)
        d1, d2 = d1 * scale, d2 * scale
    begin = float(np.clip(t[deepest] - d1, left, right - d1 - d2))
    return [Arc(arc.stage, begin, begin + d1, tuple(first_levels), tuple(first_values)),
            Arc(arc.stage, begin + d1, begin + d1 + d2, tuple(second_levels),
                tuple(second_values))]


def _state_constrained_arcs(arcs: list[Arc], solution: Solution, stage: Stage,
                            tolerance: float, max_gap: int) -> list[Arc]:
    """Mark the interior arcs of one stage that lie on a state bound, and resolve them.

    An arc with an input strictly inside its bounds is state-constrained when some state bound
    of the stage holds at its nodes, except possibly the first and the last (the intervals
    that contain the junctions with the neighbouring bound arcs) and short gaps inside. The
    junction times are estimated below the grid spacing from the input's area on the junction
    interval, with the mean input of the constrained part as the input on the bound. A gap
    (an excursion off the bound shorter than the grid resolves, e.g. a short dip below the
    speed limit during a cruise) becomes two bound arcs (:func:`_dip`) between two
    state-constrained arcs.
    """
    if not stage.state_bounds:
        return arcs
    t, inputs = solution.time, solution.inputs
    names = solution.model.input_names
    out: list[Arc] = []
    next_start: float | None = None
    for i, original in enumerate(arcs):
        arc = original
        if next_start is not None:
            arc = Arc(arc.stage, next_start, arc.end, arc.levels, arc.values, arc.held_states)
            next_start = None
        if INTERIOR not in arc.levels:
            out.append(arc)
            continue
        span = 1e-9 * max(1.0, abs(arc.end))
        nodes = np.flatnonzero((t >= arc.start - span) & (t <= arc.end + span))
        found = (_held_bound(solution, stage, nodes, tolerance, max_gap) if nodes.size >= 4
                 else None)
        if found is None:
            out.append(arc)
            continue
        name, bound, on = found
        held = ((name, bound),)
        core = nodes[np.flatnonzero(on[:-1] & on[1:])]  # intervals with both ends on the bound
        values = list(arc.values)
        for j, level in enumerate(arc.levels):
            if level == INTERIOR:
                values[j] = float(np.mean(inputs[j, core]))
        start, end = arc.start, arc.end
        previous = out[-1] if i > 0 else None
        following = arcs[i + 1] if i + 1 < len(arcs) else None
        start_open, end_open = not on[0], not on[-1]
        lead: Arc | None = None
        tail: Arc | None = None
        for j, level in enumerate(arc.levels):
            if level != INTERIOR:
                continue
            if start_open and previous is not None and previous.levels[j] in (UPPER, LOWER):
                k = nodes[0]
                offset = _junction(t[k + 1] - t[k], inputs[j, k], previous.values[j],
                                   values[j], at_start=True)
                if offset is not None:
                    start, start_open = float(t[k] + offset), False
            elif start_open and previous is None:
                # The stage starts off the bound: a bound arc reaches it inside the first
                # interval (the bound on the side of the grid input from the on-bound input).
                lead = _entry_arc(stage, names[j], arc, values, j, int(nodes[0]), t,
                                  inputs, True)
                if lead is not None:
                    start, start_open = lead.end, False
            if end_open and following is not None and following.levels[j] in (UPPER, LOWER):
                k = nodes[-1] - 1
                offset = _junction(t[k + 1] - t[k], inputs[j, k], following.values[j],
                                   values[j], at_start=False)
                if offset is not None:
                    end, end_open = float(t[k] + offset), False
            elif end_open and following is None:
                tail = _entry_arc(stage, names[j], arc, values, j, int(nodes[-1]) - 1, t,
                                  inputs, False)
                if tail is not None:
                    end, end_open = tail.start, False
        pieces: list[Arc] = [lead] if lead is not None else []
        cursor = start
        # A junction interval without a bound arc beside it (an interior neighbour, or an
        # input without finite bounds) stays off the bound: the held arc begins and ends on it.
        if start_open:
            cursor = float(t[nodes[1]])
            pieces.append(Arc(arc.stage, start, cursor, arc.levels, arc.values))
        if end_open:
            tail = Arc(arc.stage, float(t[nodes[-2]]), end, arc.levels, arc.values)
            end = tail.start
        for a, b in _runs(~on[1:-1]):
            dip = _dip(solution, stage, arc, values, name, bound, int(nodes[a + 1]),
                       int(nodes[b + 1]))
            if dip is None:
                continue
            pieces.append(Arc(arc.stage, cursor, dip[0].start, arc.levels, tuple(values), held))
            pieces += dip
            cursor = dip[-1].end
        pieces.append(Arc(arc.stage, cursor, end, arc.levels, tuple(values), held))
        if tail is not None:
            pieces.append(tail)
            end = tail.end
        if previous is not None and start != arc.start:
            out[-1] = Arc(previous.stage, previous.start, start, previous.levels,
                          previous.values, previous.held_states)
        out += pieces
        if following is not None and end != arc.end:
            next_start = end
    return out


def detect_structure(
    solution: Solution, *, tolerance: float = 1e-3, max_transition: int = 2,
    merge_tolerance: float = 1e-9, state_tolerance: float = 1e-6,
) -> Structure:
    """Arc sequence of a grid solution, with sub-grid switching times.

    Parameters
    ----------
    solution : Solution
        A grid solution (any method).
    tolerance : float
        An input within ``tolerance * (upper - lower)`` of a bound is on that bound.
    max_transition : int
        A run of at most this many intervals strictly inside the bounds, between bound arcs,
        is the interval holding a switch (its time is estimated from the input's area) rather
        than an interior arc.
    merge_tolerance : float
        Switches of different inputs closer than this (s) are one.
    state_tolerance : float
        An interior arc whose nodes (but the first and last) lie within ``state_tolerance *
        max(1, |bound|)`` of a state bound of its stage is state-constrained
        (:attr:`Arc.held_states`), e.g. a cruise at the speed limit; its junctions with the
        neighbouring bound arcs are estimated below the grid spacing. Gaps of at most
        ``max_transition + 1`` nodes off the bound inside such an arc are excursions shorter
        than the grid resolves; each becomes two bound arcs between two state-constrained arcs.

    Returns
    -------
    Structure
    """
    problem, model = solution.problem, solution.model
    t_all = solution.time
    first = np.concatenate([[0], np.cumsum(solution.intervals)])
    arcs: list[Arc] = []
    for s, stage in enumerate(problem.stages):
        stage_arcs: list[Arc] = []
        t = t_all[first[s]:first[s + 1] + 1]
        per_input: list[list[tuple[float, float, str]]] = []
        path_labels = _path_labels(solution, s, tolerance)
        for j, name in enumerate(model.input_names):
            u = solution.inputs[j, first[s]:first[s + 1]]
            lo, hi = _bounds_of(stage, name)
            if name in stage.fixed_inputs or hi - lo <= 1e-12 * max(1.0, abs(hi)):
                per_input.append([(t[0], t[-1], FIXED)])
                continue
            per_input.append(_input_arcs(t, u, lo, hi, tolerance, max_transition,
                                         path_labels[j]))
        cuts = sorted({t[0], t[-1], *(a[0] for arcs_j in per_input for a in arcs_j)})
        kept = [cuts[0]]
        for c in cuts[1:]:
            if c - kept[-1] > merge_tolerance:
                kept.append(c)
        kept[-1] = t[-1]
        for start, end in zip(kept[:-1], kept[1:], strict=True):
            mid = 0.5 * (start + end)
            levels, values = [], []
            for j, name in enumerate(model.input_names):
                level = next((lab for a, b, lab in per_input[j] if a <= mid <= b),
                             per_input[j][-1][2])
                levels.append(level)
                if level == FIXED:
                    values.append(float(stage.fixed_inputs.get(name, _bounds_of(stage, name)[0])))
                elif level in (UPPER, LOWER):
                    lo, hi = _bounds_of(stage, name)
                    values.append(hi if level == UPPER else lo)
                else:
                    k = np.clip(np.searchsorted(t, mid) - 1, 0, len(t) - 2) + first[s]
                    values.append(float(solution.inputs[j, k]))
            stage_arcs.append(Arc(s, float(start), float(end), tuple(levels), tuple(values)))
        arcs += _state_constrained_arcs(stage_arcs, solution, stage, state_tolerance,
                                        max_transition + 1)
    return Structure(tuple(arcs), model.input_names)


@dataclass(frozen=True)
class Certificate:
    """Independent checks of a refined solution: the boundary conditions by re-simulation and
    the minimum principle on the whole horizon.

    The costate between the nodes comes from integrating the adjoint equation backward from
    every interval's end (:func:`crane_ocp.adjoint.dense_costates`), so the conditions are
    checked at ``dense_points + 1`` points of every interval, not only at the nodes.

    Attributes
    ----------
    terminal_error : float
        Largest deviation of the prescribed final states, each relative to the state's
        nominal magnitude (:meth:`~crane_ocp.problem.Problem.nominal`), and of the final
        constraints (absolute), after re-simulating the refined input from the initial state:
        exact propagation (matrix exponential) for a linear, time-invariant model, CVODES at
        1e-14 otherwise.
    switching_residual : float
        Largest ``|sigma_j|`` at the switching times of input ``j``, relative to
        ``max |sigma_j|``; the minimum principle wants 0.
    sign_violation : float
        The Hamiltonian-minimum condition at the dense points: the largest ``sigma_j`` of the
        wrong sign on a bound arc (``sigma_j <= 0`` on an upper bound, ``>= 0`` on a lower
        bound, the first-order condition for ``u_j`` to minimise ``H`` over its bounds),
        relative to ``max |sigma_j|``; 0 when every bound arc's bound minimises ``H``
        everywhere on the arc. A missing arc (the input should switch inside an arc) shows
        here.
    hamiltonian_spread : float
        ``max |H| / w_T`` with ``H = w_T + L + lambda^T f`` at the dense points of bound arcs
        away from active state bounds: a free final time wants H = 0. NaN (not checked)
        without a minimum-time term or when duration sums fix or bound the total time.
    switching_function : numpy.ndarray, shape (nu, n_intervals)
        ``sigma_j`` at the end of every interval of the refined solution.
    singular_residual : float
        Largest ``|sigma_j|`` at the dense points of arcs where input ``j`` is strictly inside
        its bounds and no state or path constraint holds it, relative to
        ``sum_i |lambda_i| |df_i/du_j|`` (the size ``sigma_j`` would have without
        cancellation). The minimum principle wants 0 there (a singular arc); an interior arc
        the refinement could not resolve into bound arcs fails this check instead of passing
        the others vacuously.
    adjoint_residual : float
        At every inner node, ``|lambda_(k-1) - lambda(t_k+) - mu_k|`` relative to
        ``max |lambda|``: the NLP's costate before the node against the adjoint integrated
        back to the node from the next one, corrected by the state-bound multiplier ``mu_k``
        of the node. 0 means the costates solve the adjoint equation and jump only by the
        multipliers of active state bounds (the jump conditions at the ends of
        state-constrained arcs). Nodes next to a stage with path constraints are left out
        (their multipliers enter too).
    multiplier_sign_violation : float
        On state-constrained arcs (and their junction nodes), the largest multiplier of the
        held state bound with the wrong sign (a bound that pulls the state instead of holding
        it back), relative to ``max |lambda|``; 0 when every such multiplier has the sign of
        its bound. Needs the unrefined problem to know which bound is held (``parent`` of
        :func:`certify`), else 0.
    dense_points : int
        Sub-intervals per control interval at which the conditions were checked.
    """

    terminal_error: float
    switching_residual: float
    sign_violation: float
    hamiltonian_spread: float
    switching_function: np.ndarray = field(repr=False)
    singular_residual: float = 0.0
    adjoint_residual: float = 0.0
    multiplier_sign_violation: float = 0.0
    dense_points: int = 0

    def passed(self, terminal: float = 1e-10, switching: float = 1e-6) -> bool:
        """True when all checks hold to the given tolerances.

        Parameters
        ----------
        terminal : float
            Largest admissible terminal-condition error of the re-simulation (relative to
            each state's nominal magnitude).
        switching : float
            Largest admissible switching-function residual, sign violation, singular-arc
            residual, Hamiltonian spread, adjoint residual and multiplier sign violation
            (relative). A NaN figure is a check that does not apply.
        """
        return not self.failures(terminal, switching)

    def failures(self, terminal: float = 1e-10, switching: float = 1e-6) -> list[str]:
        """The checks that fail, each with its figure (empty when :meth:`passed`).

        Parameters
        ----------
        terminal, switching : float
            See :meth:`passed`.
        """
        checks = [("terminal_error", self.terminal_error, terminal),
                  ("switching_residual", self.switching_residual, switching),
                  ("sign_violation", self.sign_violation, switching),
                  ("singular_residual", self.singular_residual, switching),
                  ("hamiltonian_spread", self.hamiltonian_spread, switching),
                  ("adjoint_residual", self.adjoint_residual, switching),
                  ("multiplier_sign_violation", self.multiplier_sign_violation, switching)]
        # NaN is "does not apply" for the Hamiltonian spread only (a fixed or bounded total
        # time); any other figure that is not a number fails.
        return [f"{name} {value:.3g} > {limit:.3g}" for name, value, limit in checks
                if not value <= limit
                and not (name == "hamiltonian_spread" and math.isnan(value))]


@dataclass(frozen=True)
class Refinement:
    """Result of :func:`refine`.

    Attributes
    ----------
    grid : Solution
        The solution that was refined.
    detected : Structure
        Structure detected on the grid solution (sub-grid switch estimates).
    solution : Solution
        The refined multi-stage solution (one stage per arc).
    structure : Structure
        Arcs of the refined solution (exact switching times).
    certificate : Certificate
    """

    grid: Solution
    detected: Structure
    solution: Solution
    structure: Structure
    certificate: Certificate

    @property
    def success(self) -> bool:
        return self.solution.success

    @property
    def certified(self) -> bool:
        """True when IPOPT solved the refinement and its certificate passes (default
        tolerances of :meth:`Certificate.passed`): the minimum principle's necessary
        conditions and the terminal conditions hold."""
        return self.success and self.certificate.passed()

    @property
    def switch_times(self) -> tuple[float, ...]:
        return self.structure.switch_times

    @property
    def final_time(self) -> float:
        return self.solution.final_time


def _law(model: Any, stage: Stage, name: str, level: str) -> ca.SX:
    """The input ``name`` that keeps the path constraint of ``level`` on its bound: for
    ``g = g0(x, p) + c(x, p) u_j`` on the bound ``b``, ``u_j = u_j - (g - b) / c``, which is
    ``(b - g0) / c`` whatever ``u_j`` is."""
    index, side = _parse_path_level(level)
    pc = stage.path_constraints[index]
    bound = pc.upper if side == "upper" else pc.lower
    # One expression per (constraint, input, bound): refinements of the same structure then
    # share their built solver (the engine tells structures apart by expression identity).
    key = (id(pc.expression), id(model), name, side, bound)
    cached = _LAWS.get(key)
    if cached is not None and cached[0] is pc.expression and cached[1] is model:
        return cached[2]
    u = model.u[model.input_index(name)]
    law = u - (pc.expression - bound) / ca.jacobian(pc.expression, u)
    if len(_LAWS) >= FUNCTION_CACHE_SIZE:
        _LAWS.clear()
    _LAWS[key] = (pc.expression, model, law)  # keeps the key's objects alive
    return law


#: Most entries of each of this module's caches of symbolic work (cleared when full).
FUNCTION_CACHE_SIZE = 256
_LAWS: dict[tuple[Any, ...], tuple[Any, Any, ca.SX]] = {}


def _refined_problem(solution: Solution, structure: Structure, intervals_per_arc: int,
                     min_duration: float, own_scales: bool = False
                     ) -> tuple[Problem, np.ndarray]:
    problem, model = solution.problem, solution.model
    stages: list[Stage] = []
    grid_t = solution.time
    for arc in structure.arcs:
        parent = problem.stages[arc.stage]
        fixed = dict(parent.fixed_inputs)
        laws = dict(parent.input_laws)
        for name, level, value in zip(model.input_names, arc.levels, arc.values, strict=True):
            if level in (UPPER, LOWER):
                fixed[name] = value
            elif level.startswith(PATH):
                laws[name] = _law(model, parent, name, level)
        if len(fixed) + len(laws) == model.nu:
            n = intervals_per_arc
        else:
            # Interior and state-constrained arcs keep the grid's resolution: the multipliers
            # of a held bound at the nodes sample the constraint's multiplier density, whose
            # sign the certificate checks (a few long intervals would average it away).
            inside = np.sum((grid_t[:-1] >= arc.start - 1e-12) & (grid_t[1:] <= arc.end + 1e-12))
            n = max(intervals_per_arc, int(inside))
        upper = parent.duration.upper if isinstance(parent.duration, FreeTime) else math.inf
        # A state-constrained arc keeps its state on the bound at every node of the arc: with
        # a first-order constraint (speed, whose rate is the input) this fixes the input on the
        # arc exactly (zero acceleration on a cruise at the speed limit).
        state_bounds = dict(parent.state_bounds)
        state_bounds.update({name: (value, value) for name, value in arc.held_states})
        stages.append(parent.with_(
            duration=FreeTime(max(arc.duration, min_duration), 0.0, upper,
                              max(arc.duration, min_duration) if own_scales else None),
            intervals=n, fixed_inputs=fixed, state_bounds=state_bounds, input_laws=laws,
            name=f"{parent.name or 'stage'}{arc.stage}:{arc.label}",
        ))
    # Every parent stage keeps its duration (fixed, or within its FreeTime bounds) as the sum
    # of its arcs' durations; the problem's own duration sums carry over to the arcs.
    arcs_of = {s: tuple(i for i, a in enumerate(structure.arcs) if a.stage == s)
               for s in range(len(problem.stages))}
    sums = []
    for s, parent in enumerate(problem.stages):
        if not arcs_of[s]:
            continue
        if isinstance(parent.duration, FreeTime):
            if parent.duration.lower > 0 or math.isfinite(parent.duration.upper):
                sums.append(DurationSum(parent.duration.lower, parent.duration.upper, arcs_of[s]))
        else:
            horizon = float(parent.duration)
            sums.append(DurationSum(horizon, horizon, arcs_of[s]))
    for given in problem.duration_sums:
        members = given.stages if given.stages is not None else range(len(problem.stages))
        arcs = tuple(i for m in members for i in arcs_of[m])
        if arcs:
            sums.append(DurationSum(given.lower, given.upper, arcs))
    # A structure detected on the grid is refined from the grid's own point, unscaled (the
    # start is close, and IPOPT's path from it is the one the grid took); one with accurate
    # arc times from elsewhere is solved in the problem's scales, each arc in units of its
    # own duration (a 1e-7 s pulse beside a 0.07 s cruise).
    refined = problem.with_(stages=stages, duration_sums=sums,
                            scales=problem.scales if own_scales else {})
    durations = np.array([s.duration_guess for s in stages])
    return refined, durations


def _with_boundary_arcs(solution: Solution, structure: Structure,
                        tolerance: float) -> tuple[Structure, list[int]]:
    """Insert a state-constrained arc of zero length at every switch between opposite bounds
    of an input at which the grid solution, propagated from the node before the switch under
    the arc's input, meets or crosses a state bound of its stage.

    A boundary arc shorter than a control interval is invisible on the grid: the input jumps
    from one bound to the other where the state reaches its bound. Without the arc the
    refinement can only produce a touch point there; with it, the arc's (free, possibly zero)
    duration decides. Returns the new structure and the indices of the inserted arcs.
    """
    problem, model = solution.problem, solution.model
    t = solution.time
    arcs: list[Arc] = []
    inserted: list[int] = []
    for a, b in zip(structure.arcs, (*structure.arcs[1:], None), strict=True):
        arcs.append(a)
        if b is None or a.stage != b.stage or a.held_states or b.held_states:
            continue
        switching = [j for j, (la, lb) in enumerate(zip(a.levels, b.levels, strict=True))
                     if la != lb and {la, lb} == {UPPER, LOWER}]
        stage = problem.stages[a.stage]
        if not switching or not stage.state_bounds:
            continue
        k = int(np.clip(np.searchsorted(t, b.start, side="right") - 1, 0, t.size - 2))
        x = solution.states[:, k]
        offset = b.start - t[k]
        if offset > 0 and model.is_linear:
            x = exact_step(model, solution.parameters, x, np.array(a.values), offset)
        elif offset > 0:
            x = simulate(model, PiecewiseConstant([offset], np.array(a.values)[:, None]), x,
                         solution.parameters, points_per_arc=2).final_state
        held = []
        for name, (lo, hi) in stage.state_bounds.items():
            value = x[model.state_index(name)]
            scale = _bound_scale(lo, hi)
            for bound, beyond in ((hi, value >= hi - tolerance * scale),
                                  (lo, value <= lo + tolerance * scale)):
                if math.isfinite(bound) and beyond:
                    held.append((name, float(bound)))
                    break
        if not held:
            continue
        levels = tuple(INTERIOR if j in switching else level for j, level in enumerate(a.levels))
        values = tuple(0.5 * (va + vb) if j in switching else va
                       for j, (va, vb) in enumerate(zip(a.values, b.values, strict=True)))
        inserted.append(len(arcs))
        arcs.append(Arc(a.stage, b.start, b.start, levels, values, tuple(held)))
    return Structure(tuple(arcs), structure.input_names), inserted


def refine(
    solution: Solution,
    structure: Structure | None = None,
    *,
    intervals_per_arc: int = 4,
    method: MultipleShooting | None = None,
    options: SolverOptions | None = None,
    boundary_arcs: bool = True,
    boundary_tolerance: float = 1e-6,
    repairs: int | None = None,
    guess: str = "grid",
) -> Refinement:
    """Re-solve with one stage per detected arc and free arc durations; certify the result.

    Parameters
    ----------
    solution : Solution
        A grid solution (any method). Stages of fixed duration (a fixed horizon) keep it: the
        durations of their arcs are free with a fixed sum, so the switching times inside a
        fixed horizon are refined too.
    structure : Structure, optional
        Defaults to :func:`detect_structure` of ``solution``.
    intervals_per_arc : int
        Control intervals on each arc whose inputs are all on bounds (more intervals give
        more costate samples for the certificate; the input is constant either way).
    method : MultipleShooting, optional
        Default: exact propagation for a linear, time-invariant model without a Lagrange
        cost; CVODES at 1e-13 (tighter than the certificate's terminal tolerance) otherwise.
    options : SolverOptions, optional
        Default: IPOPT tolerance 1e-12, and the barrier parameter started at 1e-6
        (``mu_init``): the guess is already close, and IPOPT's default start (0.1) pushes the
        arc durations away from it, sometimes into another local optimum; at most
        :data:`REFINE_ITERATIONS` iterations (a refinement that converges does so in a few
        dozen; one that wanders for thousands on a long move is reported failed instead).
    boundary_arcs : bool
        Insert a state-constrained arc of free, initially zero, duration wherever the input
        switches between opposite bounds while a state bound is met (within
        ``boundary_tolerance``, relative) at the estimated switch: boundary arcs shorter than
        a control interval do not show on the grid. Where such an arc comes out with zero
        length (a touch point), the problem is also solved without it and the better
        solution kept, since even a zero-length arc forces the state onto its bound.
    boundary_tolerance : float
        Relative distance to a state bound within which it counts as met (see
        ``boundary_arcs``).
    repairs : int, optional
        While the certificate fails, up to this many rounds (default :data:`MAX_REPAIRS`)
        insert the arcs the minimum principle asks for (:func:`repaired_structure`) and solve
        again; a round is kept when it is certified or faster. 0 returns the first solve.
    guess : {"grid", "arcs"}
        Where the states of the initial guess come from: the grid solution interpolated at
        the new nodes (``"grid"``, for a structure detected on it), or the arcs' inputs
        (:attr:`Arc.values`) propagated from the initial state over the structure's own
        arc durations (``"arcs"``: exact for a linear, time-invariant model, else CVODES at
        1e-12), so the guess has no continuity gaps, and every arc's duration is solved in
        units of its own (:attr:`~crane_ocp.problem.FreeTime.scale`). Use ``"arcs"`` for a
        structure with accurate switching times from elsewhere (an independent solver, a
        closed form): a start with gaps between many short arcs can stall IPOPT where a
        gap-free one converges in a few iterations.

    Returns
    -------
    Refinement
        Arcs may come out with zero duration; :meth:`Structure.nonempty` drops them.

    Raises
    ------
    SolverFailedError
        With status ``"No_Structure"`` when the structure has no arc of positive length (a
        degenerate grid solution, e.g. a final time of about zero).
    """
    require_choice("guess", guess, GUESSES)
    structure = structure or detect_structure(solution)
    if not structure.arcs:
        raise SolverFailedError(
            "No_Structure", f"no arc of positive length on the grid solution (final time "
            f"{solution.final_time:.3g} s, grid status {solution.status.status}): nothing to "
            "refine; the problem is degenerate at this scale")
    inserted: list[int] = []
    if boundary_arcs:
        structure, inserted = _with_boundary_arcs(solution, structure, boundary_tolerance)
    model = solution.model
    if method is None:
        lagrange = any(isinstance(c, Lagrange) for _, c in solution.problem.cost.terms())
        method = MultipleShooting(Exact() if model.is_linear and not lagrange
                                  else CVODES(1e-13, 1e-13))
    options = options or SolverOptions(tolerance=1e-12, constraint_tolerance=1e-12,
                                       max_iterations=REFINE_ITERATIONS,
                                       extra={"mu_init": 1e-6})
    result = _refine_once(solution, structure, intervals_per_arc, method, options, guess)
    durations = result.solution.stage_durations
    collapsed = {i for i in inserted
                 if durations[i] <= 1e-9 * max(result.solution.final_time, 1.0)}
    if collapsed:
        # A boundary arc of zero length still forces a touch of the bound; without it the
        # optimum may pass just below. Solve both ways and keep the better.
        reduced = Structure(tuple(a for i, a in enumerate(structure.arcs) if i not in collapsed),
                            structure.input_names)
        other = _refine_once(solution, reduced, intervals_per_arc, method, options, guess)
        if other.success and (not result.success or other.solution.objective
                              <= result.solution.objective + 1e-12 * max(
                                  1.0, abs(result.solution.objective))):
            result = other
    for _ in range(MAX_REPAIRS if repairs is None else repairs):
        if not result.success or result.certified:
            break
        repaired = repaired_structure(result)
        if repaired is None:
            break
        other = _refine_once(solution, repaired, intervals_per_arc, method, options, guess)
        better = other.solution.objective < result.solution.objective - 1e-12 * max(
            1.0, abs(result.solution.objective))
        if not (other.success and (other.certified or better)):
            break
        result = other
    return result


#: Most IPOPT iterations of a refinement solve with the default options.
REFINE_ITERATIONS = 300

#: Rounds of :func:`repaired_structure` and re-solution that :func:`refine` tries while the
#: certificate fails.
MAX_REPAIRS = 3


def repaired_structure(refinement: Refinement, tolerance: float = 1e-6) -> Structure | None:
    """The arcs the minimum principle asks for where the certificate of ``refinement``
    fails, or None when it points at no arc to insert.

    Two failures point at a missing pair of switches:

    - on a bound arc, the switching function has the wrong sign on a stretch of the dense
      points (the opposite bound would lower ``H`` there): that stretch becomes an arc on the
      opposite bound;
    - on a state-constrained arc, the multiplier of the held bound has the wrong sign on a
      stretch of nodes (the bound pulls the state instead of holding it back): the state
      leaves its bound there, by a dip of the input that drives it, first away from the bound
      and then back (for the speed limit: brake, then accelerate).

    Parameters
    ----------
    refinement : Refinement
        A refinement whose certificate fails.
    tolerance : float
        Relative size of a wrong sign that counts (that of :meth:`Certificate.passed`).

    Returns
    -------
    Structure or None
    """
    solution, structure = refinement.solution, refinement.structure
    parent, model = refinement.grid.problem, solution.model
    mu = solution.state_multipliers
    dense = dense_costates(solution, refinement.certificate.dense_points or 8)
    sigma, _, _ = _hamiltonian_parts(solution, dense)
    # The scales of the certificate's sign check: max |sigma_j| over the whole horizon.
    sizes = np.max(np.abs(sigma), axis=(1, 2), initial=0.0)
    sizes[sizes == 0] = 1.0
    scale = float(np.max(np.abs(solution.costates), initial=0.0)) or 1.0
    first = np.concatenate([[0], np.cumsum(solution.intervals)]).astype(int)
    t = solution.time
    jac = ca.Function("dfdu", [model.t, model.x, model.u, model.p],
                      [ca.jacobian(model.rhs, model.u)])
    arcs: list[Arc] = []
    changed = False
    for s, arc in enumerate(structure.arcs):
        stage = parent.stages[arc.stage]
        k0, k1 = int(first[s]), int(first[s + 1])
        if k1 <= k0 or arc.duration <= 0:
            arcs.append(arc)
            continue
        split = None
        if arc.held_states and mu is not None:
            split = _held_dip(arc, stage, model, mu[:, k0:k1 + 1], t[k0:k1 + 1], scale, tolerance,
                         np.asarray(jac(t[k0], solution.states[:, k0], solution.inputs[:, k0],
                                        solution.parameters), dtype=float))
        elif all(level in (UPPER, LOWER, FIXED) for level in arc.levels):
            split = _opposite_stretch(arc, stage, model, sigma[:, k0:k1, :],
                                      dense.times[k0:k1, :], tolerance, sizes)
        if split is None:
            arcs.append(arc)
        else:
            arcs.extend(split)
            changed = True
    return Structure(tuple(arcs), structure.input_names) if changed else None


def _stretch(mask: np.ndarray, times: np.ndarray) -> tuple[float, float] | None:
    """First and last time at which ``mask`` holds (flattened in time order)."""
    where = np.flatnonzero(mask.ravel())
    if not where.size:
        return None
    flat = times.ravel()
    return float(flat[where[0]]), float(flat[where[-1]])


def _opposite_stretch(arc: Arc, stage: Stage, model: Any, sigma: np.ndarray,
                      times: np.ndarray, tolerance: float,
                      sizes: np.ndarray) -> list[Arc] | None:
    for j, (name, level) in enumerate(zip(model.input_names, arc.levels, strict=True)):
        if level not in (UPPER, LOWER):
            continue
        lo, hi = _bounds_of(stage, name)
        size = float(sizes[j])
        wrong = (sigma[j] > tolerance * size) if level == UPPER else (
            sigma[j] < -tolerance * size)
        span = _stretch(wrong, times)
        other = hi if level == LOWER else lo
        if span is None or not math.isfinite(other):
            continue
        start, end = max(span[0], arc.start), min(span[1], arc.end)
        if end <= start:  # a single point: a stretch around it
            half = 0.05 * arc.duration
            start, end = max(arc.start, start - half), min(arc.end, end + half)
        levels = tuple(LOWER if i == j and level == UPPER else UPPER if i == j else lv
                       for i, lv in enumerate(arc.levels))
        values = tuple(other if i == j else v for i, v in enumerate(arc.values))
        pieces = [Arc(arc.stage, arc.start, start, arc.levels, arc.values),
                  Arc(arc.stage, start, end, levels, values),
                  Arc(arc.stage, end, arc.end, arc.levels, arc.values)]
        return [p for p in pieces if p.duration > 0]
    return None


def _held_dip(arc: Arc, stage: Stage, model: Any, mu: np.ndarray, times: np.ndarray,
         scale: float, tolerance: float, dfdu: np.ndarray) -> list[Arc] | None:
    for name, value in arc.held_states:
        lo, hi = stage.state_bounds.get(name, (-math.inf, math.inf))
        near = 1e-9 * _bound_scale(lo, hi)
        on_upper, on_lower = abs(value - hi) <= near, abs(value - lo) <= near
        if on_upper == on_lower:
            continue
        i = model.state_index(name)
        wrong = (-mu[i] if on_upper else mu[i]) > tolerance * scale
        span = _stretch(wrong, times)
        drivers = np.flatnonzero(np.abs(dfdu[i]) > 0)
        if span is None or not drivers.size:
            continue
        j = int(drivers[np.argmax(np.abs(dfdu[i, drivers]))])
        lo_u, hi_u = _bounds_of(stage, model.input_names[j])
        # Away from the bound first: a lower rate for an upper bound.
        away_low = on_upper == (dfdu[i, j] > 0)
        away, back = ((LOWER, lo_u), (UPPER, hi_u)) if away_low else ((UPPER, hi_u),
                                                                      (LOWER, lo_u))
        if not (math.isfinite(away[1]) and math.isfinite(back[1])):
            continue
        start, end = span
        if end - start <= 0:
            half = 0.05 * arc.duration
            start, end = max(arc.start, start - half), min(arc.end, end + half)
        middle = 0.5 * (start + end)
        dips = []
        for (level, value), a, b in ((away, start, middle), (back, middle, end)):
            levels = tuple(level if k == j else INTERIOR for k in range(len(arc.levels)))
            values = tuple(value if k == j else v for k, v in enumerate(arc.values))
            dips.append(Arc(arc.stage, a, b, levels, values))
        pieces = [Arc(arc.stage, arc.start, start, arc.levels, arc.values, arc.held_states),
                  *dips,
                  Arc(arc.stage, end, arc.end, arc.levels, arc.values, arc.held_states)]
        return [p for p in pieces if p.duration > 0]
    return None


#: The sources of a refinement's initial states (see :func:`refine`).
GUESSES = ("grid", "arcs")


def _refine_once(solution: Solution, structure: Structure, intervals_per_arc: int,
                 method: MultipleShooting, options: SolverOptions,
                 start: str = "grid") -> Refinement:
    model = solution.model
    # The shortest duration guess: arcs shorter than 1e-3 of the mean arc are not trusted
    # from a grid, but they are from a structure with accurate times ("arcs").
    floor = (1e-9 if start == "arcs" else 1e-3) * solution.final_time / len(structure.arcs)
    refined_problem, durations = _refined_problem(solution, structure, intervals_per_arc,
                                                  floor, own_scales=start == "arcs")
    transcribed = _built(refined_problem, method, options)
    # Guess: inputs at arc values; states of the grid interpolated at the new nodes, or the
    # arcs propagated from the initial state (no continuity gaps).
    counts = [s.intervals for s in refined_problem.stages]
    steps = np.repeat(durations / counts, counts)
    inputs = np.repeat(np.array([a.values for a in structure.arcs]).T, counts, axis=1)
    if start == "arcs":
        states = _propagated(model, solution, steps, inputs)
    else:
        nodes_t = np.concatenate([[0.0], np.cumsum(steps)])
        nodes_t *= solution.final_time / nodes_t[-1]
        states = np.vstack([np.interp(nodes_t, solution.time, row) for row in solution.states])
    guess = Guess(durations=durations, states=states, inputs=inputs)
    parameters = dict(zip(model.parameter_names, solution.parameters, strict=True))
    refined = transcribed.solve(parameters=parameters, initial_guess=guess,
                                problem=refined_problem)
    refined_structure = _structure_of_refined(refined, structure)
    return Refinement(solution, structure, refined, refined_structure,
                      certify(refined, refined_structure, parent=solution.problem))


def _propagated(model: Any, solution: Solution, steps: np.ndarray,
                inputs: np.ndarray) -> np.ndarray:
    """The states at the nodes of intervals ``steps`` (s) under constant ``inputs`` from the
    initial state of ``solution``: exact for a linear, time-invariant model, else CVODES."""
    x0 = solution.states[:, 0]
    if model.is_linear and not model.time_dependent:
        return propagate_piecewise(model, solution.parameters, x0, steps, inputs)
    trajectory = simulate(model, PiecewiseConstant(steps, inputs), x0, solution.parameters,
                          points_per_arc=2)
    nodes = np.concatenate([[0.0], np.cumsum(steps)])
    return np.vstack([np.interp(nodes, trajectory.time, row) for row in trajectory.states])


#: Refinement problems built in this process, by structure (most recent last).
_BUILT: OrderedDict[tuple[Any, ...], TranscribedProblem] = OrderedDict()
#: How many built refinement problems are kept.
BUILT_CACHE_SIZE = 64


def _built(problem: Problem, method: MultipleShooting,
           options: SolverOptions) -> TranscribedProblem:
    """The built solver of ``problem``: reused when a refinement of the same structure (arc
    sequence, interval counts, model, constraints, method and options) was built before in
    this process, since only bounds, durations and parameters differ (the switching
    structure of a new rope length or move is usually the old one)."""
    key = (structure_key(problem, method), repr(options))
    transcribed = _BUILT.get(key)
    # Exact propagation left to choose its squarings chose them so that intervals up to four
    # times those it was built for stay exact to rounding: a problem whose intervals are
    # expected more than twice as long (so that IPOPT's iterates may reach four times) is
    # built anew; shorter ones only cost a spare squaring.
    if transcribed is not None and interval_bound(problem) <= 2.0 * interval_bound(
            transcribed.problem):
        _BUILT.move_to_end(key)
        return transcribed
    transcribed = build(problem, method, options=options)
    _BUILT[key] = transcribed  # it keeps the objects the key identifies alive
    while len(_BUILT) > BUILT_CACHE_SIZE:
        _BUILT.popitem(last=False)
    return transcribed


def _structure_of_refined(refined: Solution, detected: Structure) -> Structure:
    bounds = refined.stage_boundaries
    arcs = tuple(
        Arc(a.stage, float(bounds[i]), float(bounds[i + 1]), a.levels, a.values, a.held_states)
        for i, a in enumerate(detected.arcs)
    )
    return Structure(arcs, detected.input_names)


def certify(solution: Solution, structure: Structure, *, parent: Problem | None = None,
            dense_points: int = 8) -> Certificate:
    """Check a one-stage-per-arc solution against its boundary conditions and the minimum
    principle on the whole horizon (see :class:`Certificate`).

    Parameters
    ----------
    solution : Solution
        A refined solution with one stage per arc.
    structure : Structure
        Its arcs.
    parent : Problem, optional
        The problem that was refined (its state bounds tell which bound a state-constrained
        arc holds, for :attr:`Certificate.multiplier_sign_violation`).
    dense_points : int
        Sub-intervals of every control interval at which the minimum principle is checked.
    """
    problem, model = solution.problem, solution.model
    # 1. Terminal conditions by independent re-simulation from the initial state: exact
    # propagation where it applies, else CVODES (inputs that follow a law applied as it).
    exact = propagate_exact(solution)
    if exact is not None:
        xf = exact[:, -1]
    else:
        xf = solution.resimulate(points_per_interval=2, abstol=1e-14,
                                 reltol=1e-14).final_state
    errors = [max(lo - xf[model.state_index(n)], xf[model.state_index(n)] - hi, 0.0)
              / problem.nominal(n) for n, (lo, hi) in problem.final_bounds().items()]
    for c in problem.final_constraints:
        value = ca.Function("c", [model.x, model.p], [ca.SX(c)])(xf, solution.parameters)
        errors.append(float(np.max(np.abs(np.asarray(value)))))
    terminal = max(errors, default=0.0)
    # 2. Switching function sigma_j = dL/du_j + lambda^T df/du_j and the Hamiltonian
    # H = w_T + L + lambda^T f (w_T: weight of the minimum-time term) at dense points.
    dense = dense_costates(solution, dense_points)
    m = dense_points
    sigma_d, natural_d, hamiltonian_d = _hamiltonian_parts(solution, dense)
    if not (np.all(np.isfinite(sigma_d)) and np.all(np.isfinite(hamiltonian_d))):
        # A propagation that failed must not pass as a clean certificate (max() and the
        # comparisons below would drop NaN).
        inf = math.inf
        return Certificate(float(terminal), inf, inf, inf, sigma_d[:, :, m], inf, inf, inf,
                           dense_points)
    sigma = sigma_d[:, :, m]  # at the interval ends, where the NLP gives the costate
    time_weight = sum(w for w, c in problem.cost.terms() if isinstance(c, MinimumTime))
    # Arcs of (numerically) zero length carry no information; a switch across them is a
    # switch between their neighbours.
    durations = np.asarray(solution.stage_durations)
    live = durations > 1e-9 * max(solution.final_time, 1.0)
    interval_stage = solution.interval_stage
    live_interval = live[interval_stage]
    last_of_stage = np.r_[interval_stage[1:] != interval_stage[:-1], True]
    next_live = [next((i for i in range(s + 1, len(live)) if live[i]), None)
                 for s in range(len(live))]
    levels = np.array([structure.arcs[s].levels for s in interval_stage]).T  # (nu, K)
    held = np.array([bool(structure.arcs[s].held_states) for s in interval_stage])
    switching, wrong_sign, singular = 0.0, 0.0, 0.0
    for j in range(model.nu):
        scale = float(np.max(np.abs(sigma_d[j][live_interval]), initial=0.0)) or 1.0
        size = float(np.max(natural_d[j][live_interval], initial=0.0)) or 1.0
        on = live_interval
        upper = on & (levels[j] == UPPER)
        lower = on & (levels[j] == LOWER)
        wrong_sign = max(wrong_sign,
                         float(np.max(sigma_d[j][upper], initial=0.0)) / scale,
                         float(np.max(-sigma_d[j][lower], initial=0.0)) / scale)
        free = on & (levels[j] == INTERIOR) & ~held
        singular = max(singular, float(np.max(np.abs(sigma_d[j][free]), initial=0.0)) / size)
        # The minimum principle fixes sigma = 0 where the input jumps between its bounds;
        # junctions with interior (e.g. state-constrained) arcs are exempt.
        for k in np.flatnonzero(last_of_stage & on):
            n = next_live[interval_stage[k]]
            if n is not None and {levels[j, k], structure.arcs[n].levels[j]} == {UPPER, LOWER}:
                switching = max(switching, abs(sigma[j, k]) / scale)
    # 3. H = 0 on bound arcs away from active state bounds (where the costate may jump).
    active_state = _active_state_bounds(solution)
    bound_arc = np.array([all(lv in (UPPER, LOWER, FIXED) for lv in structure.arcs[s].levels)
                          for s in interval_stage])
    quiet = live_interval & bound_arc & ~active_state[1:] & ~active_state[:-1]
    # H vanishes for a free final time; a fixed or bounded total (duration sums) only makes
    # it constant, and then the check does not apply.
    spread = (float(np.max(np.abs(hamiltonian_d[quiet]), initial=0.0)) / time_weight
              if time_weight > 0 and not _binding_sums(solution) else math.nan)
    # 4. Adjoint equation and jump conditions at the inner nodes.
    adjoint, multiplier_sign = _adjoint_checks(solution, structure, dense, parent)
    return Certificate(float(terminal), float(switching), float(max(wrong_sign, 0.0)),
                       spread, sigma, float(singular), adjoint, multiplier_sign, dense_points)


def _binding_sums(solution: Solution, tolerance: float = 1e-9) -> bool:
    """True when some duration sum of ``solution`` sits on one of its bounds."""
    durations = np.asarray(solution.stage_durations)
    for total in solution.problem.duration_sums:
        members = list(total.stages) if total.stages is not None else range(len(durations))
        value = float(np.sum(durations[list(members)]))
        margin = tolerance * max(1.0, abs(value))
        if abs(value - total.lower) <= margin or abs(value - total.upper) <= margin:
            return True
    return False


_PARTS_CACHE: dict[tuple[Any, ...], tuple[Problem, ca.Function]] = {}


def _hamiltonian_parts(solution: Solution, dense: DenseCostates
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sigma`` (nu, K, m + 1), its cancellation-free size (nu, K, m + 1) and ``H``
    (K, m + 1) at the dense points, in one mapped evaluation."""
    problem, model = solution.problem, solution.model
    key = cost_key(problem)
    cached = _PARTS_CACHE.get(key)
    parts = cached[1] if cached is not None else None
    if parts is None:
        terms = problem.cost.terms()
        running = [w * ca.SX(c.expression) for w, c in terms if isinstance(c, Lagrange)]
        L = sum(running[1:], running[0]) if running else ca.SX(0)
        w = float(sum(weight for weight, c in terms if isinstance(c, MinimumTime)))
        lam = ca.SX.sym("lam", model.nx)
        jac = ca.jacobian(model.rhs, model.u)
        dldu = ca.jacobian(L, model.u).T
        parts = ca.Function("hamiltonian_parts", [model.t, model.x, model.u, model.p, lam], [
            ca.mtimes(jac.T, lam) + dldu,
            ca.mtimes(ca.fabs(jac).T, ca.fabs(lam)) + ca.fabs(dldu),
            w + L + ca.dot(lam, model.rhs)])
        if len(_PARTS_CACHE) >= FUNCTION_CACHE_SIZE:
            _PARTS_CACHE.clear()
        _PARTS_CACHE[key] = (problem, parts)  # the problem keeps the key's objects alive
    nx, K, m1 = dense.states.shape
    n = K * m1
    u = np.repeat(dense.inputs, m1, axis=1)
    out = parts.map(n)(dense.times.reshape(1, n), dense.states.reshape(nx, n), u,
                       np.repeat(solution.parameters[:, None], n, axis=1),
                       dense.costates.reshape(nx, n))
    sigma, natural, hamiltonian = (np.asarray(v, dtype=float) for v in out)
    nu = model.nu
    return (sigma.reshape(nu, K, m1), natural.reshape(nu, K, m1),
            hamiltonian.reshape(K, m1))


def _adjoint_checks(solution: Solution, structure: Structure, dense: DenseCostates,
                    parent: Problem | None) -> tuple[float, float]:
    """(adjoint residual, multiplier sign violation), both relative to ``max |lambda|``."""
    model = solution.model
    lam = solution.costates
    mu = solution.state_multipliers
    scale = float(np.max(np.abs(lam), initial=0.0)) or 1.0
    if mu is None:  # a solution without state-bound multipliers: no jumps allowed
        mu = np.zeros((model.nx, lam.shape[1] + 1))
    K = lam.shape[1]
    stage_of = solution.interval_stage
    with_path = np.array([bool(solution.problem.stages[s].path_constraints) for s in stage_of])
    residual = 0.0
    for k in range(1, K):
        if with_path[k] or with_path[k - 1]:
            continue
        gap = lam[:, k - 1] - dense.costates[:, k, 0] - mu[:, k]
        residual = max(residual, float(np.max(np.abs(gap))) / scale)
    sign = 0.0
    if parent is not None:
        first = np.concatenate([[0], np.cumsum(solution.intervals)])
        for s, arc in enumerate(structure.arcs):
            bounds = parent.stages[arc.stage].state_bounds
            for name, value in arc.held_states:
                lo, hi = bounds.get(name, (-math.inf, math.inf))
                near = 1e-9 * _bound_scale(lo, hi)
                on_upper, on_lower = abs(value - hi) <= near, abs(value - lo) <= near
                if on_upper == on_lower:  # held at a value that is not (only) one bound
                    continue
                i = model.state_index(name)
                values = mu[i, first[s]:first[s + 1] + 1]
                # > 0 holds a state at its upper bound, < 0 at its lower bound.
                wrong = -values if on_upper else values
                sign = max(sign, float(np.max(wrong, initial=0.0)) / scale)
    return residual, sign


def _active_state_bounds(solution: Solution, tolerance: float = 1e-7) -> np.ndarray:
    """True at nodes where some state bound or path constraint is (nearly) active, where the
    costate may jump and H = 1 + lambda^T f need not hold pointwise."""
    model = solution.model
    nodes = solution.states.shape[1]
    active = np.zeros(nodes, dtype=bool)
    first = np.concatenate([[0], np.cumsum(solution.intervals)])
    for s, stage in enumerate(solution.problem.stages):
        span = slice(first[s], first[s + 1] + 1)
        for name, (lo, hi) in stage.state_bounds.items():
            x = solution.states[model.state_index(name), span]
            scale = tolerance * _bound_scale(lo, hi)
            active[span] |= (np.abs(x - lo) < scale) | (np.abs(x - hi) < scale)
        if stage.path_constraints:
            active[span] = True
    return active


def switch_time_errors(found: Sequence[float], reference: Sequence[float]) -> np.ndarray:
    """Absolute differences of two switch-time lists of equal length (s); inf if they differ
    in length."""
    if len(found) != len(reference):
        return np.array([math.inf])
    return np.abs(np.asarray(found, float) - np.asarray(reference, float))
