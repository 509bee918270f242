"""Time-optimal rest-to-rest transfers with a constant rope, and robust to the rope length.

The problem, its family, solver and result are in
:mod:`crane_ocp.problems.transfer.constant_rope`; this package re-exports them. The hoisting
names that once lived here are deprecated aliases of :mod:`crane_ocp.problems.hoisting` and
:mod:`crane_ocp.problems.hoisting_acceleration` (resolved on first use; those modules import
:mod:`~crane_ocp.problems.transfer.constant_rope`, never this facade).
"""

from __future__ import annotations

import warnings
from typing import Any

from crane_ocp.problems.transfer.constant_rope import (
    MAX_RETRY_INTERVALS,
    RETRY_SECONDS,
    ROBUST_STATES,
    TransferFamily,
    TransferResult,
    TransferSolver,
    TransferSpec,
    robust_pendulum,
    sensitivity_model,
    solve_transfer,
    structure_sequence,
    transfer_problem,
)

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

# ------------------------------------------------- deprecated aliases of the hoisting names
_MOVED = {
    "HoistingTransferResult": "crane_ocp.problems.hoisting",
    "HoistingTransferSolver": "crane_ocp.problems.hoisting",
    "hoisting_transfer_problem": "crane_ocp.problems.hoisting",
    "solve_hoisting_transfer": "crane_ocp.problems.hoisting",
    "HoistingAccelerationResult": "crane_ocp.problems.hoisting_acceleration",
    "hoisting_acceleration": "crane_ocp.problems.hoisting_acceleration",
}


def __getattr__(name: str) -> Any:
    """The hoisting names that moved out of this module, with a :class:`DeprecationWarning`."""
    if name not in _MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(f"crane_ocp.problems.transfer.{name} moved to {_MOVED[name]}.{name}",
                  DeprecationWarning, stacklevel=2)
    from crane_ocp.problems import hoisting, hoisting_acceleration

    return getattr(hoisting_acceleration if "acceleration" in _MOVED[name] else hoisting, name)
