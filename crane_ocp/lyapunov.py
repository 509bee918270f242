"""Lyapunov function (28) of Ban et al. (2005) and the motor constraints (30)-(35).

Ban et al. derive, by Chin's integral method, the Lyapunov function of the drives of the 3D
overhead crane (16),

.. math::  V = \\tfrac12 (a x_2^2 + b x_4^2 + c x_6^2), \\qquad a, b, c > 0,

with the trolley, girder and rope speeds ``x2, x4, x6`` (m/s), and its rate (29)

.. math::  \\dot V = a x_2 \\dot x_2 + b x_4 \\dot x_4 + c x_6 \\dot x_6,
           \\quad \\dot x_v = (r_v K_v u_v - x_v) / \\tau_v .

``V' <= 0`` for every choice of ``a, b, c > 0`` exactly when each motor satisfies (30)-(32),
``x_v x_v' <= 0``: speed and acceleration of opposite signs, so ``|x_v|`` never grows. For
``x_v > 0`` that reads ``u_v <= x_v / (r_v K_v)`` (33)-(35), for ``x_v < 0`` it reads
``u_v >= x_v / (r_v K_v)``, and at ``x_v = 0`` the pointwise condition is ``0 <= 0``: any voltage
satisfies it at that instant.

Whole intervals
---------------
With a voltage ``u`` held on an interval (zero-order hold, or one control interval of an
optimiser) the drive equation has the solution

.. math::  x_v(t) = c + (x_v(0) - c)\\, e^{-t/\\tau}, \\qquad c = r K u,

so (:func:`motor_speed_after`) the motor speed moves **monotonically** from ``x_v(0)``
towards ``c``, and ``x_v x_v' <= 0`` holds on the whole interval as soon as it holds at both
ends. Proof: ``x_v'(t) = (c - x_v(0)) e^{-t/\\tau} / \\tau`` has one sign ``sigma`` (or is
identically zero) on the interval. Then ``g(t) = x_v(t) x_v'(t) <= 0`` is equivalent to
``sigma x_v(t) <= 0``, i.e. to ``x_v(t)`` lying in a half-line, which is convex; ``x_v`` is
monotone, so ``x_v([0, h])`` is the segment between ``x_v(0)`` and ``x_v(h)``, and a convex set
that holds both end points holds the segment. QED. (``g`` itself need not be monotone; only
its sign is settled by the ends.) In an optimiser the inequality is therefore imposed at both
ends of each interval with that interval's voltage (:func:`motor_constraints` at the node
and at the next node, or :func:`interval_end_constraints`), and then ``V`` is non-increasing on
the whole horizon, not only at the nodes.

The limiter (33)-(35)
---------------------
:func:`limit_voltage` applies (33)-(35) to a raw voltage in one of two ways.

``sample_time=None`` (pointwise, the paper's equations as written): ``min(u, x_v/(rK))`` for
``x_v > 0``, ``max(u, x_v/(rK))`` for ``x_v < 0`` and the raw voltage unchanged at ``x_v = 0``.
Held over a sample, this lets the speed cross zero inside the sample (and then the limiter
holds the small speed of the other sign), so (30)-(32) fail on part of that sample.

``sample_time=h`` (interval-exact, the default of :mod:`crane_ocp.studies.ban_simulation`):
the projection of the raw voltage onto the voltages for which ``x_v x_v' <= 0`` holds on the
whole sample: ``u`` is clipped to the interval between ``x_v/(rK)`` (no acceleration, (33)) and
``-x_v/(rK) e^{-h/tau} / (1 - e^{-h/tau})`` (the strongest braking that ends the sample at zero
speed, no sign change). At ``x_v = 0`` both bounds are 0: a motor at rest receives 0 V and stays
at rest. This is forced: from rest, any ``u != 0`` gives ``x_v x_v' > 0`` on the whole sample.
Consequently the limiter can never start a crane from rest (``V(0) = 0`` and ``V' <= 0`` give
``V = 0``), and holding ``u = x_v/(rK)`` keeps a motor cruising with ``V' = 0``: the constraints
alone make ``V`` non-increasing, they do not make the crane stop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_integer, require_positive
from crane_ocp.models import Model
from crane_ocp.simulate import Trajectory

__all__ = ["MotorAxis", "MOTOR_AXES", "shortest_time_constant", "MotorConstraint",
           "LyapunovSamples", "lyapunov_function", "lyapunov_rate", "motor_constraints",
           "motor_path_constraints", "interval_end_constraints", "motor_speed_after",
           "limit_voltage", "lyapunov_limiter", "evaluate_lyapunov", "dense_motor_constraints",
           "swing_angle"]

Weight: TypeAlias = float | ca.SX

#: The names of the weights ``a, b, c`` of (28), in the order of :data:`MOTOR_AXES`.
_WEIGHT_NAMES = ("trolley_weight", "girder_weight", "hoist_weight")


@dataclass(frozen=True)
class MotorAxis:
    """One drive of the 3D crane: its speed state, voltage input and parameters (by name).

    Attributes
    ----------
    name : str
        ``"trolley"``, ``"girder"`` or ``"hoist"``.
    speed_state : str
        State name of the motor's speed ``x_v`` (m/s).
    voltage_input : str
        Input name of its voltage ``u_v`` (V).
    radius, gain, time_constant : str
        Parameter names of ``r`` (m), ``K`` (rad/(s V)) and ``tau`` (s).
    equation : str
        Equation number of the constraint in Ban et al. (2005).
    """

    name: str
    speed_state: str
    voltage_input: str
    radius: str
    gain: str
    time_constant: str
    equation: str


#: The three drives of :func:`~crane_ocp.models.overhead_crane` and
#: :func:`~crane_ocp.models.spherical_crane`, in the order of ``a, b, c`` in (28).
MOTOR_AXES: tuple[MotorAxis, ...] = tuple(
    MotorAxis(name, speed, f"{name}_voltage", f"{name}_radius", f"{name}_gain",
              f"{name}_time_constant", equation)
    for name, speed, equation in (("trolley", "trolley_speed", "(30)/(33)"),
                                  ("girder", "girder_speed", "(31)/(34)"),
                                  ("hoist", "rope_speed", "(32)/(35)")))


def _axis_values(model: Model, parameters: Any, field: str) -> np.ndarray:
    """The parameter ``field`` (``"radius"``, ``"gain"``, ``"time_constant"``) of each axis."""
    return np.array([float(parameters[model.parameter_index(getattr(axis, field))])
                     for axis in MOTOR_AXES])


def shortest_time_constant(model: Model, parameters: Any) -> float:
    """The smallest motor time constant tau (s) of the drives of :data:`MOTOR_AXES` in the
    parameter vector ``parameters`` of ``model`` (the fastest time scale of the drives).

    Parameters
    ----------
    model : Model
        A model with the drive parameters of :func:`~crane_ocp.models.overhead_crane`.
    parameters : array_like
        Parameter vector of ``model``.
    """
    return float(np.min(_axis_values(model, parameters, "time_constant")))


def swing_angle(trajectory: Trajectory) -> np.ndarray:
    """Total swing angle between rope and vertical (rad) along a 3D crane trajectory.

    For :func:`~crane_ocp.models.spherical_crane` its ``swing_angle`` expression; for
    :func:`~crane_ocp.models.overhead_crane` ``asin(rho / l)`` with ``rho`` the horizontal
    distance of the load from the suspension point (the paper's theta of (1)-(3)).

    Parameters
    ----------
    trajectory : Trajectory
        A simulation of :func:`~crane_ocp.models.overhead_crane` or
        :func:`~crane_ocp.models.spherical_crane`.
    """
    model = trajectory.model
    if "swing_angle" in model.expressions:
        return trajectory.expression("swing_angle")
    try:
        offset_x = trajectory.state("load_x") - trajectory.state("trolley_position")
        offset_y = trajectory.state("load_y") - trajectory.state("girder_position")
        length = trajectory.state("rope_length")
    except InvalidParameterError:
        raise InvalidParameterError(
            "trajectory", "is not of overhead_crane() or spherical_crane()", model.name
        ) from None
    return np.arcsin(np.minimum(np.hypot(offset_x, offset_y) / length, 1.0))


def _check_model(model: Model) -> None:
    for axis in MOTOR_AXES:
        wanted = [(axis.speed_state, model.state_names), (axis.voltage_input, model.input_names),
                  *((name, model.parameter_names)
                    for name in (axis.radius, axis.gain, axis.time_constant))]
        missing = [name for name, names in wanted if name not in names]
        if missing:
            raise InvalidParameterError("model", "needs the drive states, inputs and parameters "
                                        "of overhead_crane(); missing " + ", ".join(missing),
                                        model.name)


def _weight(name: str, weight: Weight) -> Any:
    if not isinstance(weight, ca.SX):
        return require_positive(name, weight)
    if weight.numel() != 1:
        raise InvalidParameterError(name, "must be a scalar", weight.shape)
    return weight


def lyapunov_function(model: Model, trolley_weight: Weight = 1.0, girder_weight: Weight = 1.0,
                      hoist_weight: Weight = 1.0) -> ca.SX:
    """``V = (a x2^2 + b x4^2 + c x6^2) / 2`` of Ban et al. (28), in m^2/s^2 for unit weights.

    Parameters
    ----------
    model : Model
        :func:`~crane_ocp.models.overhead_crane`, :func:`~crane_ocp.models.spherical_crane` or
        any model with the same drive states, inputs and parameters.
    trolley_weight, girder_weight, hoist_weight : float or casadi.SX
        The weights ``a, b, c`` (> 0 when numbers, (27)); symbols are left to the caller.

    Returns
    -------
    casadi.SX
        Scalar expression of ``model.x``.
    """
    _check_model(model)
    weights = (trolley_weight, girder_weight, hoist_weight)
    return 0.5 * sum(_weight(name, weight) * model.symbol(axis.speed_state) ** 2
                     for name, weight, axis in zip(_WEIGHT_NAMES, weights, MOTOR_AXES,
                                                   strict=True))


def lyapunov_rate(model: Model, trolley_weight: Weight = 1.0, girder_weight: Weight = 1.0,
                  hoist_weight: Weight = 1.0) -> ca.SX:
    """``V' = dV/dx . f(x, u, p)`` (29) along the model's dynamics (m^2/s^3 for unit weights).

    For the drive equations (13)-(15) this is
    ``a x2 (r_x K_x u1 - x2)/tau_x + b x4 (...) + c x6 (...)``, eq. (29).

    Parameters
    ----------
    model : Model
        A model with the drive states of :func:`~crane_ocp.models.overhead_crane`.
    trolley_weight, girder_weight, hoist_weight : float or casadi.SX
        ``a, b, c`` of (28).

    Returns
    -------
    casadi.SX
        Scalar expression of ``model.x``, ``model.u`` and ``model.p``.
    """
    value = lyapunov_function(model, trolley_weight, girder_weight, hoist_weight)
    return ca.jtimes(value, model.x, model.rhs)


@dataclass(frozen=True, eq=False)
class MotorConstraint:
    """Motor constraint ``g = x_v x_v' <= 0`` of one axis, (30)-(32).

    Attributes
    ----------
    axis : str
        ``"trolley"``, ``"girder"`` or ``"hoist"``.
    speed_state, voltage_input : str
        Names of ``x_v`` and ``u_v`` in the model.
    equation : str
        Equation numbers in Ban et al.
    expression : casadi.SX
        ``x_v * x_v'`` (m^2/s^3) as an expression of the model's ``x, u, p``; feasible when
        ``<= 0``.
    """

    axis: str
    speed_state: str
    voltage_input: str
    equation: str
    expression: ca.SX

    unit = "m^2/s^3"


def motor_constraints(model: Model) -> tuple[MotorConstraint, ...]:
    """The constraints (30)-(32), ``x_v x_v' <= 0`` per motor, as path inequalities ``g <= 0``.

    Impose each at both ends of every interval of constant voltage (the node and the next
    node, with the interval's voltage); by the monotonicity shown in this module's docstring
    that covers the whole interval.

    Parameters
    ----------
    model : Model
        With the drives of :func:`~crane_ocp.models.overhead_crane` (:data:`MOTOR_AXES`).

    Returns
    -------
    tuple of MotorConstraint
        Trolley, girder, hoist.
    """
    _check_model(model)
    return tuple(
        MotorConstraint(axis.name, axis.speed_state, axis.voltage_input, axis.equation,
                        ca.SX(model.x[i] * model.rhs[i]))
        for axis, i in ((axis, model.state_index(axis.speed_state)) for axis in MOTOR_AXES))


def _constraint_function(model: Model) -> ca.Function:
    """``(x, u, p) -> [g_trolley, g_girder, g_hoist]`` of :func:`motor_constraints`."""
    return ca.Function("g", [model.x, model.u, model.p],
                       [ca.vertcat(*(c.expression for c in motor_constraints(model)))])


def motor_path_constraints(model: Model) -> tuple[Any, ...]:
    """:func:`motor_constraints` as :class:`crane_ocp.problem.PathConstraint` objects.

    Each is ``x_v x_v' <= 0`` enforced at both ends of every interval (``enforce="intervals"``),
    named ``"lyapunov_<axis>"``.

    Parameters
    ----------
    model : Model
        With the drives of :func:`~crane_ocp.models.overhead_crane` (:data:`MOTOR_AXES`).
    """
    from crane_ocp.problem import PathConstraint

    return tuple(
        PathConstraint(c.expression, upper=0.0, name=f"lyapunov_{c.axis}", enforce="intervals")
        for c in motor_constraints(model))


def motor_speed_after(initial_speed: Any, voltage: Any, radius: Any, gain: Any, time_constant: Any,
                      elapsed: Any) -> Any:
    """Motor speed after ``elapsed`` seconds of constant ``voltage``, exact solution of (13).

    ``x_v(t) = r K u + (x_v(0) - r K u) exp(-t / tau)``: monotone in ``t`` from ``x_v(0)``
    towards ``r K u``.

    Parameters
    ----------
    initial_speed : float, array or casadi.SX
        ``x_v(0)`` (m/s).
    voltage : float, array or casadi.SX
        Held voltage ``u`` (V).
    radius, gain, time_constant : float, array or casadi.SX
        ``r`` (m), ``K`` (rad/(s V)), ``tau`` (s).
    elapsed : float, array or casadi.SX
        ``t`` (s), >= 0.

    Returns
    -------
    Same kind as the inputs
        ``x_v(t)`` (m/s).
    """
    values = (initial_speed, voltage, radius, gain, time_constant, elapsed)
    if any(isinstance(v, (ca.SX, ca.MX)) for v in values):
        target = radius * gain * voltage
        return target + (initial_speed - target) * ca.exp(-elapsed / time_constant)
    r, k, tau = (_positive_array(n, v) for n, v in (("radius", radius), ("gain", gain),
                                                      ("time_constant", time_constant)))
    t = _finite_array("elapsed", elapsed)
    if np.any(t < 0):
        raise InvalidParameterError("elapsed", "must be >= 0 s", "negative value")
    target = r * k * _finite_array("voltage", voltage)
    return target + (_finite_array("initial_speed", initial_speed) - target) * np.exp(-t / tau)


def interval_end_constraints(model: Model, interval: Any) -> ca.SX:
    """``x_v x_v'`` at the end of an interval of constant voltage, from its start state.

    With ``x`` the state at the start of the interval, ``u`` its voltage and ``interval`` its
    length ``h`` (s, number or SX), the end speed is ``r K u + (x_v - r K u) e^{-h/tau}``
    (:func:`motor_speed_after`); imposing these three expressions ``<= 0`` together with
    :func:`motor_constraints` at the start imposes (30)-(32) on the whole interval.

    Parameters
    ----------
    model : Model
        With the drives of :func:`~crane_ocp.models.overhead_crane` (:data:`MOTOR_AXES`).
    interval : float or casadi.SX
        ``h`` (s), > 0 when a number.

    Returns
    -------
    casadi.SX, shape (3, 1)
        Trolley, girder, hoist (m^2/s^3), expressions of ``model.x, model.u, model.p`` (and of
        ``interval`` when it is a symbol).
    """
    _check_model(model)
    h = interval if isinstance(interval, (ca.SX, ca.MX)) else require_positive("interval", interval)
    out = []
    for axis in MOTOR_AXES:
        r, k, tau = (model.symbol(n) for n in (axis.radius, axis.gain, axis.time_constant))
        u = model.symbol(axis.voltage_input)
        end = motor_speed_after(model.symbol(axis.speed_state), u, r, k, tau, ca.SX(h))
        out.append(end * (r * k * u - end) / tau)
    return ca.vertcat(*out)


def _finite_array(name: str, value: Any) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise InvalidParameterError(name, "must be finite (not NaN or infinite)", value)
    return array


def _positive_array(name: str, value: Any) -> np.ndarray:
    array = _finite_array(name, value)
    if np.any(array <= 0):
        raise InvalidParameterError(name, "must be > 0", value)
    return array


def limit_voltage(speed: Any, voltage: Any, radius: Any, gain: Any, time_constant: Any = None,
                  sample_time: float | None = None) -> np.ndarray:
    """The raw ``voltage`` limited by (33)-(35) for either sign of the motor ``speed``.

    Parameters
    ----------
    speed : float or array
        Motor speed ``x_v`` (m/s) when the voltage is applied.
    voltage : float or array
        Raw voltage ``u_v`` (V).
    radius, gain : float or array
        ``r`` (m) and ``K`` (rad/(s V)), > 0.
    time_constant : float or array, optional
        ``tau`` (s), > 0; required with ``sample_time``.
    sample_time : float, optional
        ``None``: the pointwise limiter (33)-(35) as written; a number ``h`` (s): the voltage
        held for ``h``, clipped so that ``x_v x_v' <= 0`` holds on the whole sample (0 V at
        ``x_v = 0``). Both are stated in the module docstring.

    Returns
    -------
    numpy.ndarray
        Limited voltage (V), the broadcast shape of the inputs.
    """
    x = _finite_array("speed", speed)
    u = _finite_array("voltage", voltage)
    factor = _positive_array("radius", radius) * _positive_array("gain", gain)
    hold = x / factor  # voltage that holds the present speed (V)
    if sample_time is None:
        return np.where(x > 0, np.minimum(u, hold), np.where(x < 0, np.maximum(u, hold), u))
    if time_constant is None:
        raise InvalidParameterError("time_constant", "is required with sample_time", None)
    h = require_positive("sample_time", sample_time)
    tau = _positive_array("time_constant", time_constant)
    # Strongest braking that ends the sample exactly at zero speed: rKu (1 - e) + x e = 0.
    stop = -hold / np.expm1(h / tau)
    return np.clip(u, np.minimum(hold, stop), np.maximum(hold, stop))


def lyapunov_limiter(model: Model, raw_voltages: Callable[[float], Sequence[float] | np.ndarray],
                     parameters: Sequence[float] | np.ndarray | None = None, *,
                     sample_time: float | None = None) -> Callable[[float, np.ndarray], np.ndarray]:
    """Feedback law ``law(t, x)`` applying (33)-(35) to ``raw_voltages(t)`` on all three axes.

    Parameters
    ----------
    model : Model
        With the drives of :func:`~crane_ocp.models.overhead_crane` (:data:`MOTOR_AXES`).
    raw_voltages : callable
        ``raw_voltages(t) -> [u1, u2, u3]`` (V); for a zero-order hold of period ``h`` it is
        sampled at ``t + h/2`` (the middle of the sample that starts at ``t``).
    parameters : array_like, optional
        Parameter vector of ``model`` (default ``model.parameter_values()``), validated.
    sample_time : float, optional
        ``None`` for the pointwise limiter, ``h`` (s) for the interval-exact one (use the
        simulation's step, with :func:`crane_ocp.simulate.simulate` ``method="rk4"``, which holds
        the law's voltage over each step); see :func:`limit_voltage`.

    Returns
    -------
    callable
        ``law(t, x) -> u`` (V), shape (3,).
    """
    _check_model(model)
    p = model.parameter_values()
    if parameters is not None:
        given = np.asarray(parameters, dtype=float).ravel()
        if given.size != model.np:
            raise InvalidParameterError("parameters", f"must have {model.np} entries",
                                        given.size)
        p = model.parameter_values(dict(zip(model.parameter_names, given, strict=True)))
    radius, gain, tau = (_axis_values(model, p, field)
                         for field in ("radius", "gain", "time_constant"))
    speed_index = [model.state_index(a.speed_state) for a in MOTOR_AXES]
    input_index = [model.input_index(a.voltage_input) for a in MOTOR_AXES]
    offset = 0.0 if sample_time is None else 0.5 * require_positive("sample_time", sample_time)

    def law(t: float, x: np.ndarray) -> np.ndarray:
        raw = np.asarray(raw_voltages(t + offset), dtype=float).ravel()
        if raw.size != model.nu:
            raise InvalidParameterError("raw_voltages", f"must return {model.nu} voltages (V)",
                                        raw.size)
        u = raw.copy()
        u[input_index] = limit_voltage(
            np.asarray(x)[speed_index], raw[input_index], radius, gain, tau, sample_time)
        return u

    return law


@dataclass(frozen=True, eq=False)
class LyapunovSamples:
    """``V``, ``V'`` and the motor constraints sampled along a trajectory.

    Attributes
    ----------
    time : numpy.ndarray, shape (nt,)
        s.
    value : numpy.ndarray, shape (nt,)
        ``V`` (28) (m^2/s^2 for unit weights).
    rate : numpy.ndarray, shape (nt,)
        ``V'`` (29) with the input recorded at each sample (for a zero-order hold the
        right derivative at the start of the step), m^2/s^3.
    motor_constraints : numpy.ndarray, shape (3, nt)
        ``x_v x_v'`` (m^2/s^3), trolley, girder, hoist.
    """

    time: np.ndarray
    value: np.ndarray
    rate: np.ndarray
    motor_constraints: np.ndarray

    @property
    def max_increase(self) -> float:
        """Largest increase of ``V`` between consecutive samples (<= 0 when non-increasing)."""
        return float(np.max(np.diff(self.value))) if self.value.size >= 2 else 0.0

    @property
    def relative_max_increase(self) -> float:
        """:attr:`max_increase` divided by ``max V`` (0 when ``V`` is identically 0)."""
        scale = float(np.max(np.abs(self.value)))
        return self.max_increase / scale if scale > 0 else 0.0

    @property
    def max_motor_constraint(self) -> float:
        """Largest sampled ``x_v x_v'`` over all axes (m^2/s^3); <= 0 where (30)-(32) hold."""
        return float(np.max(self.motor_constraints))


def _parameter_columns(trajectory: Trajectory, count: int) -> np.ndarray:
    """The trajectory's parameter vector repeated in ``count`` columns."""
    return np.repeat(np.asarray(trajectory.parameters, dtype=float)[:, None], count, axis=1)


def evaluate_lyapunov(trajectory: Trajectory, trolley_weight: float = 1.0,
                      girder_weight: float = 1.0, hoist_weight: float = 1.0) -> LyapunovSamples:
    """``V``, ``V'`` and ``x_v x_v'`` at the samples of a :class:`~crane_ocp.simulate.Trajectory`.

    Parameters
    ----------
    trajectory : Trajectory
        Of :func:`~crane_ocp.models.overhead_crane`, :func:`~crane_ocp.models.spherical_crane`
        or a model with the same drives.
    trolley_weight, girder_weight, hoist_weight : float
        ``a, b, c`` of (28), > 0.
    """
    model = trajectory.model
    weights = (trolley_weight, girder_weight, hoist_weight)
    function = ca.Function("lyapunov", [model.x, model.u, model.p],
                           [lyapunov_function(model, *weights), lyapunov_rate(model, *weights)])
    states, inputs = trajectory.states, trajectory.inputs
    p = _parameter_columns(trajectory, trajectory.time.size)
    v, dv = (np.asarray(out, dtype=float).ravel() for out in function(states, inputs, p))
    g = np.asarray(_constraint_function(model)(states, inputs, p), dtype=float).reshape(3, -1)
    arrays = [np.array(trajectory.time, dtype=float), v, dv, g]
    for array in arrays:
        array.setflags(write=False)
    return LyapunovSamples(*arrays)


def dense_motor_constraints(trajectory: Trajectory, points_per_interval: int = 9, *,
                            abstol: float = 1e-12, reltol: float = 1e-12) -> np.ndarray:
    """Largest ``x_v x_v'`` inside every sampling interval, by CVODES re-integration.

    Each interval ``[t_k, t_k+1]`` of the trajectory is integrated again by CVODES from the
    recorded state at ``t_k`` with the recorded input ``u_k`` held (the zero-order hold of
    :func:`~crane_ocp.simulate.simulate` ``method="rk4"``, or an arc of a piecewise-constant
    profile), and ``x_v x_v'`` is evaluated at ``points_per_interval`` points including both
    ends. Independent of the simulator that produced the trajectory.

    Parameters
    ----------
    trajectory : Trajectory
        A simulation of :func:`~crane_ocp.models.overhead_crane` (states, inputs and
        parameters recorded).
    points_per_interval : int
        Points per interval, >= 2.
    abstol, reltol : float
        CVODES tolerances of the re-integration.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Maximum of ``x_v x_v'`` (m^2/s^3) per axis (trolley, girder, hoist) over all dense points.
    """
    points = require_integer("points_per_interval", points_per_interval, minimum=2)
    model = trajectory.model
    _check_model(model)
    durations = np.diff(trajectory.time)
    keep = np.flatnonzero(durations > 0)
    if keep.size == 0:
        raise InvalidParameterError("trajectory", "has no interval of positive length", None)
    h = ca.SX.sym("h")
    ode = {"x": model.x, "p": ca.vertcat(model.u, model.p, h), "ode": h * model.rhs}
    grid = np.linspace(0.0, 1.0, points)[1:].tolist()
    integrator = ca.integrator(
        "dense_motor", "cvodes", ode, 0.0, grid,
        {"abstol": require_positive("abstol", abstol), "reltol": require_positive("reltol", reltol),
         "max_num_steps": 100000})
    starts, inputs = trajectory.states[:, keep], trajectory.inputs[:, keep]
    params = np.vstack([inputs, _parameter_columns(trajectory, keep.size),
                        durations[keep][None, :]])
    ends = np.asarray(integrator.map(int(keep.size), "serial")(x0=starts, p=params)["xf"],
                      dtype=float)  # (nx, n*(points-1))
    states = np.hstack([starts, ends])
    inputs_all = np.hstack([inputs, np.repeat(inputs, points - 1, axis=1)])
    values = _constraint_function(model)(states, inputs_all,
                                         _parameter_columns(trajectory, states.shape[1]))
    return np.asarray(values, dtype=float).reshape(3, -1).max(axis=1)
