"""Direct multiple shooting: a :class:`~crane_ocp.problem.Problem` becomes an NLP.

The NLP is built once, on expanded SX wherever the integrator allows it (RK4 and the
exact propagator; CVODES needs MX), with the model parameters as NLP parameters and every
stage duration as a decision variable (a fixed duration is a variable with equal bounds). So
one :class:`TranscribedProblem` is solved many times with new parameters, new bounds of a
problem of the same structure, and warm starts, without rebuilding.

Integrators of one control interval of length ``h`` with constant input:

:class:`RK4`
    Classical Runge-Kutta with ``substeps`` steps.
:class:`Exact`
    Exact propagation of a linear model ``x' = A(p) x + B(p) u + c(p)``: the matrix
    exponential of the augmented matrix ``h [[A, B, c], [0, 0, 0]]`` by scaling and squaring of
    its Taylor series, written in SX (``casadi.expm`` is missing from the PyPI wheel). The
    number of squarings keeps the scaled matrix norm below 1/8 for intervals up to four times
    the expected length, where a 16-term series is exact to rounding.
:class:`CVODES`
    SUNDIALS CVODES with tight tolerances, for nonlinear models where exactness matters.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import (
    InvalidParameterError,
    require_finite,
    require_integer,
    require_positive,
)
from crane_ocp.models import Model
from crane_ocp.problem import FreeTime, Lagrange, Mayer, MinimumTime, Problem
from crane_ocp.solution import Solution, SolverStatus

__all__ = [
    "RK4",
    "Exact",
    "CVODES",
    "MultipleShooting",
    "SolverOptions",
    "Guess",
    "TranscribedProblem",
    "build",
    "solve",
]


# ----------------------------------------------------------------------------- integrators
@dataclass(frozen=True)
class RK4:
    """Classical fourth-order Runge-Kutta with ``substeps`` steps per control interval."""

    substeps: int = 2

    def __post_init__(self) -> None:
        require_integer("RK4.substeps", self.substeps, minimum=1)


@dataclass(frozen=True)
class Exact:
    """Exact propagation of a linear model (matrix exponential in SX).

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


@dataclass(frozen=True)
class CVODES:
    """SUNDIALS CVODES (variable order BDF) with absolute and relative tolerances."""

    abstol: float = 1e-12
    reltol: float = 1e-12

    def __post_init__(self) -> None:
        require_positive("CVODES.abstol", self.abstol)
        require_positive("CVODES.reltol", self.reltol)


Integrator = RK4 | Exact | CVODES


@dataclass(frozen=True)
class MultipleShooting:
    """Direct multiple shooting with piecewise-constant inputs.

    Parameters
    ----------
    integrator : RK4, Exact or CVODES
        Propagation over one control interval. ``Exact`` needs a linear model.
    """

    integrator: Integrator = field(default_factory=RK4)


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT options, validated in one place.

    Parameters
    ----------
    tolerance : float
        IPOPT ``tol`` (scaled NLP error).
    constraint_tolerance : float
        IPOPT ``constr_viol_tol`` (absolute constraint violation).
    max_iterations : int
        IPOPT ``max_iter``.
    print_level : int
        IPOPT ``print_level`` (0 silent ... 12).
    linear_solver : str
        IPOPT ``linear_solver`` (MUMPS ships with CasADi).
    hessian : {"exact", "limited-memory"}
        IPOPT ``hessian_approximation``.
    warm_start_multipliers : bool
        Pass the multipliers of a previous solution to IPOPT's warm start.
    bound_relax_factor : float
        IPOPT ``bound_relax_factor``. IPOPT's default (1e-8) relaxes every bound by that
        much, relative; a problem that is infeasible only because its input bounds leave no
        room (e.g. ``(0, 0)``) is then "solved" with inputs of 1e-8 and an enormous time.
        crane_ocp uses 0: the bounds are the user's, and infeasibility is reported as such.
    extra : mapping
        Further IPOPT options by name, passed unchanged.
    """

    tolerance: float = 1e-8
    constraint_tolerance: float = 1e-9
    max_iterations: int = 3000
    print_level: int = 0
    linear_solver: str = "mumps"
    hessian: str = "exact"
    warm_start_multipliers: bool = True
    bound_relax_factor: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require_positive("SolverOptions.tolerance", self.tolerance)
        require_positive("SolverOptions.constraint_tolerance", self.constraint_tolerance)
        require_integer("SolverOptions.max_iterations", self.max_iterations, minimum=1)
        require_integer("SolverOptions.print_level", self.print_level, minimum=0)
        require_finite("SolverOptions.bound_relax_factor", self.bound_relax_factor)
        if self.bound_relax_factor < 0:
            raise InvalidParameterError("SolverOptions.bound_relax_factor", "must be >= 0",
                                        self.bound_relax_factor)
        if self.hessian not in ("exact", "limited-memory"):
            raise InvalidParameterError(
                "SolverOptions.hessian", "must be 'exact' or 'limited-memory'", self.hessian
            )

    def ipopt(self) -> dict[str, Any]:
        """The options dictionary for ``casadi.nlpsol``."""
        ipopt = {
            "tol": self.tolerance,
            "constr_viol_tol": self.constraint_tolerance,
            "max_iter": self.max_iterations,
            "print_level": self.print_level,
            "linear_solver": self.linear_solver,
            "hessian_approximation": self.hessian,
            "bound_relax_factor": self.bound_relax_factor,
            "sb": "yes",
        }
        ipopt.update(self.extra)
        return {"ipopt": ipopt, "print_time": False, "error_on_fail": False}


@dataclass(frozen=True)
class Guess:
    """Initial guess: any field left ``None`` is filled by the default rule.

    Parameters
    ----------
    durations : array_like, shape (n_stages,)
        Stage durations (s).
    states : array_like, shape (nx, n_nodes)
        States at the nodes.
    inputs : array_like, shape (nu, n_intervals)
        Inputs on the intervals.
    """

    durations: Any = None
    states: Any = None
    inputs: Any = None


# --------------------------------------------------------------------------- discretisation
def _rk4_function(model: Model, substeps: int, lagrange: ca.SX | None) -> ca.Function:
    x, u, p = model.x, model.u, model.p
    h = ca.SX.sym("h")
    q_rate = ca.Function("q", [x, u, p], [lagrange if lagrange is not None else ca.SX(0)])
    f = model.dynamics
    dt = h / substeps
    xk, qk = x, ca.SX(0)
    for _ in range(substeps):
        k1, l1 = f(xk, u, p), q_rate(xk, u, p)
        k2, l2 = f(xk + dt / 2 * k1, u, p), q_rate(xk + dt / 2 * k1, u, p)
        k3, l3 = f(xk + dt / 2 * k2, u, p), q_rate(xk + dt / 2 * k2, u, p)
        k4, l4 = f(xk + dt * k3, u, p), q_rate(xk + dt * k3, u, p)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        qk = qk + dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
    return ca.Function("F", [x, u, h, p], [xk, qk], ["x0", "u", "h", "p"], ["xf", "qf"])


def expm_taylor(matrix: ca.SX, terms: int, squarings: int) -> ca.SX:
    """Matrix exponential ``exp(matrix)`` by scaling, a Taylor series and squaring (SX)."""
    n = matrix.shape[0]
    scaled = matrix / (2.0**squarings)
    identity = ca.SX.eye(n)
    # Horner: I + Z (I + Z/2 (I + Z/3 (...)))
    result = identity
    for k in range(terms, 0, -1):
        result = identity + ca.mtimes(scaled, result) / k
    for _ in range(squarings):
        result = ca.mtimes(result, result)
    return result


def _exact_function(model: Model, spec: Exact, interval_bound: float, p0: np.ndarray,
                    lagrange: ca.SX | None) -> ca.Function:
    """Transition blocks ``(Phi, Gamma_u, Gamma_c)(h, p)``: ``x(h) = Phi x + Gamma_u u +
    Gamma_c`` for constant ``u``. Computed once per stage, shared by its intervals."""
    if lagrange is not None:
        raise InvalidParameterError("integrator", "Exact does not integrate a Lagrange cost",
                                    "Exact")
    if not model.is_linear:
        raise InvalidParameterError(
            "integrator", f"Exact needs a linear model; {model.name!r} is not affine in (x, u)",
            "Exact",
        )
    A, B, c = model.linear_matrices()
    p = model.p
    h = ca.SX.sym("h")
    n, m = model.nx, model.nu
    # exp(h [[A, B, c], [0, 0, 0]]) = [[Phi, Gamma_u, Gamma_c], [0, I, 0], [0, 0, 1]]: the
    # series depends on h and p only; state and input enter the result linearly.
    aug = ca.SX.zeros(n + m + 1, n + m + 1)
    aug[:n, :n] = A
    aug[:n, n:n + m] = B
    aug[:n, n + m] = c
    squarings = spec.squarings
    if squarings is None:
        a_num = np.asarray(ca.Function("A", [p], [A])(p0), dtype=float)
        norm = float(np.max(np.sum(np.abs(a_num), axis=1)))
        scale = max(norm, 1.0) * 4.0 * interval_bound
        squarings = max(0, math.ceil(math.log2(scale / 0.125)))
    phi = expm_taylor(h * aug, spec.terms, squarings)
    return ca.Function("transition", [h, p], [phi[:n, :n], phi[:n, n:n + m], phi[:n, n + m]],
                       ["h", "p"], ["Phi", "Gamma_u", "Gamma_c"])


def _cvodes_function(model: Model, spec: CVODES, lagrange: ca.SX | None) -> ca.Function:
    h = ca.SX.sym("h")
    dae: dict[str, Any] = {"x": model.x, "p": ca.vertcat(model.u, model.p, h),
                           "ode": h * model.rhs}
    if lagrange is not None:
        dae["quad"] = h * lagrange
    integ = ca.integrator("cvodes_interval", "cvodes", dae, 0.0, 1.0,
                          {"abstol": spec.abstol, "reltol": spec.reltol,
                           "max_num_steps": 100000})
    x = ca.MX.sym("x", model.nx)
    u = ca.MX.sym("u", model.nu)
    hh = ca.MX.sym("h")
    p = ca.MX.sym("p", model.np)
    out = integ(x0=x, p=ca.vertcat(u, p, hh))
    qf = out["qf"] if lagrange is not None else ca.MX(0)
    return ca.Function("F", [x, u, hh, p], [out["xf"], qf], ["x0", "u", "h", "p"],
                       ["xf", "qf"])


# ------------------------------------------------------------------------- the built NLP
@dataclass(frozen=True, eq=False)
class _Layout:
    """Where each stage's nodes and intervals sit in the NLP."""

    n_stages: int
    interval_stage: np.ndarray  # (K,) stage index of each interval
    stage_first_interval: np.ndarray  # (S + 1,)
    n_intervals: int
    n_nodes: int


class TranscribedProblem:
    """A problem transcribed by multiple shooting into a built IPOPT solver.

    Do not build one directly; use :func:`build`. Reuse it: :meth:`solve` takes new
    parameters, a warm start, and optionally a problem of the same structure with other
    bounds or boundary values.
    """

    def __init__(self, problem: Problem, method: MultipleShooting,
                 options: SolverOptions) -> None:
        start = time.perf_counter()
        self.problem = problem
        self.method = method
        self.options = options
        model = problem.model
        self.model = model
        stages = problem.stages
        intervals = np.array([s.intervals for s in stages])
        first = np.concatenate([[0], np.cumsum(intervals)])
        self.layout = _Layout(
            n_stages=len(stages),
            interval_stage=np.repeat(np.arange(len(stages)), intervals),
            stage_first_interval=first,
            n_intervals=int(first[-1]),
            n_nodes=int(first[-1]) + 1,
        )
        lagrange = problem.cost.expression if isinstance(problem.cost, Lagrange) else None
        spec = method.integrator
        p0 = problem.parameter_values()
        if isinstance(spec, Exact):
            bound = max(
                (s.duration.upper if s.free and math.isfinite(s.duration.upper)
                 else s.duration_guess) / s.intervals
                for s in stages
            )
            bound = max(bound, max(s.duration_guess / s.intervals for s in stages))
        sym: Any = ca.MX if isinstance(spec, CVODES) else ca.SX

        def discretise(stage_model: Model, stage_lagrange: ca.SX | None) -> ca.Function:
            if isinstance(spec, RK4):
                return _rk4_function(stage_model, spec.substeps, stage_lagrange)
            if isinstance(spec, Exact):
                return _exact_function(stage_model, spec, bound, p0, stage_lagrange)
            if isinstance(spec, CVODES):
                return _cvodes_function(stage_model, spec, stage_lagrange)
            raise InvalidParameterError("integrator", "unknown integrator", spec)

        # One discretisation per distinct stage model (stages with input laws have their own).
        functions: dict[int, ca.Function] = {}
        stage_functions = []
        for s_i in range(len(stages)):
            stage_model = problem.stage_model(s_i)
            if id(stage_model) not in functions:
                stage_lagrange = None if lagrange is None else ca.substitute(
                    ca.SX(lagrange), model.u, problem.applied_inputs(s_i))
                functions[id(stage_model)] = discretise(stage_model, stage_lagrange)
            stage_functions.append(functions[id(stage_model)])
        F = stage_functions[0]
        self.discretisation = F

        K, S, nx, nu = self.layout.n_intervals, self.layout.n_stages, model.nx, model.nu
        T = sym.sym("T", S)
        X = sym.sym("X", nx, K + 1)
        U = sym.sym("U", nu, K)
        P = sym.sym("P", model.np)
        xf_parts, qf_parts = [], []
        for s_i, stage in enumerate(stages):
            k0, k1 = first[s_i], first[s_i + 1]
            h = T[s_i] / stage.intervals
            F = stage_functions[s_i]
            if isinstance(spec, Exact):
                Phi, Gu, Gc = F(h, P)
                xf_parts.append(ca.mtimes(Phi, X[:, k0:k1]) + ca.mtimes(Gu, U[:, k0:k1])
                                + ca.repmat(Gc, 1, k1 - k0))
                qf_parts.append(ca.DM.zeros(1, k1 - k0))
            else:
                n_s = k1 - k0
                xs, qs = F.map(n_s)(X[:, k0:k1], U[:, k0:k1], ca.repmat(h, 1, n_s),
                                    ca.repmat(P, 1, n_s))
                xf_parts.append(xs)
                qf_parts.append(qs)
        xf, qf = ca.horzcat(*xf_parts), ca.horzcat(*qf_parts)
        continuity = xf - X[:, 1:]
        g_parts = [ca.vec(continuity)]
        g_kinds: list[tuple[str, int, int]] = [("continuity", 0, nx * K)]
        offset = nx * K
        self._path_slices: list[tuple[int, int, int, str]] = []  # (stage, index, start, count)
        for s in range(len(stages)):
            k0, k1 = first[s], first[s + 1]
            for j, (expression, _, _, enforce) in enumerate(_stage_constraints(problem, s)):
                gfun = ca.Function("g", [model.x, model.u, model.p], [expression])
                n_int = k1 - k0
                gmap = gfun.map(n_int)
                left = gmap(X[:, k0:k1], U[:, k0:k1], ca.repmat(P, 1, n_int))
                if enforce == "intervals":
                    right = gmap(X[:, k0 + 1:k1 + 1], U[:, k0:k1], ca.repmat(P, 1, n_int))
                    values = ca.vertcat(left, right)
                else:
                    values = ca.horzcat(left, gfun(X[:, k1], U[:, k1 - 1], P))
                values = ca.vec(values)
                g_parts.append(values)
                self._path_slices.append((s, j, offset, values.numel()))
                offset += values.numel()
        for c in problem.final_constraints:
            cfun = ca.Function("c", [model.x, model.p], [ca.SX(c)])
            value = ca.vec(cfun(X[:, K], P))
            g_parts.append(value)
            g_kinds.append(("final", offset, value.numel()))
            offset += value.numel()
        self._n_g = offset
        cost = problem.cost
        if isinstance(cost, MinimumTime):
            J = ca.sum1(T)
        elif isinstance(cost, Mayer):
            J = ca.Function("m", [model.x, model.p], [ca.SX(cost.expression)])(X[:, K], P)
        else:
            J = ca.sum2(qf)
        w = ca.vertcat(T, ca.vec(X), ca.vec(U))
        nlp = {"x": w, "p": P, "f": J, "g": ca.vertcat(*g_parts)}
        self._n_w = w.numel()
        self.solver = ca.nlpsol("crane_ocp", "ipopt", nlp, options.ipopt())
        self.build_time = time.perf_counter() - start
        self._structure = _structure_key(problem)

    # ------------------------------------------------------------------ numeric data
    def _bounds(self, problem: Problem) -> dict[str, np.ndarray]:
        model, lay = self.model, self.layout
        K, S, nx, nu = lay.n_intervals, lay.n_stages, model.nx, model.nu
        first = lay.stage_first_interval
        t_lo, t_hi = np.empty(S), np.empty(S)
        x_lo = np.full((nx, K + 1), -np.inf)
        x_hi = np.full((nx, K + 1), np.inf)
        u_lo = np.full((nu, K), -np.inf)
        u_hi = np.full((nu, K), np.inf)
        for s, stage in enumerate(problem.stages):
            if isinstance(stage.duration, FreeTime):
                t_lo[s], t_hi[s] = stage.duration.lower, stage.duration.upper
            else:
                t_lo[s] = t_hi[s] = float(stage.duration)
            nodes = slice(first[s], first[s + 1] + 1)
            for name, (lo, hi) in stage.state_bounds.items():
                i = model.state_index(name)
                x_lo[i, nodes] = np.maximum(x_lo[i, nodes], lo)
                x_hi[i, nodes] = np.minimum(x_hi[i, nodes], hi)
            ints = slice(first[s], first[s + 1])
            for name, (lo, hi) in stage.input_bounds.items():
                i = model.input_index(name)
                u_lo[i, ints], u_hi[i, ints] = lo, hi
            for name, value in stage.fixed_inputs.items():
                i = model.input_index(name)
                u_lo[i, ints] = u_hi[i, ints] = value
            for name in stage.input_laws:  # the law drives the dynamics; the variable is idle
                i = model.input_index(name)
                u_lo[i, ints] = u_hi[i, ints] = 0.0
        for name, value in problem.initial_state.items():
            i = model.state_index(name)
            x_lo[i, 0] = x_hi[i, 0] = value
        for name, value in problem.final_state.items():
            i = model.state_index(name)
            x_lo[i, K] = x_hi[i, K] = value
        lbx = np.concatenate([t_lo, x_lo.ravel(order="F"), u_lo.ravel(order="F")])
        ubx = np.concatenate([t_hi, x_hi.ravel(order="F"), u_hi.ravel(order="F")])
        lbg = np.zeros(self._n_g)
        ubg = np.zeros(self._n_g)
        constraints = [_stage_constraints(problem, s) for s in range(len(problem.stages))]
        for s, j, start, count in self._path_slices:
            _, lower, upper, _ = constraints[s][j]
            lbg[start:start + count] = lower
            ubg[start:start + count] = upper
        return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}

    def default_guess(self, problem: Problem | None = None) -> Guess:
        """The default initial guess: straight lines between the given boundary values."""
        problem = problem or self.problem
        model, lay = self.model, self.layout
        K = lay.n_intervals
        durations = np.array([s.duration_guess for s in problem.stages])
        s_nodes = np.concatenate([[0.0], np.cumsum(np.repeat(
            durations / [s.intervals for s in problem.stages],
            [s.intervals for s in problem.stages]))])
        frac = s_nodes / s_nodes[-1]
        states = np.zeros((model.nx, K + 1))
        for i, name in enumerate(model.state_names):
            a = problem.initial_state.get(name)
            b = problem.final_state.get(name)
            if a is not None and b is not None:
                states[i] = a + (b - a) * frac
            elif a is not None or b is not None:
                states[i] = a if a is not None else b
        inputs = np.zeros((model.nu, K))
        return Guess(durations=durations, states=states, inputs=inputs)

    def _initial_point(self, problem: Problem, guess: Guess | Solution | None,
                       bounds: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, Any]]:
        warm: dict[str, Any] = {}
        if isinstance(guess, Solution):
            if guess._raw is not None and guess._raw["structure"] == self._structure:
                x0 = np.array(guess._raw["x"], dtype=float)
                if self.options.warm_start_multipliers:
                    warm = {"lam_x0": guess._raw["lam_x"], "lam_g0": guess._raw["lam_g"]}
                return np.clip(x0, bounds["lbx"], bounds["ubx"]), warm
            guess = Guess(durations=guess.stage_durations, states=guess.states,
                          inputs=guess.inputs)
        default = self.default_guess(problem)
        guess = guess or default
        lay, model = self.layout, self.model
        durations = _fill(guess.durations, default.durations, (lay.n_stages,), "durations")
        states = _fill(guess.states, default.states, (model.nx, lay.n_nodes), "states")
        inputs = _fill(guess.inputs, default.inputs, (model.nu, lay.n_intervals), "inputs")
        x0 = np.concatenate([durations, states.ravel(order="F"), inputs.ravel(order="F")])
        lo, hi = bounds["lbx"], bounds["ubx"]
        # Inside the bounds; a zero input guess outside its bounds goes to the middle.
        finite = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(finite, 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)),
                       np.clip(x0, lo, hi))
        x0 = np.where((x0 < lo) | (x0 > hi), mid, x0)
        return x0, warm

    # ------------------------------------------------------------------------ solve
    def solve(
        self,
        *,
        parameters: Mapping[str, float] | None = None,
        initial_guess: Guess | Solution | None = None,
        problem: Problem | None = None,
    ) -> Solution:
        """Solve the NLP.

        Parameters
        ----------
        parameters : mapping of str to float, optional
            Model parameter values by name (over the problem's defaults).
        initial_guess : Guess or Solution, optional
            A previous solution of this built problem warm-starts IPOPT (primal and
            multipliers).
        problem : Problem, optional
            A problem of the same structure (model, stages and interval counts, constraint
            expressions, cost) with other bounds, durations or boundary values.

        Returns
        -------
        Solution
            Check ``solution.success``: a failed solve is returned with its status, never as
            optimal.
        """
        problem = problem or self.problem
        if problem is not self.problem and _structure_key(problem) != self._structure:
            raise InvalidParameterError(
                "problem", "must have the structure of the built problem (rebuild instead)",
                "different structure",
            )
        p = problem.parameter_values(parameters)
        bounds = self._bounds(problem)
        x0, warm = self._initial_point(problem, initial_guess, bounds)
        solver = self.solver
        args: dict[str, Any] = {"x0": x0, "p": p, **bounds, **warm}
        start = time.perf_counter()
        out = solver(**args)
        wall = time.perf_counter() - start
        stats = solver.stats()
        w = np.asarray(out["x"], dtype=float).ravel()
        lam_g = np.asarray(out["lam_g"], dtype=float).ravel()
        lam_x = np.asarray(out["lam_x"], dtype=float).ravel()
        status = SolverStatus.from_ipopt(stats)
        if not np.all(np.isfinite(w)):
            status = SolverStatus(False, "Nonfinite_Result", status.iterations,
                                  "IPOPT returned NaN or inf")
        lay, model = self.layout, self.model
        K, S, nx, nu = lay.n_intervals, lay.n_stages, model.nx, model.nu
        durations = w[:S]
        states = w[S:S + nx * (K + 1)].reshape((nx, K + 1), order="F")
        inputs = w[S + nx * (K + 1):].reshape((nu, K), order="F")
        for s_i, stage in enumerate(problem.stages):
            if stage.input_laws:  # report the input the law applies at each interval start
                law = problem.model.function(problem.applied_inputs(s_i))
                k0, k1 = lay.stage_first_interval[s_i], lay.stage_first_interval[s_i + 1]
                inputs[:, k0:k1] = np.asarray(law(states[:, k0:k1], inputs[:, k0:k1],
                                                  np.repeat(p[:, None], k1 - k0, axis=1)))
        costates = lam_g[: nx * K].reshape((nx, K), order="F")
        u_multipliers = lam_x[S + nx * (K + 1):].reshape((nu, K), order="F")
        return Solution(
            problem=problem,
            parameters=p,
            stage_durations=tuple(float(d) for d in durations),
            intervals=tuple(s.intervals for s in problem.stages),
            states=states,
            inputs=inputs,
            costates=costates,
            input_multipliers=u_multipliers,
            objective=float(out["f"]),
            status=status,
            solve_time=wall,
            build_time=self.build_time,
            _raw={"x": w, "lam_x": lam_x, "lam_g": lam_g, "structure": self._structure},
        )


def _fill(value: Any, default: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    if value is None:
        return np.asarray(default, dtype=float)
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise InvalidParameterError(f"initial_guess.{name}", f"must have shape {shape}",
                                    array.shape)
    if not np.all(np.isfinite(array)):
        raise InvalidParameterError(f"initial_guess.{name}", "must be finite", "NaN or inf")
    return array


def _stage_constraints(problem: Problem, stage: int) -> list[tuple[ca.SX, float, float, str]]:
    """Path inequalities of a stage as ``(expression, lower, upper, enforce)``, with the inputs
    that follow a law replaced by the law, and the bounds of those inputs imposed on the laws
    (at both ends of every interval)."""
    spec = problem.stages[stage]
    if not spec.input_laws:
        return [(pc.expression, pc.lower, pc.upper, pc.enforce) for pc in spec.path_constraints]
    model = problem.model
    applied = problem.applied_inputs(stage)
    out = [(ca.substitute(pc.expression, model.u, applied), pc.lower, pc.upper, pc.enforce)
           for pc in spec.path_constraints]
    for name in sorted(spec.input_laws):
        lo, hi = spec.input_bounds.get(name, (-math.inf, math.inf))
        out.append((applied[model.input_index(name)], lo, hi, "intervals"))
    return out


def _structure_key(problem: Problem) -> tuple[Any, ...]:
    return (
        id(problem.model),
        tuple(s.intervals for s in problem.stages),
        tuple(tuple(id(pc.expression) for pc in s.path_constraints) for s in problem.stages),
        tuple(tuple(pc.enforce for pc in s.path_constraints) for s in problem.stages),
        tuple(tuple(sorted((k, id(v)) for k, v in s.input_laws.items())) for s in problem.stages),
        tuple(id(c) for c in problem.final_constraints),
        type(problem.cost),
        id(getattr(problem.cost, "expression", None)),
    )


def build(
    problem: Problem,
    method: MultipleShooting | None = None,
    *,
    options: SolverOptions | None = None,
) -> TranscribedProblem:
    """Transcribe ``problem`` with ``method`` (default RK4 multiple shooting) and build IPOPT."""
    return TranscribedProblem(problem, method or MultipleShooting(), options or SolverOptions())


def solve(
    problem: Problem,
    method: MultipleShooting | None = None,
    *,
    options: SolverOptions | None = None,
    parameters: Mapping[str, float] | None = None,
    initial_guess: Guess | Solution | None = None,
) -> Solution:
    """Build and solve in one call; see :func:`build` and :meth:`TranscribedProblem.solve`."""
    return build(problem, method, options=options).solve(
        parameters=parameters, initial_guess=initial_guess
    )
