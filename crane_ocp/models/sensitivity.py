"""Sensitivity models: a model augmented with ``dx/dp`` for one parameter.

:func:`robust_pendulum` is the model of the rope-length-robust transfer
(:func:`crane_ocp.problems.transfer.transfer_problem` with ``robust=True``), whose end has zero
``d(sway)/d(rope length)`` too: the analogue of ZVD for a time-optimal move.
"""

from __future__ import annotations

import functools

import casadi as ca

from crane_ocp.models.base import Model, Symbol, custom_model
from crane_ocp.models.pendulum import linear_pendulum

__all__ = ["ROBUST_STATES", "sensitivity_model", "robust_pendulum"]

#: Sensitivity states that the robust transfer brings to zero.
ROBUST_STATES = ("sway_angle_sensitivity", "sway_rate_sensitivity")


def sensitivity_model(model: Model, parameter: str, *, name: str | None = None) -> Model:
    """``model`` augmented with the sensitivities of all its states to one parameter.

    For ``x' = f(x, u, p)`` the sensitivity ``S = dx/dp_i`` obeys
    ``S' = (df/dx) S + df/dp_i`` with ``S(0) = 0`` when the initial state does not depend on
    ``p_i``. The new states are called ``<state>_sensitivity`` with unit
    ``<state unit>/<parameter unit>``; inputs and parameters are unchanged. A model that is
    linear in ``(x, u)`` stays linear (its Jacobians depend on ``p`` only), so
    :class:`~crane_ocp.transcription.Exact` still applies.

    Parameters
    ----------
    model : Model
        The model to augment.
    parameter : str
        Name of the parameter (e.g. ``"rope_length"``).
    name : str, optional
        Name of the new model.

    Returns
    -------
    Model
        ``2 nx`` states.
    """
    index = model.parameter_index(parameter)
    unit = model.parameters[index].unit
    x, u, p = model.x, model.u, model.p
    sensitivity = ca.SX.sym("S", model.nx)
    rate = ca.mtimes(ca.jacobian(model.rhs, x), sensitivity) + ca.jacobian(model.rhs, p[index])
    augmented = ca.Function("augmented", [x, sensitivity, u, p], [ca.vertcat(model.rhs, rate)])
    states = [*model.states, *(
        Symbol(f"{s.name}_sensitivity", f"{s.unit}/{unit}",
               f"d({s.name})/d({parameter})") for s in model.states)]
    nx = model.nx

    def function(xs: ca.SX, us: ca.SX, ps: ca.SX) -> ca.SX:
        return augmented(xs[:nx], xs[nx:], us, ps)

    return custom_model(name or f"{model.name}_d_{parameter}", states, list(model.inputs),
                        function, parameters=model.parameters)


@functools.cache
def robust_pendulum() -> Model:
    """The linear pendulum with the sensitivities of its states to the rope length (8 states).

    ``sway_angle_sensitivity`` is ``d(phi)/d(l)`` (rad/m) and ``sway_rate_sensitivity``
    ``d(phi')/d(l)`` (rad/(s m)); see :func:`sensitivity_model`.
    """
    return sensitivity_model(linear_pendulum(), "rope_length", name="robust_pendulum")

