"""crane_ocp: time-optimal, sway-free motion of overhead and container cranes.

Data flows one way: a :mod:`model <crane_ocp.models>` (symbolic dynamics) goes into a
:mod:`problem <crane_ocp.problem>` (stages, bounds, costs), a :mod:`method
<crane_ocp.transcription>` turns it into an NLP, solving gives an immutable
:mod:`solution <crane_ocp.solution>`, and :mod:`structure <crane_ocp.structure>` refines and
certifies its switching structure. :mod:`patterns <crane_ocp.patterns>` holds the closed forms
of Hong et al. (1997); :mod:`lyapunov <crane_ocp.lyapunov>` the motor constraints of Ban et al.
(2005); :mod:`crane_ocp.problems` ready-made problems. Plots live in :mod:`crane_ocp.plots`
(imported on demand).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names for type checkers and editors; at run time they load on use
    from crane_ocp.baselines import (
        input_shaper,
        sensitivity_curve,
        transfer_baselines,
    )
    from crane_ocp.errors import (
        CraneOCPError,
        InfeasibleProblemError,
        InvalidParameterError,
        SolverFailedError,
        ValidityError,
    )
    from crane_ocp.lyapunov import (
        lyapunov_function,
        lyapunov_rate,
        motor_constraints,
        motor_path_constraints,
    )
    from crane_ocp.models import (
        GRAVITY,
        Model,
        Parameter,
        Symbol,
        custom_model,
        double_pendulum,
        hoisting_pendulum,
        linear_pendulum,
        natural_frequencies,
        nonlinear_pendulum,
        overhead_crane,
        spherical_crane,
    )
    from crane_ocp.patterns import (
        BangBang,
        BangOffBang,
        DoubleStage,
        SteppedFirst,
        SteppedSecond,
        Trapezoidal,
        VelocityPattern,
        bang_bang_angles,
        bang_off_bang_angles,
    )
    from crane_ocp.problem import (
        CostSum,
        DurationSum,
        FreeTime,
        Lagrange,
        Mayer,
        MinimumTime,
        PathConstraint,
        Problem,
        Stage,
    )
    from crane_ocp.problems.acceleration import (
        AccelerationResult,
        AccelerationSolver,
        acceleration_problem,
        solve_acceleration,
    )
    from crane_ocp.problems.ban_simulation import simulate_ban
    from crane_ocp.problems.crane3d import (
        Crane3DComparison,
        Crane3DResult,
        Crane3DSolver,
        compare_crane3d,
        pendulum_link,
        solve_crane3d,
    )
    from crane_ocp.problems.double_pendulum import (
        DoublePendulumResult,
        DoublePendulumSpec,
        solve_double_pendulum,
    )
    from crane_ocp.problems.drive import JerkLimitedResult, JerkSpec, s_curve, solve_jerk_limited
    from crane_ocp.problems.hoisting import HoistingTransferResult, solve_hoisting_transfer
    from crane_ocp.problems.hoisting_acceleration import (
        HoistingAccelerationResult,
        hoisting_acceleration,
    )
    from crane_ocp.problems.robustness import RobustnessResult, RobustnessSpec, robustness
    from crane_ocp.problems.sampling import SampledPlan, sample_plan
    from crane_ocp.problems.scene import (
        HoistLimits,
        Obstacle,
        Scene,
        SceneResult,
        TrolleyLimits,
        load_scene,
        scene_from_dict,
        solve_scene,
    )
    from crane_ocp.problems.transfer import (
        TransferResult,
        TransferSolver,
        solve_transfer,
        transfer_problem,
    )
    from crane_ocp.simulate import (
        PiecewiseConstant,
        PiecewisePolynomial,
        Trajectory,
        propagate_linear_pendulum,
        residual_sway,
        simulate,
    )
    from crane_ocp.solution import Solution, SolverStatus
    from crane_ocp.structure import Certificate, Refinement, Structure, detect_structure, refine
    from crane_ocp.sweep import SweepResult, SweepSettings, sweep
    from crane_ocp.transcription import (
        CVODES,
        RK4,
        DirectCollocation,
        Exact,
        Guess,
        Method,
        MultipleShooting,
        SolverOptions,
        TranscribedProblem,
        build,
        solve,
    )

#: Where every public name lives: ``import crane_ocp`` loads nothing heavy, and a name's
#: module is imported the first time the name is used (plots and ready-made problems
#: included), so the start-up costs little beyond CasADi itself.
_EXPORTS: dict[str, str] = {
    "input_shaper": "crane_ocp.baselines",
    "sensitivity_curve": "crane_ocp.baselines",
    "transfer_baselines": "crane_ocp.baselines",
    "CraneOCPError": "crane_ocp.errors",
    "InfeasibleProblemError": "crane_ocp.errors",
    "InvalidParameterError": "crane_ocp.errors",
    "SolverFailedError": "crane_ocp.errors",
    "ValidityError": "crane_ocp.errors",
    "lyapunov_function": "crane_ocp.lyapunov",
    "lyapunov_rate": "crane_ocp.lyapunov",
    "motor_constraints": "crane_ocp.lyapunov",
    "motor_path_constraints": "crane_ocp.lyapunov",
    "GRAVITY": "crane_ocp.models",
    "Model": "crane_ocp.models",
    "Parameter": "crane_ocp.models",
    "Symbol": "crane_ocp.models",
    "custom_model": "crane_ocp.models",
    "double_pendulum": "crane_ocp.models",
    "hoisting_pendulum": "crane_ocp.models",
    "linear_pendulum": "crane_ocp.models",
    "natural_frequencies": "crane_ocp.models",
    "nonlinear_pendulum": "crane_ocp.models",
    "overhead_crane": "crane_ocp.models",
    "spherical_crane": "crane_ocp.models",
    "BangBang": "crane_ocp.patterns",
    "BangOffBang": "crane_ocp.patterns",
    "DoubleStage": "crane_ocp.patterns",
    "SteppedFirst": "crane_ocp.patterns",
    "SteppedSecond": "crane_ocp.patterns",
    "Trapezoidal": "crane_ocp.patterns",
    "VelocityPattern": "crane_ocp.patterns",
    "bang_bang_angles": "crane_ocp.patterns",
    "bang_off_bang_angles": "crane_ocp.patterns",
    "CostSum": "crane_ocp.problem",
    "DurationSum": "crane_ocp.problem",
    "FreeTime": "crane_ocp.problem",
    "Lagrange": "crane_ocp.problem",
    "Mayer": "crane_ocp.problem",
    "MinimumTime": "crane_ocp.problem",
    "PathConstraint": "crane_ocp.problem",
    "Problem": "crane_ocp.problem",
    "Stage": "crane_ocp.problem",
    "AccelerationResult": "crane_ocp.problems.acceleration",
    "AccelerationSolver": "crane_ocp.problems.acceleration",
    "acceleration_problem": "crane_ocp.problems.acceleration",
    "solve_acceleration": "crane_ocp.problems.acceleration",
    "simulate_ban": "crane_ocp.problems.ban_simulation",
    "Crane3DComparison": "crane_ocp.problems.crane3d",
    "Crane3DResult": "crane_ocp.problems.crane3d",
    "Crane3DSolver": "crane_ocp.problems.crane3d",
    "compare_crane3d": "crane_ocp.problems.crane3d",
    "pendulum_link": "crane_ocp.problems.crane3d",
    "solve_crane3d": "crane_ocp.problems.crane3d",
    "DoublePendulumResult": "crane_ocp.problems.double_pendulum",
    "DoublePendulumSpec": "crane_ocp.problems.double_pendulum",
    "solve_double_pendulum": "crane_ocp.problems.double_pendulum",
    "JerkLimitedResult": "crane_ocp.problems.drive",
    "JerkSpec": "crane_ocp.problems.drive",
    "s_curve": "crane_ocp.problems.drive",
    "solve_jerk_limited": "crane_ocp.problems.drive",
    "HoistingTransferResult": "crane_ocp.problems.hoisting",
    "solve_hoisting_transfer": "crane_ocp.problems.hoisting",
    "HoistingAccelerationResult": "crane_ocp.problems.hoisting_acceleration",
    "hoisting_acceleration": "crane_ocp.problems.hoisting_acceleration",
    "RobustnessResult": "crane_ocp.problems.robustness",
    "RobustnessSpec": "crane_ocp.problems.robustness",
    "robustness": "crane_ocp.problems.robustness",
    "SampledPlan": "crane_ocp.problems.sampling",
    "sample_plan": "crane_ocp.problems.sampling",
    "HoistLimits": "crane_ocp.problems.scene",
    "Obstacle": "crane_ocp.problems.scene",
    "Scene": "crane_ocp.problems.scene",
    "SceneResult": "crane_ocp.problems.scene",
    "TrolleyLimits": "crane_ocp.problems.scene",
    "load_scene": "crane_ocp.problems.scene",
    "scene_from_dict": "crane_ocp.problems.scene",
    "solve_scene": "crane_ocp.problems.scene",
    "TransferResult": "crane_ocp.problems.transfer",
    "TransferSolver": "crane_ocp.problems.transfer",
    "solve_transfer": "crane_ocp.problems.transfer",
    "transfer_problem": "crane_ocp.problems.transfer",
    "PiecewiseConstant": "crane_ocp.simulate",
    "PiecewisePolynomial": "crane_ocp.simulate",
    "Trajectory": "crane_ocp.simulate",
    "propagate_linear_pendulum": "crane_ocp.simulate",
    "residual_sway": "crane_ocp.simulate",
    "simulate": "crane_ocp.simulate",
    "Solution": "crane_ocp.solution",
    "SolverStatus": "crane_ocp.solution",
    "Certificate": "crane_ocp.structure",
    "Refinement": "crane_ocp.structure",
    "Structure": "crane_ocp.structure",
    "detect_structure": "crane_ocp.structure",
    "refine": "crane_ocp.structure",
    "SweepResult": "crane_ocp.sweep",
    "SweepSettings": "crane_ocp.sweep",
    "sweep": "crane_ocp.sweep",
    "CVODES": "crane_ocp.transcription",
    "RK4": "crane_ocp.transcription",
    "DirectCollocation": "crane_ocp.transcription",
    "Exact": "crane_ocp.transcription",
    "Guess": "crane_ocp.transcription",
    "Method": "crane_ocp.transcription",
    "MultipleShooting": "crane_ocp.transcription",
    "SolverOptions": "crane_ocp.transcription",
    "TranscribedProblem": "crane_ocp.transcription",
    "build": "crane_ocp.transcription",
    "solve": "crane_ocp.transcription",
}

__version__ = "0.1.0"

__all__ = [
    "CVODES",
    "GRAVITY",
    "RK4",
    "AccelerationResult",
    "AccelerationSolver",
    "BangBang",
    "BangOffBang",
    "Certificate",
    "Crane3DComparison",
    "Crane3DResult",
    "Crane3DSolver",
    "CraneOCPError",
    "DoubleStage",
    "Exact",
    "FreeTime",
    "Guess",
    "HoistingAccelerationResult",
    "HoistingTransferResult",
    "InfeasibleProblemError",
    "InvalidParameterError",
    "Lagrange",
    "Mayer",
    "MinimumTime",
    "Model",
    "MultipleShooting",
    "DirectCollocation",
    "Method",
    "Parameter",
    "PathConstraint",
    "CostSum",
    "DurationSum",
    "PiecewiseConstant",
    "PiecewisePolynomial",
    "Problem",
    "Refinement",
    "Solution",
    "SolverFailedError",
    "SolverOptions",
    "SolverStatus",
    "Stage",
    "SteppedFirst",
    "SteppedSecond",
    "Structure",
    "SweepResult",
    "SweepSettings",
    "Symbol",
    "Trajectory",
    "TranscribedProblem",
    "TransferResult",
    "TransferSolver",
    "Trapezoidal",
    "ValidityError",
    "VelocityPattern",
    "acceleration_problem",
    "bang_bang_angles",
    "bang_off_bang_angles",
    "build",
    "compare_crane3d",
    "custom_model",
    "detect_structure",
    "hoisting_acceleration",
    "hoisting_pendulum",
    "input_shaper",
    "linear_pendulum",
    "lyapunov_function",
    "lyapunov_rate",
    "motor_constraints",
    "motor_path_constraints",
    "nonlinear_pendulum",
    "overhead_crane",
    "pendulum_link",
    "propagate_linear_pendulum",
    "refine",
    "residual_sway",
    "sensitivity_curve",
    "simulate",
    "simulate_ban",
    "solve",
    "solve_acceleration",
    "solve_crane3d",
    "solve_hoisting_transfer",
    "solve_transfer",
    "spherical_crane",
    "sweep",
    "transfer_baselines",
    "transfer_problem",
    # container-terminal moves (issue 12)
    "double_pendulum",
    "natural_frequencies",
    "DoublePendulumSpec",
    "DoublePendulumResult",
    "solve_double_pendulum",
    "Scene",
    "TrolleyLimits",
    "HoistLimits",
    "Obstacle",
    "SceneResult",
    "load_scene",
    "scene_from_dict",
    "solve_scene",
    # drive-ready motion (issue 11)
    "JerkSpec",
    "JerkLimitedResult",
    "solve_jerk_limited",
    "s_curve",
    "SampledPlan",
    "sample_plan",
    "RobustnessSpec",
    "RobustnessResult",
    "robustness",
]


def __getattr__(name: str) -> Any:
    """Import the module of a public name on first use (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        if not name.startswith("_") and importlib.util.find_spec(f"crane_ocp.{name}"):
            return importlib.import_module(f"crane_ocp.{name}")  # a subpackage or module
        raise AttributeError(f"module 'crane_ocp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


class _Package(types.ModuleType):
    """``crane_ocp`` itself: a public function named like its module (``simulate``,
    ``sweep``) stays the function when that module has been imported (Python sets the
    submodule as an attribute of the package on import)."""

    def __getattribute__(self, name: str) -> Any:
        value = super().__getattribute__(name)
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == value.__name__:
            return getattr(value, name)
        return value


sys.modules[__name__].__class__ = _Package
