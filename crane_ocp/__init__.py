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
    from crane_ocp.closed_loop import ClosedLoopResult, ClosedLoopSpec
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
    from crane_ocp.planner import AccelerationPlanner, Plan, Planner, TransferPlanner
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
    from crane_ocp.studies.ban_simulation import simulate_ban
    from crane_ocp.studies.robustness import RobustnessResult, RobustnessSpec, robustness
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

#: Where every public name lives, by module below ``crane_ocp``: ``import crane_ocp`` loads
#: nothing heavy, and a name's module is imported the first time the name is used (plots and
#: ready-made problems included), so the start-up costs little beyond CasADi itself. The
#: names are those of the ``TYPE_CHECKING`` imports above and of ``__all__``
#: (``tests/test_package.py``).
_EXPORTS_BY_MODULE: dict[str, str] = {
    "baselines": "input_shaper sensitivity_curve transfer_baselines",
    "closed_loop": "ClosedLoopResult ClosedLoopSpec",
    "errors": "CraneOCPError InfeasibleProblemError InvalidParameterError SolverFailedError "
              "ValidityError",
    "lyapunov": "lyapunov_function lyapunov_rate motor_constraints motor_path_constraints",
    "models": "GRAVITY Model Parameter Symbol custom_model double_pendulum hoisting_pendulum "
              "linear_pendulum natural_frequencies nonlinear_pendulum overhead_crane "
              "spherical_crane",
    "patterns": "BangBang BangOffBang DoubleStage SteppedFirst SteppedSecond Trapezoidal "
                "VelocityPattern bang_bang_angles bang_off_bang_angles",
    "planner": "AccelerationPlanner Plan Planner TransferPlanner",
    "problem": "CostSum DurationSum FreeTime Lagrange Mayer MinimumTime PathConstraint Problem "
               "Stage",
    "problems.acceleration": "AccelerationResult AccelerationSolver acceleration_problem "
                             "solve_acceleration",
    "problems.crane3d": "Crane3DComparison Crane3DResult Crane3DSolver compare_crane3d "
                        "pendulum_link solve_crane3d",
    "problems.double_pendulum": "DoublePendulumResult DoublePendulumSpec solve_double_pendulum",
    "problems.drive": "JerkLimitedResult JerkSpec s_curve solve_jerk_limited",
    "problems.hoisting": "HoistingTransferResult solve_hoisting_transfer",
    "problems.hoisting_acceleration": "HoistingAccelerationResult hoisting_acceleration",
    "problems.sampling": "SampledPlan sample_plan",
    "problems.scene": "HoistLimits Obstacle Scene SceneResult TrolleyLimits load_scene "
                      "scene_from_dict solve_scene",
    "problems.transfer": "TransferResult TransferSolver solve_transfer transfer_problem",
    "simulate": "PiecewiseConstant PiecewisePolynomial Trajectory propagate_linear_pendulum "
                "residual_sway simulate",
    "solution": "Solution SolverStatus",
    "structure": "Certificate Refinement Structure detect_structure refine",
    "studies.ban_simulation": "simulate_ban",
    "studies.robustness": "RobustnessResult RobustnessSpec robustness",
    "sweep": "SweepResult SweepSettings sweep",
    "transcription": "CVODES RK4 DirectCollocation Exact Guess Method MultipleShooting "
                     "SolverOptions TranscribedProblem build solve"}
_EXPORTS: dict[str, str] = {name: f"crane_ocp.{module}" for module, names in
                             _EXPORTS_BY_MODULE.items() for name in names.split()}

__version__ = "0.1.0"

__all__ = ["input_shaper", "sensitivity_curve", "transfer_baselines", "ClosedLoopResult",
           "ClosedLoopSpec", "CraneOCPError",
           "InfeasibleProblemError", "InvalidParameterError", "SolverFailedError", "ValidityError",
           "lyapunov_function", "lyapunov_rate", "motor_constraints", "motor_path_constraints",
           "GRAVITY", "Model", "Parameter", "Symbol", "custom_model", "double_pendulum",
           "hoisting_pendulum", "linear_pendulum", "natural_frequencies", "nonlinear_pendulum",
           "overhead_crane", "spherical_crane", "BangBang", "BangOffBang", "DoubleStage",
           "SteppedFirst", "SteppedSecond", "Trapezoidal", "VelocityPattern", "bang_bang_angles",
           "bang_off_bang_angles", "AccelerationPlanner", "Plan", "Planner", "TransferPlanner",
           "CostSum", "DurationSum", "FreeTime", "Lagrange", "Mayer",
           "MinimumTime", "PathConstraint", "Problem", "Stage", "AccelerationResult",
           "AccelerationSolver", "acceleration_problem", "solve_acceleration", "simulate_ban",
           "Crane3DComparison", "Crane3DResult", "Crane3DSolver", "compare_crane3d",
           "pendulum_link", "solve_crane3d", "DoublePendulumResult", "DoublePendulumSpec",
           "solve_double_pendulum", "JerkLimitedResult", "JerkSpec", "s_curve",
           "solve_jerk_limited", "HoistingTransferResult", "solve_hoisting_transfer",
           "HoistingAccelerationResult", "hoisting_acceleration", "RobustnessResult",
           "RobustnessSpec", "robustness", "SampledPlan", "sample_plan", "HoistLimits", "Obstacle",
           "Scene", "SceneResult", "TrolleyLimits", "load_scene", "scene_from_dict", "solve_scene",
           "TransferResult", "TransferSolver", "solve_transfer", "transfer_problem",
           "PiecewiseConstant", "PiecewisePolynomial", "Trajectory", "propagate_linear_pendulum",
           "residual_sway", "simulate", "Solution", "SolverStatus", "Certificate", "Refinement",
           "Structure", "detect_structure", "refine", "SweepResult", "SweepSettings", "sweep",
           "CVODES", "RK4", "DirectCollocation", "Exact", "Guess", "Method", "MultipleShooting",
           "SolverOptions", "TranscribedProblem", "build", "solve"]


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
