"""``accel`` and the double pendulum from a measured state, and with a sway limit (issue 20).

Principle of optimality: started from the state of an optimal plan at time t (exact
propagation of its refined arcs), the remaining time is T - t. The times t lie in the first
arcs, where the remaining structure has as many free durations as terminal conditions. The
tolerance 1e-7 s is the issue's; the refinements reach ~1e-13 s here.
Deterministic (no random input), small moves and modest grids.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_ocp.checks import check_nonlinear_move, pendulum_states
from crane_ocp.cli.main import main
from crane_ocp.problems.acceleration import solve_acceleration
from crane_ocp.problems.double_pendulum import (
    DoublePendulumSpec,
    propagate_double_pendulum,
    solve_double_pendulum,
)

ACCEL = {"rope_length": 20.0, "max_speed": 3.0, "max_acceleration": 1.0}
DOUBLE = DoublePendulumSpec(distance=10.0, rope_length=10.0, rigging_length=5.0,
                            mass_ratio=4.0, max_speed=2.0, max_acceleration=1.0, intervals=80)
DOUBLE_STATES = ("position", "speed", "hook_angle", "hook_rate", "payload_angle",
                 "payload_rate")


@pytest.fixture(scope="module")
def accel():
    return solve_acceleration(intervals=60, global_check=True, **ACCEL)


@pytest.fixture(scope="module")
def double():
    return solve_double_pendulum(DOUBLE, baselines=False)


def _accel_state(result, t: float) -> dict[str, float]:
    solution = result.refinement.solution
    d, u = solution.interval_durations, solution.inputs[0]
    edges = np.concatenate([[0.0], np.cumsum(d)])
    k = int(np.searchsorted(edges, t, side="right") - 1)
    state = pendulum_states(np.append(d[:k], t - edges[k]), u[:k + 1], 20.0, 9.81)[:, -1]
    return dict(zip(("position", "speed", "sway_angle", "sway_rate"), map(float, state),
                    strict=True))


def test_accel_from_rest_is_the_closed_form(accel) -> None:
    assert accel.certified and accel.global_check["passed"]
    assert accel.at_rest and accel.sway_limit is None
    # the closed form (20)-(24) to 1e-9 s, as before initial states existed
    assert accel.refined.final_time == pytest.approx(accel.analytic.final_time, abs=1e-9)
    data = accel.as_dict()
    assert data["sway_limit_deg"] is None and data["initial_state"]["speed_m_s"] == 0.0


@pytest.mark.parametrize("t", [1.0, 2.0])  # inside the first "+" arc (switch at 2.175 s)
def test_accel_principle_of_optimality(accel, t: float) -> None:
    start = _accel_state(accel, t)
    again = solve_acceleration(intervals=60, global_check=True, initial_state=start, **ACCEL)
    assert again.refined.final_time == pytest.approx(accel.refined.final_time - t, abs=1e-7)
    assert again.certified and again.global_check["passed"]
    check = again.independent_check()  # exact re-simulation from the given state
    assert check.passed and max(check.errors.values()) < 1e-9
    assert not again.at_rest and again.analytic is None
    data = again.as_dict()
    assert not data["analytic"]["available"] and "from rest" in data["analytic"]["reason"]
    assert data["initial_state"]["sway_rate_rad_s"] == start["sway_rate"]


def test_accel_sway_limit(accel) -> None:
    free = math.degrees(accel.independent_check().max_sway_rad)  # 6.97 deg
    above = solve_acceleration(intervals=60, sway_limit=math.radians(free + 1.0), **ACCEL)
    assert above.refined.final_time == pytest.approx(accel.refined.final_time, abs=1e-9)
    times = []
    for degrees in (6.5, 6.0):  # touch points: certified
        limited = solve_acceleration(intervals=60, sway_limit=math.radians(degrees), **ACCEL)
        assert limited.certified and limited.global_check is None
        assert math.degrees(limited.independent_check().max_sway_rad) <= degrees + 1e-6
        assert limited.as_dict()["sway_limit_deg"] == pytest.approx(degrees, rel=1e-12)
        times.append(limited.refined.final_time)
    assert accel.refined.final_time < times[0] < times[1]


def test_accel_nonlinear_from_a_measured_state() -> None:
    start = {"speed": 1.0, "sway_angle": math.radians(1.0)}
    result = solve_acceleration(intervals=60, model="nonlinear", initial_state=start, **ACCEL)
    assert result.certified and result.success
    check = result.independent_check()  # CVODES from the given state
    assert check.passed and "CVODES" in check.method
    solution = result.refinement.solution
    from_rest = check_nonlinear_move(
        solution.interval_durations, solution.inputs[0], rope_length=20.0, gravity=9.81,
        max_acceleration=1.0, input_bounds=(-1.0, 1.0), target=(None, 3.0, 0.0, 0.0),
        max_speed=3.0)
    assert not from_rest.passed  # the move is the state's: from rest it ends off the target


def test_double_from_rest(double) -> None:
    # today's answer (from rest) to 1e-9 s
    assert double.final_time == pytest.approx(8.30024900235617, abs=1e-9)
    assert double.certified and double.at_rest and double.sway_limit is None


@pytest.mark.parametrize("t", [1.0, 2.0])  # inside the first pulse and the first cruise
def test_double_principle_of_optimality(double, t: float) -> None:
    state = propagate_double_pendulum(double.profile, DOUBLE, None, np.array([t]))[:, 0]
    start = dict(zip(DOUBLE_STATES, map(float, state), strict=True))
    again = solve_double_pendulum(DOUBLE, baselines=False, initial_state=start)
    assert again.final_time == pytest.approx(double.final_time - t, abs=1e-7)
    assert again.certified and not again.at_rest and again.baselines == {}
    # the independent modal propagation from the given state ends at rest at the target
    final = propagate_double_pendulum(again.profile, DOUBLE, again.start)
    assert abs(final[0] - DOUBLE.distance) < 1e-9 and np.max(np.abs(final[1:])) < 1e-9
    assert again.terminal_error < 1e-9 and again.linear.largest < 1e-9
    assert again.as_dict()["initial_state"]["payload_rate_rad_s"] == start["payload_rate"]


def test_double_payload_sway_limit(double) -> None:
    free = math.degrees(double.max_sway[1])  # 9.12 deg
    above = solve_double_pendulum(DOUBLE, baselines=False, sway_limit=math.radians(free + 3))
    assert above.final_time == pytest.approx(double.final_time, abs=1e-9)
    limited = solve_double_pendulum(DOUBLE, baselines=False, sway_limit=math.radians(8.5))
    assert limited.certified and limited.success
    # the dense exact re-simulation keeps the limit (1e-6 deg, the tolerance)
    assert math.degrees(limited.max_sway[1]) <= 8.5 + 1e-6
    assert limited.final_time > double.final_time
    assert limited.as_dict()["sway_limit_deg"] == pytest.approx(8.5, rel=1e-12)


@pytest.mark.parametrize(("argv", "flag"), [
    (["accel", "--initial-speed", "nan"], "--initial-speed"),
    (["accel", "--initial-speed", "3.5"], "--initial-speed"),
    (["accel", "--max-sway-deg", "3", "--initial-sway-deg", "4"], "--initial-sway-deg"),
    (["accel", "--max-jerk", "2", "--initial-sway-deg", "1"], "--initial-sway-deg"),
    (["transfer", "--model", "double-pendulum", "--initial-speed", "4"], "--initial-speed"),
    (["transfer", "--model", "double-pendulum", "--initial-sway-deg", "1"], "--initial-sway-deg"),
    (["transfer", "--model", "double-pendulum", "--max-sway-deg", "2",
      "--initial-payload-sway-deg", "3"], "--initial-payload-sway-deg"),
    (["transfer", "--initial-hook-sway-deg", "1"], "--initial-hook-sway-deg"),
    (["transfer", "--model", "double-pendulum", "--initial-payload-sway-rate-deg-s", "inf"],
     "--initial-payload-sway-rate-deg-s"),
])
def test_bad_input_is_refused_naming_the_flag(capsys, argv: list[str], flag: str) -> None:
    assert main(argv) == 2
    assert flag in capsys.readouterr().err
