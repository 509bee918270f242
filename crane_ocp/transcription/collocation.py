"""Direct collocation: the state is a polynomial on every interval, matched to the dynamics
at collocation points (Radau IIA or Gauss-Legendre).

On interval ``k`` of length ``h`` starting at ``t_k`` the state is the polynomial through the
node state ``x_k`` (at ``tau = 0``) and ``degree`` collocation states (at the roots
``tau_1 .. tau_d`` of the scheme); the NLP imposes ``h f(t_k + tau_j h, x_j, u_j) =
dx/dtau (tau_j)`` at every collocation point, and the end of the polynomial meets the next
node. Running costs use the quadrature of the collocation points (order ``2d - 1`` for Radau,
``2d`` for Legendre). Inputs are constant on each interval (what structure detection and
refinement need for bang-bang problems) or polynomials through values at the collocation
points (for smooth problems, where the scheme then keeps its full order).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_integer
from crane_ocp.problem import Problem
from crane_ocp.simulate import lagrange_basis
from crane_ocp.transcription.method import Discretisation, Layout, Method, Symbols

__all__ = ["DirectCollocation"]


@dataclass(frozen=True)
class DirectCollocation(Method):
    """Direct collocation with ``degree`` points per interval.

    Parameters
    ----------
    degree : int
        Collocation points per interval (1 ... 9).
    scheme : {"radau", "legendre"}
        Radau IIA (the last point is the interval end; stiffly accurate) or Gauss-Legendre.
    inputs : {"constant", "polynomial"}
        Piecewise-constant inputs, or polynomials of degree ``degree - 1`` through input values
        at the collocation points (bounds and path constraints hold at those points and are
        checked densely afterwards).
    """

    degree: int = 3
    scheme: str = "radau"
    inputs: str = "constant"
    name: str = field(default="collocation", init=False, repr=False)

    def __post_init__(self) -> None:
        require_integer("DirectCollocation.degree", self.degree, minimum=1)
        if self.degree > 9:
            raise InvalidParameterError("DirectCollocation.degree", "must be <= 9", self.degree)
        require_choice("DirectCollocation.scheme", self.scheme, ("radau", "legendre"))
        require_choice("DirectCollocation.inputs", self.inputs, ("constant", "polynomial"))

    # ------------------------------------------------------------------ the scheme
    @property
    def points(self) -> tuple[float, ...]:
        """Collocation points in (0, 1] (normalised time)."""
        return tuple(float(t) for t in ca.collocation_points(int(self.degree), self.scheme))

    def _coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``C`` (d+1, d): ``dx/dtau(tau_j) = sum_r Z_r C[r, j]``; ``D`` (d+1,): end value
        weights; ``W`` (d,): quadrature weights of the collocation points."""
        taus = [0.0, *self.points]
        d = len(taus) - 1
        C = np.zeros((d + 1, d))
        D = np.zeros(d + 1)
        for r in range(d + 1):
            poly = np.poly1d([1.0])
            for m in range(d + 1):
                if m != r:
                    poly *= np.poly1d([1.0, -taus[m]]) / (taus[r] - taus[m])
            D[r] = poly(1.0)
            deriv = np.polyder(poly)
            C[r] = [deriv(taus[j]) for j in range(1, d + 1)]
        W = np.zeros(d)
        for j in range(d):
            poly = np.poly1d([1.0])
            for m in range(d):
                if m != j:
                    poly *= np.poly1d([1.0, -taus[m + 1]]) / (taus[j + 1] - taus[m + 1])
            integral = np.polyint(poly)
            W[j] = integral(1.0) - integral(0.0)
        return C, D, W

    def input_points(self) -> tuple[float, ...] | None:
        return self.points if self.inputs == "polynomial" else None

    def input_average_weights(self) -> np.ndarray:
        return self._coefficients()[2] if self.inputs == "polynomial" else np.ones(1)

    # ------------------------------------------------------------------ the NLP
    def _interval(self, model: Any, lagrange: ca.SX | None) -> ca.Function:
        d = int(self.degree)
        m = d if self.inputs == "polynomial" else 1
        C, D, W = self._coefficients()
        taus = self.points
        x0 = ca.SX.sym("x0", model.nx)
        xc = ca.SX.sym("xc", model.nx * d)
        u = ca.SX.sym("u", model.nu * m)
        t0, h = ca.SX.sym("t0"), ca.SX.sym("h")
        p = model.p
        Z = ca.horzcat(x0, ca.reshape(xc, model.nx, d))
        Uc = ca.reshape(u, model.nu, m)
        f = model.time_dynamics
        L = ca.Function("L", [model.t, model.x, model.u, model.p],
                        [ca.SX(0) if lagrange is None else ca.SX(lagrange)])
        equations, q = [], ca.SX(0)
        for j in range(d):
            xp = ca.mtimes(Z, ca.DM(C[:, j]))
            uj = Uc[:, j] if m > 1 else Uc[:, 0]
            tj = t0 + taus[j] * h
            equations.append(h * f(tj, Z[:, j + 1], uj, p) - xp)
            q = q + W[j] * L(tj, Z[:, j + 1], uj, p)
        xf = ca.mtimes(Z, ca.DM(D))
        return ca.Function("collocation_interval", [x0, xc, u, t0, h, p],
                           [ca.vertcat(*equations), xf, h * q],
                           ["x0", "xc", "u", "t0", "h", "p"], ["eq", "xf", "qf"])

    def discretise(self, problem: Problem, layout: Layout, symbols: Symbols,
                   lagrange: ca.SX | None) -> Discretisation:
        model = problem.model
        K, nx, nu = layout.n_intervals, model.nx, model.nu
        d = int(self.degree)
        m = d if self.inputs == "polynomial" else 1
        U = ca.MX.sym("U", nu, K * m)
        Xc = ca.MX.sym("Xc", nx * d, K)
        X, P, T = symbols.states, symbols.parameters, symbols.durations
        taus = ca.DM(self.points).T  # (1, d)
        # Input at tau = 0 of a polynomial input (path constraints at the left node).
        start_weights = ca.DM(lagrange_basis(self.points, 0.0)) if m > 1 else None
        functions: dict[Any, ca.Function] = {}
        eq_parts, xf_parts, qf_parts = [], [], []
        for s in range(layout.n_stages):
            k0, k1 = layout.span(s)
            n = k1 - k0
            stage_model = problem.stage_model(s)
            stage_lagrange = None if lagrange is None else ca.substitute(
                ca.SX(lagrange), model.u, problem.applied_inputs(s))
            key = id(stage_model) if stage_lagrange is None else (id(stage_model), s)
            if key not in functions:
                functions[key] = self._interval(stage_model, stage_lagrange)
            h = T[s] / problem.stages[s].intervals
            u_stage = ca.reshape(U[:, k0 * m:k1 * m], nu * m, n)
            eq, xf, qf = functions[key].map(n)(
                X[:, k0:k1], Xc[:, k0:k1], u_stage, symbols.node_times[:, k0:k1],
                ca.repmat(h, 1, n), ca.repmat(P, 1, n))
            eq_parts.append(eq)
            xf_parts.append(xf)
            qf_parts.append(qf)

        def samples(stage: int, enforce: str) -> list[tuple[Any, Any, Any]]:
            k0, k1 = layout.span(stage)
            n = k1 - k0
            h = T[stage] / problem.stages[stage].intervals
            t_left = symbols.node_times[:, k0:k1]
            xs = ca.reshape(Xc[:, k0:k1], nx, n * d)
            ts = ca.reshape(ca.repmat(t_left, d, 1), 1, n * d) + h * ca.repmat(taus, 1, n)
            if m > 1:
                us = U[:, k0 * m:k1 * m]
                u_left = ca.horzcat(*[ca.mtimes(U[:, k * m:(k + 1) * m], start_weights)
                                      for k in range(k0, k1)])
                u_last = ca.mtimes(U[:, (k1 - 1) * m:k1 * m], ca.DM(
                    lagrange_basis(self.points, 1.0)))
            else:
                us = ca.reshape(ca.repmat(U[:, k0:k1], d, 1), nu, n * d)
                u_left = U[:, k0:k1]
                u_last = U[:, k1 - 1]
            return [(X[:, k0:k1], u_left, t_left), (xs, us, ts),
                    (X[:, k1], u_last, symbols.node_times[:, k1])]

        return Discretisation(
            inputs=U, input_columns=m, end_states=ca.horzcat(*xf_parts),
            running_costs=ca.horzcat(*qf_parts), variables=[("collocation_states", Xc)],
            equalities=[("collocation", ca.horzcat(*eq_parts))], samples=samples)

    def extra_guess(self, problem: Problem, layout: Layout, durations: np.ndarray,
                    states: np.ndarray, inputs: np.ndarray) -> dict[str, np.ndarray]:
        taus = np.asarray(self.points)
        left, right = states[:, :-1], states[:, 1:]
        # (nx, d, K): straight lines between the nodes, stacked point by point per interval.
        points = left[:, None, :] + taus[None, :, None] * (right - left)[:, None, :]
        return {"collocation_states": points.reshape(states.shape[0] * taus.size,
                                                     layout.n_intervals, order="F")}

    def extra_bounds(self, problem: Problem, layout: Layout, state_lower: np.ndarray,
                     state_upper: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        model = problem.model
        d = int(self.degree)
        lo = np.full((model.nx, d, layout.n_intervals), -np.inf)
        hi = np.full((model.nx, d, layout.n_intervals), np.inf)
        for s, stage in enumerate(problem.stages):
            k0, k1 = layout.span(s)
            for name, (a, b) in stage.state_bounds.items():
                i = model.state_index(name)
                lo[i, :, k0:k1] = np.maximum(lo[i, :, k0:k1], a)
                hi[i, :, k0:k1] = np.minimum(hi[i, :, k0:k1], b)
        shape = (model.nx * d, layout.n_intervals)
        return {"collocation_states": (lo.reshape(shape, order="F"),
                                       hi.reshape(shape, order="F"))}
