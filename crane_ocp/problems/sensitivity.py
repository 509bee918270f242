"""Deprecated alias of :mod:`crane_ocp.models.sensitivity` (a name imported here warns)."""

from crane_ocp import deprecation
from crane_ocp.models import sensitivity as _new

__getattr__ = deprecation.forward_names(__name__, _new)
