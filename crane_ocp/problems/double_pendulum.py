"""Time-optimal sway-free transfer of a heavy hook and its payload (double pendulum).

The trolley moves from rest at 0 to rest at ``distance`` (m), ``|u| <= max_acceleration``
(m/s^2), ``|speed| <= max_speed`` (m/s), and both modes of the double pendulum of
:mod:`crane_ocp.models.double_pendulum` (hook on rope l1, payload on rigging l2, mass ratio
m2/m1) must be at rest at the end: ``theta1 = theta1' = theta2 = theta2' = 0``. The pipeline
(:mod:`crane_ocp.problems.pipeline`) solves and certifies it on the linearised model (exact
propagation); the optimal input is then verified *independently*, in closed form mode by mode
(no matrix exponential, no engine code) and by CVODES on the nonlinear Lagrange model.

Residual sway of an angle is the largest angle of the free swing after the move, on the
linear modes: ``sum_k |V_ik| a_k`` with ``a_k = sqrt(q_k^2 + (q_k'/w_k)^2)`` the amplitude of
mode k and ``V`` the mode shapes (``theta = V q``). For the nonlinear run the same measure is
applied to its final state.

From a measured state (``initial_state``: trolley position and speed, both angles and their
rates) every measure starts from that state; with a sway limit ``|payload_angle| <= b`` (the
payload's angle from the vertical, an absolute angle in this model) the dense exact
re-simulation's largest payload angle is checked against it. On the linearisation the payload
angle's second derivative does not hold the input, ``theta2'' = (1 + r) g (theta1 - theta2) /
l2`` (while ``theta1''`` holds ``-u / l1``): its bound is of order 4, whose touch points and
boundary arcs the structure refinement does not know (it knows those of order 2), so a limit
that is reached is met by the grid solve at its nodes, and the certificate decides.

Baselines (all measured on both models, never assumed): ``zv-two-mode`` (the unshaped move
through the ZV shaper of each mode, convolved), ``zv-single-mode`` and Hong's recipes
designed for a single pendulum of length ``l1 + l2`` (they ignore the hook), and ``unshaped``.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.baselines import (
    HONG_PATTERNS,
    Shaper,
    convolve,
    hong_transfer,
    merge_arcs,
    unshaped_transfer,
)
from crane_ocp.errors import InvalidParameterError, ValidityError, require_positive
from crane_ocp.models import GRAVITY, Model
from crane_ocp.models.double_pendulum import double_pendulum, modal_matrices
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems.moves import GridSizing, input_profile, propagate_arcs, unshaped_time
from crane_ocp.problems.pipeline import Family, GridSolver, Run, solve
from crane_ocp.results import RefinedResult, Status, refined_dict, solve_dict, spec_entries
from crane_ocp.simulate import PiecewiseConstant, simulate
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement, Structure, detect_structure
from crane_ocp.transcription import SolverOptions

__all__ = [
    "DoublePendulumSpec",
    "DoublePendulumSway",
    "DoublePendulumBaseline",
    "DoublePendulumResult",
    "DoublePendulumFamily",
    "double_pendulum_problem",
    "double_pendulum_baselines",
    "solve_double_pendulum",
    "propagate_double_pendulum",
    "double_pendulum_sway",
    "double_pendulum_report_section",
]

#: Relative distance to a state bound within which a grid node counts as on it (structure
#: detection of the refinement).
STATE_TOLERANCE = 1e-5
_ANGLES = ("hook_angle", "hook_rate", "payload_angle", "payload_rate")


#: The linearised and the nonlinear double pendulum, built once.
_linear = functools.cache(functools.partial(double_pendulum, linear=True))
_nonlinear = functools.cache(functools.partial(double_pendulum, linear=False))


@dataclass(frozen=True)
class DoublePendulumSpec(GridSizing):
    """A rest-to-rest transfer of the double pendulum, validated once.

    Parameters
    ----------
    distance, rope_length, rigging_length : float
        D, l1 (trolley to hook) and l2 (hook to payload) (m), > 0.
    mass_ratio, max_speed, max_acceleration, gravity : float
        m2/m1 (-), vmax (m/s), a_max (m/s^2) and g (m/s^2), > 0.
    intervals : int
        Control intervals N; at least
        :data:`~crane_ocp.problem.MIN_INTERVALS_PER_PERIOD` per period of the fast mode over
        the unshaped duration of the move.
    """

    distance: float
    rope_length: float
    rigging_length: float
    mass_ratio: float
    max_speed: float
    max_acceleration: float
    gravity: float = GRAVITY
    intervals: int = 150

    def __post_init__(self) -> None:
        for name in ("distance", "rope_length", "rigging_length", "mass_ratio", "max_speed",
                     "max_acceleration", "gravity"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        object.__setattr__(self, "intervals", self.require_resolution(self.intervals))

    def resolution_span(self) -> tuple[float, float]:
        """The unshaped time and the fast mode's period (s)."""
        return self.unshaped_time, 2.0 * math.pi / self.frequencies[1]

    @property
    def frequencies(self) -> tuple[float, float]:
        """Natural frequencies ``(w_low, w_high)`` of the linearisation (rad/s)."""
        omega = self.modes["omega"]
        return float(omega[0]), float(omega[1])

    @property
    def modes(self) -> dict[str, np.ndarray]:
        """:func:`~crane_ocp.models.double_pendulum.modal_matrices` at these parameters."""
        return modal_matrices(self.rope_length, self.rigging_length, self.mass_ratio,
                              self.gravity)

    @property
    def unshaped_time(self) -> float:
        """Minimum time of the trolley alone (s), a lower bound of every transfer."""
        return unshaped_time(self.distance, self.max_speed, self.max_acceleration)

    @property
    def parameters(self) -> dict[str, float]:
        """Model parameters by name."""
        return {"rope_length": self.rope_length, "rigging_length": self.rigging_length,
                "mass_ratio": self.mass_ratio, "gravity": self.gravity}


def double_pendulum_problem(spec: DoublePendulumSpec, model: Model | None = None) -> Problem:
    """The minimum-time rest-to-rest transfer with both modes at rest, as a ``Problem``.

    Parameters
    ----------
    spec : DoublePendulumSpec
        The validated move and double pendulum.
    model : Model, optional
        Default: the linearised double pendulum.
    """
    slow = 2.0 * math.pi / spec.frequencies[0]
    guess = spec.unshaped_time + 0.5 * slow
    stage = Stage(duration=FreeTime(guess, lower=0.0, upper=10.0 * guess),
                  intervals=spec.intervals,
                  input_bounds={"acceleration": (-spec.max_acceleration, spec.max_acceleration)},
                  state_bounds={"speed": (-spec.max_speed, spec.max_speed)},
                  name="double-pendulum transfer")
    rest = {"position": 0.0, "speed": 0.0, **{name: 0.0 for name in _ANGLES}}
    return Problem(model or _linear(), [stage], initial_state=rest,
                   final_state={**rest, "position": spec.distance}, parameters=spec.parameters)


# ------------------------------------------------------------------ independent propagation
def propagate_double_pendulum(profile: PiecewiseConstant, spec: DoublePendulumSpec,
                              initial_state: np.ndarray | None = None,
                              times: np.ndarray | None = None) -> np.ndarray:
    """Exact propagation of the linearised double pendulum, mode by mode in closed form.

    Independent of the engine: each mode obeys ``q_k'' + w_k^2 q_k = -beta_k u`` with ``u``
    constant on every arc, whose solution is a cosine and a sine about the static deflection
    ``-beta_k u / w_k^2``; the trolley is a double integrator.

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2), one row.
    spec : DoublePendulumSpec
        The double pendulum (lengths, mass ratio, gravity).
    initial_state : numpy.ndarray, optional
        Shape (6,), default rest at 0.
    times : numpy.ndarray, optional
        Times (s) at which to return the state; default only the end of the profile.

    Returns
    -------
    numpy.ndarray
        Shape (6,) at the end, or (6, len(times)).
    """
    modes = spec.modes
    omega, shapes, beta = modes["omega"], modes["V"], modes["beta"]
    inverse = np.linalg.inv(shapes)
    x0 = np.zeros(6) if initial_state is None else np.asarray(initial_state, float).ravel()

    def advance(state: np.ndarray, u: float, h: float) -> np.ndarray:
        pos, vel = state[0], state[1]
        theta = np.array([state[2], state[4]])
        rate = np.array([state[3], state[5]])
        q, qd = inverse @ theta, inverse @ rate
        offset = -beta * u / omega**2
        c, s = np.cos(omega * h), np.sin(omega * h)
        q1 = offset + (q - offset) * c + qd / omega * s
        qd1 = -(q - offset) * omega * s + qd * c
        th, rt = shapes @ q1, shapes @ qd1
        return np.array([pos + vel * h + 0.5 * u * h * h, vel + u * h, th[0], rt[0], th[1],
                         rt[1]])

    return propagate_arcs(advance, profile, x0, times)


@dataclass(frozen=True)
class DoublePendulumSway:
    """Residual sway at the end of a move.

    Attributes
    ----------
    hook : float
        Largest hook angle of the free swing after the move (rad).
    payload : float
        Largest payload angle of the free swing after the move (rad).
    modal_amplitudes : tuple of float
        Amplitudes of the slow and the fast mode (rad, in hook-angle units).
    final_state : numpy.ndarray
        The state at the end of the move.
    """

    hook: float
    payload: float
    modal_amplitudes: tuple[float, float]
    final_state: np.ndarray = field(repr=False)

    @property
    def largest(self) -> float:
        """``max(hook, payload)`` (rad)."""
        return max(self.hook, self.payload)


def double_pendulum_sway(final_state: np.ndarray, spec: DoublePendulumSpec) -> DoublePendulumSway:
    """Residual sway of both angles from a final state (linear modes of ``spec``).

    Parameters
    ----------
    final_state : numpy.ndarray
        Shape (6,), in the order of the model's states.
    spec : DoublePendulumSpec
        The double pendulum (lengths, mass ratio, gravity).
    """
    modes = spec.modes
    omega, shapes = modes["omega"], modes["V"]
    inverse = np.linalg.inv(shapes)
    x = np.asarray(final_state, dtype=float).ravel()
    q = inverse @ np.array([x[2], x[4]])
    qd = inverse @ np.array([x[3], x[5]])
    amplitude = np.hypot(q, qd / omega)
    hook, payload = np.abs(shapes) @ amplitude
    return DoublePendulumSway(float(hook), float(payload),
                              (float(amplitude[0]), float(amplitude[1])), x)


def _nonlinear_sway(profile: PiecewiseConstant, spec: DoublePendulumSpec,
                    start: np.ndarray | None = None) -> DoublePendulumSway:
    model = _nonlinear()
    p = model.parameter_values(spec.parameters)
    final = simulate(model, profile, np.zeros(6) if start is None else start, p,
                     points_per_arc=2).final_state
    return double_pendulum_sway(final, spec)


# ---------------------------------------------------------------------------- baselines
@dataclass(frozen=True)
class DoublePendulumBaseline:
    """A recipe for the double pendulum, measured on both models.

    Attributes
    ----------
    name : str
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2).
    linear, nonlinear : DoublePendulumSway
        Residual sway by exact modal propagation and by CVODES on the nonlinear model.
    final_position : float
        Trolley position at the end (m).
    notes : tuple of str
    """

    name: str
    profile: PiecewiseConstant = field(repr=False)
    linear: DoublePendulumSway = field(repr=False)
    nonlinear: DoublePendulumSway = field(repr=False)
    final_position: float
    notes: tuple[str, ...] = ()

    @property
    def total_time(self) -> float:
        """Duration (s)."""
        return self.profile.total_duration

    def as_dict(self, optimum_time: float | None = None) -> dict[str, Any]:
        """JSON-ready dictionary (angles in degrees).

        Parameters
        ----------
        optimum_time : float, optional
            Time of the optimum (s); with it, ``penalty_percent`` is filled in.
        """
        return {
            "available": True,
            "time_s": self.total_time,
            "penalty_percent": None if optimum_time is None else
            100.0 * (self.total_time / optimum_time - 1.0),
            **_sway_entries(self.linear, self.nonlinear),
            "final_position_m": self.final_position,
            "notes": list(self.notes),
        }


def _sway_entries(linear: DoublePendulumSway, nonlinear: DoublePendulumSway
                  ) -> dict[str, float]:
    """The residual sways (deg) of both angles on both models, JSON-ready."""
    out = {}
    for suffix, sway in (("", linear), ("_nonlinear", nonlinear)):
        out[f"residual_sway{suffix}_deg"] = math.degrees(sway.largest)
        out[f"residual_sway_hook{suffix}_deg"] = math.degrees(sway.hook)
        out[f"residual_sway_payload{suffix}_deg"] = math.degrees(sway.payload)
    return out


def _zv(omega: float, gravity: float) -> Shaper:
    return Shaper("zv", (0.5, 0.5), (0.0, math.pi / omega), gravity / omega**2)


def _measure(name: str, profile: PiecewiseConstant, spec: DoublePendulumSpec,
             notes: tuple[str, ...]) -> DoublePendulumBaseline:
    profile = merge_arcs(profile, tolerance=1e-14)
    final = propagate_double_pendulum(profile, spec)
    return DoublePendulumBaseline(name, profile, double_pendulum_sway(final, spec),
                                  _nonlinear_sway(profile, spec), float(final[0]), notes)


def double_pendulum_baselines(spec: DoublePendulumSpec
                              ) -> dict[str, DoublePendulumBaseline | ValidityError]:
    """The two-mode ZV shaper and the recipes that ignore the hook, measured.

    Parameters
    ----------
    spec : DoublePendulumSpec
        The validated move and double pendulum.

    Returns
    -------
    dict of str to DoublePendulumBaseline or ValidityError
        ``zv-two-mode``, ``zv-single-mode``, Hong's recipes (``hong-*``) and ``unshaped``; a
        recipe whose closed form is not valid maps to its ValidityError.
    """
    d, v, a, g = spec.distance, spec.max_speed, spec.max_acceleration, spec.gravity
    total = spec.rope_length + spec.rigging_length
    w1, w2 = spec.frequencies
    unshaped = unshaped_transfer(distance=d, rope_length=total, max_speed=v,
                                 max_acceleration=a, gravity=g, nonlinear=False)
    out: dict[str, DoublePendulumBaseline | ValidityError] = {}
    two = convolve(convolve(unshaped.profile, _zv(w1, g)), _zv(w2, g))
    out["zv-two-mode"] = _measure("zv-two-mode", two, spec, (
        f"ZV of each mode ({w1:.4g} and {w2:.4g} rad/s) convolved",))
    single_w = math.sqrt(g / total)
    single = convolve(unshaped.profile, _zv(single_w, g))
    out["zv-single-mode"] = _measure("zv-single-mode", single, spec, (
        f"ZV tuned to a single pendulum of l1 + l2 = {total:g} m ({single_w:.4g} rad/s), "
        "ignoring the hook",))
    for name in HONG_PATTERNS:
        try:
            recipe = hong_transfer(name, distance=d, rope_length=total, max_speed=v,
                                   max_acceleration=a, gravity=g, nonlinear=False)
        except ValidityError as error:
            out[name] = error
            continue
        out[name] = _measure(name, recipe.profile, spec, (
            f"designed for a single pendulum of l1 + l2 = {total:g} m, ignoring the hook",
            *recipe.notes))
    out["unshaped"] = _measure("unshaped", unshaped.profile, spec, unshaped.notes)
    return out


# ------------------------------------------------------------------------------- result
@dataclass(frozen=True)
class DoublePendulumResult(RefinedResult):
    """The time-optimal double-pendulum transfer, verified, beside its baselines.

    Attributes
    ----------
    spec : DoublePendulumSpec
    grid : Solution
        Multiple shooting with exact propagation on N intervals (linear model).
    refinement : Refinement or None
        One stage per arc; ``None`` when not run or the grid solve failed.
    linear : DoublePendulumSway
        Residual sway of the optimal input by the independent modal propagation.
    nonlinear : DoublePendulumSway
        The same input on the nonlinear Lagrange model (CVODES, 1e-12).
    terminal_error : float
        ``max(|x(T) - D|, |x'(T)|)`` of the modal propagation (m, m/s).
    baselines : mapping of str to DoublePendulumBaseline or ValidityError
    """

    spec: DoublePendulumSpec
    grid: Solution = field(repr=False)
    refinement: Refinement | None = field(repr=False)
    linear: DoublePendulumSway = field(repr=False)
    nonlinear: DoublePendulumSway = field(repr=False)
    terminal_error: float
    baselines: Mapping[str, DoublePendulumBaseline | ValidityError] = field(
        default_factory=dict, repr=False)

    @property
    def profile(self) -> PiecewiseConstant:
        """The optimal trolley acceleration (m/s^2) as merged constant arcs."""
        return input_profile(self.solution)

    @property
    def start(self) -> np.ndarray:
        """:attr:`initial_state` as a vector in the model's state order (m, m/s, rad,
        rad/s)."""
        return np.array(list(self.initial_state.values()))

    @property
    def max_sway(self) -> tuple[float, float]:
        """Largest ``|hook_angle|`` and ``|payload_angle|`` (rad) during the move, by the
        independent modal propagation from :attr:`start`, 64 points per arc."""
        cached = self.__dict__.get("_max_sway")
        if cached is None:
            profile = self.profile
            times = np.concatenate([np.linspace(t0, t1, 65) for t0, t1 in zip(
                profile.boundaries[:-1], profile.boundaries[1:], strict=True)])
            states = propagate_double_pendulum(profile, self.spec, self.start, times)
            cached = (float(np.max(np.abs(states[2]))), float(np.max(np.abs(states[4]))))
            object.__setattr__(self, "_max_sway", cached)
        return cached

    def _check(self) -> tuple[Status, str] | None:
        limit = self.sway_limit
        # the re-simulation of a certified refinement keeps the limit to its tolerances: the
        # check accepts 1e-9 rad (relative), far below any sway that matters
        if limit is not None and self.max_sway[1] > limit * (1.0 + 1e-9) + 1e-12:
            return Status.CHECK_FAILED, (
                f"Check_Failed (payload sway {math.degrees(self.max_sway[1]):.9g} deg beyond "
                f"the limit {math.degrees(limit):.9g} deg)")
        return None

    def _payload(self) -> dict[str, Any]:
        """The ``crane-ocp transfer --model double-pendulum --json`` entries."""
        spec = self.spec
        w1, w2 = spec.frequencies
        optimum = self.final_time if self.success else None
        table: dict[str, Any] = {}
        for name, item in self.baselines.items():
            if isinstance(item, DoublePendulumBaseline):
                table[name] = item.as_dict(optimum)
            else:
                table[name] = {"available": False, "reason": str(item), "time_s": None,
                               "residual_sway_deg": None, "penalty_percent": None}
        return {
            "problem": "double-pendulum-transfer",
            **spec_entries(spec),
            "natural_frequencies_rad_s": [w1, w2],
            "periods_s": [2.0 * math.pi / w1, 2.0 * math.pi / w2],
            "final_time_s": self.final_time,
            "switch_times_s": list(self.switch_times),
            "sequence": self.sequence,
            "terminal_error": self.terminal_error,
            **_sway_entries(self.linear, self.nonlinear),
            "max_sway_hook_deg": math.degrees(self.max_sway[0]),
            "max_sway_payload_deg": math.degrees(self.max_sway[1]),
            "grid": solve_dict(self.grid),
            "refined": refined_dict(self.refinement),
            "baselines": table,
        }


class DoublePendulumFamily(Family[DoublePendulumSpec, DoublePendulumResult]):
    """The double-pendulum transfer as a :class:`~crane_ocp.problems.pipeline.Family`: built
    for one spec (exact propagation of the linearised model), refined with the cruise nodes
    detected within :data:`STATE_TOLERANCE`, verified mode by mode and on the nonlinear model.

    Parameters
    ----------
    spec : DoublePendulumSpec
        The move the NLP is built for.
    baselines : bool
        Also build and measure the recipes.
    """

    #: A sway limit bounds the payload's angle from the vertical (see the module docstring).
    sway_states = ("payload_angle",)

    def __init__(self, spec: DoublePendulumSpec, baselines: bool = True) -> None:
        self.spec, self.baselines = spec, bool(baselines)

    def formulate(self, spec: DoublePendulumSpec, intervals: int) -> Problem:
        return double_pendulum_problem(spec)

    def template(self, intervals: int) -> Problem:
        return double_pendulum_problem(self.spec)

    def parameters(self, spec: DoublePendulumSpec) -> dict[str, float]:
        return spec.parameters

    def detected(self, grid: Solution) -> Structure:
        # IPOPT leaves the cruise nodes ~1e-7 inside the speed limit at its tolerance; the
        # state tolerance of the detection is widened so that they count as held.
        return detect_structure(grid, state_tolerance=STATE_TOLERANCE)

    def assemble(self, run: Run[DoublePendulumSpec]) -> DoublePendulumResult:
        spec = run.spec
        profile = input_profile(run.solution)
        start = np.array([run.initial_state.get(name, 0.0) for name in _linear().state_names])
        final = propagate_double_pendulum(profile, spec, start)
        terminal = max(abs(final[0] - spec.distance), abs(final[1]))
        # the baselines are rest-to-rest recipes: measured only for a move from rest
        at_rest = not any(start[1:])
        table = double_pendulum_baselines(spec) if self.baselines and at_rest else {}
        return DoublePendulumResult(spec, run.grid, run.refinement,
                                    double_pendulum_sway(final, spec),
                                    _nonlinear_sway(profile, spec, start), float(terminal),
                                    table)


class DoublePendulumSolver:
    """Deprecated: a :class:`~crane_ocp.problems.pipeline.GridSolver` of
    :class:`DoublePendulumFamily` builds the grid once; :func:`solve_double_pendulum`."""

    def __init__(self, spec: DoublePendulumSpec, *, options: SolverOptions | None = None
                 ) -> None:
        warnings.warn("DoublePendulumSolver is deprecated: use crane_ocp.problems.pipeline."
                      "GridSolver(DoublePendulumFamily(spec), spec.intervals) or "
                      "solve_double_pendulum", DeprecationWarning, stacklevel=2)
        self.spec = _checked(spec)
        self.family = DoublePendulumFamily(spec)
        self.grid = GridSolver(self.family, spec.intervals, options=options)
        self.transcribed = self.grid.transcribed

    def solve(self, spec: DoublePendulumSpec | None = None, *, refine_structure: bool = True,
              baselines: bool = True, initial_state: Mapping[str, float] | None = None,
              sway_limit: float | None = None) -> DoublePendulumResult:
        spec = spec or self.spec
        if spec.intervals != self.spec.intervals:
            raise InvalidParameterError("spec.intervals", "must equal the built solver's "
                                        f"{self.spec.intervals}", spec.intervals)
        return self.grid.run(spec, family=DoublePendulumFamily(self.spec, baselines),
                             refine_structure=refine_structure, initial_state=initial_state,
                             sway_limit=sway_limit)


def _checked(spec: DoublePendulumSpec) -> DoublePendulumSpec:
    if not isinstance(spec, DoublePendulumSpec):
        raise InvalidParameterError("spec", "must be a DoublePendulumSpec", type(spec))
    return spec


def solve_double_pendulum(spec: DoublePendulumSpec, *, refine_structure: bool = True,
                          baselines: bool = True, options: SolverOptions | None = None,
                          initial_state: Mapping[str, float] | None = None,
                          sway_limit: float | None = None) -> DoublePendulumResult:
    """Build and solve the double-pendulum transfer once: the pipeline
    (:func:`~crane_ocp.problems.pipeline.solve`) of :class:`DoublePendulumFamily`, verified on
    both models, beside the baselines.

    Parameters
    ----------
    spec : DoublePendulumSpec
        The validated move and double pendulum.
    refine_structure : bool
        Refine the switching structure and certify it.
    baselines : bool
        Also build and measure the recipes (from rest only).
    options : SolverOptions, optional
        IPOPT options (default: :class:`~crane_ocp.transcription.SolverOptions` ``()``).
    initial_state : mapping of str to float, optional
        The measured state the move starts from, by state name (SI units): ``position``
        (m), ``speed`` (m/s), ``hook_angle``, ``payload_angle`` (rad, from the vertical)
        and their rates ``hook_rate``, ``payload_rate`` (rad/s); missing ones are 0
        (default: rest at 0). The target stays at ``distance`` from the origin.
    sway_limit : float, optional
        Largest ``|payload_angle|`` (rad) during the move (see the module docstring).

    Examples
    --------
    >>> spec = DoublePendulumSpec(distance=30.0, rope_length=10.0, rigging_length=5.0,
    ...                           mass_ratio=4.0, max_speed=2.0, max_acceleration=1.0)
    >>> result = solve_double_pendulum(spec, baselines=False)  # doctest: +SKIP
    """
    return solve(DoublePendulumFamily(_checked(spec), baselines), spec,
                 intervals=spec.intervals, options=options, refine_structure=refine_structure,
                 initial_state=initial_state, sway_limit=sway_limit)


def double_pendulum_report_section(result: DoublePendulumResult) -> str:
    """A markdown section: the optimum beside the baselines, both angles, both models.

    Parameters
    ----------
    result : DoublePendulumResult
        E.g. :func:`solve_double_pendulum`.

    Returns
    -------
    str
        Markdown text.
    """
    data = result.as_dict()
    spec = result.spec
    w1, w2 = spec.frequencies
    lines = [
        "## Double pendulum: heavy hook and payload\n",
        f"D = {spec.distance:g} m, l1 = {spec.rope_length:g} m, l2 = {spec.rigging_length:g} m,"
        f" m2/m1 = {spec.mass_ratio:g}, vmax = {spec.max_speed:g} m/s, a_max = "
        f"{spec.max_acceleration:g} m/s^2; natural frequencies {w1:.4f} and {w2:.4f} rad/s. "
        "Residual sway: the largest angle of the free swing after the move, linear model by "
        "exact modal propagation, nonlinear Lagrange model by CVODES.\n",
        "| move | time (s) | vs optimum (%) | hook lin. (deg) | payload lin. (deg) | "
        "hook nonlin. (deg) | payload nonlin. (deg) |",
        "|---|---|---|---|---|---|---|",
        f"| optimum ({data['status']}, certified {data['certified']}) | "
        f"{data['final_time_s']:.6f} | 0 | {data['residual_sway_hook_deg']:.2e} | "
        f"{data['residual_sway_payload_deg']:.2e} | "
        f"{data['residual_sway_hook_nonlinear_deg']:.3g} | "
        f"{data['residual_sway_payload_nonlinear_deg']:.3g} |",
    ]
    for name, row in data["baselines"].items():
        if not row["available"]:
            lines.append(f"| {name} | unavailable | - | - | - | - | - |")
            continue
        penalty = row["penalty_percent"]
        lines.append(
            f"| {name} | {row['time_s']:.6f} | "
            f"{'-' if penalty is None else f'{penalty:+.2f}'} | "
            f"{row['residual_sway_hook_deg']:.3g} | {row['residual_sway_payload_deg']:.3g} | "
            f"{row['residual_sway_hook_nonlinear_deg']:.3g} | "
            f"{row['residual_sway_payload_nonlinear_deg']:.3g} |")
    return "\n".join(lines) + "\n"
