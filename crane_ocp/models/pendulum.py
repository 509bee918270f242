"""Pendulum models of Hong et al. (1997): :func:`linear_pendulum` (eqs. (1)/(7)),
:func:`nonlinear_pendulum` and :func:`hoisting_pendulum` (eq. (25)); their equations are
listed in :mod:`crane_ocp.models`."""

from __future__ import annotations

from typing import Any

import casadi as ca

from crane_ocp.models.base import GRAVITY_PARAMETER, Model, Parameter, Symbol, custom_model

__all__ = ["linear_pendulum", "nonlinear_pendulum", "hoisting_pendulum", "PENDULUM_STATES",
           "ROPE_LENGTH_PARAMETER"]

#: The states of the trolley pendulum: position (m), speed (m/s), sway angle (rad), sway rate
#: (rad/s).
PENDULUM_STATES = (Symbol("position", "m", "trolley position"),
                   Symbol("speed", "m/s", "trolley speed"),
                   Symbol("sway_angle", "rad", "rope angle from the vertical, phi"),
                   Symbol("sway_rate", "rad/s", "rate of the rope angle, phi'"))
_TROLLEY_ACCELERATION = Symbol("acceleration", "m/s^2", "trolley acceleration x'' (input)")
#: The fixed rope length parameter ``rope_length`` (m, default 20 m, Hong et al. Table 1).
ROPE_LENGTH_PARAMETER = Parameter(
    "rope_length", "m", "rope length l", default=20.0, lower=0.0, source="Hong et al. Table 1")


def _pendulum_expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
    omega = ca.sqrt(p[1] / p[0])
    return {"residual_amplitude": (ca.sqrt(x[2] ** 2 + (x[3] / omega) ** 2), "rad"),
            "load_position": (x[0] + p[0] * ca.sin(x[2]), "m")}


def linear_pendulum() -> Model:
    """Linear pendulum of Hong et al. (1997), eq. (1)/(7).

    States ``[position (m), speed (m/s), sway_angle (rad), sway_rate (rad/s)]``, input
    ``acceleration`` (m/s^2), parameters ``rope_length`` l (m) and ``gravity`` g (m/s^2)::

        position' = speed
        speed'    = acceleration
        phi''     = -(g/l) phi - acceleration / l
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g = p[0], p[1]
        return [x[1], u[0], x[3], -(g / l) * x[2] - u[0] / l]

    return custom_model("linear_pendulum", PENDULUM_STATES, (_TROLLEY_ACCELERATION,), f,
                        (ROPE_LENGTH_PARAMETER, GRAVITY_PARAMETER),
                        expressions=_pendulum_expressions)


def nonlinear_pendulum() -> Model:
    """Pendulum on a trolley without small-angle approximation, fixed rope length.

    ``l phi'' + g sin(phi) = -x'' cos(phi)``; symbols as in :func:`linear_pendulum`.
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g = p[0], p[1]
        return [x[1], u[0], x[3], -(g * ca.sin(x[2]) + u[0] * ca.cos(x[2])) / l]

    return custom_model("nonlinear_pendulum", PENDULUM_STATES, (_TROLLEY_ACCELERATION,), f,
                        (ROPE_LENGTH_PARAMETER, GRAVITY_PARAMETER),
                        expressions=_pendulum_expressions)


def hoisting_pendulum(nonlinear: bool = False) -> Model:
    """Pendulum with a hoist, Hong et al. (1997) eq. (25).

    States ``[position (m), speed (m/s), rope_length (m), rope_speed (m/s), sway_angle (rad),
    sway_rate (rad/s)]``, inputs ``acceleration`` (trolley, m/s^2) and ``hoist_acceleration``
    (rope, m/s^2; negative shortens the rope), parameter ``gravity`` (m/s^2)::

        l phi'' + 2 l' phi' + g phi = -x''                (nonlinear=False, eq. (25))
        l phi'' + 2 l' phi' + g sin(phi) = -x'' cos(phi)  (nonlinear=True)

    Parameters
    ----------
    nonlinear : bool
        Use ``g sin(phi)`` and ``x'' cos(phi)`` instead of the linear terms.
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        g = p[0]
        l, dl, phi, dphi = x[2], x[3], x[4], x[5]
        if nonlinear:
            ddphi = -(2 * dl * dphi + g * ca.sin(phi) + u[0] * ca.cos(phi)) / l
        else:
            ddphi = -(2 * dl * dphi + g * phi + u[0]) / l
        return [x[1], u[0], dl, u[1], dphi, ddphi]

    states = (PENDULUM_STATES[0], PENDULUM_STATES[1], Symbol("rope_length", "m", "rope length l"),
              Symbol("rope_speed", "m/s", "rope length rate l' (negative while hoisting up)"),
              PENDULUM_STATES[2], PENDULUM_STATES[3])
    inputs = (_TROLLEY_ACCELERATION, Symbol("hoist_acceleration", "m/s^2", "rope acceleration l''"))

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        omega = ca.sqrt(p[0] / x[2])
        return {"residual_amplitude": (ca.sqrt(x[4] ** 2 + (x[5] / omega) ** 2), "rad")}

    name = "hoisting_pendulum_nonlinear" if nonlinear else "hoisting_pendulum"
    return custom_model(name, states, inputs, f, (GRAVITY_PARAMETER,), expressions=expressions)


