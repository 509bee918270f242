"""The interface every transcription method implements, and the NLP they share.

A :class:`Method` turns the dynamics of a :class:`~crane_ocp.problem.Problem` into NLP blocks;
:class:`TranscribedProblem` does everything else once, for every method: the decision
variables it shares (stage durations, node states, inputs), bounds, path, final and
duration-sum constraints, costs, the initial guess, the IPOPT solver (or Fatrop on a
stage-wise reordering, :mod:`crane_ocp.transcription.fatrop`, with IPOPT as its fallback), and
reading a :class:`~crane_ocp.solution.Solution` back by name (never by offset).

The NLP is built in MX from one interval function per stage mapped across the stage's
intervals (``casadi.Function.map``), so building it costs about the same at N = 50 and at
N = 400, and the derivatives IPOPT needs are themselves mapped SX functions. Model parameters
are NLP parameters and every bound is a solver argument: one built problem is solved many
times with new parameters, bounds and warm starts without rebuilding.

Writing a new method is one new module: subclass :class:`Method` and implement
:meth:`Method.interval` (and, for methods with variables of their own,
:meth:`Method.extra_size`, :meth:`Method.extra_guess` and :meth:`Method.extra_bounds`).
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError
from crane_ocp.problem import FreeTime, Lagrange, Mayer, MinimumTime, Problem
from crane_ocp.solution import Solution, SolverStatus
from crane_ocp.transcription.fatrop import ACCEPTED_VIOLATION, FatropNLP
from crane_ocp.transcription.options import Guess, SolverOptions

__all__ = ["Method", "Layout", "IntervalModel", "TranscribedProblem"]


@dataclass(frozen=True, eq=False)
class Layout:
    """Where each stage's nodes and intervals sit on the time grid.

    Attributes
    ----------
    n_stages : int
    interval_stage : numpy.ndarray, shape (K,)
        Stage index of every interval.
    stage_first_interval : numpy.ndarray, shape (S + 1,)
        First interval of every stage, and K.
    n_intervals, n_nodes : int
        K and K + 1.
    """

    n_stages: int
    interval_stage: np.ndarray
    stage_first_interval: np.ndarray
    n_intervals: int
    n_nodes: int

    @classmethod
    def of(cls, problem: Problem) -> Layout:
        """The layout of ``problem``'s stages and intervals.

        Parameters
        ----------
        problem : Problem
            The problem to lay out.

        Returns
        -------
        Layout
        """
        intervals = np.array([s.intervals for s in problem.stages])
        first = np.concatenate([[0], np.cumsum(intervals)]).astype(int)
        return cls(len(problem.stages), np.repeat(np.arange(len(problem.stages)), intervals),
                   first, int(first[-1]), int(first[-1]) + 1)

    def span(self, stage: int) -> tuple[int, int]:
        """``(first interval, one past the last interval)`` of ``stage``.

        Parameters
        ----------
        stage : int
            Index of the stage.
        """
        return int(self.stage_first_interval[stage]), int(self.stage_first_interval[stage + 1])


@dataclass(eq=False)
class IntervalModel:
    """One interval of a stage in local symbols (all SX, or all MX for black-box
    integrators), as a method sees it.

    Attributes
    ----------
    x0, x1 : casadi.SX or casadi.MX, shape (nx, 1)
        States at the interval's start and end node.
    u : shape (nu * input_columns, 1)
        The interval's input variables (``input_columns`` columns of ``nu`` stacked).
    e : shape (n_extra, 1)
        The method's own variables of the interval (collocation states); may be empty.
    t0, h : scalar
        Start time and length of the interval (s).
    p : shape (np, 1)
        Model parameters.
    data : shape (n_data, 1)
        Per-stage data the method computes once per stage (:meth:`Method.stage_data`, e.g.
        transition matrices); the NLP treats it as given when it forms second derivatives.
    end_state : shape (nx, 1)
        Where the interval ends according to the method (the NLP imposes ``end_state = x1``).
    equalities : shape (n_eq, 1)
        The method's own equalities ``= 0`` (collocation equations); may be empty.
    running_cost : scalar
        Integral of the running cost over the interval.
    samples : dict of str to list of (x, u, t, bool)
        For each ``enforce`` mode of :class:`~crane_ocp.problem.PathConstraint`, the points
        at which a path constraint is imposed: state (nx, 1), input (nu, 1), time, and whether
        the point counts on the stage's last interval only (the stage's end node).
    """

    x0: Any
    x1: Any
    u: Any
    e: Any
    t0: Any
    h: Any
    p: Any
    data: Any
    end_state: Any
    equalities: Any
    running_cost: Any
    samples: dict[str, list[tuple[Any, Any, Any, bool]]]

    def inputs(self) -> list[Any]:
        """The local symbols in the order of the interval function's inputs."""
        return [self.x0, self.x1, self.u, self.e, self.t0, self.h, self.p, self.data]


class Method(abc.ABC):
    """A transcription method (rockit's ``MultipleShooting``/``DirectCollocation`` model).

    Subclasses are frozen dataclasses of their options. A method describes one interval of a
    stage (:meth:`interval`); :class:`TranscribedProblem` maps that description across the
    stage's intervals, adds everything else, and assembles exact second derivatives interval
    by interval.
    """

    #: Short name for reports and JSON.
    name: str = "method"
    #: Name of the method's own variable block (:meth:`TranscribedProblem.variables`).
    extra_name: str = "extra"

    def input_columns(self) -> int:
        """Input variables per interval and input: 1 for piecewise-constant inputs, the number
        of interpolation points for piecewise-polynomial ones."""
        return 1

    def extra_size(self, problem: Problem) -> int:
        """Number of the method's own variables per interval (0 for multiple shooting).

        Parameters
        ----------
        problem : Problem
            The problem to transcribe.
        """
        return 0

    @abc.abstractmethod
    def interval(self, problem: Problem, stage: int, lagrange: ca.SX | None) -> IntervalModel:
        """One interval of ``stage`` in local symbols.

        Parameters
        ----------
        problem : Problem
        stage : int
        lagrange : casadi.SX or None
            The stage's running cost ``L(t, x, u, p)`` (inputs that follow a law already
            substituted), or None.

        Returns
        -------
        IntervalModel
        """

    def stage_data(self, problem: Problem, stage: int, h: ca.MX, p: ca.MX) -> ca.MX:
        """Data the interval needs, computed once per stage from the interval length ``h``
        (s) and the parameters (an MX column, empty by default).

        Parameters
        ----------
        problem : Problem
        stage : int
        h : casadi.MX
        p : casadi.MX

        Returns
        -------
        casadi.MX
        """
        return ca.MX(0, 1)

    def build_choices(self, problem: Problem) -> tuple[Any, ...]:
        """What a build of ``problem`` chooses from its *values* rather than its structure
        (e.g. the squarings of exact propagation, chosen from the parameters and the expected
        interval length); ``()`` by default.

        Two problems of one :func:`structure_key` with equal build choices build the same NLP,
        so a built problem is reused for another one only when these agree
        (:meth:`TranscribedProblem.reusable_for`): no answer then depends on which problem
        happened to be built first.

        Parameters
        ----------
        problem : Problem

        Returns
        -------
        tuple
            Hashable values.
        """
        return ()

    def extra_guess(self, problem: Problem, layout: Layout, durations: np.ndarray,
                    states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Initial values of the method's own variables, shape ``(n_extra, K)``.

        Parameters
        ----------
        problem : Problem
        layout : Layout
        durations : numpy.ndarray, shape (S,)
        states : numpy.ndarray, shape (nx, K + 1)
        inputs : numpy.ndarray, shape (nu, K)

        Returns
        -------
        numpy.ndarray
        """
        return np.zeros((self.extra_size(problem), layout.n_intervals))

    def extra_bounds(self, problem: Problem,
                     layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the method's own variables, each of shape ``(n_extra, K)``.

        Parameters
        ----------
        problem : Problem
        layout : Layout

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
        """
        shape = (self.extra_size(problem), layout.n_intervals)
        return np.full(shape, -np.inf), np.full(shape, np.inf)

    def extra_scales(self, problem: Problem, state_scales: np.ndarray) -> np.ndarray:
        """Nominal magnitudes of the method's own variables of one interval, shape
        ``(n_extra,)`` (:attr:`SolverOptions.scaling`); ones by default.

        Parameters
        ----------
        problem : Problem
        state_scales : numpy.ndarray, shape (nx,)
            The states' nominal magnitudes.

        Returns
        -------
        numpy.ndarray
        """
        return np.ones(self.extra_size(problem))

    def input_points(self) -> tuple[float, ...] | None:
        """Interpolation points (normalised time) of piecewise-polynomial inputs, or None
        for piecewise-constant inputs."""
        return None

    def input_average_weights(self) -> np.ndarray:
        """Weights giving an interval's mean input from its input columns."""
        return np.ones(1)


def _running_cost(problem: Problem) -> ca.SX | None:
    terms = [w * ca.SX(c.expression) for w, c in problem.cost.terms() if isinstance(c, Lagrange)]
    return sum(terms[1:], terms[0]) if terms else None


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


def _structure_key(problem: Problem, method: Method) -> tuple[Any, ...]:
    return (
        id(problem.model),
        method,
        tuple(s.intervals for s in problem.stages),
        tuple(tuple(id(pc.expression) for pc in s.path_constraints) for s in problem.stages),
        tuple(tuple(pc.enforce for pc in s.path_constraints) for s in problem.stages),
        tuple(tuple(sorted((k, id(v)) for k, v in s.input_laws.items())) for s in problem.stages),
        tuple(id(c) for c in problem.final_constraints),
        tuple((w, type(c), id(getattr(c, "expression", None))) for w, c in problem.cost.terms()),
        tuple(d.stages for d in problem.duration_sums),
    )


@dataclass(eq=False)
class _StageBlock:
    """The mapped interval function of one stage and where its rows and variables sit."""

    function: ca.Function  # (T, x0, x1, u, e, k, p, data) -> (r, q)
    hessian: ca.Function  # (T, x0, x1, u, e, k, p, data, lam, lam_f) -> triu nonzeros
    hessian_pattern: tuple[np.ndarray, np.ndarray]  # local (row, col) of those nonzeros
    jacobian: ca.Function  # (T, x0, x1, u, e, k, p, data) -> nonzeros of dr/dz
    jacobian_pattern: tuple[np.ndarray, np.ndarray]  # local (row, column of z)
    rows: int  # constraint rows per interval
    row_kinds: list[tuple[str, int, int | None, bool]]  # (block name, size, constraint, last)
    g_start: int = 0


class TranscribedProblem:
    """A problem transcribed by a method into a built IPOPT (or Fatrop) solver.

    Do not build one directly; use :func:`~crane_ocp.transcription.build`. Reuse it:
    :meth:`solve` takes new parameters, a warm start, and optionally a problem of the same
    structure with other bounds or boundary values.

    The constraints are ordered interval by interval (continuity, the method's equalities,
    the path constraints of each interval together), then the final constraints and the
    duration sums. The Hessian of the Lagrangian is assembled from the exact Hessian of every
    interval's own Lagrangian (mapped), so building needs no sparsity detection over the whole
    NLP.

    Parameters
    ----------
    problem : Problem
        The problem to transcribe.
    method : Method
        The transcription (multiple shooting or collocation).
    options : SolverOptions
        Solver options; ``solver="fatrop"`` builds Fatrop on the stage-wise NLP and IPOPT
        only when Fatrop first fails (then it solves again, and the status says so).

    Attributes
    ----------
    problem : Problem
    method : Method
    options : SolverOptions
    layout : Layout
    build_time : float
        Wall time spent building the NLP and the solver (s).
    """

    def __init__(self, problem: Problem, method: Method, options: SolverOptions) -> None:
        start = time.perf_counter()
        self.problem, self.method, self.options = problem, method, options
        #: :meth:`Method.build_choices` of the problem this was built for.
        self.build_choices = method.build_choices(problem)
        model = problem.model
        self.model = model
        lay = Layout.of(problem)
        self.layout = lay
        K, S, nx, nu = lay.n_intervals, lay.n_stages, model.nx, model.nu
        m, ne = method.input_columns(), method.extra_size(problem)
        self._m = m
        sizes = [("durations", (S, 1)), ("states", (nx, K + 1)), ("inputs", (nu, K * m)),
                 ("extra", (ne, K))]
        self._variables: dict[str, tuple[int, int, tuple[int, int]]] = {}
        offset = 0
        for name, shape in sizes:
            self._variables[name] = (offset, offset + shape[0] * shape[1], shape)
            offset += shape[0] * shape[1]
        self._n_w = offset
        w = ca.MX.sym("w", offset)
        P = ca.MX.sym("P", model.np)
        T, X = self._symbolic("durations", w), self._symbolic("states", w)
        U, E = self._symbolic("inputs", w), self._symbolic("extra", w)
        lagrange = _running_cost(problem)

        g_parts: list[ca.MX] = []
        q_parts: list[ca.MX] = []
        self._stages: list[_StageBlock] = []
        lam_f = ca.MX.sym("lam_f")
        g_count = 0
        stage_calls = []
        for s in range(S):
            k0, k1 = lay.span(s)
            n = k1 - k0
            stage_lagrange = None if lagrange is None else ca.substitute(
                ca.SX(lagrange), model.u, problem.applied_inputs(s))
            block = self._stage_block(problem, s, method.interval(problem, s, stage_lagrange))
            block.g_start = g_count
            self._stages.append(block)
            h = T[s] / problem.stages[s].intervals
            data = method.stage_data(problem, s, h, P)
            # T, p and the stage data are the same for every interval: passed once.
            args = [T, X[:, k0:k1], X[:, k0 + 1:k1 + 1],
                    ca.reshape(U[:, k0 * m:k1 * m], nu * m, n), E[:, k0:k1],
                    ca.DM(np.arange(n)).T, P, data]
            r, q = _mapped(block.function, n, (0, 6, 7))(*args)
            g_parts.append(ca.vec(r))
            q_parts.append(q)
            stage_calls.append((block, args, n, k0))
            g_count += block.rows * n
        self._constraints: dict[str, tuple[int, int]] = {}
        final = [ca.SX(c) for c in problem.final_constraints]
        self._final_start = g_count
        if final:
            cfun = ca.Function("c", [model.x, model.p], [ca.vertcat(*final)])
            g_parts.append(cfun(X[:, K], P))
            self._constraints["final"] = (g_count, g_count + cfun.numel_out(0))
            g_count += cfun.numel_out(0)
        self._sum_start = g_count
        for total in problem.duration_sums:
            members = list(total.stages) if total.stages is not None else list(range(S))
            g_parts.append(ca.sum1(ca.vertcat(*[T[i] for i in members])))
            g_count += 1
        self._n_g = g_count

        J: Any = ca.MX(0)
        mayer_terms = []
        for weight, term in problem.cost.terms():
            if isinstance(term, MinimumTime):
                J = J + weight * ca.sum1(T)
            elif isinstance(term, Mayer):
                mayer_terms.append(weight * ca.SX(term.expression))
        mayer = sum(mayer_terms[1:], mayer_terms[0]) if mayer_terms else None
        if mayer is not None:
            J = J + ca.Function("m", [model.x, model.p], [mayer])(X[:, K], P)
        if lagrange is not None:
            J = J + ca.sum2(ca.horzcat(*q_parts))
        g = ca.vertcat(*g_parts) if g_parts else ca.MX(0, 1)
        nlp = {"x": w, "p": P, "f": J, "g": g}
        self._nlp = nlp
        self._ipopt_parts = (stage_calls, final, mayer, lam_f)
        self._solver = None
        self._fatrop = None
        self._structure = _structure_key(problem, method)
        self._fatrop_error = None
        if options.solver == "fatrop":
            try:
                self._fatrop = FatropNLP(self)  # IPOPT (the fallback) is built on first use
            except RuntimeError as error:  # Fatrop's structure detection refused the NLP
                self._fatrop_error = str(error).strip().splitlines()[-1]
        if self._fatrop is None:
            self._solver = self._build_ipopt()
        self.build_time = time.perf_counter() - start

    # Defaults for instances made without __init__ (a solver loaded from a cache).
    _solver: ca.Function | None = None
    _close_solver: ca.Function | None = None
    _derivatives: dict[str, ca.Function] | None = None
    _scaled_nlp: dict[str, ca.MX] | None = None
    _fatrop: FatropNLP | None = None
    _fatrop_error: str | None = None

    @property
    def solver(self) -> ca.Function:
        """The IPOPT ``nlpsol`` of the block-major NLP (built on first use when the options
        select Fatrop, for which it is the fallback)."""
        if self._solver is None:
            self._solver = self._build_ipopt()
        return self._solver

    @solver.setter
    def solver(self, solver: ca.Function) -> None:
        self._solver = solver

    def _close_start_solver(self) -> ca.Function:
        """IPOPT with :attr:`SolverOptions.close_start` (built on first use, sharing the
        assembled derivatives); a problem loaded from the solver cache has no symbolic NLP
        to build it from and uses its own solver."""
        if self._close_solver is None:
            if getattr(self, "_nlp", None) is None:
                return self.solver
            self._close_solver = self._build_ipopt(close_start=True)
        return self._close_solver

    def _build_ipopt(self, close_start: bool = False) -> ca.Function:
        """IPOPT on the scaled NLP (:meth:`_scaled`), with the Jacobian and Hessian
        assembled from the interval blocks."""
        options = self.options
        if self._derivatives is None:
            stage_calls, final, mayer, lam_f = self._ipopt_parts
            w, P, g = self._nlp["x"], self._nlp["p"], self._nlp["g"]
            X = self._symbolic("states", w)
            K, g_count = self.layout.n_intervals, self._n_g
            hess_parts: list[ca.MX] = []
            hess_rows: list[np.ndarray] = []
            hess_cols: list[np.ndarray] = []
            jac_g = self._assemble_jacobian(w, P, g, stage_calls, final, X[:, K])
            hess_lag = None
            if options.hessian == "exact":
                lam_g = ca.MX.sym("lam_g", g_count)
                for block, args, n, _ in stage_calls:
                    lam = ca.reshape(lam_g[block.g_start:block.g_start + block.rows * n],
                                     block.rows, n)
                    values = _mapped(block.hessian, n, (0, 6, 7, 9))(*args, lam, lam_f)
                    hess_parts.append(ca.vec(values))
                for block, _, n, k0 in stage_calls:
                    index = self._interval_indices(k0, n)
                    rows_l, cols_l = block.hessian_pattern
                    hess_rows.append(index[rows_l, :].ravel(order="F"))
                    hess_cols.append(index[cols_l, :].ravel(order="F"))
                terminal = self._terminal_hessian(final, mayer, X[:, K], P, lam_f, lam_g)
                if terminal is not None:
                    values, rows_t, cols_t = terminal
                    hess_parts.append(values)
                    hess_rows.append(rows_t)
                    hess_cols.append(cols_t)
                hess_lag = self._assemble_hessian(w, P, lam_f, lam_g, hess_parts, hess_rows,
                                                  hess_cols)
            self._scaled_nlp, self._derivatives = self._scaled(jac_g, hess_lag)
        return ca.nlpsol("crane_ocp", "ipopt", self._scaled_nlp,
                         {**options.ipopt(close_start), **self._derivatives})

    def _scaled(self, jac_g: ca.Function, hess_lag: ca.Function | None
                ) -> tuple[dict[str, ca.MX], dict[str, ca.Function]]:
        """The NLP in scaled variables ``w = d * v`` with rows ``r * g`` and objective
        ``s * f``, and its assembled derivatives; ``d``, ``r`` and ``s`` follow the model
        parameters in the NLP's parameter vector (:meth:`_scaling` gives them per solve)."""
        n_w, n_g, n_p = self._n_w, self._n_g, self.model.np
        v = ca.MX.sym("v", n_w)
        Q = ca.MX.sym("Q", n_p + n_w + n_g + 1)
        P, d = Q[:n_p], Q[n_p:n_p + n_w]
        r, sf = Q[n_p + n_w:n_p + n_w + n_g], Q[n_p + n_w + n_g]
        w = d * v
        nlp = self._nlp
        # f and g as separate calls: IPOPT's f and grad_f would otherwise evaluate every
        # interval's integration along with the objective
        f = ca.Function("nlp_f_w", [nlp["x"], nlp["p"]], [nlp["f"]])(w, P)
        g = ca.Function("nlp_g_w", [nlp["x"], nlp["p"]], [nlp["g"]])(w, P)
        scaled = {"x": v, "p": Q, "f": sf * f, "g": r * g}
        g_w, jac = jac_g(w, P)
        derivatives = {"jac_g": ca.Function(
            "nlp_jac_g", [v, Q], [r * g_w, _scaled_nonzeros(jac, r, d)], ["x", "p"],
            ["g", "jac_g_x"])}
        if hess_lag is not None:
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
            hess = hess_lag(w, P, sf * lam_f, r * lam_g)
            derivatives["hess_lag"] = ca.Function(
                "nlp_hess_l", [v, Q, lam_f, lam_g], [_scaled_nonzeros(hess, d, d)],
                ["x", "p", "lam_f", "lam_g"], ["hess"])
        return scaled, derivatives

    def solver_parameters(self, parameters: np.ndarray, scaling: Any = None) -> np.ndarray:
        """The parameter vector of :attr:`solver`'s NLP: the model parameters, then the
        variable, row and objective scales (:meth:`_scaling`); unit scales by default, at
        which the solver's functions evaluate the unscaled NLP.

        Parameters
        ----------
        parameters : numpy.ndarray, shape (np,)
        scaling : (d, r, s), optional
            Variable scales (n_w,), row scales (n_g,) and the objective scale.
        """
        d, r, sf = scaling if scaling is not None else (np.ones(self._n_w),
                                                        np.ones(self._n_g), 1.0)
        return np.concatenate([np.asarray(parameters, dtype=float).ravel(), d, r, [sf]])

    def _nominal(self, problem: Problem) -> np.ndarray:
        """Variable scales ``d`` (shape (n_w,)): stage durations by their
        :attr:`FreeTime.scale`, else the total of the duration guesses (s), states
        and inputs by their nominal magnitudes, the method's variables by
        :meth:`Method.extra_scales`."""
        model = self.model
        guesses = np.array([s.duration_guess for s in problem.stages], dtype=float)
        total = float(np.sum(guesses[np.isfinite(guesses)])) or 1.0
        durations = np.array([s.duration.scale if isinstance(s.duration, FreeTime)
                              and s.duration.scale is not None else total
                              for s in problem.stages], dtype=float)
        states = np.array([problem.nominal(name) for name in model.state_names])
        inputs = np.array([problem.nominal(name) for name in model.input_names])
        extra = np.asarray(self.method.extra_scales(problem, states), dtype=float)
        return self._pack({"durations": durations, "states": states[:, None],
                           "inputs": inputs[:, None], "extra": extra[:, None]})

    def _scaling(self, problem: Problem, p: np.ndarray, x0: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, float]:
        """``(d, r, s)`` of a solve: variable scales (:meth:`_nominal`), row scales that
        make the largest gradient of every constraint row 1 at the start ``x0`` (in the
        scaled variables, by a factor within ``[1 / SCALE_LIMIT, SCALE_LIMIT]``) and an
        objective scale that brings its largest gradient up to 1 where it is smaller. Unit
        scales without :attr:`SolverOptions.scaling` or for a problem that declares no
        nominal magnitudes (no :attr:`Problem.scales`, no :attr:`FreeTime.scale`)."""
        if not self.options.scaling or not (problem.scales or any(
                isinstance(s.duration, FreeTime) and s.duration.scale is not None
                for s in problem.stages)):
            return np.ones(self._n_w), np.ones(self._n_g), 1.0
        d = self._nominal(problem)
        v0 = x0 / d
        unit = self.solver_parameters(p, (d, np.ones(self._n_g), 1.0))
        jac = self.solver.get_function("nlp_jac_g")(v0, unit)[1]
        largest = np.zeros(self._n_g)
        if jac.nnz():
            rows, _ = jac.sparsity().get_triplet()
            np.maximum.at(largest, np.asarray(rows, int),
                          np.abs(np.asarray(jac.nonzeros(), dtype=float)))
        r = np.where(largest > 0, 1.0 / np.where(largest > 0, largest, 1.0), 1.0)
        grad = np.abs(np.asarray(self.solver.get_function("nlp_grad_f")(v0, unit)[1],
                                 dtype=float))
        top = float(np.max(grad, initial=0.0))
        # The objective only up: down, IPOPT's tolerances would loosen with it (by the move
        # time for a minimum-time cost), and IPOPT takes gradients above 100 down itself.
        sf = 1.0 / top if 0 < top < 1 else 1.0
        return d, np.clip(r, 1.0 / SCALE_LIMIT, SCALE_LIMIT), float(
            np.clip(sf, 1.0 / SCALE_LIMIT, SCALE_LIMIT))

    # ------------------------------------------------------------------ construction
    def _symbolic(self, name: str, w: ca.MX) -> ca.MX:
        a, b, shape = self._variables[name]
        return ca.reshape(w[a:b], shape[0], shape[1])

    def _interval_indices(self, k0: int, n: int) -> np.ndarray:
        """Indices into the decision vector of ``(T, x0, x1, u, e)`` for intervals
        ``k0 .. k0 + n - 1``, shape ``(n_local, n)``."""
        nx, nu = self.model.nx, self.model.nu
        m = self._m
        ks = np.arange(k0, k0 + n)
        t0 = self._variables["durations"][0]
        x0, u0, e0 = (self._variables[k][0] for k in ("states", "inputs", "extra"))
        ne = self._variables["extra"][2][0]
        parts = [np.repeat(np.arange(t0, t0 + self.layout.n_stages)[:, None], n, axis=1),
                 x0 + ks[None, :] * nx + np.arange(nx)[:, None],
                 x0 + (ks[None, :] + 1) * nx + np.arange(nx)[:, None],
                 u0 + ks[None, :] * nu * m + np.arange(nu * m)[:, None],
                 e0 + ks[None, :] * ne + np.arange(ne)[:, None]]
        return np.vstack(parts).astype(int)

    def _stage_block(self, problem: Problem, stage: int, im: IntervalModel) -> _StageBlock:
        """Compose the interval function of ``stage``: continuity, the method's equalities
        and the stage's path constraints at the method's sample points, as a function of the
        stage durations (so that ``t0`` and ``h`` follow from them), and its exact Hessian."""
        model = problem.model
        sym = ca.MX if isinstance(im.x0, ca.MX) else ca.SX
        S = self.layout.n_stages
        parts = [im.end_state - im.x1]
        kinds: list[tuple[str, int, int | None, bool]] = [("continuity", model.nx, None, False)]
        if im.equalities.numel():
            parts.append(im.equalities)
            kinds.append(("equalities", int(im.equalities.numel()), None, False))
        for j, (expression, _, _, enforce) in enumerate(_stage_constraints(problem, stage)):
            gfun = model.time_function(expression, "g")
            for xs, us, ts, last in im.samples[enforce]:
                parts.append(gfun(ts, xs, us, im.p))
                kinds.append((f"path[{stage}][{j}]", 1, j, last))
        r_local = ca.vertcat(*parts)
        local = ca.Function("interval", im.inputs(), [r_local, im.running_cost])
        # Derivatives in the interval's own inputs v = (x0, x1, u, e, t0, h), then the chain
        # rule through the linear map z = (T, x0, x1, u, e) -> v: h = T_s / n and
        # t0 = sum(T_<s) + k h. (Differentiating through that map inside an integrator call
        # is avoided on purpose: the linear map is exact and cheap.)
        v = ca.vertcat(im.x0, im.x1, im.u, im.e, im.t0, im.h)
        lam_l, lf_l = sym.sym("lam", r_local.numel()), sym.sym("lam_f")
        jac_v = ca.jacobian(r_local, v)
        hess_v, _ = ca.hessian(ca.dot(lam_l, r_local) + lf_l * im.running_cost, v)
        local_jacobian = ca.Function("interval_jacobian", im.inputs(), [jac_v])
        local_hessian = ca.Function("interval_hessian", [*im.inputs(), lam_l, lf_l], [hess_v])
        T, k = sym.sym("T", S), sym.sym("k")
        x0, x1 = sym.sym("x0", model.nx), sym.sym("x1", model.nx)
        u, e = sym.sym("u", im.u.numel()), sym.sym("e", im.e.numel())
        p, data = sym.sym("p", model.np), sym.sym("data", im.data.numel())
        n = problem.stages[stage].intervals
        h = T[stage] / n
        t0 = (ca.sum1(T[:stage]) if stage else 0) + k * h
        r, q = local(x0, x1, u, e, t0, h, p, data)
        function = ca.Function(f"stage{stage}", [T, x0, x1, u, e, k, p, data], [r, q])
        # d v / d z: identity for the variables, the time rows from the stage durations.
        n_var = 2 * model.nx + int(im.u.numel()) + int(im.e.numel())
        D = sym.zeros(n_var + 2, S + n_var)
        D[:n_var, S:] = sym.eye(n_var)
        for j in range(stage):
            D[n_var, j] = 1
        D[n_var, stage] = k / n
        D[n_var + 1, stage] = 1.0 / n
        lam, lam_f = sym.sym("lam", r.numel()), sym.sym("lam_f")
        jac = ca.mtimes(local_jacobian(x0, x1, u, e, t0, h, p, data), D)
        hess_local = local_hessian(x0, x1, u, e, t0, h, p, data, lam, lam_f)
        upper = ca.triu(ca.mtimes(ca.mtimes(D.T, hess_local), D))
        rows, cols = upper.sparsity().get_triplet()
        hessian = ca.Function(f"stage{stage}_hess", [T, x0, x1, u, e, k, p, data, lam, lam_f],
                              [ca.vec(upper.nz[:]) if upper.nnz() else sym(0, 1)])
        j_rows, j_cols = jac.sparsity().get_triplet()
        jacobian = ca.Function(f"stage{stage}_jac", [T, x0, x1, u, e, k, p, data],
                               [ca.vec(jac.nz[:]) if jac.nnz() else sym(0, 1)])
        return _StageBlock(function, hessian, (np.asarray(rows, int), np.asarray(cols, int)),
                           jacobian, (np.asarray(j_rows, int), np.asarray(j_cols, int)),
                           int(r.numel()), kinds)

    def _terminal_hessian(self, final: list[ca.SX], mayer: ca.SX | None, xk: ca.MX,
                          P: ca.MX, lam_f: ca.MX,
                          lam_g: ca.MX) -> tuple[ca.MX, np.ndarray, np.ndarray] | None:
        if not final and mayer is None:
            return None
        model = self.model
        n_final = int(sum(c.numel() for c in final))
        lam = ca.SX.sym("lam", n_final)
        lf = ca.SX.sym("lf")
        lagrangian = lf * (mayer if mayer is not None else 0)
        if final:
            lagrangian = lagrangian + ca.dot(lam, ca.vertcat(*final))
        hess, _ = ca.hessian(lagrangian, model.x)
        upper = ca.triu(hess)
        if not upper.nnz():
            return None
        rows, cols = upper.sparsity().get_triplet()
        f = ca.Function("terminal_hess", [model.x, model.p, lam, lf], [ca.vec(upper.nz[:])])
        values = f(xk, P, lam_g[self._final_start:self._final_start + n_final], lam_f)
        x0 = self._variables["states"][0] + self.layout.n_intervals * model.nx
        return values, x0 + np.asarray(rows, int), x0 + np.asarray(cols, int)

    def _assemble_jacobian(self, w: ca.MX, P: ca.MX, g: ca.MX, stage_calls: list[Any],
                           final: list[ca.SX], xk: ca.MX) -> ca.Function:
        """The constraint Jacobian from the interval blocks (rows of interval k are its own),
        the final constraints and the (constant) duration sums."""
        values, rows, cols = [], [], []
        for block, args, n, k0 in stage_calls:
            index = self._interval_indices(k0, n)
            r_l, c_l = block.jacobian_pattern
            values.append(ca.vec(_mapped(block.jacobian, n, (0, 6, 7))(*args)))
            row_of = block.g_start + np.arange(n)[None, :] * block.rows + r_l[:, None]
            rows.append(row_of.ravel(order="F"))
            cols.append(index[c_l, :].ravel(order="F"))
        model = self.model
        if final:
            jac = ca.jacobian(ca.vertcat(*final), model.x)
            r_f, c_f = jac.sparsity().get_triplet()
            if jac.nnz():
                final_jac = ca.Function("final_jac", [model.x, model.p], [ca.vec(jac.nz[:])])
                values.append(final_jac(xk, P))
                rows.append(self._final_start + np.asarray(r_f, int))
                x_end = self._variables["states"][0] + self.layout.n_intervals * model.nx
                cols.append(x_end + np.asarray(c_f, int))
        t0 = self._variables["durations"][0]
        for i, total in enumerate(self.problem.duration_sums):
            members = (list(total.stages) if total.stages is not None
                       else list(range(self.layout.n_stages)))
            values.append(ca.MX(ca.DM.ones(len(members))))
            rows.append(np.full(len(members), self._sum_start + i))
            cols.append(t0 + np.asarray(members, int))
        jac_g = _sparse(self._n_g, self._n_w, rows, cols, values, summed=False)
        return ca.Function("nlp_jac_g", [w, P], [g, jac_g], ["x", "p"], ["g", "jac_g_x"])

    def _assemble_hessian(self, w: ca.MX, P: ca.MX, lam_f: ca.MX, lam_g: ca.MX,
                          parts: list[ca.MX], rows: list[np.ndarray],
                          cols: list[np.ndarray]) -> ca.Function:
        """The upper triangle of the Hessian of the Lagrangian from interval blocks: every
        block nonzero is added into its place (an assembly matrix), as in finite elements."""
        upper_rows = [np.minimum(r, c) for r, c in zip(rows, cols, strict=True)]
        upper_cols = [np.maximum(r, c) for r, c in zip(rows, cols, strict=True)]
        hess = _sparse(self._n_w, self._n_w, upper_rows, upper_cols, parts, summed=True)
        return ca.Function("nlp_hess_l", [w, P, lam_f, lam_g], [hess],
                           ["x", "p", "lam_f", "lam_g"], ["hess"])

    # ------------------------------------------------------------------ numeric data
    def _block(self, name: str, vector: np.ndarray) -> np.ndarray:
        a, b, shape = self._variables[name]
        return vector[a:b].reshape(shape, order="F")

    def _pack(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        out = np.empty(self._n_w)
        for name, (a, b, shape) in self._variables.items():
            value = np.asarray(values[name], dtype=float)
            if value.size == b - a:
                value = value.reshape(shape, order="F")
            out[a:b] = np.broadcast_to(value, shape).ravel(order="F")
        return out

    def _bounds(self, problem: Problem) -> dict[str, np.ndarray]:
        model, lay = self.model, self.layout
        K, S, nx, nu = lay.n_intervals, lay.n_stages, model.nx, model.nu
        m = self._m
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
            k0, k1 = lay.span(s)
            nodes = slice(k0, k1 + 1)
            for name, (lo, hi) in stage.state_bounds.items():
                i = model.state_index(name)
                x_lo[i, nodes] = np.maximum(x_lo[i, nodes], lo)
                x_hi[i, nodes] = np.minimum(x_hi[i, nodes], hi)
            ints = slice(k0, k1)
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
        for name, (lo, hi) in problem.final_bounds().items():
            i = model.state_index(name)
            x_lo[i, K] = max(x_lo[i, K], lo)
            x_hi[i, K] = min(x_hi[i, K], hi)
        e_lo, e_hi = self.method.extra_bounds(problem, lay)
        lower = {"durations": t_lo, "states": x_lo, "inputs": np.repeat(u_lo, m, axis=1),
                 "extra": e_lo}
        upper = {"durations": t_hi, "states": x_hi, "inputs": np.repeat(u_hi, m, axis=1),
                 "extra": e_hi}
        lbg = np.zeros(self._n_g)
        ubg = np.zeros(self._n_g)
        for s, block in enumerate(self._stages):
            constraints = _stage_constraints(problem, s)
            k0, k1 = lay.span(s)
            n = k1 - k0
            lo_rows = np.zeros((block.rows, n))
            hi_rows = np.zeros((block.rows, n))
            row = 0
            for _, size, j, last in block.row_kinds:
                if j is not None:
                    _, lo_g, hi_g, _ = constraints[j]
                    lo_rows[row:row + size] = lo_g
                    hi_rows[row:row + size] = hi_g
                    if last:  # the stage's end node only
                        lo_rows[row:row + size, :-1] = -np.inf
                        hi_rows[row:row + size, :-1] = np.inf
                row += size
            a = block.g_start
            lbg[a:a + block.rows * n] = lo_rows.ravel(order="F")
            ubg[a:a + block.rows * n] = hi_rows.ravel(order="F")
        for i, total in enumerate(problem.duration_sums):
            lbg[self._sum_start + i], ubg[self._sum_start + i] = total.lower, total.upper
        return {"lbx": self._pack(lower), "ubx": self._pack(upper), "lbg": lbg, "ubg": ubg}

    def default_guess(self, problem: Problem | None = None) -> Guess:
        """The default initial guess: straight lines between the given boundary values.

        Parameters
        ----------
        problem : Problem, optional
            Default: the built problem.

        Returns
        -------
        Guess
        """
        problem = problem or self.problem
        model, lay = self.model, self.layout
        K = lay.n_intervals
        durations = np.array([s.duration_guess for s in problem.stages])
        counts = [s.intervals for s in problem.stages]
        s_nodes = np.concatenate([[0.0], np.cumsum(np.repeat(np.asarray(durations) / counts,
                                                             counts))])
        frac = s_nodes / s_nodes[-1]
        states = np.zeros((model.nx, K + 1))
        finals = problem.final_bounds()
        for i, name in enumerate(model.state_names):
            a = problem.initial_state.get(name)
            bounds = finals.get(name)
            b = None
            if bounds is not None:
                lo, hi = bounds
                b = lo if lo == hi else (0.5 * (lo + hi) if math.isfinite(lo + hi) else
                                         (lo if math.isfinite(lo) else hi))
                b = b if b is not None and math.isfinite(b) else None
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
            raw = guess._raw
            if raw is not None and raw.get("structure") == self._structure:
                x0 = np.array(raw["x"], dtype=float)
                if self.options.warm_start_multipliers:
                    warm = {"lam_x0": raw["lam_x"], "lam_g0": raw["lam_g"]}
                return np.clip(x0, bounds["lbx"], bounds["ubx"]), warm
            guess = Guess(durations=guess.stage_durations, states=guess.states,
                          inputs=guess.inputs)
        default = self.default_guess(problem)
        guess = guess or default
        lay, model = self.layout, self.model
        durations = _fill(guess.durations, default.durations, (lay.n_stages,), "durations")
        states = _fill(guess.states, default.states, (model.nx, lay.n_nodes), "states")
        inputs = _fill(guess.inputs, default.inputs, (model.nu, lay.n_intervals), "inputs")
        values = {"durations": durations, "states": states,
                  "inputs": np.repeat(inputs, self._m, axis=1),
                  "extra": self.method.extra_guess(problem, lay, durations, states, inputs)}
        x0 = self._pack(values)
        lo, hi = bounds["lbx"], bounds["ubx"]
        # Inside the bounds; a zero input guess outside its bounds goes to the middle.
        finite = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(finite, 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)),
                       np.clip(x0, lo, hi))
        x0 = np.where((x0 < lo) | (x0 > hi), mid, x0)
        return x0, warm

    def reusable_for(self, problem: Problem) -> bool:
        """True when building ``problem`` with this method and these options would give this
        very NLP: the same :func:`structure_key` and the same :meth:`Method.build_choices`.
        Reuse a built problem for another one only then, so that no answer depends on which
        problem was built first.

        Parameters
        ----------
        problem : Problem
            A problem to solve on this build.
        """
        return (_structure_key(problem, self.method) == self._structure
                and self.method.build_choices(problem) == self.build_choices)

    # ------------------------------------------------------------------------ solve
    def solve(
        self,
        *,
        parameters: Mapping[str, float] | None = None,
        initial_guess: Guess | Solution | None = None,
        problem: Problem | None = None,
        close_start: bool = False,
    ) -> Solution:
        """Solve the NLP.

        Parameters
        ----------
        parameters : mapping of str to float, optional
            Model parameter values by name (over the problem's defaults).
        initial_guess : Guess or Solution, optional
            A previous solution of this built problem warm-starts IPOPT (primal and
            multipliers) or Fatrop (primal only: CasADi's interface takes no multipliers);
            any other solution or a :class:`Guess` gives the starting point.
        problem : Problem, optional
            A problem of the same structure (model, stages and interval counts, constraint
            expressions, cost) with other bounds, durations or boundary values.
        close_start : bool
            The initial guess is close to the optimum (a neighbouring solution, a closed
            form): IPOPT starts with :attr:`SolverOptions.close_start` (a second IPOPT solver,
            built on first use). Ignored by Fatrop.

        Returns
        -------
        Solution
            Check ``solution.success``: a failed solve is returned with its status, never as
            optimal.
        """
        problem = problem or self.problem
        if problem is not self.problem and _structure_key(problem, self.method) != \
                self._structure:
            raise InvalidParameterError(
                "problem", "must have the structure of the built problem (rebuild instead)",
                "different structure",
            )
        p = problem.parameter_values(parameters)
        bounds = self._bounds(problem)
        x0, warm = self._initial_point(problem, initial_guess, bounds)
        args: dict[str, Any] = {"x0": x0, "p": p, **bounds, **warm}
        if self._fatrop is not None:
            return self._solve_fatrop(problem, p, args)
        solution = self._solve_ipopt(problem, p, args, close_start)
        if self._fatrop_error is None:
            return solution
        told = solution.status
        return replace(solution, status=SolverStatus(
            told.success, told.status, told.iterations,
            f"Fatrop could not be built ({self._fatrop_error}); IPOPT fallback: {told.message}"))

    def _solve_ipopt(self, problem: Problem, p: np.ndarray, args: dict[str, Any],
                     close_start: bool = False) -> Solution:
        solver = self._close_start_solver() if close_start else self.solver
        start = time.perf_counter()
        scaling = self._scaling(problem, p, args["x0"])
        unit = (np.ones(self._n_w), np.ones(self._n_g), 1.0)
        solution = self._solve_scaled(solver, problem, p, args, scaling, start)
        if solution.success or _is_unit(scaling):
            return solution
        # A scaled solve that fails is solved again unscaled from the same start (IPOPT's
        # path differs, and on a nonconvex NLP either may be the one that converges).
        again = self._solve_scaled(solver, problem, p, args, unit, start)
        told = again.status
        return replace(again, status=SolverStatus(
            told.success, told.status, solution.status.iterations + told.iterations,
            f"scaled solve failed ({solution.status.status}); unscaled: {told.message}"))

    def _solve_scaled(self, solver: ca.Function, problem: Problem, p: np.ndarray,
                      args: dict[str, Any], scaling: tuple[np.ndarray, np.ndarray, float],
                      start: float) -> Solution:
        d, r, sf = scaling
        scaled = {"x0": args["x0"] / d, "p": self.solver_parameters(p, (d, r, sf)),
                  "lbx": args["lbx"] / d, "ubx": args["ubx"] / d,
                  "lbg": args["lbg"] * r, "ubg": args["ubg"] * r}
        if "lam_x0" in args:  # physical multipliers of a previous solve, scaled
            scaled["lam_x0"] = np.asarray(args["lam_x0"], dtype=float) * sf * d
            scaled["lam_g0"] = np.asarray(args["lam_g0"], dtype=float) * sf / r
        out = solver(**scaled)
        wall = time.perf_counter() - start
        stats = solver.stats()
        w = np.asarray(out["x"], dtype=float).ravel() * d
        lam_g = np.asarray(out["lam_g"], dtype=float).ravel() * r / sf
        lam_x = np.asarray(out["lam_x"], dtype=float).ravel() / (sf * d)
        status = SolverStatus.from_ipopt(stats)
        if not np.all(np.isfinite(w)):
            status = SolverStatus(False, "Nonfinite_Result", status.iterations,
                                  "IPOPT returned NaN or inf")
        return self._solution(problem, p, w, lam_x, lam_g, float(out["f"]) / sf, status, wall)

    def _solve_fatrop(self, problem: Problem, p: np.ndarray, args: dict[str, Any]) -> Solution:
        """Fatrop on the stage-wise NLP; on a failure, IPOPT on the block-major one."""
        fatrop = self._fatrop
        if fatrop is None:  # pragma: no cover - only called with a Fatrop backend
            raise RuntimeError("internal: no Fatrop backend")
        bounds = {k: args[k] for k in ("lbx", "ubx", "lbg", "ubg")}
        fatrop.require_equality(fatrop.equality_of(bounds))
        start = time.perf_counter()
        out = fatrop.solver(**fatrop.from_block(args["x0"], bounds), p=p)
        wall = time.perf_counter() - start
        status = SolverStatus.from_fatrop(fatrop.solver.stats())
        w = np.asarray(out["x"], dtype=float).ravel()
        lam_g = np.asarray(out["lam_g"], dtype=float).ravel()
        lam_x = np.asarray(out["lam_x"], dtype=float).ravel()
        finite = all(np.all(np.isfinite(a)) for a in (w, lam_g, lam_x))
        if status.success and finite and math.isfinite(float(out["f"])):
            x, lx, lg = fatrop.to_block(w, lam_x, lam_g, p)
            # Fatrop relaxes the bounds (by ~1e-8) and cannot be told not to: project.
            x = np.clip(x, bounds["lbx"], bounds["ubx"])
            violation = fatrop.violation(x, p, bounds)
            if violation <= max(self.options.constraint_tolerance, ACCEPTED_VIOLATION):
                return self._solution(problem, p, x, lx, lg, float(out["f"]), status, wall)
            status = SolverStatus(False, "Fatrop_Infeasible_Point", status.iterations,
                                  f"Fatrop's point, projected onto the bounds, violates the "
                                  f"constraints by {violation:.2g}")
        elif not finite:
            status = SolverStatus(False, "Nonfinite_Result", status.iterations,
                                  "Fatrop returned NaN or inf")
        fallback = self._solve_ipopt(problem, p, args)
        told = fallback.status
        combined = SolverStatus(
            told.success, told.status, told.iterations,
            f"Fatrop failed ({status.status}, {status.iterations} iterations); "
            f"IPOPT fallback: {told.message}")
        return replace(fallback, status=combined, solve_time=wall + fallback.solve_time)

    def _solution(self, problem: Problem, p: np.ndarray, w: np.ndarray, lam_x: np.ndarray,
                  lam_g: np.ndarray, objective: float, status: SolverStatus,
                  wall: float) -> Solution:
        lay, model, method = self.layout, self.model, self.method
        K, nu = lay.n_intervals, model.nu
        m = self._m
        durations = self._block("durations", w).ravel()
        states = self._block("states", w)
        raw_inputs = self._block("inputs", w)
        if m > 1:
            points = raw_inputs.reshape(nu, m, K, order="F").transpose(0, 2, 1)
            inputs = points @ method.input_average_weights()
        else:
            points, inputs = None, raw_inputs.copy()
        for s_i, stage in enumerate(problem.stages):
            if stage.input_laws:  # report the input the law applies at each interval start
                law = model.function(problem.applied_inputs(s_i))
                k0, k1 = lay.span(s_i)
                inputs[:, k0:k1] = np.asarray(law(states[:, k0:k1], inputs[:, k0:k1],
                                                  np.repeat(p[:, None], k1 - k0, axis=1)))
        costates = self._stage_multipliers(lam_g)["continuity"]
        u_multipliers = self._block("inputs", lam_x)
        if m > 1:
            u_multipliers = u_multipliers.reshape(nu, m, K, order="F").sum(axis=1)
        return Solution(
            problem=problem,
            parameters=p,
            stage_durations=tuple(float(d) for d in durations),
            intervals=tuple(s.intervals for s in problem.stages),
            states=states,
            inputs=inputs,
            costates=costates,
            input_multipliers=u_multipliers,
            objective=objective,
            status=status,
            solve_time=wall,
            build_time=self.build_time,
            input_points=points,
            collocation_points=method.input_points(),
            method=method.name,
            state_multipliers=self._block("states", lam_x),
            _raw={"x": w, "lam_x": lam_x, "lam_g": lam_g, "structure": self._structure},
        )

    def _stage_multipliers(self, lam_g: np.ndarray) -> dict[str, np.ndarray]:
        """Multipliers of the interval blocks by kind, each of shape (size, K) (path
        constraints: one row per sample point, stage by stage)."""
        lay = self.layout
        out: dict[str, Any] = {}
        for s, block in enumerate(self._stages):
            k0, k1 = lay.span(s)
            n = k1 - k0
            values = lam_g[block.g_start:block.g_start + block.rows * n].reshape(
                block.rows, n, order="F")
            row = 0
            for name, size, _, _ in block.row_kinds:
                out.setdefault(name, {}).setdefault(s, []).append(values[row:row + size])
                row += size
        merged: dict[str, np.ndarray] = {}
        for name, per_stage in out.items():
            if name in ("continuity", "equalities"):
                merged[name] = np.hstack([np.vstack(per_stage[s]) for s in sorted(per_stage)])
            else:
                (s,) = per_stage
                merged[name] = np.vstack(per_stage[s])
        return merged

    def variables(self, solution: Solution) -> dict[str, np.ndarray]:
        """Every decision block of ``solution`` (a solution of this built problem) by name.

        Parameters
        ----------
        solution : Solution

        Returns
        -------
        dict of str to numpy.ndarray
            ``durations`` (S,), ``states`` (nx, K + 1), ``inputs`` (nu, K * input columns)
            and the method's own block (e.g. ``collocation_states``), in their shapes.
        """
        raw = solution._raw
        if raw is None or raw.get("structure") != self._structure:
            raise InvalidParameterError("solution", "is not a solution of this built problem",
                                        "other problem")
        x = np.asarray(raw["x"])
        out = {name: self._block(name, x) for name in ("durations", "states", "inputs")}
        out["durations"] = out["durations"].ravel()
        if self._variables["extra"][2][0]:
            out[self.method.extra_name] = self._block("extra", x)
        return out

    def multipliers(self, solution: Solution) -> dict[str, np.ndarray]:
        """The constraint multipliers of ``solution`` by block name: ``continuity``
        (nx, K; the costates), the method's ``equalities`` (n_eq, K), ``path[s][j]``
        (sample points, intervals of stage s), ``final`` and ``duration_sums``.

        Parameters
        ----------
        solution : Solution

        Returns
        -------
        dict of str to numpy.ndarray
        """
        raw = solution._raw
        if raw is None or raw.get("structure") != self._structure:
            raise InvalidParameterError("solution", "is not a solution of this built problem",
                                        "other problem")
        lam = np.asarray(raw["lam_g"])
        out = self._stage_multipliers(lam)
        if "final" in self._constraints:
            a, b = self._constraints["final"]
            out["final"] = lam[a:b]
        if self.problem.duration_sums:
            out["duration_sums"] = lam[self._sum_start:self._n_g]
        return out

    # ------------------------------------------------------------------ solver cache
    #: True when the solver was loaded from the solver cache
    #: (:mod:`crane_ocp.transcription.cache`) instead of built; ``build_time`` is then the
    #: load time.
    from_cache: bool = False

    def _metadata(self) -> dict[str, Any]:
        """The Python state beside the solver that a loaded problem needs (JSON types)."""
        return {
            "variables": {name: [a, b, list(shape)]
                          for name, (a, b, shape) in self._variables.items()},
            "stages": [{"rows": b.rows, "g_start": b.g_start,
                        "row_kinds": [list(kind) for kind in b.row_kinds]}
                       for b in self._stages],
            "constraints": {name: list(span) for name, span in self._constraints.items()},
            "final_start": self._final_start, "sum_start": self._sum_start,
            "n_g": self._n_g, "n_w": self._n_w, "m": self._m,
        }

    @classmethod
    def _restore(cls, problem: Problem, method: Method, options: SolverOptions,
                 solver: ca.Function, metadata: Mapping[str, Any],
                 build_time: float,
                 close_solver: ca.Function | None = None) -> TranscribedProblem:
        """A built problem from a loaded ``solver`` and its :meth:`_metadata`; raises
        ``ValueError``, ``KeyError`` or ``TypeError`` when they do not fit ``problem``.

        Parameters
        ----------
        problem : Problem
        method : Method
        options : SolverOptions
        solver : casadi.Function
            The deserialized IPOPT solver.
        metadata : mapping
            What :meth:`_metadata` returned for the problem that was built.
        build_time : float
            Time spent loading (s).
        close_solver : casadi.Function, optional
            The deserialized close-start IPOPT solver (:attr:`SolverOptions.close_start`).
        """
        self = cls.__new__(cls)
        self._close_solver = close_solver
        self.problem, self.method, self.options = problem, method, options
        self.model = model = problem.model
        self.layout = lay = Layout.of(problem)
        self._variables = {str(name): (int(a), int(b), (int(shape[0]), int(shape[1])))
                           for name, (a, b, shape) in metadata["variables"].items()}
        empty = (np.zeros(0, int), np.zeros(0, int))
        self._stages = [
            _StageBlock(None, None, empty, None, empty, int(block["rows"]),
                        [(str(k), int(n), None if j is None else int(j), bool(last))
                         for k, n, j, last in block["row_kinds"]], int(block["g_start"]))
            for block in metadata["stages"]]
        self._constraints = {str(name): (int(a), int(b))
                             for name, (a, b) in metadata["constraints"].items()}
        self._final_start, self._sum_start = int(metadata["final_start"]), \
            int(metadata["sum_start"])
        self._n_g, self._n_w, self._m = (int(metadata[k]) for k in ("n_g", "n_w", "m"))
        K, S = lay.n_intervals, lay.n_stages
        expected = {"durations": (S, 1), "states": (model.nx, K + 1),
                    "inputs": (model.nu, K * method.input_columns()),
                    "extra": (method.extra_size(problem), K)}
        if ({name: shape for name, (_, _, shape) in self._variables.items()} != expected
                or len(self._stages) != S or self._m != method.input_columns()
                or solver.nnz_in("x0") != self._n_w or solver.nnz_in("lbg") != self._n_g
                or solver.nnz_in("p") != model.np + self._n_w + self._n_g + 1):
            raise ValueError("cached solver does not fit the problem")
        self.solver = solver
        self.build_time = build_time
        self._structure = _structure_key(problem, method)
        self.build_choices = method.build_choices(problem)
        self.from_cache = True
        return self


#: Largest factor by which a constraint row or the objective is scaled up or down.
SCALE_LIMIT = 1e8


def _is_unit(scaling: tuple[np.ndarray, np.ndarray, float]) -> bool:
    """Whether ``(d, r, s)`` scales nothing."""
    d, r, sf = scaling
    return sf == 1.0 and bool(np.all(d == 1.0)) and bool(np.all(r == 1.0))


def _scaled_nonzeros(matrix: ca.MX, rows: ca.MX, cols: ca.MX) -> ca.MX:
    """``diag(rows) @ matrix @ diag(cols)`` on the nonzeros of ``matrix`` (its sparsity
    kept)."""
    sparsity = matrix.sparsity()
    if not matrix.nnz():
        return matrix
    i, j = sparsity.get_triplet()
    return ca.MX(sparsity, matrix.nz[:] * rows[i] * cols[j])


def _mapped(function: ca.Function, n: int, shared: tuple[int, ...]) -> ca.Function:
    """``function`` mapped over ``n`` intervals, with the inputs ``shared`` passed once."""
    return function.map(f"{function.name()}_map", "serial", n, list(shared), [])


def _sparse(n_rows: int, n_cols: int, rows: list[np.ndarray], cols: list[np.ndarray],
            values: list[ca.MX], *, summed: bool) -> ca.MX:
    """A sparse MX matrix from blocks of nonzeros at ``(rows, cols)``: entries at the same
    place are added (``summed``, an assembly as in finite elements) or must not occur."""
    r = np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, np.int64)
    c = np.concatenate(cols).astype(np.int64) if cols else np.zeros(0, np.int64)
    if not r.size:
        return ca.MX(n_rows, n_cols)
    keys = c * n_rows + r  # column-major: the order of compressed column storage
    order = np.argsort(keys, kind="stable")
    ordered = keys[order]
    first = np.r_[True, ordered[1:] != ordered[:-1]]
    unique = ordered[first]
    column = unique // n_rows
    colind = np.searchsorted(column, np.arange(n_cols + 1), side="left")
    pattern = ca.Sparsity(n_rows, n_cols, colind.tolist(), (unique % n_rows).tolist())
    nonzeros = ca.vertcat(*values)
    if unique.size == keys.size:
        return ca.MX(pattern, nonzeros[order.tolist()])
    if not summed:
        raise RuntimeError("internal: overlapping derivative blocks")
    segment = np.empty(keys.size, dtype=np.int64)
    segment[order] = np.cumsum(first) - 1
    assembly = ca.DM(ca.Sparsity(int(unique.size), int(keys.size),
                                 list(range(int(keys.size) + 1)), segment.tolist()), 1.0)
    return ca.MX(pattern, ca.mtimes(assembly, nonzeros))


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


def structure_key(problem: Problem, method: Method) -> tuple[Any, ...]:
    """What a built problem fixes: two problems with equal keys can share one built solver
    (:meth:`TranscribedProblem.solve` with ``problem=``), whatever their bounds, durations,
    boundary values and parameters. The key holds object identities, so it is valid while the
    problem it was computed from is alive (a built problem keeps its own alive).

    Parameters
    ----------
    problem : Problem
    method : Method

    Returns
    -------
    tuple
    """
    return _structure_key(problem, method)
