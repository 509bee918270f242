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
