"""crane_ocp: time-optimal, sway-free motion of overhead and container cranes."""

from crane_ocp.errors import (
    CraneOCPError,
    InfeasibleProblemError,
    InvalidParameterError,
    SolverFailedError,
    ValidityError,
)
from crane_ocp.models import (
    GRAVITY,
    Model,
    Parameter,
    Symbol,
    custom_model,
    hoisting_pendulum,
    linear_pendulum,
    nonlinear_pendulum,
    overhead_crane,
)

__version__ = "0.1.0"

__all__ = [
    "GRAVITY",
    "CraneOCPError",
    "InfeasibleProblemError",
    "InvalidParameterError",
    "Model",
    "Parameter",
    "SolverFailedError",
    "Symbol",
    "ValidityError",
    "custom_model",
    "hoisting_pendulum",
    "linear_pendulum",
    "nonlinear_pendulum",
    "overhead_crane",
]
