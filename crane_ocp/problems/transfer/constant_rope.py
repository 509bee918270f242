"""Time-optimal rest-to-rest transfers with a constant rope, and robust to the rope length.

The trolley starts at rest at 0 with the load hanging still and must stop at ``distance``
(m) with the load still again, with ``|u| <= max_acceleration`` (m/s^2) and
``|speed| <= max_speed`` (m/s). Unlike Hong et al.'s recipe the load may swing on the way:
the optimum is a bang-bang acceleration to the speed limit, cruise arcs *on* the limit
(state-constrained arcs), short "dips" below it that steer the swing's phase, and the mirrored
deceleration, every arc resolved by the refinement of :mod:`crane_ocp.structure`.
:class:`TransferResult` carries the baselines of :mod:`crane_ocp.baselines`, the residual sway
on the nonlinear pendulum and, optionally, the robust variant (on
:func:`~crane_ocp.models.sensitivity.robust_pendulum`: also zero ``d(sway)/d(rope length)``
at the end).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.baselines import (
    Baseline,
    SensitivityCurve,
    baseline_table,
    sensitivity_curve,
    transfer_baselines,
)
from crane_ocp.checks import (
    MoveCheck,
    check_linear_move,
    check_nonlinear_move,
    pendulum_scales,
    require_magnitude,
)
from crane_ocp.errors import (
    InvalidParameterError,
    ValidityError,
    require_choice,
    require_in_range,
    require_integer,
    require_positive,
)
from crane_ocp.global_check import LinearMove
from crane_ocp.integrators import RK4
from crane_ocp.models import GRAVITY, Model
from crane_ocp.models.sensitivity import ROBUST_STATES, robust_pendulum, sensitivity_model
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems import models, pipeline
from crane_ocp.problems.acceleration import MODELS, nonlinear_entries, pendulum_model
from crane_ocp.problems.moves import GridSizing, input_profile, pendulum_period, unshaped_time
from crane_ocp.problems.pipeline import Family, GridSolver, Run
from crane_ocp.results import RefinedResult, refined_dict, solve_dict, spec_entries
from crane_ocp.simulate import (
    PiecewiseConstant,
    Trajectory,
    linear_sway_response,
    propagate_linear_pendulum,
    residual_sway,
    simulate,
)
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement, Structure
from crane_ocp.transcription import Exact, Method, MultipleShooting, SolverOptions

__all__ = [
    "ROBUST_STATES",
    "sensitivity_model",
    "robust_pendulum",
    "TransferSpec",
    "transfer_problem",
    "TransferResult",
    "TransferSolver",
    "solve_transfer",
    "TransferFamily",
    "structure_sequence",
    "MAX_RETRY_INTERVALS",
    "RETRY_SECONDS",
]

_REST = {"position": 0.0, "speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}


@dataclass(frozen=True)
class TransferSpec(GridSizing):
    """A constant-rope rest-to-rest transfer, validated once (SI units).

    Attributes
    ----------
    distance, rope_length, max_speed, max_acceleration, gravity : float
        D (m, from position 0 to D), l (m), vmax (m/s, ``|speed| <= vmax``), a_max (m/s^2,
        ``|u| <= a_max``) and g (m/s^2), each > 0.

    Raises
    ------
    InvalidParameterError
        A value that is not a finite number > 0 (the message names it).
    """

    distance: float
    rope_length: float
    max_speed: float
    max_acceleration: float
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("distance", "rope_length", "max_speed", "max_acceleration", "gravity"):
            object.__setattr__(self, name, require_magnitude(name, getattr(self, name)))

    @property
    def period(self) -> float:
        """Pendulum period ``2 pi sqrt(l / g)`` (s)."""
        return pendulum_period(self.rope_length, self.gravity)

    @property
    def shortest_time(self) -> float:
        """The unshaped move's time (s): a lower bound of every transfer's duration."""
        return unshaped_time(self.distance, self.max_speed, self.max_acceleration)

    def time_guess(self) -> float:
        """A feasible-looking duration (s): the unshaped move plus half a period."""
        return self.shortest_time + 0.5 * self.period

    def resolution_span(self) -> tuple[float, float]:
        """The unshaped move's time and the period (s)."""
        return self.shortest_time, self.period


def transfer_problem(*, intervals: int = 150, robust: bool = False, model: Model | None = None,
                     upper_time: float | None = None, **move: float) -> Problem:
    """The minimum-time rest-to-rest transfer as a :class:`~crane_ocp.problem.Problem`.

    The speed bound holds at every node (speed is piecewise linear, so everywhere).

    Parameters
    ----------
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
    **move : float
        The keywords of :class:`TransferSpec` (m, m, m/s, m/s^2, m/s^2; the rope length is a
        model parameter, so one built problem serves many lengths).
    """
    spec = TransferSpec(**move)
    spec.require_resolution(intervals)
    return _transfer_problem(spec, intervals, robust, model, upper_time)


def _transfer_problem(spec: TransferSpec, intervals: int, robust: bool, model: Model | None,
                      upper_time: float | None) -> Problem:
    model = model or (robust_pendulum() if robust else models.pendulum())
    guess = spec.time_guess()
    upper = 10.0 * guess if upper_time is None else require_positive("upper_time", upper_time)
    a, v = spec.max_acceleration, spec.max_speed
    stage = Stage(
        duration=FreeTime(min(guess, upper), lower=0.0, upper=upper),
        intervals=intervals,
        input_bounds={"acceleration": (-a, a)},
        state_bounds={"speed": (-v, v)},
        name="transfer",
    )
    initial = dict(_REST)
    final = dict(_REST, position=spec.distance)
    if robust:
        zero = {f"{s}_sensitivity": 0.0 for s in _REST}
        initial.update(zero)
        final.update({name: 0.0 for name in ROBUST_STATES})
    scales = pendulum_scales((*model.state_names, *model.input_names),
                             rope_length=spec.rope_length, gravity=spec.gravity, max_speed=v,
                             max_acceleration=a, distance=spec.distance)
    return Problem(model, [stage], initial_state=initial, final_state=final,
                   parameters={"rope_length": spec.rope_length, "gravity": spec.gravity},
                   scales=scales)


def structure_sequence(structure: Structure) -> str:
    """Arc labels with ``*`` after a state-constrained arc (e.g. ``"+ 0* - + 0* - + 0* -"``:
    ``0*`` is a cruise on the speed limit); :meth:`Structure.marked_sequence
    <crane_ocp.structure.Structure.marked_sequence>`.

    Parameters
    ----------
    structure : Structure
        Arcs of a transfer solution.
    """
    return structure.marked_sequence("*")


@dataclass(frozen=True)
class TransferResult(RefinedResult):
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
    global_check : mapping or None
        The independent global check (:func:`crane_ocp.global_check.global_check`, LP
        bisection and switching-time Newton, no IPOPT), when it ran; a failed one makes the
        result not certified.
    model : {"linear", "nonlinear"}
        The pendulum model the transfer was solved (and is re-simulated) on.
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
    global_check: Mapping[str, Any] | None = field(default=None, repr=False)
    model: str = "linear"

    def independent_check(self) -> MoveCheck:
        """The reported move re-simulated independently (exact linear pendulum, numpy) from
        :attr:`initial_state`: rest at ``distance`` without sway, ``|u| <= a_max``,
        ``|speed| <= vmax``; positions scaled by the move length, speeds by vmax, angles by
        ``a_max / g``."""
        cached = self.__dict__.get("_move_check")
        if cached is None:
            solution = self.solution
            check = check_nonlinear_move if self.model == "nonlinear" else check_linear_move
            cached = check(
                solution.interval_durations, solution.inputs[0], rope_length=self.rope_length,
                gravity=self.gravity, max_acceleration=self.max_acceleration,
                input_bounds=(-self.max_acceleration, self.max_acceleration),
                target=(self.distance, 0.0, 0.0, 0.0), max_speed=self.max_speed,
                initial_state=self.pendulum_start)
            object.__setattr__(self, "_move_check", cached)
        return cached

    def _nonlinear_residual(self) -> float | None:
        return self.residual_sway_nonlinear

    @property
    def pendulum_start(self) -> tuple[float, float, float, float]:
        """:attr:`initial_state` as ``[position, speed, sway_angle, sway_rate]`` (m, m/s,
        rad, rad/s)."""
        start = self.initial_state
        return tuple(start[name] for name in LinearMove.STATES)  # type: ignore[return-value]

    @property
    def profile(self) -> PiecewiseConstant:
        """The optimal trolley acceleration (m/s^2) as merged constant arcs."""
        return input_profile(self.solution)

    def baseline(self, name: str) -> Baseline:
        """The baseline called ``name``; raises its ValidityError if it is unavailable.

        Parameters
        ----------
        name : str
            Name of a recipe of :data:`~crane_ocp.baselines.BASELINES`.
        """
        item = self.baselines[require_choice("name", name, tuple(self.baselines))]
        if isinstance(item, ValidityError):
            raise item
        return item

    def sensitivity(self, relative_errors: Any = None) -> dict[str, SensitivityCurve]:
        """Residual sway of the optimum, the robust variant and every available baseline
        against the true rope length (designs at :attr:`rope_length`).

        Parameters
        ----------
        relative_errors : array_like, optional
            Relative rope-length errors ``l_true / l_design - 1`` (each > -1); default 61 points on
            ``[-0.3, 0.3]`` (:func:`~crane_ocp.baselines.sensitivity_curve`).
        """
        return {name: sensitivity_curve(name, profile, design_rope_length=self.rope_length,
                                        relative_errors=relative_errors, gravity=self.gravity)
                for name, profile in self._profiles().items()}

    def _profiles(self, baselines: tuple[str, ...] | None = None
                  ) -> dict[str, PiecewiseConstant]:
        """The optimum's, the robust variant's and the available baselines' accelerations."""
        profiles: dict[str, PiecewiseConstant] = {"optimum": self.profile}
        if self.robust_variant is not None:
            profiles["robust"] = self.robust_variant.profile
        for name, item in self.baselines.items():
            if isinstance(item, Baseline) and (baselines is None or name in baselines):
                profiles[name] = item.profile
        return profiles

    def responses(self, baselines: tuple[str, ...] | None = None,
                  points: int = 1500) -> dict[str, tuple[PiecewiseConstant, np.ndarray,
                                                         np.ndarray]]:
        """Exact linear-pendulum responses of the optimum, the robust variant and the
        baselines, for plotting.

        Parameters
        ----------
        baselines : tuple of str, optional
            Baselines to include (default: every available one).
        points : int
            Time points per response, evenly spaced over its move.

        Returns
        -------
        dict of str to (PiecewiseConstant, numpy.ndarray, numpy.ndarray)
            By name: the acceleration profile (m/s^2), the times (s) and the states
            ``(position, speed, sway_angle, sway_rate)`` at those times, shape (4, points).
        """
        require_integer("points", points, minimum=2)
        out = {}
        for name, profile in self._profiles(baselines).items():
            t = np.linspace(0.0, profile.total_duration, points)
            out[name] = (profile, t, linear_sway_response(profile, t, self.rope_length,
                                                          self.gravity))
        return out

    def nonlinear_response(self, points_per_arc: int = 40) -> Trajectory:
        """The optimal acceleration on the nonlinear pendulum from rest (CVODES).

        Parameters
        ----------
        points_per_arc : int
            Output points per constant arc.
        """
        model = models.nonlinear()
        return simulate(model, self.profile, np.zeros(4),
                        model.parameter_values(rope_length=self.rope_length,
                                               gravity=self.gravity),
                        points_per_arc=points_per_arc)

    def _core(self) -> dict[str, Any]:
        return {
            "final_time_s": self.final_time,
            "switch_times_s": list(self.switch_times),
            "sequence": self.sequence,
            "residual_sway_deg": math.degrees(self.residual_sway),
            "residual_sway_nonlinear_deg": math.degrees(self.residual_sway_nonlinear),
            "grid": solve_dict(self.grid),
            "refined": refined_dict(self.refinement),
        }

    def _payload(self) -> dict[str, Any]:
        """The ``crane-ocp transfer --json`` output beside success, status, certified."""
        out: dict[str, Any] = {
            "problem": "transfer",
            **spec_entries(self.spec),
            "robust_design": self.robust,
            **self._core(),
            "baselines": baseline_table(self.baselines, self.final_time if self.success
                                        else None),
            "robust": None,
            "model": self.model,
        }
        if self.model == "nonlinear":
            out.update(nonlinear_entries(self.independent_check()))
        variant = self.robust_variant
        if variant is not None:
            error = self.rope_length_error or 0.0
            curves = self.sensitivity(np.linspace(-error, error, 41)) if error > 0 else {}
            out["robust"] = {
                **variant._status_dict(),
                **variant._core(),
                "penalty_percent": 100.0 * (variant.final_time / self.final_time - 1.0),
                "rope_length_error": error,
                "worst_residual_sway_deg": {name: math.degrees(curve.worst(error))
                                            for name, curve in curves.items()},
            }
        return out

    @property
    def spec(self) -> TransferSpec:
        """The move as a :class:`TransferSpec`."""
        return TransferSpec(*(getattr(self, f.name) for f in dataclasses.fields(TransferSpec)))


class TransferFamily(Family[TransferSpec, TransferResult]):
    """The constant-rope transfer as a :class:`~crane_ocp.problems.pipeline.Family`: built on
    a short-rope, long-horizon template, checked by the LP global check on the linear
    pendulum, assembled with its residual sways and baselines.

    Parameters
    ----------
    robust : bool
        The robust variant (zero d(sway)/d(rope length) at the end).
    model : {"linear", "nonlinear"}
        The pendulum (:data:`~crane_ocp.problems.acceleration.MODELS`).
    baselines : bool
        Measure the recipes of :mod:`crane_ocp.baselines` beside the optimum.
    nonlinear : bool
        Measure residual sway on the nonlinear pendulum too (CVODES).
    """

    def __init__(self, robust: bool = False, model: str = "linear", baselines: bool = True,
                 nonlinear: bool = True) -> None:
        self.robust = bool(robust)
        self.model_name = require_choice("model", model, MODELS)
        if self.robust and self.model_name != "linear":
            raise InvalidParameterError("model", "must be 'linear' for the robust variant "
                                        "(its sensitivity model is linear)", model)
        self.base = None if self.model_name == "linear" else pendulum_model(self.model_name)
        self.model = self.base or (robust_pendulum() if self.robust else models.pendulum())
        self.baselines, self.nonlinear = bool(baselines), bool(nonlinear)

    def measuring(self, *, baselines: bool, nonlinear: bool) -> TransferFamily:
        """This family, assembling with or without baselines and the nonlinear sway.

        Parameters
        ----------
        baselines, nonlinear : bool
            See :class:`TransferFamily`.
        """
        return TransferFamily(self.robust, self.model_name, baselines, nonlinear)

    def formulate(self, spec: TransferSpec, intervals: int) -> Problem:
        spec.require_resolution(intervals)
        return _transfer_problem(spec, intervals, self.robust, self.model, None)

    def template(self, intervals: int) -> Problem:
        # A short rope (large ||A||) and a long horizon fix the exact propagator's scaling,
        # so that every later move stays inside its accuracy range (not a move to solve: the
        # resolution rule does not apply).
        return _transfer_problem(TransferSpec(50.0, 0.5, 3.0, 1.0), intervals, self.robust,
                                 self.base, 2000.0)

    def grid_method(self) -> Method:
        return MultipleShooting(Exact() if self.base is None else RK4(4))

    def independent_move(self, spec: TransferSpec) -> LinearMove | None:
        if self.model_name != "linear" or self.robust:
            return None
        return LinearMove.transfer(spec.distance, spec.rope_length, spec.max_speed,
                                   spec.max_acceleration, spec.gravity)

    def assemble(self, run: Run[TransferSpec]) -> TransferResult:
        spec = run.spec
        l, g = spec.rope_length, spec.gravity
        profile = input_profile(run.solution)
        start = [run.initial_state.get(name, 0.0) for name in LinearMove.STATES]
        linear = propagate_linear_pendulum(profile, l, g, start).residual_amplitude
        swing = (residual_sway(profile, l, g, model="nonlinear",
                               initial_state=start).residual_amplitude
                 if self.nonlinear or self.model_name == "nonlinear" else math.nan)
        move = {f.name: getattr(spec, f.name) for f in dataclasses.fields(TransferSpec)}
        # the baselines are rest-to-rest recipes: measured only for a move from rest
        at_rest = not any(start[1:])
        table = (transfer_baselines(**move, nonlinear=self.nonlinear)
                 if self.baselines and at_rest else {})
        return TransferResult(**move, robust=self.robust, grid=run.grid,
                              refinement=run.refinement, residual_sway=linear,
                              residual_sway_nonlinear=swing, baselines=table,
                              global_check=run.global_check, model=self.model_name)


class TransferSolver:
    """The constant-rope transfer built once (a :class:`~crane_ocp.problems.pipeline.GridSolver`
    of :class:`TransferFamily`), solved for many moves and rope lengths.

    Parameters
    ----------
    intervals : int
        Control intervals N of the grid problem, enough to resolve the pendulum over each
        move (:meth:`TransferSpec.require_resolution`; N = 150 suits D = 50 m down to
        l = 1 m).
    robust, model
        See :class:`TransferFamily` (the nonlinear pendulum is solved by RK4 multiple
        shooting on the grid and refined with CVODES).
    method : Method, optional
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
                 method: Method | None = None,
                 options: SolverOptions | None = None, model: str = "linear") -> None:
        self.intervals = require_integer("intervals", intervals, minimum=2)
        self.family = TransferFamily(robust, model)
        self.robust, self.model_name = self.family.robust, self.family.model_name
        self.grid = GridSolver(self.family, self.intervals, method=method, options=options)
        self.transcribed = self.grid.transcribed

    @property
    def model(self) -> Model:
        return self.transcribed.model

    def solve_grid(self, *, warm_start: bool = False, **move: float) -> Solution:
        """Only the grid solve, on the built NLP (new bounds and parameters, no rebuild).

        Parameters
        ----------
        warm_start : bool
            Start IPOPT from the last successful grid solution of this solver.
        **move : float
            The keywords of :class:`TransferSpec` (m, m, m/s, m/s^2, m/s^2).
        """
        return self.grid.solve(TransferSpec(**move), warm_start=warm_start)

    def solve(self, *, refine_structure: bool = True, warm_start: bool = False,
              baselines: bool = True, nonlinear: bool = True, **move: float) -> TransferResult:
        """Grid solve, refinement, residual sway on both pendulum models, baselines.

        Parameters
        ----------
        refine_structure, warm_start, baselines, nonlinear : bool
            See :meth:`solve_spec`.
        **move : float
            The keywords of :class:`TransferSpec` (see :func:`transfer_problem`).
        """
        return self.solve_spec(TransferSpec(**move), refine_structure=refine_structure,
                               warm_start=warm_start, baselines=baselines, nonlinear=nonlinear)

    def solve_spec(self, spec: TransferSpec, *, refine_structure: bool = True,
                   warm_start: bool = False, baselines: bool = True,
                   nonlinear: bool = True, global_check: bool = False,
                   initial_state: Mapping[str, float] | None = None,
                   sway_limit: float | None = None) -> TransferResult:
        """:meth:`solve` for a validated :class:`TransferSpec`.

        Parameters
        ----------
        spec : TransferSpec
            The validated move.
        baselines, nonlinear : bool
            See :class:`TransferFamily`.
        refine_structure, warm_start, global_check, initial_state, sway_limit
            See :func:`~crane_ocp.problems.pipeline.solve` and :func:`solve_transfer`.
        """
        return self.grid.run(spec, family=self.family.measuring(baselines=baselines,
                                                                nonlinear=nonlinear),
                             refine_structure=refine_structure, global_check=global_check,
                             warm_start=warm_start, initial_state=initial_state,
                             sway_limit=sway_limit)


def solve_transfer(*, intervals: int = 150, refine_structure: bool = True,
                   robust: float | None = None, baselines: bool = True, nonlinear: bool = True,
                   method: Method | None = None, options: SolverOptions | None = None,
                   global_check: bool = False, model: str = "linear",
                   initial_state: Mapping[str, float] | None = None,
                   sway_limit: float | None = None, **move: float) -> TransferResult:
    """Build and solve the transfer once (:func:`pipeline.solve
    <crane_ocp.problems.pipeline.solve>` of :class:`TransferFamily`), with baselines and
    optionally the robust variant.

    Parameters
    ----------
    intervals : int
        Control intervals N.
    refine_structure : bool
        Refine the switching structure.
    robust : float, optional
        Also solve the robust variant (zero d(sway)/d(l) at the end) and report every
        profile's worst residual sway for true rope lengths within ``+-robust`` (relative,
        in ``[0, 0.9]``) of ``rope_length``; the global check is the plain optimum's.
    baselines, nonlinear : bool
        See :class:`TransferFamily`.
    method : Method, optional
        Transcription of the grid solves (default: multiple shooting with exact
        propagation); the refinement always propagates exactly.
    options : SolverOptions, optional
        IPOPT options of the grid solves.
    global_check : bool
        Compare with the independent solver and retry on doubled grids (up to
        :data:`MAX_RETRY_INTERVALS`; see :func:`~crane_ocp.problems.pipeline.solve`). Linear
        model only: on the nonlinear one the result's ``global_check`` entry says it is not
        applicable.
    model : {"linear", "nonlinear"}
        See :class:`TransferFamily`; not with ``robust``.
    initial_state : mapping of str to float, optional
        The measured start: ``position`` (m), ``speed`` (m/s, negative away from the
        target), ``sway_angle`` (rad) and ``sway_rate`` (rad/s); missing ones are 0
        (default: rest at 0). The target stays at ``distance`` from the origin.
    sway_limit : float, optional
        Largest ``|sway_angle|`` (rad) during the move (see
        :func:`~crane_ocp.problems.pipeline.solve`; no LP global check then).
    **move : float
        The keywords of :class:`TransferSpec` (see :func:`transfer_problem`).
    """
    # the move's own rules (numbers, grid resolution), before anything is built
    spec = TransferSpec(**move)
    spec.require_resolution(intervals)
    error = None if robust is None else require_in_range("robust", robust, 0.0, 0.9)
    require_choice("model", model, MODELS)
    if error is not None and model != "linear":
        raise InvalidParameterError("model", "must be 'linear' with robust (the sensitivity "
                                    "model is linear)", model)
    def solved(robust: bool, baselines: bool, global_check: bool) -> TransferResult:
        solver = TransferSolver(intervals=intervals, robust=robust, method=method,
                                options=options, model=model)
        return solver.solve_spec(spec, baselines=baselines, global_check=global_check,
                                 refine_structure=refine_structure, nonlinear=nonlinear,
                                 initial_state=initial_state, sway_limit=sway_limit)

    result = solved(False, baselines, global_check)
    if error is None:
        return result
    variant = solved(True, False, False)
    # the robust variant beside the checked result (its global check kept)
    return dataclasses.replace(result, robust_variant=variant, rope_length_error=error)


#: Finest grid the global-check retries of :func:`solve_transfer` go to.
MAX_RETRY_INTERVALS = TransferFamily.max_retry_intervals
#: CPU time (s) after which no further retry starts (see the pipeline).
RETRY_SECONDS = pipeline.RETRY_SECONDS
