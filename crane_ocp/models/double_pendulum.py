"""Double pendulum of a heavy hook: trolley, rope to the hook, rigging to the payload.

The hook (mass m1) hangs on a rope of length l1 from the trolley, the payload (mass m2) on a
rigging of length l2 below the hook. Both angles are measured from the vertical. The trolley
acceleration ``x''`` is the input (the drive follows its reference), so only the two angles
are dynamic degrees of freedom. With ``q = (x, theta1, theta2)`` the Lagrangian is::

    T = m1/2 |r1'|^2 + m2/2 |r2'|^2,   V = -m1 g l1 cos(theta1) - m2 g (l1 cos(theta1)
                                                                       + l2 cos(theta2)),
    r1 = (x + l1 sin(theta1), -l1 cos(theta1)),
    r2 = r1 + (l2 sin(theta2), -l2 cos(theta2)),

and Lagrange's equations ``d/dt dL/dq' - dL/dq = 0`` for the two angles, with ``x'' = u``,
are derived symbolically here (:func:`lagrange_equations`), not typed in. Only the mass ratio
``m2/m1`` enters (the equations are homogeneous in the masses). The linearisation at the
hanging rest state is

    M0 theta'' + K theta = -b u,   M0 = [[(1 + r) l1, r l2], [l1, l2]],
    K = diag((1 + r) g, g),   b = (1 + r, 1),   r = m2 / m1,

whose natural frequencies solve ``l1 l2 w^4 - (1 + r) g (l1 + l2) w^2 + (1 + r) g^2 = 0``.

:func:`double_pendulum`
    The nonlinear model (``linear=False``) or its linearisation (``linear=True``).
:func:`natural_frequencies`
    Both natural frequencies (rad/s) from the eigenvalues of the linearisation.
:func:`modal_matrices`
    Numeric ``M0, K, b`` and the modal decomposition used for exact propagation.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import require_positive
from crane_ocp.models.base import GRAVITY, GRAVITY_PARAMETER, Model, Parameter, Symbol, custom_model

__all__ = ["DOUBLE_PENDULUM_STATES", "double_pendulum", "lagrange_equations", "natural_frequencies",
           "modal_matrices"]

#: States of the double pendulum, in vector order.
DOUBLE_PENDULUM_STATES = (
    Symbol("position", "m", "trolley position x"),
    Symbol("speed", "m/s", "trolley speed x'"),
    Symbol("hook_angle", "rad", "rope angle theta1 of the hook from the vertical"),
    Symbol("hook_rate", "rad/s", "rate theta1' of the hook angle"),
    Symbol("payload_angle", "rad", "rigging angle theta2 of the payload from the vertical"),
    Symbol("payload_rate", "rad/s", "rate theta2' of the payload angle"))
_INPUT = Symbol("acceleration", "m/s^2", "trolley acceleration x'' (input)")
_PARAMETERS = (
    Parameter("rope_length", "m", "rope length l1 from the trolley to the hook", default=10.0,
              lower=0.0, source="issue 12 example"),
    Parameter("rigging_length", "m", "rigging length l2 from the hook to the payload",
              default=5.0, lower=0.0, source="issue 12 example"),
    Parameter("mass_ratio", "-", "payload mass over hook mass m2/m1", default=4.0, lower=0.0,
              source="issue 12 example"),
    GRAVITY_PARAMETER)


def lagrange_equations(x: ca.SX, u: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Angular accelerations ``(theta1'', theta2'')`` (rad/s^2) from Lagrange's equations.

    Parameters
    ----------
    x : casadi.SX
        States in the order of :data:`DOUBLE_PENDULUM_STATES`.
    u : casadi.SX
        Trolley acceleration (m/s^2).
    p : casadi.SX
        ``[rope_length l1 (m), rigging_length l2 (m), mass_ratio m2/m1 (-), gravity (m/s^2)]``.

    Returns
    -------
    tuple of casadi.SX
        ``theta1''`` and ``theta2''`` as expressions of ``x``, ``u`` and ``p``.
    """
    l1, l2, r, g = p[0], p[1], p[2], p[3]
    q = ca.SX.sym("q", 3)        # x (m), theta1 (rad), theta2 (rad)
    qd = ca.SX.sym("qd", 3)      # x' (m/s), theta1' (rad/s), theta2' (rad/s)
    m1, m2 = 1.0, r              # only the ratio matters: L is homogeneous in the masses
    hook = ca.vertcat(q[0] + l1 * ca.sin(q[1]), -l1 * ca.cos(q[1]))
    payload = hook + ca.vertcat(l2 * ca.sin(q[2]), -l2 * ca.cos(q[2]))
    v_hook = ca.jtimes(hook, q, qd)
    v_payload = ca.jtimes(payload, q, qd)
    kinetic = 0.5 * m1 * ca.dot(v_hook, v_hook) + 0.5 * m2 * ca.dot(v_payload, v_payload)
    potential = g * (m1 * hook[1] + m2 * payload[1])
    lagrangian = kinetic - potential
    dl_dqd = ca.gradient(lagrangian, qd)
    dl_dq = ca.gradient(lagrangian, q)
    mass = ca.jacobian(dl_dqd, qd)                      # d2L/dqd2 (3 x 3)
    mixed = ca.mtimes(ca.jacobian(dl_dqd, q), qd)       # d2L/dqd dq . qd
    # Rows 1, 2 (the angles): mass[1:, 0] x'' + mass[1:, 1:] theta'' + mixed - dL/dq = 0.
    rhs = -(mass[1:, 0] * u + mixed[1:] - dl_dq[1:])
    a, b, c, d = mass[1, 1], mass[1, 2], mass[2, 1], mass[2, 2]
    det = a * d - b * c
    dd1 = (d * rhs[0] - b * rhs[1]) / det
    dd2 = (a * rhs[1] - c * rhs[0]) / det
    values = ca.vertcat(x[0], x[2], x[4], x[1], x[3], x[5])
    out = ca.substitute(ca.vertcat(dd1, dd2), ca.vertcat(q, qd), values)
    out = ca.simplify(out)
    return out[0], out[1]


def _expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
    l1, l2 = p[0], p[1]
    return {"hook_position": (x[0] + l1 * ca.sin(x[2]), "m"),
            "load_position": (x[0] + l1 * ca.sin(x[2]) + l2 * ca.sin(x[4]), "m")}


def double_pendulum(linear: bool = False) -> Model:
    """The double pendulum on a trolley (Lagrange), nonlinear or linearised at rest.

    States ``[position (m), speed (m/s), hook_angle theta1 (rad), hook_rate (rad/s),
    payload_angle theta2 (rad), payload_rate (rad/s)]``, input ``acceleration`` (m/s^2),
    parameters ``rope_length`` l1 (m), ``rigging_length`` l2 (m), ``mass_ratio`` m2/m1 (-) and
    ``gravity`` g (m/s^2).

    Parameters
    ----------
    linear : bool
        ``True``: the Jacobian linearisation at the hanging rest state (``theta = theta' = 0``,
        ``u = 0``), affine in ``(x, u)`` with coefficients in ``p``, so exact propagation
        applies. ``False``: the full equations of :func:`lagrange_equations`.

    Returns
    -------
    Model
    """

    def nonlinear_rhs(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        dd1, dd2 = lagrange_equations(x, u, p)
        return [x[1], u[0], x[3], dd1, x[5], dd2]

    if not linear:
        return custom_model("double_pendulum", DOUBLE_PENDULUM_STATES, (_INPUT,), nonlinear_rhs,
                            _PARAMETERS, expressions=_expressions)

    def linear_rhs(x: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
        xs, us = ca.SX.sym("xs", 6), ca.SX.sym("us", 1)
        full = ca.vertcat(*nonlinear_rhs(xs, us, p))
        zero_x, zero_u = ca.DM.zeros(6, 1), ca.DM.zeros(1, 1)
        a = ca.substitute(ca.jacobian(full, xs), ca.vertcat(xs, us), ca.vertcat(zero_x, zero_u))
        b = ca.substitute(ca.jacobian(full, us), ca.vertcat(xs, us), ca.vertcat(zero_x, zero_u))
        return ca.simplify(ca.mtimes(a, x) + ca.mtimes(b, u))

    return custom_model("double_pendulum_linear", DOUBLE_PENDULUM_STATES, (_INPUT,), linear_rhs,
                        _PARAMETERS, expressions=_expressions)


def modal_matrices(rope_length: float, rigging_length: float, mass_ratio: float,
                   gravity: float = GRAVITY) -> dict[str, np.ndarray]:
    """Numeric linearisation ``M0 theta'' + K theta = -b u`` and its modes.

    Parameters
    ----------
    rope_length, rigging_length : float
        l1 and l2 (m), > 0.
    mass_ratio : float
        m2/m1 (-), > 0.
    gravity : float
        g (m/s^2), > 0.

    Returns
    -------
    dict of str to numpy.ndarray
        ``"M0"``, ``"K"`` (2 x 2), ``"b"`` (2,), ``"omega"`` (2,) natural frequencies (rad/s)
        ascending, ``"V"`` (2 x 2) mode shapes as columns (``theta = V q``), ``"beta"`` (2,)
        modal input gains (``q_k'' + omega_k^2 q_k = -beta_k u``).
    """
    l1 = require_positive("rope_length", rope_length)
    l2 = require_positive("rigging_length", rigging_length)
    r = require_positive("mass_ratio", mass_ratio)
    g = require_positive("gravity", gravity)
    m0 = np.array([[(1.0 + r) * l1, r * l2], [l1, l2]])
    k = np.diag([(1.0 + r) * g, g])
    b = np.array([1.0 + r, 1.0])
    stiffness = np.linalg.solve(m0, k)
    eigenvalues, vectors = np.linalg.eig(stiffness)
    order = np.argsort(eigenvalues.real)
    omega = np.sqrt(eigenvalues.real[order])
    shapes = vectors.real[:, order]
    shapes = shapes / shapes[0]               # hook angle component 1 in each mode
    beta = np.linalg.solve(shapes, np.linalg.solve(m0, b))
    return {"M0": m0, "K": k, "b": b, "omega": omega, "V": shapes, "beta": beta}


def natural_frequencies(rope_length: float, rigging_length: float, mass_ratio: float,
                        gravity: float = GRAVITY) -> tuple[float, float]:
    """Both natural frequencies (rad/s, ascending) of the linearised double pendulum.

    Read from the eigenvalues ``+-i w`` of the state matrix of ``double_pendulum(linear=True)``
    at these parameters.

    Parameters
    ----------
    rope_length, rigging_length : float
        l1, l2 (m).
    mass_ratio : float
        m2/m1 (-).
    gravity : float
        g (m/s^2).

    Returns
    -------
    tuple of float
        ``(w_low, w_high)`` (rad/s).
    """
    l1 = require_positive("rope_length", rope_length)
    l2 = require_positive("rigging_length", rigging_length)
    r = require_positive("mass_ratio", mass_ratio)
    g = require_positive("gravity", gravity)
    model = _linear_model()
    a = ca.Function("A", [model.p], [ca.jacobian(model.rhs, model.x)])
    matrix = np.asarray(a([l1, l2, r, g]), dtype=float)
    eigenvalues = np.linalg.eigvals(matrix)
    positive = np.sort(eigenvalues.imag[eigenvalues.imag > 1e-12 * math.sqrt(g / (l1 + l2))])
    return float(positive[0]), float(positive[1])


_LINEAR: list[Model] = []


def _linear_model() -> Model:
    if not _LINEAR:
        _LINEAR.append(double_pendulum(linear=True))
    return _LINEAR[0]
