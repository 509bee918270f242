"""The :class:`Model` object: symbolic dynamics with named, unit-documented symbols.

A :class:`Model` holds CasADi SX column vectors of states ``x``, inputs ``u`` and
parameters ``p``, the right-hand side ``rhs = f(x, u, p)`` of ``x' = f(x, u, p)``,
and names, units and descriptions of every symbol. Parameters stay symbolic, so one
problem built on a model serves many rope lengths. :func:`custom_model` builds a user's model.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from crane_ocp.errors import InvalidParameterError, require_finite

__all__ = ["Symbol", "Parameter", "Model", "custom_model", "GRAVITY", "GRAVITY_PARAMETER"]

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
    name : str
        Identifier used in :meth:`Model.parameter_values` and :meth:`Model.symbol`.
    unit : str
        SI unit (``"-"`` for dimensionless).
    description : str
        What the parameter is, for people.
    """

    default: float = 0.0
    lower: float = -np.inf
    source: str = ""


#: The gravity parameter ``gravity`` (m/s^2, default :data:`GRAVITY`) of every crane model.
GRAVITY_PARAMETER = Parameter(
    "gravity", "m/s^2", "gravitational acceleration g", default=GRAVITY, lower=0.0,
    source="standard gravity, as in Hong et al.")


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
        ``f(t, x, u, p)``; most models do not depend on the time ``t``
        (:attr:`time_dependent`).
    expressions : dict of str to casadi.SX
        Named outputs of ``(x, u, p)`` usable like states in ``sample``
        (for instance the swing angles of the 3D crane).
    expression_units : dict of str to str
        Units of those outputs.
    t : casadi.SX
        Time symbol (s), a scalar; made by default.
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
    #: The time symbol (s) that ``rhs`` and expressions may use; a scalar SX.
    t: ca.SX = field(default_factory=lambda: ca.SX.sym("t"))

    def __post_init__(self) -> None:
        if self.rhs.shape != (len(self.states), 1):
            raise InvalidParameterError(
                "rhs", f"must have one entry per state ({len(self.states)})", self.rhs.shape)
        names = [s.name for s in (*self.states, *self.inputs, *self.parameters)]
        names += list(self.expressions)
        duplicates = {n for n in names if names.count(n) > 1}
        if duplicates:
            raise InvalidParameterError("names", "must be unique", sorted(duplicates))
        timed = ca.Function(
            f"{self.name}_ft", [self.t, self.x, self.u, self.p], [self.rhs],
            ["t", "x", "u", "p"], ["xdot"])
        object.__setattr__(self, "_time_dynamics", timed)
        object.__setattr__(self, "_time_dependent", bool(ca.depends_on(self.rhs, self.t)))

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
        """Index of the state called ``name``.

        Parameters
        ----------
        name : str
            Name of a state.
        """
        return _index(self.state_names, name, "state")

    def input_index(self, name: str) -> int:
        """Index of the input called ``name``.

        Parameters
        ----------
        name : str
            Name of an input.
        """
        return _index(self.input_names, name, "input")

    def parameter_index(self, name: str) -> int:
        """Index of the parameter called ``name``.

        Parameters
        ----------
        name : str
            Name of a parameter.
        """
        return _index(self.parameter_names, name, "parameter")

    def unit(self, name: str) -> str:
        """SI unit of a state, input, parameter or expression.

        Parameters
        ----------
        name : str
            Name of a state, input, parameter or expression.
        """
        for s in (*self.states, *self.inputs, *self.parameters):
            if s.name == name:
                return s.unit
        if name in self.expression_units:
            return self.expression_units[name]
        raise InvalidParameterError("name", f"is not a symbol of model {self.name!r}", name)

    def symbol(self, name: str) -> ca.SX:
        """The SX symbol or expression called ``name`` (state, input, parameter, output).

        Parameters
        ----------
        name : str
            Name of a state, input, parameter or expression.
        """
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
            name)

    # ------------------------------------------------------------- functions
    @property
    def time_dependent(self) -> bool:
        """True when the dynamics depend explicitly on the time ``t``."""
        return bool(self._time_dependent)  # type: ignore[attr-defined]

    @property
    def time_dynamics(self) -> ca.Function:
        """CasADi function ``f(t, x, u, p) -> xdot`` (every model has one)."""
        return self._time_dynamics  # type: ignore[attr-defined]

    @property
    def dynamics(self) -> ca.Function:
        """CasADi function ``f(x, u, p) -> xdot`` of a time-invariant model.

        Raises
        ------
        InvalidParameterError
            For a time-dependent model (use :attr:`time_dynamics`).
        """
        if self.time_dependent:
            raise InvalidParameterError(
                "model", "depends on time: use time_dynamics(t, x, u, p)", self.name)
        cached = self.__dict__.get("_dynamics")
        if cached is None:
            cached = ca.Function(f"{self.name}_f", [self.x, self.u, self.p], [self.rhs],
                                 ["x", "u", "p"], ["xdot"])
            object.__setattr__(self, "_dynamics", cached)
        return cached

    def function(self, expression: ca.SX, name: str = "expr") -> ca.Function:
        """CasADi function ``(x, u, p) -> expression``.

        Parameters
        ----------
        expression : casadi.SX
            Expression of the model's ``x``, ``u`` and ``p``.
        name : str
            Name of the CasADi function.

        Raises
        ------
        InvalidParameterError
            When ``expression`` depends on the time (use :meth:`time_function`).
        """
        if ca.depends_on(ca.SX(expression), self.t):
            raise InvalidParameterError(
                "expression", "depends on time: use time_function(expression)", name)
        return ca.Function(name, [self.x, self.u, self.p], [expression])

    def time_function(self, expression: ca.SX, name: str = "expr") -> ca.Function:
        """CasADi function ``(t, x, u, p) -> expression``, for expressions that may use
        the time symbol :attr:`t` (s).

        Parameters
        ----------
        expression : casadi.SX
            Expression of the model's ``t``, ``x``, ``u`` and ``p``.
        name : str
            Name of the CasADi function.
        """
        return ca.Function(name, [self.t, self.x, self.u, self.p], [expression])

    def parameter_values(self, values: Mapping[str, float] | None = None,
                         **overrides: float) -> NDArray[Any]:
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
                sorted(unknown))
        out = np.empty(self.np)
        for i, par in enumerate(self.parameters):
            value = require_finite(par.name, given.get(par.name, par.default))
            if not value > par.lower:
                raise InvalidParameterError(par.name, f"must be > {par.lower:g} {par.unit}", value)
            out[i] = value
        return out

    def evaluate(self, x: Any, u: Any, p: Any) -> NDArray[Any]:
        """Numeric ``f(x, u, p)`` as a flat array (time-invariant models).

        Parameters
        ----------
        x, u, p : array_like
            State, input and parameter vectors, in the units of :attr:`states`, :attr:`inputs` and
            :attr:`parameters`.
        """
        return np.asarray(self.dynamics(x, u, p), dtype=float).ravel()

    @property
    def is_linear(self) -> bool:
        """True when ``f`` is affine in ``(x, u)`` with coefficients that may depend on ``p``
        but not on the time (exact propagation applies)."""
        cached = self.__dict__.get("_is_linear")
        if cached is None:  # symbolic work once per model
            xu = ca.vertcat(self.x, self.u)
            jac = ca.jacobian(self.rhs, xu)
            cached = not bool(ca.depends_on(jac, xu)) and not self.time_dependent
            object.__setattr__(self, "_is_linear", cached)
        return bool(cached)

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
            self.rhs, ca.vertcat(self.x, self.u), ca.DM.zeros(self.nx + self.nu, 1))
        return A, B, zero

    def with_inputs(self, applied: ca.SX, name: str | None = None) -> Model:
        """The same symbols with ``u`` replaced by ``applied(x, u, p)`` in the dynamics and the
        expressions (inputs that follow a feedback law on some arc).

        Parameters
        ----------
        applied : casadi.SX
            Column of ``nu`` expressions of ``x``, ``u`` and ``p`` (input units).
        name : str, optional
            Name of the new model; default: this model's name.
        """
        def substitute(expression: ca.SX) -> ca.SX:
            return ca.substitute(ca.SX(expression), self.u, applied)

        return Model(
            name=name or f"{self.name}_law", states=self.states, inputs=self.inputs,
            parameters=self.parameters, x=self.x, u=self.u, p=self.p,
            rhs=substitute(self.rhs),
            expressions={k: substitute(v) for k, v in self.expressions.items()},
            expression_units=dict(self.expression_units), t=self.t)

    def describe(self) -> str:
        """A table of every symbol with its unit, for people."""
        lines = [f"model {self.name}"]
        for title, items in (("states", self.states), ("inputs", self.inputs)):
            lines.append(f"  {title}:")
            lines += [f"    {s.name:<22} [{s.unit}]  {s.description}" for s in items]
        lines.append("  parameters:")
        lines += [
            f"    {s.name:<22} [{s.unit}]  default {s.default:g}  {s.description}"
            for s in self.parameters]
        return "\n".join(lines)


def _index(names: Sequence[str], name: str, kind: str) -> int:
    try:
        return list(names).index(name)
    except ValueError:
        raise InvalidParameterError(
            kind, f"unknown; known {kind}s: {', '.join(names)}", name
        ) from None


def _as_parameters(items: Sequence[Parameter | str | tuple[Any, ...]]) -> tuple[Parameter, ...]:
    out = []
    for item in items:
        if isinstance(item, Parameter):
            out.append(item)
        elif isinstance(item, str):
            out.append(Parameter(item))
        elif isinstance(item, tuple) and item and isinstance(item[0], str):
            out.append(Parameter(*item))
        else:
            raise InvalidParameterError(
                "parameters", "each must be a Parameter, a name, or (name, unit, description, "
                "default)", item)
    return tuple(out)


def custom_model(
    name: str,
    states: Sequence[Symbol | str | tuple[str, ...]],
    inputs: Sequence[Symbol | str | tuple[str, ...]],
    function: Callable[..., Any],
    parameters: Sequence[Parameter | str | tuple[Any, ...]] = (),
    *,
    time_dependent: bool = False,
    expressions: Callable[[ca.SX, ca.SX, ca.SX], Mapping[str, tuple[Any, str]]] | None = None,
) -> Model:
    """A model from names and ``function(x, u, p) -> x'`` (a user's, or a ready-made one).

    Parameters
    ----------
    name : str
        Model name.
    states, inputs : sequence of Symbol, str or (name, unit[, description])
        State and input descriptions in vector order.
    function : callable
        ``function(x, u, p)`` with SX column vectors (``function(t, x, u, p)`` with the time
        ``t`` in s when ``time_dependent``), returning a list or SX of ``len(states)``
        derivatives.
    parameters : sequence of Parameter, str or tuple, optional
        Parameters: a :class:`Parameter`, a name (default 0, any value allowed) or
        ``(name, unit, description, default)``.
    time_dependent : bool
        The dynamics depend explicitly on time (a prescribed rope length ``l(t)``, say).
    expressions : callable, optional
        ``expressions(x, u, p) -> {name: (SX expression, unit)}``: named outputs usable like
        states in ``sample`` (:attr:`Model.expressions`).

    Examples
    --------
    >>> m = custom_model("double_integrator", [("position", "m"), ("speed", "m/s")],
    ...                  [("acceleration", "m/s^2")], lambda x, u, p: [x[1], u[0]])
    >>> m.nx, m.nu
    (2, 1)
    """
    if not states or not inputs:
        raise InvalidParameterError("states/inputs", "a model needs at least one of each", name)
    if isinstance(parameters, (str, Parameter)):
        parameters = (parameters,)
    xs, us, ps = _as_symbols(states), _as_symbols(inputs), _as_parameters(parameters)
    t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", len(xs)), ca.SX.sym("u", len(us)), ca.SX.sym(
        "p", len(ps))
    rule = (f"must return {len(xs)} derivatives (one per state: "
            f"{', '.join(s.name for s in xs)}) as a list or an SX column, built from "
            f"x[0..{len(xs) - 1}], u[0..{len(us) - 1}]"
            + (f" and p[0..{len(ps) - 1}]" if ps else " (the model has no parameters)"))
    what = getattr(function, "__name__", repr(function))
    try:
        rhs = function(t, x, u, p) if time_dependent else function(x, u, p)
        rhs = ca.vertcat(*rhs) if isinstance(rhs, (list, tuple)) else ca.SX(rhs)
    except Exception as error:  # CasADi raises RuntimeError, NotImplementedError, ...
        raise InvalidParameterError("function", f"{rule}; calling it with symbols failed: "
                                    f"{type(error).__name__}: {str(error).splitlines()[0]}",
                                    what) from None
    if rhs.numel() != len(xs):
        raise InvalidParameterError("function", f"{rule}; it returned {rhs.numel()}", what)
    named = dict(expressions(x, u, p)) if expressions else {}
    return Model(name=name, states=xs, inputs=us, parameters=ps, x=x, u=u, p=p,
                 rhs=ca.reshape(rhs, len(xs), 1),
                 expressions={k: ca.SX(v[0]) for k, v in named.items()},
                 expression_units={k: v[1] for k, v in named.items()}, t=t)
