"""The interface every transcription method implements, and the NLP they share.

A :class:`Method` turns the dynamics of a :class:`~crane_ocp.problem.Problem` into NLP blocks;
:class:`TranscribedProblem` does everything else once, for every method: the decision
variables it shares (stage durations, node states, inputs), bounds, path, final and
duration-sum constraints, costs, the initial guess, the IPOPT solver, and reading a
:class:`~crane_ocp.solution.Solution` back by name (never by offset).

The NLP is built in MX from one interval function per stage mapped across the stage's
intervals (``casadi.Function.map``), so building it costs about the same at N = 50 and at
N = 400, and the derivatives IPOPT needs are themselves mapped SX functions. Model parameters
are NLP parameters and every bound is a solver argument: one built problem is solved many
times with new parameters, bounds and warm starts without rebuilding.

Writing a new method is one new module: subclass :class:`Method` and implement
:meth:`Method.discretise` (and, for methods with variables of their own,
:meth:`Method.extra_guess` and :meth:`Method.extra_bounds`).
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError
from crane_ocp.problem import FreeTime, Lagrange, Mayer, MinimumTime, Problem
from crane_ocp.solution import Solution, SolverStatus
from crane_ocp.transcription.options import Guess, SolverOptions

__all__ = ["Method", "Layout", "Symbols", "Discretisation", "TranscribedProblem"]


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
        intervals = np.array([s.intervals for s in problem.stages])
        first = np.concatenate([[0], np.cumsum(intervals)]).astype(int)
        return cls(len(problem.stages), np.repeat(np.arange(len(problem.stages)), intervals),
                   first, int(first[-1]), int(first[-1]) + 1)

    def span(self, stage: int) -> tuple[int, int]:
        """``(first interval, one past the last interval)`` of ``stage``."""
        return int(self.stage_first_interval[stage]), int(self.stage_first_interval[stage + 1])


@dataclass(frozen=True, eq=False)
class Symbols:
    """The symbolic blocks every method works on (MX).

    Attributes
    ----------
    durations : casadi.MX, shape (S, 1)
        Stage durations (s).
    states : casadi.MX, shape (nx, K + 1)
        States at the nodes.
    parameters : casadi.MX, shape (np, 1)
    node_times : casadi.MX, shape (1, K + 1)
        Time of every node (s).
    interval_lengths : casadi.MX, shape (1, K)
        Length of every interval (s).
    """

    durations: ca.MX
    states: ca.MX
    parameters: ca.MX
    node_times: ca.MX
    interval_lengths: ca.MX


@dataclass(eq=False)
class Discretisation:
    """What a method contributes to the NLP.

    Attributes
    ----------
    inputs : casadi.MX, shape (nu, K * input_columns)
        The input decision variables, ``input_columns`` consecutive columns per interval.
    input_columns : int
        1 for piecewise-constant inputs, the number of interpolation points otherwise.
    end_states : casadi.MX, shape (nx, K)
        The state each interval ends in; the NLP imposes ``end_states - states[:, 1:] = 0``
        (whose multipliers are the costates at the interval ends).
    running_costs : casadi.MX, shape (1, K)
        Integral of the running cost over every interval.
    variables : list of (str, casadi.MX)
        Further decision blocks of the method (e.g. collocation states), after the inputs.
    equalities : list of (str, casadi.MX)
        Further equality constraints ``= 0`` (e.g. collocation equations).
    samples : callable
        ``samples(stage, enforce) -> [(x (nx, n), u (nu, n), t (1, n)), ...]``: the points at
        which the stage's path constraints with that ``enforce`` mode are imposed.
    """

    inputs: ca.MX
    input_columns: int
    end_states: ca.MX
    running_costs: ca.MX
    variables: list[tuple[str, ca.MX]] = field(default_factory=list)
    equalities: list[tuple[str, ca.MX]] = field(default_factory=list)
    samples: Any = None


class Method(abc.ABC):
    """A transcription method (rockit's ``MultipleShooting``/``DirectCollocation`` model).

    Subclasses are frozen dataclasses of their options; :func:`build` hands them the problem.
    """

    #: Short name for reports and JSON.
    name: str = "method"

    @abc.abstractmethod
    def discretise(self, problem: Problem, layout: Layout, symbols: Symbols,
                   lagrange: ca.SX | None) -> Discretisation:
        """The method's NLP blocks for ``problem`` (see :class:`Discretisation`).

        Parameters
        ----------
        problem : Problem
        layout : Layout
        symbols : Symbols
        lagrange : casadi.SX or None
            The running cost ``L(t, x, u, p)`` (weighted sum of the Lagrange terms), or None.

        Returns
        -------
        Discretisation
        """

    def extra_guess(self, problem: Problem, layout: Layout, durations: np.ndarray,
                    states: np.ndarray, inputs: np.ndarray) -> dict[str, np.ndarray]:
        """Initial values of the method's own variables from a node/interval guess.

        Parameters
        ----------
        problem : Problem
        layout : Layout
        durations : numpy.ndarray, shape (S,)
        states : numpy.ndarray, shape (nx, K + 1)
        inputs : numpy.ndarray, shape (nu, K)

        Returns
        -------
        dict of str to numpy.ndarray
            One array per block of :attr:`Discretisation.variables`, in its shape.
        """
        return {}

    def extra_bounds(self, problem: Problem, layout: Layout, state_lower: np.ndarray,
                     state_upper: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Bounds of the method's own variables, from the node state bounds.

        Parameters
        ----------
        problem : Problem
        layout : Layout
        state_lower, state_upper : numpy.ndarray, shape (nx, K + 1)
            Node state bounds (boundary conditions included).

        Returns
        -------
        dict of str to (numpy.ndarray, numpy.ndarray)
        """
        return {}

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


class TranscribedProblem:
    """A problem transcribed by a method into a built IPOPT solver.

    Do not build one directly; use :func:`build`. Reuse it: :meth:`solve` takes new
    parameters, a warm start, and optionally a problem of the same structure with other
    bounds or boundary values.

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
        model = problem.model
        self.model = model
        lay = Layout.of(problem)
        self.layout = lay
        K, S, nx = lay.n_intervals, lay.n_stages, model.nx
        T = ca.MX.sym("T", S)
        X = ca.MX.sym("X", nx, K + 1)
        P = ca.MX.sym("P", model.np)
        # Interval lengths and node times from the stage durations (stage-wise constant h).
        counts = [s.intervals for s in problem.stages]
        h_parts = [ca.repmat(T[s] / n, 1, n) for s, n in enumerate(counts)]
        lengths = ca.horzcat(*h_parts)
        times = ca.horzcat(ca.MX(0), ca.cumsum(lengths.T).T)
        symbols = Symbols(T, X, P, times, lengths)
        disc = method.discretise(problem, lay, symbols, _running_cost(problem))
        self._disc = disc
        blocks: list[tuple[str, ca.MX]] = [("durations", T), ("states", X),
                                           ("inputs", disc.inputs), *disc.variables]
        self._variables: dict[str, tuple[int, int, tuple[int, int]]] = {}
        offset = 0
        for name, block in blocks:
            self._variables[name] = (offset, offset + block.numel(), block.shape)
            offset += block.numel()
        w = ca.vertcat(*[ca.vec(b) for _, b in blocks])

        g_parts: list[ca.MX] = []
        self._constraints: dict[str, tuple[int, int]] = {}
        self._path_slices: list[tuple[int, int, int, int]] = []  # (stage, index, start, count)

        def add(name: str, expression: ca.MX) -> tuple[int, int]:
            start_g = sum(p.numel() for p in g_parts)
            g_parts.append(ca.vec(expression))
            self._constraints[name] = (start_g, start_g + expression.numel())
            return self._constraints[name]

        add("continuity", disc.end_states - X[:, 1:])
        for name, expression in disc.equalities:
            add(name, expression)
        for s in range(S):
            for j, (expression, _, _, enforce) in enumerate(_stage_constraints(problem, s)):
                gfun = model.time_function(expression, "g")
                values = []
                for xs, us, ts in disc.samples(s, enforce):
                    n = xs.shape[1]
                    values.append(gfun.map(n)(ts, xs, us, ca.repmat(P, 1, n)))
                a, b = add(f"path[{s}][{j}]", ca.horzcat(*values))
                self._path_slices.append((s, j, a, b - a))
        for i, c in enumerate(problem.final_constraints):
            cfun = ca.Function("c", [model.x, model.p], [ca.SX(c)])
            add(f"final[{i}]", cfun(X[:, K], P))
        for i, total in enumerate(problem.duration_sums):
            members = list(total.stages) if total.stages is not None else list(range(S))
            add(f"duration_sum[{i}]", ca.sum1(ca.vertcat(*[T[m] for m in members])))
        self._n_g = sum(p.numel() for p in g_parts)

        J: Any = ca.MX(0)
        for weight, term in problem.cost.terms():
            if isinstance(term, MinimumTime):
                J = J + weight * ca.sum1(T)
            elif isinstance(term, Mayer):
                mayer = ca.Function("m", [model.x, model.p], [ca.SX(term.expression)])
                J = J + weight * mayer(X[:, K], P)
        if _running_cost(problem) is not None:
            J = J + ca.sum2(disc.running_costs)
        nlp = {"x": w, "p": P, "f": J, "g": ca.vertcat(*g_parts)}
        self._n_w = w.numel()
        self.solver = ca.nlpsol("crane_ocp", "ipopt", nlp, options.ipopt())
        self.build_time = time.perf_counter() - start
        self._structure = _structure_key(problem, method)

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
        m = self._disc.input_columns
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
        lower = {"durations": t_lo, "states": x_lo, "inputs": np.repeat(u_lo, m, axis=1)}
        upper = {"durations": t_hi, "states": x_hi, "inputs": np.repeat(u_hi, m, axis=1)}
        for name, (lo, hi) in self.method.extra_bounds(problem, lay, x_lo, x_hi).items():
            lower[name], upper[name] = lo, hi
        lbg = np.zeros(self._n_g)
        ubg = np.zeros(self._n_g)
        constraints = [_stage_constraints(problem, s) for s in range(S)]
        for s, j, a, count in self._path_slices:
            _, lo_g, hi_g, _ = constraints[s][j]
            lbg[a:a + count] = lo_g
            ubg[a:a + count] = hi_g
        for i, total in enumerate(problem.duration_sums):
            a, _ = self._constraints[f"duration_sum[{i}]"]
            lbg[a], ubg[a] = total.lower, total.upper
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
                  "inputs": np.repeat(inputs, self._disc.input_columns, axis=1)}
        values.update(self.method.extra_guess(problem, lay, durations, states, inputs))
        x0 = self._pack(values)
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
            multipliers); any other solution or a :class:`Guess` gives the starting point.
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
        start = time.perf_counter()
        out = self.solver(**args)
        wall = time.perf_counter() - start
        stats = self.solver.stats()
        w = np.asarray(out["x"], dtype=float).ravel()
        lam_g = np.asarray(out["lam_g"], dtype=float).ravel()
        lam_x = np.asarray(out["lam_x"], dtype=float).ravel()
        status = SolverStatus.from_ipopt(stats)
        if not np.all(np.isfinite(w)):
            status = SolverStatus(False, "Nonfinite_Result", status.iterations,
                                  "IPOPT returned NaN or inf")
        return self._solution(problem, p, w, lam_x, lam_g, float(out["f"]), status, wall)

    def _solution(self, problem: Problem, p: np.ndarray, w: np.ndarray, lam_x: np.ndarray,
                  lam_g: np.ndarray, objective: float, status: SolverStatus,
                  wall: float) -> Solution:
        lay, model, method = self.layout, self.model, self.method
        K, nx, nu = lay.n_intervals, model.nx, model.nu
        m = self._disc.input_columns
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
        a, b = self._constraints["continuity"]
        costates = lam_g[a:b].reshape((nx, K), order="F")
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
            _raw={"x": w, "lam_x": lam_x, "lam_g": lam_g, "structure": self._structure},
        )

    def variables(self, solution: Solution) -> dict[str, np.ndarray]:
        """Every decision block of ``solution`` (a solution of this built problem) by name.

        Parameters
        ----------
        solution : Solution

        Returns
        -------
        dict of str to numpy.ndarray
            ``durations``, ``states``, ``inputs`` and the method's own blocks, in their shapes.
        """
        raw = solution._raw
        if raw is None or raw.get("structure") != self._structure:
            raise InvalidParameterError("solution", "is not a solution of this built problem",
                                        "other problem")
        return {name: self._block(name, np.asarray(raw["x"])) for name in self._variables}

    def multipliers(self, solution: Solution) -> dict[str, np.ndarray]:
        """The constraint multipliers of ``solution`` by constraint block name
        (``continuity``, the method's equalities, ``path[s][j]``, ``final[i]``, ...).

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
        return {name: lam[a:b] for name, (a, b) in self._constraints.items()}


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
