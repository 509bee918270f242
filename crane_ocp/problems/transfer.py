"""Time-optimal rest-to-rest transfers: constant rope, hoisting, and robust to rope length.

The trolley starts at rest at 0 with the load hanging still and must stop at ``distance``
(m) with the load still again, with ``|u| <= max_acceleration`` (m/s^2) and
``|speed| <= max_speed`` (m/s). Unlike Hong et al.'s recipe (sway-free acceleration, cruise,
mirrored deceleration) the optimum may let the load swing on the way: only the end must be
sway-free. On the linear pendulum its structure is a bang-bang acceleration to the speed
limit, cruise arcs *on* the speed limit (zero acceleration: state-constrained arcs), short
"dips" below the limit that steer the phase of the swing, and the mirrored deceleration; the
refinement of :mod:`crane_ocp.structure` resolves every arc, including the cruise arcs and
boundary arcs shorter than a control interval.

:func:`transfer_problem`, :class:`TransferSolver`, :func:`solve_transfer`
    Constant rope; :class:`TransferResult` also carries the baselines of
    :mod:`crane_ocp.baselines`, the residual sway on the nonlinear pendulum and, optionally,
    the robust variant.
:func:`sensitivity_model`
    A model augmented with the sensitivities ``dx/dp`` of its states to one parameter
    (``S' = df/dx S + df/dp``). With ``robust=True`` the transfer also ends with zero
    ``d(sway)/d(rope length)``, the analogue of ZVD for a time-optimal move.
:func:`hoisting_transfer_problem`, :func:`solve_hoisting_transfer`
    The rope length goes from ``initial_rope_length`` to ``final_rope_length`` during the move,
    the hoist acceleration being the second input of the hoisting model (25).
:func:`hoisting_acceleration`
    Hong et al.'s hoisting case (accelerate to ``max_speed`` while the rope shortens at a
    constant hoist speed): the time-optimal acceleration on the exact time-varying model (25)
    beside the double-stage pattern of :class:`~crane_ocp.patterns.DoubleStage`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.baselines import (
    Baseline,
    SensitivityCurve,
    baseline_table,
    merge_arcs,
    sensitivity_curve,
    transfer_baselines,
)
from crane_ocp.errors import (
    InfeasibleProblemError,
    InvalidParameterError,
    ValidityError,
    require_choice,
    require_in_range,
    require_integer,
    require_positive,
)
from crane_ocp.models import (
    GRAVITY,
    Model,
    Symbol,
    custom_model,
    hoisting_pendulum,
    linear_pendulum,
    nonlinear_pendulum,
)
from crane_ocp.patterns import DoubleStage
from crane_ocp.problem import FreeTime, Problem, Stage, require_resolution
from crane_ocp.simulate import PiecewiseConstant, propagate_linear_pendulum, residual_sway, simulate
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement, Structure, refine
from crane_ocp.transcription import (
    CVODES,
    RK4,
    Exact,
    MultipleShooting,
    SolverOptions,
    TranscribedProblem,
    build,
)

__all__ = [
    "sensitivity_model",
    "robust_pendulum",
    "transfer_problem",
    "TransferResult",
    "TransferSolver",
    "solve_transfer",
    "hoisting_transfer_problem",
    "HoistingTransferResult",
    "HoistingTransferSolver",
    "solve_hoisting_transfer",
    "HoistingAccelerationResult",
    "hoisting_acceleration",
    "structure_sequence",
]

_REST = {"position": 0.0, "speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}
#: Sensitivity states that the robust transfer brings to zero.
ROBUST_STATES = ("sway_angle_sensitivity", "sway_rate_sensitivity")


# ------------------------------------------------------------------------------ models
def sensitivity_model(model: Model, parameter: str, *, name: str | None = None) -> Model:
    """``model`` augmented with the sensitivities of all its states to one parameter.

    For ``x' = f(x, u, p)`` the sensitivity ``S = dx/dp_i`` obeys
    ``S' = (df/dx) S + df/dp_i`` with ``S(0) = 0`` when the initial state does not depend on
    ``p_i``. The new states are called ``<state>_sensitivity`` with unit
    ``<state unit>/<parameter unit>``; inputs and parameters are unchanged. A model that is
    linear in ``(x, u)`` stays linear (its Jacobians depend on ``p`` only), so
    :class:`~crane_ocp.transcription.Exact` still applies.

    Parameters
    ----------
    model : Model
    parameter : str
        Name of the parameter (e.g. ``"rope_length"``).
    name : str, optional
        Name of the new model.

    Returns
    -------
    Model
        ``2 nx`` states.
    """
    index = model.parameter_index(parameter)
    unit = model.parameters[index].unit
    x, u, p = model.x, model.u, model.p
    sensitivity = ca.SX.sym("S", model.nx)
    rate = ca.mtimes(ca.jacobian(model.rhs, x), sensitivity) + ca.jacobian(model.rhs, p[index])
    augmented = ca.Function("augmented", [x, sensitivity, u, p], [ca.vertcat(model.rhs, rate)])
    states = [*model.states, *(
        Symbol(f"{s.name}_sensitivity", f"{s.unit}/{unit}",
               f"d({s.name})/d({parameter})") for s in model.states)]
    nx = model.nx

    def function(xs: ca.SX, us: ca.SX, ps: ca.SX) -> ca.SX:
        return augmented(xs[:nx], xs[nx:], us, ps)

    return custom_model(name or f"{model.name}_d_{parameter}", states, list(model.inputs),
                        function, parameters=model.parameters)


@functools.cache
def robust_pendulum() -> Model:
    """The linear pendulum with the sensitivities of its states to the rope length (8 states).

    ``sway_angle_sensitivity`` is ``d(phi)/d(l)`` (rad/m) and ``sway_rate_sensitivity``
    ``d(phi')/d(l)`` (rad/(s m)); see :func:`sensitivity_model`.
    """
    return sensitivity_model(linear_pendulum(), "rope_length", name="robust_pendulum")


@functools.cache
def _pendulum() -> Model:
    return linear_pendulum()


@functools.cache
def _nonlinear() -> Model:
    return nonlinear_pendulum()


@functools.cache
def _hoisting(nonlinear: bool = False) -> Model:
    return hoisting_pendulum(nonlinear=nonlinear)


# --------------------------------------------------------------------------- validation
def _check(distance: float, rope_length: float, max_speed: float, max_acceleration: float,
           gravity: float) -> tuple[float, float, float, float, float]:
    return (require_positive("distance", distance), require_positive("rope_length", rope_length),
            require_positive("max_speed", max_speed),
            require_positive("max_acceleration", max_acceleration),
            require_positive("gravity", gravity))


def _period(rope_length: float, gravity: float) -> float:
    return 2.0 * math.pi * math.sqrt(rope_length / gravity)


def _time_guess(distance: float, rope_length: float, max_speed: float,
                max_acceleration: float, gravity: float) -> float:
    """A feasible-looking duration (s): the unshaped move plus half a period."""
    return (_unshaped_time(distance, max_speed, max_acceleration)
            + 0.5 * _period(rope_length, gravity))


def _unshaped_time(distance: float, max_speed: float, max_acceleration: float) -> float:
    """Rest-to-rest minimum time (s) of the trolley alone, sway ignored: a lower bound of the
    duration of every transfer with these limits."""
    if distance * max_acceleration >= max_speed**2:
        return distance / max_speed + max_speed / max_acceleration
    return 2.0 * math.sqrt(distance / max_acceleration)


# ------------------------------------------------------------------ constant-rope problem
def transfer_problem(
    *,
    distance: float,
    rope_length: float,
    max_speed: float,
    max_acceleration: float,
    gravity: float = GRAVITY,
    intervals: int = 150,
    robust: bool = False,
    model: Model | None = None,
    upper_time: float | None = None,
) -> Problem:
    """The minimum-time rest-to-rest transfer as a :class:`~crane_ocp.problem.Problem`.

    Parameters
    ----------
    distance : float
        D (m), > 0: from position 0 to D.
    rope_length : float
        l (m), > 0 (a model parameter, so one built problem serves many lengths).
    max_speed : float
        vmax (m/s): ``|speed| <= vmax`` at every node (speed is piecewise linear, so
        everywhere).
    max_acceleration : float
        a_max (m/s^2): ``|u| <= a_max``.
    gravity : float
        g (m/s^2).
    intervals : int
        Control intervals N, at least :data:`~crane_ocp.problem.MIN_INTERVALS_PER_PERIOD` per
        pendulum period over the shortest possible duration of the move (the unshaped one).
    robust : bool
        Also end with zero sensitivity of the sway angle and rate to the rope length (needs the
        :func:`robust_pendulum` model, the default then).
    model : Model, optional
        A model with the states of :func:`~crane_ocp.models.linear_pendulum` (and, for
        ``robust``, of :func:`robust_pendulum`).
    upper_time : float, optional
        Upper bound of the free duration (s); default 10 times the guess.
    """
    d, l, v, a, g = _check(distance, rope_length, max_speed, max_acceleration, gravity)
    require_integer("intervals", intervals, minimum=2)
    require_resolution(intervals, _unshaped_time(d, v, a), _period(l, g))
    return _transfer_problem(d, l, v, a, g, intervals, robust, model, upper_time)


def _transfer_problem(d: float, l: float, v: float, a: float, g: float, intervals: int,
                      robust: bool, model: Model | None, upper_time: float | None) -> Problem:
    model = model or (robust_pendulum() if robust else _pendulum())
    guess = _time_guess(d, l, v, a, g)
    upper = 10.0 * guess if upper_time is None else require_positive("upper_time", upper_time)
    stage = Stage(
        duration=FreeTime(min(guess, upper), lower=0.0, upper=upper),
        intervals=intervals,
        input_bounds={"acceleration": (-a, a)},
        state_bounds={"speed": (-v, v)},
        name="transfer",
    )
    initial = dict(_REST)
    final = dict(_REST, position=d)
    if robust:
        zero = {f"{s}_sensitivity": 0.0 for s in _REST}
        initial.update(zero)
        final.update({name: 0.0 for name in ROBUST_STATES})
    return Problem(model, [stage], initial_state=initial, final_state=final,
                   parameters={"rope_length": l, "gravity": g})


def structure_sequence(structure: Structure) -> str:
    """Arc labels with ``*`` after a state-constrained arc (e.g. ``"+ 0* - + 0* - + 0* -"``:
    ``0*`` is a cruise on the speed limit)."""
    return " ".join(a.label + ("*" if a.held_states else "") for a in structure.arcs)


def _profile(solution: Solution, rows: int = 1) -> PiecewiseConstant:
    """The first ``rows`` inputs of a solution as merged arcs (durations clipped at 0)."""
    profile = PiecewiseConstant(np.maximum(solution.interval_durations, 0.0),
                                solution.inputs[:rows])
    return merge_arcs(profile, tolerance=1e-9)


def _certificate_dict(refinement: Refinement | None) -> dict[str, Any] | None:
    if refinement is None:
        return None
    cert = refinement.certificate
    return {"terminal_error": cert.terminal_error,
            "switching_residual": cert.switching_residual,
            "sign_violation": cert.sign_violation,
            "hamiltonian_spread": cert.hamiltonian_spread,
            "singular_residual": cert.singular_residual,
            "passed": cert.passed()}


class _GridAndRefinement:
    """Status of a result that holds a grid ``Solution`` and an optional ``Refinement``."""

    grid: Solution
    refinement: Refinement | None

    @property
    def refined(self) -> bool:
        """True when the refinement ran and IPOPT solved it."""
        return self.refinement is not None and self.refinement.success

    @property
    def solution(self) -> Solution:
        """The refined solution when available, else the grid solution."""
        return self.refinement.solution if self.refined else self.grid  # type: ignore[union-attr]

    @property
    def success(self) -> bool:
        """Grid solve and (if run) refinement both optimal."""
        return self.grid.success and (self.refinement is None or self.refinement.success)

    @property
    def status(self) -> str:
        """IPOPT status of the refinement if it ran, else of the grid solve."""
        if self.refinement is not None:
            return self.refinement.solution.status.status
        return self.grid.status.status

    @property
    def certified(self) -> bool | None:
        """:attr:`Refinement.certified <crane_ocp.structure.Refinement.certified>`, or
        ``None`` when no refinement ran."""
        return None if self.refinement is None else self.refinement.certified


@dataclass(frozen=True)
class TransferResult(_GridAndRefinement):
    """A time-optimal rest-to-rest transfer for a constant rope, beside the usual recipes.

    Attributes
    ----------
    distance, rope_length, max_speed, max_acceleration, gravity : float
        The move (m, m, m/s, m/s^2, m/s^2).
    robust : bool
        Whether the final sway's sensitivity to the rope length is zero too.
    grid : Solution
        The multiple-shooting solution on N intervals.
    refinement : Refinement or None
        One stage per arc; ``None`` when not refined or the grid solve failed.
    residual_sway : float
        ``sqrt(phi^2 + (phi'/w)^2)`` (rad) at the end of the optimal input (refined if
        successful, else grid), by exact propagation of the linear pendulum (1).
    residual_sway_nonlinear : float
        The same input on the nonlinear pendulum (CVODES, 1e-12) (rad).
    baselines : mapping of str to Baseline or ValidityError
    robust_variant : TransferResult or None
        The robust optimum, when requested.
    rope_length_error : float or None
        Relative rope-length error for the worst-case sway of :meth:`as_dict`.
    """

    distance: float
    rope_length: float
    max_speed: float
    max_acceleration: float
    gravity: float
    robust: bool
    grid: Solution = field(repr=False)
    refinement: Refinement | None = field(repr=False)
    residual_sway: float
    residual_sway_nonlinear: float
    baselines: Mapping[str, Baseline | ValidityError] = field(default_factory=dict, repr=False)
    robust_variant: TransferResult | None = field(default=None, repr=False)
    rope_length_error: float | None = None

    @property
    def final_time(self) -> float:
        """Duration of the optimal move (s)."""
        return self.solution.final_time

    @property
    def structure(self) -> Structure | None:
        """Refined arcs without empty ones, or ``None``."""
        return self.refinement.structure.nonempty() if self.refined else None  # type: ignore

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s) at which the acceleration changes level (refined), else ``()``."""
        structure = self.structure
        if structure is None:
            return ()
        return tuple(b.start for a, b in zip(structure.arcs[:-1], structure.arcs[1:],
                                             strict=True))

    @property
    def sequence(self) -> str:
        structure = self.structure
        return structure_sequence(structure) if structure is not None else ""

    @property
    def profile(self) -> PiecewiseConstant:
        """The optimal trolley acceleration (m/s^2) as merged constant arcs."""
        return _profile(self.solution)

    def baseline(self, name: str) -> Baseline:
        """The baseline called ``name``; raises its ValidityError if it is unavailable."""
        item = self.baselines[require_choice("name", name, tuple(self.baselines))]
        if isinstance(item, ValidityError):
            raise item
        return item

    def sensitivity(self, relative_errors: Any = None) -> dict[str, SensitivityCurve]:
        """Residual sway of the optimum, the robust variant and every available baseline
        against the true rope length (designs at :attr:`rope_length`)."""
        curves = {"optimum": sensitivity_curve("optimum", self.profile,
                                               design_rope_length=self.rope_length,
                                               relative_errors=relative_errors,
                                               gravity=self.gravity)}
        if self.robust_variant is not None:
            curves["robust"] = sensitivity_curve(
                "robust", self.robust_variant.profile, design_rope_length=self.rope_length,
                relative_errors=relative_errors, gravity=self.gravity)
        for name, item in self.baselines.items():
            if isinstance(item, Baseline):
                curves[name] = sensitivity_curve(name, item.profile,
                                                 design_rope_length=self.rope_length,
                                                 relative_errors=relative_errors,
                                                 gravity=self.gravity)
        return curves

    def _core(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "status": self.status,
            "certified": self.certified,
            "final_time_s": self.final_time,
            "switch_times_s": list(self.switch_times),
            "sequence": self.sequence,
            "residual_sway_deg": math.degrees(self.residual_sway),
            "residual_sway_nonlinear_deg": math.degrees(self.residual_sway_nonlinear),
            "grid": {"final_time_s": self.grid.final_time, "intervals": self.grid.inputs.shape[1],
                     "iterations": self.grid.iterations, "solve_time_s": self.grid.solve_time,
                     "build_time_s": self.grid.build_time, "status": self.grid.status.status},
            "refined": None if self.refinement is None else {
                "final_time_s": self.refinement.final_time,
                "iterations": self.refinement.solution.iterations,
                "solve_time_s": self.refinement.solution.solve_time,
                "build_time_s": self.refinement.solution.build_time,
                "status": self.refinement.solution.status.status,
                "certificate": _certificate_dict(self.refinement),
            },
        }

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the ``crane-ocp transfer --json`` output)."""
        out: dict[str, Any] = {
            "problem": "transfer",
            "distance_m": self.distance,
            "rope_length_m": self.rope_length,
            "max_speed_m_s": self.max_speed,
            "max_acceleration_m_s2": self.max_acceleration,
            "gravity_m_s2": self.gravity,
            "robust_design": self.robust,
            **self._core(),
            "baselines": baseline_table(self.baselines, self.final_time if self.success
                                        else None),
            "robust": None,
        }
        variant = self.robust_variant
        if variant is not None:
            error = self.rope_length_error or 0.0
            curves = self.sensitivity(np.linspace(-error, error, 41)) if error > 0 else {}
            out["robust"] = {
                **variant._core(),
                "penalty_percent": 100.0 * (variant.final_time / self.final_time - 1.0),
                "rope_length_error": error,
                "worst_residual_sway_deg": {name: math.degrees(curve.worst(error))
                                            for name, curve in curves.items()},
            }
        return out


class TransferSolver:
    """The constant-rope transfer built once, solved for many moves and rope lengths.

    Parameters
    ----------
    intervals : int
        Control intervals N of the grid problem. The grid must resolve the pendulum: at least
        :data:`~crane_ocp.problem.MIN_INTERVALS_PER_PERIOD` intervals per period over the
        shortest possible duration of the move, else
        :class:`~crane_ocp.errors.InvalidParameterError` before any solve (N = 150 suits
        D = 50 m down to l = 1 m).
    robust : bool
        Solve the robust variant (zero d(sway)/d(rope length) at the end).
    method : MultipleShooting, optional
        Default: exact propagation of the (linear) model.
    options : SolverOptions, optional
        IPOPT options of the grid solve.

    Examples
    --------
    >>> solver = TransferSolver(intervals=150)
    >>> result = solver.solve(distance=50.0, rope_length=20.0, max_speed=3.0,
    ...                       max_acceleration=1.0, baselines=False)
    >>> round(result.final_time, 6)
    20.252229
    """

    def __init__(self, *, intervals: int = 150, robust: bool = False,
                 method: MultipleShooting | None = None,
                 options: SolverOptions | None = None) -> None:
        self.intervals = require_integer("intervals", intervals, minimum=2)
        self.robust = bool(robust)
        # The template fixes the exact propagator's scaling: a short rope (large ||A||) and a
        # long horizon, so that every later move stays inside its accuracy range.
        # (Not a move to solve: the resolution rule of transfer_problem does not apply.)
        template = _transfer_problem(50.0, 0.5, 3.0, 1.0, GRAVITY, self.intervals,
                                     self.robust, None, 2000.0)
        method = method or MultipleShooting(Exact())
        self.transcribed: TranscribedProblem = build(template, method, options=options)
        self._last: Solution | None = None

    @property
    def model(self) -> Model:
        return self.transcribed.model

    def solve_grid(self, *, distance: float, rope_length: float, max_speed: float,
                   max_acceleration: float, gravity: float = GRAVITY,
                   warm_start: bool = False) -> Solution:
        """Only the grid solve, on the built NLP (new bounds and parameters, no rebuild)."""
        d, l, v, a, g = _check(distance, rope_length, max_speed, max_acceleration, gravity)
        problem = transfer_problem(distance=d, rope_length=l, max_speed=v, max_acceleration=a,
                                   gravity=g, intervals=self.intervals, robust=self.robust,
                                   model=self.model)
        guess = self._last if warm_start else None
        grid = self.transcribed.solve(problem=problem, initial_guess=guess,
                                      parameters={"rope_length": l, "gravity": g})
        if grid.success:
            self._last = grid
        return grid

    def solve(
        self,
        *,
        distance: float,
        rope_length: float,
        max_speed: float,
        max_acceleration: float,
        gravity: float = GRAVITY,
        refine_structure: bool = True,
        warm_start: bool = False,
        baselines: bool = True,
        nonlinear: bool = True,
    ) -> TransferResult:
        """Grid solve, refinement, residual sway on both pendulum models, baselines.

        Parameters
        ----------
        distance, rope_length, max_speed, max_acceleration, gravity : float
            See :func:`transfer_problem`.
        refine_structure : bool
            Refine the switching structure (one stage per arc).
        warm_start : bool
            Start IPOPT from the last successful grid solution of this solver.
        baselines : bool
            Also build and measure the recipes of :mod:`crane_ocp.baselines`.
        nonlinear : bool
            Measure residual sway on the nonlinear pendulum too (CVODES).
        """
        d, l, v, a, g = _check(distance, rope_length, max_speed, max_acceleration, gravity)
        grid = self.solve_grid(distance=d, rope_length=l, max_speed=v, max_acceleration=a,
                               gravity=g, warm_start=warm_start)
        refinement = refine(grid) if refine_structure and grid.success else None
        best = refinement.solution if refinement is not None and refinement.success else grid
        profile = _profile(best)
        linear = propagate_linear_pendulum(profile, l, g).residual_amplitude
        swing = (residual_sway(profile, l, g, model="nonlinear").residual_amplitude
                 if nonlinear else math.nan)
        table = (transfer_baselines(distance=d, rope_length=l, max_speed=v, max_acceleration=a,
                                    gravity=g, nonlinear=nonlinear) if baselines else {})
        return TransferResult(d, l, v, a, g, self.robust, grid, refinement, linear, swing, table)


def solve_transfer(
    *,
    distance: float,
    rope_length: float,
    max_speed: float,
    max_acceleration: float,
    gravity: float = GRAVITY,
    intervals: int = 150,
    refine_structure: bool = True,
    robust: float | None = None,
    baselines: bool = True,
    nonlinear: bool = True,
    options: SolverOptions | None = None,
) -> TransferResult:
    """Build and solve the transfer once, with baselines and optionally the robust variant.

    Parameters
    ----------
    distance, rope_length, max_speed, max_acceleration, gravity : float
        See :func:`transfer_problem`.
    intervals : int
        Control intervals N.
    refine_structure : bool
        Refine the switching structure.
    robust : float, optional
        Also solve the robust variant (zero d(sway)/d(l) at the end) and report every
        profile's worst residual sway for true rope lengths within ``+-robust`` (relative,
        in ``[0, 0.9]``) of ``rope_length``.
    baselines, nonlinear : bool
        See :meth:`TransferSolver.solve`.
    options : SolverOptions, optional
        IPOPT options of the grid solves.
    """
    # the move's own rules (numbers, grid resolution), before anything is built
    transfer_problem(distance=distance, rope_length=rope_length, max_speed=max_speed,
                     max_acceleration=max_acceleration, gravity=gravity, intervals=intervals)
    error = None if robust is None else require_in_range("robust", robust, 0.0, 0.9)
    kwargs = {"distance": distance, "rope_length": rope_length, "max_speed": max_speed,
              "max_acceleration": max_acceleration, "gravity": gravity,
              "refine_structure": refine_structure, "nonlinear": nonlinear}
    result = TransferSolver(intervals=intervals, options=options).solve(baselines=baselines,
                                                                        **kwargs)
    if error is None:
        return result
    variant = TransferSolver(intervals=intervals, robust=True, options=options).solve(
        baselines=False, **kwargs)
    return TransferResult(result.distance, result.rope_length, result.max_speed,
                          result.max_acceleration, result.gravity, False, result.grid,
                          result.refinement, result.residual_sway,
                          result.residual_sway_nonlinear, result.baselines, variant, error)


# ------------------------------------------------------------------------------- hoisting
def _check_hoist(initial_rope_length: float, final_rope_length: float, max_hoist_speed: float,
                 max_hoist_acceleration: float,
                 rope_limits: tuple[float, float] | None) -> tuple[float, float, float, float,
                                                                   float, float]:
    l0 = require_positive("initial_rope_length", initial_rope_length)
    l1 = require_positive("final_rope_length", final_rope_length)
    if l1 == l0:
        raise InvalidParameterError(
            "final_rope_length", f"must differ from initial_rope_length = {l0:g} m (a transfer "
            "without hoisting is the constant-rope transfer, solve_transfer)", final_rope_length)
    vh = require_positive("max_hoist_speed", max_hoist_speed)
    ah = require_positive("max_hoist_acceleration", max_hoist_acceleration)
    if rope_limits is None:
        lo, hi = min(l0, l1), max(l0, l1)
    else:
        if len(rope_limits) != 2:
            raise InvalidParameterError("rope_limits", "must be (shortest, longest) in m",
                                        rope_limits)
        lo = require_positive("rope_limits[0]", rope_limits[0])
        hi = require_positive("rope_limits[1]", rope_limits[1])
        if lo > hi:
            raise InfeasibleProblemError("rope_limits", "shortest must be <= longest",
                                         rope_limits)
    for label, length in (("initial_rope_length", l0), ("final_rope_length", l1)):
        if not lo <= length <= hi:
            raise InfeasibleProblemError(label, f"outside the rope limits [{lo:g}, {hi:g}] m",
                                         length)
    return l0, l1, vh, ah, lo, hi


def _hoist_time(change: float, speed: float, acceleration: float) -> float:
    """Minimum time (s) of a rest-to-rest rope change of ``change`` m (trapezoidal)."""
    change = abs(change)
    if change * acceleration >= speed**2:
        return change / speed + speed / acceleration
    return 2.0 * math.sqrt(change / acceleration)


def _hoist_profile(change: float, speed: float, acceleration: float) -> PiecewiseConstant:
    """The time-optimal (trapezoidal) hoist acceleration for a signed rope change (m)."""
    sign = math.copysign(1.0, change)
    peak = min(speed, math.sqrt(abs(change) * acceleration))
    ramp = peak / acceleration
    cruise = max(abs(change) - peak * ramp, 0.0) / peak
    return merge_arcs(PiecewiseConstant([ramp, cruise, ramp],
                                        [sign * acceleration, 0.0, -sign * acceleration]))


def hoisting_transfer_problem(
    *,
    distance: float,
    initial_rope_length: float,
    final_rope_length: float,
    max_speed: float,
    max_acceleration: float,
    max_hoist_speed: float,
    max_hoist_acceleration: float,
    rope_limits: tuple[float, float] | None = None,
    gravity: float = GRAVITY,
    intervals: int = 150,
    model: Model | None = None,
) -> Problem:
    """Minimum-time transfer while the rope goes from ``initial`` to ``final_rope_length``.

    On the hoisting model (25) (:func:`~crane_ocp.models.hoisting_pendulum`): trolley
    acceleration ``|u| <= max_acceleration`` (m/s^2) and speed ``|x'| <= max_speed`` (m/s),
    hoist (rope) acceleration ``|l''| <= max_hoist_acceleration`` (m/s^2) and speed
    ``|l'| <= max_hoist_speed`` (m/s), rope length within ``rope_limits`` (m; default the
    interval between the two lengths); rest and no sway at both ends.
    """
    d = require_positive("distance", distance)
    v = require_positive("max_speed", max_speed)
    a = require_positive("max_acceleration", max_acceleration)
    g = require_positive("gravity", gravity)
    l0, l1, vh, ah, lo, hi = _check_hoist(initial_rope_length, final_rope_length,
                                          max_hoist_speed, max_hoist_acceleration, rope_limits)
    require_integer("intervals", intervals, minimum=2)
    require_resolution(intervals, max(_unshaped_time(d, v, a), _hoist_time(l1 - l0, vh, ah)),
                        _period(lo, g))
    guess = max(_time_guess(d, max(l0, l1), v, a, g), _hoist_time(l1 - l0, vh, ah))
    stage = Stage(
        duration=FreeTime(guess, lower=0.0, upper=10.0 * guess),
        intervals=intervals,
        input_bounds={"acceleration": (-a, a), "hoist_acceleration": (-ah, ah)},
        state_bounds={"speed": (-v, v), "rope_speed": (-vh, vh), "rope_length": (lo, hi)},
        name="hoisting transfer",
    )
    rest = {"position": 0.0, "speed": 0.0, "rope_speed": 0.0, "sway_angle": 0.0,
            "sway_rate": 0.0}
    return Problem(model or _hoisting(), [stage],
                   initial_state={**rest, "rope_length": l0},
                   final_state={**rest, "position": d, "rope_length": l1},
                   parameters={"gravity": g})


def _hoisting_end(model: Model, profile: PiecewiseConstant, x0: np.ndarray,
                  gravity: float) -> tuple[np.ndarray, float]:
    """Final state and residual amplitude ``sqrt(phi^2 + (phi'/w)^2)``, ``w = sqrt(g/l)``."""
    p = model.parameter_values(gravity=gravity)
    final = simulate(model, profile, x0, p, points_per_arc=2).final_state
    omega = math.sqrt(gravity / final[model.state_index("rope_length")])
    sway = float(np.hypot(final[model.state_index("sway_angle")],
                          final[model.state_index("sway_rate")] / omega))
    return final, sway


@dataclass(frozen=True)
class HoistingTransferResult(_GridAndRefinement):
    """Time-optimal transfer with simultaneous hoisting, re-simulated on the exact model.

    Attributes
    ----------
    distance, initial_rope_length, final_rope_length : float
        m.
    max_speed, max_acceleration, max_hoist_speed, max_hoist_acceleration, gravity : float
        m/s, m/s^2, m/s, m/s^2, m/s^2.
    rope_limits : tuple of float
        Shortest and longest admissible rope (m).
    grid : Solution
        Multiple shooting (RK4) on N intervals.
    refinement : Refinement or None
    terminal_error : float
        Largest deviation of the prescribed final state after re-simulating the optimal inputs
        on model (25) by CVODES (1e-12) (m, m/s, rad, rad/s mixed).
    residual_sway : float
        ``sqrt(phi^2 + (phi'/w)^2)`` at the end on model (25), CVODES (rad).
    residual_sway_nonlinear : float
        The same on the nonlinear hoisting model (rad).
    baselines : mapping of str to dict
        ``"sequential"``: hoist first (trapezoidal, at the hoist limits) then the constant-rope
        optimum at the final length, or the reverse order, whichever is faster; and every
        constant-rope recipe designed for the mean rope length, run while the hoist follows
        its time-optimal trapezoid, with its sway measured on model (25).
    """

    distance: float
    initial_rope_length: float
    final_rope_length: float
    max_speed: float
    max_acceleration: float
    max_hoist_speed: float
    max_hoist_acceleration: float
    gravity: float
    rope_limits: tuple[float, float]
    grid: Solution = field(repr=False)
    refinement: Refinement | None = field(repr=False)
    terminal_error: float
    residual_sway: float
    residual_sway_nonlinear: float
    baselines: Mapping[str, Mapping[str, Any]] = field(default_factory=dict, repr=False)

    @property
    def final_time(self) -> float:
        return self.solution.final_time

    @property
    def profile(self) -> PiecewiseConstant:
        """Trolley and hoist accelerations (m/s^2, two rows) as merged constant arcs."""
        return _profile(self.solution, rows=2)

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Switches of the trolley acceleration (s): refined if available, else read off the
        grid (nodes where the input crosses zero between bound arcs)."""
        if self.refinement is not None and self.refinement.success:
            return self.refinement.structure.nonempty().input_switch_times("acceleration")
        profile = _profile(self.grid)
        levels = profile.values[0]
        edges = profile.boundaries
        return tuple(float(edges[k + 1]) for k in range(levels.size - 1)
                     if np.sign(levels[k]) != np.sign(levels[k + 1]))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``crane-ocp transfer --hoist-to ... --json``)."""
        table = {}
        for name, row in self.baselines.items():
            row = dict(row)
            if row.get("time_s") is not None and self.success:
                row["penalty_percent"] = 100.0 * (row["time_s"] / self.final_time - 1.0)
            table[name] = row
        return {
            "problem": "hoisting-transfer",
            "distance_m": self.distance,
            "initial_rope_length_m": self.initial_rope_length,
            "final_rope_length_m": self.final_rope_length,
            "rope_limits_m": list(self.rope_limits),
            "max_speed_m_s": self.max_speed,
            "max_acceleration_m_s2": self.max_acceleration,
            "max_hoist_speed_m_s": self.max_hoist_speed,
            "max_hoist_acceleration_m_s2": self.max_hoist_acceleration,
            "success": self.success,
            "status": self.status,
            "final_time_s": self.final_time,
            "switch_times_s": list(self.switch_times),
            "residual_sway_deg": math.degrees(self.residual_sway),
            "residual_sway_nonlinear_deg": math.degrees(self.residual_sway_nonlinear),
            "terminal_error": self.terminal_error,
            "grid": {"final_time_s": self.grid.final_time, "intervals": self.grid.inputs.shape[1],
                     "iterations": self.grid.iterations, "solve_time_s": self.grid.solve_time,
                     "build_time_s": self.grid.build_time, "status": self.grid.status.status},
            "refined": None if self.refinement is None else {
                "final_time_s": self.refinement.final_time,
                "status": self.refinement.solution.status.status,
                "certificate": _certificate_dict(self.refinement)},
            "baselines": table,
        }


class HoistingTransferSolver:
    """The hoisting transfer built once (RK4 multiple shooting on model (25)).

    Parameters
    ----------
    intervals : int
        Control intervals N.
    substeps : int
        RK4 steps per interval.
    options : SolverOptions, optional
    """

    def __init__(self, *, intervals: int = 150, substeps: int = 4,
                 options: SolverOptions | None = None) -> None:
        self.intervals = require_integer("intervals", intervals, minimum=2)
        template = hoisting_transfer_problem(
            distance=50.0, initial_rope_length=20.0, final_rope_length=7.0, max_speed=3.0,
            max_acceleration=1.0, max_hoist_speed=1.0, max_hoist_acceleration=0.5,
            intervals=self.intervals)
        self.transcribed = build(template, MultipleShooting(RK4(substeps)), options=options)

    def solve(
        self,
        *,
        distance: float,
        initial_rope_length: float,
        final_rope_length: float,
        max_speed: float,
        max_acceleration: float,
        max_hoist_speed: float,
        max_hoist_acceleration: float,
        rope_limits: tuple[float, float] | None = None,
        gravity: float = GRAVITY,
        refine_structure: bool = False,
        baselines: bool = True,
    ) -> HoistingTransferResult:
        """Solve, re-simulate on model (25) and its nonlinear form, and compare.

        ``refine_structure`` is off by default: the optimal hoist input switches many times,
        touching the rope limits (the hoist pumps the pendulum), so the refinement is slow
        (CVODES per arc) and its certificate is not reliable; the grid solution is
        re-simulated exactly instead.
        """
        problem = hoisting_transfer_problem(
            distance=distance, initial_rope_length=initial_rope_length,
            final_rope_length=final_rope_length, max_speed=max_speed,
            max_acceleration=max_acceleration, max_hoist_speed=max_hoist_speed,
            max_hoist_acceleration=max_hoist_acceleration, rope_limits=rope_limits,
            gravity=gravity, intervals=self.intervals, model=self.transcribed.model)
        l0, l1, vh, ah, lo, hi = _check_hoist(initial_rope_length, final_rope_length,
                                              max_hoist_speed, max_hoist_acceleration,
                                              rope_limits)
        d, v, a, g = float(distance), float(max_speed), float(max_acceleration), float(gravity)
        grid = self.transcribed.solve(problem=problem, parameters={"gravity": g})
        refinement = (refine(grid, method=MultipleShooting(CVODES()))
                      if refine_structure and grid.success else None)
        best = refinement.solution if refinement is not None and refinement.success else grid
        profile = _profile(best, rows=2)
        x0 = np.array(best.states[:, 0])
        model = self.transcribed.model
        final, sway = _hoisting_end(model, profile, x0, g)
        target = problem.final_state
        terminal = max(abs(final[model.state_index(n)] - value) for n, value in target.items())
        _, sway_nl = _hoisting_end(_hoisting(True), profile, x0, g)
        table = (_hoisting_baselines(d, l0, l1, v, a, vh, ah, g) if baselines else {})
        return HoistingTransferResult(d, l0, l1, v, a, vh, ah, g, (lo, hi), grid, refinement,
                                      float(terminal), sway, sway_nl, table)


def _hoisting_baselines(distance: float, l0: float, l1: float, speed: float,
                        acceleration: float, hoist_speed: float, hoist_acceleration: float,
                        gravity: float) -> dict[str, dict[str, Any]]:
    hoist = _hoist_profile(l1 - l0, hoist_speed, hoist_acceleration)
    hoist_time = hoist.total_duration
    solver = TransferSolver(intervals=150)
    orders = {}
    for first, length in (("hoist", l1), ("travel", l0)):
        travel = solver.solve(distance=distance, rope_length=length, max_speed=speed,
                              max_acceleration=acceleration, gravity=gravity, baselines=False,
                              nonlinear=False)
        orders[first] = (hoist_time + travel.final_time, travel.residual_sway, travel.success)
    first = min(orders, key=lambda k: orders[k][0])
    total, sway, ok = orders[first]
    table: dict[str, dict[str, Any]] = {
        "sequential": {"available": ok, "time_s": total, "residual_sway_deg": math.degrees(sway),
                       "notes": [f"{first} first; hoist {hoist_time:.6g} s at the hoist limits, "
                                 "travel by the constant-rope optimum"]}}
    design = 0.5 * (l0 + l1)
    model = _hoisting()
    x0 = np.array([0.0, 0.0, l0, 0.0, 0.0, 0.0])
    for name, item in transfer_baselines(distance=distance, rope_length=design,
                                         max_speed=speed, max_acceleration=acceleration,
                                         gravity=gravity, nonlinear=False).items():
        if isinstance(item, ValidityError):
            table[name] = {"available": False, "reason": str(item), "time_s": None,
                           "residual_sway_deg": None}
            continue
        trolley = item.profile
        end = max(trolley.total_duration, hoist_time)
        both = _two_inputs(trolley, hoist, end)
        _, sway = _hoisting_end(model, both, x0, gravity)
        table[name] = {"available": True, "time_s": end, "residual_sway_deg": math.degrees(sway),
                       "notes": [f"designed for the mean rope length {design:g} m, hoist "
                                 "trapezoidal from the start"]}
    return table


def _two_inputs(first: PiecewiseConstant, second: PiecewiseConstant,
                duration: float) -> PiecewiseConstant:
    """Two single-input profiles side by side (each zero after its end) up to ``duration``."""
    edges = np.unique(np.concatenate([first.boundaries, second.boundaries, [duration]]))
    edges = edges[edges <= duration]
    mids = 0.5 * (edges[:-1] + edges[1:])

    def values(profile: PiecewiseConstant) -> np.ndarray:
        out = profile(mids)[0]
        return np.where(mids < profile.total_duration, out, 0.0)

    return PiecewiseConstant(np.diff(edges), np.vstack([values(first), values(second)]))


def solve_hoisting_transfer(
    *,
    distance: float,
    initial_rope_length: float,
    final_rope_length: float,
    max_speed: float,
    max_acceleration: float,
    max_hoist_speed: float,
    max_hoist_acceleration: float,
    rope_limits: tuple[float, float] | None = None,
    gravity: float = GRAVITY,
    intervals: int = 150,
    refine_structure: bool = False,
    baselines: bool = True,
    options: SolverOptions | None = None,
) -> HoistingTransferResult:
    """Build and solve the hoisting transfer once; see :class:`HoistingTransferSolver`."""
    hoisting_transfer_problem(
        distance=distance, initial_rope_length=initial_rope_length,
        final_rope_length=final_rope_length, max_speed=max_speed,
        max_acceleration=max_acceleration, max_hoist_speed=max_hoist_speed,
        max_hoist_acceleration=max_hoist_acceleration, rope_limits=rope_limits,
        gravity=gravity, intervals=intervals)  # validates before building anything
    return HoistingTransferSolver(intervals=intervals, options=options).solve(
        distance=distance, initial_rope_length=initial_rope_length,
        final_rope_length=final_rope_length, max_speed=max_speed,
        max_acceleration=max_acceleration, max_hoist_speed=max_hoist_speed,
        max_hoist_acceleration=max_hoist_acceleration, rope_limits=rope_limits,
        gravity=gravity, refine_structure=refine_structure, baselines=baselines)


# ----------------------------------------------------------- Hong's hoisting acceleration
@dataclass(frozen=True)
class HoistingAccelerationResult(_GridAndRefinement):
    """Accelerating to ``max_speed`` while the rope shortens (or lengthens) at constant speed.

    Attributes
    ----------
    initial_rope_length, final_rope_length : float
        Rope lengths at the start and the end of the hoist (m).
    hoist_speed : float
        |l'| (m/s), constant from the start.
    max_speed, max_acceleration, gravity : float
        m/s, m/s^2, m/s^2.
    mode : str
        ``"bang-bang"`` (``|u| <= a_max``) or ``"bang-off-bang"`` (``0 <= u <= a_max``).
    grid : Solution
    refinement : Refinement or None
    residual_sway : float
        The optimum re-simulated on model (25) by CVODES: ``sqrt(phi^2 + (phi'/w)^2)`` (rad).
    residual_sway_nonlinear : float
        The same on the nonlinear hoisting model (rad).
    double_stage : DoubleStage or None
        Hong's pattern (``reading="table1"``); ``None`` with :attr:`double_stage_reason` when
        its closed form is not valid.
    double_stage_reason : str or None
    """

    initial_rope_length: float
    final_rope_length: float
    hoist_speed: float
    max_speed: float
    max_acceleration: float
    gravity: float
    mode: str
    grid: Solution = field(repr=False)
    refinement: Refinement | None = field(repr=False)
    residual_sway: float
    residual_sway_nonlinear: float
    double_stage: DoubleStage | None = field(repr=False)
    double_stage_reason: str | None = None

    @property
    def final_time(self) -> float:
        """Time-optimal acceleration time on model (25) (s)."""
        return self.solution.final_time

    @property
    def switch_times(self) -> tuple[float, ...]:
        if self.refinement is None or not self.refinement.success:
            return ()
        return self.refinement.structure.nonempty().input_switch_times("acceleration")

    @property
    def profile(self) -> PiecewiseConstant:
        """The optimal trolley acceleration (m/s^2) as merged constant arcs."""
        return _profile(self.solution)

    def as_dict(self) -> dict[str, Any]:
        pattern: dict[str, Any] = {"available": False, "reason": self.double_stage_reason}
        if self.double_stage is not None:
            ds = self.double_stage
            exact = ds.residual_sway("linear")
            nonlinear = ds.residual_sway("nonlinear")
            approx = ds.residual_sway("approximate")
            pattern = {
                "available": True,
                "acceleration_time_s": ds.acceleration_time,
                "alpha_m_s2": ds.alpha,
                "beta_m_s2": ds.beta,
                "residual_sway_model25_deg": exact.residual_amplitude_deg,
                "residual_sway_nonlinear_deg": nonlinear.residual_amplitude_deg,
                "residual_sway_damped_model30_deg": approx.residual_amplitude_deg,
                "time_penalty_percent": 100.0 * (ds.acceleration_time / self.final_time - 1.0),
            }
        return {
            "problem": "hoisting-acceleration",
            "mode": self.mode,
            "initial_rope_length_m": self.initial_rope_length,
            "final_rope_length_m": self.final_rope_length,
            "hoist_speed_m_s": self.hoist_speed,
            "max_speed_m_s": self.max_speed,
            "max_acceleration_m_s2": self.max_acceleration,
            "success": self.success,
            "optimal_acceleration_time_s": self.final_time,
            "switch_times_s": list(self.switch_times),
            "residual_sway_deg": math.degrees(self.residual_sway),
            "residual_sway_nonlinear_deg": math.degrees(self.residual_sway_nonlinear),
            "certificate": _certificate_dict(self.refinement),
            "double_stage": pattern,
        }


def hoisting_acceleration(
    *,
    initial_rope_length: float = 20.0,
    final_rope_length: float = 7.0,
    hoist_speed: float = 1.0,
    max_speed: float = 3.0,
    max_acceleration: float = 1.0,
    mode: str = "bang-bang",
    gravity: float = GRAVITY,
    intervals: int = 100,
    refine_structure: bool = True,
) -> HoistingAccelerationResult:
    """Time-optimal acceleration on the time-varying model (25) beside Hong's double stage.

    The rope length follows ``l(t) = l0 + b t`` with ``b = -hoist_speed`` when shortening (the
    rope speed is a state fixed at ``b`` from the start and the hoist acceleration held at 0),
    the trolley goes from rest to ``max_speed`` with zero sway angle and rate, ``|u| <= a_max``
    (``"bang-bang"``) or ``0 <= u <= a_max`` (``"bang-off-bang"``), ``0 <= speed <= vmax``, and
    the acceleration must end before the hoist does. The refinement integrates model (25) by
    CVODES. Defaults: Hong et al.'s Table 1 case (20 m -> 7 m at 1 m/s, 3 m/s, 1 m/s^2).
    """
    l0 = require_positive("initial_rope_length", initial_rope_length)
    l1 = require_positive("final_rope_length", final_rope_length)
    if l0 == l1:
        raise InvalidParameterError("final_rope_length", "must differ from initial_rope_length",
                                    l1)
    vh = require_positive("hoist_speed", hoist_speed)
    v = require_positive("max_speed", max_speed)
    a = require_positive("max_acceleration", max_acceleration)
    g = require_positive("gravity", gravity)
    require_choice("mode", mode, ("bang-bang", "bang-off-bang"))
    require_integer("intervals", intervals, minimum=2)
    rate = math.copysign(vh, l1 - l0)
    duration = abs(l1 - l0) / vh
    if v / a >= duration:
        raise InfeasibleProblemError(
            "max_speed", f"reaching it takes at least max_speed / max_acceleration = {v / a:g} s,"
            f" not less than the hoisting time {duration:g} s", v)
    omega = math.sqrt(g / max(l0, l1))
    guess = min(v / a + math.pi / omega, 0.95 * duration)
    lower = -a if mode == "bang-bang" else 0.0
    stage = Stage(duration=FreeTime(guess, lower=0.0, upper=duration), intervals=intervals,
                  input_bounds={"acceleration": (lower, a)},
                  fixed_inputs={"hoist_acceleration": 0.0},
                  state_bounds={"speed": (0.0, v)}, name="accelerate while hoisting")
    model = _hoisting()
    problem = Problem(
        model, [stage],
        initial_state={"position": 0.0, "speed": 0.0, "rope_length": l0, "rope_speed": rate,
                       "sway_angle": 0.0, "sway_rate": 0.0},
        final_state={"speed": v, "sway_angle": 0.0, "sway_rate": 0.0},
        parameters={"gravity": g})
    grid = build(problem, MultipleShooting(RK4(4))).solve()
    refinement = (refine(grid, method=MultipleShooting(CVODES(abstol=1e-13, reltol=1e-13)))
                  if refine_structure and grid.success else None)
    best = refinement.solution if refinement is not None and refinement.success else grid
    profile = _profile(best, rows=2)
    x0 = np.array(best.states[:, 0])
    _, sway = _hoisting_end(model, profile, x0, g)
    _, sway_nl = _hoisting_end(_hoisting(True), profile, x0, g)
    try:
        pattern: DoubleStage | None = DoubleStage(
            initial_rope_length=l0, final_rope_length=l1, hoist_speed=vh, max_speed=v,
            max_acceleration=a, gravity=g)
        reason = None
    except ValidityError as error:
        pattern, reason = None, str(error)
    return HoistingAccelerationResult(l0, l1, vh, v, a, g, mode, grid, refinement, sway,
                                      sway_nl, pattern, reason)

