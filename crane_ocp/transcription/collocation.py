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

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_integer
from crane_ocp.problem import Problem
from crane_ocp.simulate import lagrange_basis
from crane_ocp.transcription.method import IntervalModel, Layout, Method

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
    extra_name: str = field(default="collocation_states", init=False, repr=False)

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
    def input_columns(self) -> int:
        return int(self.degree) if self.inputs == "polynomial" else 1

    def extra_size(self, problem: Problem) -> int:
        """Number of the method's own variables per interval: the state at each of the
        ``degree`` collocation points.

        Parameters
        ----------
        problem : Problem
            The problem to transcribe.
        """
        return problem.model.nx * int(self.degree)

    def interval(self, problem: Problem, stage: int, lagrange: ca.SX | None) -> IntervalModel:
        model = problem.stage_model(stage)
        d, m = int(self.degree), self.input_columns()
        C, D, W = self._coefficients()
        taus = self.points
        x0, x1 = ca.SX.sym("x0", model.nx), ca.SX.sym("x1", model.nx)
        e = ca.SX.sym("xc", model.nx * d)
        u = ca.SX.sym("u", model.nu * m)
        t0, h, p = ca.SX.sym("t0"), ca.SX.sym("h"), ca.SX.sym("p", model.np)
        Z = ca.horzcat(x0, ca.reshape(e, model.nx, d))
        Uc = ca.reshape(u, model.nu, m)
        f = model.time_dynamics
        L = ca.Function("L", [model.t, model.x, model.u, model.p],
                        [ca.SX(0) if lagrange is None else ca.SX(lagrange)])
        equations, q = [], ca.SX(0)
        points = []
        for j in range(d):
            xp = ca.mtimes(Z, ca.DM(C[:, j]))
            uj = Uc[:, j] if m > 1 else Uc[:, 0]
            tj = t0 + taus[j] * h
            equations.append(h * f(tj, Z[:, j + 1], uj, p) - xp)
            q = q + W[j] * L(tj, Z[:, j + 1], uj, p)
            points.append((Z[:, j + 1], uj, tj, False))
        end = ca.mtimes(Z, ca.DM(D))
        if m > 1:
            u_start = ca.mtimes(Uc, ca.DM(lagrange_basis(taus, 0.0)))
            u_end = ca.mtimes(Uc, ca.DM(lagrange_basis(taus, 1.0)))
        else:
            u_start = u_end = Uc[:, 0]
        # Path constraints: at the start node, every collocation point, and the stage's end.
        samples = [(x0, u_start, t0, False), *points, (x1, u_end, t0 + h, True)]
        return IntervalModel(x0, x1, u, e, t0, h, p, ca.SX.sym("data", 0), end,
                             ca.vertcat(*equations), h * q,
                             {"intervals": samples, "nodes": samples})

    def extra_guess(self, problem: Problem, layout: Layout, durations: np.ndarray,
                    states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        taus = np.asarray(self.points)
        left, right = states[:, :-1], states[:, 1:]
        # (nx, d, K): straight lines between the nodes, stacked point by point per interval.
        points = left[:, None, :] + taus[None, :, None] * (right - left)[:, None, :]
        return points.reshape(states.shape[0] * taus.size, layout.n_intervals, order="F")

    def extra_scales(self, problem: Problem, state_scales: np.ndarray) -> np.ndarray:
        """The states' nominal magnitudes at each collocation point.

        Parameters
        ----------
        problem : Problem
        state_scales : numpy.ndarray, shape (nx,)
        """
        return np.tile(np.asarray(state_scales, dtype=float), int(self.degree))

    def extra_bounds(self, problem: Problem,
                     layout: Layout) -> tuple[np.ndarray, np.ndarray]:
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
        return lo.reshape(shape, order="F"), hi.reshape(shape, order="F")
