"""Deprecated alias of :mod:`crane_ocp.studies.robustness` (a name imported here warns)."""

from crane_ocp import deprecation
from crane_ocp.studies import robustness as _new

__getattr__ = deprecation.forward_names(__name__, _new)
