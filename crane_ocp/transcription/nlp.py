"""The NLP every transcription method shares (:class:`TranscribedProblem`): variables, rows,
bounds, guesses, assembled derivatives, and solutions read back by name. A :class:`Backend`
(:mod:`.ipopt`, :mod:`.fatrop`; :data:`BACKENDS`) solves it through the public API below."""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError
from crane_ocp.problem import FreeTime, Lagrange, Mayer, MinimumTime, Problem
from crane_ocp.solution import Solution, SolverStatus
from crane_ocp.transcription.method import IntervalModel, Layout, Method
from crane_ocp.transcription.options import Guess, SolverOptions

__all__ = ["TranscribedProblem", "Backend", "StageBlock", "structure_key", "running_cost",
           "stage_constraints"]


def running_cost(problem: Problem) -> ca.SX | None:
    """The weighted sum of ``problem``'s Lagrange terms ``L(t, x, u, p)``, or None.

    Parameters
    ----------
    problem : Problem
    """
    terms = [w * ca.SX(c.expression) for w, c in problem.cost.terms() if isinstance(c, Lagrange)]
    return sum(terms[1:], terms[0]) if terms else None


def stage_constraints(problem: Problem, stage: int) -> list[tuple[ca.SX, float, float, str]]:
    """Path inequalities of a stage as ``(expression, lower, upper, enforce)``, with the inputs
    that follow a law replaced by the law, and the bounds of those inputs imposed on the laws
    (at both ends of every interval).

    Parameters
    ----------
    problem : Problem
    stage : int
        Index of the stage.
    """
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
    return (
        id(problem.model),
        method,
        tuple(s.intervals for s in problem.stages),
        tuple(tuple(id(pc.expression) for pc in s.path_constraints) for s in problem.stages),
        tuple(tuple(pc.enforce for pc in s.path_constraints) for s in problem.stages),
        tuple(tuple(sorted((k, id(v)) for k, v in s.input_laws.items())) for s in problem.stages),
        tuple(id(c) for c in problem.final_constraints),
        tuple((w, type(c), id(getattr(c, "expression", None))) for w, c in problem.cost.terms()),
        tuple(d.stages for d in problem.duration_sums))


@dataclass(eq=False)
class StageBlock:
    """The interval function of one stage and where its rows sit.

    Attributes
    ----------
    function, hessian, jacobian : casadi.Function
        ``(T, x0, x1, u, e, k, p, data) -> (r, q)``, the interval's rows (continuity first)
        and running cost; the nonzeros of the upper triangle of the Hessian of ``lam' r +
        lam_f q`` (inputs ``lam, lam_f`` added) and of ``dr/dz``, ``z = (T, x0, x1, u, e)``.
    hessian_pattern, jacobian_pattern : (numpy.ndarray, numpy.ndarray)
        Their local ``(row, column)`` in ``z``.
    rows, g_start : int
        Rows per interval, and the stage's first row in the NLP.
    row_kinds : list of (str, int, int or None, bool)
        Per row group: block name, size, index of its path constraint, end node only.
    """

    function: ca.Function
    hessian: ca.Function
    hessian_pattern: tuple[np.ndarray, np.ndarray]
    jacobian: ca.Function
    jacobian_pattern: tuple[np.ndarray, np.ndarray]
    rows: int
    row_kinds: list[tuple[str, int, int | None, bool]]
    g_start: int = 0


class Backend(abc.ABC):
    """Solves the NLP of a :class:`TranscribedProblem` (made once per build, :data:`BACKENDS`)
    through its public attributes and methods only."""

    @property
    @abc.abstractmethod
    def solver(self) -> ca.Function:
        """The IPOPT ``nlpsol`` of the block-major NLP (:attr:`TranscribedProblem.solver`)."""

    @abc.abstractmethod
    def solve(self, problem: Problem, p: np.ndarray, args: dict[str, Any],
              close_start: bool) -> Solution:
        """Solve the NLP for ``problem`` (the built one or one of its structure) with model
        parameters ``p`` from block-major ``args`` (``x0``, ``lbx``, ``ubx``, ``lbg``, ``ubg``,
        optionally ``lam_x0``, ``lam_g0``); ``close_start`` as in :meth:`TranscribedProblem.
        solve`. The solution is made by :meth:`TranscribedProblem.read_solution`.

        Parameters
        ----------
        problem : Problem
        p, args : numpy.ndarray, dict of str to numpy.ndarray
        close_start : bool
        """


#: The backend of each :attr:`SolverOptions.solver`, a factory taking the built problem (each
#: backend module adds itself when imported; :mod:`crane_ocp.transcription` imports them all).
BACKENDS: dict[str, Callable[[TranscribedProblem], Backend]] = {}


class TranscribedProblem:
    """A problem transcribed by a method into an NLP and its solver backend.

    Do not build one directly; use :func:`~crane_ocp.transcription.build`. Reuse it:
    :meth:`solve` takes new parameters, a warm start, and optionally a problem of the same
    structure with other bounds or boundary values.

    The rows are ordered interval by interval (continuity, the method's equalities, the path
    constraints of each interval together), then the final constraints and the duration sums.
    The Hessian of the Lagrangian is assembled from the exact Hessian of every interval's own
    Lagrangian (mapped), so building needs no sparsity detection over the whole NLP.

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
    model : Model
    layout : Layout
    build_choices : tuple
        :meth:`Method.build_choices` of the problem this was built for.
    spans : dict of str to (int, int, (int, int))
        ``(start, stop, shape)`` in the decision vector of every block, stored column-major:
        ``durations`` (S, 1), ``states`` (nx, K + 1), ``inputs`` (nu, K * input columns) and
        ``extra``, the method's own variables (n_extra, K).
    n_w : int
        Number of decision variables.
    stage_blocks : list of StageBlock
        Every stage's interval function and rows.
    final_start, sum_start, n_g : int
        First row of the final constraints, first row of the duration sums, number of rows.
    nlp : dict of str to casadi.MX, or None
        The symbolic NLP ``x`` (decision vector), ``p`` (model parameters), ``f``, ``g``;
        None for a problem loaded from the solver cache.
    backend : Backend
        The solver (:data:`BACKENDS` of ``options.solver``).
    build_time : float
        Wall time spent building the NLP and the solver (s).
    """

    #: True when the solver was loaded from the solver cache
    #: (:mod:`crane_ocp.transcription.cache`) instead of built; ``build_time`` is then the
    #: load time.
    from_cache: bool = False

    def __init__(self, problem: Problem, method: Method, options: SolverOptions) -> None:
        start = time.perf_counter()
        self._lay_out(problem, method, options)
        model, lay, m = self.model, self.layout, method.input_columns()
        K, S, nu = lay.n_intervals, lay.n_stages, model.nu
        w = ca.MX.sym("w", self.n_w)
        P = ca.MX.sym("P", model.np)
        T, X = self._symbolic("durations", w), self._symbolic("states", w)
        U, E = self._symbolic("inputs", w), self._symbolic("extra", w)
        lagrange = running_cost(problem)
        g_parts: list[ca.MX] = []
        q_parts: list[ca.MX] = []
        self.stage_blocks: list[StageBlock] = []
        self._stage_calls: list[tuple[StageBlock, list[Any], int, int]] = []
        g_count = 0
        for s in range(S):
            k0, k1 = lay.span(s)
            n = k1 - k0
            stage_lagrange = None if lagrange is None else ca.substitute(
                ca.SX(lagrange), model.u, problem.applied_inputs(s))
            block = self._stage_block(problem, s, method.interval(problem, s, stage_lagrange))
            block.g_start = g_count
            self.stage_blocks.append(block)
            h = T[s] / problem.stages[s].intervals
            data = method.stage_data(problem, s, h, P)
            # T, p and the stage data are the same for every interval: passed once.
            args = [T, X[:, k0:k1], X[:, k0 + 1:k1 + 1],
                    ca.reshape(U[:, k0 * m:k1 * m], nu * m, n), E[:, k0:k1],
                    ca.DM(np.arange(n)).T, P, data]
            r, q = _mapped(block.function, n, (0, 6, 7))(*args)
            g_parts.append(ca.vec(r))
            q_parts.append(q)
            self._stage_calls.append((block, args, n, k0))
            g_count += block.rows * n
        final, sums, J = self.terminal(X[:, K], T, P)
        self.final_start, self.sum_start = g_count, g_count + final.numel()
        self.n_g = self.sum_start + sums.numel()
        if lagrange is not None:
            J = J + ca.sum2(ca.horzcat(*q_parts))
        self.nlp: dict[str, ca.MX] | None = {"x": w, "p": P, "f": J,
                                             "g": ca.vertcat(*g_parts, final, sums)}
        self.backend = BACKENDS[options.solver](self)
        self.build_time = time.perf_counter() - start

    def _lay_out(self, problem: Problem, method: Method, options: SolverOptions) -> None:
        """The variable layout (a build's and a load's)."""
        self.problem, self.method, self.options = problem, method, options
        self.build_choices = method.build_choices(problem)
        self.model, self.layout = model, lay = problem.model, Layout.of(problem)
        K = lay.n_intervals
        self.spans: dict[str, tuple[int, int, tuple[int, int]]] = {}
        offset = 0
        for name, shape in [("durations", (lay.n_stages, 1)), ("states", (model.nx, K + 1)),
                            ("inputs", (model.nu, K * method.input_columns())),
                            ("extra", (method.extra_size(problem), K))]:
            self.spans[name] = (offset, offset + shape[0] * shape[1], shape)
            offset += shape[0] * shape[1]
        self.n_w = offset
        self._structure = structure_key(problem, method)
        self._derivatives: tuple[ca.Function, ca.Function | None] | None = None

    @property
    def solver(self) -> ca.Function:
        """The IPOPT ``nlpsol`` of the block-major NLP (built on first use when the options
        select Fatrop, for which it is the fallback)."""
        return self.backend.solver

    def solver_parameters(self, parameters: np.ndarray, scaling: Any = None) -> np.ndarray:
        """The parameter vector of :attr:`solver`'s NLP: the model parameters, then the
        variable, row and objective scales (:mod:`.ipopt`); unit scales by default, at which
        the solver's functions evaluate the unscaled NLP.

        Parameters
        ----------
        parameters : numpy.ndarray, shape (np,)
        scaling : (d, r, s), optional
            Variable scales (n_w,), row scales (n_g,) and the objective scale.
        """
        d, r, sf = scaling if scaling is not None else (np.ones(self.n_w), np.ones(self.n_g),
                                                        1.0)
        return np.concatenate([np.asarray(parameters, dtype=float).ravel(), d, r, [sf]])

    # ------------------------------------------------------------------ construction
    def _symbolic(self, name: str, w: ca.MX) -> ca.MX:
        a, b, shape = self.spans[name]
        return ca.reshape(w[a:b], shape[0], shape[1])

    def _sum_members(self) -> list[list[int]]:
        S = self.layout.n_stages
        return [list(d.stages) if d.stages is not None else list(range(S))
                for d in self.problem.duration_sums]

    def _mayer(self) -> ca.SX | None:
        terms = [w * ca.SX(c.expression) for w, c in self.problem.cost.terms()
                 if isinstance(c, Mayer)]
        return sum(terms[1:], terms[0]) if terms else None

    def terminal(self, x_end: ca.MX, durations: ca.MX,
                 p: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
        """The final constraints' rows, the duration sums' rows and the Mayer and minimum-time
        cost, of the final state ``x_end``, the stage durations (s) and the parameters.

        Parameters
        ----------
        x_end, durations, p : casadi.MX, shapes (nx, 1), (S, 1), (np, 1)
        """
        model = self.model
        final = [ca.SX(c) for c in self.problem.final_constraints]
        rows = ca.Function("c", [model.x, model.p], [ca.vertcat(*final)])(x_end, p) \
            if final else ca.MX(0, 1)
        sums = [ca.sum1(ca.vertcat(*[durations[i] for i in members]))
                for members in self._sum_members()]
        cost: Any = ca.MX(0)
        for weight, term in self.problem.cost.terms():
            if isinstance(term, MinimumTime):
                cost = cost + weight * ca.sum1(durations)
        mayer = self._mayer()
        if mayer is not None:
            cost = cost + ca.Function("m", [model.x, model.p], [mayer])(x_end, p)
        return rows, ca.vertcat(*sums) if sums else ca.MX(0, 1), cost

    def _interval_indices(self, k0: int, n: int) -> np.ndarray:
        """Indices into the decision vector of ``(T, x0, x1, u, e)`` for intervals
        ``k0 .. k0 + n - 1``, shape ``(n_local, n)``."""
        nx, nu = self.model.nx, self.model.nu
        m = self.method.input_columns()
        ks = np.arange(k0, k0 + n)
        t0 = self.spans["durations"][0]
        x0, u0, e0 = (self.spans[k][0] for k in ("states", "inputs", "extra"))
        ne = self.spans["extra"][2][0]
        parts = [np.repeat(np.arange(t0, t0 + self.layout.n_stages)[:, None], n, axis=1),
                 x0 + ks[None, :] * nx + np.arange(nx)[:, None],
                 x0 + (ks[None, :] + 1) * nx + np.arange(nx)[:, None],
                 u0 + ks[None, :] * nu * m + np.arange(nu * m)[:, None],
                 e0 + ks[None, :] * ne + np.arange(ne)[:, None]]
        return np.vstack(parts).astype(int)

    def _stage_block(self, problem: Problem, stage: int, im: IntervalModel) -> StageBlock:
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
        for j, (expression, _, _, enforce) in enumerate(stage_constraints(problem, stage)):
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
        return StageBlock(function, hessian, (np.asarray(rows, int), np.asarray(cols, int)),
                           jacobian, (np.asarray(j_rows, int), np.asarray(j_cols, int)),
                           int(r.numel()), kinds)


    def derivatives(self) -> tuple[ca.Function, ca.Function | None]:
        """``(x, p) -> (g, jac_g_x)`` and (``hessian="exact"``, else None) the upper triangle
        of the Hessian of the Lagrangian ``(x, p, lam_f, lam_g) -> hess``, assembled from the
        interval blocks (each nonzero added into its place, as in finite elements) and the
        final rows; made on first call."""
        if self._derivatives is not None:
            return self._derivatives
        if self.nlp is None:
            raise RuntimeError("a problem loaded from the solver cache has no symbolic NLP")
        model, w, P = self.model, self.nlp["x"], self.nlp["p"]
        xk = self._symbolic("states", w)[:, self.layout.n_intervals]
        x_end = self.spans["states"][0] + self.layout.n_intervals * model.nx
        final = [ca.SX(c) for c in self.problem.final_constraints]
        values, rows, cols = [], [], []
        for block, args, n, k0 in self._stage_calls:
            index = self._interval_indices(k0, n)
            r_l, c_l = block.jacobian_pattern
            values.append(ca.vec(_mapped(block.jacobian, n, (0, 6, 7))(*args)))
            row_of = block.g_start + np.arange(n)[None, :] * block.rows + r_l[:, None]
            rows.append(row_of.ravel(order="F"))
            cols.append(index[c_l, :].ravel(order="F"))
        if final:
            jac = ca.jacobian(ca.vertcat(*final), model.x)
            r_f, c_f = jac.sparsity().get_triplet()
            if jac.nnz():
                final_jac = ca.Function("final_jac", [model.x, model.p], [ca.vec(jac.nz[:])])
                values.append(final_jac(xk, P))
                rows.append(self.final_start + np.asarray(r_f, int))
                cols.append(x_end + np.asarray(c_f, int))
        t0 = self.spans["durations"][0]
        for i, members in enumerate(self._sum_members()):  # constant rows
            values.append(ca.MX(ca.DM.ones(len(members))))
            rows.append(np.full(len(members), self.sum_start + i))
            cols.append(t0 + np.asarray(members, int))
        jac_g = ca.Function("nlp_jac_g", [w, P], [
            self.nlp["g"], _sparse(self.n_g, self.n_w, rows, cols, values, summed=False)],
            ["x", "p"], ["g", "jac_g_x"])
        hess_lag = None
        if self.options.hessian == "exact":
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.n_g)
            values, rows, cols = [], [], []
            for block, args, n, k0 in self._stage_calls:
                lam = ca.reshape(lam_g[block.g_start:block.g_start + block.rows * n],
                                 block.rows, n)
                values.append(ca.vec(_mapped(block.hessian, n, (0, 6, 7, 9))(*args, lam, lam_f)))
                index = self._interval_indices(k0, n)
                rows_l, cols_l = block.hessian_pattern
                rows.append(index[rows_l, :].ravel(order="F"))
                cols.append(index[cols_l, :].ravel(order="F"))
            mayer = self._mayer()
            lam, lf = ca.SX.sym("lam", self.sum_start - self.final_start), ca.SX.sym("lf")
            lagrangian = lf * (mayer if mayer is not None else 0)
            if final:
                lagrangian = lagrangian + ca.dot(lam, ca.vertcat(*final))
            upper = ca.triu(ca.hessian(lagrangian, model.x)[0])
            if upper.nnz():
                r_t, c_t = upper.sparsity().get_triplet()
                f = ca.Function("terminal_hess", [model.x, model.p, lam, lf],
                                [ca.vec(upper.nz[:])])
                values.append(f(xk, P, lam_g[self.final_start:self.sum_start], lam_f))
                rows.append(x_end + np.asarray(r_t, int))
                cols.append(x_end + np.asarray(c_t, int))
            pairs = list(zip(rows, cols, strict=True))
            hess = _sparse(self.n_w, self.n_w, [np.minimum(r, c) for r, c in pairs],
                           [np.maximum(r, c) for r, c in pairs], values, summed=True)
            hess_lag = ca.Function("nlp_hess_l", [w, P, lam_f, lam_g], [hess],
                                   ["x", "p", "lam_f", "lam_g"], ["hess"])
        self._derivatives = (jac_g, hess_lag)
        return self._derivatives

    # ------------------------------------------------------------------ numeric data
    def _block(self, name: str, vector: np.ndarray) -> np.ndarray:
        a, b, shape = self.spans[name]
        return vector[a:b].reshape(shape, order="F")

    def pack(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """The decision vector (n_w,) from ``values`` of the blocks of :attr:`spans` (each in
        its shape, flat, or broadcast to it).

        Parameters
        ----------
        values : mapping of str to numpy.ndarray
        """
        out = np.empty(self.n_w)
        for name, (a, b, shape) in self.spans.items():
            value = np.asarray(values[name], dtype=float)
            if value.size == b - a:
                value = value.reshape(shape, order="F")
            out[a:b] = np.broadcast_to(value, shape).ravel(order="F")
        return out

    def bounds(self, problem: Problem) -> dict[str, np.ndarray]:
        """``lbx``, ``ubx`` (n_w,), ``lbg``, ``ubg`` (n_g,) of ``problem`` (this structure).

        Parameters
        ----------
        problem : Problem
        """
        model, lay = self.model, self.layout
        K, S, nx, nu = lay.n_intervals, lay.n_stages, model.nx, model.nu
        m = self.method.input_columns()
        t_lo, t_hi = np.empty(S), np.empty(S)
        x_lo, x_hi = np.full((nx, K + 1), -np.inf), np.full((nx, K + 1), np.inf)
        u_lo, u_hi = np.full((nu, K), -np.inf), np.full((nu, K), np.inf)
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
        lbg, ubg = np.zeros(self.n_g), np.zeros(self.n_g)
        for s, block in enumerate(self.stage_blocks):
            constraints = stage_constraints(problem, s)
            k0, k1 = lay.span(s)
            n = k1 - k0
            lo_rows, hi_rows = np.zeros((block.rows, n)), np.zeros((block.rows, n))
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
            lbg[self.sum_start + i], ubg[self.sum_start + i] = total.lower, total.upper
        return {"lbx": self.pack(lower), "ubx": self.pack(upper), "lbg": lbg, "ubg": ubg}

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
            raw = guess.nlp_point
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
                  "inputs": np.repeat(inputs, self.method.input_columns(), axis=1),
                  "extra": self.method.extra_guess(problem, lay, durations, states, inputs)}
        x0 = self.pack(values)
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
        return (structure_key(problem, self.method) == self._structure
                and self.method.build_choices(problem) == self.build_choices)

    # ------------------------------------------------------------------------ solve
    def solve(self, *, parameters: Mapping[str, float] | None = None,
              initial_guess: Guess | Solution | None = None, problem: Problem | None = None,
              close_start: bool = False) -> Solution:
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
        if problem is not self.problem and structure_key(problem, self.method) != \
                self._structure:
            raise InvalidParameterError(
                "problem", "must have the structure of the built problem (rebuild instead)",
                "different structure")
        p = problem.parameter_values(parameters)
        bounds = self.bounds(problem)
        x0, warm = self._initial_point(problem, initial_guess, bounds)
        return self.backend.solve(problem, p, {"x0": x0, **bounds, **warm}, close_start)

    def read_solution(self, problem: Problem, p: np.ndarray, w: np.ndarray,
                      lam_x: np.ndarray, lam_g: np.ndarray, objective: float,
                      status: SolverStatus, wall: float) -> Solution:
        """The :class:`~crane_ocp.solution.Solution` of ``problem`` at a block-major point
        ``w`` with multipliers ``lam_x``, ``lam_g`` (SI units), read by name.

        Parameters
        ----------
        problem : Problem
        p, w, lam_x, lam_g : numpy.ndarray, shapes (np,), (n_w,), (n_w,), (n_g,)
        objective, wall : float
            The objective at ``w``, and the solve's wall time (s).
        status : SolverStatus
        """
        lay, model, method = self.layout, self.model, self.method
        K, nu = lay.n_intervals, model.nu
        m = method.input_columns()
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
            problem=problem, parameters=p, stage_durations=tuple(float(d) for d in durations),
            intervals=tuple(s.intervals for s in problem.stages), states=states,
            inputs=inputs, costates=costates, input_multipliers=u_multipliers,
            objective=objective, status=status, solve_time=wall, build_time=self.build_time,
            input_points=points, collocation_points=method.input_points(), method=method.name,
            state_multipliers=self._block("states", lam_x),
            nlp_point={"x": w, "lam_x": lam_x, "lam_g": lam_g, "structure": self._structure})

    def _stage_multipliers(self, lam_g: np.ndarray) -> dict[str, np.ndarray]:
        """Multipliers of the interval blocks by kind, each of shape (size, K) (path
        constraints: one row per sample point, stage by stage)."""
        lay = self.layout
        out: dict[str, Any] = {}
        for s, block in enumerate(self.stage_blocks):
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
        x = np.asarray(self._raw_of(solution)["x"])
        out = {name: self._block(name, x) for name in ("durations", "states", "inputs")}
        out["durations"] = out["durations"].ravel()
        if self.spans["extra"][2][0]:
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
        lam = np.asarray(self._raw_of(solution)["lam_g"])
        out = self._stage_multipliers(lam)
        if self.problem.final_constraints:
            out["final"] = lam[self.final_start:self.sum_start]
        if self.problem.duration_sums:
            out["duration_sums"] = lam[self.sum_start:self.n_g]
        return out

    def _raw_of(self, solution: Solution) -> Mapping[str, Any]:
        raw = solution.nlp_point
        if raw is None or raw.get("structure") != self._structure:
            raise InvalidParameterError("solution", "is not a solution of this built problem",
                                        "other problem")
        return raw

    # ------------------------------------------------------------------ solver cache
    def metadata(self) -> dict[str, Any]:
        """What a load from the solver cache needs besides the solvers (:meth:`restore`):
        the row layout, in JSON types."""
        return {"stages": [{"rows": b.rows, "g_start": b.g_start,
                            "row_kinds": [list(kind) for kind in b.row_kinds]}
                           for b in self.stage_blocks],
                "final_start": self.final_start, "sum_start": self.sum_start, "n_g": self.n_g}

    @classmethod
    def restore(cls, problem: Problem, method: Method, options: SolverOptions,
                metadata: Mapping[str, Any], backend: Callable[[TranscribedProblem], Backend],
                build_time: float) -> TranscribedProblem:
        """A built problem without symbolic NLP (:attr:`nlp` None) from the :meth:`metadata`
        of a build of this structure, with ``backend(restored)`` (loaded solvers, e.g. an
        :class:`~crane_ocp.transcription.ipopt.IpoptBackend`, which checks that they fit) and
        ``build_time``, the load time (s); ``ValueError``, ``KeyError`` or ``TypeError`` when
        they do not fit ``problem``.

        Parameters
        ----------
        problem, method, options, metadata, backend, build_time
        """
        self = cls.__new__(cls)
        self._lay_out(problem, method, options)
        empty = (np.zeros(0, int), np.zeros(0, int))
        self.stage_blocks = [
            StageBlock(None, None, empty, None, empty, int(block["rows"]),
                       [(str(k), int(n), None if j is None else int(j), bool(last))
                        for k, n, j, last in block["row_kinds"]], int(block["g_start"]))
            for block in metadata["stages"]]
        self.final_start, self.sum_start, self.n_g = (
            int(metadata[k]) for k in ("final_start", "sum_start", "n_g"))
        if len(self.stage_blocks) != self.layout.n_stages:
            raise ValueError("cached solver does not fit the problem")
        self.nlp, self.from_cache = None, True
        self.backend = backend(self)
        self.build_time = build_time
        return self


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


