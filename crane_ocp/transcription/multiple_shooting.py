"""Direct multiple shooting: piecewise-constant inputs, one integrator call per interval."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from crane_ocp.errors import InvalidParameterError
from crane_ocp.integrators import CVODES, RK4, Exact, Integrator
from crane_ocp.problem import Problem
from crane_ocp.transcription.method import IntervalModel, Method

__all__ = ["MultipleShooting"]


def interval_bound(problem: Problem) -> float:
    """The longest interval the problem is expected to have (s), for exact propagation: it
    sets the squarings of :class:`~crane_ocp.integrators.Exact` when they are left to the
    build.

    Parameters
    ----------
    problem : Problem
    """
    bound = 0.0
    for s in problem.stages:
        upper = s.duration.upper if s.free else 0.0  # type: ignore[union-attr]
        upper = upper if math.isfinite(upper) else 0.0
        bound = max(bound, upper / s.intervals, s.duration_guess / s.intervals)
    return bound


@dataclass(frozen=True)
class MultipleShooting(Method):
    """Direct multiple shooting with piecewise-constant inputs.

    The state at every node is a decision variable; the integrator propagates each interval
    and the NLP closes the gaps ``x_{k+1} - F(x_k, u_k) = 0``. Path constraints are imposed at
    both ends of every interval with that interval's input (``enforce="intervals"``) or at the
    nodes (``enforce="nodes"``).

    Parameters
    ----------
    integrator : RK4, Exact or CVODES
        Propagation over one control interval. ``Exact`` needs a linear, time-invariant model
        and no Lagrange cost; its transition matrices (and their derivatives in the interval
        length) are computed once per stage.
    """

    integrator: Integrator = field(default_factory=RK4)
    name: str = field(default="multiple-shooting", init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.integrator, (RK4, Exact, CVODES)):
            raise InvalidParameterError("MultipleShooting.integrator",
                                        "must be RK4, Exact or CVODES", self.integrator)

    def interval(self, problem: Problem, stage: int, lagrange: ca.SX | None) -> IntervalModel:
        model = problem.stage_model(stage)
        spec = self.integrator
        sym = ca.MX if isinstance(spec, CVODES) else ca.SX
        x0, x1 = sym.sym("x0", model.nx), sym.sym("x1", model.nx)
        u, e = sym.sym("u", model.nu), sym.sym("e", 0)
        t0, h, p = sym.sym("t0"), sym.sym("h"), sym.sym("p", model.np)
        if isinstance(spec, Exact):
            spec.check(model, lagrange)
            n, m = model.nx, model.nu
            size = n * n + n * m + n
            data = sym.sym("data", 1 + 3 * size)
            hbar = data[0]
            delta = h - hbar
            end = ca.SX.zeros(n, 1)
            for order in range(3):
                block = data[1 + order * size:1 + (order + 1) * size]
                phi = ca.reshape(block[:n * n], n, n)
                gu = ca.reshape(block[n * n:n * n + n * m], n, m)
                gc = block[n * n + n * m:]
                weight = delta**order / math.factorial(order)
                end = end + weight * (ca.mtimes(phi, x0) + ca.mtimes(gu, u) + gc)
            xf, q = end, ca.SX(0)
        else:
            data = sym.sym("data", 0)
            F = spec.interval(model, lagrange)
            xf, q = F(x0, u, t0, h, p)
        samples = {"intervals": [(x0, u, t0, False), (x1, u, t0 + h, False)],
                   "nodes": [(x0, u, t0, False), (x1, u, t0 + h, True)]}
        return IntervalModel(x0, x1, u, e, t0, h, p, data, xf, sym(0, 1), q, samples)

    def build_choices(self, problem: Problem) -> tuple[Any, ...]:
        spec = self.integrator
        models = [problem.stage_model(s) for s in range(len(problem.stages))]
        if not isinstance(spec, Exact) or not all(m.is_linear for m in models):
            return ()  # no choice to make (the build itself refuses a nonlinear model)
        bound, p0 = interval_bound(problem), problem.parameter_values()
        return tuple(spec.squaring_count(problem.stage_model(s), bound, p0)
                     for s in range(len(problem.stages)))

    def stage_data(self, problem: Problem, stage: int, h: ca.MX, p: ca.MX) -> ca.MX:
        spec = self.integrator
        if not isinstance(spec, Exact):
            return ca.MX(0, 1)
        model = problem.stage_model(stage)
        taylor = spec.taylor(model, interval_bound(problem), problem.parameter_values())
        return taylor(h, p)
