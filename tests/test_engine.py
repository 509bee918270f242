"""The multiple-shooting engine against independent references.

References: closed-form solutions of the double integrator and the pendulum (sin/cos), a
plain numpy RK4 of Ban et al.'s eq. (16), dense CVODES re-simulation.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from crane_ocp import errors
from crane_ocp.integrators import rk4_steps
from crane_ocp.models import custom_model, linear_pendulum, overhead_crane
from crane_ocp.problem import FreeTime, PathConstraint, Problem, Stage
from crane_ocp.simulate import PiecewiseConstant, simulate
from crane_ocp.structure import Structure, certify, detect_structure, refine
from crane_ocp.transcription import RK4, Exact, MultipleShooting, SolverOptions, build, solve


def double_integrator():
    return custom_model("double_integrator", [("position", "m"), ("speed", "m/s")],
                        [("acceleration", "m/s^2")], lambda x, u, p: [x[1], u[0]])


def nonlinear_double_integrator():
    return custom_model("nl", ["position", "speed"], ["acceleration"],
                        lambda x, u, p: [x[1], ca.sin(u[0])])


def rest_to_rest(model, distance: float, accel: float, intervals: int = 40, **stage_kw):
    return Problem(
        model,
        [Stage(FreeTime(2.0), intervals, input_bounds={"acceleration": (-accel, accel)},
               **stage_kw)],
        initial_state={"position": 0.0, "speed": 0.0},
        final_state={"position": distance, "speed": 0.0})


@pytest.mark.parametrize(("distance", "accel"), [(1.0, 1.0), (10.0, 0.5), (3.0, 2.0)])
def test_user_model_double_integrator_reaches_closed_form(distance, accel):
    problem = rest_to_rest(double_integrator(), distance, accel)
    grid = solve(problem)
    assert grid.success, grid.status
    result = refine(grid)
    exact = 2.0 * math.sqrt(distance / accel)
    # Grid: piecewise-constant inputs on 40 intervals; the optimum is representable only
    # approximately unless the switch falls on a node.
    assert abs(grid.final_time - exact) < 2e-2 * exact
    # Refined: exact propagation of a linear model, IPOPT tolerance 1e-12.
    assert result.structure.sequence == "+ -"
    assert abs(result.final_time - exact) < 1e-9
    assert abs(result.switch_times[0] - exact / 2) < 1e-9
    assert result.certificate.passed()


@pytest.mark.parametrize(("intervals", "speed"), [(10, 0.5), (7, 0.3), (25, 0.5)])
def test_speed_limit_reached_inside_the_first_interval(intervals, speed):
    """Rest to rest over D = 20 m with |u| <= 1 m/s^2 and |speed| <= vmax on a coarse grid: the
    speed limit is reached after vmax / a = 0.3 or 0.5 s, inside the first interval (about
    4 s), so the grid cannot show the accelerating arc. The structure detector must still
    start the cruise on its bound (never at the initial speed 0) and estimate the entry and
    exit arcs from the first and last interval; the refinement then lands on the closed form
    T = D / vmax + vmax / a, with switches at vmax / a and D / vmax."""
    distance, accel = 20.0, 1.0
    problem = rest_to_rest(double_integrator(), distance, accel, intervals=intervals,
                           state_bounds={"speed": (-speed, speed)})
    grid = solve(problem)
    assert grid.success, grid.status
    detected = detect_structure(grid)
    assert detected.arcs[0].held_states == () and detected.arcs[-1].held_states == ()
    result = refine(grid)
    assert result.certified, result.certificate
    assert result.structure.nonempty().sequence == "+ 0 -"
    assert [a.held_states for a in result.structure.nonempty().arcs][1] == (("speed", speed),)
    assert abs(result.final_time - (distance / speed + speed / accel)) < 1e-9
    assert np.allclose(result.switch_times, [speed / accel, distance / speed], atol=1e-9)


def test_exact_propagator_matches_sin_cos_solution():
    model = linear_pendulum()
    l, g = 12.0, 9.81
    w = math.sqrt(g / l)
    F = Exact().transition(model, 3.0, model.parameter_values(rope_length=l))
    x0 = np.array([0.3, 0.7, 0.02, -0.01])
    u, h = 0.8, 2.7
    Phi, Gu, Gc = (np.asarray(block, dtype=float) for block in F(h, [l, g]))
    xf = Phi @ x0 + Gu[:, 0] * u + Gc.ravel()
    # phi'' + w^2 phi = -u/l: phi = phi_c + (phi0 - phi_c) cos wt + phi0'/w sin wt
    phi_c = -u / g
    phi = phi_c + (x0[2] - phi_c) * math.cos(w * h) + x0[3] / w * math.sin(w * h)
    dphi = -(x0[2] - phi_c) * w * math.sin(w * h) + x0[3] * math.cos(w * h)
    expected = [x0[0] + x0[1] * h + u * h * h / 2, x0[1] + u * h, phi, dphi]
    np.testing.assert_allclose(xf, expected, rtol=0, atol=1e-14)


def test_grid_error_falls_as_intervals_grow():
    from crane_ocp.problems.acceleration import AccelerationSolver, analytic_switching

    exact = analytic_switching(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                               mode="bang-bang").final_time
    errs = []
    for n in (25, 50, 100, 200):
        res = AccelerationSolver(mode="bang-bang", intervals=n).solve(
            rope_length=20.0, max_speed=3.0, max_acceleration=1.0, refine_structure=False)
        assert res.grid.success
        errs.append(res.grid.final_time - exact)
    # The grid optimum is feasible for the exact problem only up to RK4 error, and a
    # restriction of it to piecewise-constant inputs: it is never meaningfully faster.
    assert min(errs) > -1e-7
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False)), errs
    assert errs[-1] < errs[0] / 4


def test_parametric_resolve_equals_fresh_build():
    problem = rest_to_rest(double_integrator(), 4.0, 1.0)
    built = build(problem)
    first = built.solve()
    other = problem.with_(final_state={"position": 9.0, "speed": 0.0})
    resolved = built.solve(problem=other, initial_guess=first)
    fresh = solve(other)
    assert resolved.success and fresh.success
    assert abs(resolved.final_time - fresh.final_time) < 1e-8
    # A problem of another structure is refused instead of silently solved.
    with pytest.raises(errors.InvalidParameterError, match="structure"):
        built.solve(problem=rest_to_rest(double_integrator(), 4.0, 1.0, intervals=10))


def test_close_start_reaches_the_same_optimum_in_fewer_iterations():
    # Hong's bang-bang acceleration problem (closed form 5.700637 s at l = 20 m), re-solved for
    # a neighbouring rope length from the last solution: IPOPT's default barrier start (0.1)
    # pushes the good start away from the bounds; the close start keeps it.
    from crane_ocp.problems.acceleration import acceleration_problem

    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   intervals=100)
    built = build(problem, MultipleShooting(Exact()))
    previous = built.solve(parameters={"rope_length": 20.0})
    cold = built.solve(parameters={"rope_length": 20.5})
    close = built.solve(parameters={"rope_length": 20.5}, initial_guess=previous, close_start=True)
    assert cold.success and close.success
    # IPOPT's tol 1e-8 bounds the KKT error of the scaled NLP (objective T / T_guess): the
    # complementarity of the ~200 input bounds, each up to 1e-8 of the move time, lets the
    # final time move by up to about 200 * 1e-8 * 6 s = 1.2e-5 s (measured 1.8e-6 s), far below
    # the grid's own error against the closed form (about 2e-4 s at N = 100).
    assert abs(close.final_time - cold.final_time) < 1.2e-5
    assert close.iterations < cold.iterations


def test_pendulum_parameters_stay_symbolic():
    from crane_ocp.problems.acceleration import acceleration_problem

    problem = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    built = build(problem)
    a = built.solve(parameters={"rope_length": 7.0})
    b = solve(problem.with_(parameters={"rope_length": 7.0, "gravity": 9.81}))
    assert a.success and b.success
    assert abs(a.final_time - b.final_time) < 1e-9


def test_infeasible_problem_reports_failure():
    model = double_integrator()
    problem = Problem(
        model,
        [Stage(2.0, 20, input_bounds={"acceleration": (-1.0, 1.0)})],  # needs >= 2 sqrt(10) s
        initial_state={"position": 0.0, "speed": 0.0},
        final_state={"position": 10.0, "speed": 0.0},
        cost=__import__("crane_ocp.problem", fromlist=["Lagrange"]).Lagrange(model.u[0] ** 2))
    result = solve(problem, options=SolverOptions(max_iterations=200))
    assert not result.success
    assert result.status.status in ("Infeasible_Problem_Detected", "Restoration_Failed",
                                    "Maximum_Iterations_Exceeded")
    with pytest.raises(errors.SolverFailedError):
        result.require_success()


@pytest.mark.parametrize("stage_kw", [{"input_bounds": {"acceleration": (0.0, 0.0)}},
                                      {"fixed_inputs": {"acceleration": 0.0}}])
def test_bounds_that_leave_no_room_are_infeasible_not_slow(stage_kw):
    """With IPOPT's default bound relaxation (1e-8) this move 'succeeds' with inputs of 1e-8
    m/s^2 and a final time of 1.3e5 s; crane_ocp keeps the user's bounds exact."""
    problem = Problem(double_integrator(), [Stage(FreeTime(2.0), 40, **stage_kw)],
                      initial_state={"position": 0.0, "speed": 0.0},
                      final_state={"position": 4.0, "speed": 0.0})
    result = solve(problem)
    assert not result.success
    assert result.status.status == "Infeasible_Problem_Detected"
    relaxed = solve(problem, options=SolverOptions(bound_relax_factor=1e-8))
    assert relaxed.final_time > 1e4  # what the relaxation would have reported as optimal


def test_whole_interval_path_constraint_holds_under_dense_simulation():
    """Speed limit as a path inequality: speed is affine in time inside an interval, so the
    two ends of every interval bound it everywhere; dense CVODES re-simulation confirms."""
    model = linear_pendulum()
    speed_limit = 1.2
    constraint = PathConstraint(model.symbol("speed") - speed_limit, name="speed limit")
    problem = Problem(
        model,
        [Stage(FreeTime(12.0), 60, input_bounds={"acceleration": (-1.0, 1.0)},
               path_constraints=(constraint,))],
        initial_state={"position": 0.0, "speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0},
        final_state={"position": 10.0, "speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0},
        parameters={"rope_length": 7.0})
    result = solve(problem)
    assert result.success
    _, speed = result.sample("speed", grid="node")
    assert speed.max() == pytest.approx(speed_limit, abs=1e-6)  # the limit is active
    assert result.max_path_violation(points_per_interval=30) < 1e-9


def test_certificate_detects_a_wrong_structure():
    from crane_ocp.problems.acceleration import solve_acceleration

    res = solve_acceleration(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    good = res.refinement.certificate
    assert good.passed()
    # Claim the opposite bound on every arc: the switching function contradicts it.
    swapped = tuple(
        type(a)(a.stage, a.start, a.end,
                tuple({"upper": "lower", "lower": "upper"}[lv] for lv in a.levels), a.values)
        for a in res.refinement.structure.arcs)
    bad = certify(res.refinement.solution, Structure(swapped, res.refinement.structure
                                                     .input_names))
    assert bad.sign_violation > 0.5
    assert not bad.passed()
    # Claim the input is strictly inside its bounds on every arc (an unresolved structure):
    # no switch and no bound arc is left to check, but sigma is far from the zero that an
    # interior (singular) arc needs: |sigma| / (|lambda|^T |df/du|), at most 1, is above 0.5.
    interior = tuple(type(a)(a.stage, a.start, a.end, ("interior",), a.values)
                     for a in res.refinement.structure.arcs)
    vacuous = certify(res.refinement.solution, Structure(interior, res.refinement.structure
                                                         .input_names))
    assert vacuous.switching_residual == 0.0 and vacuous.sign_violation == 0.0
    assert vacuous.singular_residual > 0.5
    assert not vacuous.passed()
    assert good.singular_residual == 0.0


def _rk4_numpy_crane(x0, voltages, duration, p, steps):
    """Eq. (16) of Ban et al. written out by hand, integrated by classical RK4."""
    rx, kx, tx, ry, ky, ty, rz, kz, tz, g = p

    def f(x, u):
        return np.array([
            x[1], (rx * kx * u[0] - x[1]) / tx,
            x[3], (ry * ky * u[1] - x[3]) / ty,
            x[5], (rz * kz * u[2] - x[5]) / tz,
            x[7], -g * (x[6] - x[0]) / x[4],
            x[9], -g * (x[8] - x[2]) / x[4]])

    return rk4_steps(lambda x: f(x, voltages), np.array(x0, dtype=float), duration, steps)


def test_overhead_crane_matches_independent_rk4():
    model = overhead_crane()
    p = model.parameter_values()
    x0 = [0, 0, 0, 0, 10.0, 0, 0.05, 0, -0.03, 0]
    profile = PiecewiseConstant([3.0, 2.5], [[8.0, -5.0], [4.0, 6.0], [2.0, -3.0]])
    traj = simulate(model, profile, x0, p, points_per_arc=2, abstol=1e-13, reltol=1e-13)
    x = _rk4_numpy_crane(x0, profile.values[:, 0], 3.0, p, 6000)
    x = _rk4_numpy_crane(x, profile.values[:, 1], 2.5, p, 5000)
    np.testing.assert_allclose(traj.final_state, x, rtol=0, atol=1e-8)


def test_rk4_steps_is_the_classical_scheme():
    # On x' = x one RK4 step of h = 1 is the Taylor polynomial 1 + 1 + 1/2 + 1/6 + 1/24.
    assert rk4_steps(lambda x: x, 1.0, 1.0, 1) == pytest.approx(65 / 24, rel=1e-15)
    with pytest.raises(errors.InvalidParameterError):
        rk4_steps(lambda x: x, 1.0, 1.0, 0)


def test_overhead_crane_time_optimal_trolley_move_is_consistent():
    """A small 3D problem through the engine: trolley move with voltage bounds; the refined
    switching structure is certified by the minimum principle and re-simulation."""
    model = overhead_crane()
    vmax = 10.0
    rope = 8.0
    state0 = dict(trolley_position=0, trolley_speed=0, girder_position=0, girder_speed=0,
                  rope_length=rope, rope_speed=0, load_x=0, load_x_speed=0, load_y=0,
                  load_y_speed=0)
    final = dict(state0, trolley_position=4.0, load_x=4.0)
    bounds = {"trolley_voltage": (-vmax, vmax), "girder_voltage": (0.0, 0.0),
              "hoist_voltage": (0.0, 0.0)}
    problem = Problem(model, [Stage(FreeTime(8.0), 60, input_bounds=bounds)],
                      initial_state=state0, final_state=final)
    grid = solve(problem, MultipleShooting(RK4(4)))
    assert grid.success, grid.status
    refined = refine(grid, intervals_per_arc=3)
    assert refined.success
    assert refined.final_time <= grid.final_time + 1e-6
    assert refined.certificate.terminal_error < 1e-9
    assert refined.certificate.sign_violation < 1e-6
    assert refined.certificate.switching_residual < 1e-6


def test_solution_is_immutable_and_sampled_with_names():
    result = solve(rest_to_rest(double_integrator(), 2.0, 1.0, intervals=10))
    with pytest.raises(ValueError):
        result.states[0, 0] = 1.0
    t, v = result.sample("speed", grid="control")
    assert t.shape == v.shape == (10,)
    t, v = result.sample("speed", grid="dense", points_per_interval=5)
    assert t.shape == v.shape == (50,)
    t, v = result.sample(result.model.x[0] + result.model.x[1], grid="node")
    assert v.shape == (11,)
    with pytest.raises(errors.InvalidParameterError, match="not a state"):
        result.sample("sway")


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: FreeTime(-1.0), "FreeTime.guess"),
        (lambda: FreeTime(1.0, lower=2.0, upper=1.0), "FreeTime.upper"),
        (lambda: Stage(1.0, intervals=0), "Stage.intervals"),
        (lambda: Stage(float("nan")), "Stage.duration"),
        (lambda: Stage(1.0, input_bounds={"acceleration": (1.0, -1.0)}), "lower bound"),
        (lambda: rest_to_rest(double_integrator(), 1.0, 1.0,
                              state_bounds={"position": (0.0, 0.5)}), "final_state"),
        (lambda: linear_pendulum().parameter_values(rope_length=-2.0), "rope_length"),
        (lambda: linear_pendulum().parameter_values(rope_length=float("nan")), "rope_length"),
        (lambda: linear_pendulum().parameter_values(rope=2.0), "unknown"),
        (lambda: SolverOptions(tolerance=0.0), "tolerance"),
        (lambda: build(rest_to_rest(nonlinear_double_integrator(), 1, 1),
                       MultipleShooting(Exact())), "Exact needs a linear model"),
        (lambda: Stage(1.0, input_bounds={"acceleration": (-1.0,)}), "two numbers"),
        (lambda: Stage(1.0, input_bounds={"acceleration": 1.0}), "two numbers"),
        (lambda: Stage(1.0, input_bounds=[(-1.0, 1.0)]), "must be a mapping"),
        (lambda: Problem(double_integrator(), [Stage(1.0)], initial_state=[0.0, 0.0]),
         "initial_state .* must be a mapping"),
        (lambda: custom_model("m", ["a", "b"], ["u"], lambda x, u, p: [x[1]]),
         r"must return 2 derivatives .* it returned 1"),
        (lambda: custom_model("m", ["a", "b"], ["u"], lambda x, u, p: [x[1], u[0], 0.0]),
         "it returned 3"),
        (lambda: custom_model("m", ["a", "b"], ["u"], lambda x, u, p: None),
         "calling it with symbols failed"),
        (lambda: custom_model("m", ["a", "b"], ["u"], lambda x, u, p: [x[1], p[0]]),
         r"no parameters\); calling it with symbols failed")])
def test_bad_input_is_rejected_before_any_solve(make, match):
    with pytest.raises(errors.CraneOCPError, match=match):
        make()


def test_detected_switch_estimate_is_subgrid():
    model = double_integrator()
    grid = solve(rest_to_rest(model, 5.0, 1.0, intervals=15))
    structure = detect_structure(grid)
    h = grid.final_time / 15
    exact_switch = math.sqrt(5.0)
    assert structure.sequence == "+ -"
    assert abs(structure.switch_times[0] - exact_switch) < 0.1 * h


def test_lagrange_cost_fixed_time_matches_minimum_energy_closed_form():
    """min int u^2 dt, rest to rest over D in fixed T: u = 6D/T^2 (1 - 2t/T), cost 12 D^2/T^3.
    With piecewise-constant inputs the discrete optimum approaches it as O(1/N^2)."""
    from crane_ocp.problem import Lagrange

    model = double_integrator()
    distance, horizon = 2.0, 3.0
    exact = 12 * distance**2 / horizon**3
    costs = []
    for n in (20, 40):
        problem = Problem(
            model, [Stage(horizon, n)],
            initial_state={"position": 0.0, "speed": 0.0},
            final_state={"position": distance, "speed": 0.0},
            cost=Lagrange(model.u[0] ** 2))
        result = solve(problem, MultipleShooting(RK4(1)))
        assert result.success
        costs.append(result.objective)
    # The discrete problem restricts u, so its cost is above the continuous optimum, and the
    # gap shrinks by about 4 when N doubles.
    assert exact < costs[1] < costs[0]
    assert (costs[0] - exact) / (costs[1] - exact) == pytest.approx(4.0, rel=0.05)


def test_mayer_cost_and_cvodes_integrator():
    """max x(T) from rest with |u| <= a in fixed T: full acceleration, x(T) = a T^2 / 2."""
    from crane_ocp.problem import Mayer
    from crane_ocp.transcription import CVODES

    model = double_integrator()
    problem = Problem(
        model, [Stage(2.0, 10, input_bounds={"acceleration": (-0.5, 0.5)})],
        initial_state={"position": 0.0, "speed": 0.0},
        cost=Mayer(-model.x[0]))
    for method in (MultipleShooting(RK4(1)), MultipleShooting(CVODES()), MultipleShooting(Exact())):
        # IPOPT relaxes variable bounds by its bound_relax_factor (1e-8, relative), so the
        # input may exceed 0.5 by ~5e-9 and x(T) = 1 by ~2e-9.
        result = solve(problem, method, options=SolverOptions(tolerance=1e-12))
        assert result.success
        assert -result.objective == pytest.approx(0.5 * 2.0**2 / 2, abs=5e-9)
        np.testing.assert_allclose(result.inputs, 0.5, atol=1e-8)


def test_refinement_holds_an_active_path_constraint_by_an_input_law():
    """A speed-commanded drive v' = (u - v)/tau with |v'| <= a as a path constraint: with a
    piecewise-constant u the acceleration decays inside every interval, so the grid is only
    first-order accurate; the refinement detects the arcs on which the constraint holds u,
    makes u follow the law u = v +- a tau there, and recovers the closed form 2 sqrt(D/a)."""
    tau, accel, distance = 0.5, 1.0, 4.0
    model = custom_model("drive", [("position", "m"), ("speed", "m/s")],
                         [("speed_command", "m/s")],
                         lambda x, u, p: [x[1], (u[0] - x[1]) / tau])
    rate = PathConstraint((model.u[0] - model.x[1]) / tau, lower=-accel, upper=accel,
                          enforce="nodes", name="acceleration limit")
    problem = Problem(
        model, [Stage(FreeTime(5.0), 60, input_bounds={"speed_command": (-10.0, 10.0)},
                      path_constraints=(rate,))],
        initial_state={"position": 0.0, "speed": 0.0},
        final_state={"position": distance, "speed": 0.0})
    grid = solve(problem, MultipleShooting(Exact()))
    assert grid.success
    exact = 2 * math.sqrt(distance / accel)
    assert grid.final_time - exact > 1e-3  # the grid cannot hold the acceleration
    result = refine(grid)
    assert result.structure.sequence == "> <"
    assert abs(result.final_time - exact) < 1e-9
    assert abs(result.switch_times[0] - exact / 2) < 1e-9
    assert result.certificate.terminal_error < 1e-10
    # The law applies inside the intervals: dense re-simulation keeps |v'| = a on each arc.
    assert result.solution.max_path_violation() < 1e-9
    t, u = result.solution.sample("speed_command", grid="dense", points_per_interval=5)
    _, v = result.solution.sample("speed", grid="dense", points_per_interval=5)
    np.testing.assert_allclose(np.abs(u - v) / tau, accel, rtol=1e-9)
