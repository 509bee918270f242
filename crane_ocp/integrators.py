"""Integrators of one interval, shared by the optimiser and the simulator.

Every integrator turns a :class:`~crane_ocp.models.Model` into a CasADi function of one
interval with constant input::

    F(x0, u, t0, h, p) -> (xf, qf)

``x0`` the state at the interval start, ``u`` the input held on the interval, ``t0`` the start
time (s; used by time-dependent models only), ``h`` the interval length (s), ``p`` the model
parameters; ``xf`` the state at ``t0 + h`` and ``qf`` the integral of an optional running cost
``L(t, x, u, p)`` over the interval.

:class:`RK4`
    Classical Runge-Kutta with ``substeps`` steps (SX, so an NLP built on it is expanded).
:class:`Exact`
    Exact propagation of a linear, time-invariant model ``x' = A(p) x + B(p) u + c(p)``: the
    matrix exponential of the augmented matrix ``h [[A, B, c], [0, 0, 0]]`` by scaling and
    squaring of its Taylor series, written in SX (``casadi.expm`` is missing from the PyPI
    wheel). The number of squarings keeps the scaled matrix norm below 1/8 for intervals up to
    four times the expected length, where a 16-term series is exact to rounding.
:class:`CVODES`
    SUNDIALS CVODES (BDF, error control) at tight tolerances, for nonlinear models where
    exactness matters; :meth:`CVODES.arc` also gives dense output for simulation.

:func:`rk4_steps` is classical RK4 of a plain callable, for numpy arrays or CasADi
expressions alike (hand-written reference integrations in tests and benchmarks).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_integer, require_positive
from crane_ocp.memo import Memo
from crane_ocp.models import Model

__all__ = ["RK4", "Exact", "CVODES", "Integrator", "expm_taylor", "rk4_steps"]

_INTERVAL_INPUTS = ["x0", "u", "t0", "h", "p"]
_INTERVAL_OUTPUTS = ["xf", "qf"]


def rk4_steps(f: Callable[[Any], Any], x: Any, duration: Any, steps: int) -> Any:
    """Classical RK4 of ``x' = f(x)`` over ``duration`` in ``steps`` equal steps.

    Only arithmetic on ``x`` and ``f(x)``, so numpy arrays and CasADi expressions alike.

    Parameters
    ----------
    f : callable
        Right-hand side ``f(x)`` (time-invariant; hold inputs fixed in a closure).
    x : numpy.ndarray or casadi.SX or casadi.MX
        State at the start.
    duration : float or casadi expression
        Length of the integration (s).
    steps : int
        Number of equal steps (>= 1).

    Returns
    -------
    numpy.ndarray or casadi expression
        The state after ``duration``.
    """
    h = duration / require_integer("steps", steps, minimum=1)
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _running_cost(model: Model, lagrange: ca.SX | None) -> ca.Function:
    value = ca.SX(0) if lagrange is None else ca.SX(lagrange)
    return ca.Function("L", [model.t, model.x, model.u, model.p], [value])


@dataclass(frozen=True)
class RK4:
    """Classical fourth-order Runge-Kutta with ``substeps`` steps per interval.

    Parameters
    ----------
    substeps : int
        Steps per control interval (>= 1).
    """

    substeps: int = 2

    def __post_init__(self) -> None:
        require_integer("RK4.substeps", self.substeps, minimum=1)

    def interval(self, model: Model, lagrange: ca.SX | None = None) -> ca.Function:
        """``F(x0, u, t0, h, p) -> (xf, qf)`` in SX.

        Parameters
        ----------
        model : Model
        lagrange : casadi.SX, optional
            Running cost ``L(t, x, u, p)`` integrated alongside (same RK4 weights).

        Returns
        -------
        casadi.Function
        """
        x, u, p = model.x, model.u, model.p
        t0, h = ca.SX.sym("t0"), ca.SX.sym("h")
        f, q = model.time_dynamics, _running_cost(model, lagrange)
        dt = h / self.substeps
        xk, qk, tk = x, ca.SX(0), t0
        for _ in range(self.substeps):
            k1, l1 = f(tk, xk, u, p), q(tk, xk, u, p)
            k2, l2 = f(tk + dt / 2, xk + dt / 2 * k1, u, p), q(tk + dt / 2, xk + dt / 2 * k1, u, p)
            k3, l3 = f(tk + dt / 2, xk + dt / 2 * k2, u, p), q(tk + dt / 2, xk + dt / 2 * k2, u, p)
            k4, l4 = f(tk + dt, xk + dt * k3, u, p), q(tk + dt, xk + dt * k3, u, p)
            xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            qk = qk + dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
            tk = tk + dt
        return ca.Function("F_rk4", [x, u, t0, h, p], [xk, qk], _INTERVAL_INPUTS, _INTERVAL_OUTPUTS)


def expm_taylor(matrix: ca.SX, terms: int, squarings: int) -> ca.SX:
    """Matrix exponential ``exp(matrix)`` by scaling, a Taylor series and squaring (SX).

    Parameters
    ----------
    matrix : casadi.SX
        Square matrix.
    terms : int
        Terms of the Taylor series of ``matrix / 2**squarings``.
    squarings : int
        Number of squarings.

    Returns
    -------
    casadi.SX
    """
    n = matrix.shape[0]
    scaled = matrix / (2.0**squarings)
    identity = ca.SX.eye(n)
    # E = exp(Z) - I by Horner, Z (I + Z/2 (I + Z/3 (...))), and squared as E <- 2E + E^2:
    # squaring I + E itself would round the small entries of a short interval's E against
    # the ones of I (a 1e-8 s pulse with squarings chosen for 8 s intervals loses 8 digits).
    inner = identity
    for k in range(terms, 1, -1):
        inner = identity + ca.mtimes(scaled, inner) / k
    excess = ca.mtimes(scaled, inner)
    for _ in range(squarings):
        excess = 2.0 * excess + ca.mtimes(excess, excess)
    return identity + excess


@dataclass(frozen=True)
class Exact:
    """Exact propagation of a linear, time-invariant model (matrix exponential in SX).

    Parameters
    ----------
    terms : int
        Terms of the Taylor series of the scaled matrix exponential.
    squarings : int or None
        Number of squarings; ``None`` chooses it at build time from the model's matrix norm at
        the default parameters and four times the longest expected interval.
    """

    terms: int = 16
    squarings: int | None = None

    def __post_init__(self) -> None:
        require_integer("Exact.terms", self.terms, minimum=4)
        if self.squarings is not None:
            require_integer("Exact.squarings", self.squarings, minimum=0)

    @staticmethod
    def check(model: Model, lagrange: ca.SX | None = None) -> None:
        """Raise :class:`InvalidParameterError` unless exact propagation applies.

        Parameters
        ----------
        model : Model
            Must be linear and time-invariant in ``x`` and ``u``.
        lagrange : casadi.SX, optional
            A Lagrange integrand; exact propagation does not integrate one, so any is rejected.
        """
        if lagrange is not None:
            raise InvalidParameterError("integrator", "Exact does not integrate a Lagrange cost "
                                        "(use RK4, CVODES or DirectCollocation)", "Exact")
        if not model.is_linear:
            raise InvalidParameterError(
                "integrator", f"Exact needs a linear model (affine in (x, u), time-invariant); "
                f"{model.name!r} is not", "Exact")

    def transition(self, model: Model, interval_bound: float, p0: np.ndarray) -> ca.Function:
        """Transition blocks ``(Phi, Gamma_u, Gamma_c)(h, p)`` with ``x(h) = Phi x0 +
        Gamma_u u + Gamma_c`` for constant ``u``; one evaluation serves every interval of the
        same length.

        Parameters
        ----------
        model : Model
            Linear and time-invariant.
        interval_bound : float
            The longest interval expected (s), which sets the number of squarings.
        p0 : numpy.ndarray
            Parameter values at which the matrix norm is estimated.

        Returns
        -------
        casadi.Function
        """
        h, aug, phi = self._exponential(model, interval_bound, p0)
        n, m = model.nx, model.nu
        return ca.Function("transition", [h, model.p],
                           [phi[:n, :n], phi[:n, n:n + m], phi[:n, n + m]],
                           ["h", "p"], ["Phi", "Gamma_u", "Gamma_c"])

    def taylor(self, model: Model, interval_bound: float, p0: np.ndarray) -> ca.Function:
        """The transition blocks and their first and second derivatives in ``h``, one column
        ``[h, vec(Phi, Gamma_u, Gamma_c), d/dh (...), d2/dh2 (...)]`` of ``(h, p)``.

        ``d/dh exp(h M) = M exp(h M)``, so the derivatives cost two matrix products.

        Parameters
        ----------
        model : Model
        interval_bound : float
            See :meth:`transition` (s).
        p0 : numpy.ndarray

        Returns
        -------
        casadi.Function
        """
        h, aug, phi = self._exponential(model, interval_bound, p0)
        n, m = model.nx, model.nu
        first = ca.mtimes(aug, phi)
        second = ca.mtimes(aug, first)

        def blocks(full: ca.SX) -> ca.SX:
            return ca.vertcat(ca.vec(full[:n, :n]), ca.vec(full[:n, n:n + m]), full[:n, n + m])

        return ca.Function("transition_taylor", [h, model.p],
                           [ca.vertcat(h, blocks(phi), blocks(first), blocks(second))])

    def _exponential(self, model: Model, interval_bound: float,
                     p0: np.ndarray) -> tuple[ca.SX, ca.SX, ca.SX]:
        self.check(model)
        A, B, c = model.linear_matrices()
        h = ca.SX.sym("h")
        n, m = model.nx, model.nu
        # exp(h [[A, B, c], [0, 0, 0]]) = [[Phi, Gamma_u, Gamma_c], [0, I, 0], [0, 0, 1]].
        aug = ca.SX.zeros(n + m + 1, n + m + 1)
        aug[:n, :n] = A
        aug[:n, n:n + m] = B
        aug[:n, n + m] = c
        squarings = self.squaring_count(model, interval_bound, p0, A)
        return h, aug, expm_taylor(h * aug, self.terms, squarings)

    def squaring_count(self, model: Model, interval_bound: float, p0: np.ndarray,
                       A: ca.SX | None = None) -> int:
        """The number of squarings the exponential uses: :attr:`squarings`, or when that is
        ``None`` the one chosen from the matrix norm at ``p0`` and ``interval_bound``.

        Parameters
        ----------
        model : Model
            Linear and time-invariant.
        interval_bound : float
            See :meth:`transition` (s).
        p0 : numpy.ndarray
            Parameter values at which the matrix norm is estimated.
        A : casadi.SX, optional
            ``model.linear_matrices()[0]`` when the caller has it.
        """
        if self.squarings is not None:
            return self.squarings
        if A is None:
            self.check(model)
            A = model.linear_matrices()[0]
        a_num = np.asarray(ca.Function("A", [model.p], [A])(p0), dtype=float)
        norm = float(np.max(np.sum(np.abs(a_num), axis=1)))
        scale = max(norm, 1.0) * 4.0 * max(interval_bound, 1e-300)
        return max(0, math.ceil(math.log2(scale / 0.125)))

    def interval(self, model: Model, lagrange: ca.SX | None = None, *,
                 interval_bound: float = 1.0, p0: np.ndarray | None = None) -> ca.Function:
        """``F(x0, u, t0, h, p) -> (xf, qf)`` from :meth:`transition` (``qf = 0``).

        Parameters
        ----------
        model : Model
        lagrange : None
            Exact propagation integrates no running cost.
        interval_bound : float
            See :meth:`transition` (s).
        p0 : numpy.ndarray, optional
            Defaults to the model's default parameters.

        Returns
        -------
        casadi.Function
        """
        self.check(model, lagrange)
        p0 = model.parameter_values() if p0 is None else p0
        blocks = self.transition(model, interval_bound, p0)
        x, u, p = model.x, model.u, model.p
        t0, h = ca.SX.sym("t0"), ca.SX.sym("h")
        phi, gu, gc = blocks(h, p)
        return ca.Function("F_exact", [x, u, t0, h, p],
                           [ca.mtimes(phi, x) + ca.mtimes(gu, u) + gc, ca.SX(0)],
                           _INTERVAL_INPUTS, _INTERVAL_OUTPUTS)


@dataclass(frozen=True)
class CVODES:
    """SUNDIALS CVODES (variable-order BDF) with absolute and relative tolerances.

    Parameters
    ----------
    abstol, reltol : float
        Absolute and relative local error tolerances (> 0).
    """

    abstol: float = 1e-12
    reltol: float = 1e-12

    def __post_init__(self) -> None:
        require_positive("CVODES.abstol", self.abstol)
        require_positive("CVODES.reltol", self.reltol)

    def _dae(self, model: Model, lagrange: ca.SX | None) -> dict[str, Any]:
        # Normalised time tau in [0, 1]: t = t0 + tau h, dx/dtau = h f(t, x, u, p). The start
        # time is a parameter of the integrator only when something depends on time (an
        # unused parameter costs a sensitivity direction for nothing).
        tau, h, t0 = ca.SX.sym("tau"), ca.SX.sym("h"), ca.SX.sym("t0")
        t = t0 + tau * h
        rhs = ca.substitute(model.rhs, model.t, t)
        quad = None if lagrange is None else h * ca.substitute(ca.SX(lagrange), model.t, t)
        timed = self._timed(model, lagrange)
        parameters = ca.vertcat(model.u, model.p, h, t0) if timed else ca.vertcat(
            model.u, model.p, h)
        dae: dict[str, Any] = {"t": tau, "x": model.x, "p": parameters, "ode": h * rhs}
        if quad is not None:
            dae["quad"] = quad
        return dae

    @staticmethod
    def _timed(model: Model, lagrange: ca.SX | None) -> bool:
        return model.time_dependent or (lagrange is not None
                                        and bool(ca.depends_on(ca.SX(lagrange), model.t)))

    def parameters(self, model: Model, u: Any, p: Any, h: Any, t0: Any,
                   lagrange: ca.SX | None = None) -> Any:
        """The integrator's parameter vector for input ``u``, parameters ``p``, interval
        length ``h`` (s) and start time ``t0`` (s) (numeric or symbolic).

        Parameters
        ----------
        model : Model
            The model the integrator was built for.
        u, p : casadi.SX, casadi.MX or array_like
            Input (model units) and parameter vector of the interval.
        h : float or casadi.SX or casadi.MX
            Interval length (s).
        t0 : float or casadi.SX or casadi.MX
            Time at the start of the interval (s); only part of the vector when the model or the
            ``lagrange`` integrand depends on the time.
        lagrange : casadi.SX, optional
            Integrand of a Lagrange cost, integrated as a quadrature.
        """
        if self._timed(model, lagrange):
            return ca.vertcat(u, p, h, t0)
        return ca.vertcat(u, p, h)

    def interval(self, model: Model, lagrange: ca.SX | None = None) -> ca.Function:
        """``F(x0, u, t0, h, p) -> (xf, qf)`` (MX: CVODES is a black box to the NLP).

        Parameters
        ----------
        model : Model
        lagrange : casadi.SX, optional
            Running cost integrated as a quadrature.

        Returns
        -------
        casadi.Function
        """
        integ = ca.integrator("cvodes_interval", "cvodes", self._dae(model, lagrange), 0.0,
                              1.0, {"abstol": self.abstol, "reltol": self.reltol,
                                    "max_num_steps": 100000,
                                    "quad_err_con": True})
        x, u = ca.MX.sym("x", model.nx), ca.MX.sym("u", model.nu)
        t0, h, p = ca.MX.sym("t0"), ca.MX.sym("h"), ca.MX.sym("p", model.np)
        out = integ(x0=x, p=self.parameters(model, u, p, h, t0, lagrange))
        qf = out["qf"] if lagrange is not None else ca.MX(0)
        return ca.Function("F_cvodes", [x, u, t0, h, p], [out["xf"], qf], _INTERVAL_INPUTS,
                           _INTERVAL_OUTPUTS)

    def arc(self, model: Model, points: int) -> ca.Function:
        """Dense output over one interval: an integrator with ``points`` equidistant outputs
        (the first is the initial state) called as ``F(x0=x, p=...)`` with the parameter
        vector of :meth:`parameters`.

        Parameters
        ----------
        model : Model
        points : int
            Output points including both ends (>= 2).

        Returns
        -------
        casadi.Function
            Its ``xf`` output has ``points - 1`` columns (the initial state is not repeated).
        """
        key = (model, int(points), float(self.abstol), float(self.reltol))
        return _ARCS.get_or_make(key, lambda: _cvodes_arc(*key))


#: Dense-output integrators by (model, points, tolerances); an entry pins its model.
_ARCS: Memo[ca.Function] = Memo("integrators.cvodes_arc", max_entries=64)


def _cvodes_arc(model: Model, points: int, abstol: float, reltol: float) -> ca.Function:
    grid = np.linspace(0.0, 1.0, max(points, 2))
    return ca.integrator(f"{model.name}_arc", "cvodes", CVODES(abstol, reltol)._dae(model, None),
                         0.0, grid[1:].tolist(),
                         {"abstol": abstol, "reltol": reltol, "max_num_steps": 200000,
                          "quad_err_con": True})


Integrator = RK4 | Exact | CVODES
