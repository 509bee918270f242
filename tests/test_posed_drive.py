"""The jerk-limited and the hoisting transfer from a measured state (issue 20): unchanged from
rest, the principle of optimality, the independent re-simulation from the state, and the CLI's
refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crane_ocp import InvalidParameterError, simulate
from crane_ocp.cli.main import main
from crane_ocp.models.drive import jerk_pendulum
from crane_ocp.problems.drive import (
    nonlinear_residual_sway,
    propagate_jerk_pendulum,
    solve_jerk_limited,
)
from crane_ocp.problems.hoisting import solve_hoisting_transfer

#: A small move (a few seconds of solving on a modest grid).
MOVE = {"distance": 12.0, "rope_length": 5.0, "max_speed": 1.5, "max_acceleration": 0.6,
        "max_jerk": 1.0}
N = 60
#: The certified optimum of MOVE from rest on N intervals (before issue 20, main d506b6d).
REST_TIME = 11.47548823399199
STATES = ("position", "speed", "acceleration", "sway_angle", "sway_rate")
#: A small hoisting transfer, its grid optimum from rest on N intervals (main d506b6d).
HOIST = {"distance": 12.0, "final_rope_length": 4.0, "max_speed": 1.5, "max_acceleration": 0.6,
         "max_hoist_speed": 0.8, "max_hoist_acceleration": 0.4, "rope_limits": (4.0, 8.0)}
HOIST_REST_TIME = 10.895532408739472
CLI_MOVE = ["transfer", "--distance", "12", "--rope-length", "5", "--max-speed", "1.5",
            "--max-accel", "0.6"]


@pytest.fixture(scope="module")
def rest():
    return solve_jerk_limited(**MOVE, intervals=N, compare_jerk_free=False)


def test_from_rest_nothing_changes(rest):
    assert rest.success and rest.certified and rest.at_rest
    # 1e-9 s: the bound for "unchanged" (the refined optimum repeats to ~1e-13 s)
    assert rest.final_time == pytest.approx(REST_TIME, abs=1e-9)
    zero = solve_jerk_limited(**MOVE, intervals=N, compare_jerk_free=False,
                              initial_state=dict.fromkeys(STATES, 0.0))
    assert zero.final_time == rest.final_time and set(zero.baselines) == set(rest.baselines)


@pytest.mark.parametrize("t", [0.3, 3.5])  # inside a jerk arc: no arc starts on its bound
def test_principle_of_optimality(rest, t):
    start = dict(zip(STATES, map(float, rest.states([t])[:, 0]), strict=True))
    later = solve_jerk_limited(**MOVE, intervals=N, initial_state=start)
    assert later.success and later.certified and not later.at_rest
    # 1e-7 s: the bound; both optima are refined to ~1e-12 s (switching times solved
    # by Newton on exact propagation)
    assert later.final_time == pytest.approx(rest.final_time - t, abs=1e-7)
    # the state is a moving one: no rest-to-rest S-curves, no jerk-free reference (it has no
    # acceleration state)
    assert later.baselines == {} and later.jerk_free_time is None
    data = later.as_dict()
    assert data["initial_state"]["acceleration_m_s2"] == pytest.approx(start["acceleration"])


def test_independent_resimulation_from_the_measured_state():
    start = {"position": 0.0, "speed": 0.4, "acceleration": 0.2, "sway_angle": 0.02,
             "sway_rate": -0.01}
    result = solve_jerk_limited(**MOVE, intervals=N, compare_jerk_free=False,
                                initial_state=start)
    assert result.success and result.certified
    x0 = np.array([start[name] for name in STATES])
    assert result.start == tuple(x0)
    # closed form from the state: the target at rest (1e-7: TERMINAL_TOLERANCE of a success)
    final = propagate_jerk_pendulum(result.jerk, MOVE["rope_length"], 9.81, x0)
    np.testing.assert_allclose(final, [MOVE["distance"], 0, 0, 0, 0], atol=1e-7)
    assert result.terminal_error < 1e-7
    np.testing.assert_allclose(result.states([0.0])[:, 0], x0, atol=1e-15)
    # CVODES on the engine's jerk model agrees with the closed form (1e-9: its tolerances 1e-13)
    model = jerk_pendulum()
    cvodes = simulate(model, result.jerk, x0, model.parameter_values(
        rope_length=MOVE["rope_length"], gravity=9.81), points_per_arc=2, abstol=1e-13,
        reltol=1e-13).final_state
    np.testing.assert_allclose(cvodes, final, atol=1e-9)
    # the nonlinear re-simulation starts from the state too: from rest it would differ
    assert nonlinear_residual_sway(result.jerk, MOVE["rope_length"], 9.81, x0) == \
        result.residual_sway_nonlinear
    assert nonlinear_residual_sway(result.jerk, MOVE["rope_length"], 9.81) != \
        result.residual_sway_nonlinear


def test_jerk_free_reference_from_a_state_without_acceleration():
    start = {"position": 2.0, "speed": 0.8}
    result = solve_jerk_limited(**MOVE, intervals=N, initial_state=start)
    assert result.success and result.certified
    # the jerk-free move from the same state is a relaxation: never slower
    assert result.jerk_free_time is not None and result.gap > 0.0
    assert result.final_time < REST_TIME


def test_cli_transfer_with_max_jerk_from_a_state(capsys, tmp_path):
    export = tmp_path / "plan.json"
    assert main([*CLI_MOVE, "--max-jerk", "1", "--initial-position", "2",
                 "--initial-speed", "0.5", "--initial-acceleration", "0.3",
                 "--initial-sway-deg", "1", "--sample-time", "0.05", "--export", str(export),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["success"] and data["certified"] and data["baselines"] == {}
    assert data["initial_state"]["acceleration_m_s2"] == 0.3
    assert data["initial_state"]["sway_angle_rad"] == pytest.approx(math.radians(1.0))
    # the PLC re-plan from the same state, checked by exact ZOH propagation from it
    assert data["sampled_success"] and data["sampled_terminal_error"] < 1e-8
    assert data["sampled_final_time_s"] >= data["final_time_s"]
    document = json.loads(export.read_text())
    assert document["metadata"]["initial_state"]["speed"] == 0.5
    first = {name: column[0] for name, column in document["table"].items()}
    assert (first["position_m"], first["speed_m_s"]) == (2.0, 0.5)
    # the first setpoint moves from the measured acceleration within J TS
    assert abs(first["acceleration_m_s2"] - 0.3) <= 1.0 * 0.05 * (1 + 1e-6)


@pytest.mark.parametrize("extra, flag", [
    (["--max-jerk", "1", "--initial-acceleration", "nan"], "--initial-acceleration"),
    (["--max-jerk", "1", "--initial-acceleration", "0.7"], "--initial-acceleration"),
    (["--max-jerk", "1", "--initial-speed", "1.6"], "--initial-speed"),
    (["--initial-acceleration", "0.1"], "--initial-acceleration"),
    (["--sample-time", "0.05", "--initial-speed", "0.5"], "--max-jerk"),
    (["--drive-time-constant", "0.2", "--initial-sway-deg", "1"], "--initial-sway-deg"),
    (["--initial-rope-speed", "0.2"], "--initial-rope-speed"),
    (["--hoist-to", "3", "--hoist-speed", "0.8", "--initial-rope-speed", "-0.9"],
     "--initial-rope-speed"),
    (["--hoist-to", "3", "--initial-rope-speed", "nan"], "--initial-rope-speed"),
    (["--hoist-to", "3", "--initial-speed", "0.5", "--max-sway-deg", "5"], "--max-sway-deg"),
])
def test_cli_refuses_before_solving(extra, flag, capsys):
    assert main([*CLI_MOVE, *extra]) == 2
    assert flag in capsys.readouterr().err


@pytest.fixture(scope="module")
def hoisting():
    return solve_hoisting_transfer(intervals=N, baselines=False, initial_rope_length=8.0,
                                   **HOIST)


def test_hoisting_from_rest_nothing_changes(hoisting):
    assert hoisting.success and hoisting.at_rest
    assert hoisting.final_time == pytest.approx(HOIST_REST_TIME, abs=1e-9)


@pytest.mark.parametrize("k", [10, 20])
def test_hoisting_principle_of_optimality(hoisting, k):
    # the answer is the RK4 grid optimum (not refined): started at node k with the rope length
    # there, on the remaining N - k intervals, the same grid problem's tail is optimal
    solution = hoisting.solution
    t = float(np.sum(solution.interval_durations[:k]))
    state = dict(zip(solution.problem.model.state_names, map(float, solution.states[:, k]),
                     strict=True))
    length = state.pop("rope_length")
    later = solve_hoisting_transfer(intervals=N - k, initial_rope_length=length,
                                    initial_state=state, **HOIST)
    assert later.success and not later.at_rest and later.baselines == {}
    # 1e-7 s: both grid optima are solved by IPOPT to 1e-8 (seen: ~5e-9 s)
    assert later.final_time == pytest.approx(hoisting.final_time - t, abs=1e-7)
    # re-simulated by CVODES on model (25) from the measured state: 1e-5 as from rest
    # (tests/test_transfer.py, the RK4 grid's own error)
    assert later.terminal_error < 1e-5
    assert later.initial_state["rope_speed"] == state["rope_speed"]


def test_hoisting_initial_rope_length_is_the_spec_s():
    with pytest.raises(InvalidParameterError, match="rope_length"):
        solve_hoisting_transfer(intervals=N, initial_rope_length=8.0,
                                initial_state={"rope_length": 7.0}, **HOIST)


def test_cli_hoisting_from_a_state(capsys):
    assert main([*CLI_MOVE[:4], "8", *CLI_MOVE[5:], "--hoist-to", "4", "--hoist-speed", "0.8",
                 "--hoist-accel", "0.4", "--intervals", str(N), "--initial-speed", "0.5",
                 "--initial-rope-speed", "-0.3", "--initial-sway-deg", "2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["success"] and data["baselines"] == {}
    assert data["acceleration_while_hoisting"] is None  # a move from rest: not beside this one
    assert data["initial_state"]["rope_speed_m_s"] == -0.3
    assert data["initial_state"]["rope_length_m"] == 8.0


def test_the_old_hoisting_solver_is_a_deprecated_alias_of_the_pipeline(hoisting):
    """``HoistingTransferSolver`` keeps its signature and its answer (the same grid
    optimum to the last bit) and says what replaces it."""
    from crane_ocp.problems.hoisting import HoistingTransferSolver

    with pytest.warns(DeprecationWarning, match="GridSolver"):
        solver = HoistingTransferSolver(intervals=N)
    old = solver.solve(baselines=False, initial_rope_length=8.0, **HOIST)
    assert old.final_time == hoisting.final_time
    assert old.grid.iterations == hoisting.grid.iterations
