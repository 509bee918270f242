"""The certificate of a refined solution: the boundary conditions by re-simulation, and the
minimum principle (switching function, Hamiltonian, adjoint equation and jump conditions) at
dense points of the whole horizon (:func:`certify`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from crane_ocp.adjoint import (
    DenseCostates,
    cost_key,
    dense_costates,
    hamiltonian_cost,
    propagate_exact,
)
from crane_ocp.memo import Memo
from crane_ocp.problem import MinimumTime, Problem
from crane_ocp.solution import Solution
from crane_ocp.structure.detection import (
    FIXED,
    INTERIOR,
    LOWER,
    UPPER,
    Structure,
    bound_scale,
    rate_state,
)

__all__ = ["Certificate", "certify", "hamiltonian_parts", "switch_time_errors",
           "FUNCTION_CACHE_SIZE"]

@dataclass(frozen=True)
class Certificate:
    """Independent checks of a refined solution: the boundary conditions by re-simulation and
    the minimum principle at ``dense_points + 1`` points of every interval (the costate
    between the nodes integrated backward from every interval's end,
    :func:`crane_ocp.adjoint.dense_costates`). Residuals are relative; 0 is exact.

    Attributes
    ----------
    terminal_error : float
        Largest deviation of the prescribed final states (each relative to its
        :meth:`~crane_ocp.problem.Problem.nominal` magnitude) and of the final constraints
        (absolute) after re-simulating the refined input from the initial state: matrix
        exponential for a linear, time-invariant model, else CVODES at 1e-14.
    switching_residual : float
        Largest ``|sigma_j|`` at the switching times of input ``j``, relative to
        ``max |sigma_j|``.
    sign_violation : float
        Largest ``sigma_j`` of the wrong sign on a bound arc at the dense points (``sigma_j
        <= 0`` on an upper bound, ``>= 0`` on a lower one: the bound minimises ``H``),
        relative to ``max |sigma_j|``; a missing arc shows here.
    hamiltonian_spread : float
        ``max |H| / w_T`` with ``H = w_T + L + lambda^T f`` at the dense points of bound arcs
        away from active state bounds (a free final time wants H = 0); NaN (not checked)
        without a minimum-time term or when duration sums fix or bound the total time.
    switching_function : numpy.ndarray, shape (nu, n_intervals)
        ``sigma_j`` at the end of every interval.
    singular_residual : float
        Largest ``|sigma_j|`` at the dense points of arcs where input ``j`` is strictly inside
        its bounds and no state or path constraint holds it, relative to
        ``sum_i |lambda_i| |df_i/du_j|`` (its size without cancellation): a singular arc
        wants 0, so an unresolved interior arc fails here.
    adjoint_residual : float
        At every inner node, ``|lambda_(k-1) - lambda(t_k+) - mu_k|`` relative to
        ``max |lambda|``: the NLP's costate before the node against the adjoint integrated
        back from the next one, corrected by the node's state-bound multiplier ``mu_k`` (the
        jump conditions at the ends of state-constrained arcs). Nodes next to a stage with
        path constraints are left out.
    multiplier_sign_violation : float
        Largest multiplier of a held state bound with the wrong sign (pulling the state
        instead of holding it back) on state-constrained arcs and their junctions, relative
        to ``max |lambda|``. Nodes at one instant (a touch point, an empty boundary arc)
        count as one with the sum of their multipliers, and so do the entry and exit of a
        boundary arc of a bound of order 2. Needs ``parent`` of :func:`certify`, else 0.
    dense_points : int
        Sub-intervals per control interval at which the conditions were checked.
    state_violation : float
        Largest excess over a state bound of order 2 of the unrefined problem
        (:func:`~crane_ocp.structure.detection.rate_state`, e.g. a sway limit) at the dense
        points of the re-integrated states, relative to
        :func:`~crane_ocp.structure.detection.bound_scale` (such a state can pass its bound
        between two nodes on it; one of order 1 is monotone there). Needs ``parent`` of
        :func:`certify`, else 0.
    """

    terminal_error: float
    switching_residual: float
    sign_violation: float
    hamiltonian_spread: float
    switching_function: np.ndarray = field(repr=False)
    singular_residual: float = 0.0
    adjoint_residual: float = 0.0
    multiplier_sign_violation: float = 0.0
    dense_points: int = 0
    state_violation: float = 0.0

    def passed(self, terminal: float = 1e-10, switching: float = 1e-6) -> bool:
        """True when all checks hold to the given tolerances.

        Parameters
        ----------
        terminal : float
            Largest admissible terminal-condition error of the re-simulation (relative to
            each state's nominal magnitude), and state-bound excess between the nodes
            (:attr:`state_violation`).
        switching : float
            Largest admissible switching-function residual, sign violation, singular-arc
            residual, Hamiltonian spread, adjoint residual and multiplier sign violation
            (relative). A NaN figure is a check that does not apply.
        """
        return not self.failures(terminal, switching)

    def failures(self, terminal: float = 1e-10, switching: float = 1e-6) -> list[str]:
        """The checks that fail, each with its figure (empty when :meth:`passed`).

        Parameters
        ----------
        terminal, switching : float
            See :meth:`passed`.
        """
        checks = [("terminal_error", self.terminal_error, terminal),
                  ("state_violation", self.state_violation, terminal),
                  ("switching_residual", self.switching_residual, switching),
                  ("sign_violation", self.sign_violation, switching),
                  ("singular_residual", self.singular_residual, switching),
                  ("hamiltonian_spread", self.hamiltonian_spread, switching),
                  ("adjoint_residual", self.adjoint_residual, switching),
                  ("multiplier_sign_violation", self.multiplier_sign_violation, switching)]
        # NaN is "does not apply" for the Hamiltonian spread only (a fixed or bounded total
        # time); any other figure that is not a number fails.
        return [f"{name} {value:.3g} > {limit:.3g}" for name, value, limit in checks
                if not value <= limit
                and not (name == "hamiltonian_spread" and math.isnan(value))]



def certify(solution: Solution, structure: Structure, *, parent: Problem | None = None,
            dense_points: int = 8) -> Certificate:
    """Check a one-stage-per-arc solution against its boundary conditions and the minimum
    principle on the whole horizon (see :class:`Certificate`).

    Parameters
    ----------
    solution : Solution
        A refined solution with one stage per arc.
    structure : Structure
        Its arcs.
    parent : Problem, optional
        The problem that was refined (its state bounds tell which bound a state-constrained
        arc holds, for :attr:`Certificate.multiplier_sign_violation`).
    dense_points : int
        Sub-intervals of every control interval at which the minimum principle is checked.
    """
    problem, model = solution.problem, solution.model
    # 1. Terminal conditions by independent re-simulation from the initial state: exact
    # propagation where it applies, else CVODES (inputs that follow a law applied as it).
    exact = propagate_exact(solution)
    if exact is not None:
        xf = exact[:, -1]
    else:
        xf = solution.resimulate(points_per_interval=2, abstol=1e-14,
                                 reltol=1e-14).final_state
    errors = [max(lo - xf[model.state_index(n)], xf[model.state_index(n)] - hi, 0.0)
              / problem.nominal(n) for n, (lo, hi) in problem.final_bounds().items()]
    for c in problem.final_constraints:
        value = ca.Function("c", [model.x, model.p], [ca.SX(c)])(xf, solution.parameters)
        errors.append(float(np.max(np.abs(np.asarray(value)))))
    terminal = max(errors, default=0.0)
    # 2. Switching function sigma_j = dL/du_j + lambda^T df/du_j and the Hamiltonian
    # H = w_T + L + lambda^T f (w_T: weight of the minimum-time term) at dense points.
    dense = dense_costates(solution, dense_points)
    m = dense_points
    sigma_d, natural_d, hamiltonian_d = hamiltonian_parts(solution, dense)
    if not (np.all(np.isfinite(sigma_d)) and np.all(np.isfinite(hamiltonian_d))):
        # A propagation that failed must not pass as a clean certificate (max() and the
        # comparisons below would drop NaN).
        inf = math.inf
        return Certificate(float(terminal), inf, inf, inf, sigma_d[:, :, m], inf, inf, inf,
                           dense_points)
    sigma = sigma_d[:, :, m]  # at the interval ends, where the NLP gives the costate
    time_weight = sum(w for w, c in problem.cost.terms() if isinstance(c, MinimumTime))
    # Arcs of (numerically) zero length carry no information; a switch across them is a
    # switch between their neighbours.
    durations = np.asarray(solution.stage_durations)
    live = durations > 1e-9 * max(solution.final_time, 1.0)
    interval_stage = solution.interval_stage
    live_interval = live[interval_stage]
    last_of_stage = np.r_[interval_stage[1:] != interval_stage[:-1], True]
    next_live = [next((i for i in range(s + 1, len(live)) if live[i]), None)
                 for s in range(len(live))]
    levels = np.array([structure.arcs[s].levels for s in interval_stage]).T  # (nu, K)
    held = np.array([bool(structure.arcs[s].held_states) for s in interval_stage])
    switching, wrong_sign, singular = 0.0, 0.0, 0.0
    for j in range(model.nu):
        scale = float(np.max(np.abs(sigma_d[j][live_interval]), initial=0.0)) or 1.0
        size = float(np.max(natural_d[j][live_interval], initial=0.0)) or 1.0
        on = live_interval
        upper = on & (levels[j] == UPPER)
        lower = on & (levels[j] == LOWER)
        wrong_sign = max(wrong_sign,
                         float(np.max(sigma_d[j][upper], initial=0.0)) / scale,
                         float(np.max(-sigma_d[j][lower], initial=0.0)) / scale)
        free = on & (levels[j] == INTERIOR) & ~held
        singular = max(singular, float(np.max(np.abs(sigma_d[j][free]), initial=0.0)) / size)
        # The minimum principle fixes sigma = 0 where the input jumps between its bounds;
        # junctions with interior (e.g. state-constrained) arcs are exempt.
        for k in np.flatnonzero(last_of_stage & on):
            n = next_live[interval_stage[k]]
            if n is not None and {levels[j, k], structure.arcs[n].levels[j]} == {UPPER, LOWER}:
                switching = max(switching, abs(sigma[j, k]) / scale)
    # 3. H = 0 on bound arcs away from active state bounds (where the costate may jump).
    active_state = _active_state_bounds(solution)
    bound_arc = np.array([all(lv in (UPPER, LOWER, FIXED) for lv in structure.arcs[s].levels)
                          for s in interval_stage])
    quiet = live_interval & bound_arc & ~active_state[1:] & ~active_state[:-1]
    # H vanishes for a free final time; a fixed or bounded total (duration sums) only makes
    # it constant, and then the check does not apply.
    spread = (float(np.max(np.abs(hamiltonian_d[quiet]), initial=0.0)) / time_weight
              if time_weight > 0 and not _binding_sums(solution) else math.nan)
    # 4. Adjoint equation and jump conditions at the inner nodes.
    adjoint, multiplier_sign = _adjoint_checks(solution, structure, dense, parent)
    return Certificate(float(terminal), float(switching), float(max(wrong_sign, 0.0)),
                       spread, sigma, float(singular), adjoint, multiplier_sign, dense_points,
                       _state_violation(solution, structure, dense, parent))


def _state_violation(solution: Solution, structure: Structure, dense: DenseCostates,
                     parent: Problem | None) -> float:
    """:attr:`Certificate.state_violation` at the dense points of ``dense``."""
    if parent is None:
        return 0.0
    model = solution.model
    worst = 0.0
    for s, arc in enumerate(structure.arcs):
        intervals = solution.interval_stage == s
        for name, (lo, hi) in parent.stages[arc.stage].state_bounds.items():
            if rate_state(model, name) is None or not np.any(intervals):
                continue
            x = dense.states[model.state_index(name)][intervals]
            excess = max(float(np.max(x - hi)), float(np.max(lo - x)), 0.0)
            worst = max(worst, excess / bound_scale(lo, hi))
    return worst


def _binding_sums(solution: Solution, tolerance: float = 1e-9) -> bool:
    """True when some duration sum of ``solution`` sits on one of its bounds."""
    durations = np.asarray(solution.stage_durations)
    for total in solution.problem.duration_sums:
        members = list(total.stages) if total.stages is not None else range(len(durations))
        value = float(np.sum(durations[list(members)]))
        margin = tolerance * max(1.0, abs(value))
        if abs(value - total.lower) <= margin or abs(value - total.upper) <= margin:
            return True
    return False


#: Most entries of the memo of Hamiltonian functions.
FUNCTION_CACHE_SIZE = 256
#: ``(sigma, size, H)`` functions by :func:`~crane_ocp.adjoint.cost_key` (model and cost).
_PARTS: Memo[ca.Function] = Memo("structure.hamiltonian_parts", FUNCTION_CACHE_SIZE)


def _parts_function(problem: Problem) -> ca.Function:
    model = problem.model
    L, w = hamiltonian_cost(problem)
    lam = ca.SX.sym("lam", model.nx)
    jac = ca.jacobian(model.rhs, model.u)
    dldu = ca.jacobian(L, model.u).T
    return ca.Function("hamiltonian_parts", [model.t, model.x, model.u, model.p, lam], [
        ca.mtimes(jac.T, lam) + dldu, ca.mtimes(ca.fabs(jac).T, ca.fabs(lam)) + ca.fabs(dldu),
        w + L + ca.dot(lam, model.rhs)])


def hamiltonian_parts(solution: Solution, dense: DenseCostates
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sigma`` (nu, K, m + 1), its cancellation-free size (nu, K, m + 1) and ``H``
    (K, m + 1) at the dense points, in one mapped evaluation.

    Parameters
    ----------
    solution : Solution
        A solution with costates at the interval ends.
    dense : DenseCostates
        Its :func:`~crane_ocp.adjoint.dense_costates`.
    """
    problem, model = solution.problem, solution.model
    parts = _PARTS.get_or_make(cost_key(problem), lambda: _parts_function(problem))
    nx, K, m1 = dense.states.shape
    n = K * m1
    u = np.repeat(dense.inputs, m1, axis=1)
    out = parts.map(n)(dense.times.reshape(1, n), dense.states.reshape(nx, n), u,
                       np.repeat(solution.parameters[:, None], n, axis=1),
                       dense.costates.reshape(nx, n))
    sigma, natural, hamiltonian = (np.asarray(v, dtype=float) for v in out)
    nu = model.nu
    return (sigma.reshape(nu, K, m1), natural.reshape(nu, K, m1),
            hamiltonian.reshape(K, m1))


def _adjoint_checks(solution: Solution, structure: Structure, dense: DenseCostates,
                    parent: Problem | None) -> tuple[float, float]:
    """(adjoint residual, multiplier sign violation), both relative to ``max |lambda|``."""
    model = solution.model
    lam = solution.costates
    mu = solution.state_multipliers
    scale = float(np.max(np.abs(lam), initial=0.0)) or 1.0
    if mu is None:  # a solution without state-bound multipliers: no jumps allowed
        mu = np.zeros((model.nx, lam.shape[1] + 1))
    stage_of = solution.interval_stage
    with_path = np.array([bool(solution.problem.stages[s].path_constraints) for s in stage_of])
    # lambda_(k-1) - lambda(t_k+) - mu_k at the inner nodes k, away from path constraints.
    gaps = np.abs(lam[:, :-1] - dense.costates[:, 1:, 0] - mu[:, 1:lam.shape[1]])
    kept = ~(with_path[1:] | with_path[:-1])
    residual = float(np.max(gaps[:, kept], initial=0.0)) / scale
    sign = 0.0
    if parent is not None:
        first = np.concatenate([[0], np.cumsum(solution.intervals)])
        instant = 1e-9 * max(solution.final_time, 1.0)
        # Nodes at one instant (the ends of arcs of zero length): the NLP may split a jump
        # between them as it likes; their sum is the multiplier of the jump at that instant.
        group = np.concatenate([[0], np.cumsum(np.diff(solution.time) > instant)])
        summed = np.zeros((int(group[-1]) + 1, model.nx))
        np.add.at(summed, group, mu[:, :group.size].T)
        summed = summed.T
        arcs = structure.arcs
        for s, arc in enumerate(arcs):
            bounds = parent.stages[arc.stage].state_bounds
            for name, value in arc.held_states:
                lo, hi = bounds.get(name, (-math.inf, math.inf))
                near = 1e-9 * bound_scale(lo, hi)
                on_upper, on_lower = abs(value - hi) <= near, abs(value - lo) <= near
                if on_upper == on_lower:  # held at a value that is not (only) one bound
                    continue
                i = model.state_index(name)
                values = summed[i, np.unique(group[first[s]:first[s + 1] + 1])]
                if rate_state(model, name) in dict(arc.held_states):
                    if arc.duration <= instant and s + 1 < len(arcs) and \
                            arcs[s + 1].held_states == arc.held_states:
                        continue  # the entry of a boundary arc: checked with it
                    if arc.duration > instant:
                        # A boundary arc of a bound of order 2 holds the bound from its entry
                        # to its exit, where its multipliers sit and trade against each other
                        # (the input keeps the state there between them): their sum counts.
                        values = np.array([np.sum(values)])
                # > 0 holds a state at its upper bound, < 0 at its lower bound.
                wrong = -values if on_upper else values
                sign = max(sign, float(np.max(wrong, initial=0.0)) / scale)
    return residual, sign


def _active_state_bounds(solution: Solution, tolerance: float = 1e-7) -> np.ndarray:
    """True at nodes where some state bound or path constraint is (nearly) active, where the
    costate may jump and H = 1 + lambda^T f need not hold pointwise."""
    model = solution.model
    nodes = solution.states.shape[1]
    active = np.zeros(nodes, dtype=bool)
    first = np.concatenate([[0], np.cumsum(solution.intervals)])
    for s, stage in enumerate(solution.problem.stages):
        span = slice(first[s], first[s + 1] + 1)
        for name, (lo, hi) in stage.state_bounds.items():
            x = solution.states[model.state_index(name), span]
            scale = tolerance * bound_scale(lo, hi)
            active[span] |= (np.abs(x - lo) < scale) | (np.abs(x - hi) < scale)
        if stage.path_constraints:
            active[span] = True
    return active


def switch_time_errors(found: Sequence[float], reference: Sequence[float]) -> np.ndarray:
    """Absolute differences of two switch-time lists of equal length (s); inf if they differ
    in length.

    Parameters
    ----------
    found, reference : sequence of float
        Switching times (s).
    """
    if len(found) != len(reference):
        return np.array([math.inf])
    return np.abs(np.asarray(found, float) - np.asarray(reference, float))
