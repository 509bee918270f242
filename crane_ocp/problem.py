"""Specification of an optimal-control problem, independent of how it is solved.

A :class:`Problem` is a model, a sequence of :class:`Stage` objects (states continuous
between stages), boundary conditions and a cost. It holds no solver state: a method
(:class:`~crane_ocp.transcription.MultipleShooting`) turns it into an NLP, and solving that
gives a :class:`~crane_ocp.solution.Solution`.

Free time is a value, not a flag: ``Stage(duration=FreeTime(5.0))``. Costs combine with
``+`` and weights: ``MinimumTime() + 0.1 * Lagrange(u**2)``. Dynamics, path constraints and
running costs may use the model's time symbol ``model.t`` (s).

Examples
--------
>>> from crane_ocp import linear_pendulum
>>> model = linear_pendulum()
>>> problem = Problem(
...     model,
...     stages=[Stage(duration=FreeTime(6.0), intervals=100,
...                   input_bounds={"acceleration": (-1.0, 1.0)},
...                   state_bounds={"speed": (0.0, 3.0)})],
...     initial_state={"position": 0, "speed": 0, "sway_angle": 0, "sway_rate": 0},
...     final_state={"speed": 3.0, "sway_angle": 0, "sway_rate": 0},
... )
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca

from crane_ocp.errors import (
    InfeasibleProblemError,
    InvalidParameterError,
    require_finite,
    require_integer,
    require_positive,
)
from crane_ocp.models import Model

__all__ = ["FreeTime", "PathConstraint", "Stage", "MinimumTime", "Mayer", "Lagrange", "CostSum",
           "DurationSum", "Problem", "MIN_INTERVALS_PER_PERIOD", "require_resolution",
           "sized_intervals"]

#: Fewest control intervals per oscillation period (of the fastest mode, e.g. the pendulum at
#: its shortest rope) that a grid may have. Each arc of a sway-free motion lasts a fraction of
#: a period, and the grid must show the arcs for :func:`~crane_ocp.structure.refine` to find
#: them; it also keeps RK4 (2 steps per interval) far inside its stability limit
#: (``w h / 2 = pi / 8`` against 2.8).
MIN_INTERVALS_PER_PERIOD = 8


def require_resolution(intervals: int, shortest_duration: float, period: float,
                       parameter: str = "intervals") -> int:
    """Reject a grid that cannot resolve an oscillation before anything is built.

    Parameters
    ----------
    intervals : int
        Control intervals N of the grid.
    shortest_duration : float
        A lower bound of the problem's duration (s), so the intervals are at least
        ``shortest_duration / intervals`` long.
    period : float
        The shortest oscillation period (s) the grid must resolve.
    parameter : str
        Name of the parameter in the error.

    Raises
    ------
    InvalidParameterError
        When ``intervals < MIN_INTERVALS_PER_PERIOD * shortest_duration / period``.
    """
    needed = math.ceil(MIN_INTERVALS_PER_PERIOD * shortest_duration / period)
    if intervals < needed:
        raise InvalidParameterError(
            parameter,
            f"must be >= {needed} for this move: it lasts at least {shortest_duration:.4g} s, "
            f"and the grid needs {MIN_INTERVALS_PER_PERIOD} intervals per pendulum period "
            f"({period:.4g} s) to resolve the sway", intervals)
    return intervals


def sized_intervals(shortest_duration: float, period: float, default: int,
                    most: int = 1200) -> int:
    """The grid size for a move when the user gave none: ``default``, or the
    :func:`require_resolution` minimum when the move is long against the period, at most
    ``most`` (beyond that the explicit rule's error explains the move is too long).

    Parameters
    ----------
    shortest_duration, period : float
        See :func:`require_resolution` (s).
    default : int
        The problem's usual N.
    most : int
        Largest N chosen automatically.

    Returns
    -------
    int
    """
    needed = math.ceil(MIN_INTERVALS_PER_PERIOD * shortest_duration / period)
    return int(min(max(default, needed), most))


@dataclass(frozen=True)
class FreeTime:
    """A free stage duration (s) with its initial guess and bounds.

    Parameters
    ----------
    guess : float
        Initial guess (s), > 0.
    lower, upper : float
        Bounds on the duration (s); ``0 <= lower <= guess <= upper``.
    scale : float, optional
        Nominal duration (s) by which the solver scales this one
        (:attr:`~crane_ocp.transcription.SolverOptions.scaling`). Default: the total of the
        problem's duration guesses, one time unit for every stage (the move time). Give
        it when the guess is accurate and far shorter than the move (a pulse of 1e-7 s in
        a move of 0.1 s): the duration is then solved in units of itself.
    """

    guess: float
    lower: float = 0.0
    upper: float = math.inf
    scale: float | None = None

    def __post_init__(self) -> None:
        require_positive("FreeTime.guess", self.guess)
        if self.scale is not None:
            require_positive("FreeTime.scale", self.scale)
        lower = float(self.lower)
        upper = float(self.upper)
        if math.isnan(lower) or lower < 0:
            raise InvalidParameterError("FreeTime.lower", "must be >= 0 s", self.lower)
        if math.isnan(upper) or upper < lower:
            raise InvalidParameterError("FreeTime.upper", "must be >= lower", self.upper)


@dataclass(frozen=True, eq=False)
class PathConstraint:
    """Path inequality ``lower <= expression(t, x, u, p) <= upper``.

    Parameters
    ----------
    expression : casadi.SX
        Scalar expression of the model's ``x``, ``u`` and ``p`` symbols, and optionally of its
        time symbol ``t`` (s, from the start of the problem).
    lower, upper : float
        Bounds; ``upper = 0`` and ``lower = -inf`` give ``g <= 0``.
    name : str
        For reports.
    enforce : {"intervals", "nodes"}
        ``"nodes"`` imposes the inequality at every node with the control of the interval
        that starts there. ``"intervals"`` imposes it at both ends of each interval with that
        interval's control (the left and the right limit at every node), which covers the
        whole interval when the expression is monotone inside an interval; dense simulation
        of the result shows it (``Solution.max_path_violation``).
    """

    expression: ca.SX
    lower: float = -math.inf
    upper: float = 0.0
    name: str = "path"
    enforce: str = "intervals"

    def __post_init__(self) -> None:
        if self.enforce not in ("intervals", "nodes"):
            raise InvalidParameterError(
                "PathConstraint.enforce", "must be 'intervals' or 'nodes'", self.enforce)
        # Keep the caller's object: built problems recognise a constraint by its expression.
        expression = (self.expression if isinstance(self.expression, ca.SX)
                      else ca.SX(self.expression))
        if expression.numel() != 1:
            raise InvalidParameterError("PathConstraint.expression", "must be scalar", self.name)
        object.__setattr__(self, "expression", expression)
        if not float(self.lower) <= float(self.upper):
            raise InvalidParameterError("PathConstraint", "lower must be <= upper", self.name)


@dataclass(frozen=True, eq=False)
class Stage:
    """One phase of a multi-stage problem.

    Parameters
    ----------
    duration : float or FreeTime
        Fixed duration (s) or a free one.
    intervals : int
        Number of control intervals N (piecewise-constant input on each).
    input_bounds : mapping of str to (float, float)
        ``{input name: (lower, upper)}`` in the input's unit.
    state_bounds : mapping of str to (float, float)
        ``{state name: (lower, upper)}``, imposed at every node of the stage.
    fixed_inputs : mapping of str to float
        Inputs held at a value on the whole stage (used by refinement for arcs on a bound).
    input_laws : mapping of str to casadi.SX
        Inputs that follow a feedback law on this stage, ``{input name: expression of the
        model's x, u and p}`` (used by refinement for arcs on which a path constraint holds
        the input, e.g. a voltage that keeps an acceleration on its limit). The dynamics see
        the law; the input's own bounds are imposed on the law at both ends of every interval.
    path_constraints : sequence of PathConstraint
        Constraints ``lower <= g(t, x, u, p) <= upper`` imposed on this stage.
    name : str
        Label of the stage (empty for none); the stages of a refinement are named after it.
    """

    duration: float | FreeTime
    intervals: int = 50
    input_bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    state_bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fixed_inputs: Mapping[str, float] = field(default_factory=dict)
    path_constraints: tuple[PathConstraint, ...] = ()
    input_laws: Mapping[str, ca.SX] = field(default_factory=dict)
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals",
                           require_integer("Stage.intervals", self.intervals, minimum=1))
        if not isinstance(self.duration, FreeTime):
            require_positive("Stage.duration", self.duration)
        for label, bounds in (("input_bounds", self.input_bounds),
                              ("state_bounds", self.state_bounds),
                              ("fixed_inputs", self.fixed_inputs)):
            if not isinstance(bounds, Mapping):
                raise InvalidParameterError(f"Stage.{label}", "must be a mapping {name: ...}",
                                            bounds)
        for label, bounds in (("input_bounds", self.input_bounds),
                              ("state_bounds", self.state_bounds)):
            for key, pair in bounds.items():
                try:
                    lo, hi = (float(v) for v in pair)
                except (TypeError, ValueError):
                    raise InvalidParameterError(f"{label}[{key!r}]", "must be two numbers "
                                                "(lower, upper)", pair) from None
                if math.isnan(lo) or math.isnan(hi):
                    raise InvalidParameterError(f"{label}[{key!r}]", "must not be NaN", pair)
                if lo > hi:
                    raise InfeasibleProblemError(
                        f"{label}[{key!r}]", "lower bound must be <= upper bound", pair)
        for key, value in self.fixed_inputs.items():
            require_finite(f"fixed_inputs[{key!r}]", value)
        object.__setattr__(self, "path_constraints", tuple(self.path_constraints))
        clash = set(self.fixed_inputs) & set(self.input_laws)
        if clash:
            raise InvalidParameterError("Stage.input_laws", "an input cannot be fixed and follow "
                                        "a law on the same stage", sorted(clash))

    @property
    def free(self) -> bool:
        """True when the duration is a decision variable."""
        return isinstance(self.duration, FreeTime)

    @property
    def duration_guess(self) -> float:
        """The fixed duration or the guess of a free one (s)."""
        return self.duration.guess if isinstance(self.duration, FreeTime) else float(self.duration)

    def with_(self, **changes: Any) -> Stage:
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            New values of fields of :class:`Stage`, by name (``dataclasses.replace``).
        """
        return replace(self, **changes)


class _CostAlgebra:
    """``cost + cost`` and ``weight * cost`` give a :class:`CostSum`."""

    def terms(self) -> tuple[tuple[float, Any], ...]:
        """``((weight, elementary cost), ...)``."""
        return ((1.0, self),)

    def __add__(self, other: Any) -> CostSum:
        if not isinstance(other, _CostAlgebra):
            return NotImplemented
        return CostSum(self.terms() + other.terms())

    def __mul__(self, weight: Any) -> CostSum:
        if isinstance(weight, _CostAlgebra) or not isinstance(weight, (int, float)):
            return NotImplemented
        return CostSum(tuple((float(weight) * w, c) for w, c in self.terms()))

    __rmul__ = __mul__


@dataclass(frozen=True)
class MinimumTime(_CostAlgebra):
    """Cost: total duration of all stages (s). Every stage must have a free duration."""


@dataclass(frozen=True, eq=False)
class Mayer(_CostAlgebra):
    """Cost: ``expression(x(t_f), p)``, an SX expression of the model's ``x`` and ``p``.

    Parameters
    ----------
    expression : casadi.SX
        Scalar expression of the model's ``x`` and ``p`` at the final time.
    """

    expression: ca.SX


@dataclass(frozen=True, eq=False)
class Lagrange(_CostAlgebra):
    """Cost: integral of ``expression(t, x, u, p)`` over the horizon, integrated by the
    method (RK4 or CVODES quadrature, or the collocation quadrature).

    Parameters
    ----------
    expression : casadi.SX
        Scalar integrand of the model's ``t``, ``x``, ``u`` and ``p`` (cost unit per s).
    """

    expression: ca.SX


@dataclass(frozen=True, eq=False)
class CostSum(_CostAlgebra):
    """A weighted sum of elementary costs, built by ``+`` and ``*``:
    ``MinimumTime() + 0.1 * Lagrange(u ** 2)``.

    Parameters
    ----------
    parts : tuple of (float, MinimumTime | Mayer | Lagrange)
        Weight and cost of each term.
    """

    parts: tuple[tuple[float, Any], ...]

    def __post_init__(self) -> None:
        parts = tuple((require_finite("cost weight", w), c) for w, c in self.parts)
        if not parts or not all(isinstance(c, (MinimumTime, Mayer, Lagrange)) for _, c in parts):
            raise InvalidParameterError("cost", "a sum needs MinimumTime, Mayer or Lagrange "
                                        "terms", self.parts)
        object.__setattr__(self, "parts", parts)

    def terms(self) -> tuple[tuple[float, Any], ...]:
        return self.parts


Cost = MinimumTime | Mayer | Lagrange | CostSum


@dataclass(frozen=True)
class DurationSum:
    """Constraint ``lower <= sum of the durations of stages <= upper`` (s).

    Parameters
    ----------
    lower, upper : float
        Bounds on the sum (s); equal bounds fix it (a fixed horizon split into free stages).
    stages : tuple of int or None
        Indices of the stages summed; ``None`` sums all.
    """

    lower: float = 0.0
    upper: float = math.inf
    stages: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        lower, upper = float(self.lower), float(self.upper)
        if math.isnan(lower) or math.isnan(upper) or lower < 0:
            raise InvalidParameterError("DurationSum.lower", "must be >= 0 s", self.lower)
        if upper < lower:
            raise InfeasibleProblemError("DurationSum", "lower must be <= upper",
                                         (self.lower, self.upper))
        if self.stages is not None:
            stages = tuple(int(require_integer("DurationSum.stages", i, minimum=0))
                           for i in self.stages)
            if not stages:
                raise InvalidParameterError("DurationSum.stages", "must name a stage", stages)
            object.__setattr__(self, "stages", stages)


@dataclass(frozen=True, eq=False)
class Problem:
    """An optimal-control problem on ``model``.

    Parameters
    ----------
    model : Model
        The dynamics (states, inputs and parameters by name, SI units).
    stages : sequence of Stage
        At least one; states are continuous from one stage to the next.
    initial_state : mapping of str to float
        Values of some or all states at the start (the others are free).
    final_state : mapping of str to float or (float, float)
        Values of some or all states at the end: a number is an equality, a pair
        ``(lower, upper)`` bounds the final value.
    cost : MinimumTime, Mayer, Lagrange or CostSum
        Default :class:`MinimumTime`.
    final_constraints : sequence of casadi.SX
        Extra terminal equalities ``c(x(t_f), p) = 0`` in the model's ``x`` and ``p``.
    parameters : mapping of str to float
        Default parameter values (the NLP keeps them symbolic; change them at solve time).
    duration_sums : sequence of DurationSum
        Constraints on sums of stage durations (e.g. a fixed total horizon).
    scales : mapping of str to float
        Nominal magnitudes of states and inputs by name, in their units (e.g.
        ``{"position": 50.0, "sway_angle": 0.1}``: m, rad), each finite and > 0. The
        transcription solves in the variables divided by them
        (:attr:`~crane_ocp.transcription.SolverOptions.scaling`); a state or input not named
        here takes the largest finite magnitude of its bounds and boundary values, else 1.
        They change how the solver sees the problem, never its solution.
    """

    model: Model
    stages: Sequence[Stage]
    initial_state: Mapping[str, float] = field(default_factory=dict)
    final_state: Mapping[str, float | tuple[float, float]] = field(default_factory=dict)
    cost: Cost = field(default_factory=MinimumTime)
    final_constraints: Sequence[ca.SX] = ()
    parameters: Mapping[str, float] = field(default_factory=dict)
    duration_sums: Sequence[DurationSum] = ()
    scales: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.scales, Mapping):
            raise InvalidParameterError("scales", "must be a mapping {state or input name: "
                                        "nominal magnitude}", self.scales)
        for name in self.scales:
            if name not in self.model.state_names and name not in self.model.input_names:
                raise InvalidParameterError("scales", f"{name!r} is not a state or input of "
                                            f"the model", name)
        object.__setattr__(self, "scales", {name: require_positive(f"scales[{name!r}]", value)
                                            for name, value in self.scales.items()})
        stages = tuple(self.stages)
        if not stages:
            raise InvalidParameterError("stages", "a problem needs at least one stage", stages)
        object.__setattr__(self, "stages", stages)
        object.__setattr__(self, "final_constraints", tuple(self.final_constraints))
        object.__setattr__(self, "duration_sums", tuple(self.duration_sums))
        model = self.model
        for label, values in (("initial_state", self.initial_state),
                              ("final_state", self.final_state)):
            if not isinstance(values, Mapping):
                raise InvalidParameterError(label, "must be a mapping {state name: value}", values)
            for name, value in values.items():
                model.state_index(name)
                if label == "final_state" and isinstance(value, (tuple, list)):
                    try:
                        lo, hi = (float(v) for v in value)
                    except (TypeError, ValueError):
                        raise InvalidParameterError(f"final_state[{name!r}]", "must be a number "
                                                    "or two numbers (lower, upper)",
                                                    value) from None
                    if math.isnan(lo) or math.isnan(hi):
                        raise InvalidParameterError(f"final_state[{name!r}]", "must not be NaN",
                                                    value)
                    if lo > hi:
                        raise InfeasibleProblemError(f"final_state[{name!r}]",
                                                     "lower bound must be <= upper bound", value)
                else:
                    require_finite(f"{label}[{name!r}]", value)
        for i, total in enumerate(self.duration_sums):
            if not isinstance(total, DurationSum):
                raise InvalidParameterError(f"duration_sums[{i}]", "must be a DurationSum", total)
            for index in total.stages or ():
                if index >= len(stages):
                    raise InvalidParameterError(f"duration_sums[{i}].stages",
                                                f"must be < {len(stages)} (stage count)", index)
            members = total.stages if total.stages is not None else range(len(stages))
            fixed = sum(stages[k].duration_guess for k in members if not stages[k].free)
            if all(not stages[k].free for k in members) and not (
                    total.lower - 1e-12 <= fixed <= total.upper + 1e-12):
                raise InfeasibleProblemError(f"duration_sums[{i}]", "fixed stage durations "
                                             "add up outside its bounds", fixed)
        for i, stage in enumerate(stages):
            for name in (*stage.input_bounds, *stage.fixed_inputs, *stage.input_laws):
                model.input_index(name)
            for name in stage.state_bounds:
                model.state_index(name)
            for name, value in stage.fixed_inputs.items():
                lo, hi = stage.input_bounds.get(name, (-math.inf, math.inf))
                if not lo <= value <= hi:
                    raise InfeasibleProblemError(
                        f"stages[{i}].fixed_inputs[{name!r}]", f"must lie in [{lo}, {hi}]", value)
        if not isinstance(self.cost, (MinimumTime, Mayer, Lagrange, CostSum)):
            raise InvalidParameterError("cost", "must be MinimumTime, Mayer, Lagrange or a sum "
                                        "of them", self.cost)
        if any(isinstance(c, MinimumTime) for _, c in self.cost.terms()) and not all(
                s.free for s in stages):
            raise InvalidParameterError(
                "cost", "MinimumTime needs every stage duration to be FreeTime", "MinimumTime")
        for _, term in self.cost.terms():
            if isinstance(term, Mayer) and ca.depends_on(ca.SX(term.expression), model.u):
                raise InvalidParameterError("cost", "a Mayer term may use x(t_f) and p only, "
                                            "not the inputs", "Mayer")
        # Boundary values must respect the bounds of the stage they belong to.
        for label, values, stage in (("initial_state", self.initial_state, stages[0]),
                                     ("final_state", self.final_bounds(), stages[-1])):
            for name, value in values.items():
                lo, hi = stage.state_bounds.get(name, (-math.inf, math.inf))
                v_lo, v_hi = value if isinstance(value, tuple) else (value, value)
                if v_hi < lo or v_lo > hi:
                    raise InfeasibleProblemError(
                        f"{label}[{name!r}]", f"outside its state bounds [{lo}, {hi}]", value)
        model.parameter_values(self.parameters)

    def nominal(self, name: str) -> float:
        """The nominal magnitude of a state or input (its unit): :attr:`scales` when it
        names it, else the largest finite nonzero magnitude of its bounds and boundary values
        (fixed inputs count as bounds), else 1.

        Parameters
        ----------
        name : str
            A state or input of the model.

        Returns
        -------
        float
        """
        given = self.scales.get(name)
        if given is not None:
            return float(given)
        if name in self.model.state_names:
            values = [*(b for st in self.stages for b in st.state_bounds.get(name, ())),
                      self.initial_state.get(name, 0.0), *self.final_bounds().get(name, ())]
        else:
            self.model.input_index(name)
            values = [*(b for st in self.stages for b in st.input_bounds.get(name, ())),
                      *(st.fixed_inputs[name] for st in self.stages if name in st.fixed_inputs)]
        finite = [abs(float(x)) for x in values if math.isfinite(x) and x != 0.0]
        return max(finite) if finite else 1.0

    def final_bounds(self) -> dict[str, tuple[float, float]]:
        """Every final condition as ``{state name: (lower, upper)}`` (equal for equalities)."""
        out = {}
        for name, value in self.final_state.items():
            if isinstance(value, (tuple, list)):
                out[name] = (float(value[0]), float(value[1]))
            else:
                out[name] = (float(value), float(value))
        return out

    def final_equalities(self) -> dict[str, float]:
        """The final conditions that fix a state's value, ``{state name: value}``."""
        return {name: lo for name, (lo, hi) in self.final_bounds().items() if lo == hi}

    @property
    def total_intervals(self) -> int:
        """Number of control intervals over all stages."""
        return sum(s.intervals for s in self.stages)

    def with_(self, **changes: Any) -> Problem:
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            New values of fields of :class:`Problem`, by name (``dataclasses.replace``).
        """
        return replace(self, **changes)

    def applied_inputs(self, stage: int) -> ca.SX:
        """The inputs the dynamics see on ``stage``: the model's ``u`` with every input that
        follows a law replaced by its law (an SX column of ``x``, ``u``, ``p``).

        Parameters
        ----------
        stage : int
            Index of the stage.
        """
        laws = self.stages[stage].input_laws
        model = self.model
        return ca.vertcat(*[ca.SX(laws[name]) if name in laws else model.u[j]
                            for j, name in enumerate(model.input_names)])

    def stage_model(self, stage: int) -> Model:
        """The model of ``stage``: the problem's model, or for a stage with input laws the same
        states and inputs with the laws substituted into the dynamics.

        Parameters
        ----------
        stage : int
            Index of the stage.
        """
        laws = self.stages[stage].input_laws
        if not laws:
            return self.model
        cache: dict[int, Model] = self.__dict__.setdefault("_stage_models", {})
        if stage not in cache:
            cache[stage] = self.model.with_inputs(self.applied_inputs(stage))
        return cache[stage]

    def parameter_values(self, overrides: Mapping[str, float] | None = None) -> Any:
        """Parameter vector: model defaults, then the problem's values, then ``overrides``.

        Parameters
        ----------
        overrides : mapping of str to float, optional
            Parameter values by name (their model units) that take precedence.
        """
        merged = dict(self.parameters)
        merged.update(overrides or {})
        return self.model.parameter_values(merged)
