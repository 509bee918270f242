"""Moves from a measured state (issue 20, item 1), on the constant-rope transfer.

The pipeline poses the state once for every family (:class:`crane_ocp.problems.pipeline.Pose`);
these tests hold the transfer to the issue's checks:

- from rest the answer is the problem as formulated (an empty pose is no pose);
- the principle of optimality: started from the state of the optimal 50 m plan (20 m rope,
  3 m/s, 1 m/s^2, T = 20.25 s) at t = 2, 6 and 10 s, the remaining time is T - t. The state is
  propagated here, by sin/cos, from the refined arcs. Late in the plan (t = 15 s) the last three
  arcs leave no free duration for the sway, a degenerate problem, so it is not taken;
- every plan is re-simulated here from the given state (numpy sin/cos, not the package) and
  reaches the target at rest without sway, within its bounds;
- a trolley at 3 m/s with 3 m to go brakes past the target and comes back, certified, and the
  independent global check (LP from the same state, then Newton) agrees;
- seeded random measured states (position, both directions of speed, sway angle and rate).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from crane_ocp.problems.transfer import solve_transfer

G = 9.81
MOVE = {"distance": 50.0, "rope_length": 20.0, "max_speed": 3.0, "max_acceleration": 1.0}
STATES = ("position", "speed", "sway_angle", "sway_rate")


def _propagate(durations, values, start, rope_length: float, until: float = math.inf):
    """[position, speed, phi, phi'] of the linear pendulum phi'' = -(g/l) phi - u/l after the
    arcs (s, m/s^2), from ``start``, stopping at ``until`` (s)."""
    w = math.sqrt(G / rope_length)
    x = np.array(start, dtype=float)
    now = 0.0
    for h, u in zip(durations, values, strict=True):
        h = min(float(h), until - now)
        if h <= 0.0:
            break
        p, v, phi, rate = x
        c, s = math.cos(w * h), math.sin(w * h)
        rest = -u / G
        x = np.array([p + v * h + u * h * h / 2, v + u * h,
                      rest + (phi - rest) * c + rate / w * s, -(phi - rest) * w * s + rate * c])
        now += h
    return x


def _arcs(result):
    """The plan's merged arcs: durations (s) and accelerations (m/s^2)."""
    profile = result.profile
    return np.asarray(profile.durations), np.asarray(profile.values).ravel()


def _reaches_the_target(result, start) -> None:
    """Independent re-simulation from ``start``: at rest at ``distance`` without sway (scaled
    by the move, vmax and a_max / g: the package's own check tolerance 1e-6 is looser than
    the 1e-8 used here), and |u| <= a_max, |v| <= vmax at every arc end."""
    durations, values = _arcs(result)
    end = _propagate(durations, values, start, result.rope_length)
    scales = np.array([result.distance, result.max_speed, result.max_acceleration / G,
                       result.max_acceleration / G * math.sqrt(G / result.rope_length)])
    assert np.all(np.abs(end - [result.distance, 0.0, 0.0, 0.0]) / scales < 1e-8), end
    assert np.max(np.abs(values)) <= result.max_acceleration * (1 + 1e-12)
    speeds = [_propagate(durations[:k], values[:k], start, result.rope_length)[1]
              for k in range(len(durations) + 1)]
    assert np.max(np.abs(speeds)) <= result.max_speed * (1 + 1e-9)


@pytest.fixture(scope="module")
def whole():
    return solve_transfer(**MOVE, global_check=True, baselines=False)


def test_from_rest_the_pose_changes_nothing(whole):
    rest = solve_transfer(**MOVE, global_check=True, baselines=False,
                          initial_state={name: 0.0 for name in STATES})
    assert rest.final_time == whole.final_time  # the same problem: bit-identical
    assert whole.as_dict()["initial_state"] == {"position_m": 0.0, "speed_m_s": 0.0,
                                                "sway_angle_rad": 0.0, "sway_rate_rad_s": 0.0}
    assert whole.as_dict()["sway_limit_deg"] is None


@pytest.mark.parametrize("t", [2.0, 6.0, 10.0])
def test_the_principle_of_optimality(whole, t):
    assert whole.certified
    sol = whole.refinement.solution
    first = np.concatenate([[0], np.cumsum(sol.intervals)])
    durations = np.asarray(sol.stage_durations)
    values = [float(sol.inputs[0, first[i]]) for i in range(len(durations))]
    state = _propagate(durations, values, np.zeros(4), 20.0, until=t)
    # on the cruise the speed is the limit to rounding: the bound is the problem's, not 3 + 4e-15
    state[1] = min(state[1], MOVE["max_speed"])
    rest = solve_transfer(**MOVE, global_check=True, baselines=False,
                          initial_state=dict(zip(STATES, state, strict=True)))
    assert rest.certified and rest.global_check["passed"]
    # 1e-7 s: the tolerance; the remaining move is refined on exact arcs (seen 2e-12)
    assert rest.final_time == pytest.approx(whole.final_time - t, abs=1e-7)
    _reaches_the_target(rest, state)


def test_a_trolley_too_fast_to_stop_overshoots_and_comes_back():
    start = (47.0, 3.0, 0.0, 0.0)
    result = solve_transfer(**MOVE, global_check=True, baselines=False,
                            initial_state=dict(zip(STATES, start, strict=True)))
    assert result.certified and result.global_check["passed"]
    assert result.global_check["independent_time_s"] == pytest.approx(result.final_time,
                                                                       abs=1e-8)
    # braking at 1 m/s^2 from 3 m/s takes 4.5 m: it passes the target, so the first arc brakes
    durations, values = _arcs(result)
    assert values[0] == -MOVE["max_acceleration"]
    positions = [_propagate(durations[:k], values[:k], start, 20.0)[0]
                 for k in range(1, len(durations))]
    assert max(positions) > MOVE["distance"]
    # the trolley alone needs 3 s to stop and 2 sqrt(1.5) s back: the load costs more
    assert result.final_time > 3.0 + 2.0 * math.sqrt(1.5)
    _reaches_the_target(result, start)
    assert result.baselines == {}  # rest-to-rest recipes do not apply from a moving state


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_measured_states(seed):
    rng = np.random.default_rng(seed)
    start = (float(rng.uniform(0.0, 40.0)), float(rng.uniform(-3.0, 3.0)),
             math.radians(float(rng.uniform(-3.0, 3.0))),
             math.radians(float(rng.uniform(-2.0, 2.0))))
    result = solve_transfer(**MOVE, global_check=True, baselines=False,
                            initial_state=dict(zip(STATES, start, strict=True)))
    assert result.certified and result.global_check["passed"], (start, result.status)
    _reaches_the_target(result, start)
    assert result.independent_check().passed


def _cli(*flags: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "crane_ocp.cli.main", "transfer", *flags],
                          capture_output=True, text=True, timeout=300)


def test_the_command_line_from_a_swinging_start():
    done = _cli("--distance", "20", "--rope-length", "10", "--initial-position", "2",
                "--initial-speed", "-0.5", "--initial-sway-deg", "2",
                "--initial-sway-rate-deg-s", "-1", "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["certified"] and data["global_check"]["passed"]
    assert data["initial_state"] == pytest.approx({
        "position_m": 2.0, "speed_m_s": -0.5, "sway_angle_rad": math.radians(2.0),
        "sway_rate_rad_s": math.radians(-1.0)}, rel=1e-15)


@pytest.mark.parametrize(("flags", "named"), [
    (("--initial-speed", "nan"), "--initial-speed"),
    (("--initial-speed", "3.5"), "--initial-speed"),
    (("--initial-sway-deg", "75"), "--initial-sway-deg"),
    (("--initial-sway-deg", "4", "--max-sway-deg", "3"), "--initial-sway-deg"),
    (("--max-sway-deg", "0"), "--max-sway-deg"),
    (("--initial-acceleration", "0.5"), "--initial-acceleration"),
    (("--max-sway-deg", "5", "--robust", "0.1"), "--max-sway-deg")])
def test_bad_initial_states_are_refused_before_any_solve(flags, named):
    done = _cli(*flags)
    assert done.returncode == 2 and named in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
