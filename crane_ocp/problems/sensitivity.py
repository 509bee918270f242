"""Deprecated alias of :mod:`crane_ocp.models.sensitivity` (a name imported here warns)."""

from __future__ import annotations

import warnings
from typing import Any


def __getattr__(name: str) -> Any:
    """A public name of :mod:`crane_ocp.models.sensitivity`, with a DeprecationWarning."""
    from crane_ocp.models import sensitivity

    if name.startswith("_") or not hasattr(sensitivity, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(f"{__name__} is deprecated: import {name} from {sensitivity.__name__}",
                  DeprecationWarning, stacklevel=2)
    return getattr(sensitivity, name)
