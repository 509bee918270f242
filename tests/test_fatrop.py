"""Fatrop (``SolverOptions(solver="fatrop")``) against independent references.

References: Hong's closed-form acceleration time and switching times
(:mod:`crane_ocp.patterns`), IPOPT on the same transcription, and the KKT conditions of the
block-major NLP evaluated here, independently of both solvers, at the point and multipliers
read back from Fatrop's stage-wise NLP.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from crane_ocp.errors import InvalidParameterError
from crane_ocp.models import custom_model, linear_pendulum
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.problem import FreeTime, Lagrange, PathConstraint, Problem, Stage
from crane_ocp.problems.acceleration import acceleration_problem
from crane_ocp.structure import refine
from crane_ocp.transcription import (
    RK4,
    DirectCollocation,
    MultipleShooting,
    SolverOptions,
    build,
)
from crane_ocp.transcription import fatrop as fatrop_module

TIGHT = {"tolerance": 1e-10, "constraint_tolerance": 1e-10}


def kkt_residuals(transcribed, solution) -> tuple[float, float]:
    """Stationarity ``grad f + J^T lam_g + lam_x`` and bound/constraint violation of the
    block-major NLP at the solution, with CasADi's own derivatives of that NLP."""
    nlp = transcribed.nlp
    x, p = nlp["x"], nlp["p"]
    fun = ca.Function("kkt", [x, p], [ca.gradient(nlp["f"], x), ca.jacobian(nlp["g"], x), nlp["g"]])
    raw = solution.nlp_point
    grad, jac, g = fun(raw["x"], solution.parameters)
    stationarity = (np.asarray(grad).ravel() + np.asarray(jac.T @ ca.DM(raw["lam_g"])).ravel()
                    + raw["lam_x"])
    bounds = transcribed.bounds(solution.problem)
    g = np.asarray(g).ravel()
    violation = max(np.max(bounds["lbg"] - g), np.max(g - bounds["ubg"]),
                    np.max(bounds["lbx"] - raw["x"]), np.max(raw["x"] - bounds["ubx"]), 0.0)
    return float(np.max(np.abs(stationarity))), float(violation)


def closed_form(mode: str, rope: float = 20.0, speed: float = 3.0, accel: float = 1.0):
    angles = bang_bang_angles if mode == "bang-bang" else bang_off_bang_angles
    xi, eta = angles(rope_length=rope, max_speed=speed, max_acceleration=accel)
    w = math.sqrt(9.81 / rope)
    return (2 * xi + eta) / w, (xi / w, (xi + eta) / w)


def speed_limited_transfer(intervals: int) -> Problem:
    """A rest-to-rest move whose speed limit (a path constraint, imposed at both ends of
    every interval) is active on the cruise arc."""
    model = linear_pendulum()
    limit = PathConstraint(model.symbol("speed") - 1.2, name="speed limit")
    rest = {"speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}
    return Problem(
        model,
        [Stage(FreeTime(12.0), intervals, input_bounds={"acceleration": (-1.0, 1.0)},
               path_constraints=(limit,))],
        initial_state={"position": 0.0, **rest}, final_state={"position": 10.0, **rest},
        parameters={"rope_length": 7.0})


@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_acceleration_optimum_equals_ipopt_and_closed_form(mode):
    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   mode=mode, intervals=100)
    method = MultipleShooting(RK4())
    ipopt = build(problem, method, options=SolverOptions(**TIGHT)).solve()
    fatrop = build(problem, method, options=SolverOptions(solver="fatrop", **TIGHT)).solve()
    assert ipopt.success
    assert fatrop.success, fatrop.status
    assert "Fatrop" in fatrop.status.message and "fallback" not in fatrop.status.message
    assert abs(fatrop.objective - ipopt.objective) <= 1e-8 * ipopt.objective
    exact, _ = closed_form(mode)
    # The grid optimum is within one interval (h = T / N) of the closed form.
    assert abs(fatrop.final_time - exact) < fatrop.final_time / 100


def test_multipliers_satisfy_the_kkt_conditions_and_match_ipopt():
    """The costates read back from Fatrop include the share of the end-node path constraints
    (written at F(x_k, u_k) in Fatrop's NLP): the KKT conditions of the block-major NLP hold
    with them, and they are IPOPT's."""
    problem = speed_limited_transfer(60)  # (at N = 40 IPOPT stops at "infeasible")
    method = MultipleShooting(RK4())
    tp_i = build(problem, method, options=SolverOptions(**TIGHT))
    tp_f = build(problem, method, options=SolverOptions(solver="fatrop", **TIGHT))
    ipopt, fatrop = tp_i.solve(), tp_f.solve()
    assert ipopt.success and fatrop.success and "fallback" not in fatrop.status.message
    stationarity, violation = kkt_residuals(tp_f, fatrop)
    # Fatrop relaxes the bounds by 1e-8 |b| (|b| <= 1.2 here); its point, projected onto
    # them, meets the constraints to about that.
    assert stationarity < 1e-8 and violation < 2e-8
    assert abs(fatrop.objective - ipopt.objective) <= 1e-8 * ipopt.objective
    scale = np.max(np.abs(ipopt.costates))
    assert np.max(np.abs(fatrop.costates - ipopt.costates)) < 1e-5 * scale
    m_i, m_f = tp_i.multipliers(ipopt), tp_f.multipliers(fatrop)
    assert m_f.keys() == m_i.keys()
    assert np.max(np.abs(m_f["path[0][0]"])) > 1e-3  # the limit is active
    v_i, v_f = tp_i.variables(ipopt), tp_f.variables(fatrop)
    assert {k: v.shape for k, v in v_f.items()} == {k: v.shape for k, v in v_i.items()}
    assert np.max(np.abs(v_f["states"] - v_i["states"])) < 1e-5
    # A Fatrop solution warm-starts the same built problem.
    again = tp_f.solve(initial_guess=fatrop)
    assert again.success and again.iterations <= fatrop.iterations
    assert again.objective == pytest.approx(fatrop.objective, rel=1e-9)


def test_collocation_equals_ipopt():
    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   intervals=30)
    method = DirectCollocation(3)
    ipopt = build(problem, method, options=SolverOptions(**TIGHT)).solve()
    tp = build(problem, method, options=SolverOptions(solver="fatrop", **TIGHT))
    fatrop = tp.solve()
    assert fatrop.success and "fallback" not in fatrop.status.message
    assert abs(fatrop.objective - ipopt.objective) <= 1e-8 * ipopt.objective
    stationarity, violation = kkt_residuals(tp, fatrop)
    assert stationarity < 1e-8 and violation < 5e-8  # bound relaxation 1e-8 |b|, |b| <= 3


def test_multi_stage_refinement_reaches_the_closed_form():
    """structure.refine's problem has one stage per arc, each with its own free duration
    (all carried along as states); the minimum-principle certificate uses the costates."""
    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   intervals=60)
    grid = build(problem, MultipleShooting(RK4())).solve()
    options = SolverOptions(solver="fatrop", tolerance=1e-12, constraint_tolerance=1e-12,
                            fatrop_extra={"mu_init": 1e-6})
    refinement = refine(grid, options=options)
    solution = refinement.solution
    assert len(solution.stage_durations) == 3
    assert solution.success and "fallback" not in solution.status.message
    exact, switches = closed_form("bang-bang")
    assert abs(solution.final_time - exact) < 1e-9
    assert np.max(np.abs(np.cumsum(solution.stage_durations)[:2] - switches)) < 1e-9
    assert refinement.certificate.passed(terminal=1e-10, switching=1e-6)


def test_fatrop_failure_falls_back_to_ipopt_and_says_so():
    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   intervals=40)
    method = MultipleShooting(RK4())
    ipopt = build(problem, method).solve()
    options = SolverOptions(solver="fatrop", fatrop_extra={"max_iter": 1})
    fallback = build(problem, method, options=options).solve()
    assert fallback.success
    assert fallback.status.message.startswith("Fatrop failed (Fatrop_Failed")
    assert "IPOPT fallback: optimal" in fallback.status.message
    assert fallback.iterations == ipopt.iterations
    assert fallback.objective == pytest.approx(ipopt.objective, rel=1e-12)


def test_infeasible_problem_fails_with_both_solvers():
    model = custom_model("double_integrator", ["position", "speed"], ["acceleration"],
                         lambda x, u, p: [x[1], u[0]])
    problem = Problem(model, [Stage(2.0, 20, input_bounds={"acceleration": (-1.0, 1.0)})],
                      initial_state={"position": 0.0, "speed": 0.0},
                      final_state={"position": 10.0, "speed": 0.0},  # needs 2 sqrt(10) s
                      cost=Lagrange(model.u[0] ** 2))
    options = SolverOptions(solver="fatrop", max_iterations=200)
    solution = build(problem, options=options).solve()
    assert not solution.success
    assert solution.status.message.startswith("Fatrop failed")
    assert "IPOPT fallback: " in solution.status.message
    assert solution.status.status in ("Infeasible_Problem_Detected", "Restoration_Failed",
                                      "Maximum_Iterations_Exceeded")


def test_unknown_solver_is_rejected():
    with pytest.raises(InvalidParameterError, match=r"SolverOptions\.solver"):
        SolverOptions(solver="snopt")
    with pytest.raises(InvalidParameterError, match=r"SolverOptions\.hessian"):
        SolverOptions(solver="fatrop", hessian="limited-memory")


def test_a_structure_fatrop_refuses_falls_back_to_ipopt(monkeypatch):
    def refuse(transcribed):
        raise RuntimeError("Fatrop: specified structure of A does not correspond")

    monkeypatch.setattr(fatrop_module, "FatropNLP", refuse)
    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   intervals=20)
    ipopt = build(problem).solve()
    solution = build(problem, options=SolverOptions(solver="fatrop")).solve()
    assert solution.success
    assert solution.status.message.startswith("Fatrop could not be built (Fatrop: specified")
    assert solution.objective == pytest.approx(ipopt.objective, rel=1e-12)
