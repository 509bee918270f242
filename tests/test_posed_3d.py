"""The 3D crane and the container scene from a measured state, and the scene's sway limit
(issue 20): from rest nothing changes, the principle of optimality, exact re-simulation from the
given state, a sway limit kept by the dense re-simulation, bad input refused naming the flag."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crane_ocp import InvalidParameterError
from crane_ocp.cli.main import main
from crane_ocp.models import hoisting_pendulum
from crane_ocp.problems.crane3d import (
    TERMINAL_TOLERANCE,
    Crane3DSolver,
    crane3d_spec,
    crane_state,
)
from crane_ocp.problems.crane3d.solver import moving_start
from crane_ocp.problems.scene import clearance_along, scene_from_dict, solve_scene
from crane_ocp.problems.scene.checks import grid_profile
from crane_ocp.report_terminal import EXAMPLE_SCENE
from crane_ocp.simulate import simulate

START, TARGET, N = (0.0, 0.0, 10.0), (8.0, 4.0, 8.0), 40


@pytest.fixture(scope="module")
def rest3d():
    """The unconstrained 3D move from rest on N and 2N intervals (no effort phase, so the
    dense re-simulation is the minimum-time plan's own)."""
    return [Crane3DSolver(intervals=n, minimise_effort=False).solve(start=START, target=TARGET)
            for n in (N, 2 * N)]


def _state_at(result, t: float) -> tuple[float, dict[str, float]]:
    """The point of the dense CVODES re-simulation ``result.trajectory`` nearest ``t`` (s):
    its time and state by name."""
    traj = result.trajectory
    k = int(np.argmin(np.abs(traj.time - t)))
    return float(traj.time[k]), dict(zip(traj.model.state_names, traj.states[:, k],
                                         strict=True))


def test_crane3d_from_the_rest_state_is_the_move_from_rest(rest3d):
    again = Crane3DSolver(intervals=N, minimise_effort=False).solve(
        start=START, target=TARGET, initial_state=crane_state(START))
    assert again.final_time == rest3d[0].final_time  # the same NLP, not a posed one
    assert again.as_dict()["initial_state"]["trolley_speed_m_s"] == 0.0


@pytest.mark.parametrize("fraction", [0.2, 0.5])
def test_crane3d_principle_of_optimality(rest3d, fraction):
    """From the plan's own state at t (its exact re-simulation), the remaining time is
    T - t, to what the grid resolves. The 3D crane is solved on the grid without
    refinement: a voltage switches only at a node, so each grid optimum lies above the
    continuous one by up to a switching error of the deciding axis that jumps with where its
    switch falls between nodes (not monotone in N). Its scale is delta = |T_N - T_2N| from
    rest (5e-3 s here); the remaining move, on a grid of the same density (intervals in
    proportion to its time), agrees within 2 delta (observed 1.0 delta at t = 0.2 T and
    5e-3 delta at t = 0.5 T). The exact part is exact: the remaining move, re-simulated by
    CVODES (1e-14) from the measured state, reaches the target within TERMINAL_TOLERANCE."""
    plan, finer = rest3d
    total, delta = plan.final_time, abs(plan.final_time - finer.final_time)
    t, state = _state_at(plan, fraction * plan.final_time)
    start = (state["trolley_position"], state["girder_position"], state["rope_length"])
    intervals = max(4, 2 * round(N * (total - t) / total / 2))
    rest = Crane3DSolver(intervals=intervals, minimise_effort=False).solve(
        start=start, target=TARGET, initial_state=state)
    assert rest.success and rest.accurate
    assert abs(rest.final_time + t - total) <= 2 * delta
    assert rest.terminal_error["position_m"] <= TERMINAL_TOLERANCE["position_m"]
    given = rest.as_dict()["initial_state"]
    assert given["load_x_speed_m_s"] == pytest.approx(state["load_x_speed"], abs=0)
    # the re-simulation starts at the measured state itself
    assert np.allclose(rest.trajectory.states[:, 0],
                       [state[n] for n in rest.trajectory.model.state_names], atol=0)


def test_crane3d_braking_variant_from_a_moving_start():
    """The braking variant's free drive stage takes any start; its braking stage keeps
    (30)-(32) under dense re-simulation (1e-9 m^2/s^3, as from rest), and it is no faster than
    the unconstrained move (IPOPT's accuracy, TIME_TOLERANCE)."""
    moving = crane_state((2.0, 1.0, 9.0), {"trolley_speed": 0.8, "girder_speed": -0.3,
                                            "rope_speed": -0.2, "swing_x": math.radians(3.0),
                                            "swing_y_rate": math.radians(-2.0)})
    comparison = Crane3DSolver(intervals=N).compare(
        start=(2.0, 1.0, 9.0), target=TARGET, variants=("lyapunov-braking",),
        initial_state=moving)
    free, braking = comparison.reference, comparison.result("lyapunov-braking")
    assert free.success and braking.success and braking.accurate
    assert braking.lyapunov_violation is not None and braking.lyapunov_violation <= 1e-9
    assert braking.final_time >= free.final_time * (1 - 1e-7)
    assert braking.trajectory.states[1, 0] == 0.8


def test_crane3d_motion_places_the_load():
    state = crane_state((1.0, 2.0, 10.0), {"swing_x": math.radians(30.0), "rope_speed": 0.5,
                                            "swing_x_rate": 0.1})
    assert state["load_x"] == pytest.approx(1.0 + 5.0, rel=1e-15)
    assert state["load_x_speed"] == pytest.approx(0.5 * 0.5 + 10.0 * math.cos(math.pi / 6)
                                                  * 0.1, rel=1e-15)
    with pytest.raises(InvalidParameterError, match="motion"):
        crane_state((0, 0, 10), {"load_x": 1.0})


def test_crane3d_consistent_variant_refuses_a_moving_start():
    """Its linear form needs a start at rest: refused before any build; the rest state
    itself is no moving start."""
    solver = Crane3DSolver(intervals=N)
    for call in (solver.solve, solver.compare):
        with pytest.raises(InvalidParameterError, match="lyapunov-consistent"):
            call(start=START, target=TARGET, initial_state=crane_state(
                START, {"trolley_speed": 0.5}), **({"variant": "lyapunov-consistent"}
                                                    if call == solver.solve else {}))
    assert not solver.grids
    assert moving_start(crane3d_spec(start=START, target=TARGET), ("lyapunov-consistent",),
                        crane_state(START)) == {}


@pytest.mark.parametrize("argv, flag", [
    (["crane3d", "--initial-trolley-speed", "nan"], "--initial-trolley-speed"),
    (["crane3d", "--initial-sway-x-deg", "75"], "--initial-sway-x-deg"),
    (["crane3d", "--variant", "lyapunov-consistent", "--initial-girder-speed", "0.2"],
     "--initial-girder-speed"),
    (["crane3d", "--variant", "all", "--initial-sway-y-rate-deg-s", "1"],
     "--initial-sway-y-rate-deg-s"),
    (["crane3d", "--speed-limit", "1", "1", "1", "--initial-rope-speed", "1.5"],
     "--initial-rope-speed"),
])
def test_crane3d_cli_refuses_bad_initial_state(capsys, argv, flag):
    assert main(argv) == 2
    assert flag in capsys.readouterr().err


# ------------------------------------------------------------------------------- scene
SCENE = scene_from_dict(EXAMPLE_SCENE)
STARTS = ("straight", "just-clear")


@pytest.fixture(scope="module")
def free_scene():
    return solve_scene(SCENE, intervals=60, starts=STARTS, baselines=False)


def test_scene_from_rest_is_unchanged(free_scene):
    again = solve_scene(SCENE, intervals=60, starts=STARTS, baselines=False,
                        initial_state={"speed": 0.0, "sway_angle": 0.0})
    assert again.final_time == free_scene.final_time
    assert free_scene.as_dict()["sway_limit_deg"] is None


def test_scene_from_a_moving_state_independently_resimulated():
    """Moving at 1 m/s with 1.2 deg sway and the hoist lifting: the move solves, and an
    independent CVODES re-simulation of its inputs from that state reaches the target at rest
    (1e-6 m, m/s, rad: the RK4 grid's error, about 1e-9 here) clear of the stack."""
    given = {"speed": 1.0, "rope_speed": -0.3, "sway_angle": math.radians(1.2),
             "sway_rate": 0.01}
    result = solve_scene(SCENE, intervals=60, starts=STARTS, initial_state=given)
    assert result.success and result.checks_passed and not result.baselines
    model = hoisting_pendulum(True)
    x0 = {"position": SCENE.trolley.start_m, "rope_length": SCENE.hoist.start_rope_m, **given}
    traj = simulate(model, grid_profile(result.solution),
                    np.array([x0[n] for n in model.state_names]),
                    model.parameter_values(gravity=SCENE.gravity), points_per_arc=12,
                    abstol=1e-12, reltol=1e-12)
    final = dict(zip(model.state_names, traj.final_state, strict=True))
    target = {"position": SCENE.trolley.end_m, "speed": 0.0, "rope_length": SCENE.hoist.end_rope_m,
              "rope_speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}
    assert max(abs(final[n] - v) for n, v in target.items()) <= 1e-6
    x = traj.state("position")
    length, phi = traj.state("rope_length"), traj.state("sway_angle")
    clearance = clearance_along(SCENE, x + length * np.sin(phi),
                                SCENE.rail_height_m - length * np.cos(phi))
    assert clearance is not None and clearance >= SCENE.clearance_m - 1e-5
    assert result.as_dict()["initial_state"]["speed_m_s"] == 1.0


def test_scene_sway_limit(free_scene):
    """A limit above the free optimum's largest sway (12.8 deg) changes nothing (inactive
    bounds; the same optimum to IPOPT's accuracy, 1e-9 relative); tighter limits are kept by
    the dense re-simulation (1e-6 deg, SWAY_LIMIT_TOLERANCE) after the back-off, and the time
    grows as the limit tightens."""
    free = math.degrees(free_scene.max_sway)
    loose = solve_scene(SCENE, intervals=60, starts=STARTS, baselines=False,
                        sway_limit=math.radians(free + 2.0))
    assert loose.final_time == pytest.approx(free_scene.final_time, rel=1e-9)
    times = [free_scene.final_time]
    for degrees in (4.0, 2.0):
        limited = solve_scene(SCENE, intervals=60, starts=STARTS, baselines=False,
                              sway_limit=math.radians(degrees))
        assert limited.success and limited.checks_passed and limited.sway_limit_ok
        assert math.degrees(limited.max_sway) <= degrees + 1e-6
        assert limited.as_dict()["sway_limit_deg"] == pytest.approx(degrees, rel=1e-15)
        times.append(limited.final_time)
    assert times == sorted(times) and times[0] < times[-1]


PLAIN = {"rail_height_m": 30.0,
         "trolley": {"start_m": 0.0, "end_m": 20.0, "max_speed_m_s": 2.0, "max_accel_m_s2": 0.8},
         "hoist": {"start_rope_m": 15.0, "end_rope_m": 10.0, "min_rope_m": 5.0,
                   "max_rope_m": 20.0, "max_speed_m_s": 1.0, "max_accel_m_s2": 0.5}}


@pytest.mark.parametrize("data, intervals, fractions", [(PLAIN, 40, (0.2, 0.4)),
                                                        (EXAMPLE_SCENE, 60, (0.1,))])
def test_scene_principle_of_optimality(data, intervals, fractions):
    """From the state of the scene's optimal move at t (its dense CVODES re-simulation; the
    scene then starts at that trolley position and rope length), the remaining time is T - t
    to what the grid resolves. Like the 3D crane the scene is a grid optimum (RK4, no
    refinement), so the scale is delta = |T_N - T_2N| from rest (7e-3 s plain, 2e-2 s over
    the stack) and the remaining move, on a grid of the same density, agrees within 2 delta
    (observed: 2e-8 and 4e-7 s for the plain move, whose one free stage the remaining grid
    nearly reproduces; 3e-3 s over the stack, where the stage boundaries at the stack edges
    move with the grid)."""
    scene = scene_from_dict(data)
    plan, finer = (solve_scene(scene, intervals=n, starts=("straight",), baselines=False)
                   for n in (intervals, 2 * intervals))
    total, delta = plan.final_time, abs(plan.final_time - finer.final_time)
    for fraction in fractions:
        t, state = _state_at(plan.best.check, fraction * total)
        moved = {**data, "trolley": {**data["trolley"], "start_m": state["position"]},
                 "hoist": {**data["hoist"], "start_rope_m": state["rope_length"]}}
        rest = solve_scene(scene_from_dict(moved), intervals=max(16, round(
            intervals * (total - t) / total)), starts=("straight",), baselines=False,
            initial_state={n: state[n] for n in ("speed", "rope_speed", "sway_angle",
                                                 "sway_rate")})
        assert rest.success and rest.checks_passed
        assert abs(rest.final_time + t - total) <= 2 * delta


@pytest.mark.parametrize("extra, flag", [
    (["--initial-speed", "nan"], "--initial-speed"),
    (["--initial-speed", "9"], "--initial-speed"),
    (["--initial-rope-speed", "-2"], "--initial-rope-speed"),
    (["--initial-sway-deg", "5", "--max-sway-deg", "3"], "--initial-sway-deg"),
    (["--max-sway-deg", "0"], "--max-sway-deg"),
])
def test_scene_cli_refuses_bad_initial_state(tmp_path, capsys, extra, flag):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(EXAMPLE_SCENE))
    assert main(["scene", str(path), *extra]) == 2
    assert flag in capsys.readouterr().err
