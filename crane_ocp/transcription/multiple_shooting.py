"""Direct multiple shooting: piecewise-constant inputs, one integrator call per interval."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError
from crane_ocp.integrators import CVODES, RK4, Exact, Integrator
from crane_ocp.problem import Problem
from crane_ocp.transcription.method import Discretisation, Layout, Method, Symbols

__all__ = ["MultipleShooting"]


def _stage_lagrange(problem: Problem, stage: int, lagrange: ca.SX | None) -> ca.SX | None:
    if lagrange is None:
        return None
    return ca.substitute(ca.SX(lagrange), problem.model.u, problem.applied_inputs(stage))


def _interval_bound(problem: Problem) -> float:
    """The longest interval the problem is expected to have (s), for exact propagation."""
    bound = 0.0
    for s in problem.stages:
        upper = s.duration.upper if s.free and math.isfinite(s.duration.upper) else 0.0  # type: ignore[union-attr]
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
        and no Lagrange cost.
    """

    integrator: Integrator = field(default_factory=RK4)
    name: str = field(default="multiple-shooting", init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.integrator, (RK4, Exact, CVODES)):
            raise InvalidParameterError("MultipleShooting.integrator",
                                        "must be RK4, Exact or CVODES", self.integrator)

    def discretise(self, problem: Problem, layout: Layout, symbols: Symbols,
                   lagrange: ca.SX | None) -> Discretisation:
        model = problem.model
        K = layout.n_intervals
        U = ca.MX.sym("U", model.nu, K)
        X, P, T = symbols.states, symbols.parameters, symbols.durations
        spec = self.integrator
        p0 = problem.parameter_values()
        functions: dict[int, Any] = {}
        xf_parts, qf_parts = [], []
        for s in range(layout.n_stages):
            k0, k1 = layout.span(s)
            n = k1 - k0
            stage_model = problem.stage_model(s)
            h = T[s] / problem.stages[s].intervals
            stage_lagrange = _stage_lagrange(problem, s, lagrange)
            if isinstance(spec, Exact):
                spec.check(stage_model, stage_lagrange)
                if id(stage_model) not in functions:
                    functions[id(stage_model)] = spec.transition(stage_model,
                                                                 _interval_bound(problem), p0)
                phi, gu, gc = functions[id(stage_model)](h, P)
                xf_parts.append(ca.mtimes(phi, X[:, k0:k1]) + ca.mtimes(gu, U[:, k0:k1])
                                + ca.repmat(gc, 1, n))
                qf_parts.append(ca.MX.zeros(1, n))
                continue
            key = id(stage_model) if stage_lagrange is None else (id(stage_model), s)
            if key not in functions:
                functions[key] = spec.interval(stage_model, stage_lagrange)
            F = functions[key]
            xs, qs = F.map(n)(X[:, k0:k1], U[:, k0:k1], symbols.node_times[:, k0:k1],
                              ca.repmat(h, 1, n), ca.repmat(P, 1, n))
            xf_parts.append(xs)
            qf_parts.append(qs)

        def samples(stage: int, enforce: str) -> list[tuple[Any, Any, Any]]:
            k0, k1 = layout.span(stage)
            t = symbols.node_times
            left = (X[:, k0:k1], U[:, k0:k1], t[:, k0:k1])
            if enforce == "intervals":
                return [left, (X[:, k0 + 1:k1 + 1], U[:, k0:k1], t[:, k0 + 1:k1 + 1])]
            return [left, (X[:, k1], U[:, k1 - 1], t[:, k1])]

        return Discretisation(inputs=U, input_columns=1, end_states=ca.horzcat(*xf_parts),
                              running_costs=ca.horzcat(*qf_parts), samples=samples)

    def extra_guess(self, problem: Problem, layout: Layout, durations: np.ndarray,
                    states: np.ndarray, inputs: np.ndarray) -> dict[str, np.ndarray]:
        return {}
