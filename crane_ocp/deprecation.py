"""Deprecated aliases of moved modules: the old module forwards every public name of the new
one, with a :class:`DeprecationWarning` naming the new place."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from types import ModuleType
from typing import Any

__all__ = ["forward_names"]


def forward_names(old: str, new: ModuleType) -> Callable[[str], Any]:
    """The module ``__getattr__`` of the old path ``old``: a public name of ``new`` with a
    :class:`DeprecationWarning`, :class:`AttributeError` for any other name.

    Parameters
    ----------
    old : str
        Dotted name of the old module (its ``__name__``).
    new : module
        The module the names moved to.
    """

    def __getattr__(name: str) -> Any:
        if name.startswith("_") or not hasattr(new, name):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warnings.warn(f"{old} is deprecated: import {name} from {new.__name__}",
                      DeprecationWarning, stacklevel=2)
        return getattr(new, name)

    return __getattr__
