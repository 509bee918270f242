"""Dense costates: the adjoint equation integrated inside every control interval.

The NLP gives the costate only at the nodes (the multipliers of the continuity constraints,
:attr:`~crane_ocp.solution.Solution.costates`). The minimum principle is a statement about
every instant, so the certificate of :mod:`crane_ocp.structure` needs the costate between the
nodes too. This module integrates the state and the adjoint equation

    x' = f(t, x, u, p),    lambda' = -dH/dx,    H = w + L(t, x, u, p) + lambda^T f,

backward from the end node of every interval (``x_(k+1)``, ``lambda_k``) to its start, and
samples both at evenly spaced points. Backward integration from the interval's end is
independent of the NLP's own costate at the interval's start, so the gap between the two at a
node is a check: without an active state bound there it must vanish (the discrete adjoint
equation ``lambda_(k-1) = Phi_k^T lambda_k``), and with one it is the bound's multiplier
(the jump condition, ``lambda_(k-1) = Phi_k^T lambda_k + mu_k``).

Two propagators, both independent of the NLP's integrators:

- a linear, time-invariant model without a running cost: the matrix exponential of the joint
  system ``[x; lambda; u; 1]`` (numpy, scaling and squaring of a Taylor series), one
  exponential per stage;
- any other model: CVODES at tight tolerances on the joint system, mapped over the intervals.

Inputs that follow a law on a stage (an input held on a path constraint) are applied as the
law, in the dynamics and in the adjoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import require_choice
from crane_ocp.memo import Memo
from crane_ocp.problem import Lagrange, MinimumTime, Problem
from crane_ocp.solution import Solution

__all__ = ["DenseCostates", "dense_costates", "expm", "exact_step", "propagate_exact",
           "propagate_piecewise", "cost_key", "hamiltonian_cost"]


@dataclass(frozen=True, eq=False)
class DenseCostates:
    """States and costates at evenly spaced points inside every control interval.

    Attributes
    ----------
    times : numpy.ndarray, shape (K, m + 1)
        Sample times (s), from the interval's start (column 0) to its end (column m).
    states : numpy.ndarray, shape (nx, K, m + 1)
        States at the sample times, integrated backward from the interval's end node.
    costates : numpy.ndarray, shape (nx, K, m + 1)
        Costates at the sample times; column m is the NLP's costate at the interval's end,
        column 0 the costate just after the interval's start node (``lambda(t_k+)``).
    inputs : numpy.ndarray, shape (nu, K)
        The input applied on every interval (laws evaluated at the interval's start).
    """

    times: np.ndarray
    states: np.ndarray
    costates: np.ndarray
    inputs: np.ndarray


def expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (numpy, float64).

    The matrix is scaled by ``2^-s`` until its 1-norm is below 1/4, where 18 terms of the
    series are exact to rounding (the remainder is below 0.25^19 / 19! < 1e-28).

    Parameters
    ----------
    matrix : numpy.ndarray, shape (n, n)

    Returns
    -------
    numpy.ndarray, shape (n, n)
    """
    a = np.asarray(matrix, dtype=float)
    norm = float(np.max(np.sum(np.abs(a), axis=0), initial=0.0))
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    scaled = a / 2.0 ** squarings
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for i in range(1, 19):
        term = term @ scaled / i
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


#: ``(A, B, c)(p)`` of a linear model, by the model.
_LINEAR: Memo[ca.Function] = Memo("adjoint.linear_functions", 64)
#: Numeric ``(A, B, c)`` by model and parameter values.
_MATRICES: Memo[tuple[np.ndarray, np.ndarray, np.ndarray]] = Memo("adjoint.matrices", 256)


def _matrices(model: Any, parameters: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    def make() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        function = _LINEAR.get_or_make(
            model, lambda: ca.Function("abc", [model.p], list(model.linear_matrices())))
        a, b, c = (np.asarray(v, dtype=float) for v in function(parameters))
        return a, b, c.ravel()

    return _MATRICES.get_or_make((model, tuple(np.asarray(parameters, dtype=float).tolist())), make)


def exact_step(model: Any, parameters: np.ndarray, state: np.ndarray, inputs: np.ndarray,
               duration: float) -> np.ndarray:
    """The state of a linear, time-invariant ``model`` after ``duration`` (s) under constant
    ``inputs``, by the matrix exponential (numpy).

    Parameters
    ----------
    model : Model
        Linear and time-invariant (``model.is_linear``).
    parameters : numpy.ndarray, shape (np,)
    state : numpy.ndarray, shape (nx,)
    inputs : numpy.ndarray, shape (nu,)
    duration : float

    Returns
    -------
    numpy.ndarray, shape (nx,)
    """
    nodes = propagate_piecewise(model, parameters, state, np.array([duration]),
                                np.asarray(inputs, dtype=float).reshape(-1, 1))
    return np.asarray(nodes[:, -1])


def _exact_applies(solution: Solution) -> bool:
    model = solution.model
    lagrange = any(isinstance(c, Lagrange) for _, c in solution.problem.cost.terms())
    return (model.is_linear and not model.time_dependent and not lagrange
            and solution.input_points is None
            and not any(s.input_laws for s in solution.problem.stages))


def propagate_exact(solution: Solution) -> np.ndarray | None:
    """The states at the nodes of ``solution`` propagated exactly from its initial state under
    its piecewise-constant inputs (matrix exponential, numpy), or None where exact propagation
    does not apply (a nonlinear or time-dependent model, a running cost, inputs that follow a
    law, polynomial inputs).

    Parameters
    ----------
    solution : Solution

    Returns
    -------
    numpy.ndarray, shape (nx, K + 1), or None
    """
    if not _exact_applies(solution):
        return None
    return propagate_piecewise(solution.model, solution.parameters, solution.states[:, 0],
                               solution.interval_durations, solution.inputs)


def propagate_piecewise(model: Any, parameters: np.ndarray, initial_state: np.ndarray,
                        durations: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """States at the arc ends of a linear, time-invariant ``model`` under piecewise-constant
    inputs, by the matrix exponential (one per distinct arc length).

    Parameters
    ----------
    model : Model
        Linear and time-invariant (``model.is_linear``).
    parameters : numpy.ndarray, shape (np,)
    initial_state : numpy.ndarray, shape (nx,)
    durations : numpy.ndarray, shape (K,)
        Arc lengths (s), >= 0.
    inputs : numpy.ndarray, shape (nu, K)

    Returns
    -------
    numpy.ndarray, shape (nx, K + 1)
    """
    a, b, c = _matrices(model, parameters)
    nx, nu = a.shape[0], b.shape[1]
    n = nx + nu + 1
    joint = np.zeros((n, n))
    joint[:nx, :nx], joint[:nx, nx:nx + nu], joint[:nx, -1] = a, b, c
    x = np.array(initial_state, dtype=float)
    out = [x]
    cache: dict[float, np.ndarray] = {}
    for h, u in zip(np.asarray(durations, dtype=float), np.asarray(inputs, dtype=float).T,
                    strict=True):
        h = max(float(h), 0.0)
        if h not in cache:
            cache[h] = expm(h * joint)
        e = cache[h]
        x = e[:nx, :nx] @ x + e[:nx, nx:nx + nu] @ u + e[:nx, -1]
        out.append(x)
    return np.array(out).T


def dense_costates(solution: Solution, points: int = 8,
                   propagator: str = "auto") -> DenseCostates:
    """States and costates at ``points + 1`` evenly spaced times in every interval.

    Parameters
    ----------
    solution : Solution
        A solution of a multiple-shooting transcription (costates at the interval ends).
    points : int
        Sub-intervals per control interval (>= 1).
    propagator : {"auto", "exact", "cvodes"}
        The matrix exponential (where :func:`propagate_exact` applies) or CVODES; ``"auto"``
        takes the exponential where it applies.

    Returns
    -------
    DenseCostates
    """
    t = solution.time
    tau = np.linspace(0.0, 1.0, points + 1)
    times = t[:-1, None] + np.diff(t)[:, None] * tau[None, :]
    require_choice("propagator", propagator, ("auto", "exact", "cvodes"))
    if propagator == "exact" or (propagator == "auto" and _exact_applies(solution)):
        states, costates = _dense_exact(solution, points)
    else:
        states, costates = _dense_cvodes(solution, points)
    return DenseCostates(times, states, costates, np.array(solution.inputs, dtype=float))


def _dense_exact(solution: Solution, points: int) -> tuple[np.ndarray, np.ndarray]:
    a, b, c = _matrices(solution.model, solution.parameters)
    nx, nu = a.shape[0], b.shape[1]
    n = 2 * nx + nu + 1
    joint = np.zeros((n, n))
    joint[:nx, :nx] = a
    joint[:nx, 2 * nx:2 * nx + nu] = b
    joint[:nx, -1] = c
    joint[nx:2 * nx, nx:2 * nx] = -a.T
    K = solution.inputs.shape[1]
    states = np.empty((nx, K, points + 1))
    costates = np.empty((nx, K, points + 1))
    z = np.vstack([solution.states[:, 1:], solution.costates, solution.inputs, np.ones((1, K))])
    steps = solution.interval_durations / points
    states[:, :, points], costates[:, :, points] = z[:nx], z[nx:2 * nx]
    # Intervals of equal length (every interval of a stage) share one exponential.
    unique, which = np.unique(np.round(steps, 15), return_inverse=True)
    backward = [expm(-max(float(s), 0.0) * joint) for s in unique]
    for j in range(points - 1, -1, -1):
        for i, e in enumerate(backward):
            columns = which == i
            z[:, columns] = e @ z[:, columns]
        states[:, :, j], costates[:, :, j] = z[:nx], z[nx:2 * nx]
    return states, costates


def cost_key(problem: Problem) -> tuple[Any, ...]:
    """A problem's model and cost terms (the objects themselves, which a key then keeps
    alive), for memos of functions built from them.

    Parameters
    ----------
    problem : Problem
    """
    return (problem.model, tuple((w, type(c).__name__, getattr(c, "expression", None))
                                 for w, c in problem.cost.terms()))


def hamiltonian_cost(problem: Problem) -> tuple[ca.SX, float]:
    """The running cost ``L`` (the weighted sum of the Lagrange terms, SX) and the weight
    ``w`` of the minimum-time terms in the Hamiltonian ``H = w + L + lambda^T f``.

    Parameters
    ----------
    problem : Problem
    """
    terms = problem.cost.terms()
    running = [w * ca.SX(c.expression) for w, c in terms if isinstance(c, Lagrange)]
    L = sum(running[1:], running[0]) if running else ca.SX(0)
    return L, float(sum(weight for weight, c in terms if isinstance(c, MinimumTime)))


#: Adjoint integrators by model, cost, input laws of the stage and sample points.
_INTEGRATORS: Memo[ca.Function] = Memo("adjoint.integrators", 64)


def _adjoint_integrator(solution: Solution, stage: int, points: int) -> ca.Function:
    problem = solution.problem
    laws = problem.stages[stage].input_laws
    key = (cost_key(problem), tuple(sorted(laws.items(), key=lambda item: item[0])), points)
    return _INTEGRATORS.get_or_make(key, lambda: _make_integrator(problem, stage, points))


def _make_integrator(problem: Problem, stage: int, points: int) -> ca.Function:
    model = problem.model
    applied = problem.applied_inputs(stage)
    L, w = hamiltonian_cost(problem)
    x, u, p, t = model.x, model.u, model.p, model.t
    lam = ca.SX.sym("lam", model.nx)
    h, t_end, tau = ca.SX.sym("h"), ca.SX.sym("t_end"), ca.SX.sym("tau")
    f = ca.substitute(ca.SX(model.rhs), u, applied)
    running_applied = ca.substitute(ca.SX(L), u, applied)
    hamiltonian = w + running_applied + ca.dot(lam, f)
    dynamics = ca.vertcat(f, -ca.gradient(hamiltonian, x))
    now = t_end - tau * h
    dynamics = ca.substitute(dynamics, t, now)
    dae = {"x": ca.vertcat(x, lam), "p": ca.vertcat(u, p, h, t_end), "t": tau, "ode": -h * dynamics}
    grid = list(np.linspace(0.0, 1.0, points + 1)[1:])
    return ca.integrator("adjoint", "cvodes", dae, 0.0, grid,
                         {"abstol": 1e-13, "reltol": 1e-13, "max_num_steps": 100000})


def _dense_cvodes(solution: Solution, points: int) -> tuple[np.ndarray, np.ndarray]:
    model = solution.model
    nx = model.nx
    K = solution.inputs.shape[1]
    states = np.empty((nx, K, points + 1))
    costates = np.empty((nx, K, points + 1))
    t = solution.time
    first = np.concatenate([[0], np.cumsum(solution.intervals)])
    for s in range(len(solution.problem.stages)):
        k0, k1 = int(first[s]), int(first[s + 1])
        n = k1 - k0
        if n == 0:
            continue
        integrator = _adjoint_integrator(solution, s, points).map(n)
        z0 = np.vstack([solution.states[:, k0 + 1:k1 + 1], solution.costates[:, k0:k1]])
        params = np.vstack([solution.inputs[:, k0:k1],
                            np.repeat(solution.parameters[:, None], n, axis=1),
                            np.diff(t)[None, k0:k1], t[None, k0 + 1:k1 + 1]])
        out = np.asarray(integrator(x0=z0, p=params)["xf"], dtype=float)
        # out: (2 nx, n * points), interval by interval, tau = 1/m ... 1 (backward in time).
        out = out.reshape(2 * nx, n, points)
        states[:, k0:k1, points] = z0[:nx]
        costates[:, k0:k1, points] = z0[nx:]
        for j in range(points):
            states[:, k0:k1, points - 1 - j] = out[:nx, :, j]
            costates[:, k0:k1, points - 1 - j] = out[nx:, :, j]
    return states, costates
