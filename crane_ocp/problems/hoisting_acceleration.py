"""Hong et al.'s hoisting case: accelerate to full speed while the rope changes length.

The trolley accelerates from rest to ``max_speed`` while the rope shortens (or lengthens) at a
constant hoist speed; :func:`hoisting_acceleration` solves the time-optimal acceleration on
the exact time-varying model (25) beside the double-stage pattern of
:class:`~crane_ocp.patterns.DoubleStage`. :class:`HoistingAccelerationSpec` validates the
inputs once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.errors import (
    InfeasibleProblemError,
    InvalidParameterError,
    ValidityError,
    require_choice,
    require_integer,
    require_positive,
)
from crane_ocp.models import GRAVITY
from crane_ocp.patterns import DoubleStage
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems import models, pipeline
from crane_ocp.problems.acceleration import MODES
from crane_ocp.problems.moves import hoisting_end, input_profile
from crane_ocp.problems.pipeline import Family, Run
from crane_ocp.results import RefinedResult, certificate_dict, spec_entries
from crane_ocp.simulate import PiecewiseConstant
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement
from crane_ocp.transcription import CVODES, RK4, Method, MultipleShooting

__all__ = ["MODES", "HoistingAccelerationSpec", "HoistingAccelerationResult",
           "hoisting_acceleration"]

@dataclass(frozen=True)
class HoistingAccelerationSpec:
    """The acceleration while hoisting, validated once (SI units).

    Attributes
    ----------
    initial_rope_length, final_rope_length : float
        Rope lengths at the start and the end of the hoist (m), > 0 and different.
    hoist_speed : float
        ``|l'|`` (m/s), > 0, constant from the start.
    max_speed, max_acceleration, gravity : float
        Target trolley speed (m/s), ``a_max`` (m/s^2) and g (m/s^2), > 0; reaching
        ``max_speed`` must take less than the hoist.
    mode : {"bang-bang", "bang-off-bang"}
        ``|u| <= a_max`` or ``0 <= u <= a_max``.

    Raises
    ------
    InvalidParameterError
        A value that is not a finite number > 0, equal rope lengths, an unknown mode.
    InfeasibleProblemError
        ``max_speed / max_acceleration`` not less than the hoisting time.
    """

    initial_rope_length: float = 20.0
    final_rope_length: float = 7.0
    hoist_speed: float = 1.0
    max_speed: float = 3.0
    max_acceleration: float = 1.0
    mode: str = "bang-bang"
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        l0 = require_positive("initial_rope_length", self.initial_rope_length)
        l1 = require_positive("final_rope_length", self.final_rope_length)
        if l0 == l1:
            raise InvalidParameterError("final_rope_length",
                                        "must differ from initial_rope_length", l1)
        for name, value in (("initial_rope_length", l0), ("final_rope_length", l1)):
            object.__setattr__(self, name, value)
        for name in ("hoist_speed", "max_speed", "max_acceleration", "gravity"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        require_choice("mode", self.mode, MODES)
        v, a = self.max_speed, self.max_acceleration
        if v / a >= self.hoist_time:
            raise InfeasibleProblemError(
                "max_speed", f"reaching it takes at least max_speed / max_acceleration = "
                f"{v / a:g} s, not less than the hoisting time {self.hoist_time:g} s", v)

    @property
    def hoist_time(self) -> float:
        """Duration of the hoist ``|l1 - l0| / |l'|`` (s)."""
        return abs(self.final_rope_length - self.initial_rope_length) / self.hoist_speed

    @property
    def rope_rate(self) -> float:
        """The signed rope speed ``l'`` (m/s)."""
        return math.copysign(self.hoist_speed, self.final_rope_length - self.initial_rope_length)


@dataclass(frozen=True)
class HoistingAccelerationResult(RefinedResult):
    """Accelerating to ``max_speed`` while the rope shortens (or lengthens) at constant speed.

    Attributes
    ----------
    initial_rope_length, final_rope_length, hoist_speed : float
        Rope lengths at the start and the end of the hoist (m), ``|l'|`` (m/s).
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
    def switch_times(self) -> tuple[float, ...]:
        """Times (s) at which the refined trolley acceleration changes level, else ``()``."""
        structure = self.structure
        return () if structure is None else structure.input_switch_times("acceleration")

    @property
    def profile(self) -> PiecewiseConstant:
        """The optimal trolley acceleration (m/s^2) as merged constant arcs."""
        return input_profile(self.solution)

    def _payload(self) -> dict[str, Any]:
        """Its entries in :meth:`as_dict` (beside success, status, certified)."""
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
            **spec_entries(self.spec),
            "optimal_acceleration_time_s": self.final_time,
            "switch_times_s": list(self.switch_times),
            "residual_sway_deg": math.degrees(self.residual_sway),
            "residual_sway_nonlinear_deg": math.degrees(self.residual_sway_nonlinear),
            "certificate": certificate_dict(self.refinement),
            "double_stage": pattern,
        }

    @property
    def spec(self) -> HoistingAccelerationSpec:
        """The inputs as a :class:`HoistingAccelerationSpec`."""
        return HoistingAccelerationSpec(**_fields(self))


class HoistingAccelerationFamily(Family[HoistingAccelerationSpec, HoistingAccelerationResult]):
    """Hong's hoisting case as a :class:`~crane_ocp.problems.pipeline.Family`: RK4 on model
    (25) for the grid, CVODES at 1e-13 for the refinement, beside the double-stage pattern.

    Parameters
    ----------
    spec : HoistingAccelerationSpec
        The move the grid NLP is built for (its horizon is the hoist's).
    """

    def __init__(self, spec: HoistingAccelerationSpec) -> None:
        self.spec = spec

    def formulate(self, spec: HoistingAccelerationSpec, intervals: int) -> Problem:
        v, a, g = spec.max_speed, spec.max_acceleration, spec.gravity
        duration = spec.hoist_time
        omega = math.sqrt(g / max(spec.initial_rope_length, spec.final_rope_length))
        guess = min(v / a + math.pi / omega, 0.95 * duration)
        lower = -a if spec.mode == "bang-bang" else 0.0
        stage = Stage(duration=FreeTime(guess, lower=0.0, upper=duration), intervals=intervals,
                      input_bounds={"acceleration": (lower, a)},
                      fixed_inputs={"hoist_acceleration": 0.0},
                      state_bounds={"speed": (0.0, v)}, name="accelerate while hoisting")
        return Problem(
            models.hoisting(), [stage],
            initial_state={"position": 0.0, "speed": 0.0, "rope_length": spec.initial_rope_length,
                           "rope_speed": spec.rope_rate, "sway_angle": 0.0, "sway_rate": 0.0},
            final_state={"speed": v, "sway_angle": 0.0, "sway_rate": 0.0},
            parameters={"gravity": g})

    def template(self, intervals: int) -> Problem:
        return self.formulate(self.spec, intervals)

    def grid_method(self) -> Method:
        return MultipleShooting(RK4(4))

    def refinement_method(self) -> MultipleShooting:
        return MultipleShooting(CVODES(abstol=1e-13, reltol=1e-13))

    def parameters(self, spec: HoistingAccelerationSpec) -> dict[str, float]:
        return {"gravity": spec.gravity}

    def assemble(self, run: Run[HoistingAccelerationSpec]) -> HoistingAccelerationResult:
        spec, best = run.spec, run.solution
        profile = input_profile(best, rows=2)
        x0 = np.array(best.states[:, 0])
        _, sway = hoisting_end(models.hoisting(), profile, x0, spec.gravity)
        _, sway_nl = hoisting_end(models.hoisting(True), profile, x0, spec.gravity)
        move = _fields(spec)
        try:
            pattern: DoubleStage | None = DoubleStage(
                **{k: v for k, v in move.items() if k != "mode"})
            reason = None
        except ValidityError as error:
            pattern, reason = None, str(error)
        return HoistingAccelerationResult(**move, grid=run.grid, refinement=run.refinement,
                                          residual_sway=sway, residual_sway_nonlinear=sway_nl,
                                          double_stage=pattern, double_stage_reason=reason)


def _fields(source: Any) -> dict[str, Any]:
    """The fields of :class:`HoistingAccelerationSpec` read off ``source`` (spec or result)."""
    return {f.name: getattr(source, f.name)
            for f in dataclasses.fields(HoistingAccelerationSpec)}


def hoisting_acceleration(*, intervals: int = 100, refine_structure: bool = True,
                          **move: Any) -> HoistingAccelerationResult:
    """Time-optimal acceleration on the time-varying model (25) beside Hong's double stage.

    The rope length follows ``l(t) = l0 + b t`` with ``b = -hoist_speed`` when shortening (the
    rope speed is a state fixed at ``b`` from the start and the hoist acceleration held at 0),
    the trolley goes from rest to ``max_speed`` with zero sway angle and rate, ``|u| <= a_max``
    (``"bang-bang"``) or ``0 <= u <= a_max`` (``"bang-off-bang"``), ``0 <= speed <= vmax``, and
    the acceleration must end before the hoist does. The refinement integrates model (25) by
    CVODES. Defaults: Hong et al.'s Table 1 case (20 m -> 7 m at 1 m/s, 3 m/s, 1 m/s^2).

    Parameters
    ----------
    intervals : int
        Control intervals N, >= 2.
    refine_structure : bool
        Refine the switching structure (CVODES at 1e-13).
    **move
        The keywords of :class:`HoistingAccelerationSpec` (``initial_rope_length``,
        ``final_rope_length``, ``hoist_speed``, ``max_speed``, ``max_acceleration``, ``mode``,
        ``gravity``), each by default Hong's case.
    """
    spec = HoistingAccelerationSpec(**move)
    require_integer("intervals", intervals, minimum=2)
    return pipeline.solve(HoistingAccelerationFamily(spec), spec, intervals=intervals,
                          refine_structure=refine_structure)
