"""3D overhead crane models: Ban et al. (2005) eq. (16) and an independent spherical crane.

:func:`overhead_crane`
    Ban et al. (2005) eq. (16): 10 states, 3 motor voltages.
:func:`spherical_crane`
    The same drives with a fully nonlinear spherical pendulum.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from crane_ocp.models.base import GRAVITY_PARAMETER, Model, Parameter, Symbol, custom_model

__all__ = ["overhead_crane", "spherical_crane", "OVERHEAD_CRANE_PARAMETERS",
           "OVERHEAD_CRANE_STATES"]

#: Default drive parameters of :func:`overhead_crane`. Ban et al. give no numbers, so these
#: describe a container-crane class consistent with Hong et al.: a +-10 V speed reference (the
#: usual analogue drive interface) gives 3 m/s trolley speed (Hong et al. Table 1), 2 m/s
#: girder (gantry) speed and 1 m/s hoist speed (Table 1's hoisting case); the time constants
#: are those of drives with large gear ratios (assumption 4 of Ban et al.).
OVERHEAD_CRANE_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("trolley_radius", "m", "trolley drive wheel radius r_x", 0.25, 0.0,
              "assumed wheel of a container-crane trolley"),
    Parameter("trolley_gain", "rad/(s V)", "trolley motor gain K_x (wheel speed per volt)", 1.2,
              0.0, "3 m/s at 10 V with r_x = 0.25 m"),
    Parameter("trolley_time_constant", "s", "trolley motor time constant tau_x", 0.5, 0.0,
              "assumed drive time constant"),
    Parameter("girder_radius", "m", "girder drive wheel radius r_y", 0.3, 0.0,
              "assumed wheel of a gantry drive"),
    Parameter("girder_gain", "rad/(s V)", "girder motor gain K_y", 2.0 / 3.0, 0.0,
              "2 m/s at 10 V with r_y = 0.3 m"),
    Parameter("girder_time_constant", "s", "girder motor time constant tau_y", 0.8, 0.0,
              "assumed: heavier structure than the trolley"),
    Parameter("hoist_radius", "m", "hoist drum radius r_z", 0.4, 0.0, "assumed rope drum"),
    Parameter("hoist_gain", "rad/(s V)", "hoist motor gain K_z", 0.25, 0.0,
              "1 m/s rope speed at 10 V with r_z = 0.4 m (Hong et al. Table 1)"),
    Parameter("hoist_time_constant", "s", "hoist motor time constant tau_z", 0.3, 0.0,
              "assumed drive time constant"),
    GRAVITY_PARAMETER)

OVERHEAD_CRANE_STATES: tuple[Symbol, ...] = (
    Symbol("trolley_position", "m", "x1 = x, trolley position"),
    Symbol("trolley_speed", "m/s", "x2 = x', trolley speed"),
    Symbol("girder_position", "m", "x3 = y, girder position"),
    Symbol("girder_speed", "m/s", "x4 = y', girder speed"),
    Symbol("rope_length", "m", "x5 = l, rope length"),
    Symbol("rope_speed", "m/s", "x6 = l', rope length rate"),
    Symbol("load_x", "m", "x7 = X, load position along the trolley axis"),
    Symbol("load_x_speed", "m/s", "x8 = X'"),
    Symbol("load_y", "m", "x9 = Y, load position along the girder axis"),
    Symbol("load_y_speed", "m/s", "x10 = Y'"))


def overhead_crane() -> Model:
    """The 3D overhead crane of Ban et al. (2005), eq. (16).

    States (eq. 16) ``x = [x, x', y, y', l, l', X, X', Y, Y']`` (m, m/s), inputs the motor
    voltages ``[v_x, v_y, v_z]`` (V), parameters ``r`` (m), ``K`` (rad/(s V)), ``tau`` (s) per
    axis and ``gravity`` (m/s^2); defaults in :data:`OVERHEAD_CRANE_PARAMETERS`::

        x'' = (r_x K_x v_x - x') / tau_x      (13), likewise y (14) and l (15)
        X'' = -g (X - x) / l                  (7)
        Y'' = -g (Y - y) / l                  (8)

    Outputs ``swing_x`` and ``swing_y`` (rad) are ``asin((X - x)/l)`` and ``asin((Y - y)/l)``.
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        rx, kx, tx, ry, ky, ty, rz, kz, tz, g = (p[i] for i in range(10))
        return [x[1], -x[1] / tx + rx * kx / tx * u[0],
                x[3], -x[3] / ty + ry * ky / ty * u[1],
                x[5], -x[5] / tz + rz * kz / tz * u[2],
                x[7], -g * (x[6] - x[0]) / x[4],
                x[9], -g * (x[8] - x[2]) / x[4]]

    inputs = (Symbol("trolley_voltage", "V", "u1 = v_x, trolley motor voltage"),
              Symbol("girder_voltage", "V", "u2 = v_y, girder motor voltage"),
              Symbol("hoist_voltage", "V", "u3 = v_z, hoist motor voltage"))

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        return {"swing_x": (ca.asin((x[6] - x[0]) / x[4]), "rad"),
                "swing_y": (ca.asin((x[8] - x[2]) / x[4]), "rad")}

    return custom_model("overhead_crane", OVERHEAD_CRANE_STATES, inputs, f,
                        OVERHEAD_CRANE_PARAMETERS, expressions=expressions)


def spherical_crane() -> Model:
    """A fully nonlinear 3D crane: the drives of :func:`overhead_crane`, a spherical pendulum.

    Same inputs (motor voltages, V) and parameters as :func:`overhead_crane`, same drive
    equations (13)-(15) of Ban et al. (2005); the load is a point mass on a massless rope of
    length ``l`` whose angles are not assumed small. The drives are not loaded by the swing
    (assumption 4 of Ban et al.: large gear ratio), so ``x(t), y(t), l(t)`` are prescribed
    motions of the suspension point and the rope, and the two rope angles carry the dynamics.

    States, in vector order::

        trolley_position x (m), trolley_speed x' (m/s), girder_position y (m),
        girder_speed y' (m/s), rope_length l (m), rope_speed l' (m/s),
        swing_angle_x theta_x (rad), swing_rate_x (rad/s),
        swing_angle_y theta_y (rad), swing_rate_y (rad/s)

    Angle convention (z up, suspension point ``s = (x, y, 0)``)::

        load P = s + l n
        n = (sin(theta_x) cos(theta_y), sin(theta_y), -cos(theta_x) cos(theta_y))

    ``theta_x`` is the angle from the vertical of the rope's projection on the x-z plane
    (``tan(theta_x) = (X - x) / (-Z)``), ``theta_y`` the angle between the rope and that plane
    (``sin(theta_y) = (Y - y) / l``). Unlike the paper's spherical angles (theta, phi) of
    (1)-(3) this chart is regular at the vertical; it is singular only for a horizontal rope
    in the y-z plane (``|theta_y| = pi/2``).

    Equations of motion. With ``e1 = dn/dtheta_x = cos(theta_y) (cos(theta_x), 0, sin(theta_x))``
    and ``e2 = dn/dtheta_y = (-sin(theta_x) sin(theta_y), cos(theta_y), cos(theta_x) sin(theta_y))``
    (orthogonal to each other and to ``n``), the rope force is along ``n``, so
    ``(P'' + g e_z) . e1 = (P'' + g e_z) . e2 = 0`` (Newton), which is the same as the
    Euler-Lagrange equations of ``L = |P'|^2 / 2 - g P_z`` with ``x, y, l`` prescribed.
    Expanding ``P'' = s'' + l'' n + 2 l' n' + l n''`` gives::

        theta_x'' = -(x'' cos(theta_x) + g sin(theta_x)) / (l cos(theta_y))
                    - 2 (l'/l) theta_x' + 2 tan(theta_y) theta_x' theta_y'
        theta_y'' = (x'' sin(theta_x) sin(theta_y) - y'' cos(theta_y)
                     - g cos(theta_x) sin(theta_y)) / l
                    - 2 (l'/l) theta_y' - sin(theta_y) cos(theta_y) theta_x'^2

    with ``x'' = (r_x K_x v_x - x') / tau_x`` and ``y''`` likewise (13)-(14). Linearised about
    the hanging load with ``l'' = 0`` they are Ban's (7)-(8) with ``X - x = l theta_x`` and
    ``Y - y = l theta_y``; the paper's (7)-(8) also drop the term ``l'' (X - x) / l`` (its
    assumption 3, slow hoist acceleration), which this model keeps.

    Expressions: ``load_x``, ``load_y``, ``load_z`` (m, load position, ``load_z = -l cos
    theta_x cos theta_y``), ``load_x_speed``, ``load_y_speed`` (m/s), ``swing_x =
    asin((X - x)/l)`` and ``swing_y = asin((Y - y)/l)`` (rad, defined as in
    :func:`overhead_crane`) and ``swing_angle`` (rad), the total angle between rope and vertical
    (the paper's theta).
    """

    def unit_vectors(x: ca.SX) -> tuple[ca.SX, ...]:
        sx, cx = ca.sin(x[6]), ca.cos(x[6])
        sy, cy = ca.sin(x[8]), ca.cos(x[8])
        return sx, cx, sy, cy

    def accelerations(x: ca.SX, u: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        rx, kx, tx, ry, ky, ty, rz, kz, tz = (p[i] for i in range(9))
        # written exactly as in overhead_crane(), so both models give identical drive motions
        return (-x[1] / tx + rx * kx / tx * u[0],
                -x[3] / ty + ry * ky / ty * u[1],
                -x[5] / tz + rz * kz / tz * u[2])

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        g = p[9]
        sx, cx, sy, cy = unit_vectors(x)
        ddx, ddy, ddl = accelerations(x, u, p)
        l, dl = x[4], x[5]
        dthx, dthy = x[7], x[9]
        ddthx = (-(ddx * cx + g * sx) / (l * cy) - 2 * dl / l * dthx + 2 * sy / cy * dthx * dthy)
        ddthy = (
            (ddx * sx * sy - ddy * cy - g * cx * sy) / l - 2 * dl / l * dthy - sy * cy * dthx**2)
        return [x[1], ddx, x[3], ddy, dl, ddl, dthx, ddthx, dthy, ddthy]

    states = (
        *OVERHEAD_CRANE_STATES[:6],
        Symbol("swing_angle_x", "rad",
               "theta_x, rope angle from the vertical projected on the x-z plane"),
        Symbol("swing_rate_x", "rad/s", "theta_x'"),
        Symbol("swing_angle_y", "rad", "theta_y, rope angle out of the x-z plane"),
        Symbol("swing_rate_y", "rad/s", "theta_y'"))
    inputs = (Symbol("trolley_voltage", "V", "u1 = v_x, trolley motor voltage"),
              Symbol("girder_voltage", "V", "u2 = v_y, girder motor voltage"),
              Symbol("hoist_voltage", "V", "u3 = v_z, hoist motor voltage"))

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        sx, cx, sy, cy = unit_vectors(x)
        l, dl, dthx, dthy = x[4], x[5], x[7], x[9]
        offset_x, offset_y = l * sx * cy, l * sy
        speed_x = x[1] + dl * sx * cy + l * (cx * cy * dthx - sx * sy * dthy)
        speed_y = x[3] + dl * sy + l * cy * dthy
        return {"load_x": (x[0] + offset_x, "m"), "load_y": (x[2] + offset_y, "m"),
                "load_z": (-l * cx * cy, "m"), "load_x_speed": (speed_x, "m/s"),
                "load_y_speed": (speed_y, "m/s"), "swing_x": (ca.asin(sx * cy), "rad"),
                "swing_y": (ca.asin(sy), "rad"),
                "swing_angle": (ca.atan2(ca.sqrt((sx * cy) ** 2 + sy**2), cx * cy), "rad")}

    return custom_model("spherical_crane", states, inputs, f, OVERHEAD_CRANE_PARAMETERS,
                        expressions=expressions)

