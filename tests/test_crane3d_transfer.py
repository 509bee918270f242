"""Time-optimal 3D transfers of Ban et al.'s crane (16), the Lyapunov variants, the nonlinear
re-simulation, the link to Hong's pendulum problem and ``crane-ocp crane3d``."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
from matplotlib.figure import Figure

import crane_ocp.problems.crane3d as crane3d
from crane_ocp.cli.main import main
from crane_ocp.errors import InfeasibleProblemError, InvalidParameterError
from crane_ocp.lyapunov import dense_motor_constraints, swing_angle
from crane_ocp.models import overhead_crane, spherical_crane
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.plots.crane3d_transfer import link_figure, link_study_figure, transfer_figure
from crane_ocp.problems import pipeline
from crane_ocp.problems.crane3d import (
    TIME_TOLERANCE,
    VARIANTS,
    Crane3DSolver,
    LinkSolver,
    compare_crane3d,
    crane3d_problem,
    crane3d_spec,
    crane_state,
    spherical_state,
)
from crane_ocp.simulate import Trajectory

START, TARGET = (0.0, 0.0, 20.0), (20.0, 10.0, 12.0)
N = 40  # intervals of the test transfers (the CLI default is 100)


@pytest.fixture(scope="module")
def comparison() -> crane3d.Crane3DComparison:
    return compare_crane3d(start=START, target=TARGET, intervals=N)


@pytest.fixture(scope="module")
def trolley_move() -> crane3d.Crane3DComparison:
    """A move the trolley decides (30 m, no hoisting)."""
    return compare_crane3d(start=(0.0, 0.0, 15.0), target=(30.0, 5.0, 15.0), intervals=N)


def _hoist_bang_bang(change: float, speed: float, tau: float) -> tuple[float, float]:
    """Arc durations (s) of the rest-to-rest minimum time of a drive ``l'' = (c u - l')/tau``,
    ``|u| <= 1``: full voltage for t1, reversed for t2 = tau ln(2 - exp(-t1/tau)), distance
    c (t1 - t2) (an independent closed form)."""
    t1 = abs(change) / speed
    for _ in range(200):
        t2 = tau * math.log(2.0 - math.exp(-t1 / tau))
        t1 = abs(change) / speed + t2
    return t1, t2


def _stage_points(result: crane3d.Crane3DResult, stage: int, points: int = 10) -> np.ndarray:
    """Mask of the re-simulation samples that belong to ``stage`` (the free swing excluded)."""
    mask = np.zeros(result.trajectory.time.size, dtype=bool)
    arcs = result.voltages.durations.size
    mask[:arcs * points] = np.repeat(result.solution.interval_stage, points) == stage
    return mask


# ----------------------------------------------------------------------- the transfers
def test_every_variant_is_solved_and_reaches_the_target(comparison):
    assert [r.variant for r in comparison.results] == list(VARIANTS)
    for result in comparison.results:
        assert result.success, result.status
        assert result.effort_refined, result.effort_status
        # re-simulated by CVODES from the start: the RK4 grid error only
        assert result.terminal_error["position_m"] < 1e-3
        assert result.terminal_error["speed_m_s"] < 1e-3
        assert result.swing["residual_small"] < math.radians(0.01)


def test_lyapunov_constraints_hold_under_dense_simulation(comparison):
    model = overhead_crane()
    products = ca.Function("g", [model.x, model.u, model.p],
                           [ca.vertcat(*(model.x[i] * model.rhs[i] for i in (1, 3, 5)))])
    for variant in ("lyapunov-braking", "lyapunov-consistent"):
        result = comparison.result(variant)
        assert result.lyapunov_violation <= 1e-9
        assert result.lyapunov_increase <= 1e-9  # V (28) never increases while braking
        # the projection only removes the RK4 error of the grid
        assert result.voltage_correction < 0.05
        # independent check (CVODES from every recorded sample) of the braking stage alone
        trajectory = result.trajectory
        mask = _stage_points(result, 1)
        braking = Trajectory(model, trajectory.time[mask], trajectory.states[:, mask],
                             trajectory.inputs[:, mask], trajectory.parameters)
        assert np.max(dense_motor_constraints(braking)) <= 1e-9
    consistent = comparison.result("lyapunov-consistent")
    mask = _stage_points(consistent, 0)
    trajectory = consistent.trajectory
    p = np.repeat(trajectory.parameters[:, None], mask.sum(), axis=1)
    values = np.asarray(products(trajectory.states[:, mask], trajectory.inputs[:, mask], p))
    assert np.min(values) >= -1e-9  # accelerating stage: speed and acceleration agree
    assert np.max(np.abs(trajectory.states[[1, 3, 5]][:, mask])) > 1.0  # and the crane moved


def test_constrained_variants_are_never_faster(comparison, trolley_move):
    for case in (comparison, trolley_move):
        reference = case.reference.final_time
        for result in case.results:
            assert result.final_time >= reference * (1 - TIME_TOLERANCE), result.variant
    # where the trolley decides, speeds rising then falling without notches cost time
    costs = trolley_move.time_costs()
    assert costs["lyapunov-consistent"] > 0.05 * trolley_move.reference.final_time


def test_the_linear_braking_form_is_an_optimum_of_the_products(comparison):
    """The braking variant's minimum time is solved in the linear form (speed signs from the
    unconstrained optimum); started there, the product form (30)-(32) stays at that time."""
    spec = crane3d_spec(start=START, target=TARGET)
    linear = comparison.result("lyapunov-braking").minimum_time
    solver = Crane3DSolver(intervals=N)
    products = solver.minimum_time(spec, "lyapunov-braking", initial_guess=linear)
    assert products.success
    assert products.final_time == pytest.approx(linear.final_time, rel=TIME_TOLERANCE)


def test_regrid_keeps_a_solution_on_its_own_grid_and_interpolates_on_another(comparison):
    from crane_ocp.problems.crane3d.formulation import braking_start, regrid

    free = comparison.reference.minimum_time
    same = regrid(free, free.stage_durations, free.intervals)
    np.testing.assert_allclose(same.states, free.states, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(same.inputs, free.inputs)
    start = braking_start(free)
    durations = (start, free.final_time - start)
    other = regrid(free, durations, free.intervals)
    nodes = np.concatenate([[0.0], np.cumsum(np.repeat(np.divide(durations, free.intervals),
                                                       free.intervals))])
    k = free.intervals[0]  # the new stage boundary is the braking start
    assert nodes[k] == pytest.approx(start, abs=1e-12)
    for i in (0, 4, 6):  # trolley and rope positions, load position: piecewise linear
        assert other.states[i, k] == pytest.approx(np.interp(start, free.time, free.states[i]),
                                                   abs=1e-12)
    # every motor brakes after the braking start, at both ends of every interval
    model = overhead_crane()
    rates = ca.Function("r", [model.x, model.u, model.p], [model.rhs])
    after = free.time[:-1] >= start - 1e-12
    p = np.repeat(free.parameters[:, None], after.sum(), axis=1)
    for states in (free.states[:, :-1][:, after], free.states[:, 1:][:, after]):
        accel = np.asarray(rates(states, free.inputs[:, after], p))
        assert np.max(states[[1, 3, 5]] * accel[[1, 3, 5]]) <= 1e-9


def test_the_hoist_decides_the_default_move(comparison):
    model = overhead_crane()
    p = model.parameter_values()
    speed = 10.0 * p[model.parameter_index("hoist_radius")] * p[model.parameter_index("hoist_gain")]
    tau = p[model.parameter_index("hoist_time_constant")]
    switch, braking = _hoist_bang_bang(TARGET[2] - START[2], speed, tau)
    bound = switch + braking
    for result in comparison.results:
        # grid voltages are admissible in continuous time: never below the hoist's optimum
        assert result.final_time >= bound * (1 - 1e-6)
        assert result.final_time <= bound + 0.02
        hoist = result.structure[2]
        assert hoist.sequence == "- +"
        assert hoist.switch_times[0] == pytest.approx(switch, abs=0.5 * result.final_time / N)
    # the other axes have slack: at the minimum time their effort-minimal voltages are inside
    trolley = comparison.reference.structure[0]
    assert "0" in trolley.sequence.split()


def test_speed_acceleration_and_rope_bounds(comparison):
    result = Crane3DSolver(intervals=N).solve(
        start=START, target=TARGET, speed_limits=(2.0, None, None),
        acceleration_limits=(1.0, 1.0, None), rope_length_bounds=(11.5, 20.0))
    assert result.success
    assert result.final_time > comparison.reference.final_time + 1.0  # 20 m at <= 2 m/s
    speed = result.trajectory.state("trolley_speed")
    assert np.max(np.abs(speed)) <= 2.0 + 1e-3
    # node-exact bounds: only the RK4 error of the grid shows under dense re-simulation
    assert result.violations["speed_m_s"] < 1e-3
    assert result.violations["acceleration_m_s2"] < 1e-2
    assert result.violations["rope_length_m"] < 0.2
    data = result.as_dict()
    assert data["constraint_violations"] == result.violations


def test_small_angle_and_nonlinear_models_agree_for_small_swings():
    # hoist held (a tiny hoist acceleration bound): (16) drops the term l'' (X - x)/l
    solver = Crane3DSolver(intervals=N)
    gentle = solver.solve(start=(0.0, 0.0, 15.0), target=(6.0, 3.0, 15.0),
                          acceleration_limits=(0.2, 0.2, 1e-3))
    assert gentle.success
    small, exact = swing_angle(gentle.trajectory), swing_angle(gentle.spherical_trajectory)
    assert gentle.swing["max_small"] < math.radians(3.0)
    assert np.max(np.abs(small - exact)) < 2e-3 * gentle.swing["max_small"]
    assert gentle.swing["residual_nonlinear"] < 1e-3 * gentle.swing["max_small"]
    dx = gentle.trajectory.state("load_x") - gentle.spherical_trajectory.expression("load_x")
    dy = gentle.trajectory.state("load_y") - gentle.spherical_trajectory.expression("load_y")
    assert np.max(np.hypot(dx, dy)) < 1e-3
    # larger swings, larger disagreement (the models differ at third order in the angle)
    brisk = solver.solve(start=(0.0, 0.0, 15.0), target=(6.0, 3.0, 15.0),
                         acceleration_limits=(0.8, 0.8, 1e-3))
    assert brisk.swing["residual_nonlinear"] > 10 * gentle.swing["residual_nonlinear"]


def test_spherical_state_reproduces_the_load_position_and_velocity():
    model, exact = overhead_crane(), spherical_crane()
    state = np.array([1.0, 0.4, -2.0, 0.3, 12.0, -0.5, 2.5, 0.9, -1.2, -0.2])
    mapped = spherical_state(state)
    p = exact.parameter_values()
    u = np.zeros(3)
    for name, index in (("load_x", 6), ("load_x_speed", 7), ("load_y", 8),
                        ("load_y_speed", 9)):
        value = float(exact.function(exact.symbol(name))(mapped, u, p))
        assert value == pytest.approx(state[index], abs=1e-12)
    np.testing.assert_array_equal(mapped[:6], state[:6])
    assert spherical_state(np.array(list(crane_state((3.0, 4.0, 10.0)).values())))[6:] \
        == pytest.approx(np.zeros(4))
    with pytest.raises(InvalidParameterError):
        spherical_state(np.array([0, 0, 0, 0, 5.0, 0, 6.0, 0, 0, 0]))  # load beyond the rope
    assert model.nx == exact.nx


def test_results_are_json_ready(comparison):
    data = json.loads(json.dumps(comparison.as_dict()))
    assert data["success"] is True
    for entry in data["variants"]:
        for key in ("success", "status", "variant", "final_time_s", "stage_durations_s",
                    "lyapunov_max_violation", "residual_swing_deg",
                    "residual_swing_nonlinear_deg"):
            assert key in entry
        assert set(entry["structure"]) == {"trolley", "girder", "hoist"}
    assert data["variants"][0]["lyapunov_max_violation"] is None
    assert data["variants"][1]["time_cost_s"] == pytest.approx(
        comparison.time_costs()["lyapunov-braking"])


# ----------------------------------------------------------------------- invalid input
@pytest.fixture
def no_solver(monkeypatch):
    """Fail the test if anything is transcribed: errors must come before any solve."""
    def forbidden(*args, **kwargs):
        raise AssertionError("a problem was built before the input was rejected")

    for module in (pipeline, crane3d.link):
        monkeypatch.setattr(module, "build", forbidden)


@pytest.mark.parametrize(("changes", "error"), [
    ({"parameters": {"trolley_time_constant": 0.0}}, InvalidParameterError),
    ({"parameters": {"girder_time_constant": -0.5}}, InvalidParameterError),
    ({"parameters": {"hoist_radius": 0.0}}, InvalidParameterError),
    ({"parameters": {"trolley_gain": -1.0}}, InvalidParameterError),
    ({"parameters": {"gravity": float("nan")}}, InvalidParameterError),
    ({"parameters": {"no_such_parameter": 1.0}}, InvalidParameterError),
    ({"start": (0.0, float("nan"), 20.0)}, InvalidParameterError),
    ({"target": (20.0, 10.0, -12.0)}, InvalidParameterError),
    ({"target": (20.0, 10.0, 60.0), "rope_length_bounds": (1.0, 50.0)}, InfeasibleProblemError),
    ({"start": (0.0, 0.0, 0.5)}, InfeasibleProblemError),
    ({"rope_length_bounds": (5.0, 2.0)}, InvalidParameterError),
    ({"rope_length_bounds": (0.0, 50.0)}, InvalidParameterError),
    ({"target": START}, InvalidParameterError),
    ({"voltage_limits": 0.0}, InvalidParameterError),
    ({"voltage_limits": (10.0, 10.0)}, InvalidParameterError),
    ({"speed_limits": (1.0, -1.0, None)}, InvalidParameterError),
    ({"acceleration_limits": float("inf")}, InvalidParameterError),
])
def test_invalid_transfers_are_rejected_before_any_solve(no_solver, changes, error):
    arguments = {"start": START, "target": TARGET, **changes}
    with pytest.raises(error):
        Crane3DSolver(intervals=N).solve(**arguments)
    with pytest.raises(error):
        compare_crane3d(**arguments, intervals=N)


def test_invalid_options_are_rejected(no_solver):
    with pytest.raises(InvalidParameterError):
        Crane3DSolver(intervals=3)
    with pytest.raises(InvalidParameterError):
        Crane3DSolver(intervals=N).solve(start=START, target=TARGET, variant="fastest")
    with pytest.raises(InvalidParameterError):
        crane3d_problem(crane3d_spec(start=START, target=TARGET), variant="lyapunov")
    with pytest.raises(InvalidParameterError, match="strategy"):
        Crane3DSolver(intervals=N, strategy="fastest")
    spec = crane3d_spec(start=START, target=TARGET)
    for variant, signs in (("lyapunov-braking", (1, 2, 0)), ("lyapunov-braking", (1, 1)),
                           ("unconstrained", (1, 1, 1))):
        with pytest.raises(InvalidParameterError, match="braking_directions"):
            Crane3DSolver(intervals=N).minimum_time(spec, variant, braking_directions=signs)
    with pytest.raises(InfeasibleProblemError):  # vmax = 3 m/s needs r K U > 3 m/s
        LinkSolver(intervals=N).solve(voltage_limit=10.0)
    with pytest.raises(InvalidParameterError):
        LinkSolver(intervals=N).solve(time_constant=0.0)
    with pytest.raises(InvalidParameterError):
        LinkSolver(mode="bang", intervals=N)


# ------------------------------------------------------------------ link to the pendulum
@pytest.fixture(scope="module")
def links() -> dict[tuple[str, int], crane3d.PendulumLink]:
    out = {}
    for mode in ("bang-bang", "bang-off-bang"):
        solver = LinkSolver(mode=mode, intervals=50)
        out[(mode, 50)] = solver.solve()
        out[(mode, 100)] = LinkSolver(mode=mode, intervals=100).solve()
    return out


@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_link_recovers_hongs_angles(links, mode):
    angles = bang_bang_angles if mode == "bang-bang" else bang_off_bang_angles
    xi, eta = angles(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    coarse, fine = links[(mode, 50)], links[(mode, 100)]
    for link in (coarse, fine):
        assert link.success
        assert not link.voltage_binds
        assert link.hong == pytest.approx((xi, eta), abs=1e-14)
        # refined: one stage per arc, acceleration held exactly (CVODES 1e-12)
        assert link.refined_sequence == ("A+ A- A+" if mode == "bang-bang" else "A+ A0 A+")
        found = link.angles("refined")
        assert found[0] == pytest.approx(xi, abs=1e-6)
        assert found[1] == pytest.approx(eta, abs=1e-6)
        assert link.refined.final_time == pytest.approx(link.hong_final_time, abs=1e-6)
        assert link.refined_voltage_peak <= link.voltage_limit
        assert link.refined_residual < 1e-8  # closed-form propagation of the refined arcs
        # grid (piecewise-constant voltage): admissible, so never faster than the optimum
        assert link.grid.final_time >= link.hong_final_time - 1e-6
    # the grid's stated accuracy: angles within 0.1 rad at N = 100, first-order final time
    grid = fine.errors("grid")
    assert grid["xi_rad"] < 0.1 and grid["eta_rad"] < 0.1
    ratio = coarse.errors("grid")["final_time_s"] / grid["final_time_s"]
    assert 1.7 < ratio < 2.4


def test_binding_voltage_adds_a_voltage_arc_and_time():
    solver = LinkSolver(mode="bang-bang", intervals=60)
    slow_motor = solver.solve(time_constant=2.0)  # default voltage limit: never binds
    assert slow_motor.refined.final_time == pytest.approx(slow_motor.hong_final_time, abs=1e-6)
    binding = solver.solve(time_constant=0.5, voltage_limit=10.5)  # r K U = 3.15 < 3.5 m/s
    assert binding.voltage_binds
    assert binding.refined.success
    assert binding.refined_sequence.endswith("V+")
    assert binding.refined_arcs[-1].duration > 0.1
    assert binding.refined.final_time > binding.hong_final_time + 0.1
    assert binding.refined_voltage_peak <= binding.voltage_limit * (1 + 1e-9)
    assert binding.angles("refined") is None  # no longer Hong's three-arc structure


# --------------------------------------------------------------------------- figures, CLI
def test_figures(comparison, links):
    figure = transfer_figure(comparison)
    assert isinstance(figure, Figure) and len(figure.axes) == 6
    assert isinstance(link_figure(links[("bang-bang", 50)]), Figure)
    assert isinstance(link_study_figure(list(links.values())), Figure)
    with pytest.raises(InvalidParameterError):
        transfer_figure([])


def test_cli_json(capsys, tmp_path):
    plot = tmp_path / "transfer.png"
    code = main(["crane3d", "--start", "0", "0", "20", "--target", "20", "10", "12",
                 "--variant", "lyapunov-braking", "--intervals", "30", "--json",
                 "--plot", str(plot)])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("success", "status", "variant", "final_time_s", "stage_durations_s",
                "lyapunov_max_violation", "residual_swing_deg", "residual_swing_nonlinear_deg"):
        assert key in data
    assert data["variant"] == "lyapunov-braking" and data["success"] is True
    assert data["lyapunov_max_violation"] <= 1e-9
    assert data["time_cost_s"] >= -TIME_TOLERANCE * data["final_time_s"]
    assert plot.exists()


def test_cli_invalid_input_exits_2(capsys):
    assert main(["crane3d", "--start", "0", "0", "-5", "--intervals", "30"]) == 2
    assert "rope length" in capsys.readouterr().err


def test_an_optimal_grid_that_misses_the_target_is_reported_as_failed(capsys):
    """Hoisting 20 -> 200 m on 20 intervals: IPOPT converges, but the intervals (about 9 s)
    are far beyond RK4's stability limit (2.8 tau = 0.84 s for the hoist's tau = 0.3 s), so the
    grid's propagation is not the model's. The CVODES re-simulation exposes it."""
    start, target = (0.0, 0.0, 20.0), (0.0, 0.0, 200.0)
    result = Crane3DSolver(intervals=20, minimise_effort=False).solve(start=start,
                                                                       target=target)
    assert result.minimum_time.success  # IPOPT's own view
    assert max(result.terminal_error.values()) > crane3d.TERMINAL_TOLERANCE["position_m"]
    assert not result.accurate and not result.success
    assert result.status.startswith("Inaccurate_Discretisation")
    assert "use more intervals" in result.status and "0.3 s" in result.status
    assert result.as_dict()["success"] is False
    code = main(["crane3d", "--start", *map(str, start), "--target", *map(str, target),
                 "--variant", "unconstrained", "--intervals", "20"])
    assert code == 1
    assert "Inaccurate_Discretisation" in capsys.readouterr().err


def test_the_histories_the_figure_draws(comparison):
    """The swing and V histories of a result: their extremes are the reported maxima, and V
    is Ban et al.'s (28) evaluated independently by CasADi on the trajectory's states."""
    import casadi as ca

    from crane_ocp.lyapunov import lyapunov_function

    for result in comparison.results:
        swing = result.swing_histories()
        assert swing["small"].shape == result.trajectory.time.shape
        assert swing["nonlinear"].shape == result.spherical_trajectory.time.shape
        assert float(np.max(swing["small"])) == pytest.approx(
            max(result.swing["max_small"], result.swing["residual_small"]), abs=1e-15)
        assert float(np.max(swing["nonlinear"])) == pytest.approx(
            max(result.swing["max_nonlinear"], result.swing["residual_nonlinear"]), abs=1e-15)
        model = result.trajectory.model
        v = ca.Function("v", [model.x], [lyapunov_function(model)])
        expected = np.asarray(v(result.trajectory.states), dtype=float).ravel()
        np.testing.assert_allclose(result.lyapunov_history(), expected, rtol=1e-14,
                                   atol=1e-15)
        assert result.lyapunov_history()[0] == 0.0  # from rest


def test_a_drive_idle_at_the_optimisers_noise_level_still_reaches_the_target():
    # Campaign case (seed 21, crane3d-consistent #1): the hoist idles for the first half of
    # the accelerating stage at speeds of about 1e-9 m/s of either sign, then lengthens the
    # rope by 0.39 m. Holding such a speed instead of letting it reverse locked the hoist's
    # sign: the projected voltages then missed the target by the whole 0.39 m.
    result = crane3d.solve_crane3d(start=(0.0, 0.0, 8.521057827215223),
                                   target=(5.507095465041324, 4.748480867573089,
                                           8.908665791224555),
                                   variant="lyapunov-consistent", intervals=N)
    assert result.success, result.status
    assert result.terminal_error["position_m"] < 1e-4  # RK4 grid error at N = 40: 3e-5 m
    # a reversal at the noise level is allowed only up to the projection's tolerance
    assert result.lyapunov_violation <= crane3d.results.REVERSAL_TOLERANCE
    assert result.voltage_correction < 0.05
