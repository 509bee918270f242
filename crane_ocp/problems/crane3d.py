"""Time-optimal 3D transfers of the overhead crane of Ban et al. (2005), with and without the
Lyapunov motor constraints (30)-(32), and the link to Hong et al.'s pendulum problem.

Transfers
---------
:func:`crane3d_problem` states the move of :func:`~crane_ocp.models.overhead_crane` (16)
from ``(x0, y0, l0)`` at rest to ``(x1, y1, l1)`` at rest with the load hanging still (zero
swing and swing rate in both directions), all three drives moving at once, in minimum time,
with motor voltage bounds and optional speed, acceleration and rope-length bounds. Every
variant has the same two free-duration stages of ``intervals / 2`` control intervals each,
so the variants are discretised alike and differ only by their constraints:

``"unconstrained"``
    No motor constraint in either stage (the stage boundary is only a grid node).
``"lyapunov-braking"``
    A drive stage without constraints, then a braking stage in which (30)-(32),
    ``x_v x_v' <= 0`` for every motor, hold (:func:`crane_ocp.lyapunov.motor_path_constraints`,
    imposed at both ends of every interval).
``"lyapunov-consistent"``
    An accelerating stage in which every motor's speed and acceleration share their sign
    (``x_v x_v' >= 0``), then a braking stage with (30)-(32): the speed of each motor rises in
    magnitude, then falls, without notches (the 3D analogue of bang-off-bang).

Why the consistent variant is stated with linear constraints. From rest, ``|x_v|``
non-decreasing and then non-increasing lets a speed never change sign (it would have to pass
through zero, and ``|x_v|`` cannot return to zero in the first stage nor leave it in the
second), so it keeps the sign ``s_v = sign(target - start)`` of its axis, and an axis that
does not move never moves. The product inequalities are therefore equivalent to the linear
ones ``s_v x_v >= 0`` (node bounds) and ``s_v x_v' >= 0`` (first stage), ``s_v x_v' <= 0``
(second stage) at the left end of every interval, with ``x_v' = (r K u - x_v)/tau``; under a
constant voltage ``x_v`` moves monotonically and ``x_v'`` keeps its sign on the interval, so
these hold on whole intervals. IPOPT solves this form in about a hundred iterations; in the
product form it took several hundred to over a thousand and ended in different local optima.

Bounds on whole intervals. Under a constant voltage a drive's speed moves monotonically and
its acceleration decays in magnitude, so speed bounds at the nodes and acceleration bounds at
the left end of every interval hold on the whole interval. Rope-length bounds are imposed at
the nodes only: where the rope speed changes sign inside an interval the rope can pass a bound
between nodes (the dense violation is reported).

Why a second, lexicographic solve. The time is usually decided by one axis (for the default
move the hoist: its voltage is bang-bang, one switch); the other axes have slack and their
minimum-time voltages are not unique, so their "structure" would be an accident of the
solver. :class:`Crane3DSolver` therefore solves (1) minimum time ``T*``, then (2) minimum
control effort ``integral of (u_x^2 + u_y^2 + u_z^2) dt`` (V^2 s) subject to the same
constraints and the total time ``T* (1 + EFFORT_TIME_SLACK)`` (relative slack 1e-6: at exactly
``T*`` the deciding axis has a single feasible control and the NLP is degenerate). The stage
boundary stays free and the total is pinned by a clock state; the braking stage of
``"lyapunov-braking"`` is stated in (2) by the linear constraints with the speed signs found in
(1). The reported structure per axis is that of (2), the reported minimum time that of (1).

Local optima. The grid problem has local optima: with free stage durations IPOPT may or may
not put a node on the switch of the deciding axis (a few ms apart at N = 200), and a
constrained variant can then come out faster than the unconstrained one.
:meth:`Crane3DSolver.compare` re-solves the unconstrained problem from such a variant (whose
solution is feasible for it), so no variant is reported faster than the unconstrained one
beyond IPOPT's accuracy (:data:`TIME_TOLERANCE`).

Exactness of the motor constraints. The NLP propagates (16) by RK4, which differs from the
exact drive solution ``x_v(t) = rKu + (x_v(0) - rKu) e^{-t/tau}`` by the RK4 error (about
``1e-7 m/s`` per interval at N = 100). Where a speed is braked to exactly zero at a node, the
exact motion overshoots zero by that much, and ``x_v x_v'`` is positive by ``~1e-6 m^2/s^3``.
The reported voltages are therefore the optimised ones *projected* interval by interval, along
the exact drive solution, onto the voltages for which the constraints of each stage hold on
the whole interval (:func:`crane_ocp.lyapunov.limit_voltage` with ``sample_time`` in braking
stages; no deceleration below the holding voltage in accelerating stages). The projection
moves the voltages by the RK4 error only (reported as ``voltage_correction_max_V``, below
1e-3 V at N = 100); after it the constraints hold under dense CVODES re-simulation
(:data:`CHECK_TOLERANCE`) to about 1e-11 m^2/s^3, and the violation of the unprojected voltages
is reported beside it.

Reports. :class:`Crane3DResult` re-simulates the projected voltages by CVODES on (16) and,
from the mapped initial state (:func:`spherical_state`), on the fully nonlinear
:func:`~crane_ocp.models.spherical_crane`, followed by one free pendulum period at 0 V; the
residual swing is the largest total swing angle in that free period. :class:`Crane3DComparison`
holds the variants and their time costs against the unconstrained optimum. On (16) the residual
is the grid error (about 1e-5 deg at N = 100). On the spherical crane it is larger (0.4 deg for
the default move): the time-optimal move swings by about 15 deg, and (16) drops the term
``l'' (X - x)/l`` (assumption 3 of Ban et al.), which the hoist's bang-bang makes large; the
optimum even moves the hoist when the rope length is the same at both ends, because in (16)
the rope length tunes the pendulum. With the hoist held and swings of a few degrees the two
models agree to about 1e-3 of the swing.

Link to the pendulum
--------------------
:func:`pendulum_link` solves, on (16), the trolley alone (girder and hoist voltages 0, fixed
rope) from rest to the full speed ``vmax`` with zero swing (``X - x = 0``, ``X' = x'``), with
the acceleration bound ``|x''| <= a_max`` (or ``0 <= x'' <= a_max``) as a path constraint and a
voltage limit that does not bind (``r K V >= vmax + tau a_max``): it is Hong et al.'s problem
(7)-(9), because (16) gives ``phi'' + (g/l) phi = -x''/l`` for ``phi = (X - x)/l`` and the
voltage ``u = (tau x'' + x')/(r K)`` realises any admissible acceleration.

The grid solution has piecewise-constant *voltage*, so on an arc where the acceleration bound
is active the acceleration is ``a_max`` only at the left end of each interval and relaxes as
``e^{-t/tau}`` inside it: the grid optimum is slower by ``O(h/tau)``, and its accuracy is
first order. At l = 20 m, vmax = 3 m/s, a_max = 1 m/s^2, tau = 0.5 s and N = 100 the grid's
final time is 0.12 s (bang-bang) / 0.09 s (bang-off-bang) too long, halving with every
doubling of N, and its angles (switches read to half an interval) are within 0.1 rad
(bang-bang: xi 0.046, eta 0.008 rad).
:func:`pendulum_link` then *refines* with the general
:func:`~crane_ocp.structure.refine`: the arc detector finds where the acceleration constraint
holds the voltage (``A+``/``A-``/``A0``) and where the voltage is on its bound (``V+``/``V-``),
and the refinement solves one stage per arc with free durations, the voltage on an
acceleration arc following the law that keeps the acceleration exactly on its bound
(``u = (tau a + x')/(rK)``, affine in time), propagated by CVODES at 1e-12. The refined angles match
Hong's closed forms to about 1e-10 rad (tested to 1e-6), independently confirmed by exact
propagation of Hong's pendulum over the refined arcs, and the refined voltage (extreme at the
arc ends) is checked against its limit. Without binding the time constant changes nothing but
the grid error. When the voltage limit or the time constant make the voltage bind
(``r K V < vmax + tau a_max``), a ``V+`` arc (acceleration decaying) appears at the end, the
notch and middle arc shift, and the optimum is slower than Hong's; :func:`link_study`
tabulates this.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import (
    InfeasibleProblemError,
    InvalidParameterError,
    ValidityError,
    require_choice,
    require_finite,
    require_integer,
    require_positive,
)
from crane_ocp.lyapunov import (
    MOTOR_AXES,
    limit_voltage,
    motor_constraints,
    motor_path_constraints,
    motor_speed_after,
    shortest_time_constant,
)
from crane_ocp.models import GRAVITY, Model, Symbol, overhead_crane, spherical_crane
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.problem import FreeTime, Lagrange, PathConstraint, Problem, Stage
from crane_ocp.problems.ban_simulation import swing_angle
from crane_ocp.simulate import (
    PiecewiseConstant,
    Trajectory,
    propagate_linear_pendulum,
    simulate,
)
from crane_ocp.solution import Solution
from crane_ocp.structure import Structure, detect_structure
from crane_ocp.structure import refine as refine_structure
from crane_ocp.transcription import (
    CVODES,
    RK4,
    Guess,
    MultipleShooting,
    SolverOptions,
    TranscribedProblem,
    build,
)

__all__ = [
    "VARIANTS",
    "LINK_MODES",
    "TIME_TOLERANCE",
    "EFFORT_TIME_SLACK",
    "Crane3DSpec",
    "AxisStructure",
    "Crane3DResult",
    "Crane3DComparison",
    "Crane3DSolver",
    "crane3d_spec",
    "crane3d_problem",
    "solve_crane3d",
    "compare_crane3d",
    "crane_state",
    "spherical_state",
    "axis_structure",
    "LinkArc",
    "PendulumLink",
    "LinkSolver",
    "pendulum_link",
    "link_study",
]

#: The transfer variants of issue 5, in report order.
VARIANTS: tuple[str, ...] = ("unconstrained", "lyapunov-braking", "lyapunov-consistent")

#: Acceleration bounds of the pendulum link: ``|x''| <= a_max`` or ``0 <= x'' <= a_max``.
LINK_MODES: tuple[str, ...] = ("bang-bang", "bang-off-bang")

_AXIS_NAMES = tuple(axis.name for axis in MOTOR_AXES)
_POSITION_STATES = ("trolley_position", "girder_position", "rope_length")
_SPEED_STATES = tuple(axis.speed_state for axis in MOTOR_AXES)
_VOLTAGES = tuple(axis.voltage_input for axis in MOTOR_AXES)
_STAGE_NAMES = {
    "unconstrained": ("first", "second"),
    "lyapunov-braking": ("drive", "braking"),
    "lyapunov-consistent": ("accelerating", "braking"),
}
# Motor requirement per stage: None, "brake" (x_v x_v' <= 0) or "accelerate" (x_v x_v' >= 0).
_REQUIREMENTS = {
    "unconstrained": (None, None),
    "lyapunov-braking": (None, "brake"),
    "lyapunov-consistent": ("accelerate", "brake"),
}
#: Relative tolerance on final times when variants are compared (IPOPT's accuracy on T).
TIME_TOLERANCE = 1e-7
#: Relative slack on the total time of the minimum-effort solve (step 2).
EFFORT_TIME_SLACK = 1e-6
#: CVODES tolerances (absolute and relative) of the re-simulations that check a result.
CHECK_TOLERANCE = 1e-14
#: Largest terminal error after re-simulation on (16) for a result to count as a success:
#: positions and rope length (m), speeds (m/s). The RK4 grid meets it by orders of magnitude
#: (about 1e-6 at N = 100); a grid whose intervals are long against the motor time constants
#: (RK4 unstable for ``h > 2.8 tau``) misses it, and the result then reports failure.
TERMINAL_TOLERANCE = {"position_m": 1e-3, "speed_m_s": 1e-3}


# ------------------------------------------------------------------------------ models
@functools.cache
def _crane() -> Model:
    return overhead_crane()


@functools.cache
def _spherical() -> Model:
    return spherical_crane()


@functools.cache
def _timed_crane() -> Model:
    """(16) with a clock state ``clock' = 1`` (s): pins the total time of the effort solve."""
    base = _crane()
    clock = ca.SX.sym("clock")
    return Model(
        name="overhead_crane_timed",
        states=(*base.states, Symbol("clock", "s", "time since the start of the transfer")),
        inputs=base.inputs,
        parameters=base.parameters,
        x=ca.vertcat(base.x, clock),
        u=base.u,
        p=base.p,
        rhs=ca.vertcat(base.rhs, ca.SX(1.0)),
        expressions=base.expressions,
        expression_units=base.expression_units,
    )


@functools.cache
def _effort_expression() -> ca.SX:
    return ca.sumsqr(_crane().u)


@functools.cache
def _lyapunov_constraints() -> tuple[PathConstraint, ...]:
    return motor_path_constraints(_crane())


@functools.cache
def _rate_constraint(axis: int, lower: float, upper: float, enforce: str) -> PathConstraint:
    """``lower <= x_v' <= upper`` for drive ``axis`` (cached: identical objects share a build)."""
    model = _crane()
    index = model.state_index(_SPEED_STATES[axis])
    return PathConstraint(model.rhs[index], lower=lower, upper=upper,
                          name=f"{_AXIS_NAMES[axis]}_acceleration", enforce=enforce)


@functools.cache
def _motor_product_function() -> ca.Function:
    model = _crane()
    products = ca.vertcat(*(c.expression for c in motor_constraints(model)))
    return ca.Function("motor_products", [model.x, model.u, model.p], [products])


def _drive_constants(parameters: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    model = _crane()

    def column(field_name: str) -> np.ndarray:
        return np.array([parameters[model.parameter_index(getattr(axis, field_name))]
                         for axis in MOTOR_AXES])

    return column("radius"), column("gain"), column("time_constant")


# ------------------------------------------------------------------------- states
def crane_state(position: Sequence[float]) -> dict[str, float]:
    """State of (16) at rest at ``(x, y, l)`` with the load hanging still, by state name.

    Parameters
    ----------
    position : sequence of 3 floats
        Trolley position x (m), girder position y (m), rope length l (m, > 0).

    Returns
    -------
    dict of str to float
    """
    x, y, length = _triple("position", position)
    require_positive("position[2] (rope length)", length)
    return {"trolley_position": x, "trolley_speed": 0.0, "girder_position": y,
            "girder_speed": 0.0, "rope_length": length, "rope_speed": 0.0,
            "load_x": x, "load_x_speed": 0.0, "load_y": y, "load_y_speed": 0.0}


def spherical_state(state: Sequence[float] | np.ndarray) -> np.ndarray:
    """Map a state of :func:`~crane_ocp.models.overhead_crane` to one of
    :func:`~crane_ocp.models.spherical_crane`.

    The drive states are copied; the load, given by its horizontal offsets
    ``X - x, Y - y`` and their rates in (16), is put on the sphere of radius ``l`` below the
    suspension point (rope taut) with the same horizontal position and horizontal velocity::

        theta_y  = asin((Y - y) / l)
        theta_x  = atan2(X - x, sqrt(l^2 - (X - x)^2 - (Y - y)^2))
        theta_y' = (Y' - y' - l' sin(theta_y)) / (l cos(theta_y))
        theta_x' = (X' - x' - l' sin(theta_x) cos(theta_y) + l sin(theta_x) sin(theta_y)
                    theta_y') / (l cos(theta_x) cos(theta_y))

    (the inverse of the load-velocity expressions of the spherical model).

    Parameters
    ----------
    state : array_like, shape (10,)
        ``[x, x', y, y', l, l', X, X', Y, Y']`` (m, m/s).

    Returns
    -------
    numpy.ndarray, shape (10,)
        ``[x, x', y, y', l, l', theta_x, theta_x', theta_y, theta_y']`` (m, m/s, rad, rad/s).
    """
    values = np.asarray(state, dtype=float).ravel()
    if values.size != 10 or not np.all(np.isfinite(values)):
        raise InvalidParameterError("state", "must be 10 finite numbers of (16)", values.tolist())
    x, vx, y, vy, length, vl, load_x, load_vx, load_y, load_vy = values
    if not length > 0:
        raise InvalidParameterError("state[4] (rope length)", "must be > 0 m", length)
    dx, dy = load_x - x, load_y - y
    if math.hypot(dx, dy) >= length:
        raise InvalidParameterError("state", "the load is farther from the suspension point "
                                    "than the rope length", math.hypot(dx, dy))
    theta_y = math.asin(dy / length)
    theta_x = math.atan2(dx, math.sqrt(length**2 - dx**2 - dy**2))
    sx, cx, sy, cy = math.sin(theta_x), math.cos(theta_x), math.sin(theta_y), math.cos(theta_y)
    rate_y = (load_vy - vy - vl * sy) / (length * cy)
    rate_x = (load_vx - vx - vl * sx * cy + length * sx * sy * rate_y) / (length * cx * cy)
    return np.array([x, vx, y, vy, length, vl, theta_x, rate_x, theta_y, rate_y])


def _triple(name: str, values: Any) -> tuple[float, float, float]:
    try:
        items = list(values)
    except TypeError:
        raise InvalidParameterError(name, "must be 3 numbers", values) from None
    if len(items) != 3:
        raise InvalidParameterError(name, "must be 3 numbers", values)
    a, b, c = (require_finite(f"{name}[{i}]", v) for i, v in enumerate(items))
    return a, b, c


def _per_axis(name: str, value: Any, *, optional: bool) -> tuple[float | None, ...]:
    """A positive limit for every axis from a number or 3 entries (``None`` = no limit)."""
    if value is None:
        if optional:
            return (None, None, None)
        raise InvalidParameterError(name, "is required", value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        items: list[Any] = [value] * 3
    else:
        try:
            items = list(value)
        except TypeError:
            raise InvalidParameterError(name, "must be a number or 3 numbers", value) from None
        if len(items) != 3:
            raise InvalidParameterError(name, "must be a number or 3 numbers (trolley, girder, "
                                        "hoist)", value)
    out: list[float | None] = []
    for axis, item in zip(_AXIS_NAMES, items, strict=True):
        if item is None and optional:
            out.append(None)
        else:
            out.append(require_positive(f"{name}[{axis}]", item))
    return tuple(out)


# ---------------------------------------------------------------------------- specs
@dataclass(frozen=True)
class Crane3DSpec:
    """A validated 3D transfer, in SI units.

    Build it with :func:`crane3d_spec`, which checks every number before any solve.

    Attributes
    ----------
    start, target : tuple of 3 floats
        ``(x, y, l)``: trolley position (m), girder position (m), rope length (m).
    voltage_limits : tuple of 3 floats
        ``|u_v| <= U_v`` (V), trolley, girder, hoist.
    speed_limits, acceleration_limits : tuple of 3 (float or None)
        ``|x_v'| <= s_v`` (m/s) at the nodes, ``|x_v''| <= a_v`` (m/s^2) as a path constraint;
        ``None`` for none. Both hold on whole intervals: under a constant voltage the speed is
        monotone and the acceleration decays in magnitude.
    rope_length_bounds : tuple of 2 floats
        ``lower <= l <= upper`` (m) at the nodes.
    parameters : mapping of str to float
        Overrides of :func:`~crane_ocp.models.overhead_crane` parameters.
    parameter_vector : numpy.ndarray
        The full, validated parameter vector.
    """

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    voltage_limits: tuple[float, float, float]
    speed_limits: tuple[float | None, float | None, float | None]
    acceleration_limits: tuple[float | None, float | None, float | None]
    rope_length_bounds: tuple[float, float]
    parameters: Mapping[str, float]
    parameter_vector: np.ndarray = field(repr=False, compare=False)

    @property
    def displacements(self) -> np.ndarray:
        """``target - start`` per axis (m)."""
        return np.subtract(self.target, self.start)

    @property
    def directions(self) -> tuple[int, int, int]:
        """Sign of every axis' displacement (+1, -1 or 0)."""
        a, b, c = (int(np.sign(d)) for d in self.displacements)
        return a, b, c

    def time_guess(self) -> float:
        """A rough minimum time (s): the slowest axis at full speed plus a quarter period."""
        radius, gain, tau = _drive_constants(self.parameter_vector)
        gravity = float(self.parameter_vector[_crane().parameter_index("gravity")])
        times = []
        for j, distance in enumerate(np.abs(self.displacements)):
            speed = radius[j] * gain[j] * self.voltage_limits[j]
            if self.speed_limits[j] is not None:
                speed = min(speed, self.speed_limits[j])
            extra = 2.0 * tau[j]
            if self.acceleration_limits[j] is not None:
                extra += speed / self.acceleration_limits[j]
            times.append(distance / speed + extra)
        period = 2 * math.pi * math.sqrt(max(self.start[2], self.target[2]) / gravity)
        return max(times) + 0.25 * period


def crane3d_spec(
    *,
    start: Sequence[float],
    target: Sequence[float],
    voltage_limits: float | Sequence[float] = 10.0,
    speed_limits: float | Sequence[float | None] | None = None,
    acceleration_limits: float | Sequence[float | None] | None = None,
    rope_length_bounds: Sequence[float] = (1.0, math.inf),
    parameters: Mapping[str, float] | None = None,
) -> Crane3DSpec:
    """Validate a 3D transfer; every rule is checked here, before any solver runs.

    Parameters
    ----------
    start, target : sequence of 3 floats
        ``(x, y, l)`` at rest: trolley position (m), girder position (m), rope length (m).
    voltage_limits : float or 3 floats
        Motor voltage bounds ``|u| <= U`` (V), > 0.
    speed_limits : float or 3 (float or None), optional
        Drive speed bounds (m/s), > 0.
    acceleration_limits : float or 3 (float or None), optional
        Drive acceleration bounds (m/s^2), > 0.
    rope_length_bounds : 2 floats
        ``0 < lower < upper`` (m); ``upper`` may be ``inf``. Both rope lengths must lie inside.
    parameters : mapping, optional
        :func:`~crane_ocp.models.overhead_crane` parameters by name (radius m, gain rad/(s V),
        time constant s, gravity m/s^2; each > 0).

    Returns
    -------
    Crane3DSpec

    Raises
    ------
    InvalidParameterError
        NaN or infinite positions, non-positive limits, radii, gains, time constants or
        gravity, unknown parameter names, a target equal to the start.
    InfeasibleProblemError
        A rope length outside ``rope_length_bounds`` (the target cannot be reached).
    """
    x0 = _triple("start", start)
    x1 = _triple("target", target)
    try:
        lower, upper = (float(v) for v in rope_length_bounds)
    except (TypeError, ValueError):
        raise InvalidParameterError("rope_length_bounds", "must be 2 numbers (m)",
                                    rope_length_bounds) from None
    require_positive("rope_length_bounds[0]", lower)
    if math.isnan(upper) or not upper > lower:
        raise InvalidParameterError("rope_length_bounds[1]", f"must be > lower = {lower:g} m",
                                    upper)
    for label, point in (("start", x0), ("target", x1)):
        require_positive(f"{label}[2] (rope length)", point[2])
        if not lower <= point[2] <= upper:
            raise InfeasibleProblemError(
                f"{label}[2] (rope length)",
                f"outside rope_length_bounds [{lower:g}, {upper:g}] m: unreachable", point[2])
    if x0 == x1:
        raise InvalidParameterError("target", "equals the start: there is nothing to move", x1)
    volts = _per_axis("voltage_limits", voltage_limits, optional=False)
    speeds = _per_axis("speed_limits", speed_limits, optional=True)
    accelerations = _per_axis("acceleration_limits", acceleration_limits, optional=True)
    given = dict(parameters or {})
    vector = _crane().parameter_values(given)
    vector.setflags(write=False)
    return Crane3DSpec(x0, x1, volts, speeds, accelerations,  # type: ignore[arg-type]
                        (lower, upper), given, vector)


def _stage_intervals(intervals: int) -> tuple[int, int]:
    total = require_integer("intervals", intervals, minimum=4)
    return total - total // 2, total // 2


def crane3d_problem(spec: Crane3DSpec, *, variant: str = "unconstrained",
                     intervals: int = 100) -> Problem:
    """The minimum-time transfer of ``spec`` as a two-stage :class:`~crane_ocp.problem.Problem`.

    Parameters
    ----------
    spec : Crane3DSpec
    variant : {"unconstrained", "lyapunov-braking", "lyapunov-consistent"}
        See the module docstring.
    intervals : int
        Control intervals N over both stages (``N - N//2`` and ``N//2``), >= 4.

    Returns
    -------
    Problem
        On :func:`~crane_ocp.models.overhead_crane` with free stage durations.
    """
    require_choice("variant", variant, VARIANTS)
    if not isinstance(spec, Crane3DSpec):
        raise InvalidParameterError("spec", "must be a Crane3DSpec (use crane3d_spec)",
                                    type(spec).__name__)
    counts = _stage_intervals(intervals)
    stages = _stages(spec, variant, counts)
    return Problem(_crane(), stages, initial_state=crane_state(spec.start),
                   final_state=crane_state(spec.target), parameters=dict(spec.parameters))


def _stages(spec: Crane3DSpec, variant: str, counts: tuple[int, int], *,
            durations: Sequence[float] | None = None,
            braking_directions: Sequence[int] | None = None) -> list[Stage]:
    """The two stages of a variant. The path-constraint objects are cached, so problems of one
    structure share a build; they are expressions of (16)'s symbols, which the timed model of
    the effort solve shares.

    ``braking_directions`` (the sign of every speed in the braking stage, known after the
    minimum-time solve) states the braking stage of ``"lyapunov-braking"`` by the linear
    constraints ``s_v x_v >= 0``, ``s_v x_v' <= 0`` (equivalent: a braked speed cannot change
    sign) instead of the products.
    """
    guess = spec.time_guess()
    durations = durations if durations is not None else (0.5 * guess, 0.5 * guess)
    lower, upper = spec.rope_length_bounds
    base_bounds: dict[str, tuple[float, float]] = {"rope_length": (lower, upper)}
    for j, limit in enumerate(spec.speed_limits):
        if limit is not None:
            base_bounds[_SPEED_STATES[j]] = (-limit, limit)
    common = [_rate_constraint(j, -a, a, "nodes")
              for j, a in enumerate(spec.acceleration_limits) if a is not None]
    inputs = {name: (-v, v) for name, v in zip(_VOLTAGES, spec.voltage_limits, strict=True)}
    stages = []
    for s in range(2):
        bounds = dict(base_bounds)
        fixed: dict[str, float] = {}
        constraints = list(common)
        requirement = _REQUIREMENTS[variant][s]
        directions: Sequence[int] | None = None
        if variant == "lyapunov-consistent":
            directions = spec.directions
        elif requirement == "brake" and braking_directions is not None:
            directions = braking_directions
        elif requirement == "brake":
            constraints += list(_lyapunov_constraints())
        if requirement is not None and directions is not None:
            for j, direction in enumerate(directions):
                if direction == 0:
                    fixed[_VOLTAGES[j]] = 0.0  # an axis at rest stays at rest
                    continue
                lo, hi = bounds.get(_SPEED_STATES[j], (-math.inf, math.inf))
                bounds[_SPEED_STATES[j]] = (0.0, hi) if direction > 0 else (lo, 0.0)
                rising = (requirement == "accelerate") == (direction > 0)
                constraints.append(_rate_constraint(j, 0.0, math.inf, "nodes") if rising
                                   else _rate_constraint(j, -math.inf, 0.0, "nodes"))
        stages.append(Stage(
            duration=FreeTime(max(float(durations[s]), 1e-3)), intervals=counts[s],
            input_bounds=inputs, state_bounds=bounds, fixed_inputs=fixed,
            path_constraints=tuple(constraints), name=_STAGE_NAMES[variant][s],
        ))
    return stages


def _braking_directions(solution: Solution, variant: str) -> tuple[int, int, int] | None:
    """Sign of every motor speed in the braking stage of a braking-variant solution."""
    if variant != "lyapunov-braking":
        return None
    first = solution.intervals[0]
    out = []
    for name in _SPEED_STATES:
        speeds = solution.states[_crane().state_index(name), first:]
        peak = speeds[int(np.argmax(np.abs(speeds)))]
        out.append(0 if abs(peak) <= 1e-9 else int(np.sign(peak)))
    a, b, c = out
    return a, b, c


def _signature(spec: Crane3DSpec, variant: str,
               braking_directions: Sequence[int] | None = None) -> tuple[Any, ...]:
    """What decides the NLP's structure besides the interval counts."""
    directions = spec.directions if variant == "lyapunov-consistent" else None
    return (variant, directions, braking_directions, spec.acceleration_limits)


# ------------------------------------------------------------------------ structure
@dataclass(frozen=True)
class AxisStructure:
    """The arcs of one motor voltage: on its upper bound (``+``), lower bound (``-``) or inside
    (``0``).

    Attributes
    ----------
    axis : str
        ``"trolley"``, ``"girder"`` or ``"hoist"``.
    arcs : tuple of (str, float, float)
        ``(level, start, end)`` with times in s; a switch inside an interval between the two
        bounds is placed from the voltage's area on that interval.
    """

    axis: str
    arcs: tuple[tuple[str, float, float], ...]

    @property
    def sequence(self) -> str:
        """Levels joined by spaces, e.g. ``"- +"``."""
        return " ".join(level for level, _, _ in self.arcs)

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s) at which the level changes."""
        return tuple(start for _, start, _ in self.arcs[1:])

    def as_dict(self) -> dict[str, Any]:
        return {"sequence": self.sequence, "switch_times_s": list(self.switch_times),
                "arcs": [{"level": lv, "start_s": a, "end_s": b} for lv, a, b in self.arcs]}


def axis_structure(solution: Solution) -> tuple[AxisStructure, ...]:
    """Arcs of every motor voltage of a solution, from the general detector
    :func:`~crane_ocp.structure.detect_structure` (bounds from the solution's stages; a switch
    inside an interval between the two bounds is placed from the voltage's area on it).

    Returns
    -------
    tuple of AxisStructure
        Trolley, girder and hoist.
    """
    structure = detect_structure(solution)
    return tuple(AxisStructure(axis, structure.input_arcs(name))
                 for axis, name in zip(_AXIS_NAMES, solution.model.input_names, strict=True))


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Crane3DResult:
    """One solved variant of a 3D transfer, re-simulated and checked.

    Attributes
    ----------
    variant : str
    spec : Crane3DSpec
    minimum_time : Solution
        The minimum-time solve (step 1).
    solution : Solution
        The reported solution: the minimum-effort solve at the minimum time (step 2) when it
        was asked for and succeeded, else ``minimum_time``. On
        :func:`~crane_ocp.models.overhead_crane`; its stage durations are those found.
    effort_refined : bool
        True when ``solution`` comes from step 2.
    effort_status : str or None
        IPOPT status of step 2 (``None`` when not run).
    voltages : PiecewiseConstant
        The reported voltages (V), rows trolley, girder, hoist, projected onto the motor
        constraints of their stage (module docstring).
    voltage_correction : float
        Largest change made by that projection (V).
    trajectory : Trajectory
        CVODES re-simulation of ``voltages`` on (16), followed by ``free_duration`` at 0 V.
    spherical_trajectory : Trajectory
        The same on :func:`~crane_ocp.models.spherical_crane` from the mapped initial state.
    free_duration : float
        One pendulum period at the target rope length (s).
    structure : tuple of AxisStructure
        Voltage arcs of ``solution`` per axis.
    lyapunov_violation : float or None
        Largest violation (m^2/s^3) of the motor inequalities of each stage (``x_v x_v' <= 0``
        in braking stages, ``>= 0`` in accelerating stages) at the dense points of
        ``trajectory``; ``None`` for the unconstrained variant.
    lyapunov_violation_unprojected : float or None
        The same for the optimiser's voltages before the projection.
    lyapunov_increase : float or None
        Largest increase of ``V = (x2^2 + x4^2 + x6^2)/2`` (28) between dense points of the
        braking stage (m^2/s^2); <= 0 when V never increases there.
    violations : dict of str to float
        Largest violation on the dense trajectory of the speed bounds (m/s), acceleration
        bounds (m/s^2) and rope-length bounds (m) (0 when none is set or none is violated).
    terminal_error : dict of str to float
        Largest ``|x(T) - target|`` after re-simulation on (16): positions (m) and speeds (m/s).
    swing : dict of str to float
        ``max_small``, ``max_nonlinear``: largest total swing angle during the transfer (rad);
        ``residual_small``, ``residual_nonlinear``: largest total swing angle in the free
        period after it (rad).
    """

    variant: str
    spec: Crane3DSpec
    minimum_time: Solution
    solution: Solution
    effort_refined: bool
    effort_status: str | None
    voltages: PiecewiseConstant
    voltage_correction: float
    trajectory: Trajectory
    spherical_trajectory: Trajectory
    free_duration: float
    structure: tuple[AxisStructure, ...]
    lyapunov_violation: float | None
    lyapunov_violation_unprojected: float | None
    lyapunov_increase: float | None
    violations: Mapping[str, float]
    terminal_error: Mapping[str, float]
    swing: Mapping[str, float]

    @property
    def accurate(self) -> bool:
        """True when the re-simulation on (16) reaches the target within
        :data:`TERMINAL_TOLERANCE`: the grid's propagation is faithful to the model."""
        return all(self.terminal_error[k] <= tol for k, tol in TERMINAL_TOLERANCE.items())

    @property
    def success(self) -> bool:
        """True when the minimum-time solve is optimal and :attr:`accurate`."""
        return self.minimum_time.success and self.accurate

    @property
    def status(self) -> str:
        """IPOPT's status, or why an optimal grid solution is still not a result."""
        status = self.minimum_time.status.status
        if not self.minimum_time.success or self.accurate:
            return status
        error = self.terminal_error
        solution = self.minimum_time
        longest = max(d / n for d, n in zip(solution.stage_durations, solution.intervals,
                                            strict=True))
        tau = shortest_time_constant(solution.model, solution.parameters)
        return (f"Inaccurate_Discretisation (IPOPT: {status}; re-simulated on (16) the move "
                f"misses the target by {error['position_m']:.1e} m and "
                f"{error['speed_m_s']:.1e} m/s, tolerance {TERMINAL_TOLERANCE['position_m']:g}:"
                f" intervals up to {longest:.3g} s long against a motor time constant of "
                f"{tau:g} s; use more intervals)")

    @property
    def final_time(self) -> float:
        """Minimum transfer time (s)."""
        return self.minimum_time.final_time

    @property
    def stage_durations(self) -> tuple[float, ...]:
        """Stage durations of the reported solution (s)."""
        return self.solution.stage_durations

    @property
    def stage_names(self) -> tuple[str, str]:
        first, second = _STAGE_NAMES[self.variant]
        return first, second

    def as_dict(self, reference: Crane3DResult | None = None) -> dict[str, Any]:
        """JSON-ready dictionary (the ``crane-ocp crane3d --json`` output of one variant).

        Parameters
        ----------
        reference : Crane3DResult, optional
            The unconstrained result; adds ``time_cost_s`` and ``time_cost_relative``.
        """
        t = self.final_time
        cost = None if reference is None else t - reference.final_time
        first = self.minimum_time
        out: dict[str, Any] = {
            "success": self.success,
            "status": self.status,
            "variant": self.variant,
            "start": list(self.spec.start),
            "target": list(self.spec.target),
            "final_time_s": t,
            "time_cost_s": cost,
            "time_cost_relative": None if cost is None else cost / reference.final_time,
            "stage_names": list(self.stage_names),
            "stage_durations_s": list(self.stage_durations),
            "lyapunov_max_violation": self.lyapunov_violation,
            "lyapunov_max_violation_unprojected": self.lyapunov_violation_unprojected,
            "lyapunov_max_increase_m2_s2": self.lyapunov_increase,
            "voltage_correction_max_V": self.voltage_correction,
            "residual_swing_deg": math.degrees(self.swing["residual_small"]),
            "residual_swing_nonlinear_deg": math.degrees(self.swing["residual_nonlinear"]),
            "max_swing_deg": math.degrees(self.swing["max_small"]),
            "max_swing_nonlinear_deg": math.degrees(self.swing["max_nonlinear"]),
            "constraint_violations": dict(self.violations),
            "terminal_error": dict(self.terminal_error),
            "structure": {s.axis: s.as_dict() for s in self.structure},
            "minimum_time_solve": {
                "status": first.status.status, "iterations": first.iterations,
                "solve_time_s": first.solve_time, "build_time_s": first.build_time,
            },
            "effort_solve": None if self.effort_status is None else {
                "status": self.effort_status, "used": self.effort_refined,
                "iterations": self.solution.iterations if self.effort_refined else None,
                "solve_time_s": self.solution.solve_time if self.effort_refined else None,
                "effort_V2s": self.solution.objective if self.effort_refined else None,
            },
            "intervals": sum(first.intervals),
        }
        return out


@dataclass(frozen=True, eq=False)
class Crane3DComparison:
    """Every requested variant of one transfer, with time costs against the unconstrained one.

    Attributes
    ----------
    results : tuple of Crane3DResult
        In the order of :data:`VARIANTS` (the unconstrained one always included).
    unconstrained_resolved_from : str or None
        When a constrained variant came out faster than the unconstrained solve (a worse local
        optimum of the latter), the unconstrained problem was re-solved from that variant's
        solution, which is feasible for it; its name, else ``None``.
    """

    results: tuple[Crane3DResult, ...]
    unconstrained_resolved_from: str | None = None

    def result(self, variant: str) -> Crane3DResult:
        """The result of ``variant``."""
        require_choice("variant", variant, [r.variant for r in self.results])
        return next(r for r in self.results if r.variant == variant)

    @property
    def reference(self) -> Crane3DResult:
        """The unconstrained result."""
        return self.result("unconstrained")

    @property
    def success(self) -> bool:
        return all(r.success for r in self.results)

    @property
    def status(self) -> str:
        failed = [f"{r.variant}: {r.status}" for r in self.results if not r.success]
        return "; ".join(failed) if failed else "Solve_Succeeded"

    def time_costs(self) -> dict[str, float]:
        """``T(variant) - T(unconstrained)`` (s) per variant."""
        reference = self.reference.final_time
        return {r.variant: r.final_time - reference for r in self.results}

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``crane-ocp crane3d --variant all --json``)."""
        reference = self.reference
        return {
            "success": self.success,
            "status": self.status,
            "start": list(reference.spec.start),
            "target": list(reference.spec.target),
            "unconstrained_resolved_from": self.unconstrained_resolved_from,
            "time_tolerance_relative": TIME_TOLERANCE,
            "variants": [r.as_dict(reference) for r in self.results],
        }


# ----------------------------------------------------------------------------- solver
class Crane3DSolver:
    """Builds the transfer NLPs once per structure and solves, checks and compares variants.

    Parameters
    ----------
    intervals : int
        Control intervals N over both stages, >= 4.
    substeps : int
        RK4 steps per interval.
    options : SolverOptions, optional
        IPOPT options of both solves. Default: :class:`SolverOptions` with IPOPT's own bound
        relaxation (``bound_relax_factor = 1e-8``): the sign bounds ``s_v x_v >= 0`` of the
        Lyapunov-consistent variant are active from the start (the drives start at rest) and
        IPOPT's restoration phase fails on some moves without the relaxation (e.g.
        (0, 0, 15) -> (30, 5, 15)). The results are re-simulated and checked either way.
    minimise_effort : bool
        Run the lexicographic second solve (minimum effort at the minimum time).
    points_per_interval : int
        Dense points per interval of the re-simulations.

    Examples
    --------
    >>> solver = Crane3DSolver(intervals=60)
    >>> result = solver.solve(start=(0, 0, 20), target=(20, 10, 12))
    >>> result.success
    True
    """

    def __init__(self, *, intervals: int = 100, substeps: int = 2,
                 options: SolverOptions | None = None, minimise_effort: bool = True,
                 points_per_interval: int = 10) -> None:
        self.counts = _stage_intervals(intervals)
        self.intervals = sum(self.counts)
        self.method = MultipleShooting(RK4(require_integer("substeps", substeps, minimum=1)))
        self.options = options or SolverOptions(bound_relax_factor=1e-8)
        self.minimise_effort = bool(minimise_effort)
        self.points = require_integer("points_per_interval", points_per_interval, minimum=2)
        self._built: dict[tuple[Any, ...], TranscribedProblem] = {}

    # -------------------------------------------------------------- building
    def _transcribed(self, key: tuple[Any, ...], problem: Problem) -> TranscribedProblem:
        if key not in self._built:
            self._built[key] = build(problem, self.method, options=self.options)
        return self._built[key]

    def minimum_time(self, spec: Crane3DSpec, variant: str, *,
                     initial_guess: Guess | Solution | None = None) -> Solution:
        """Step 1: the minimum-time solve of one variant (no checks)."""
        problem = crane3d_problem(spec, variant=variant, intervals=self.intervals)
        transcribed = self._transcribed(("time", *_signature(spec, variant)), problem)
        guess = initial_guess
        if isinstance(guess, Solution):
            guess = Guess(durations=guess.stage_durations, states=guess.states,
                          inputs=guess.inputs)
        return transcribed.solve(problem=problem, initial_guess=guess)

    def minimum_effort(self, spec: Crane3DSpec, variant: str, first: Solution) -> Solution:
        """Step 2: minimum ``integral sum u^2 dt`` (V^2 s) within the total time of ``first``.

        The total time is pinned by a clock state to ``(1 + EFFORT_TIME_SLACK)`` times that of
        ``first`` (exactly ``T*`` leaves the time-deciding axis a single feasible control, a
        degenerate NLP); the stage boundary is free. The braking stage of
        ``"lyapunov-braking"`` is stated with the speed signs of ``first`` (linear form).

        Returns
        -------
        Solution
            On (16); its problem has the stage durations found (fixed) and the effort cost.
        """
        timed = _timed_crane()
        directions = _braking_directions(first, variant)
        stages = _stages(spec, variant, self.counts, durations=first.stage_durations,
                         braking_directions=directions)
        total = first.final_time * (1 + EFFORT_TIME_SLACK)
        start = {**crane_state(spec.start), "clock": 0.0}
        end = {**crane_state(spec.target), "clock": total}
        problem = Problem(timed, stages, initial_state=start, final_state=end,
                          cost=Lagrange(_effort_expression()), parameters=dict(spec.parameters))
        key = ("effort", *_signature(spec, variant, directions))
        transcribed = self._transcribed(key, problem)
        scale = 1 + EFFORT_TIME_SLACK
        guess = Guess(durations=np.multiply(first.stage_durations, scale),
                      states=np.vstack([first.states, first.time * scale]), inputs=first.inputs)
        timed_solution = transcribed.solve(problem=problem, initial_guess=guess)
        plain = Problem(
            _crane(),
            [s.with_(duration=max(d, 1e-12)) for s, d in
             zip(_stages(spec, variant, self.counts, braking_directions=directions),
                 timed_solution.stage_durations, strict=True)],
            initial_state=crane_state(spec.start), final_state=crane_state(spec.target),
            cost=Lagrange(_effort_expression()), parameters=dict(spec.parameters),
        )
        nx = _crane().nx
        return Solution(
            problem=plain, parameters=timed_solution.parameters,
            stage_durations=timed_solution.stage_durations,
            intervals=timed_solution.intervals, states=timed_solution.states[:nx],
            inputs=timed_solution.inputs, costates=timed_solution.costates[:nx],
            input_multipliers=timed_solution.input_multipliers,
            objective=timed_solution.objective, status=timed_solution.status,
            solve_time=timed_solution.solve_time, build_time=timed_solution.build_time,
        )

    # --------------------------------------------------------------- solving
    def solve(self, *, start: Sequence[float], target: Sequence[float],
              variant: str = "unconstrained", initial_guess: Guess | Solution | None = None,
              **limits: Any) -> Crane3DResult:
        """Solve, refine and check one variant.

        Parameters
        ----------
        start, target : sequence of 3 floats
            ``(x, y, l)`` (m).
        variant : str
            One of :data:`VARIANTS`.
        initial_guess : Guess or Solution, optional
            For the minimum-time solve (a solution of another variant of the same transfer
            and intervals serves).
        **limits
            ``voltage_limits``, ``speed_limits``, ``acceleration_limits``,
            ``rope_length_bounds``, ``parameters`` of :func:`crane3d_spec`.

        Returns
        -------
        Crane3DResult
        """
        require_choice("variant", variant, VARIANTS)
        spec = crane3d_spec(start=start, target=target, **limits)
        return self._solve_spec(spec, variant, initial_guess)

    def _solve_spec(self, spec: Crane3DSpec, variant: str,
                    initial_guess: Guess | Solution | None) -> Crane3DResult:
        first = self.minimum_time(spec, variant, initial_guess=initial_guess)
        return self._finish(spec, variant, first)

    def _finish(self, spec: Crane3DSpec, variant: str, first: Solution) -> Crane3DResult:
        reported, refined, effort_status = first, False, None
        if self.minimise_effort and first.success:
            second = self.minimum_effort(spec, variant, first)
            effort_status = second.status.status
            if second.success:
                reported, refined = second, True
        return _analyse(spec, variant, first, reported, refined, effort_status, self.points)

    def compare(self, *, start: Sequence[float], target: Sequence[float],
                variants: Sequence[str] = VARIANTS, **limits: Any) -> Crane3DComparison:
        """Solve the unconstrained variant and the requested constrained ones, and compare.

        The braking variant starts from the unconstrained solution; the consistent one from
        the default guess. A constrained variant faster than the unconstrained one by more
        than :data:`TIME_TOLERANCE` (relative) triggers a re-solve of the unconstrained problem
        from it (:attr:`Crane3DComparison.unconstrained_resolved_from`).
        """
        chosen = list(dict.fromkeys(["unconstrained", *variants]))
        for name in chosen:
            require_choice("variants", name, VARIANTS)
        spec = crane3d_spec(start=start, target=target, **limits)
        firsts = {"unconstrained": self.minimum_time(spec, "unconstrained")}
        for name in chosen[1:]:
            guess = firsts["unconstrained"] if name == "lyapunov-braking" else None
            if guess is not None and not guess.success:
                guess = None
            firsts[name] = self.minimum_time(spec, name, initial_guess=guess)
        resolved = None
        for name in chosen[1:]:
            faster = firsts[name].final_time < firsts["unconstrained"].final_time
            if firsts[name].success and faster:
                again = self.minimum_time(spec, "unconstrained", initial_guess=firsts[name])
                if again.success and again.final_time < firsts["unconstrained"].final_time:
                    firsts["unconstrained"], resolved = again, name
        ordered = [v for v in VARIANTS if v in chosen]
        results = tuple(self._finish(spec, v, firsts[v]) for v in ordered)
        return Crane3DComparison(results, resolved)


def solve_crane3d(*, start: Sequence[float], target: Sequence[float],
                   variant: str = "unconstrained", intervals: int = 100, substeps: int = 2,
                   minimise_effort: bool = True, options: SolverOptions | None = None,
                   **limits: Any) -> Crane3DResult:
    """Build, solve and check one variant; see :class:`Crane3DSolver` and
    :func:`crane3d_spec` for the arguments."""
    require_choice("variant", variant, VARIANTS)
    spec = crane3d_spec(start=start, target=target, **limits)
    solver = Crane3DSolver(intervals=intervals, substeps=substeps, options=options,
                            minimise_effort=minimise_effort)
    return solver._solve_spec(spec, variant, None)


def compare_crane3d(*, start: Sequence[float], target: Sequence[float],
                      variants: Sequence[str] = VARIANTS, intervals: int = 100,
                      substeps: int = 2, minimise_effort: bool = True,
                      options: SolverOptions | None = None,
                      **limits: Any) -> Crane3DComparison:
    """Solve and compare variants of one transfer; see :meth:`Crane3DSolver.compare`."""
    crane3d_spec(start=start, target=target, **limits)  # every check before any build
    solver = Crane3DSolver(intervals=intervals, substeps=substeps, options=options,
                            minimise_effort=minimise_effort)
    return solver.compare(start=start, target=target, variants=variants, **limits)


# ---------------------------------------------------------------------------- checks
def _project(durations: np.ndarray, voltages: np.ndarray, stage_of: np.ndarray,
             requirements: tuple[str | None, str | None],
             parameters: np.ndarray) -> tuple[np.ndarray, float]:
    """Project the voltages onto the motor constraints of each stage along the exact drive
    motion (module docstring); returns the voltages (3, K) and the largest change (V)."""
    radius, gain, tau = _drive_constants(parameters)
    factor = radius * gain
    out = np.array(voltages, dtype=float)
    speed = np.zeros(3)
    for k, h in enumerate(durations):
        requirement = requirements[stage_of[k]]
        for j in range(3):
            u, x = out[j, k], speed[j]
            if requirement == "brake" and h > 0:
                u = float(limit_voltage(x, u, radius[j], gain[j], tau[j], sample_time=float(h)))
            elif requirement == "accelerate":
                hold = x / factor[j]
                u = max(u, hold) if x > 0 else (min(u, hold) if x < 0 else u)
            out[j, k] = u
        if h > 0:
            speed = np.asarray(motor_speed_after(speed, out[:, k], radius, gain, tau, float(h)))
    return out, float(np.max(np.abs(out - voltages), initial=0.0))


def _simulate_with_rest(model: Model, profile: PiecewiseConstant, x0: np.ndarray,
                        parameters: np.ndarray, rest: float, points: int) -> Trajectory:
    full = profile.then(PiecewiseConstant([rest], np.zeros((3, 1))))
    return simulate(model, full, x0, parameters, points_per_arc=points,
                    abstol=CHECK_TOLERANCE, reltol=CHECK_TOLERANCE)


def _lyapunov_check(trajectory: Trajectory, arc_stage: np.ndarray, points: int,
                    requirements: tuple[str | None, str | None]) -> tuple[float, float | None]:
    """Largest violation of each stage's motor inequality and the largest increase of V in
    the braking stage, at the dense points of the transfer (arcs before the rest arc)."""
    n = arc_stage.size * points
    states, inputs = trajectory.states[:, :n], trajectory.inputs[:, :n]
    p = np.repeat(np.asarray(trajectory.parameters, float)[:, None], n, axis=1)
    products = np.asarray(_motor_product_function()(states, inputs, p), dtype=float)
    stage = np.repeat(arc_stage, points)
    worst = 0.0
    increase: float | None = None
    for s, requirement in enumerate(requirements):
        mask = stage == s
        if requirement is None or not np.any(mask):
            continue
        values = products[:, mask]
        worst = max(worst, float(np.max(values if requirement == "brake" else -values)))
        if requirement == "brake":
            model = trajectory.model
            speeds = states[[model.state_index(n) for n in _SPEED_STATES]][:, mask]
            v = 0.5 * np.sum(speeds**2, axis=0)
            increase = float(np.max(np.diff(v), initial=-math.inf)) if v.size > 1 else 0.0
    return max(worst, 0.0), increase


def _bound_violations(spec: Crane3DSpec, trajectory: Trajectory, n: int) -> dict[str, float]:
    states = trajectory.states[:, :n]
    inputs = trajectory.inputs[:, :n]
    model = trajectory.model
    p = np.repeat(np.asarray(trajectory.parameters, float)[:, None], n, axis=1)
    rates = np.asarray(model.function(model.rhs)(states, inputs, p), dtype=float)
    speed, accel = 0.0, 0.0
    for j, name in enumerate(_SPEED_STATES):
        index = model.state_index(name)
        if spec.speed_limits[j] is not None:
            speed = max(speed, float(np.max(np.abs(states[index]) - spec.speed_limits[j])))
        if spec.acceleration_limits[j] is not None:
            accel = max(accel, float(np.max(np.abs(rates[index])
                                            - spec.acceleration_limits[j])))
    lower, upper = spec.rope_length_bounds
    length = states[model.state_index("rope_length")]
    rope = max(float(np.max(lower - length)), float(np.max(length - upper)))
    return {"speed_m_s": max(speed, 0.0), "acceleration_m_s2": max(accel, 0.0),
            "rope_length_m": max(rope, 0.0)}


def _analyse(spec: Crane3DSpec, variant: str, first: Solution, reported: Solution,
             refined: bool, effort_status: str | None, points: int) -> Crane3DResult:
    model = _crane()
    p = reported.parameters
    durations = np.asarray(reported.interval_durations)
    stage_of = reported.interval_stage
    requirements = _REQUIREMENTS[variant]
    raw = np.asarray(reported.inputs)
    keep = durations > 0
    corrected, change = _project(durations, raw, stage_of, requirements, p)
    gravity = float(p[model.parameter_index("gravity")])
    period = 2 * math.pi * math.sqrt(spec.target[2] / gravity)
    x0 = np.array([crane_state(spec.start)[n] for n in model.state_names])
    profile = PiecewiseConstant(durations[keep], corrected[:, keep])
    trajectory = _simulate_with_rest(model, profile, x0, p, period, points)
    exact = _simulate_with_rest(_spherical(), profile, spherical_state(x0), p, period, points)
    arc_stage = stage_of[keep]
    n = arc_stage.size * points
    if requirements == (None, None):
        violation = unprojected = increase = None
    else:
        violation, increase = _lyapunov_check(trajectory, arc_stage, points, requirements)
        raw_traj = simulate(model, PiecewiseConstant(durations[keep], raw[:, keep]), x0, p,
                            points_per_arc=points, abstol=CHECK_TOLERANCE,
                            reltol=CHECK_TOLERANCE)
        unprojected, _ = _lyapunov_check(raw_traj, arc_stage, points, requirements)
    final = trajectory.states[:, n - 1]
    target = crane_state(spec.target)
    position_error = max(abs(final[model.state_index(k)] - target[k]) for k in
                         ("trolley_position", "girder_position", "rope_length", "load_x",
                          "load_y"))
    speed_error = max(abs(final[model.state_index(k)]) for k in
                      ("trolley_speed", "girder_speed", "rope_speed", "load_x_speed",
                       "load_y_speed"))
    small, nonlinear = swing_angle(trajectory), swing_angle(exact)
    swing = {"max_small": float(np.max(small[:n])), "max_nonlinear": float(np.max(nonlinear[:n])),
             "residual_small": float(np.max(small[n:])),
             "residual_nonlinear": float(np.max(nonlinear[n:]))}
    structure = axis_structure(reported)
    for array in (trajectory.states, exact.states, small, nonlinear):
        array.setflags(write=False)
    return Crane3DResult(
        variant=variant, spec=spec, minimum_time=first, solution=reported,
        effort_refined=refined, effort_status=effort_status, voltages=profile,
        voltage_correction=change, trajectory=trajectory, spherical_trajectory=exact,
        free_duration=period, structure=structure, lyapunov_violation=violation,
        lyapunov_violation_unprojected=unprojected, lyapunov_increase=increase,
        violations=_bound_violations(spec, trajectory, n),
        terminal_error={"position_m": float(position_error), "speed_m_s": float(speed_error)},
        swing=swing,
    )


# ------------------------------------------------------------------ pendulum link
@functools.cache
def _swing_offset(model_name: str) -> ca.SX:
    """``X - x`` of (16) (cached: the same expression object keeps built problems reusable)."""
    model = _crane()
    return model.x[6] - model.x[0]


@dataclass(frozen=True)
class LinkArc:
    """One arc of the pendulum link.

    Attributes
    ----------
    label : str
        ``"A+"``/``"A-"``: acceleration on its upper/lower bound; ``"A0"``: on the lower bound 0
        of bang-off-bang (coasting); ``"V+"``/``"V-"``: voltage on its bound; ``"~"``: neither
        (an interior arc).
    start, end : float
        Times (s).
    """

    label: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass(frozen=True, eq=False)
class PendulumLink:
    """Hong's acceleration problem solved on the 3D crane (16), grid and refined.

    Attributes
    ----------
    mode : str
        ``"bang-bang"`` or ``"bang-off-bang"``.
    rope_length, max_speed, max_acceleration, voltage_limit, time_constant, gravity : float
        l (m), vmax (m/s), a_max (m/s^2), U (V), tau_x (s), g (m/s^2).
    drive_factor : float
        ``r_x K_x`` (m/(s V)).
    hong : tuple of float or None
        Hong's ``(xi, eta)`` (rad), ``None`` outside the closed form's validity.
    grid : Solution
        Grid solution on (16), piecewise-constant voltage.
    grid_arcs : tuple of LinkArc
    refined : Solution or None
        One stage per arc from :func:`~crane_ocp.structure.refine` (``None`` when the grid has
        an interior arc or the refinement was not asked for).
    refined_arcs : tuple of LinkArc
    refined_voltage_peak : float or None
        Largest ``|u|`` (V) of the refined voltage (at the arc ends, where it is extreme).
    refined_residual : float or None
        Largest of ``|x' - vmax|`` (m/s) and Hong's residual sway amplitude (rad) of the refined
        arcs by exact propagation of the linear pendulum (only with acceleration arcs).
    """

    mode: str
    rope_length: float
    max_speed: float
    max_acceleration: float
    voltage_limit: float
    time_constant: float
    gravity: float
    drive_factor: float
    hong: tuple[float, float] | None
    grid: Solution
    grid_arcs: tuple[LinkArc, ...]
    refined: Solution | None
    refined_arcs: tuple[LinkArc, ...]
    refined_voltage_peak: float | None
    refined_residual: float | None

    @property
    def omega(self) -> float:
        """``sqrt(g / l)`` (rad/s)."""
        return math.sqrt(self.gravity / self.rope_length)

    @property
    def voltage_binds(self) -> bool:
        """True when ``r K U < vmax + tau a_max``: at full speed the voltage cannot hold a_max."""
        return self.drive_factor * self.voltage_limit < (
            self.max_speed + self.time_constant * self.max_acceleration)

    @property
    def hong_final_time(self) -> float | None:
        """``(2 xi + eta) / w`` (s)."""
        if self.hong is None:
            return None
        return (2 * self.hong[0] + self.hong[1]) / self.omega

    @staticmethod
    def _sequence(arcs: Sequence[LinkArc]) -> str:
        return " ".join(a.label for a in arcs)

    @property
    def grid_sequence(self) -> str:
        return self._sequence(self.grid_arcs)

    @property
    def refined_sequence(self) -> str | None:
        return self._sequence(self.refined_arcs) if self.refined is not None else None

    def angles(self, which: str = "refined") -> tuple[float, float] | None:
        """``(xi, eta)`` (rad): ``w`` times the first two arc durations of a three-arc
        ``A+ * A+`` structure, else ``None``."""
        arcs = self.refined_arcs if which == "refined" else self.grid_arcs
        if which == "refined" and self.refined is None:
            return None
        labels = [a.label for a in arcs]
        if len(arcs) != 3 or labels[0] != "A+" or labels[2] != "A+":
            return None
        return self.omega * arcs[0].duration, self.omega * arcs[1].duration

    def errors(self, which: str = "refined") -> dict[str, float] | None:
        """``|xi - xi_Hong|``, ``|eta - eta_Hong|`` (rad) and ``|T - T_Hong|`` (s), or None."""
        found = self.angles(which)
        if found is None or self.hong is None:
            return None
        solution = self.grid if which == "grid" or self.refined is None else self.refined
        return {"xi_rad": abs(found[0] - self.hong[0]), "eta_rad": abs(found[1] - self.hong[1]),
                "final_time_s": abs(solution.final_time - self.hong_final_time)}

    @property
    def success(self) -> bool:
        return self.grid.success and (self.refined is None or self.refined.success)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        def arcs(items: Sequence[LinkArc]) -> list[dict[str, Any]]:
            return [{"label": a.label, "start_s": a.start, "end_s": a.end} for a in items]

        grid_angles, refined_angles = self.angles("grid"), self.angles("refined")
        return {
            "mode": self.mode, "rope_length_m": self.rope_length,
            "max_speed_m_s": self.max_speed, "max_acceleration_m_s2": self.max_acceleration,
            "voltage_limit_V": self.voltage_limit, "time_constant_s": self.time_constant,
            "voltage_binds": self.voltage_binds, "success": self.success,
            "hong": None if self.hong is None else {
                "xi_rad": self.hong[0], "eta_rad": self.hong[1],
                "final_time_s": self.hong_final_time},
            "grid": {"intervals": sum(self.grid.intervals), "final_time_s": self.grid.final_time,
                     "sequence": self.grid_sequence, "arcs": arcs(self.grid_arcs),
                     "xi_rad": None if grid_angles is None else grid_angles[0],
                     "eta_rad": None if grid_angles is None else grid_angles[1],
                     "errors": self.errors("grid"), "status": self.grid.status.status},
            "refined": None if self.refined is None else {
                "final_time_s": self.refined.final_time, "sequence": self.refined_sequence,
                "arcs": arcs(self.refined_arcs),
                "xi_rad": None if refined_angles is None else refined_angles[0],
                "eta_rad": None if refined_angles is None else refined_angles[1],
                "errors": self.errors("refined"), "voltage_peak_V": self.refined_voltage_peak,
                "residual": self.refined_residual, "status": self.refined.status.status},
        }


def _link_arcs(structure: Structure, lower: float) -> tuple[LinkArc, ...]:
    """The trolley's arcs in the link's labels, read off the general structure: ``A+``/``A-``
    where the acceleration constraint holds the voltage on its upper/lower bound (``A0`` for
    the bound 0 of bang-off-bang), ``V+``/``V-`` on a voltage bound, ``~`` otherwise."""
    names = {"+": "V+", "-": "V-", ">": "A+", "<": "A0" if lower == 0.0 else "A-"}
    return tuple(LinkArc(names.get(sign, "~"), start, end)
                 for sign, start, end in structure.input_arcs("trolley_voltage"))


class LinkSolver:
    """The pendulum link built once per acceleration mode, solved for many limits.

    Parameters
    ----------
    mode : {"bang-bang", "bang-off-bang"}
    intervals : int
        Grid intervals N.
    substeps : int
        RK4 steps per interval of the grid.
    intervals_per_arc : int
        Intervals of every arc of the refinement (CVODES at 1e-12, IPOPT at 1e-12 with a
        limited-memory Hessian).
    """

    def __init__(self, *, mode: str = "bang-bang", intervals: int = 100, substeps: int = 2,
                 intervals_per_arc: int = 4) -> None:
        self.mode = require_choice("mode", mode, LINK_MODES)
        self.intervals = require_integer("intervals", intervals, minimum=4)
        self.method = MultipleShooting(RK4(require_integer("substeps", substeps, minimum=1)))
        self.intervals_per_arc = require_integer("intervals_per_arc", intervals_per_arc,
                                                 minimum=1)
        self._grid: dict[float, TranscribedProblem] = {}
        self._refined: dict[tuple[Any, ...], TranscribedProblem] = {}
        # CVODES second-order sensitivities make exact Hessians slow; few variables here.
        self._refine_options = SolverOptions(tolerance=1e-12, constraint_tolerance=1e-12,
                                             hessian="limited-memory")

    def _acceleration_constraint(self, max_acceleration: float) -> PathConstraint:
        lower = -max_acceleration if self.mode == "bang-bang" else 0.0
        return _rate_constraint(0, lower, max_acceleration, "nodes")

    def grid_problem(self, *, rope_length: float, max_speed: float, max_acceleration: float,
                     voltage_limit: float, parameters: Mapping[str, float]) -> Problem:
        """The grid problem on (16): trolley only, rest to ``vmax`` with zero swing."""
        omega = math.sqrt(parameters.get("gravity", GRAVITY) / rope_length)
        guess = max_speed / max_acceleration + math.pi / omega
        stage = Stage(
            duration=FreeTime(guess, upper=20 * (guess + 2 * math.pi / omega)),
            intervals=self.intervals,
            input_bounds={"trolley_voltage": (-voltage_limit, voltage_limit)},
            fixed_inputs={"girder_voltage": 0.0, "hoist_voltage": 0.0},
            state_bounds={"trolley_speed": (0.0, max_speed)},
            path_constraints=(self._acceleration_constraint(max_acceleration),),
            name="accelerate",
        )
        start = crane_state((0.0, 0.0, rope_length))
        return Problem(_crane(), [stage], initial_state=start,
                       final_state={"trolley_speed": max_speed, "load_x_speed": max_speed},
                       final_constraints=[_swing_offset("crane")], parameters=dict(parameters))

    def solve(self, *, rope_length: float = 20.0, max_speed: float = 3.0,
              max_acceleration: float = 1.0, voltage_limit: float | None = None,
              time_constant: float | None = None, parameters: Mapping[str, float] | None = None,
              refine: bool = True) -> PendulumLink:
        """Solve the link for one set of limits (no rebuild for new limits or parameters).

        Parameters
        ----------
        rope_length : float
            l (m), > 0.
        max_speed, max_acceleration : float
            vmax (m/s) and a_max (m/s^2), > 0.
        voltage_limit : float, optional
            U (V); default twice ``(vmax + tau a_max)/(r K)``, which never binds.
        time_constant : float, optional
            tau_x (s), default the model's.
        parameters : mapping, optional
            Other :func:`~crane_ocp.models.overhead_crane` parameters.
        refine : bool
            Refine the grid's arc sequence (skipped when it has an interior arc).

        Returns
        -------
        PendulumLink

        Raises
        ------
        InfeasibleProblemError
            ``r K U <= vmax``: full speed is unreachable with that voltage (reached only
            asymptotically at ``r K U``).
        """
        length = require_positive("rope_length", rope_length)
        speed = require_positive("max_speed", max_speed)
        acceleration = require_positive("max_acceleration", max_acceleration)
        given = dict(parameters or {})
        if time_constant is not None:
            given["trolley_time_constant"] = require_positive("time_constant", time_constant)
        model = _crane()
        vector = model.parameter_values(given)
        tau = float(vector[model.parameter_index("trolley_time_constant")])
        factor = float(vector[model.parameter_index("trolley_radius")]
                       * vector[model.parameter_index("trolley_gain")])
        gravity = float(vector[model.parameter_index("gravity")])
        if voltage_limit is None:
            limit = 2.0 * (speed + tau * acceleration) / factor
        else:
            limit = require_positive("voltage_limit", voltage_limit)
        if not factor * limit > speed:
            raise InfeasibleProblemError(
                "voltage_limit", f"r K U = {factor * limit:g} m/s must exceed max_speed = "
                f"{speed:g} m/s (the speed r K U is only reached asymptotically): unreachable",
                limit)
        try:
            angles = (bang_bang_angles if self.mode == "bang-bang" else bang_off_bang_angles)(
                rope_length=length, max_speed=speed, max_acceleration=acceleration,
                gravity=gravity)
            hong: tuple[float, float] | None = (float(angles[0]), float(angles[1]))
        except ValidityError:
            hong = None
        problem = self.grid_problem(rope_length=length, max_speed=speed,
                                    max_acceleration=acceleration, voltage_limit=limit,
                                    parameters=given)
        if acceleration not in self._grid:
            self._grid[acceleration] = build(problem, self.method)
        grid = self._grid[acceleration].solve(problem=problem)
        lower = -acceleration if self.mode == "bang-bang" else 0.0
        arcs = _link_arcs(detect_structure(grid), lower)
        refined, refined_arcs, peak, residual = None, (), None, None
        refinable = grid.success and all(a.label != "~" for a in arcs)
        if refine and refinable:
            refinement = refine_structure(grid, method=MultipleShooting(CVODES()),
                                          options=self._refine_options)
            refined = refinement.solution
            refined_arcs = _link_arcs(refinement.structure, lower)
            _, voltage = refined.sample("trolley_voltage", grid="dense", points_per_interval=2)
            peak = float(np.max(np.abs(voltage)))
            residual = _closed_form_residual(refined_arcs, acceleration, lower, length,
                                             speed, gravity)
        return PendulumLink(self.mode, length, speed, acceleration, limit, tau, gravity, factor,
                            hong, grid, arcs, refined, refined_arcs, peak, residual)


def _closed_form_residual(arcs: Sequence[LinkArc], acceleration: float, lower: float,
                          length: float, speed: float, gravity: float) -> float | None:
    """Terminal residual of acceleration-only arcs by exact propagation of Hong's pendulum."""
    levels = {"A+": acceleration, "A-": lower, "A0": 0.0}
    if not all(a.label in levels for a in arcs):
        return None
    result = propagate_linear_pendulum(
        PiecewiseConstant([a.duration for a in arcs], [levels[a.label] for a in arcs]),
        length, gravity)
    return float(max(abs(result.speed - speed), result.residual_amplitude))


def pendulum_link(*, mode: str = "bang-bang", rope_length: float = 20.0, max_speed: float = 3.0,
                  max_acceleration: float = 1.0, voltage_limit: float | None = None,
                  time_constant: float | None = None, intervals: int = 100,
                  parameters: Mapping[str, float] | None = None,
                  refine: bool = True) -> PendulumLink:
    """Hong's acceleration problem on the 3D crane, grid and refined; see
    :meth:`LinkSolver.solve` and the module docstring."""
    require_choice("mode", mode, LINK_MODES)
    return LinkSolver(mode=mode, intervals=intervals).solve(
        rope_length=rope_length, max_speed=max_speed, max_acceleration=max_acceleration,
        voltage_limit=voltage_limit, time_constant=time_constant, parameters=parameters,
        refine=refine)


def link_study(
    cases: Sequence[tuple[float, float | None]],
    *,
    mode: str = "bang-bang",
    rope_length: float = 20.0,
    max_speed: float = 3.0,
    max_acceleration: float = 1.0,
    intervals: int = 100,
    progress: Callable[[str], None] | None = None,
) -> tuple[PendulumLink, ...]:
    """The link for several ``(time_constant (s), voltage_limit (V or None))`` pairs.

    One grid NLP and one refinement NLP per arc count serve every case.

    Returns
    -------
    tuple of PendulumLink
        In the order of ``cases``; compare ``refined.final_time`` with ``hong_final_time`` and
        the sequences: a ``V+`` arc appears where :attr:`PendulumLink.voltage_binds`.
    """
    solver = LinkSolver(mode=mode, intervals=intervals)
    out = []
    for i, (tau, limit) in enumerate(cases):
        if progress is not None:
            progress(f"link [{i + 1}/{len(cases)}] tau = {tau:g} s, U = {limit} V")
        out.append(solver.solve(rope_length=rope_length, max_speed=max_speed,
                                max_acceleration=max_acceleration, voltage_limit=limit,
                                time_constant=tau))
    return tuple(out)
