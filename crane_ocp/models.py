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
:func:`custom_model`
    A user's model from names and a function ``f(x, u, p)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_finite

__all__ = [
    "Symbol",
    "Parameter",
    "Model",
    "linear_pendulum",
    "nonlinear_pendulum",
    "hoisting_pendulum",
    "overhead_crane",
    "spherical_crane",
    "custom_model",
    "GRAVITY",
]

#: Standard gravity used as the default (m/s^2), as in Hong et al. (1997).
GRAVITY = 9.81


@dataclass(frozen=True)
class Symbol:
    """A named state, input or expression.

    Parameters
    ----------
    name : str
        Identifier used by ``sample``, bounds and constraints (``"sway_angle"``).
    unit : str
        SI unit (``"rad"``, ``"m/s"``).
    description : str
        One line for people.
    """

    name: str
    unit: str = "-"
    description: str = ""


@dataclass(frozen=True)
class Parameter(Symbol):
    """A model parameter with its default value and admissible range.

    Parameters
    ----------
    default : float
        Value used when none is given.
    lower : float
        Values must be strictly greater than this (``-inf`` for none).
    source : str
        Where the default value comes from.
    """

    default: float = 0.0
    lower: float = -np.inf
    source: str = ""


def _as_symbols(items: Sequence[Symbol | str | tuple[str, ...]]) -> tuple[Symbol, ...]:
    out = []
    for item in items:
        if isinstance(item, Symbol):
            out.append(item)
        elif isinstance(item, str):
            out.append(Symbol(item))
        else:
            out.append(Symbol(*item))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Model:
    """Continuous-time dynamics ``x' = f(x, u, p)`` with named, unit-documented symbols.

    Use the constructors of this module rather than building one by hand.

    Attributes
    ----------
    name : str
        Short name of the model.
    states, inputs : tuple of Symbol
        State and input descriptions, in vector order.
    parameters : tuple of Parameter
        Parameter descriptions, defaults and ranges, in vector order.
    x, u, p : casadi.SX
        Column vectors of state, input and parameter symbols.
    rhs : casadi.SX
        ``f(x, u, p)``.
    expressions : dict of str to casadi.SX
        Named outputs of ``(x, u, p)`` usable like states in ``sample``
        (for instance the swing angles of the 3D crane).
    expression_units : dict of str to str
        Units of those outputs.
    """

    name: str
    states: tuple[Symbol, ...]
    inputs: tuple[Symbol, ...]
    parameters: tuple[Parameter, ...]
    x: ca.SX
    u: ca.SX
    p: ca.SX
    rhs: ca.SX
    expressions: Mapping[str, ca.SX] = field(default_factory=dict)
    expression_units: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.rhs.shape != (len(self.states), 1):
            raise InvalidParameterError(
                "rhs", f"must have one entry per state ({len(self.states)})", self.rhs.shape
            )
        names = [s.name for s in (*self.states, *self.inputs, *self.parameters)]
        names += list(self.expressions)
        duplicates = {n for n in names if names.count(n) > 1}
        if duplicates:
            raise InvalidParameterError("names", "must be unique", sorted(duplicates))
        dynamics = ca.Function(
            f"{self.name}_f", [self.x, self.u, self.p], [self.rhs], ["x", "u", "p"], ["xdot"]
        )
        object.__setattr__(self, "_dynamics", dynamics)

    # ------------------------------------------------------------------ sizes
    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return len(self.inputs)

    @property
    def np(self) -> int:
        """Number of parameters."""
        return len(self.parameters)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.parameters)

    # ---------------------------------------------------------------- lookups
    def state_index(self, name: str) -> int:
        """Index of the state called ``name``."""
        return _index(self.state_names, name, "state")

    def input_index(self, name: str) -> int:
        """Index of the input called ``name``."""
        return _index(self.input_names, name, "input")

    def parameter_index(self, name: str) -> int:
        """Index of the parameter called ``name``."""
        return _index(self.parameter_names, name, "parameter")

    def unit(self, name: str) -> str:
        """SI unit of a state, input, parameter or expression."""
        for s in (*self.states, *self.inputs, *self.parameters):
            if s.name == name:
                return s.unit
        if name in self.expression_units:
            return self.expression_units[name]
        raise InvalidParameterError("name", f"is not a symbol of model {self.name!r}", name)

    def symbol(self, name: str) -> ca.SX:
        """The SX symbol or expression called ``name`` (state, input, parameter, output)."""
        if name in self.state_names:
            return self.x[self.state_index(name)]
        if name in self.input_names:
            return self.u[self.input_index(name)]
        if name in self.parameter_names:
            return self.p[self.parameter_index(name)]
        if name in self.expressions:
            return self.expressions[name]
        raise InvalidParameterError(
            "name",
            f"is not a state, input, parameter or expression of model {self.name!r} "
            f"(states: {', '.join(self.state_names)}; inputs: {', '.join(self.input_names)})",
            name,
        )

    # ------------------------------------------------------------- functions
    @property
    def dynamics(self) -> ca.Function:
        """CasADi function ``f(x, u, p) -> xdot``."""
        return self._dynamics  # type: ignore[attr-defined]

    def function(self, expression: ca.SX, name: str = "expr") -> ca.Function:
        """CasADi function ``(x, u, p) -> expression``."""
        return ca.Function(name, [self.x, self.u, self.p], [expression])

    def parameter_values(
        self, values: Mapping[str, float] | None = None, **overrides: float
    ) -> np.ndarray:
        """Parameter vector from the defaults and the given overrides, validated.

        Parameters
        ----------
        values, **overrides
            Parameter values by name; unknown names are an error.

        Returns
        -------
        numpy.ndarray
            Shape ``(np,)``.
        """
        given = dict(values or {})
        given.update(overrides)
        unknown = set(given) - set(self.parameter_names)
        if unknown:
            raise InvalidParameterError(
                "parameters",
                f"unknown for model {self.name!r}; known: {', '.join(self.parameter_names)}",
                sorted(unknown),
            )
        out = np.empty(self.np)
        for i, par in enumerate(self.parameters):
            value = require_finite(par.name, given.get(par.name, par.default))
            if not value > par.lower:
                raise InvalidParameterError(par.name, f"must be > {par.lower:g} {par.unit}", value)
            out[i] = value
        return out

    def evaluate(self, x: Any, u: Any, p: Any) -> np.ndarray:
        """Numeric ``f(x, u, p)`` as a flat array."""
        return np.asarray(self.dynamics(x, u, p), dtype=float).ravel()

    @property
    def is_linear(self) -> bool:
        """True when ``f`` is affine in ``(x, u)`` (the coefficients may depend on ``p``)."""
        xu = ca.vertcat(self.x, self.u)
        jac = ca.jacobian(self.rhs, xu)
        return not bool(ca.depends_on(jac, xu))

    @property
    def is_control_affine(self) -> bool:
        """True when ``f`` is affine in ``u``."""
        jac = ca.jacobian(self.rhs, self.u)
        return not bool(ca.depends_on(jac, self.u))

    def linear_matrices(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Symbolic ``(A(p), B(p), c(p))`` with ``f = A x + B u + c`` for a linear model."""
        if not self.is_linear:
            raise InvalidParameterError("model", "is not affine in (x, u)", self.name)
        A = ca.jacobian(self.rhs, self.x)
        B = ca.jacobian(self.rhs, self.u)
        zero = ca.substitute(
            self.rhs, ca.vertcat(self.x, self.u), ca.DM.zeros(self.nx + self.nu, 1)
        )
        return A, B, zero

    def with_inputs(self, applied: ca.SX, name: str | None = None) -> Model:
        """The same symbols with ``u`` replaced by ``applied(x, u, p)`` in the dynamics and the
        expressions (inputs that follow a feedback law on some arc)."""
        def substitute(expression: ca.SX) -> ca.SX:
            return ca.substitute(ca.SX(expression), self.u, applied)

        return Model(
            name=name or f"{self.name}_law", states=self.states, inputs=self.inputs,
            parameters=self.parameters, x=self.x, u=self.u, p=self.p,
            rhs=substitute(self.rhs),
            expressions={k: substitute(v) for k, v in self.expressions.items()},
            expression_units=dict(self.expression_units),
        )

    def describe(self) -> str:
        """A table of every symbol with its unit, for people."""
        lines = [f"model {self.name}"]
        for title, items in (("states", self.states), ("inputs", self.inputs)):
            lines.append(f"  {title}:")
            lines += [f"    {s.name:<22} [{s.unit}]  {s.description}" for s in items]
        lines.append("  parameters:")
        lines += [
            f"    {s.name:<22} [{s.unit}]  default {s.default:g}  {s.description}"
            for s in self.parameters
        ]
        return "\n".join(lines)


def _index(names: Sequence[str], name: str, kind: str) -> int:
    try:
        return list(names).index(name)
    except ValueError:
        raise InvalidParameterError(
            kind, f"unknown; known {kind}s: {', '.join(names)}", name
        ) from None


def _build(
    name: str,
    states: Sequence[Symbol],
    inputs: Sequence[Symbol],
    parameters: Sequence[Parameter],
    f: Callable[[ca.SX, ca.SX, ca.SX], Any],
    expressions: Callable[[ca.SX, ca.SX, ca.SX], Mapping[str, tuple[Any, str]]] | None = None,
) -> Model:
    x = ca.SX.sym("x", len(states))
    u = ca.SX.sym("u", len(inputs))
    p = ca.SX.sym("p", len(parameters))
    rule = (f"must return {len(states)} derivatives (one per state: "
            f"{', '.join(s.name for s in states)}) as a list or an SX column, built from "
            f"x[0..{len(states) - 1}], u[0..{len(inputs) - 1}]"
            + (f" and p[0..{len(parameters) - 1}]" if parameters else " (the model has no "
               "parameters)"))
    try:
        rhs = f(x, u, p)
        rhs = ca.vertcat(*rhs) if isinstance(rhs, (list, tuple)) else ca.SX(rhs)
    except Exception as error:  # CasADi raises RuntimeError, NotImplementedError, ...
        raise InvalidParameterError("function", f"{rule}; calling it with symbols failed: "
                                    f"{type(error).__name__}: {str(error).splitlines()[0]}",
                                    getattr(f, "__name__", repr(f))) from None
    if rhs.numel() != len(states):
        raise InvalidParameterError("function", f"{rule}; it returned {rhs.numel()}",
                                    getattr(f, "__name__", repr(f)))
    named = dict(expressions(x, u, p)) if expressions else {}
    return Model(
        name=name,
        states=tuple(states),
        inputs=tuple(inputs),
        parameters=tuple(parameters),
        x=x,
        u=u,
        p=p,
        rhs=ca.reshape(rhs, len(states), 1),
        expressions={k: ca.SX(v[0]) for k, v in named.items()},
        expression_units={k: v[1] for k, v in named.items()},
    )


_PENDULUM_STATES = (
    Symbol("position", "m", "trolley position"),
    Symbol("speed", "m/s", "trolley speed"),
    Symbol("sway_angle", "rad", "rope angle from the vertical, phi"),
    Symbol("sway_rate", "rad/s", "rate of the rope angle, phi'"),
)
_TROLLEY_ACCELERATION = Symbol("acceleration", "m/s^2", "trolley acceleration x'' (input)")
_ROPE_LENGTH = Parameter(
    "rope_length", "m", "rope length l", default=20.0, lower=0.0, source="Hong et al. Table 1"
)
_GRAVITY = Parameter(
    "gravity", "m/s^2", "gravitational acceleration g", default=GRAVITY, lower=0.0,
    source="standard gravity, as in Hong et al.",
)


def _pendulum_expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
    omega = ca.sqrt(p[1] / p[0])
    return {
        "residual_amplitude": (ca.sqrt(x[2] ** 2 + (x[3] / omega) ** 2), "rad"),
        "load_position": (x[0] + p[0] * ca.sin(x[2]), "m"),
    }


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

    return _build(
        "linear_pendulum", _PENDULUM_STATES, (_TROLLEY_ACCELERATION,), (_ROPE_LENGTH, _GRAVITY),
        f, _pendulum_expressions,
    )


def nonlinear_pendulum() -> Model:
    """Pendulum on a trolley without small-angle approximation, fixed rope length.

    ``l phi'' + g sin(phi) = -x'' cos(phi)``; symbols as in :func:`linear_pendulum`.
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        l, g = p[0], p[1]
        return [x[1], u[0], x[3], -(g * ca.sin(x[2]) + u[0] * ca.cos(x[2])) / l]

    return _build(
        "nonlinear_pendulum", _PENDULUM_STATES, (_TROLLEY_ACCELERATION,), (_ROPE_LENGTH, _GRAVITY),
        f, _pendulum_expressions,
    )


def hoisting_pendulum(nonlinear: bool = False) -> Model:
    """Pendulum with a hoist, Hong et al. (1997) eq. (25).

    States ``[position (m), speed (m/s), rope_length (m), rope_speed (m/s), sway_angle (rad),
    sway_rate (rad/s)]``, inputs ``acceleration`` (trolley, m/s^2) and ``hoist_acceleration``
    (rope, m/s^2; negative shortens the rope), parameter ``gravity`` (m/s^2)::

        l phi'' + 2 l' phi' + g phi = -x''                (nonlinear=False, eq. (25))
        l phi'' + 2 l' phi' + g sin(phi) = -x'' cos(phi)  (nonlinear=True)
    """

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        g = p[0]
        l, dl, phi, dphi = x[2], x[3], x[4], x[5]
        if nonlinear:
            ddphi = -(2 * dl * dphi + g * ca.sin(phi) + u[0] * ca.cos(phi)) / l
        else:
            ddphi = -(2 * dl * dphi + g * phi + u[0]) / l
        return [x[1], u[0], dl, u[1], dphi, ddphi]

    states = (
        _PENDULUM_STATES[0],
        _PENDULUM_STATES[1],
        Symbol("rope_length", "m", "rope length l"),
        Symbol("rope_speed", "m/s", "rope length rate l' (negative while hoisting up)"),
        _PENDULUM_STATES[2],
        _PENDULUM_STATES[3],
    )
    inputs = (_TROLLEY_ACCELERATION, Symbol("hoist_acceleration", "m/s^2", "rope acceleration l''"))

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        omega = ca.sqrt(p[0] / x[2])
        return {"residual_amplitude": (ca.sqrt(x[4] ** 2 + (x[5] / omega) ** 2), "rad")}

    name = "hoisting_pendulum_nonlinear" if nonlinear else "hoisting_pendulum"
    return _build(name, states, inputs, (_GRAVITY,), f, expressions)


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
    _GRAVITY,
)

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
    Symbol("load_y_speed", "m/s", "x10 = Y'"),
)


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
        return [
            x[1],
            -x[1] / tx + rx * kx / tx * u[0],
            x[3],
            -x[3] / ty + ry * ky / ty * u[1],
            x[5],
            -x[5] / tz + rz * kz / tz * u[2],
            x[7],
            -g * (x[6] - x[0]) / x[4],
            x[9],
            -g * (x[8] - x[2]) / x[4],
        ]

    inputs = (
        Symbol("trolley_voltage", "V", "u1 = v_x, trolley motor voltage"),
        Symbol("girder_voltage", "V", "u2 = v_y, girder motor voltage"),
        Symbol("hoist_voltage", "V", "u3 = v_z, hoist motor voltage"),
    )

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        return {
            "swing_x": (ca.asin((x[6] - x[0]) / x[4]), "rad"),
            "swing_y": (ca.asin((x[8] - x[2]) / x[4]), "rad"),
        }

    return _build(
        "overhead_crane", OVERHEAD_CRANE_STATES, inputs, OVERHEAD_CRANE_PARAMETERS, f, expressions
    )


def custom_model(
    name: str,
    states: Sequence[Symbol | str | tuple[str, ...]],
    inputs: Sequence[Symbol | str | tuple[str, ...]],
    function: Callable[[ca.SX, ca.SX, ca.SX], Any],
    parameters: Sequence[Parameter] = (),
) -> Model:
    """A user's model from names and ``function(x, u, p) -> x'``.

    Parameters
    ----------
    name : str
        Model name.
    states, inputs : sequence of Symbol, str or (name, unit[, description])
        State and input descriptions in vector order.
    function : callable
        ``function(x, u, p)`` with SX column vectors, returning a list or SX of ``len(states)``
        derivatives.
    parameters : sequence of Parameter, optional
        Parameters with defaults.

    Examples
    --------
    >>> m = custom_model("double_integrator", [("position", "m"), ("speed", "m/s")],
    ...                  [("acceleration", "m/s^2")], lambda x, u, p: [x[1], u[0]])
    >>> m.nx, m.nu
    (2, 1)
    """
    if not states or not inputs:
        raise InvalidParameterError("states/inputs", "a model needs at least one of each", name)
    return _build(name, _as_symbols(states), _as_symbols(inputs), tuple(parameters), function)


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
        return (
            -x[1] / tx + rx * kx / tx * u[0],
            -x[3] / ty + ry * ky / ty * u[1],
            -x[5] / tz + rz * kz / tz * u[2],
        )

    def f(x: ca.SX, u: ca.SX, p: ca.SX) -> list[ca.SX]:
        g = p[9]
        sx, cx, sy, cy = unit_vectors(x)
        ddx, ddy, ddl = accelerations(x, u, p)
        l, dl = x[4], x[5]
        dthx, dthy = x[7], x[9]
        ddthx = (
            -(ddx * cx + g * sx) / (l * cy) - 2 * dl / l * dthx + 2 * sy / cy * dthx * dthy
        )
        ddthy = (
            (ddx * sx * sy - ddy * cy - g * cx * sy) / l - 2 * dl / l * dthy
            - sy * cy * dthx**2
        )
        return [x[1], ddx, x[3], ddy, dl, ddl, dthx, ddthx, dthy, ddthy]

    states = (
        *OVERHEAD_CRANE_STATES[:6],
        Symbol("swing_angle_x", "rad",
               "theta_x, rope angle from the vertical projected on the x-z plane"),
        Symbol("swing_rate_x", "rad/s", "theta_x'"),
        Symbol("swing_angle_y", "rad", "theta_y, rope angle out of the x-z plane"),
        Symbol("swing_rate_y", "rad/s", "theta_y'"),
    )
    inputs = (
        Symbol("trolley_voltage", "V", "u1 = v_x, trolley motor voltage"),
        Symbol("girder_voltage", "V", "u2 = v_y, girder motor voltage"),
        Symbol("hoist_voltage", "V", "u3 = v_z, hoist motor voltage"),
    )

    def expressions(x: ca.SX, u: ca.SX, p: ca.SX) -> dict[str, tuple[Any, str]]:
        sx, cx, sy, cy = unit_vectors(x)
        l, dl, dthx, dthy = x[4], x[5], x[7], x[9]
        offset_x, offset_y = l * sx * cy, l * sy
        speed_x = x[1] + dl * sx * cy + l * (cx * cy * dthx - sx * sy * dthy)
        speed_y = x[3] + dl * sy + l * cy * dthy
        return {
            "load_x": (x[0] + offset_x, "m"),
            "load_y": (x[2] + offset_y, "m"),
            "load_z": (-l * cx * cy, "m"),
            "load_x_speed": (speed_x, "m/s"),
            "load_y_speed": (speed_y, "m/s"),
            "swing_x": (ca.asin(sx * cy), "rad"),
            "swing_y": (ca.asin(sy), "rad"),
            "swing_angle": (ca.atan2(ca.sqrt((sx * cy) ** 2 + sy**2), cx * cy), "rad"),
        }

    return _build(
        "spherical_crane", states, inputs, OVERHEAD_CRANE_PARAMETERS, f, expressions
    )
