"""The models of the ready-made problems, built once per process.

One mechanism for every problem module: each constructor is cached here with
:func:`functools.cache` (one model each, keyed by nothing but its own arguments), so every
problem of one kind states its NLP with the *same* model object (and the same symbols), which
is what lets a built NLP serve later problems without a rebuild.
"""

from __future__ import annotations

import functools

from crane_ocp.models import (
    hoisting_pendulum,
    linear_pendulum,
    nonlinear_pendulum,
    overhead_crane,
    spherical_crane,
)

__all__ = ["pendulum", "nonlinear", "hoisting", "crane", "spherical"]


#: :func:`~crane_ocp.models.linear_pendulum` (Hong et al. eq. (1)), built once.
pendulum = functools.cache(linear_pendulum)
#: :func:`~crane_ocp.models.nonlinear_pendulum`, built once.
nonlinear = functools.cache(nonlinear_pendulum)
#: :func:`~crane_ocp.models.hoisting_pendulum` (eq. (25)), built once per form (its
#: ``nonlinear`` flag: ``g sin(phi)``, ``x'' cos(phi)`` instead of eq. (25)).
hoisting = functools.cache(hoisting_pendulum)
#: :func:`~crane_ocp.models.overhead_crane` (Ban et al. eq. (16)), built once.
crane = functools.cache(overhead_crane)
#: :func:`~crane_ocp.models.spherical_crane`, built once.
spherical = functools.cache(spherical_crane)
