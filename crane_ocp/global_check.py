"""An independent global check of the linear minimum-time problems, without IPOPT.

On the linear pendulum (1) the minimum time is a convex feasibility question in the duration
``T``: for a fixed ``T`` and a uniform grid of ``n`` piecewise-constant accelerations, the
states at the nodes are linear in the inputs (exact sin/cos propagation, written here in
numpy), so whether the target can be reached under the input and speed bounds is a linear
program, solved by HiGHS (``casadi.conic``). Reachability only grows with ``T`` (the load can
wait at rest, or ride at full speed without sway), so bisection on ``T`` gives the grid's
minimum time ``T_n``: an *upper bound* of the continuous optimum (every grid control is
admissible), within ``O(h^2)`` of it.

The LP's vertex solution at ``T_n`` is bang-bang with a few partial intervals; its arcs (with
the partial intervals split into the two neighbouring levels, cruise arcs on the speed limit
kept) start a Newton iteration on the optimality (KKT) conditions of the switching-time
problem, minimise ``sum(tau)`` subject to the terminal conditions and cruise entries at the
speed limit, with exact derivatives of the same closed-form propagation. The polished time is
the independent optimum (:func:`independent_optimum`) that :func:`global_check` compares a
result with.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.checks import move_scales
from crane_ocp.errors import InvalidParameterError, ValidityError
from crane_ocp.memo import Memo
from crane_ocp.patterns import periodic_notches

__all__ = ["LinearMove", "grid_minimum_time", "IndependentOptimum", "independent_optimum",
           "polished_optimum", "structure_arcs", "notched_arcs", "LowerBound", "dual_lower_bound",
           "global_check"]


@dataclass(frozen=True)
class LinearMove:
    """A minimum-time problem of the linear pendulum (SI units), from rest or a given state.

    Attributes
    ----------
    rope_length, gravity : float
        l (m), g (m/s^2).
    input_bounds : (float, float)
        Trolley acceleration bounds (m/s^2).
    speed_bounds : (float, float)
        Trolley speed bounds (m/s).
    target : (float or None, float, float, float)
        Final ``[position, speed, sway_angle, sway_rate]``; the position may be free.
    start : (float, float, float, float)
        Initial ``[position, speed, sway_angle, sway_rate]`` (default rest at 0).
    """

    rope_length: float
    gravity: float
    input_bounds: tuple[float, float]
    speed_bounds: tuple[float, float]
    target: tuple[float | None, float, float, float]
    start: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    #: The pendulum's state names, in the order of :attr:`start` and :attr:`target`.
    STATES = ("position", "speed", "sway_angle", "sway_rate")

    def posed(self, initial_state: Mapping[str, float]) -> LinearMove:
        """This move from ``initial_state`` (by the names of :attr:`STATES`, SI units; the
        others keep their :attr:`start` values).

        Parameters
        ----------
        initial_state : mapping of str to float
            The measured state.
        """
        unknown = set(initial_state) - set(self.STATES)
        if unknown:
            raise InvalidParameterError("initial_state", "names states of the pendulum "
                                        f"{self.STATES}", sorted(unknown))
        start = tuple(float(initial_state.get(name, value))
                      for name, value in zip(self.STATES, self.start, strict=True))
        return dataclasses.replace(self, start=start)  # type: ignore[arg-type]

    @classmethod
    def transfer(cls, distance: float, rope_length: float, max_speed: float,
                 max_acceleration: float, gravity: float = 9.81) -> LinearMove:
        """Rest at 0 to rest at ``distance`` without sway, ``|u| <= a``, ``|v| <= vmax``.

        Parameters
        ----------
        distance, rope_length : float
            Move length D and rope length l (m).
        max_speed, max_acceleration : float
            vmax (m/s) and a_max (m/s^2).
        gravity : float
            g (m/s^2).
        """
        return cls(rope_length, gravity, (-max_acceleration, max_acceleration),
                   (-max_speed, max_speed), (distance, 0.0, 0.0, 0.0))

    @classmethod
    def acceleration(cls, rope_length: float, max_speed: float, max_acceleration: float,
                     mode: str = "bang-bang", gravity: float = 9.81) -> LinearMove:
        """Hong's problem: from rest to ``vmax`` without sway, ``0 <= v <= vmax``.

        Parameters
        ----------
        rope_length, max_speed, max_acceleration : float
            l (m), vmax (m/s) and a_max (m/s^2).
        mode : {"bang-bang", "bang-off-bang"}
            ``-a_max <= u`` (bang-bang) or ``0 <= u`` (bang-off-bang).
        gravity : float
            g (m/s^2).
        """
        lower = -max_acceleration if mode == "bang-bang" else 0.0
        return cls(rope_length, gravity, (lower, max_acceleration), (0.0, max_speed),
                   (None, max_speed, 0.0, 0.0))

    @property
    def omega(self) -> float:
        return math.sqrt(self.gravity / self.rope_length)

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    @property
    def amax(self) -> float:
        return max(abs(self.input_bounds[0]), abs(self.input_bounds[1]))

    @property
    def vmax(self) -> float:
        return max(abs(self.speed_bounds[0]), abs(self.speed_bounds[1]))

    @property
    def objective(self) -> int:
        """The final state maximised by the LP: the position (transfer) or speed."""
        return 0 if self.target[0] is not None else 1

    @property
    def goal(self) -> float:
        return float(self.target[self.objective])  # type: ignore[arg-type]

    def scales(self) -> np.ndarray:
        """Scales of [position, speed, sway angle, sway rate] (m, m/s, rad, rad/s): the
        move's natural magnitudes (:func:`~crane_ocp.checks.move_scales`)."""
        scales = move_scales(rope_length=self.rope_length, gravity=self.gravity,
                             max_speed=self.vmax, max_acceleration=self.amax,
                             distance=self.target[0])
        return np.array([scales[k] for k in ("position_m", "speed_m_s", "sway_angle_rad",
                                             "sway_rate_rad_s")])

    def lower_time(self) -> float:
        """The trolley-alone minimum time (s) from :attr:`start`: a lower bound of every
        move's duration (the double integrator's bang-bang, or bang-cruise-bang, optimum; a
        trolley too fast to stop before the target brakes past it and comes back)."""
        a, v = self.amax, self.vmax
        x0, v0 = float(self.start[0]), float(self.start[1])
        if self.target[0] is None:
            return abs(float(self.target[1]) - v0) / a
        to_go = float(self.target[0]) - x0
        along = v0 * (math.copysign(1.0, to_go) if to_go else math.copysign(1.0, v0))
        to_go = abs(to_go)
        if along > 0.0 and along * along > 2.0 * a * to_go:  # brake past the target, return
            return along / a + LinearMove.transfer(
                along * along / (2.0 * a) - to_go, self.rope_length, v, a).lower_time()
        peak = math.sqrt(along * along / 2.0 + a * to_go)
        if peak <= v:
            return (2.0 * peak - along) / a
        return ((v - along) / a + v / a
                + (to_go - (v * v - along * along) / (2.0 * a) - v * v / (2.0 * a)) / v)


def _transition(h: float, w: float, g: float) -> tuple[np.ndarray, np.ndarray]:
    """``x(h) = Phi x + Gamma u`` for [position, speed, phi, phi'] and constant u."""
    c, s = math.cos(w * h), math.sin(w * h)
    phi = np.array([[1.0, h, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, c, s / w],
                    [0.0, 0.0, -w * s, c]])
    gamma = np.array([h * h / 2.0, h, -(1.0 - c) / g, -w * s / g])
    return phi, gamma


#: Simplex iterations of one LP of the bisection (HiGHS). Near the minimum time from a moving
#: state the LP's feasible set shrinks to a point, where the simplex can stall; past this
#: count the LP counts as not reaching the target (so the bracket stays an upper bound), and
#: the count, unlike a time limit, gives the same answer on every machine.
LP_ITERATION_LIMIT = 20000


#: Most LP solvers (and their triplets) kept, by grid intervals.
LP_CACHE_SIZE = 16
_LP: Memo[tuple[Any, tuple[list[int], list[int]]]] = Memo("global_check.lp", LP_CACHE_SIZE)


def _lp_solver(n: int) -> tuple[Any, tuple[list[int], list[int]]]:
    """HiGHS for the LP of ``n`` intervals, and the (rows, columns) of its constraint
    matrix: per interval ``k`` and state ``i``, ``x_(k+1,i)``, then ``x_(k,j)`` for every
    state ``j``, then ``u_k``."""
    def make() -> tuple[Any, tuple[list[int], list[int]]]:
        nv = n + 4 * (n + 1)
        k, i = np.repeat(np.arange(n), 4), np.tile(np.arange(4), n)
        rows = np.repeat(4 * k + i, 6).tolist()
        cols = np.column_stack([n + 4 * (k + 1) + i, n + 4 * k[:, None] + np.arange(4),
                                k]).ravel().tolist()
        sparsity = ca.Sparsity.triplet(4 * n, nv, rows, cols)
        solver = ca.conic("global_check_lp", "highs",
                          {"a": sparsity, "h": ca.Sparsity(nv, nv)},
                          {"highs": {"output_flag": False,
                                     "simplex_iteration_limit": LP_ITERATION_LIMIT},
                           "error_on_fail": False})
        return solver, (rows, cols)

    return _LP.get_or_make(n, make)


def _reach(move: LinearMove, duration: float, n: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Largest reachable objective (position or speed, SI) in ``duration`` s on ``n``
    intervals, with the inputs (m/s^2) and node states of the maximiser (scaled LP)."""
    solver, triplets = _lp_solver(n)
    scale = move.scales()
    amax = move.amax
    phi, gamma = _transition(duration / n, move.omega, move.gravity)
    phi_s = phi * scale[None, :] / scale[:, None]
    gamma_s = gamma * amax / scale
    nv = n + 4 * (n + 1)
    # the triplets are ordered (per k, i): x_{k+1,i}: 1, x_{k,j}: -phi_ij, u_k: -gamma_i
    block = np.column_stack([np.ones(4), -phi_s, -gamma_s]).ravel()
    a = ca.DM.triplet(*triplets, ca.DM(np.tile(block, n)), 4 * n, nv)
    lbx, ubx = np.full(nv, -np.inf), np.full(nv, np.inf)
    lbx[:n] = move.input_bounds[0] / amax
    ubx[:n] = move.input_bounds[1] / amax
    lbx[n + 1::4] = move.speed_bounds[0] / scale[1]
    ubx[n + 1::4] = move.speed_bounds[1] / scale[1]
    lbx[n:n + 4] = ubx[n:n + 4] = np.asarray(move.start) / scale
    # From rest, reaching beyond the goal in T means reaching it exactly (scale the move
    # down), so the LP maximises the objective; from a moving or swinging state it does not
    # (a trolley too fast to stop before the target reaches beyond it, and must come back):
    # the goal is then an equality, and the LP a feasibility problem.
    moving = any(move.start[1:])
    for i, value in enumerate(move.target):
        if value is not None and (i != move.objective or moving):
            lbx[n + 4 * n + i] = ubx[n + 4 * n + i] = value / scale[i]
    cost = np.zeros(nv)
    cost[n + 4 * n + move.objective] = 0.0 if moving else -1.0
    out = solver(g=cost, a=a, lba=np.zeros(4 * n), uba=np.zeros(4 * n), lbx=lbx, ubx=ubx)
    if not solver.stats()["success"]:
        return -math.inf, np.zeros(n), np.zeros((4, n + 1))
    x = np.array(out["x"]).ravel()
    states = x[n:].reshape(n + 1, 4).T * scale[:, None]
    reached = float(states[move.objective, -1]) if moving else float(-out["cost"]) * scale[
        move.objective]
    return reached, x[:n] * amax, states


def _reaches(move: LinearMove, duration: float, n: int) -> bool:
    best = _reach(move, duration, n)[0]
    return best >= move.goal - 1e-9 * abs(move.scales()[move.objective])


def grid_minimum_time(move: LinearMove, n: int, relative_tolerance: float = 1e-10
                      ) -> tuple[float, np.ndarray, np.ndarray]:
    """The smallest ``T`` (s) at which an ``n``-interval grid reaches the target (bisection
    on LP feasibility), with the inputs (m/s^2) and node states of that grid solution.

    Parameters
    ----------
    move : LinearMove
    n : int
        Intervals of the uniform grid.
    relative_tolerance : float
        Bisection stops when the bracket is this small relative to T.

    Returns
    -------
    (float, numpy.ndarray, numpy.ndarray)
        ``T_n`` (an upper bound of the continuous minimum time), the inputs (n,) and the
        node states (4, n + 1).
    """
    lower = move.lower_time()
    upper = lower + move.period
    for _ in range(60):
        if _reaches(move, upper, n):
            break
        lower, upper = upper, 2.0 * upper
    else:
        raise InvalidParameterError("move", "no grid control reaches the target", move)
    while upper - lower > relative_tolerance * upper:
        middle = 0.5 * (lower + upper)
        if _reaches(move, middle, n):
            upper = middle
        else:
            lower = middle
    _, inputs, states = _reach(move, upper, n)
    return upper, inputs, states


# ----------------------------------------------------------------------------- polishing
def _arcs_from_grid(move: LinearMove, duration: float, inputs: np.ndarray,
                    states: np.ndarray) -> list[tuple[float, float, Any]]:
    """``(value m/s^2, duration s, cruise)`` arcs of an LP grid solution: intervals at a
    bound, cruises (zero input with the speed on a bound; ``cruise`` is ``"c+"`` or ``"c-"``
    for the upper or lower speed bound, else False), partial intervals split into their
    neighbours' levels."""
    n = inputs.size
    h = duration / n
    lo, hi = move.input_bounds
    amax, vmax = move.amax, move.vmax
    tol = 1e-7
    labels: list[tuple[str, float]] = []
    for k, u in enumerate(inputs):
        speeds = states[1, k:k + 2]
        on_bound = [b for b in move.speed_bounds
                    if b != 0.0 and np.all(np.abs(speeds - b) <= tol * vmax)]
        if abs(u) <= tol * amax and on_bound:
            labels.append(("c+" if on_bound[0] > 0 else "c-", 0.0))
        elif abs(u - hi) <= tol * amax:
            labels.append(("hi", hi))
        elif abs(u - lo) <= tol * amax:
            labels.append(("lo", lo))
        else:
            labels.append(("p", float(u)))
    pieces: list[tuple[float, float, Any]] = []  # (value, duration, cruise)
    for k, (label, u) in enumerate(labels):
        if label != "p":
            pieces.append((u, h, label.startswith("c") and label))
            continue
        before = next((lab for lab in reversed(labels[:k]) if lab[0] != "p"), None)
        after = next((lab for lab in labels[k + 1:] if lab[0] != "p"), None)
        first = before[1] if before is not None else (hi if u > 0.5 * (lo + hi) else lo)
        second = after[1] if after is not None else first
        first_cruise = before is not None and before[0].startswith("c") and before[0]
        second_cruise = after is not None and after[0].startswith("c") and after[0]
        if first == second and first_cruise == second_cruise:
            # a short arc of the other extreme inside the interval
            other = lo if abs(first - hi) < abs(first - lo) else hi
            f = (u - other) / (first - other) if first != other else 1.0
            f = min(max(f, 0.0), 1.0)
            pieces += [(first, 0.5 * f * h, first_cruise), (other, (1.0 - f) * h, False),
                       (first, 0.5 * f * h, first_cruise)]
        else:
            f = (u - second) / (first - second) if first != second else 0.5
            f = min(max(f, 0.0), 1.0)
            pieces += [(first, f * h, first_cruise), (second, (1.0 - f) * h, second_cruise)]
    # a partial interval the LP solved to within its own tolerance of a bound leaves a
    # sliver of the other extreme: no arc (the polish would start from a spurious switch)
    merged = _merged(_merged(pieces, 0.0), 1e-6 * h)
    return [(float(v), float(d), c or False) for v, d, c in merged]


def _merged(arcs: Sequence[Sequence[Any]], shortest: float) -> list[list[Any]]:
    """``(value, duration, cruise)`` arcs longer than ``shortest`` (s), neighbours of one
    value and cruise joined."""
    out: list[list[Any]] = []
    for value, length, cruise in arcs:
        if length <= shortest:
            continue
        if out and out[-1][0] == value and out[-1][2] == cruise:
            out[-1][1] += length
        else:
            out.append([value, length, cruise])
    return out


def _chain(taus: Any, values: Sequence[float], w: float, g: float,
           start: Sequence[float] = (0.0, 0.0, 0.0, 0.0)) -> list[Any]:
    """States after every arc (casadi SX or floats), exact propagation from ``start``."""
    x = list(start)
    out = []
    for tau, u in zip(taus, values, strict=True):
        c, s = ca.cos(w * tau), ca.sin(w * tau)
        steady = -u / g
        p0 = x[2] - steady
        x = [x[0] + x[1] * tau + 0.5 * u * tau * tau, x[1] + u * tau,
             steady + p0 * c + x[3] * s / w, -p0 * w * s + x[3] * c]
        out.append(x)
    return out


def _polish(move: LinearMove, arcs: list[tuple[float, float, Any]],
            touch: set[int] | None = None
            ) -> tuple[np.ndarray, list[tuple[float, float, Any]], float, bool, Any]:
    """Newton on the KKT conditions of ``min sum(tau)`` over the arcs; drops arcs that
    vanish, except cruise arcs, which stay as touch points of the speed bound (zero length,
    the speed on the bound there) while the bound's multiplier there has the sign of a bound
    that holds the speed back. ``touch`` lists cruise arcs that start as touch points.
    Returns durations, arcs, the scaled KKT residual, convergence and the terminal
    multipliers."""
    scale = move.scales()
    touch = set() if touch is None else set(touch)  # cruise arcs kept at zero length
    released: set[tuple[int, int]] = set()  # (arc count, index) of touches let go
    for _ in range(12):
        if not arcs:  # every arc vanished: nothing to polish
            return np.zeros(0), arcs, math.inf, False, np.zeros(0)
        values = [a[0] for a in arcs]
        m = len(arcs)
        tau = ca.SX.sym("tau", m)
        ends = _chain([tau[i] for i in range(m)], values, move.omega, move.gravity, move.start)
        cons = [(ends[-1][i] - move.target[i]) / scale[i] for i in range(4)
                if move.target[i] is not None]
        entry: dict[int, int] = {}  # cruise arc -> row of its entry constraint
        for i, (_, _, cruise) in enumerate(arcs):
            if cruise and i > 0:
                bound = move.speed_bounds[1] if cruise == "c+" else move.speed_bounds[0]
                entry[i] = len(cons)
                cons.append((ends[i - 1][1] - bound) / scale[1])
        for i in sorted(touch):
            cons.append(tau[i] / move.period)
        c = ca.vertcat(*cons)
        nc = c.numel()
        lam = ca.SX.sym("lam", nc)
        period = move.period
        lagrangian = ca.sum1(tau) / period + ca.dot(lam, c)
        grad = ca.gradient(lagrangian, tau)
        kkt = ca.vertcat(grad, c)
        z = ca.vertcat(tau, lam)
        function = ca.Function("kkt", [z], [kkt, ca.jacobian(kkt, z)])
        constraints = ca.Function("c", [tau], [c])
        t = np.array([a[1] for a in arcs])
        jac_c = ca.Function("jc", [tau], [ca.jacobian(c, tau)])(t).full()
        lam0 = np.linalg.lstsq(jac_c.T, -np.ones(m) / period, rcond=None)[0]
        zk = np.concatenate([t, lam0])
        residual = math.inf

        def merit(x: np.ndarray, rho: float, period: float = period,
                  constraints: Any = constraints) -> float:
            return float(np.sum(x) / period + rho * np.sum(np.abs(constraints(x).full())))

        for _ in range(100):
            f, j = (v.full() for v in function(zk))
            f = f.ravel()
            residual = float(np.max(np.abs(f)))
            if residual < 1e-13:
                break
            # SQP step with the Hessian made positive definite on the constraints' null
            # space, so that the step descends (a vanishing dip is a saddle, not a minimum)
            hessian, jac = j[:m, :m], j[m:, :m]
            _, sing, vt = np.linalg.svd(jac) if nc else (None, np.zeros(0), np.eye(m))
            rank = int(np.sum(sing > 1e-12 * (sing[0] if sing.size else 1.0)))
            null = vt[rank:].T
            if null.shape[1]:
                smallest = float(np.min(np.linalg.eigvalsh(null.T @ hessian @ null)))
                floor = 1e-6 / period**2
                if smallest < floor:
                    j = j.copy()
                    j[:m, :m] += (floor - smallest) * np.eye(m)
            step = np.linalg.lstsq(j, -f, rcond=None)[0]
            ratio = 1.0
            neg = step[:m] < 0
            if np.any(neg):
                ratio = min(1.0, float(np.min(-0.9 * zk[:m][neg] / step[:m][neg]))
                            if np.any(zk[:m][neg] > 0) else 1.0)
            ratio = max(ratio, 1e-3)
            rho = 2.0 * float(np.max(np.abs(zk[m:] + step[m:]), initial=1.0))
            current = merit(zk[:m], rho)
            while ratio > 1e-4 and merit(zk[:m] + ratio * step[:m], rho) > current + 1e-15 \
                    and residual > 1e-9:
                ratio *= 0.5
            zk = zk + ratio * step
        t = zk[:m]
        tiny = (t < 1e-9 * period) & ~np.isin(np.arange(m), list(touch))
        if residual < 1e-10 and not np.any(tiny):
            # A touch point whose multiplier pulls the speed onto the bound is not one of
            # the optimum: let it go (once) and polish again.
            wrong = [i for i in sorted(touch) if i in entry and (
                zk[m + entry[i]] < 0 if arcs[i][2] == "c+" else zk[m + entry[i]] > 0)
                and (m, i) not in released]
            if not wrong:
                lam = zk[m:m + len(cons) - len(touch)]
                return np.maximum(t, 0.0), arcs, residual, True, lam
            released.add((m, wrong[0]))
            touch.discard(wrong[0])
            arcs = [(v, d if i != wrong[0] else 0.0, cr if i != wrong[0] else False)
                    for i, ((v, _, cr), d) in enumerate(zip(arcs, t, strict=True))]
            continue
        if not np.any(tiny) or m <= 1:
            return t, arcs, residual, False, zk[m:]
        # drop vanished arcs (a vanished cruise stays, as a touch point) and merge equal
        # neighbours
        kept = [(v, max(d, 0.0), cr, bool(cr) or i in touch)
                for i, ((v, _, cr), d, gone) in enumerate(zip(arcs, t, tiny, strict=True))
                if not gone or (cr and i > 0)]
        merged: list[tuple[float, float, Any, bool]] = []
        for v, d, cr, point in kept:
            point = point and d < 1e-9 * period
            if merged and merged[-1][0] == v and merged[-1][2] == cr:
                merged[-1] = (v, merged[-1][1] + d, cr, merged[-1][3] and point)
            else:
                merged.append((v, d, cr, point))
        arcs = [(v, d, cr) for v, d, cr, _ in merged]
        touch = {i for i, (_, _, cr, point) in enumerate(merged) if cr and point}
    return t, arcs, residual, False, np.zeros(0)


def _speed_multiplier(move: LinearMove, lam: Any, total: float, times: np.ndarray,
                      cruise: str) -> tuple[np.ndarray, float]:
    """The speed bound's multiplier at ``times`` (s) of a cruise on the bound ``cruise``
    (``"c+"`` or ``"c-"``) of a move of ``total`` s with terminal multipliers ``lam``, and
    its norm ``max(|nu_x|, max |lambda_phi| / l)``.

    With ``H = 1 + lambda' f`` the pendulum costates are ``lambda_p(t) = exp(A_p'(T - t))
    nu_p`` from the terminal multipliers ``nu`` (no state constraint acts on them), the
    position costate is ``nu_x``, and on a cruise arc (``sigma = lambda_v - lambda_r / l =
    0``) the bound's multiplier is ``mu = -nu_x + lambda_phi / l`` (``-mu`` on the lower
    bound).
    """
    scale = move.scales()
    fixed = [i for i in range(4) if move.target[i] is not None]
    nu = np.zeros(4)
    for k, i in enumerate(fixed):
        nu[i] = lam[k] * move.period / scale[i]
    w, rope = move.omega, move.rope_length
    back = w * (total - times)
    lam_phi = np.cos(back) * nu[2] - w * np.sin(back) * nu[3]
    mu = -nu[0] + lam_phi / rope
    return (-mu if cruise == "c-" else mu), max(abs(nu[0]), float(np.max(np.abs(lam_phi))) / rope)


def _cruise_multiplier(move: LinearMove, arcs: list[tuple[float, float, Any]], t: np.ndarray,
                       lam: Any, points: int = 64) -> tuple[float, int, float]:
    """The smallest multiplier of the speed bound on the cruise arcs (scaled; the minimum
    principle needs it >= 0), the arc and the time inside it where it is smallest
    (:func:`_speed_multiplier`)."""
    total = float(np.sum(t))
    starts = np.concatenate([[0.0], np.cumsum(t)[:-1]])
    samples = []
    for j, (_, _, cruise) in enumerate(arcs):
        if not cruise or t[j] <= 0.0:
            continue
        times = starts[j] + t[j] * (np.arange(points) + 0.5) / points
        samples.append((j, times, *_speed_multiplier(move, lam, total, times, cruise)))
    norm = max([0.0, *(size for *_, size in samples)]) or 1.0
    worst, where, when = math.inf, -1, math.nan
    for j, times, mu, _ in samples:
        k = int(np.argmin(mu))
        if float(mu[k]) / norm < worst:
            worst, where, when = float(mu[k]) / norm, j, float(times[k])
    return worst, where, when


def _cruise_minima(move: LinearMove, arcs: list[tuple[float, float, Any]], t: np.ndarray,
                   lam: Any, points: int = 48) -> list[tuple[float, int, float]]:
    """Interior local minima ``(scaled multiplier, arc, time)`` of the speed bound's
    multiplier over every cruise arc, smallest first: the smallest of ``points`` samples on
    each piece (at most half a period long) of the arc."""
    out = []
    total = float(np.sum(t))
    starts = np.concatenate([[0.0], np.cumsum(t)[:-1]])
    for j, (_, _, cruise) in enumerate(arcs):
        if not cruise or t[j] <= 0.0:
            continue
        pieces = max(2, int(math.ceil(2 * t[j] / move.period)))
        for p in range(pieces):
            lo, hi = starts[j] + t[j] * p / pieces, starts[j] + t[j] * (p + 1) / pieces
            times = lo + (hi - lo) * (np.arange(points) + 0.5) / points
            mu, norm = _speed_multiplier(move, lam, total, times, cruise)
            k = int(np.argmin(mu))
            if starts[j] < float(times[k]) < starts[j] + t[j]:
                out.append((float(mu[k]) / (norm or 1.0), j, float(times[k])))
    return sorted(out)


def _insert_dip(move: LinearMove, arcs: list[tuple[float, float, Any]], t: np.ndarray,
                j: int, when: float) -> tuple[Any, ...] | None:
    """Polish with a dip inserted into cruise arc ``j`` at ``when`` (s); the polished
    result when it converges and is faster, else ``None``."""
    start = float(np.sum(t[:j]))
    value, _, cruise = arcs[j]
    low, high = move.input_bounds
    brake, push = (low, high) if cruise == "c+" else (high, low)
    before = [(v, d, c) for (v, _, c), d in zip(arcs[:j], t[:j], strict=True)]
    after = [(v, d, c) for (v, _, c), d in zip(arcs[j + 1:], t[j + 1:], strict=True)]
    for size in (1e-2, 1e-3):
        dip = size * move.period
        rest = start + t[j] - when - 2 * dip
        if when - start <= 0.0 or rest <= 0.0:
            continue
        candidate = before + [(value, when - start, cruise), (brake, dip, False),
                              (push, dip, False), (value, rest, cruise)] + after
        try:
            polished = _polish(move, candidate)
        except (np.linalg.LinAlgError, ValueError, RuntimeError):
            continue  # a singular start: try the next size
        if polished[3] and float(np.sum(polished[0])) < float(np.sum(t)) - 1e-12 * move.period:
            return polished
    return None


#: Rounds of touch-point insertion where a polished optimum exceeds the speed bound.
MAX_TOUCH_ROUNDS = 4


def _speed_violations(move: LinearMove, arcs: list[tuple[float, float, Any]],
                      t: np.ndarray) -> dict[int, str]:
    """Arcs (not the last) at whose end the speed exceeds a bound by more than ``1e-9
    vmax``, with the bound's cruise label (``"c+"`` or ``"c-"``)."""
    values = [a[0] for a in arcs]
    ends = _chain(list(t), values, move.omega, move.gravity, move.start)
    slack = 1e-9 * move.vmax
    out: dict[int, str] = {}
    for i, x in enumerate(ends[:-1]):
        speed = float(x[1])
        if speed > move.speed_bounds[1] + slack:
            out[i] = "c+"
        elif speed < move.speed_bounds[0] - slack:
            out[i] = "c-"
    return out  # the last arc ends on the target speed, a terminal condition


def _touching(move: LinearMove, polished: tuple[Any, ...]) -> tuple[Any, ...]:
    """A converged polish that exceeds the speed bound at arc ends, polished again with a
    touch point (a cruise of zero length) at each such end (the speed is monotone on every
    arc, so the bound holds iff it holds at the ends), for a few rounds."""
    t, arcs, residual, converged, lam = polished
    for _ in range(MAX_TOUCH_ROUNDS):
        over = _speed_violations(move, arcs, t) if converged else {}
        if not over:
            break
        widened: list[tuple[float, float, Any]] = []
        touches: set[int] = set()
        for i, (value, _, cruise) in enumerate(arcs):
            widened.append((value, float(t[i]), cruise))
            if i in over:
                touches.add(len(widened))
                widened.append((0.0, 0.0, over[i]))
        try:
            t, arcs, residual, converged, lam = _polish(move, widened, touches)
        except (np.linalg.LinAlgError, ValueError, RuntimeError):
            return t, arcs, residual, False, lam
    return t, arcs, residual, converged, lam


@dataclass(frozen=True)
class IndependentOptimum:
    """The independent optimum of a linear minimum-time move.

    Attributes
    ----------
    final_time : float
        Polished minimum time (s) (``nan`` when the polishing failed).
    grid_upper_bound : float
        ``T_n`` of the LP bisection (s): no admissible move is slower than the optimum,
        every grid move is admissible, so the optimum is at most this.
    intervals : int
        Grid intervals n of the LP.
    durations, values : tuple of float
        Polished arcs (s) and their accelerations (m/s^2).
    kkt_residual : float
        Scaled residual of the optimality conditions of the switching-time problem.
    converged : bool
        Newton converged to a feasible point with durations >= 0, within the speed bounds
        and not slower than ``T_n``.
    bound_multiplier : float
        Smallest scaled multiplier of the speed bound over the cruise arcs (the minimum
        principle needs it >= 0; ``inf`` without cruise arcs).
    cruise : tuple
        Per arc ``"c+"``/``"c-"`` (a cruise on the upper/lower speed bound) or False.
    input_bounds, speed_bounds : (float, float)
        The move's bounds (m/s^2, m/s).
    wall_time : float
        Seconds spent.
    terminal_multipliers : tuple of float
        The costate at the end, ``nu = lambda(T)`` of ``H = 1 + lambda' f``, per state of
        :attr:`LinearMove.STATES` (s/m, s/(m/s), s/rad, s/(rad/s); 0 for a free final state),
        when converged; what :func:`dual_lower_bound` proves the optimum with.
    """

    final_time: float
    grid_upper_bound: float
    intervals: int
    durations: tuple[float, ...]
    values: tuple[float, ...]
    kkt_residual: float
    converged: bool
    bound_multiplier: float
    wall_time: float
    cruise: tuple[Any, ...] = ()
    input_bounds: tuple[float, float] = (-math.inf, math.inf)
    speed_bounds: tuple[float, float] = (-math.inf, math.inf)
    terminal_multipliers: tuple[float, ...] = ()

    def structure(self, input_name: str = "acceleration", state_name: str = "speed") -> Any:
        """The polished arcs as a :class:`~crane_ocp.structure.Structure` (cruise arcs hold
        the speed on its bound), e.g. to seed a refinement; ``None`` unless converged.

        Parameters
        ----------
        input_name, state_name : str
            The model's acceleration input and speed state.
        """
        from crane_ocp.structure import Arc, Structure

        if not self.converged:
            return None
        arcs, start = [], 0.0
        bounds = self.input_bounds
        for duration, value, cruise in zip(self.durations, self.values, self.cruise, strict=True):
            if cruise:
                level = "interior"
                held: tuple[tuple[str, float], ...] = (
                    (state_name, self.speed_bounds[cruise == "c+"]),)
            else:
                level = "upper" if value == bounds[1] else "lower"
                held = ()
            arcs.append(Arc(0, start, start + duration, (level,), (value,), held))
            start += duration
        return Structure(tuple(arcs), (input_name,))

    @property
    def best(self) -> float:
        """The polished time when converged, else the LP's upper bound (s)."""
        return self.final_time if self.converged else self.grid_upper_bound


def independent_optimum(move: LinearMove, intervals: int | None = None, max_insertions: int = 200,
                        time_budget: float | None = None) -> IndependentOptimum:
    """LP bisection on a uniform exact grid, then Newton polishing of its arcs.

    Parameters
    ----------
    move : LinearMove
    intervals : int, optional
        LP grid intervals (default: 24 per pendulum period over the trolley-alone time,
        between 200 and 1500).
    max_insertions : int
        Most dips inserted into cruise arcs where the speed bound's multiplier is negative
        (see :func:`_cruise_multiplier`), one per polishing.
    time_budget : float, optional
        CPU seconds of this process after which no further dip is tried. Default: no time
        bound, only ``max_insertions``, so that the answer never depends on the machine's
        speed or load.
    """
    start = time.perf_counter()
    cpu = time.process_time()  # the budget is CPU time: the same answer on a loaded machine
    if intervals is None:
        periods = move.lower_time() / move.period
        intervals = int(min(1600, max(400, math.ceil(32 * periods))))
    while True:
        upper, inputs, states = grid_minimum_time(move, intervals)
        arcs = _arcs_from_grid(move, upper, inputs, states)
        most = 8 + 8 * math.ceil(upper / move.period)
        if len(arcs) > most:
            # not bang-bang (a degenerate LP optimum, e.g. a tiny speed change): no arcs to
            # polish; the LP's bound is the check
            t, residual, converged, lam = np.array([a[1] for a in arcs]), math.inf, False, None
            break
        t, arcs, residual, converged, lam = _touching(move, _polish(move, arcs))
        if converged or intervals >= 1600:
            break
        intervals = min(1600, 2 * intervals)  # a finer grid shows the structure better
    for _ in range(max_insertions):
        if not converged or (time_budget is not None and time.process_time() - cpu > time_budget):
            break
        # where the bound's multiplier is negative (or smallest), leaving the speed limit
        # saves time: insert a dip (brake, accelerate back) there and polish again; keep the
        # first that is faster
        best = None
        minima = _cruise_minima(move, arcs, t, lam)
        tries = 4 if minima and minima[0][0] < 0.0 else 2
        for _, j, when in minima[:tries]:
            best = _insert_dip(move, arcs, t, j, when)
            if best is not None:
                break
        if best is None:
            break
        t, arcs, residual, converged, lam = best
    t, arcs, residual, converged, lam = _touching(move, (t, arcs, residual, converged, lam))
    return _optimum(move, (t, arcs, residual, converged, lam), upper, intervals, start)


def _optimum(move: LinearMove, polished: tuple[Any, ...], upper: float, intervals: int,
             start: float) -> IndependentOptimum:
    """The :class:`IndependentOptimum` of a polish: converged only when it keeps the speed
    bounds and is not slower than the LP's bound ``upper``."""
    t, arcs, residual, converged, lam = polished
    values = [a[0] for a in arcs]
    total = float(np.sum(t))
    if converged:
        converged = not _speed_violations(move, arcs, t) and total <= upper * (1 + 1e-9)
    multiplier = _cruise_multiplier(move, arcs, t, lam)[0] if converged else math.nan
    return IndependentOptimum(total if converged else math.nan, upper, intervals,
                              tuple(float(x) for x in t), tuple(values), residual, converged,
                              multiplier, time.perf_counter() - start,
                              tuple(a[2] for a in arcs), move.input_bounds,
                              move.speed_bounds,
                              _terminal_costate(move, lam) if converged else ())


def _terminal_costate(move: LinearMove, lam: Any) -> tuple[float, ...]:
    """The physical terminal costate ``nu`` (per state, 0 where the end is free) of the
    polish's scaled terminal multipliers ``lam`` (those of :func:`_speed_multiplier`)."""
    scale = move.scales()
    nu = [0.0] * 4
    fixed = [i for i in range(4) if move.target[i] is not None]
    for k, i in enumerate(fixed):
        nu[i] = float(lam[k]) * move.period / float(scale[i])
    return tuple(nu)


def notched_arcs(move: LinearMove) -> list[tuple[float, float, Any]] | None:
    """For Hong's acceleration from rest spanning two sway periods or more, the arcs of
    :func:`~crane_ocp.patterns.periodic_notches` (one notch per period, from the move's data
    alone) as ``(acceleration m/s^2, duration s, cruise)``; ``None`` for another move, a
    single notch (the LP's grid shows it) or where the pattern does not exist.

    The LP's grid cannot show such notches (a few degrees of phase each, 0.014 s for
    l = 1.56 m, vmax = 2.60 m/s, a_max = 0.118 m/s^2, 9 periods): its arcs lead the Newton to a
    local optimum with fewer notches, 9e-6 s slower.

    Parameters
    ----------
    move : LinearMove
    """
    low, high = move.input_bounds
    position, speed, angle, rate = move.target
    if position is not None or any(move.start) or (angle, rate) != (0.0, 0.0) \
            or move.speed_bounds != (0.0, speed) or low not in (-high, 0.0):
        return None
    try:
        pattern = periodic_notches(rope_length=move.rope_length, max_speed=speed,
                                   max_acceleration=high, gravity=move.gravity,
                                   mode="bang-bang" if low < 0.0 else "bang-off-bang")
    except ValidityError:
        return None
    if pattern.notches < 2:
        return None
    return [(level, duration, False)
            for level, duration in zip(pattern.levels, pattern.durations, strict=True)]


def structure_arcs(structure: Any, move: LinearMove) -> list[tuple[float, float, Any]]:
    """The arcs of a refined :class:`~crane_ocp.structure.Structure` (one input, the
    acceleration) as ``(acceleration m/s^2, duration s, cruise)`` for :func:`global_check`:
    an arc holding the speed on a bound of ``move`` is a cruise there.

    Parameters
    ----------
    structure : Structure
    move : LinearMove
    """
    low, high = move.speed_bounds
    out: list[tuple[float, float, Any]] = []
    for arc in structure.arcs:
        held = dict(arc.held_states)
        cruise: Any = False
        for value in held.values():
            cruise = "c+" if value == high else "c-" if value == low else cruise
        out.append((float(arc.values[0]), float(arc.duration), cruise))
    return out


def polished_optimum(move: LinearMove, arcs: Sequence[tuple[float, float, Any]],
                     upper: float, intervals: int = 0) -> IndependentOptimum:
    """The switching-time Newton of :func:`independent_optimum` started from given arcs
    (touch points and dips as there, no LP).

    Parameters
    ----------
    move : LinearMove
    arcs : sequence of (float, float, str or False)
        ``(acceleration m/s^2, duration s, cruise)``; cruise ``"c+"``/``"c-"`` holds the
        speed on its upper/lower bound.
    upper : float
        The LP's upper bound of the minimum time (s).
    intervals : int
        The LP's grid, for the record.
    """
    start = time.perf_counter()
    kept = [(float(v), float(d), c or False) for v, d, c in arcs if d > 0.0 or c]
    try:
        polished = _touching(move, _polish(move, kept))
    except (np.linalg.LinAlgError, ValueError, RuntimeError):
        polished = (np.array([d for _, d, _ in kept]), kept, math.inf, False, None)
    return _optimum(move, polished, upper, intervals, start)


@dataclass(frozen=True)
class LowerBound:
    """A proof from below of a linear move's minimum time, by weak duality (SI units).

    For a duration ``T``, a terminal multiplier ``nu`` and nonnegative measures ``mu+`` and
    ``mu-`` on the speed bounds, every admissible control has ``L(u) = nu' (z(T) - z_f) +
    int (v - v_max) dmu+ + int (v_min - v) dmu- <= 0``. ``L`` is affine in ``u``, ``L = C +
    int g(s) u(s) ds`` with the switching function ``g(s) = nu' exp(A (T - s)) B +
    (mu+ - mu-)((s, T])``, so its minimum over ``lo <= u <= hi`` alone is a closed form (the
    input on the bound opposite to the sign of ``g``). When that minimum is positive no
    admissible control reaches the target in ``T``, nor in any shorter time (the target, at
    rest or cruising without sway, holds once reached). The multipliers are those of the
    polished optimum (its costate ``nu``; on each cruise the measure that makes ``g`` vanish
    there, with atoms at the cruise's ends), shifted in time to the shorter duration. At the
    optimum the dual function is 0, and it grows by about the shortening (``H = 1 + lambda' f
    = 0`` gives ``|g(0)| = 1 / a_max``). Closed-form sin/cos only: independent of IPOPT and of
    the engine.

    Attributes
    ----------
    lower_bound : float
        No admissible move reaches the target in less (s), when :attr:`proven`.
    final_time : float
        Duration of the arcs the multipliers belong to (s).
    dual_value : float
        The dual function at :attr:`final_time` (s): 0 at the optimum, else minus the duality
        gap of these multipliers.
    margin : float
        The dual function at :attr:`lower_bound` (s); positive beyond the rounding of its sum
        (and twice any positive :attr:`dual_value`, an error) proves the bound.
    switching_sign_violation : float
        Largest ``g`` of the sign of the arc's own input on a bang arc (the minimum principle
        wants the opposite sign), relative to ``max |g|``: 0 when the signs hold.
    multiplier_sign_violation : float
        Largest negative density of the speed bound's measure on a cruise, relative to its
        total mass: 0 when the measure is nonnegative (else the bound is not proven).
    proven : bool
        The measure is nonnegative and :attr:`margin` is positive beyond rounding.
    reason : str
        Why not proven (empty when proven).
    """

    lower_bound: float
    final_time: float
    dual_value: float
    margin: float
    switching_sign_violation: float
    multiplier_sign_violation: float
    proven: bool
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return dataclasses.asdict(self)


def dual_lower_bound(move: LinearMove, optimum: IndependentOptimum,
                     gap: float | None = None) -> LowerBound:
    """Prove ``T >= optimum.final_time - gap`` for every admissible move (:class:`LowerBound`).

    Parameters
    ----------
    move : LinearMove
        From rest or a given state; its cruises all on one speed bound.
    optimum : IndependentOptimum
        A converged polish with its :attr:`~IndependentOptimum.terminal_multipliers`.
    gap : float, optional
        How far below the optimum's time the bound is proven (s); default the global check's
        tolerance, ``1e-8`` of the pendulum period (at least 1e-9 s).
    """
    total = float(np.sum(optimum.durations)) if optimum.durations else math.nan
    gap = max(1e-8 * move.period, 1e-9) if gap is None else float(gap)

    def refused(reason: str) -> LowerBound:
        return LowerBound(-math.inf, total, math.nan, math.nan, math.nan, math.nan, False,
                          reason)

    if not optimum.converged or len(optimum.terminal_multipliers) != 4:
        return refused("the polish did not converge")
    if not 0.0 <= gap < total:
        return refused("gap must lie in [0, final time)")
    sides = {c for c in optimum.cruise if c}
    if len(sides) > 1:
        return refused("cruises on both speed bounds")
    # mirrored (u -> -u) for cruises on the lower bound, so that the measure is mu+ below
    sign = -1.0 if sides == {"c-"} else 1.0
    lo, hi = move.input_bounds
    lo_m, hi_m = (lo, hi) if sign > 0 else (-hi, -lo)
    v0 = sign * float(move.start[1])
    v_bound = move.speed_bounds[1] if sign > 0 else -move.speed_bounds[0]
    nu = np.array(optimum.terminal_multipliers, dtype=float)
    w, grav = move.omega, move.gravity
    durations = np.array(optimum.durations, dtype=float)
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    total = float(edges[-1])

    def q(s: Any) -> Any:  # sign * nu' exp(A (T - s)) B
        r = total - np.asarray(s, dtype=float)
        return sign * (nu[0] * r + nu[1] - nu[2] * w * np.sin(w * r) / grav
                       - nu[3] * w * w * np.cos(w * r) / grav)

    def slope(s: Any) -> Any:  # dq/ds
        r = total - np.asarray(s, dtype=float)
        return -sign * (nu[0] - nu[2] * w * w * np.cos(w * r) / grav
                        + nu[3] * w ** 3 * np.sin(w * r) / grav)

    def integral_of_q(s1: float, s2: float) -> float:
        # the antiderivative's difference in the time to go r, written without cancellation
        r1, r2 = total - s1, total - s2
        half_sum, half_difference = 0.5 * w * (r1 + r2), 0.5 * w * (r1 - r2)
        cosines = -2.0 * math.sin(half_sum) * math.sin(half_difference)
        sines = 2.0 * math.cos(half_sum) * math.sin(half_difference)
        return sign * (nu[0] * (r1 - r2) * (r1 + r2) / 2.0 + nu[1] * (r1 - r2)
                       + nu[2] * cosines / grav - nu[3] * w * sines / grav)

    # the measure, from the end backwards: m(s) = mu((s, T]); on a cruise m = -q + k (so g = k,
    # 0 at the optimum), k >= 0 the smallest that keeps the atom at the cruise's end >= 0;
    # between cruises m is constant, continuous into the next cruise (no atom at its start)
    cruises = [j for j, c in enumerate(optimum.cruise) if c]
    offset = {j: 0.0 for j in cruises}
    level: dict[int, float] = {}  # arc -> m on the gap arc
    following = 0.0
    density = 0.0
    for j in reversed(cruises):
        b, e = float(edges[j]), float(edges[j + 1])
        offset[j] = max(0.0, following + float(q(e)))
        for i in range(j + 1, len(durations)):
            if i in offset:
                break
            level[i] = following
        if e > b:
            points = b + (e - b) * (np.arange(65) / 64.0)
            density = min(density, float(np.min(slope(points))))
        following = -float(q(b)) + offset[j]
    for i in range(len(durations)):
        if i not in offset and i not in level:
            level[i] = following if (not cruises or i < cruises[0]) else 0.0
    mass = following if not cruises or cruises[0] > 0 else -float(q(0.0)) + offset[cruises[0]]

    def measure_at(s: float) -> float:
        j = int(np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(durations) - 1))
        return -float(q(s)) + offset[j] if j in offset else level[j]

    size = 0.0
    pieces: list[float] = []
    worst_sign, largest = 0.0, 0.0

    def add(value: float) -> None:
        nonlocal size
        pieces.append(value)
        size += abs(value)

    def dual(start: float) -> float:
        """The dual function of the move shortened by ``start`` (s)."""
        nonlocal worst_sign, largest
        pieces.clear()
        r = total - start
        free = np.asarray(move.start, dtype=float)
        c, s_ = math.cos(w * r), math.sin(w * r)
        drift = np.array([free[0] + free[1] * r, free[1], free[2] * c + free[3] * s_ / w,
                          -free[2] * w * s_ + free[3] * c])
        target = np.array([0.0 if x is None else float(x) for x in move.target])
        add(float(np.dot(nu, drift - target)))
        add((v0 - v_bound) * measure_at(start))
        for j in range(len(durations)):
            a, b = max(float(edges[j]), start), float(edges[j + 1])
            if b <= a:
                continue
            if j in offset:
                k = offset[j]
                add(min(lo_m * k, hi_m * k) * (b - a))
                continue
            height = level[j]
            n = max(16, int(math.ceil(64.0 * (b - a) / move.period)))
            grid = a + (b - a) * np.arange(n + 1) / n
            values = q(grid) + height
            cuts = [a]
            for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
                left, right = float(grid[i]), float(grid[i + 1])
                for _ in range(80):
                    middle = 0.5 * (left + right)
                    if np.sign(float(q(middle)) + height) == np.sign(values[i]):
                        left = middle
                    else:
                        right = middle
                cuts.append(0.5 * (left + right))
            cuts.append(b)
            for s1, s2 in zip(cuts[:-1], cuts[1:], strict=False):
                if s2 <= s1:
                    continue
                integral = integral_of_q(s1, s2) + height * (s2 - s1)
                inside = float(q(0.5 * (s1 + s2))) + height
                add(lo_m * integral if inside > 0 else hi_m * integral)
            own = sign * optimum.values[j]
            wrong = values if own >= 0.5 * (lo_m + hi_m) else -values  # want g <= 0 on hi
            worst_sign = max(worst_sign, float(np.max(wrong, initial=0.0)))
            largest = max(largest, float(np.max(np.abs(values), initial=0.0)))
        return float(math.fsum(pieces))

    at_optimum = dual(0.0)
    size_at_optimum = size
    size = 0.0
    margin = dual(gap)
    # each piece is exact to a few ulps of itself, so the sum's rounding is far below the
    # first term; the second is an error seen: the optimum's arcs are admissible, so the dual
    # function there is <= 0 but for the errors of the arcs (their end state) and of the sum
    rounding = 2.0 * max(64.0 * np.finfo(float).eps * max(size, size_at_optimum, 1.0),
                         at_optimum)
    negative = max(0.0, -density) / (abs(mass) or 1.0)
    proven = bool(negative <= 1e-9 and margin > rounding)
    reason = "" if proven else ("the speed bound's measure is negative on a cruise"
                                if negative > 1e-9 else "the dual function is not positive")
    return LowerBound(total - gap if proven else -math.inf, total, at_optimum, margin,
                      worst_sign / (largest or 1.0), negative, proven, reason)


def global_check(move: LinearMove, final_time: float, *, tolerance: float | None = None,
                 intervals: int | None = None, cache: dict[str, Any] | None = None,
                 refinement: Any = None) -> dict[str, Any]:
    """Compare a result's minimum time with the independent optimum; JSON-ready.

    Parameters
    ----------
    move : LinearMove
    final_time : float
        The result's duration (s).
    tolerance : float, optional
        Accepted difference (s); default ``1e-8`` of the pendulum period (at least 1e-9 s).
    intervals : int, optional
        See :func:`independent_optimum`.
    cache : dict, optional
        Holds the independent optimum (key ``"reference"``) between calls for one move.
    refinement : Refinement, optional
        The result's refinement (:class:`~crane_ocp.structure.Refinement`). When the result
        is faster than the independent optimum, that optimum is a local one the LP's arcs led
        to: the independent Newton is started again from the refinement's arcs
        (:func:`structure_arcs`, :func:`polished_optimum`: the same KKT conditions and
        closed-form propagation, no IPOPT), and the faster converged optimum is the reference
        (``"reference_start": "result arcs"``).

    Returns
    -------
    dict
        ``passed`` (the result is within ``tolerance`` of the independent optimum and not
        slower than the LP's upper bound), ``independent_time_s``, ``lp_upper_bound_s``,
        ``lp_intervals``, ``difference_s`` (result minus independent), ``tolerance_s``,
        ``converged``, ``kkt_residual``, ``wall_time_s``, ``method``, and ``lower_bound_s``:
        the independent optimum less ``tolerance``, proven a lower bound of every admissible
        move's time by weak duality with the optimum's multipliers (:func:`dual_lower_bound`),
        or ``None`` when not proven (the independent optimum is then not the global one, or
        did not converge).
    """
    cache = {} if cache is None else cache
    if "reference" not in cache:
        cache["reference"] = independent_optimum(move, intervals)
    reference: IndependentOptimum = cache["reference"]
    tol = max(1e-8 * move.period, 1e-9) if tolerance is None else tolerance
    start = "LP arcs"
    if refinement is not None and refinement.success and final_time < reference.best - tol:
        arcs = structure_arcs(refinement.structure, move)
        key = "reference from arcs " + repr(tuple(arcs))
        if key not in cache:
            cache[key] = polished_optimum(move, arcs, reference.grid_upper_bound,
                                          reference.intervals)
        other: IndependentOptimum = cache[key]
        if other.converged and other.final_time < reference.best:
            reference, start = other, "result arcs"
    notches = notched_arcs(move)
    if notches is not None:
        key = "reference from the periodic notches"
        if key not in cache:
            cache[key] = polished_optimum(move, notches, reference.grid_upper_bound,
                                          reference.intervals)
        other = cache[key]
        if other.converged and (not reference.converged or other.final_time < reference.best):
            reference, start = other, "periodic notches"
    difference = final_time - reference.best
    bound = dual_lower_bound(move, reference, tol) if reference.converged else None
    if reference.converged:
        passed = abs(difference) <= tol
    else:
        passed = final_time <= reference.grid_upper_bound + tol
    return {"passed": bool(passed), "independent_time_s": reference.final_time
            if reference.converged else None,
            "lp_upper_bound_s": reference.grid_upper_bound, "lp_intervals": reference.intervals,
            "difference_s": difference, "tolerance_s": tol, "converged": reference.converged,
            "kkt_residual": reference.kkt_residual,
            "bound_multiplier": float(reference.bound_multiplier)
            if math.isfinite(reference.bound_multiplier) else None,
            "arcs": len(reference.durations), "wall_time_s": reference.wall_time,
            "reference_start": start,
            "lower_bound_s": bound.lower_bound if bound is not None and bound.proven else None,
            "method": "LP bisection on an exact grid (HiGHS) and Newton on the switching-time "
                      "KKT conditions; no IPOPT"}
