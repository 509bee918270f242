"""Deprecated private alias of :mod:`crane_ocp.problems.models` (the same cached functions,
so the same model objects); import that module instead."""

from crane_ocp.problems.models import crane, hoisting, nonlinear, pendulum, spherical

__all__ = ["pendulum", "nonlinear", "hoisting", "crane", "spherical"]
