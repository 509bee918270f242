"""Hong et al.'s acceleration problem: from rest to full speed with zero sway, in minimum time.

The trolley must reach ``max_speed`` (m/s) with zero sway angle and rate (eq. (9)), with
``|u| <= max_acceleration`` (bang-bang) or ``0 <= u <= max_acceleration`` (bang-off-bang) and
``0 <= speed <= max_speed`` (assumption (ii)). Where assumption (iii) holds, the optimum has
two switches, whose angles ``xi`` and ``eta`` the closed forms (20)-(21) and (22)-(24) give;
they hold from rest without a sway limit only (a measured start and a sway limit are posed by
:class:`~crane_ocp.problems.pipeline.Pose`; the position is free here).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_ocp.adjoint import propagate_piecewise
from crane_ocp.checks import (
    MoveCheck,
    check_linear_move,
    check_nonlinear_move,
    pendulum_scales,
    require_magnitude,
)
from crane_ocp.errors import InvalidParameterError, ValidityError, require_choice, require_integer
from crane_ocp.global_check import LinearMove
from crane_ocp.models import GRAVITY, Model
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles, periodic_notches
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems import models, pipeline
from crane_ocp.problems.moves import GridSizing
from crane_ocp.problems.pipeline import Family, GridSolver, Run
from crane_ocp.results import PosedResult, certificate_dict, spec_entries
from crane_ocp.solution import Solution
from crane_ocp.structure import Arc, Refinement, Structure, detect_structure
from crane_ocp.transcription import RK4, Exact, Guess, Method, MultipleShooting, SolverOptions

__all__ = ["MODES", "AnalyticSwitching", "NumericSwitching", "AccelerationSpec",
           "AccelerationResult", "AccelerationSolver", "AccelerationFamily",
           "acceleration_problem", "solve_acceleration", "seed_structures", "closed_form_guess",
           "MODELS", "pendulum_model"]

#: The two input constraints of Hong et al.: ``|u| <= a_max``, and ``0 <= u <= a_max``.
MODES = ("bang-bang", "bang-off-bang")

#: Pendulum models of the ready-made problems: the small-angle one of Hong et al. eq. (1), and
#: ``l phi'' + g sin(phi) = -x'' cos(phi)``.
MODELS = ("linear", "nonlinear")

#: The global check's entry of a result on the nonlinear pendulum.
NOT_APPLICABLE = {"applicable": False, "passed": None,
                  "reason": "the LP global check holds for the linear pendulum only; the "
                            "nonlinear optimum rests on its certificate and its CVODES "
                            "re-simulation"}


def pendulum_model(model: str) -> Model:
    """The cached pendulum model called ``model``.

    Parameters
    ----------
    model : {"linear", "nonlinear"}
        See :data:`MODELS`.
    """
    require_choice("model", model, MODELS)
    return models.pendulum() if model == "linear" else models.nonlinear()


@dataclass(frozen=True)
class AccelerationSpec(GridSizing):
    """Hong's acceleration problem, validated once (SI units).

    Attributes
    ----------
    rope_length, max_speed, max_acceleration, gravity : float
        l (m), the target trolley speed vmax (m/s), a_max (m/s^2) and g (m/s^2), each > 0.
    mode : {"bang-bang", "bang-off-bang"}
        ``|u| <= a_max`` or ``0 <= u <= a_max``.

    Raises
    ------
    InvalidParameterError
        An unknown mode, or a value that is not a finite number > 0 (the message names it).
    """

    rope_length: float
    max_speed: float
    max_acceleration: float
    mode: str = "bang-bang"
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        require_choice("mode", self.mode, MODES)
        for name in ("rope_length", "max_speed", "max_acceleration", "gravity"):
            object.__setattr__(self, name, require_magnitude(name, getattr(self, name)))

    default_intervals = 100

    @property
    def omega(self) -> float:
        """``sqrt(g / l)`` (rad/s)."""
        return math.sqrt(self.gravity / self.rope_length)

    def resolution_span(self) -> tuple[float, float]:
        """``vmax / a_max`` (a lower bound of the time) and the period (s)."""
        return self.max_speed / self.max_acceleration, 2.0 * math.pi / self.omega


def acceleration_problem(*, intervals: int = 100, model: Model | None = None,
                         **move: Any) -> Problem:
    """The minimum-time acceleration problem (7)-(9) as a :class:`~crane_ocp.problem.Problem`.

    Parameters
    ----------
    intervals : int
        Control intervals N, at least :data:`~crane_ocp.problem.MIN_INTERVALS_PER_PERIOD` per
        pendulum period over ``max_speed / max_acceleration`` (a lower bound of the time).
    model : Model, optional
        A pendulum model with the states and input of :func:`~crane_ocp.models.linear_pendulum`
        (default: that model).
    **move
        The keywords of :class:`AccelerationSpec` (m, m/s, m/s^2, mode, m/s^2).
    """
    return _acceleration_problem(AccelerationSpec(**move), intervals, model)


def _acceleration_problem(spec: AccelerationSpec, intervals: int,
                          model: Model | None) -> Problem:
    spec.require_resolution(intervals)
    l, v, a, g = spec.rope_length, spec.max_speed, spec.max_acceleration, spec.gravity
    mode = spec.mode
    omega = spec.omega
    guess = v / a + math.pi / omega  # the bang-off-bang time, an upper estimate
    lower = -a if mode == "bang-bang" else 0.0
    stage = Stage(
        duration=FreeTime(guess, lower=0.0, upper=10.0 * (v / a + 2 * math.pi / omega)),
        intervals=intervals,
        input_bounds={"acceleration": (lower, a)},
        state_bounds={"speed": (0.0, v)},
        name="accelerate",
    )
    model = model or models.pendulum()
    scales = pendulum_scales((*model.state_names, *model.input_names), rope_length=l,
                             gravity=g, max_speed=v, max_acceleration=a)
    return Problem(
        model,
        [stage],
        initial_state={"position": 0.0, "speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0},
        final_state={"speed": v, "sway_angle": 0.0, "sway_rate": 0.0},
        parameters={"rope_length": l, "gravity": g},
        scales=scales,
    )


@dataclass(frozen=True)
class AnalyticSwitching:
    """Closed-form optimum (Hong et al. (20)-(24)).

    Attributes
    ----------
    final_time : float
        Acceleration time (s).
    switch_times : tuple of float
        ``(xi/w, (xi + eta)/w)`` (s).
    xi, eta : float
        Switching angles (rad).
    """

    final_time: float
    switch_times: tuple[float, float]
    xi: float
    eta: float


@dataclass(frozen=True)
class NumericSwitching:
    """Final time, switch times and angles read off a numerical solution.

    ``xi`` and ``eta`` are ``None`` unless the structure is the two-switch ``+ * +`` form.

    Attributes
    ----------
    final_time : float
        Final time T (s).
    switch_times : tuple of float
        Times (s) of the arc boundaries.
    xi, eta : float or None
        Switching angles (rad).
    arc_angles : tuple of float
        ``w`` times every arc duration (rad).
    sequence : str
        Arc labels (e.g. ``"+ - +"``).
    iterations : int
        IPOPT iterations.
    solve_time, build_time : float
        Wall times of the solve and of building the NLP (s).
    success : bool
        Whether IPOPT converged.
    status : str
        IPOPT's return status.
    method : str
        The transcription method of the solve (``"multiple-shooting"``, ``"collocation"``).
    """

    final_time: float
    switch_times: tuple[float, ...]
    xi: float | None
    eta: float | None
    arc_angles: tuple[float, ...]
    sequence: str
    iterations: int
    solve_time: float
    build_time: float
    success: bool
    status: str
    method: str = "multiple-shooting"

    @classmethod
    def from_structure(cls, solution: Solution, structure: Structure,
                       omega: float) -> NumericSwitching:
        """Read a solution's final time, switches and angles off its structure.

        Parameters
        ----------
        solution : Solution
            The (grid or refined) solution.
        structure : Structure
            Its arcs (arcs shorter than 1e-12 s are dropped).
        omega : float
            Pendulum frequency w = sqrt(g / l) (rad/s) the angles are measured with.
        """
        arcs = structure.without_empty(1e-12)
        two_switch = arcs.switching_angles(omega, outer="+")
        return cls(
            final_time=solution.final_time,
            switch_times=arcs.boundaries,
            xi=None if two_switch is None else two_switch[0],
            eta=None if two_switch is None else two_switch[1],
            arc_angles=arcs.angles(omega),
            sequence=arcs.sequence,
            iterations=solution.iterations,
            solve_time=solution.solve_time,
            build_time=solution.build_time,
            success=solution.success,
            status=solution.status.status,
            method=solution.method,
        )

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (times in s, angles in rad, as the key suffixes say)."""
        return _entries(self)


#: Why the closed forms are not compared from a moving state or with a sway limit.
NOT_FROM_REST = ("the closed forms (20)-(24) hold for the acceleration from rest without a "
                 "sway limit only")


def _entries(record: AnalyticSwitching | NumericSwitching) -> dict[str, Any]:
    """A switching record's fields as JSON entries, named with their unit (s, rad)."""
    out = {}
    for item in dataclasses.fields(record):
        value = getattr(record, item.name)
        out[item.name + _SUFFIXES.get(item.name, "")] = (
            list(value) if isinstance(value, tuple) else value)
    return out


#: JSON key suffix (unit) of the fields of the switching records.
_SUFFIXES = {"final_time": "_s", "switch_times": "_s", "xi": "_rad", "eta": "_rad",
             "arc_angles": "_rad", "solve_time": "_s", "build_time": "_s"}


@dataclass(frozen=True)
class AccelerationResult(PosedResult):
    """Closed form beside the numerical optimum.

    Attributes
    ----------
    mode : str
    rope_length, max_speed, max_acceleration, gravity : float
        Inputs (m, m/s, m/s^2, m/s^2).
    analytic : AnalyticSwitching or None
        ``None`` outside the closed form's validity; ``analytic_reason`` says why.
    grid : NumericSwitching
    grid_solution : Solution
    refinement : Refinement or None
    refined : NumericSwitching or None
    analytic_reason : str or None
        Why the closed form does not apply (``None`` when ``analytic`` is given).
    global_check : dict or None
        The independent global check (:func:`crane_ocp.global_check.global_check`), when it
        ran; a failed one makes the result not certified.
    model : {"linear", "nonlinear"}
        The pendulum model the problem was solved (and is re-simulated) on.
    """

    mode: str
    rope_length: float
    max_speed: float
    max_acceleration: float
    gravity: float
    analytic: AnalyticSwitching | None
    analytic_reason: str | None
    grid: NumericSwitching
    grid_solution: Solution
    refinement: Refinement | None
    refined: NumericSwitching | None
    global_check: dict[str, Any] | None = None
    model: str = "linear"

    def _grid_solution(self) -> Solution:
        return self.grid_solution

    def _solves(self) -> tuple[Solution, ...]:
        if self.refinement is None:
            return (self.grid_solution,)
        return (self.grid_solution, self.refinement.solution)

    def _refinement(self) -> Refinement | None:
        return self.refinement

    def independent_check(self) -> MoveCheck:
        """The reported acceleration (refined when solved, else grid) re-simulated
        independently (exact linear pendulum, numpy) from :attr:`initial_state`: speed vmax
        without sway at the end, the input bounds of the mode and ``0 <= speed <= vmax``;
        speeds scaled by vmax, angles by ``a_max / g``, positions by vmax times a period."""
        cached = self.__dict__.get("_move_check")
        if cached is None:
            refined = self.refinement is not None and self.refinement.success
            solution = self.refinement.solution if refined else self.grid_solution  # type: ignore
            a, v = self.max_acceleration, self.max_speed
            check = check_nonlinear_move if self.model == "nonlinear" else check_linear_move
            cached = check(
                solution.interval_durations, solution.inputs[0], rope_length=self.rope_length,
                gravity=self.gravity, max_acceleration=a,
                input_bounds=(-a if self.mode == "bang-bang" else 0.0, a),
                target=(None, v, 0.0, 0.0), max_speed=v,
                length_scale=v * 2.0 * math.pi / self.omega,
                initial_state=[self.initial_state[name] for name in LinearMove.STATES])
            object.__setattr__(self, "_move_check", cached)
        return cached

    @property
    def spec(self) -> AccelerationSpec:
        """The inputs as an :class:`AccelerationSpec`."""
        return AccelerationSpec(self.rope_length, self.max_speed, self.max_acceleration,
                                self.mode, self.gravity)

    @property
    def omega(self) -> float:
        return math.sqrt(self.gravity / self.rope_length)

    def errors(self, which: str = "refined") -> dict[str, float] | None:
        """Absolute errors against the closed form (s and rad), or None.

        Parameters
        ----------
        which : {"refined", "grid"}
            Compare the refined optimum or the grid solution.
        """
        numeric = self.refined if which == "refined" else self.grid
        if self.analytic is None or numeric is None or numeric.xi is None:
            return None
        a = self.analytic
        return {
            "final_time_s": abs(numeric.final_time - a.final_time),
            "switch_times_s": float(np.max(np.abs(np.subtract(numeric.switch_times,
                                                             a.switch_times)))),
            "xi_rad": abs(numeric.xi - a.xi),
            "eta_rad": abs(numeric.eta - a.eta),  # type: ignore[operator]
        }

    def _payload(self) -> dict[str, Any]:
        """The ``crane-ocp accel --json`` output beside success, status, certified."""
        analytic: dict[str, Any]
        if self.analytic is None:
            analytic = {"available": False, "reason": self.analytic_reason,
                        **dict.fromkeys(("final_time_s", "switch_times_s", "xi_rad", "eta_rad"))}
        else:
            analytic = {"available": True, **_entries(self.analytic)}
        out: dict[str, Any] = {
            **spec_entries(self.spec),
            **self.pose_entries(),
            "model": self.model,
            "analytic": analytic,
            "grid": {**self.grid.as_dict(), "errors": self.errors("grid")},
            "refined": None,
        }
        if self.refined is not None and self.refinement is not None:
            out["refined"] = {
                **self.refined.as_dict(),
                "errors": self.errors("refined"),
                "certificate": certificate_dict(self.refinement),
            }
        if self.model == "nonlinear":
            out.update(nonlinear_entries(self.independent_check()))
        return out


def nonlinear_entries(check: MoveCheck) -> dict[str, Any]:
    """The JSON entries that differ on the nonlinear pendulum: no global check, and the
    model is valid at every angle.

    Parameters
    ----------
    check : MoveCheck
        The move's re-simulation on the nonlinear pendulum.
    """
    sway = math.degrees(check.max_sway_rad)
    return {"global_check": dict(NOT_APPLICABLE),
            "model_validity": {"valid": True, "model": "nonlinear", "limit_deg": None,
                               "max_sway_deg": sway, "nonlinear_residual_deg": None,
                               "warning": None}}


def analytic_switching(*, rope_length: float, max_speed: float, max_acceleration: float,
                       mode: str, gravity: float = GRAVITY) -> AnalyticSwitching:
    """Closed-form optimum; raises :class:`~crane_ocp.errors.ValidityError` outside (iii)."""
    angles = bang_bang_angles if mode == "bang-bang" else bang_off_bang_angles
    xi, eta = angles(rope_length=rope_length, max_speed=max_speed,
                     max_acceleration=max_acceleration, gravity=gravity)
    omega = math.sqrt(gravity / rope_length)
    return AnalyticSwitching((2 * xi + eta) / omega, (xi / omega, (xi + eta) / omega), xi, eta)


class AccelerationFamily(Family[AccelerationSpec, "AccelerationResult"]):
    """Hong's acceleration problem as a :class:`~crane_ocp.problems.pipeline.Family`: the
    closed form (20)-(24) as the grid's start and as a seed, the seeds of
    :func:`seed_structures`, the LP global check on the linear pendulum.

    Parameters
    ----------
    mode : {"bang-bang", "bang-off-bang"}
        Input constraint of every spec solved.
    model : {"linear", "nonlinear"}
        The pendulum (:data:`MODELS`).
    closed_form_start : bool
        On the linear pendulum, where the closed forms are valid, start the grid solve from
        the closed-form optimum sampled on the grid (:func:`closed_form_guess`, a close
        start): 5 iterations at N = 100 instead of 14 (bang-bang) and 41 (bang-off-bang). The
        answer is decided as from any other start; a close start that fails is solved again
        from the default start.
    """

    max_retry_intervals = 800

    def __init__(self, mode: str = "bang-bang", model: str = "linear",
                 closed_form_start: bool = True) -> None:
        self.mode = require_choice("mode", mode, MODES)
        self.model_name = require_choice("model", model, MODELS)
        self.model = pendulum_model(model)
        self.closed_form_start = bool(closed_form_start)

    def formulate(self, spec: AccelerationSpec, intervals: int) -> Problem:
        return _acceleration_problem(spec, intervals, self.model)

    def template(self, intervals: int) -> Problem:
        return _acceleration_problem(AccelerationSpec(20.0, 3.0, 1.0, self.mode), intervals,
                                     self.model)

    def grid_method(self) -> Method:
        return MultipleShooting(Exact() if self.model.is_linear else RK4())

    def start(self, spec: AccelerationSpec, problem: Problem) -> Guess | None:
        # the closed form starts from rest: from a measured state IPOPT's default start
        if not (self.closed_form_start and self.model_name == "linear") \
                or any(problem.initial_state.values()):
            return None
        return closed_form_guess(spec, problem.stages[0].intervals, problem)

    def seeds(self, spec: AccelerationSpec) -> list[Structure]:
        return seed_structures(spec, _analytic(spec)[0])

    def independent_move(self, spec: AccelerationSpec) -> LinearMove | None:
        if self.model_name != "linear":
            return None
        return LinearMove.acceleration(spec.rope_length, spec.max_speed,
                                       spec.max_acceleration, spec.mode, spec.gravity)

    def assemble(self, run: Run[AccelerationSpec]) -> AccelerationResult:
        spec, grid, refinement = run.spec, run.grid, run.refinement
        moving = any(value for name, value in run.initial_state.items() if name != "position")
        analytic, reason = (_analytic(spec) if not moving and run.pose.sway_limit is None
                            else (None, NOT_FROM_REST))
        omega = spec.omega
        grid_numeric = NumericSwitching.from_structure(grid, detect_structure(grid), omega)
        refined = (None if refinement is None else NumericSwitching.from_structure(
            refinement.solution, refinement.structure, omega))
        return AccelerationResult(spec.mode, spec.rope_length, spec.max_speed,
                                  spec.max_acceleration, spec.gravity, analytic, reason,
                                  grid_numeric, grid, refinement, refined,
                                  None if run.global_check is None else dict(run.global_check),
                                  model=self.model_name)


def _analytic(spec: AccelerationSpec) -> tuple[AnalyticSwitching | None, str | None]:
    """The closed form of ``spec``, or ``None`` and why it does not apply."""
    try:
        return analytic_switching(rope_length=spec.rope_length, max_speed=spec.max_speed,
                                  max_acceleration=spec.max_acceleration, mode=spec.mode,
                                  gravity=spec.gravity), None
    except ValidityError as error:
        return None, str(error)


class AccelerationSolver:
    """The acceleration problem built once (a :class:`~crane_ocp.problems.pipeline.GridSolver`
    of :class:`AccelerationFamily`), solved for many rope lengths and limits.

    Parameters
    ----------
    mode, model, closed_form_start
        See :class:`AccelerationFamily` (the nonlinear pendulum is solved by RK4 multiple
        shooting on the grid and refined with CVODES).
    intervals : int
        Control intervals N.
    method : Method, optional
        Default: exact propagation of the linear pendulum (the grid error is then only that
        of piecewise-constant inputs); RK4 or CVODES for another pendulum model.
    options : SolverOptions, optional
        IPOPT options (default: :class:`~crane_ocp.transcription.SolverOptions` ``()``).

    Examples
    --------
    >>> solver = AccelerationSolver(mode="bang-bang", intervals=100)
    >>> result = solver.solve(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    >>> round(result.refined.final_time, 6)
    5.700637
    """

    def __init__(self, *, mode: str = "bang-bang", intervals: int = 100,
                 method: Method | None = None,
                 options: SolverOptions | None = None, model: str = "linear",
                 closed_form_start: bool = True) -> None:
        self.family = AccelerationFamily(mode, model, closed_form_start)
        self.mode, self.model_name = self.family.mode, self.family.model_name
        self.closed_form_start = self.family.closed_form_start
        self.intervals = require_integer("intervals", intervals, minimum=2)
        self.grid = GridSolver(self.family, self.intervals, method=method, options=options)
        self.transcribed = self.grid.transcribed

    def solve(self, *, refine_structure: bool = True, warm_start: bool = False,
              **move: float) -> AccelerationResult:
        """Solve on the built NLP (new bounds and parameters, no rebuild), then refine.

        Parameters
        ----------
        refine_structure, warm_start : bool
            See :meth:`solve_spec`.
        **move : float
            ``rope_length``, ``max_speed``, ``max_acceleration`` and ``gravity`` of
            :class:`AccelerationSpec` (the mode is the solver's).
        """
        spec = AccelerationSpec(mode=self.mode, **move)
        return self.solve_spec(spec, refine_structure=refine_structure, warm_start=warm_start)

    def solve_spec(self, spec: AccelerationSpec, *, refine_structure: bool = True,
                   warm_start: bool = False, global_check: bool = False,
                   initial_state: Mapping[str, float] | None = None,
                   sway_limit: float | None = None) -> AccelerationResult:
        """:meth:`solve` for a validated :class:`AccelerationSpec` of this solver's mode.

        Parameters
        ----------
        spec : AccelerationSpec
            The validated move; its mode must be this solver's.
        refine_structure, warm_start, global_check, initial_state, sway_limit
            See :func:`~crane_ocp.problems.pipeline.solve` and :func:`solve_acceleration`
            (``warm_start``: a close start from this solver's last grid solution, e.g. for a
            neighbouring rope length).
        """
        if spec.mode != self.mode:
            raise InvalidParameterError("spec.mode", f"must be the solver's mode {self.mode!r}",
                                        spec.mode)
        spec.require_resolution(self.intervals)
        return self.grid.run(spec, refine_structure=refine_structure,
                             global_check=global_check, warm_start=warm_start,
                             initial_state=initial_state, sway_limit=sway_limit)


def closed_form_guess(spec: AccelerationSpec, intervals: int, problem: Problem
                      ) -> Guess | None:
    """The closed-form optimum (20)-(24) sampled on the grid of ``problem``, or None where
    the closed form is not valid.

    The inputs are the closed-form acceleration averaged over each of the ``intervals``
    equal intervals of the closed-form time; the states are its exact propagation on the
    linear pendulum (matrix exponential), so the guess satisfies the dynamics of the grid.

    Parameters
    ----------
    spec : AccelerationSpec
        The move.
    intervals : int
        Control intervals N of the grid.
    problem : Problem
        The grid problem (its model and parameters propagate the guess).
    """
    exact = _analytic(spec)[0]
    if exact is None:
        return None
    top = spec.max_acceleration
    bottom = -top if spec.mode == "bang-bang" else 0.0
    edges = np.linspace(0.0, exact.final_time, intervals + 1)
    switches = np.array([0.0, *exact.switch_times, exact.final_time])
    levels = np.array([top, bottom, top])
    # Average of the piecewise-constant closed form over each interval: overlaps of the
    # intervals with the three arcs.
    overlap = np.clip(np.minimum(edges[1:, None], switches[None, 1:])
                      - np.maximum(edges[:-1, None], switches[None, :-1]), 0.0, None)
    inputs = (overlap @ levels / np.diff(edges))[None, :]
    parameters = problem.parameter_values({"rope_length": spec.rope_length,
                                           "gravity": spec.gravity})
    states = propagate_piecewise(problem.model, parameters, np.zeros(problem.model.nx),
                                 np.diff(edges), inputs)
    return Guess(durations=[exact.final_time], states=states, inputs=inputs)


def seed_structures(spec: AccelerationSpec,
                    analytic: AnalyticSwitching | None = None) -> list[Structure]:
    """Arc sequences to refine on when the grid does not show the structure.

    A grid resolves the pendulum, not arcs much shorter than a control interval: with
    ``vmax / a_max`` far below the period (a strong drive, a small speed change) the pulses of
    the optimum fall inside one interval and the grid solution reads as an interior arc. The
    structure is known in those regimes, and the refinement and its certificate then decide:

    - inside the closed forms' validity, the two-switch arcs of (20)-(24);
    - past it (``vmax / a_max`` over a period), the same pattern with one notch in every
      period (:func:`~crane_ocp.patterns.periodic_notches`): notches a few degrees of phase
      wide, which no grid of the solve shows;
    - bang-bang with ``vmax / a_max`` below a sixth of the period (``K_l`` small, where the
      closed form's notch would reverse the trolley): three full-drive pulses of
      ``vmax / a_max`` (up to vmax, down to rest, up to vmax) whose centres are a sixth of a
      period apart (the sway of the three velocity steps cancels, ``1 - e^{i pi/3} +
      e^{i 2 pi/3} = 0``), with cruise arcs on the speed limit and rest arcs at speed 0
      between them.

    Parameters
    ----------
    spec : AccelerationSpec
        The move.
    analytic : AnalyticSwitching, optional
        Its closed form, when valid.

    Returns
    -------
    list of Structure
        One stage-0 structure per applicable seed (arc times in s), possibly empty.
    """
    v, a, w = spec.max_speed, spec.max_acceleration, spec.omega
    top = spec.max_acceleration
    bottom = -a if spec.mode == "bang-bang" else 0.0
    seeds: list[Structure] = []

    def structure(pieces: list[tuple[str, float, float, tuple[tuple[str, float], ...]]]
                  ) -> Structure:
        arcs, start = [], 0.0
        for level, value, duration, held in pieces:
            arcs.append(Arc(0, start, start + duration, (level,), (value,), held))
            start += duration
        return Structure(tuple(arcs), ("acceleration",))

    if analytic is not None:
        seeds.append(structure([("upper", top, analytic.xi / w, ()),
                                ("lower", bottom, analytic.eta / w, ()),
                                ("upper", top, analytic.xi / w, ())]))
    if analytic is None:
        try:
            notches = periodic_notches(rope_length=spec.rope_length, max_speed=v,
                                       max_acceleration=a, mode=spec.mode,
                                       gravity=spec.gravity)
        except ValidityError:
            pass
        else:
            seeds.append(structure([("upper" if level > bottom else "lower", level, duration,
                                     ()) for level, duration in
                                    zip(notches.levels, notches.durations, strict=True)]))
    pulse, sixth = v / a, math.pi / (3.0 * w)
    if spec.mode == "bang-bang" and pulse < sixth:
        seeds.append(structure([("upper", top, pulse, ()),
                                ("interior", 0.0, sixth - pulse, (("speed", v),)),
                                ("lower", bottom, pulse, ()),
                                ("interior", 0.0, sixth - pulse, (("speed", 0.0),)),
                                ("upper", top, pulse, ())]))
    return seeds


def solve_acceleration(*, intervals: int = 100, refine_structure: bool = True,
                       method: Method | None = None, options: SolverOptions | None = None,
                       global_check: bool = False, model: str = "linear",
                       initial_state: Mapping[str, float] | None = None,
                       sway_limit: float | None = None, **move: Any) -> AccelerationResult:
    """Build, solve and refine the acceleration problem once (:func:`pipeline.solve
    <crane_ocp.problems.pipeline.solve>` of :class:`AccelerationFamily`); see
    :class:`AccelerationSolver` to solve many cases on one built problem.

    Parameters
    ----------
    intervals : int
        Control intervals N.
    refine_structure : bool
        Refine the switching structure.
    method, options, model
        See :class:`AccelerationSolver`.
    global_check : bool
        Compare with the independent solver and retry on doubled grids (up to
        :data:`MAX_RETRY_INTERVALS`; see :func:`~crane_ocp.problems.pipeline.solve`). Linear
        model only: on the nonlinear one the result's ``global_check`` entry says it is not
        applicable.
    initial_state : mapping of str to float, optional
        The measured start: ``speed`` (m/s, within ``[0, max_speed]``), ``sway_angle`` (rad)
        and ``sway_rate`` (rad/s); missing ones are 0 (default: rest); the position is free.
        The closed forms are then not compared (:data:`NOT_FROM_REST`).
    sway_limit : float, optional
        Largest ``|sway_angle|`` (rad) during the acceleration (see
        :func:`~crane_ocp.problems.pipeline.solve`; no LP global check then).
    **move
        The keywords of :class:`AccelerationSpec`.
    """
    spec = AccelerationSpec(**move)
    spec.require_resolution(intervals)  # every rule before anything is built
    solver = AccelerationSolver(mode=spec.mode, intervals=intervals, method=method,
                                options=options, model=model)
    return solver.solve_spec(spec, refine_structure=refine_structure,
                             global_check=global_check, initial_state=initial_state,
                             sway_limit=sway_limit)


#: Finest grid the global-check retries of :func:`solve_acceleration` go to.
MAX_RETRY_INTERVALS = AccelerationFamily.max_retry_intervals
#: CPU time (s) after which no further retry starts (see the pipeline).
RETRY_SECONDS = pipeline.RETRY_SECONDS
