"""Arc detection: the arc sequence of every input (upper or lower bound, inside, held on a path
constraint) per stage, switching times estimated below the grid spacing from the input's area,
and state-constrained arcs (:attr:`Arc.held_states`, e.g. a cruise at the speed limit).

A state bound of order 2 (:func:`rate_state`: the input appears in the state's second
derivative, as in a sway limit) is met on boundary arcs that hold the state and its rate
(:func:`held_on_bound`), or at touch points, arcs of zero length found where the re-simulated
grid reaches the bound at an isolated extremum (:func:`touch_points`,
:func:`with_touch_points`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.adjoint import propagate_piecewise
from crane_ocp.memo import Memo
from crane_ocp.problem import Problem, Stage
from crane_ocp.solution import Solution

__all__ = ["Arc", "Structure", "detect_structure", "UPPER", "LOWER", "INTERIOR", "FIXED", "PATH",
           "bound_scale", "parse_path_level", "rate_state", "held_on_bound", "dense_states",
           "touch_points", "with_touch_points", "Touch"]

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


def parse_path_level(level: str) -> tuple[int, str]:
    """The constraint index and side of a :data:`PATH` level.

    Parameters
    ----------
    level : str
        ``"path:<constraint index>:<upper|lower>"``.
    """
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
                kept[-1] = replace(last, end=arc.end)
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


def bound_scale(lo: float, hi: float) -> float:
    """The scale of a state's bounds: their distance when both are finite, else the finite
    one's size (at least 1); a tolerance relative to it is scaled to the problem (a speed
    limit of 1e-6 m/s is not within 1e-6 of zero).

    Parameters
    ----------
    lo, hi : float
        Lower and upper bound (the state's unit), possibly infinite.
    """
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
        scale = bound_scale(*pair)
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
            arc = replace(arc, start=next_start)
            next_start = None
        if INTERIOR not in arc.levels:
            out.append(arc)
            continue
        nodes = _nodes_in(t, arc.start, arc.end)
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
            out[-1] = replace(previous, end=start)
        out += pieces
        if following is not None and end != arc.end:
            next_start = end
    return out


def _nodes_in(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """Indices of the nodes ``t`` (s) in ``[start, end]``, to rounding."""
    span = 1e-9 * max(1.0, abs(end))
    return np.flatnonzero((t >= start - span) & (t <= end + span))


def _mean_values(solution: Solution, arc: Arc, k0: int, k1: int) -> tuple[float, ...]:
    """:attr:`Arc.values` with each interior input's mean over grid intervals ``k0 .. k1-1``."""
    return tuple(float(np.mean(solution.inputs[j, k0:k1])) if level == INTERIOR else v
                 for j, (level, v) in enumerate(zip(arc.levels, arc.values, strict=True)))


def _remainder(solution: Solution, stage: Stage, arc: Arc, start: float, end: float,
               tolerance: float, after: bool) -> list[Arc]:
    """The part ``[start, end]`` (s) of interior ``arc`` before (``after`` False) or after a
    boundary arc: held on a state bound of order 1 from the boundary arc on while its nodes
    lie there (a boundary arc of a sway limit that ends on the speed limit goes on as a
    cruise), the rest interior."""
    model, t = solution.model, solution.time
    nodes = _nodes_in(t, start, end)
    if not after:
        nodes = nodes[::-1]
    for name, (lo, hi) in stage.state_bounds.items():
        if rate_state(model, name) is not None or nodes.size < 2:
            continue
        x = solution.states[model.state_index(name), nodes]
        for bound in (lo, hi):
            on = np.abs(x - bound) <= tolerance * bound_scale(lo, hi)
            count = int(np.argmin(on)) if not np.all(on) else on.size
            if not math.isfinite(bound) or count < 2:
                continue
            edge = float(t[nodes[count - 1]])
            cut = sorted(int(k) for k in nodes[:count])
            values = _mean_values(solution, arc, cut[0], cut[-1])
            held = held_on_bound(model, name, bound)
            if after:
                pieces = [Arc(arc.stage, start, edge, arc.levels, values, held),
                          Arc(arc.stage, edge, end, arc.levels, arc.values)]
            else:
                pieces = [Arc(arc.stage, start, edge, arc.levels, arc.values),
                          Arc(arc.stage, edge, end, arc.levels, values, held)]
            return [p for p in pieces if p.duration > 0]
    return [Arc(arc.stage, start, end, arc.levels, arc.values)]


def _boundary_arcs(arcs: list[Arc], solution: Solution, stage: Stage, tolerance: float,
                   max_gap: int) -> list[Arc]:
    """Boundary arcs of state bounds of order 2 (:func:`rate_state`) inside the interior arcs
    of one stage that :func:`_state_constrained_arcs` left unheld.

    On such an arc the grid input chatters about the one that keeps the state on its bound
    (it holds the state at the nodes only), and the junction intervals need not be on the
    bound. The longest run of nodes on a bound (gaps of at most ``max_gap`` nodes closed),
    spanning at least two intervals, becomes an arc held by :func:`held_on_bound` with the
    mean grid input of the run, after an arc of zero length that holds the entry. A remainder
    of the interior arc on another state bound next to the boundary arc is held there
    (:func:`_remainder`); what is left of it, if at most ``max_gap`` intervals long beside a
    held arc, goes to the bound arc on its other side (the refinement moves the junction).
    """
    model, t = solution.model, solution.time
    orders = [(name, pair) for name, pair in stage.state_bounds.items()
              if rate_state(model, name) is not None]
    if not orders:
        return arcs
    out: list[Arc] = []
    produced: set[int] = set()  # ids of the remainders
    for arc in arcs:
        if arc.held_states or INTERIOR not in arc.levels:
            out.append(arc)
            continue
        nodes = _nodes_in(t, arc.start, arc.end)
        best: tuple[int, int, str, float] | None = None
        for name, (lo, hi) in orders:
            x = solution.states[model.state_index(name), nodes]
            for bound in (lo, hi):
                if not math.isfinite(bound):
                    continue
                runs: list[tuple[int, int]] = []
                for a, b in _runs(np.abs(x - bound) <= tolerance * bound_scale(lo, hi)):
                    if runs and a - runs[-1][1] - 1 <= max_gap:
                        runs[-1] = (runs[-1][0], b)
                    else:
                        runs.append((a, b))
                for a, b in runs:
                    if b - a >= 2 and (best is None or b - a > best[1] - best[0]):
                        best = (a, b, name, float(bound))
        if best is None:
            out.append(arc)
            continue
        a, b, name, bound = best
        k0, k1 = int(nodes[a]), int(nodes[b])
        values = _mean_values(solution, arc, k0, k1)
        begin, finish = max(float(t[k0]), arc.start), min(float(t[k1]), arc.end)
        if begin > arc.start:
            pieces = _remainder(solution, stage, arc, arc.start, begin, tolerance, False)
            out += pieces
            produced.update(id(p) for p in pieces)
        held = held_on_bound(model, name, bound)
        # The entry: state on its bound with zero rate at one instant (an arc of zero
        # length); the refinement's input keeps it there on the arc.
        out.append(Arc(arc.stage, begin, begin, arc.levels, values, held))
        out.append(Arc(arc.stage, begin, finish, arc.levels, values, held))
        if finish < arc.end:
            pieces = _remainder(solution, stage, arc, finish, arc.end, tolerance, True)
            out += pieces
            produced.update(id(p) for p in pieces)
    # Short interior remainders beside a boundary arc: junction intervals of the bound arc on
    # their other side.
    spacing = float(np.max(np.diff(t), initial=0.0))
    merged: list[Arc] = []
    for i, arc in enumerate(out):
        before = merged[-1] if merged else None
        after = out[i + 1] if i + 1 < len(out) else None
        short = (id(arc) in produced and not arc.held_states
                 and arc.duration <= max_gap * spacing * (1 + 1e-9))
        bang = [n for n in (before, after) if n is not None and not n.held_states
                and INTERIOR not in n.levels]
        beside = [n for n in (before, after) if n is not None and n.held_states]
        if short and bang and beside:
            if before is not None and before is bang[0]:
                merged[-1] = replace(before, end=arc.end)
            elif after is not None:
                out[i + 1] = replace(after, start=arc.start)
            continue
        merged.append(arc)
    return merged


def detect_structure(
    solution: Solution, *, tolerance: float = 1e-3, max_transition: int = 2,
    merge_tolerance: float = 1e-9, state_tolerance: float = 1e-6, touches: bool = True,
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
        An interior arc whose nodes (but the first and last) lie within ``state_tolerance``
        times :func:`bound_scale` of a state bound of its stage is state-constrained
        (:attr:`Arc.held_states`, e.g. a cruise at the speed limit), its junctions estimated
        below the grid spacing; a gap of at most ``max_transition + 1`` nodes off the bound
        inside it (an excursion the grid does not resolve) becomes two bound arcs.
    touches : bool
        Insert the touch points of bounds of order 2 (:func:`touch_points` within
        ``state_tolerance``, more than ``max_transition + 1`` grid intervals from the arcs
        held on the bound; :func:`with_touch_points`).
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
        stage_arcs = _state_constrained_arcs(stage_arcs, solution, stage, state_tolerance,
                                             max_transition + 1)
        arcs += _boundary_arcs(stage_arcs, solution, stage, state_tolerance, max_transition + 1)
    structure = Structure(tuple(arcs), model.input_names)
    if touches:
        spacing = float(np.max(solution.interval_durations, initial=0.0))
        structure = with_touch_points(structure, model, touch_points(
            solution, structure, tolerance=state_tolerance, margin=(max_transition + 1) * spacing))
    return structure



# ------------------------------------------------ state bounds of order 2: touch points
#: The rate state of a state of order 2, by (model, state name); "" for none.
_RATES: Memo[str] = Memo("structure.rate_states", 256)


def rate_state(model: Any, name: str) -> str | None:
    """The state that is the rate of state ``name`` when a bound on ``name`` is of order 2:
    ``name``'s rate does not involve the inputs and is itself a state (``x_i' = x_m``) whose
    rate does (``sway_angle' = sway_rate``, ``sway_rate' = -(g/l) sway_angle - u/l``).
    ``None`` for a bound of order 1 (``speed' = u``) or any other case.

    Parameters
    ----------
    model : Model
        The model.
    name : str
        One of its states.
    """
    def make() -> str:
        rate = model.rhs[model.state_index(name)]
        if ca.depends_on(rate, model.u):
            return ""
        return next((other for m, other in enumerate(model.state_names)
                     if ca.is_equal(rate, model.x[m], 2)
                     and ca.depends_on(model.rhs[m], model.u)), "")

    return _RATES.get_or_make((model, name), make) or None


def held_on_bound(model: Any, name: str, bound: float) -> tuple[tuple[str, float], ...]:
    """:attr:`Arc.held_states` of an arc on which state ``name`` stays on ``bound``: the state,
    and for a bound of order 2 (:func:`rate_state`) its rate at zero too, so that a
    piecewise-constant input keeps the state on the bound between the nodes as well (on a
    boundary arc) or makes the bound an extremum (at a touch point, an arc of zero length).

    Parameters
    ----------
    model : Model
        The model.
    name : str
        A state.
    bound : float
        The bound (the state's unit).
    """
    rate = rate_state(model, name)
    return ((name, float(bound)),) + (((rate, 0.0),) if rate is not None else ())


def dense_states(solution: Solution, points: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """The states at ``points + 1`` evenly spaced times of every interval, re-integrated from
    the interval's start node: exactly (matrix exponential) for a linear, time-invariant model
    with piecewise-constant inputs and no laws, else by :meth:`Solution.dense` (CVODES).

    Parameters
    ----------
    solution : Solution
        Any solution.
    points : int
        Sub-intervals per control interval.

    Returns
    -------
    times : numpy.ndarray, shape (n,)
        In s, in time order (interval ends appear twice).
    states : numpy.ndarray, shape (nx, n)
    """
    model = solution.model
    exact = (model.is_linear and not model.time_dependent and solution.input_points is None
             and not any(s.input_laws for s in solution.problem.stages))
    if not exact:
        t, x, _ = solution.dense(points + 1)
        return t, x
    times, states = [], []
    for k, (t0, h) in enumerate(zip(solution.time[:-1], solution.interval_durations,
                                    strict=True)):
        if h <= 0:
            continue
        steps = np.full(points, h / points)
        inputs = np.repeat(solution.inputs[:, k:k + 1], points, axis=1)
        states.append(propagate_piecewise(model, solution.parameters, solution.states[:, k],
                                          steps, inputs))
        times.append(t0 + np.linspace(0.0, h, points + 1))
    if not times:
        return solution.time.copy(), solution.states.copy()
    return np.concatenate(times), np.hstack(states)


@dataclass(frozen=True)
class Touch:
    """A touch point: a state reaches its bound of order 2 at an isolated time.

    Found by :func:`touch_points`, inserted by :func:`with_touch_points`.

    Attributes
    ----------
    stage : int
        Stage of the original problem.
    time : float
        Estimated time (s) of the extremum (the rate's zero).
    name : str
        The state.
    bound : float
        The bound it touches (the state's unit).
    excess : float
        How far the re-simulated state passes the bound there (the state's unit, > 0 beyond
        it, < 0 short of it).
    """

    stage: int
    time: float
    name: str
    bound: float
    excess: float


def touch_points(solution: Solution, structure: Structure, *, parent: Problem | None = None,
                 tolerance: float = 1e-6, margin: float = 0.0,
                 points: int = 16) -> tuple[Touch, ...]:
    """The isolated extrema at which the re-simulated ``solution`` (:func:`dense_states`)
    reaches or passes a state bound of order 2 (:func:`rate_state`) of its stage.

    An extremum is where the rate changes sign towards the bound and back (its time by linear
    interpolation of the rate), more than ``margin`` (s) inside its stage and away from every
    arc of ``structure`` that holds the state on that bound (whose ends are junctions); it
    counts when the state there is within ``tolerance`` times :func:`bound_scale` of the bound
    or beyond it (a grid solution passes the bound between two nodes on it).

    Parameters
    ----------
    solution : Solution
        A solution of the problem the structure is of (grid or refined).
    structure : Structure
        Its arcs (original stage indices in :attr:`Arc.stage`).
    parent : Problem, optional
        The problem whose stages :attr:`Arc.stage` numbers (default: the solution's own, a
        grid solution's; a refined solution's is the problem that was refined).
    tolerance : float
        Relative distance to the bound that counts as reaching it; a negative value asks for
        a state beyond the bound by more than ``-tolerance`` (relative).
    margin : float
        Distance (s) from the held arcs within which an extremum is a junction.
    points : int
        Samples per control interval.

    Returns
    -------
    tuple of Touch
        In time order.
    """
    problem, model = parent or solution.problem, solution.model
    orders = {name: rate_state(model, name) for stage in problem.stages
              for name in stage.state_bounds}
    if not any(orders.values()):
        return ()
    times, states = dense_states(solution, points)
    found: list[Touch] = []
    for arc_stage in sorted({a.stage for a in structure.arcs}):
        arcs = [a for a in structure.arcs if a.stage == arc_stage]
        begin, end = arcs[0].start, arcs[-1].end
        stage = problem.stages[arc_stage]
        inside = (times >= begin) & (times <= end)
        t = times[inside]
        for name, (lo, hi) in stage.state_bounds.items():
            rate = orders.get(name)
            if rate is None:
                continue
            x = states[model.state_index(name), inside]
            r = states[model.state_index(rate), inside]
            scale = bound_scale(lo, hi)
            for bound, direction in ((hi, 1.0), (lo, -1.0)):
                if not math.isfinite(bound):
                    continue
                held = [(a.start - margin, a.end + margin) for a in arcs
                        if (name, float(bound)) in a.held_states]
                d, q = direction * (x - bound), direction * r
                turn = np.flatnonzero((q[:-1] > 0) & (q[1:] < 0) & (t[1:] > t[:-1]))
                for k in turn:
                    tau = float(t[k] + (t[k + 1] - t[k]) * q[k] / (q[k] - q[k + 1]))
                    if not begin + margin < tau < end - margin:
                        continue  # at a stage's end: a terminal condition, not a touch
                    excess = float(max(d[k], d[k + 1]))
                    if excess < -tolerance * scale if tolerance >= 0 else \
                            excess <= -tolerance * scale:
                        continue
                    if any(a <= tau <= b for a, b in held):
                        continue
                    found.append(Touch(arc_stage, tau, name, float(bound), excess))
    return tuple(sorted(found, key=lambda touch: touch.time))


def with_touch_points(structure: Structure, model: Any,
                      touches: Sequence[Touch]) -> Structure:
    """``structure`` with an arc of zero length at every touch point, holding the state on
    its bound and its rate at zero (:func:`held_on_bound`): the arc it falls in is split there
    (a touch at an arc's end goes between the two arcs). The inputs of the new arc are
    interior (fixed inputs stay fixed), so the refinement may also open it into a boundary arc
    of positive length where the input that holds the state there is admissible.

    Parameters
    ----------
    structure : Structure
        The arcs.
    model : Model
        The model (for the rate states).
    touches : sequence of Touch
        From :func:`touch_points`.
    """
    arcs = list(structure.arcs)
    for touch in touches:
        held = held_on_bound(model, touch.name, touch.bound)
        index = next((i for i, a in enumerate(arcs) if a.stage == touch.stage
                      and a.start <= touch.time <= a.end and not a.held_states), None)
        if index is None:
            continue
        arc = arcs[index]
        levels = tuple(FIXED if level == FIXED else INTERIOR for level in arc.levels)
        point = Arc(arc.stage, touch.time, touch.time, levels, arc.values, held)
        near = 1e-9 * max(1.0, abs(touch.time))
        if touch.time - arc.start <= near:
            arcs[index:index] = [Arc(arc.stage, arc.start, arc.start, levels, arc.values,
                                     held)]
        elif arc.end - touch.time <= near:
            arcs[index + 1:index + 1] = [Arc(arc.stage, arc.end, arc.end, levels,
                                             arc.values, held)]
        else:
            arcs[index:index + 1] = [
                Arc(arc.stage, arc.start, touch.time, arc.levels, arc.values), point,
                Arc(arc.stage, touch.time, arc.end, arc.levels, arc.values)]
    return Structure(tuple(arcs), structure.input_names)
