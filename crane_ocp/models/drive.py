"""Drive models: a jerk-limited trolley and a first-order speed loop, on the pendulum.

:func:`jerk_pendulum`
    The linear pendulum of Hong et al. (1997) eq. (1) with the trolley acceleration as a
    *state* and its rate, the jerk, as the input, so that ``|acceleration| <= a_max`` is a
    state bound (held on whole intervals) and ``|jerk| <= J`` an input bound.
:func:`lagged_pendulum`
    The nonlinear pendulum driven through a first-order speed loop
    ``v' = (v_ref - v) / tau`` with the speed reference as input and a horizontal force per
    unit mass on the load (a wind gust) as a prescribed function of time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca

from crane_ocp.models.base import _GRAVITY, Model, Parameter, Symbol, _build
from crane_ocp.models.pendulum import _ROPE_LENGTH

__all__ = ["JERK_STATES", "jerk_pendulum", "lagged_pendulum"]

#: States of :func:`jerk_pendulum`, in vector order.
JERK_STATES = (
    Symbol("position", "m", "trolley position"),
    Symbol("speed", "m/s", "trolley speed"),
    Symbol("acceleration", "m/s^2", "trolley acceleration x'' (a state: bounded on intervals)"),
    Symbol("sway_angle", "rad", "rope angle from the vertical, phi"),
    Symbol("sway_rate", "rad/s", "rate of the rope angle, phi'"),
)
_JERK = Symbol("jerk", "m/s^3", "trolley jerk x''' (input)")


def jerk_pendulum(nonlinear: bool = False) -> Model:
    """Linear pendulum (Hong et al. eq. (1)) with the trolley jerk as input.

    States ``[position (m), speed (m/s), acceleration (m/s^2), sway_angle (rad), sway_rate
    (rad/s)]``, input ``jerk`` (m/s^3), parameters ``rope_length`` l (m) and ``gravity``
    g (m/s^2)::

        position'     = speed
        speed'        = acceleration
        acceleration' = jerk
        phi''         = -(g/l) phi - acceleration / l                  (nonlinear=False)
        l phi''       = -g sin(phi) - acceleration cos(phi)           (nonlinear=True)

    Parameters
    ----------
    nonlinear : bool
        Without the small-angle approximation (for re-simulation).

    Returns
    -------
    Model
        Linear and time-invariant (``nonlinear=False``): exact propagation applies.
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g = p[0], p[1]
        if nonlinear:
            return [x[1], x[2], u[0], x[4], -(g * ca.sin(x[3]) + x[2] * ca.cos(x[3])) / l]
        return [x[1], x[2], u[0], x[4], -(g / l) * x[3] - x[2] / l]

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        omega = ca.sqrt(p[1] / p[0])
        return {"residual_amplitude": (ca.sqrt(x[3] ** 2 + (x[4] / omega) ** 2), "rad")}

    name = "jerk_pendulum_nonlinear" if nonlinear else "jerk_pendulum"
    return _build(name, JERK_STATES, (_JERK,), (_ROPE_LENGTH, _GRAVITY), f,
                  expressions)


def lagged_pendulum(force: Callable[[Any], Any] | None = None) -> Model:
    """Nonlinear pendulum behind a first-order speed loop, with a horizontal load force.

    States ``[position (m), speed (m/s), sway_angle (rad), sway_rate (rad/s)]``, input
    ``speed_reference`` v_ref (m/s), parameters ``rope_length`` l (m), ``gravity`` g (m/s^2)
    and ``time_constant`` tau (s, > 0)::

        position' = speed
        speed'    = (v_ref - speed) / tau                      (= a, the trolley acceleration)
        l phi''   = -g sin(phi) - a cos(phi) + F(t) cos(phi)

    ``F(t)`` (m/s^2) is a horizontal force per unit load mass (wind on the load), a CasADi
    expression of the time ``t`` (s) built by ``force``; ``None`` for no force.

    Parameters
    ----------
    force : callable, optional
        ``force(t) -> SX`` with ``t`` the model's time symbol.

    Returns
    -------
    Model
        Time dependent when ``force`` is given.
    """
    tau_parameter = Parameter("time_constant", "s", "drive speed-loop time constant tau",
                              default=0.2, lower=0.0)

    def f(t: ca.SX, x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g, tau = p[0], p[1], p[2]
        a = (u[0] - x[1]) / tau
        wind = force(t) if force is not None else 0.0
        return [x[1], a, x[3], (-g * ca.sin(x[2]) - (a - wind) * ca.cos(x[2])) / l]

    states = (JERK_STATES[0], JERK_STATES[1], JERK_STATES[3], JERK_STATES[4])
    reference = Symbol("speed_reference", "m/s", "speed reference of the drive v_ref (input)")
    return _build("lagged_pendulum", states, (reference,),
                  (_ROPE_LENGTH, _GRAVITY, tau_parameter), f, time_dependent=True)
