"""Deprecated alias of :mod:`crane_ocp.studies.robustness` (a name imported here warns)."""

from __future__ import annotations

import warnings
from typing import Any


def __getattr__(name: str) -> Any:
    """A public name of :mod:`crane_ocp.studies.robustness`, with a DeprecationWarning."""
    from crane_ocp.studies import robustness

    if name.startswith("_") or not hasattr(robustness, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(f"{__name__} is deprecated: import {name} from {robustness.__name__}",
                  DeprecationWarning, stacklevel=2)
    return getattr(robustness, name)
