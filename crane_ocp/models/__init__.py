"""Symbolic crane dynamics: one object serves the optimiser and the simulator.

A :class:`Model` holds CasADi SX column vectors of states ``x``, inputs ``u`` and
parameters ``p``, the right-hand side ``rhs = f(x, u, p)`` of ``x' = f(x, u, p)``,
and names, units and descriptions of every symbol. Parameters stay symbolic, so one
problem built on a model serves many rope lengths.

Ready-made models
-----------------
:func:`linear_pendulum`
    Hong et al. (1997) eq. (1)/(7): ``phi'' + (g/l) phi = -x''/l``.
:func:`nonlinear_pendulum`
    ``l phi'' + g sin(phi) = -x'' cos(phi)`` (fixed rope length).
:func:`hoisting_pendulum`
    Hong et al. eq. (25): ``l phi'' + 2 l' phi' + g phi = -u`` with rope length and rope
    speed as states and the hoist acceleration as a second input.
:func:`overhead_crane`
    Ban et al. (2005) eq. (16): 10 states, 3 motor voltages.
:func:`spherical_crane`
    The same drives with a fully nonlinear spherical pendulum.
:func:`custom_model`
    A user's model from names and a function ``f(x, u, p)``.

One module per model family: :mod:`~crane_ocp.models.base` (the :class:`Model` object),
:mod:`~crane_ocp.models.pendulum`, :mod:`~crane_ocp.models.crane3d`,
:mod:`~crane_ocp.models.sensitivity` (a model augmented with ``dx/dp``). A new crane model is
one new module here.
"""

from crane_ocp.models.base import GRAVITY, Model, Parameter, Symbol, custom_model
from crane_ocp.models.crane3d import (
    OVERHEAD_CRANE_PARAMETERS,
    OVERHEAD_CRANE_STATES,
    overhead_crane,
    spherical_crane,
)
from crane_ocp.models.double_pendulum import double_pendulum, natural_frequencies
from crane_ocp.models.pendulum import hoisting_pendulum, linear_pendulum, nonlinear_pendulum
from crane_ocp.models.sensitivity import robust_pendulum, sensitivity_model

__all__ = ["Symbol", "Parameter", "Model", "linear_pendulum", "nonlinear_pendulum",
           "hoisting_pendulum", "overhead_crane", "spherical_crane", "custom_model", "GRAVITY",
           "OVERHEAD_CRANE_PARAMETERS", "OVERHEAD_CRANE_STATES", "double_pendulum",
           "natural_frequencies", "sensitivity_model", "robust_pendulum"]
