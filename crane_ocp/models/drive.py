"""Drive models: a jerk-limited trolley and a first-order speed loop, on the pendulum.

:func:`jerk_pendulum`
    The linear pendulum of Hong et al. (1997) eq. (1) with the trolley acceleration as a
    *state* and its rate, the jerk, as the input, so that ``|acceleration| <= a_max`` is a
    state bound (held on whole intervals) and ``|jerk| <= J`` an input bound.
:func:`lagged_pendulum`
    The nonlinear pendulum driven through a first-order speed loop
    ``v' = (v_ref - v) / tau`` with the speed reference as input and a horizontal force per
    unit mass on the load (a raised-cosine wind gust, :func:`gust_profile`) as a prescribed
    function of time.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.models.base import GRAVITY_PARAMETER, Model, Parameter, Symbol, custom_model
from crane_ocp.models.pendulum import ROPE_LENGTH_PARAMETER

__all__ = ["JERK_STATES", "jerk_pendulum", "lagged_pendulum", "gust_profile"]

#: States of :func:`jerk_pendulum`, in vector order.
JERK_STATES = (
    Symbol("position", "m", "trolley position"),
    Symbol("speed", "m/s", "trolley speed"),
    Symbol("acceleration", "m/s^2", "trolley acceleration x'' (a state: bounded on intervals)"),
    Symbol("sway_angle", "rad", "rope angle from the vertical, phi"),
    Symbol("sway_rate", "rad/s", "rate of the rope angle, phi'"))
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
    return custom_model(name, JERK_STATES, (_JERK,), f, (ROPE_LENGTH_PARAMETER, GRAVITY_PARAMETER),
                        expressions=expressions)


def gust_profile(t: Any, magnitude: Any, start: Any, duration: Any) -> Any:
    """A raised-cosine gust: ``F(t) = F0 (1 - cos(2 pi (t - t0) / d)) / 2`` on
    ``[t0, t0 + d]``, 0 elsewhere (m/s^2, force per unit load mass).

    Works on CasADi SX (with ``casadi.if_else``) and on numpy arrays alike.

    Parameters
    ----------
    t : float, numpy.ndarray or casadi.SX
        Time (s).
    magnitude : float or casadi.SX
        Peak horizontal force per unit load mass F0 (m/s^2).
    start : float or casadi.SX
        Start of the gust t0 (s).
    duration : float or casadi.SX
        Duration of the gust d (s), > 0.

    Returns
    -------
    numpy.ndarray or casadi.SX
    """
    if isinstance(t, (ca.SX, ca.MX)) or any(isinstance(v, (ca.SX, ca.MX))
                                             for v in (magnitude, start, duration)):
        phase = (t - start) / duration
        inside = ca.logic_and(phase >= 0, phase <= 1)
        return ca.if_else(inside, 0.5 * magnitude * (1 - ca.cos(2 * ca.pi * phase)), 0)
    phase = (np.asarray(t) - start) / duration
    inside = (phase >= 0.0) & (phase <= 1.0)
    return np.where(inside, 0.5 * magnitude * (1.0 - np.cos(2.0 * np.pi * phase)), 0.0)


def lagged_pendulum() -> Model:
    """Nonlinear pendulum behind a first-order speed loop, with a wind gust on the load.

    States ``[position (m), speed (m/s), sway_angle (rad), sway_rate (rad/s)]``, input
    ``speed_reference`` v_ref (m/s), parameters ``rope_length`` l (m), ``gravity`` g (m/s^2),
    ``time_constant`` tau (s, > 0), ``gust_magnitude`` F0 (m/s^2: horizontal force per unit
    load mass), ``gust_start`` t0 (s) and ``gust_duration`` d (s, > 0)::

        position' = speed
        speed'    = (v_ref - speed) / tau                      (= a, the trolley acceleration)
        l phi''   = -g sin(phi) - a cos(phi) + F(t) cos(phi)

    with ``F`` the raised-cosine gust of :func:`gust_profile`.

    Returns
    -------
    Model
        Time dependent (the gust).
    """
    parameters = (
        ROPE_LENGTH_PARAMETER, GRAVITY_PARAMETER,
        Parameter("time_constant", "s", "drive speed-loop time constant tau", default=0.2,
                  lower=0.0),
        Parameter("gust_magnitude", "m/s^2", "peak horizontal gust force per unit load mass",
                  default=0.0),
        Parameter("gust_start", "s", "start of the gust", default=0.0),
        Parameter("gust_duration", "s", "duration of the gust", default=1.0, lower=0.0))

    def f(t: ca.SX, x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g, tau = p[0], p[1], p[2]
        a = (u[0] - x[1]) / tau
        wind = gust_profile(t, p[3], p[4], p[5])
        return [x[1], a, x[3], (-g * ca.sin(x[2]) - (a - wind) * ca.cos(x[2])) / l]

    states = (JERK_STATES[0], JERK_STATES[1], JERK_STATES[3], JERK_STATES[4])
    reference = Symbol("speed_reference", "m/s", "speed reference of the drive v_ref (input)")
    return custom_model("lagged_pendulum", states, (reference,), f, parameters,
                        time_dependent=True)
