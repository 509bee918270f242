"""Every transcription method against closed forms, and the problem features the engine offers.

Methods: multiple shooting with RK4, CVODES and Exact (linear models), direct collocation
with Radau and Legendre points. References are closed forms (double integrator, Hong et al.'s
bang-bang acceleration eqs. (20)-(21), the Riccati solution of a scalar LQ problem, the
minimum-energy transfer with a time-varying drift) and the minimum principle.
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

import crane_ocp as co
from crane_ocp import errors
from crane_ocp.patterns import BangBang
from crane_ocp.problem import DurationSum, FreeTime, Lagrange, Mayer, MinimumTime, PathConstraint
from crane_ocp.structure import refine
from crane_ocp.transcription import (
    CVODES,
    RK4,
    DirectCollocation,
    Exact,
    MultipleShooting,
    SolverOptions,
    build,
    solve,
)

METHODS = {"ms-rk4": MultipleShooting(RK4()), "ms-cvodes": MultipleShooting(CVODES()),
           "ms-exact": MultipleShooting(Exact()), "radau": DirectCollocation(3, "radau"),
           "legendre": DirectCollocation(3, "legendre")}
TIGHT = SolverOptions(tolerance=1e-13, constraint_tolerance=1e-13)


def double_integrator():
    return co.custom_model("double_integrator", [("position", "m"), ("speed", "m/s")],
                           [("acceleration", "m/s^2")], lambda x, u, p: [x[1], u[0]])


def rest_to_rest(distance=4.0, accel=1.0, intervals=30, **problem_kw):
    return co.Problem(
        double_integrator(),
        [co.Stage(FreeTime(3.0), intervals, input_bounds={"acceleration": (-accel, accel)})],
        initial_state={"position": 0.0, "speed": 0.0},
        final_state=problem_kw.pop("final_state", {"position": distance, "speed": 0.0}),
        **problem_kw)


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_recovers_the_double_integrator_closed_form(name):
    """T = 2 sqrt(D / a) with one switch at T / 2: the grid solve of every method is
    refined (exact propagation) onto the closed form to 1e-9 s and certified."""
    grid = solve(rest_to_rest(), METHODS[name])
    assert grid.success, grid.status
    assert grid.method == METHODS[name].name
    exact = 2.0 * math.sqrt(4.0 / 1.0)
    assert abs(grid.final_time - exact) < 0.05 * exact
    result = refine(grid)
    assert result.certified, result.certificate
    assert abs(result.final_time - exact) < 1e-9
    assert abs(result.switch_times[0] - exact / 2) < 1e-9


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_recovers_hong_bang_bang_angles(name):
    """Hong et al. (20)-(21), l = 20 m, vmax = 3 m/s, a = 1 m/s^2: the refined arcs of a grid
    solution by every method equal the closed form to 1e-8 s."""
    model = co.linear_pendulum()
    problem = co.Problem(
        model, [co.Stage(FreeTime(6.0), intervals=40, input_bounds={"acceleration": (-1, 1)})],
        initial_state={"position": 0, "speed": 0, "sway_angle": 0, "sway_rate": 0},
        final_state={"speed": 3.0, "sway_angle": 0, "sway_rate": 0},
        parameters={"rope_length": 20.0})
    grid = solve(problem, METHODS[name])
    assert grid.success, grid.status
    result = refine(grid)
    pattern = BangBang(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    assert result.certified
    assert result.structure.nonempty().sequence == "+ - +"
    assert abs(result.final_time - pattern.acceleration_time) < 1e-8
    np.testing.assert_allclose(result.switch_times, pattern.switch_times[:-1], atol=1e-8)


def test_collocation_and_shooting_costates_agree_with_the_minimum_principle():
    """On the double integrator the costate is affine in time: lambda_x constant,
    lambda_v(t) = c1 - c2 t with sigma = lambda_v = 0 at the switch. Both methods' costates
    (the multipliers of the continuity constraints) give the same switching function."""
    solutions = [solve(rest_to_rest(intervals=40), METHODS[n]) for n in ("ms-exact", "radau")]
    lam = [s.costates for s in solutions]
    np.testing.assert_allclose(lam[0], lam[1], rtol=1e-6, atol=1e-8)
    assert np.ptp(lam[0][0]) < 1e-8 * np.max(np.abs(lam[0][0]))


# --------------------------------------------------------------------- smooth problems
def _lq_problem(intervals: int):
    model = co.custom_model("integrator", [("position", "m")], [("speed", "m/s")],
                            lambda x, u, p: [u[0]])
    return co.Problem(model, [co.Stage(1.0, intervals)], initial_state={"position": 1.0},
                      cost=Lagrange(model.x[0] ** 2 + model.u[0] ** 2))


@pytest.mark.parametrize(("scheme", "degree", "order"),
                         [("radau", 2, 3), ("radau", 3, 5), ("legendre", 1, 2), ("legendre", 2, 4)])
def test_smooth_lq_problem_converges_at_the_scheme_order(scheme, degree, order):
    """min int_0^1 (x^2 + u^2) dt, x' = u, x(0) = 1 has J* = tanh(1) (Riccati). With
    polynomial inputs the cost error falls as h^(2d-1) (Radau) and h^(2d) (Legendre): the
    fitted slope over N = 2 ... 16 is within 0.1 of the order."""
    method = DirectCollocation(degree, scheme, inputs="polynomial")
    counts = np.array([2, 4, 8, 16])
    errors_ = [abs(solve(_lq_problem(int(n)), method, options=TIGHT).objective - math.tanh(1))
               for n in counts]
    slope = -np.polyfit(np.log(counts), np.log(errors_), 1)[0]
    assert abs(slope - order) < 0.1, (errors_, slope)


def test_piecewise_constant_inputs_are_second_order_on_smooth_problems():
    """The reason for polynomial inputs: with constant inputs the same problem converges at
    O(h^2), whatever the scheme."""
    counts = np.array([4, 8, 16])
    errs = [abs(solve(_lq_problem(int(n)), DirectCollocation(3), options=TIGHT).objective
                - math.tanh(1)) for n in counts]
    slope = -np.polyfit(np.log(counts), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.1


def test_polynomial_inputs_are_resimulated_as_polynomials():
    """A collocation solution's polynomial input, re-simulated by CVODES from x(0), lands on
    the collocation end state to the scheme's accuracy (order 5 here: < 1e-9)."""
    solution = solve(_lq_problem(16), DirectCollocation(3, inputs="polynomial"), options=TIGHT)
    assert solution.input_points is not None and solution.input_points.shape == (1, 16, 3)
    traj = solution.resimulate()
    assert abs(traj.final_state[0] - solution.states[0, -1]) < 1e-9
    # The optimal input is u = -tanh(1 - t) x; a degree-2 polynomial on h = 1/16 is within
    # O(h^3) of it between the points.
    t, u = traj.time, traj.inputs[0]
    x = traj.states[0]
    np.testing.assert_allclose(u, -np.tanh(1 - t) * x, atol=1e-5)


# --------------------------------------------------------------------- problem features
@pytest.mark.parametrize("name", ["ms-rk4", "ms-cvodes", "radau", "legendre"])
def test_time_dependent_dynamics_minimum_energy(name):
    """speed' = u + t (a drift growing with time), rest to rest over D = 1 m in T = 1 s,
    minimum int u^2: the minimum principle gives u = 6 D - (12 D + 1) t and J = 43/3 for D = 1.
    With polynomial inputs (collocation) the optimum is representable: J to 1e-9; shooting
    with constant inputs converges as h^2 (the error is 14.1 h^2: 8.8e-3 at N = 40)."""
    model = co.custom_model("drift", [("position", "m"), ("speed", "m/s")],
                            [("acceleration", "m/s^2")],
                            lambda t, x, u, p: [x[1], u[0] + t], time_dependent=True)
    assert model.time_dependent and not model.is_linear
    collocation = name in ("radau", "legendre")
    method = (DirectCollocation(3, name, inputs="polynomial") if collocation else METHODS[name])
    problem = co.Problem(model, [co.Stage(1.0, 20 if collocation else 40)],
                         initial_state={"position": 0.0, "speed": 0.0},
                         final_state={"position": 1.0, "speed": 0.0},
                         cost=Lagrange(model.u[0] ** 2))
    solution = solve(problem, method, options=TIGHT)
    assert solution.success
    error = solution.objective - 43.0 / 3.0
    if collocation:
        assert abs(error) < 1e-9
    else:
        assert 0.0 < error < 1e-2 and abs(error - 14.08 / 40**2) < 1e-3
    # Independent check: re-simulate the input on the time-dependent model.
    traj = solution.resimulate()
    assert abs(traj.final_state[0] - 1.0) < (1e-9 if collocation else 1e-8)


def test_time_dependent_model_needs_time_dynamics():
    model = co.custom_model("drift", ["x"], ["u"], lambda t, x, u, p: [t * u[0]],
                            time_dependent=True)
    with pytest.raises(errors.InvalidParameterError, match="depends on time"):
        _ = model.dynamics
    with pytest.raises(errors.InvalidParameterError, match="Exact needs a linear model"):
        build(co.Problem(model, [co.Stage(1.0, 4)], initial_state={"x": 0.0},
                         cost=Mayer(model.x[0] ** 2)), MultipleShooting(Exact()))


@pytest.mark.parametrize("name", ["ms-cvodes", "radau"])
def test_weighted_sum_of_minimum_time_and_energy(name):
    """min T + int u^2 for the rest-to-rest double integrator over D = 1 m: the energy of
    the best move in time T is 12 D^2 / T^3, so T* = (36 D^2)^(1/4) = sqrt(6) s and
    J* = T* + 12 / T*^3."""
    model = double_integrator()
    cost = MinimumTime() + 1.0 * Lagrange(model.u[0] ** 2)
    problem = co.Problem(model, [co.Stage(FreeTime(2.0), 30)],
                         initial_state={"position": 0.0, "speed": 0.0},
                         final_state={"position": 1.0, "speed": 0.0}, cost=cost)
    method = (DirectCollocation(3, inputs="polynomial") if name == "radau" else METHODS[name])
    solution = solve(problem, method, options=TIGHT)
    t_star = math.sqrt(6.0)
    tol = 1e-8 if name == "radau" else 2e-3  # constant inputs: O(h^2) in energy
    assert abs(solution.final_time - t_star) < tol * 10
    assert abs(solution.objective - (t_star + 12.0 / t_star**3)) < tol


def test_weights_scale_mayer_and_lagrange_terms():
    """min int u^2 + alpha x(1)^2, x' = u, x(0) = 1: u constant = -alpha / (1 + alpha) and
    J* = alpha / (1 + alpha) (any method with constant inputs is exact here)."""
    model = co.custom_model("integrator", ["x"], ["u"], lambda x, u, p: [u[0]])
    for alpha in (0.5, 3.0):
        cost = Lagrange(model.u[0] ** 2) + alpha * Mayer(model.x[0] ** 2)
        problem = co.Problem(model, [co.Stage(1.0, 5)], initial_state={"x": 1.0}, cost=cost)
        solution = solve(problem, DirectCollocation(2), options=TIGHT)
        assert abs(solution.objective - alpha / (1 + alpha)) < 1e-10
        np.testing.assert_allclose(solution.inputs, -alpha / (1 + alpha), atol=1e-9)


def test_costs_combine_only_with_costs():
    with pytest.raises(TypeError):
        _ = MinimumTime() + 1.0
    with pytest.raises(errors.InvalidParameterError, match="Mayer term may use"):
        model = double_integrator()
        co.Problem(model, [co.Stage(1.0, 4)], cost=Mayer(model.u[0]))


def test_terminal_bounds():
    """Minimum time to a position in [2, 3] m at rest: the lower end is optimal,
    T = 2 sqrt(2 / a), and the refined final position sits on the bound."""
    problem = rest_to_rest(final_state={"position": (2.0, 3.0), "speed": 0.0})
    grid = solve(problem, MultipleShooting(Exact()))
    result = refine(grid)
    assert result.certified, result.certificate
    assert abs(result.final_time - 2 * math.sqrt(2.0)) < 1e-9
    assert abs(result.solution.states[0, -1] - 2.0) < 1e-9
    with pytest.raises(errors.InfeasibleProblemError, match="lower bound must be <= upper"):
        rest_to_rest(final_state={"position": (3.0, 2.0)})


def test_fixed_horizon_refinement_and_duration_sums():
    """Maximise the distance covered in a fixed T = 3 s from rest to rest, |u| <= 1: bang-bang
    with the switch at T / 2 and x(T) = T^2 / 4. ``refine`` keeps the horizon (the arcs' sum)
    and finds the switch to 1e-9 s; the same problem written as two free stages with a
    DurationSum of 3 s gives the same answer."""
    model = double_integrator()
    stage = co.Stage(3.0, 25, input_bounds={"acceleration": (-1.0, 1.0)})
    problem = co.Problem(model, [stage], initial_state={"position": 0.0, "speed": 0.0},
                         final_state={"speed": 0.0}, cost=Mayer(-model.x[0]))
    grid = solve(problem, MultipleShooting(Exact()))
    result = refine(grid)
    assert result.certified, result.certificate
    assert abs(result.final_time - 3.0) < 1e-12
    assert abs(result.switch_times[0] - 1.5) < 1e-9
    assert abs(result.solution.states[0, -1] - 2.25) < 1e-9
    split = problem.with_(stages=[stage.with_(duration=FreeTime(1.0), intervals=10)] * 2,
                          duration_sums=[DurationSum(3.0, 3.0)])
    two = solve(split, MultipleShooting(Exact()))
    assert abs(sum(two.stage_durations) - 3.0) < 1e-9
    assert abs(two.objective + 2.25) < 5e-3
    with pytest.raises(errors.InvalidParameterError, match="must be < 2"):
        split.with_(duration_sums=[DurationSum(3.0, 3.0, stages=(0, 5))])


def test_path_constraints_may_use_time():
    """Rest to rest over D = 3 m with |u| <= 2 m/s^2 and the time-varying speed limit
    v <= t: the optimum rides the limit (u = 1) to t1 = sqrt(4 D / 3) = 2 s, then brakes at
    -2 m/s^2, T = 1.5 t1 = 3 s. The grid honours v <= t at every node and, densely, between
    them; its time is within one interval of 3 s."""
    model = double_integrator()
    limit = PathConstraint(model.x[1] - model.t, upper=0.0, name="speed <= t")
    problem = co.Problem(
        model, [co.Stage(FreeTime(4.0), 60, input_bounds={"acceleration": (-2.0, 2.0)},
                         path_constraints=(limit,))],
        initial_state={"position": 0.0, "speed": 0.0},
        final_state={"position": 3.0, "speed": 0.0})
    for method in (MultipleShooting(Exact()), DirectCollocation(2)):
        solution = solve(problem, method)
        assert solution.success
        assert abs(solution.final_time - 3.0) < 3.0 / 60
        assert np.all(solution.states[1] <= solution.time + 1e-8)
        assert solution.max_path_violation() < 1e-7


def test_custom_model_takes_parameter_names():
    model = co.custom_model("spring", ["x", "v"], ["u"],
                            lambda x, u, p: [x[1], -p[0] * x[0] + u[0]], parameters=["k"])
    assert model.parameter_names == ("k",)
    model = co.custom_model("spring", ["x", "v"], ["u"],
                            lambda x, u, p: [x[1], -p[0] * x[0] + u[0]],
                            parameters=[("stiffness", "1/s^2", "spring rate", 4.0)])
    assert model.parameter_values()[0] == 4.0
    with pytest.raises(errors.InvalidParameterError, match="parameters"):
        co.custom_model("spring", ["x"], ["u"], lambda x, u, p: [u[0]], parameters=[3.0])


def test_integer_valued_float_intervals_are_accepted():
    stage = co.Stage(1.0, intervals=10.0)  # type: ignore[arg-type]
    assert isinstance(stage.intervals, int) and stage.intervals == 10
    with pytest.raises(errors.InvalidParameterError, match="Stage.intervals"):
        co.Stage(1.0, intervals=10.5)  # type: ignore[arg-type]


def test_solutions_expose_variables_and_multipliers_by_name():
    """Users never slice a flat decision vector: a built problem reads every block back."""
    transcribed = build(rest_to_rest(intervals=12), DirectCollocation(2))
    solution = transcribed.solve()
    blocks = transcribed.variables(solution)
    assert set(blocks) == {"durations", "states", "inputs", "collocation_states"}
    assert blocks["collocation_states"].shape == (2 * 2, 12)
    np.testing.assert_array_equal(blocks["states"], solution.states)
    lam = transcribed.multipliers(solution)
    np.testing.assert_array_equal(lam["continuity"].reshape(2, 12, order="F"), solution.costates)
    other = build(rest_to_rest(intervals=12)).solve()
    with pytest.raises(errors.InvalidParameterError, match="not a solution of this"):
        transcribed.variables(other)


def test_bad_methods_are_rejected():
    with pytest.raises(errors.InvalidParameterError, match="scheme"):
        DirectCollocation(3, "chebyshev")
    with pytest.raises(errors.InvalidParameterError, match="degree"):
        DirectCollocation(0)
    with pytest.raises(errors.InvalidParameterError, match="transcription Method"):
        build(rest_to_rest(), "collocation")  # type: ignore[arg-type]
    with pytest.raises(errors.InvalidParameterError, match="Exact does not integrate"):
        model = double_integrator()
        build(co.Problem(model, [co.Stage(1.0, 4)], initial_state={"position": 0.0},
                         cost=Lagrange(model.u[0] ** 2)), MultipleShooting(Exact()))


def test_reuse_without_rebuild_new_bounds_and_parameters():
    """New input bounds are solver arguments: the built problem solves a problem of the same
    structure with another acceleration limit (T = 2 sqrt(D / a))."""
    problem = rest_to_rest()
    transcribed = build(problem, DirectCollocation(3))
    first = transcribed.solve()
    faster = problem.with_(stages=[problem.stages[0].with_(
        input_bounds={"acceleration": (-4.0, 4.0)})])
    again = transcribed.solve(problem=faster, initial_guess=first)
    assert again.build_time == first.build_time
    assert abs(refine(again).final_time - 2.0) < 1e-9
    assert ca.__version__


# --------------------------------------------------------------------------- the CLI
@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_cli_accel_by_collocation_meets_the_closed_form(mode, capsys):
    """``crane-ocp accel --method collocation --json``: the collocation grid, refined, gives
    Hong's closed-form acceleration time (20)-(24) to 1e-8 s, and says which method ran."""
    from crane_ocp.cli.main import main

    assert main(["accel", "--mode", mode, "--method", "collocation", "--scheme", "legendre",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["grid"]["method"] == "collocation" and data["certified"]
    assert abs(data["refined"]["final_time_s"] - data["analytic"]["final_time_s"]) < 1e-8


def test_cli_transfer_by_collocation_equals_shooting(capsys):
    """The 50 m transfer at l = 20 m: the refined optimum from a collocation grid equals the
    one from a shooting grid to 1e-6 s (both 20.252229 s)."""
    from crane_ocp.cli.main import main

    times = {}
    for method in ("shooting", "collocation"):
        assert main(["transfer", "--method", method, "--json"]) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["certified"] and data["grid"]["method"] == (
            "collocation" if method == "collocation" else "multiple-shooting")
        times[method] = data["final_time_s"]
    assert abs(times["shooting"] - times["collocation"]) < 1e-6
    assert abs(times["shooting"] - 20.252229) < 1e-6


@pytest.mark.parametrize("argv", [["accel", "--degree", "4"], ["accel", "--scheme", "legendre"],
                                  ["transfer", "--method", "collocation", "--hoist-to", "7"]])
def test_cli_rejects_collocation_options_where_they_do_not_apply(argv, capsys):
    from crane_ocp.cli.main import main

    assert main(argv) == 2
    assert "--" in capsys.readouterr().err


# ------------------------------------------------------------- derivatives are exact
def _whole_nlp_derivatives(transcribed, x, p, lam_f, lam_g):
    """CasADi's own AD over the whole NLP (the reference the assembled blocks must meet)."""
    solver = transcribed.solver
    w = ca.MX.sym("w", x.size)
    P = ca.MX.sym("P", p.size)
    g = solver.get_function("nlp_jac_g")(w, P)[0]
    f = solver.get_function("nlp_f")(w, P)
    jac = ca.Function("J", [w, P], [ca.jacobian(g, w)])(x, p)
    hess = ca.Function("H", [w, P], [ca.triu(ca.hessian(lam_f * f + ca.dot(ca.DM(lam_g), g),
                                                        w)[0])])(x, p)
    return np.asarray(jac), np.asarray(hess)


@pytest.mark.parametrize("name", list(METHODS) + ["radau-poly"])
def test_assembled_jacobian_and_hessian_equal_whole_nlp_ad(name):
    """The Jacobian and the Hessian of the Lagrangian are assembled from interval blocks
    (with the chain rule through t0 = sum T_<s + k h and h = T_s / n). At a random point they
    equal CasADi's AD of the whole NLP, for a problem with everything that enters them:
    two free stages, a time-dependent path constraint, a nonlinear final constraint, a Mayer
    and a Lagrange term (none with Exact), and a duration sum."""
    method = DirectCollocation(2, inputs="polynomial") if name == "radau-poly" else METHODS[name]
    model = co.custom_model("spring", [("x", "m"), ("v", "m/s")], [("f", "N")],
                            lambda x, u, p: [x[1], -p[0] * x[0] + u[0]],
                            parameters=[("k", "1/s^2", "stiffness", 2.0)])
    x, u, t = model.x, model.u, model.t
    exact = name == "ms-exact"
    cost = MinimumTime() + 0.5 * Mayer(x[0] ** 2)
    if not exact:  # exact propagation integrates no running cost
        cost = cost + 0.3 * Lagrange(u[0] ** 2 + x[1] ** 2 * t)
    limit = PathConstraint(x[1] ** 2 - 1.0 - 0.1 * t, upper=0.0)
    stage = co.Stage(FreeTime(1.0), 4, input_bounds={"f": (-2, 2)}, path_constraints=(limit,))
    problem = co.Problem(model, [stage, stage.with_(intervals=3)],
                         initial_state={"x": 1.0, "v": 0.0}, final_state={"v": (-0.1, 0.1)},
                         cost=cost, final_constraints=[x[0] ** 2 + x[1] - 0.2],
                         duration_sums=[DurationSum(0.5, 3.0)])
    transcribed = build(problem, method)
    rng = np.random.default_rng(7)
    n_w, n_g = transcribed.n_w, transcribed.n_g
    point = rng.uniform(-1, 1, n_w)
    point[:2] = [0.8, 1.3]  # positive stage durations (s)
    # the solver's NLP takes the model parameters and its scales (unit scales: unscaled)
    p = transcribed.solver_parameters(np.array([2.0]))
    lam_f, lam_g = 0.7, rng.normal(size=n_g)
    solver = transcribed.solver
    jac = np.asarray(solver.get_function("nlp_jac_g")(point, p)[1])
    hess = np.asarray(solver.get_function("nlp_hess_l")(point, p, lam_f, lam_g))
    jac_ref, hess_ref = _whole_nlp_derivatives(transcribed, point, p, lam_f, lam_g)
    scale = max(1.0, np.max(np.abs(jac_ref)))
    np.testing.assert_allclose(jac, jac_ref, atol=1e-9 * scale)
    scale = max(1.0, np.max(np.abs(hess_ref)))
    np.testing.assert_allclose(hess, hess_ref, atol=1e-9 * scale)
