"""Scaled variables, gap-free seeded refinements and the independent solver's touch points
(issue 9, items 2 and 3).

References are independent of IPOPT: the KKT conditions of the unscaled NLP evaluated with
CasADi's own derivatives, velocity-step sway cancellation (two steps half a period apart,
three a sixth of a period apart), the closed forms (22)-(24), numpy's matrix exponential and
the switching-time Newton of :mod:`crane_ocp.global_check`.
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

from crane_ocp import errors
from crane_ocp.adjoint import expm
from crane_ocp.cli.main import main
from crane_ocp.global_check import LinearMove, independent_optimum
from crane_ocp.integrators import Exact
from crane_ocp.models import linear_pendulum
from crane_ocp.patterns import bang_off_bang_angles
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems.acceleration import acceleration_problem
from crane_ocp.problems.transfer import TransferSolver, TransferSpec, solve_transfer
from crane_ocp.structure import refine
from crane_ocp.transcription import MultipleShooting, SolverOptions, build

TIGHT = {"tolerance": 1e-12, "constraint_tolerance": 1e-12}


# ---------------------------------------------------------------------- specification
def test_scales_are_validated_by_name():
    model = linear_pendulum()
    stage = Stage(FreeTime(5.0), 10, input_bounds={"acceleration": (-1.0, 1.0)})
    with pytest.raises(errors.InvalidParameterError, match="scales"):
        Problem(model, [stage], scales={"height": 1.0})
    with pytest.raises(errors.InvalidParameterError, match=r"scales\['speed'\]"):
        Problem(model, [stage], scales={"speed": -3.0})
    with pytest.raises(errors.InvalidParameterError, match="FreeTime.scale"):
        FreeTime(1.0, scale=0.0)


def test_nominal_magnitudes_come_from_scales_then_bounds_then_one():
    model = linear_pendulum()
    stage = Stage(FreeTime(5.0), 10, input_bounds={"acceleration": (-0.5, 2.0)},
                  state_bounds={"speed": (0.0, 3.0)})
    problem = Problem(model, [stage], initial_state={"position": 0.0},
                      final_state={"position": 40.0}, scales={"sway_angle": 0.1})
    assert problem.nominal("sway_angle") == 0.1  # given
    assert problem.nominal("position") == 40.0  # largest boundary value
    assert problem.nominal("speed") == 3.0  # largest bound
    assert problem.nominal("acceleration") == 2.0
    assert problem.nominal("sway_rate") == 1.0  # nothing to go by


# ------------------------------------------------------------- scaled = unscaled optimum
@pytest.mark.parametrize("scaling", [True, False])
def test_scaled_solution_and_multipliers_meet_the_unscaled_kkt_conditions(scaling):
    """The scaled NLP's point, read back in SI units, satisfies the KKT conditions of the
    unscaled NLP (CasADi's AD of it, not the assembled scaled derivatives): the variable,
    row and objective scales are undone correctly in the multipliers too."""
    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   intervals=60)
    assert problem.scales  # the ready-made problem declares its magnitudes
    transcribed = build(problem, MultipleShooting(),
                        options=SolverOptions(scaling=scaling, **TIGHT))
    solution = transcribed.solve()
    assert solution.success
    nlp = transcribed.nlp
    x, p = nlp["x"], nlp["p"]
    kkt = ca.Function("kkt", [x, p], [ca.gradient(nlp["f"], x), ca.jacobian(nlp["g"], x)])
    raw = solution.nlp_point
    grad, jac = (np.asarray(v) for v in kkt(raw["x"], solution.parameters))
    stationarity = grad.ravel() + jac.T @ raw["lam_g"] + raw["lam_x"]
    # 1e-9: the tolerance 1e-12 of the scaled NLP, times its largest scale factors (the
    # move length and the objective's gradient, both within 1e3)
    assert float(np.max(np.abs(stationarity))) < 1e-9
    unscaled = build(problem, MultipleShooting(),
                     options=SolverOptions(scaling=False, **TIGHT)).solve()
    assert abs(solution.final_time - unscaled.final_time) < 1e-9
    np.testing.assert_allclose(solution.costates, unscaled.costates, rtol=1e-6,
                               atol=1e-6 * float(np.max(np.abs(unscaled.costates))))


def test_a_problem_without_magnitudes_is_solved_unscaled():
    """No ``scales`` and no ``FreeTime.scale``: the NLP IPOPT sees is the unscaled one
    (unit scales), so problems written before scaling solve exactly as they did."""
    model = linear_pendulum()
    problem = Problem(model, [Stage(FreeTime(6.0), 40,
                                    input_bounds={"acceleration": (-1.0, 1.0)},
                                    state_bounds={"speed": (0.0, 3.0)})],
                      initial_state={"position": 0, "speed": 0, "sway_angle": 0, "sway_rate": 0},
                      final_state={"speed": 3.0, "sway_angle": 0, "sway_rate": 0})
    transcribed = build(problem, MultipleShooting())
    d, r, s = transcribed.backend.scaling(problem, problem.parameter_values(None),
                                          np.ones(transcribed.n_w))
    assert np.all(d == 1.0) and np.all(r == 1.0) and s == 1.0


# ------------------------------------------------------------------- extreme magnitudes
@pytest.fixture
def cli_json(capsys):
    def run(argv):
        code = main(argv + ["--json"])
        return code, json.loads(capsys.readouterr().out)
    return run


@pytest.mark.slow
@pytest.mark.parametrize("argv, reference", [
    # two velocity steps half a period apart: T = P/2 + vmax / (2 a)
    (["--rope-length", "1000", "--max-speed", "0.001", "--max-accel", "1e4", "--mode",
      "bang-off-bang"], lambda l: math.pi * math.sqrt(l / 9.81) + 0.001 / 2e4),
    # three steps a sixth of a period apart at 100 m/s: T = P/3 + vmax / a
    (["--rope-length", "0.05", "--max-speed", "100", "--max-accel", "1e4"],
     lambda l: 2 * math.pi * math.sqrt(l / 9.81) / 3 + 100 / 1e4)])
def test_extreme_accelerations_certify_at_their_velocity_step_times(argv, reference,
                                                                    cli_json):
    code, data = cli_json(["accel", *argv])
    rope = float(argv[1])
    assert code == 0 and data["certified"] is True
    # 1e-9 s: the rounding of sums of arcs of 1e-8 s and 30 s is about 1e-14 s; the
    # margin covers the refinement's tolerance 1e-12 in units of the move time
    assert data["refined"]["final_time_s"] == pytest.approx(reference(rope), abs=1e-9)


def test_bang_off_bang_eta_has_no_cancellation_for_short_pulses():
    # eta = pi - xi (eq. (22)); 1 - cos(xi) rounds to 0 for xi = 5e-9 rad (eta was pi)
    for speed, accel in ((0.001, 1e4), (3.0, 1.0), (1.0, 1e3)):
        xi, eta = bang_off_bang_angles(rope_length=1000.0, max_speed=speed, max_acceleration=accel)
        assert eta == pytest.approx(math.pi - xi, abs=1e-15)  # two ulps of pi


def test_exact_propagation_keeps_short_intervals_exact_beside_long_ones():
    """Squarings chosen for 16 s intervals, applied to a 1e-8 s one: squaring I + E rounds
    E's entries against 1 (8 digits lost); squaring E as 2E + E^2 keeps them."""
    model = linear_pendulum()
    p = model.parameter_values(rope_length=1000.0)
    transition = Exact().transition(model, 16.0, p)
    a, b, c = (np.asarray(v, dtype=float) for v in model_matrices(model, p))
    for h in (1e-8, 7.93):
        phi, gamma, _ = (np.asarray(v, dtype=float) for v in transition(h, p))
        n = a.shape[0]
        joint = np.zeros((n + 1, n + 1))
        joint[:n, :n], joint[:n, n:] = a, b
        reference = expm(h * joint)
        np.testing.assert_allclose(phi - np.eye(n), reference[:n, :n] - np.eye(n),
                                   rtol=1e-12, atol=1e-14 * h)
        np.testing.assert_allclose(gamma, reference[:n, n:], rtol=1e-11, atol=1e-22)


def model_matrices(model, p):
    A, B, c = model.linear_matrices()
    return ca.Function("abc", [model.p], [A, B, c])(p)


# --------------------------------------------------------- independent solver, seeds
def test_a_touch_of_the_speed_limit_inside_an_arc_is_kept():
    """The LP's arcs start with a full-drive arc whose end exceeds vmax; the optimum
    touches the limit there. The Newton now inserts a touch point (a zero-length cruise)
    and converges to crane_ocp's certified optimum (before: not converged)."""
    spec = (37.79056272078098, 30.684259445468008, 2.5521706291278594, 0.9366272995363951)
    reference = independent_optimum(LinearMove.transfer(*spec))
    assert reference.converged
    speeds = np.cumsum(np.array(reference.durations) * np.array(reference.values))
    assert float(np.max(speeds)) <= spec[2] * (1 + 1e-9)
    result = solve_transfer(distance=spec[0], rope_length=spec[1], max_speed=spec[2],
                            max_acceleration=spec[3], baselines=False, nonlinear=False,
                            global_check=True)
    assert result.certified and result.global_check["passed"]
    # both are optima of the same switching-time problem to their KKT tolerances (1e-13
    # scaled), so they agree far inside the global check's tolerance (1e-8 periods)
    assert abs(result.final_time - reference.final_time) < 1e-9


def test_refine_rejects_an_unknown_guess():
    solver = TransferSolver(intervals=60)
    result = solver.solve_spec(TransferSpec(10.0, 20.0, 3.0, 1.0), baselines=False, nonlinear=False)
    with pytest.raises(errors.InvalidParameterError, match="guess"):
        refine(result.grid, guess="closed-form")


@pytest.mark.slow
def test_a_gap_free_start_refines_87_arcs_where_the_grid_start_stalls():
    """A 145 s move on a 6.8 m rope: the independent optimum has 87 arcs (a shock start to
    vmax and a dip every period). Refined from the grid's states it ended
    Solved_To_Acceptable_Level 7.2e-5 s slow after 465 iterations; from the arcs
    propagated exactly (guess="arcs") it converges to the independent optimum."""
    spec = TransferSpec(86.22295259536003, 6.797970770463799, 0.6017456980470375,
                        1.8058504502833894)
    grid = TransferSolver(intervals=spec.sized_intervals()).solve_spec(
        spec, baselines=False, nonlinear=False, refine_structure=False).grid
    reference = independent_optimum(LinearMove.transfer(spec.distance, spec.rope_length,
                                                        spec.max_speed,
                                                        spec.max_acceleration))
    assert reference.converged and len(reference.durations) == 87
    refined = refine(grid, reference.structure(), guess="arcs")
    assert refined.solution.status.status == "Solve_Succeeded" and refined.certified
    assert abs(refined.final_time - reference.final_time) < 1e-9
