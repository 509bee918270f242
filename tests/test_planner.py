"""The closed-loop planner (issue 21, item 1): warm path, full path, fallback, bad input.

References, all independent of the planner's own propagation and Newton:

- the pipeline (IPOPT grid, refinement, certificate) and its LP global check
  (``crane_ocp.global_check``: HiGHS on an exact grid, then its own Newton), from the same state;
- Hong's closed form (``crane_ocp.patterns.bang_bang_angles``) for the acceleration from rest;
- a matrix exponential of the linear model written here (Taylor series with scaling and
  squaring of the augmented 5x5 matrix ``[[A, B u], [0, 0]]``), for every certified plan.

The 50 m move on a 20 m rope (3 m/s, 1 m/s^2) is the issue's example: T = 20.252228910 s,
structure ``+ 0* - + 0* - + 0* -``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_ocp.errors import InvalidParameterError
from crane_ocp.patterns import bang_bang_angles
from crane_ocp.planner import AccelerationPlanner, Plan, TransferPlanner
from crane_ocp.problems.acceleration import solve_acceleration
from crane_ocp.problems.transfer import solve_transfer

G = 9.81
ROPE, VMAX, AMAX, DISTANCE = 20.0, 3.0, 1.0, 50.0
STATES = ("position", "speed", "sway_angle", "sway_rate")


# ------------------------------------------------------------------ independent reference
def _expm(matrix: np.ndarray) -> np.ndarray:
    """exp(matrix): Taylor series of degree 24 after scaling by 2^-k, then k squarings."""
    norm = float(np.max(np.sum(np.abs(matrix), axis=1)))
    k = max(0, int(math.ceil(math.log2(norm))) + 4) if norm > 0 else 0
    x = matrix / 2.0**k
    result = np.eye(len(matrix))
    term = np.eye(len(matrix))
    for n in range(1, 25):
        term = term @ x / n
        result = result + term
    for _ in range(k):
        result = result @ result
    return result


def _arc_map(duration: float, acceleration: float, rope: float) -> np.ndarray:
    """The augmented transition matrix of one arc of x'' = u, phi'' = -(g/l) phi - u/l."""
    m = np.zeros((5, 5))
    m[0, 1] = 1.0
    m[2, 3] = 1.0
    m[3, 2] = -G / rope
    m[1, 4] = acceleration
    m[3, 4] = -acceleration / rope
    return _expm(duration * m)


def _resimulate(plan: Plan, start, rope: float) -> np.ndarray:
    """States [position, speed, phi, phi'] at every arc end, by the matrix exponential."""
    x = np.append(np.asarray(start, dtype=float), 1.0)
    out = []
    for h, u in zip(plan.durations, plan.levels, strict=True):
        x = _arc_map(float(h), float(u), rope) @ x
        out.append(x[:4].copy())
    return np.array(out)


def _scales(rope: float) -> np.ndarray:
    return np.array([VMAX**2 / AMAX, VMAX, AMAX / G, AMAX / G * math.sqrt(G / rope)])


def _confirm_transfer(plan: Plan, start, target: float, rope: float = ROPE) -> None:
    """Independent check of a certified transfer plan: at rest at ``target`` without sway
    (scaled 1e-8: the planner certifies 1e-9 on its own propagation), |u| <= a_max and
    |v| <= vmax at every arc end (the speed is piecewise linear)."""
    ends = _resimulate(plan, start, rope)
    error = (ends[-1] - [target, 0.0, 0.0, 0.0]) / _scales(rope)
    assert np.max(np.abs(error)) < 1e-8, error
    assert np.max(np.abs(plan.levels)) <= AMAX * (1 + 1e-12)
    assert np.max(np.abs(ends[:, 1])) <= VMAX * (1 + 1e-9)
    assert np.all(plan.durations >= 0.0)
    assert plan.switch_times[-1] == pytest.approx(plan.final_time, abs=1e-12)


def _cold(start, target: float = DISTANCE, rope: float = ROPE, check: bool = True):
    """The pipeline from ``start`` (its frame: from the origin to ``target`` > 0)."""
    state = dict(zip(STATES, (float(v) for v in start), strict=True))
    return solve_transfer(distance=target, rope_length=rope, max_speed=VMAX,
                          max_acceleration=AMAX, global_check=check, baselines=False,
                          nonlinear=False, initial_state=state)


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def planner() -> TransferPlanner:
    return TransferPlanner(rope_length=ROPE, max_speed=VMAX, max_acceleration=AMAX, gravity=G)


@pytest.fixture(scope="module")
def nominal(planner: TransferPlanner) -> Plan:
    return planner.plan((0.0, 0.0, 0.0, 0.0), DISTANCE)


@pytest.fixture(scope="module")
def reference():
    return solve_transfer(distance=DISTANCE, rope_length=ROPE, max_speed=VMAX,
                          max_acceleration=AMAX, global_check=True, baselines=False,
                          nonlinear=False)


# ------------------------------------------------------------------ from rest
def test_from_rest_the_plan_is_the_pipelines_certified_optimum(nominal, reference):
    assert reference.certified and reference.global_check["passed"]
    assert nominal.path == "full" and nominal.certified and nominal.iterations == 0
    assert nominal.status == "certified"
    assert nominal.sequence == reference.sequence == "+ 0* - + 0* - + 0* -"
    # 1e-9 s: both polish the same arcs to machine precision
    assert nominal.final_time == pytest.approx(reference.final_time, abs=1e-9)
    assert nominal.final_time == pytest.approx(
        reference.global_check["independent_time_s"], abs=1e-9)
    np.testing.assert_allclose(nominal.switch_times[:-1], reference.switch_times, atol=1e-9)
    _confirm_transfer(nominal, (0, 0, 0, 0), DISTANCE)


def test_the_plans_own_functions_against_the_matrix_exponential(nominal):
    rng = np.random.default_rng(7)
    times = np.sort(rng.uniform(0.0, nominal.final_time + 5.0, 50))
    states = nominal.state(times)
    assert states.shape == (50, 4)
    for t, state in zip(times, states, strict=True):
        # the reference: whole arcs, then the part of the current one (0 after the end)
        x = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
        done = 0.0
        for h, u in zip(nominal.durations, nominal.levels, strict=True):
            step = min(float(h), t - done)
            if step <= 0.0:
                break
            x = _arc_map(step, float(u), ROPE) @ x
            done += step
        if t > nominal.final_time:
            x = _arc_map(t - nominal.final_time, 0.0, ROPE) @ x
        np.testing.assert_allclose(state, x[:4], rtol=0, atol=1e-10)
    a = nominal.acceleration(times)
    expected = [nominal.levels[np.searchsorted(nominal.switch_times, t, side="right")]
                if t < nominal.final_time else 0.0 for t in times]
    np.testing.assert_array_equal(a, expected)
    assert nominal.acceleration(nominal.final_time + 1.0) == 0.0
    assert nominal.acceleration(0.0) == AMAX


def test_the_acceleration_from_rest_is_hongs_closed_form():
    xi, eta = bang_bang_angles(ROPE, VMAX, AMAX, G)
    w = math.sqrt(G / ROPE)
    planner = AccelerationPlanner(rope_length=ROPE, max_acceleration=AMAX, gravity=G)
    plan = planner.plan((0.0, 0.0, 0.0), VMAX)
    assert plan.path == "full" and plan.certified and plan.sequence == "+ - +"
    assert plan.final_time == pytest.approx((2 * xi + eta) / w, abs=1e-9)
    np.testing.assert_allclose(plan.switch_times, [xi / w, (xi + eta) / w, (2 * xi + eta) / w],
                               atol=1e-9)
    end = _resimulate(plan, (0, 0, 0, 0), ROPE)[-1]
    assert abs(end[1] - VMAX) < 1e-10 and abs(end[2]) < 1e-11 and abs(end[3]) < 1e-11
    assert plan.state(plan.final_time).shape == (3,)
    # the warm path along the plan (the principle of optimality)
    for t in (0.5, 2.0, 4.0):
        again = planner.plan(plan.state(t), VMAX, elapsed=t, previous=plan)
        assert again.path == "warm" and again.certified, again.status
        assert again.final_time == pytest.approx(plan.final_time - t, abs=1e-9)


def test_the_acceleration_from_a_measured_state_equals_the_pipeline():
    planner = AccelerationPlanner(rope_length=ROPE, max_acceleration=AMAX, gravity=G)
    nominal = planner.plan((0.0, 0.0, 0.0), VMAX)
    start = nominal.state(1.5) + np.array([0.02, 0.004, -0.002])
    plan = planner.plan(start, VMAX, elapsed=1.5, previous=nominal)
    assert plan.path == "warm" and plan.certified, plan.status
    cold = solve_acceleration(rope_length=ROPE, max_speed=VMAX, max_acceleration=AMAX,
                              gravity=G, global_check=True,
                              initial_state=dict(zip(STATES[1:], start, strict=True)))
    assert cold.certified and cold.global_check["passed"]
    assert plan.final_time == pytest.approx(cold.refined.final_time, abs=1e-7)
    end = _resimulate(plan, (0.0, *start), ROPE)[-1]
    assert abs(end[1] - VMAX) < 1e-9 and abs(end[2]) < 1e-10 and abs(end[3]) < 1e-10


# ------------------------------------------------------------------ warm path
@pytest.mark.parametrize("t", [2.0, 6.0, 10.0])
def test_the_warm_path_along_the_plan_is_the_principle_of_optimality(planner, nominal, t):
    state = nominal.state(t)
    plan = planner.plan(state, DISTANCE, elapsed=t, previous=nominal)
    assert plan.path == "warm" and plan.certified and plan.status == "certified"
    assert plan.final_time == pytest.approx(nominal.final_time - t, abs=1e-9)
    _confirm_transfer(plan, state, DISTANCE)
    # without elapsed, the planner finds the time on the last plan itself
    located = planner.plan(state, DISTANCE, previous=nominal)
    assert located.path == "warm"
    assert located.final_time == pytest.approx(nominal.final_time - t, abs=1e-9)


@pytest.mark.parametrize("t, offset", [(2.0, (0.05, -0.02, 0.003, -0.002)),
                                       (9.0, (-0.1, -0.01, -0.002, 0.001))])
def test_the_warm_path_from_a_perturbed_state_equals_a_cold_solve(planner, nominal, t,
                                                                   offset):
    start = nominal.state(t) + np.array(offset)
    plan = planner.plan(start, DISTANCE, elapsed=t, previous=nominal)
    assert plan.path == "warm" and plan.certified, plan.status
    cold = _cold(start)
    assert cold.certified and cold.global_check["passed"]
    assert plan.final_time == pytest.approx(cold.final_time, abs=1e-7)
    _confirm_transfer(plan, start, DISTANCE)


def test_a_new_rope_length_on_the_warm_path(planner, nominal):
    start = nominal.state(6.0)
    plan = planner.plan(start, DISTANCE, rope_length=21.0, elapsed=6.0, previous=nominal)
    assert plan.path == "warm" and plan.certified and plan.rope_length == 21.0
    cold = _cold(start, rope=21.0)
    assert cold.certified and cold.global_check["passed"]
    assert plan.final_time == pytest.approx(cold.final_time, abs=1e-7)
    _confirm_transfer(plan, start, DISTANCE, rope=21.0)


def test_the_target_moved_mid_move(planner, nominal):
    """50 -> 35 m at t = 8 s: the structure changes (the full path), then the next re-plan
    along the new plan is warm again."""
    start = nominal.state(8.0)
    plan = planner.plan(start, 35.0, elapsed=8.0, previous=nominal)
    assert plan.certified and plan.path in ("warm", "full"), plan.status
    cold = _cold(start, target=35.0)
    assert cold.certified and cold.global_check["passed"]
    assert plan.final_time == pytest.approx(cold.final_time, abs=1e-7)
    _confirm_transfer(plan, start, 35.0)
    later = planner.plan(plan.state(1.0), 35.0, elapsed=1.0)
    assert later.path == "warm" and later.certified
    assert later.final_time == pytest.approx(plan.final_time - 1.0, abs=1e-9)


def test_a_structure_change_takes_the_full_path(planner, nominal):
    """A target of 10 m at t = 2 s: no cruise left, the warm structure cannot hold."""
    start = nominal.state(2.0)
    plan = planner.plan(start, 10.0, elapsed=2.0, previous=nominal)
    assert plan.path == "full" and plan.certified and plan.iterations == 0
    assert "0*" not in plan.sequence
    cold = _cold(start, target=10.0)
    assert plan.final_time == pytest.approx(cold.final_time, abs=1e-7)
    _confirm_transfer(plan, start, 10.0)


def test_a_state_that_cannot_be_planned_falls_back(planner, nominal):
    # 4 m/s on a 3 m/s limit: outside the problem; the pipeline refuses it
    plan = planner.plan((10.0, 4.0, 0.0, 0.0), DISTANCE, elapsed=3.0, previous=nominal)
    assert plan.path == "fallback" and not plan.certified
    assert "refused" in plan.status and "speed" in plan.status
    # the shaped stop: the trolley at rest, and no sway added (ZV: the sway it had stays 0)
    end = _resimulate(plan, (10.0, 4.0, 0.0, 0.0), ROPE)[-1]
    assert abs(end[1]) < 1e-12 and math.hypot(end[2], end[3] / math.sqrt(G / ROPE)) < 1e-12
    assert np.max(np.abs(plan.levels)) <= AMAX


def test_late_in_the_plan_without_the_full_path_the_last_plan_serves(planner, nominal):
    """The issue's hazard: at t = 15 s the last arcs leave no free duration, so from a state
    off the plan the same structure is infeasible; with the full path refused in the cycle,
    the fallback replays the last valid plan, not certified, and says so."""
    start = nominal.state(15.0) + np.array([0.0, 0.0, 1e-3, 0.0])
    plan = planner.plan(start, DISTANCE, elapsed=15.0, previous=nominal, allow_full=False)
    assert plan.path == "fallback" and not plan.certified
    assert "last valid plan" in plan.status and "warm path" in plan.status
    assert plan.final_time == pytest.approx(nominal.final_time - 15.0, abs=1e-9)
    # on the plan itself, the same late state is warm and certified
    exact = planner.plan(nominal.state(15.0), DISTANCE, elapsed=15.0, previous=nominal,
                         allow_full=False)
    assert exact.path == "warm" and exact.certified


def test_seeded_random_states_are_certified_or_say_why(planner, nominal):
    """Measured states along the plan (t in [0.5, 13] s) with seeded perturbations (1 m,
    0.2 m/s below the plan's speed, 0.5 deg, 0.5 deg/s): every certified plan is confirmed by
    the matrix exponential; the others never claim to be."""
    rng = np.random.default_rng(21)
    certified = 0
    for _ in range(25):
        t = float(rng.uniform(0.5, 13.0))
        start = nominal.state(t) + np.array([rng.uniform(-1, 1), -rng.uniform(0, 0.2),
                                             math.radians(rng.uniform(-0.5, 0.5)),
                                             math.radians(rng.uniform(-0.5, 0.5))])
        plan = planner.plan(start, DISTANCE, elapsed=t, previous=nominal, allow_full=False)
        if plan.certified:
            certified += 1
            assert plan.path == "warm"
            _confirm_transfer(plan, start, DISTANCE)
        else:
            assert plan.path == "fallback" and plan.status.startswith("fallback")
    assert certified >= 20  # the warm path serves most of the move


def test_a_new_structure_on_the_warm_path_is_prepared_for_the_next_re_plans(nominal):
    """Late in the move (the last dip, 13.7 to 15.5 s) a state off the plan leaves the
    remaining arcs no free duration; the warm path gives it room (one more arc) and may
    certify a structure the full path never built the variants of; ``prepare`` builds them
    (idle time), once."""
    planner = TransferPlanner(rope_length=ROPE, max_speed=VMAX, max_acceleration=AMAX, gravity=G)
    rng = np.random.default_rng(5)
    labels = nominal.sequence.split()
    suffixes = {" ".join(labels[k:]) for k in range(len(labels))}
    new = None
    for _ in range(60):
        t = float(rng.uniform(13.7, 15.5))
        start = nominal.state(t) + rng.normal(size=4) * [0.01, 0.005, 1e-3, 1e-3]
        start[1] = min(start[1], VMAX)
        plan = planner.plan(start, DISTANCE, elapsed=t, previous=nominal, allow_full=False)
        if plan.certified and plan.sequence not in suffixes:
            new = (plan, start)
            break
    assert new is not None, "no state needed a new structure"
    plan, start = new
    _confirm_transfer(plan, start, DISTANCE)
    assert planner.prepare(limit=0) == 0
    assert planner.prepare() > 0
    assert planner.prepare() == 0


def test_a_move_backwards_is_the_mirrored_move():
    """The problem is symmetric under x -> -x (and phi -> -phi): the move to -20 m equals the
    pipeline's move to +20 m, mirrored, and its warm re-plans stay on it."""
    planner = TransferPlanner(rope_length=ROPE, max_speed=VMAX, max_acceleration=AMAX, gravity=G)
    plan = planner.plan((0.0, 0.0, 0.0, 0.0), -20.0)
    forward = _cold((0.0, 0.0, 0.0, 0.0), target=20.0, check=False)
    assert plan.certified and plan.sequence == "- 0* + - 0* +"
    assert forward.sequence == "+ 0* - + 0* -"
    assert plan.final_time == pytest.approx(forward.final_time, abs=1e-9)
    np.testing.assert_allclose(plan.cruise_bounds, [0, -1, 0, 0, -1, 0])
    _confirm_transfer(plan, (0, 0, 0, 0), -20.0)
    again = planner.plan(plan.state(3.0), -20.0, elapsed=3.0)
    assert again.path == "warm" and again.certified
    assert again.final_time == pytest.approx(plan.final_time - 3.0, abs=1e-9)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kwargs, name", [
    ({"rope_length": -1.0}, "rope_length"),
    ({"max_speed": float("nan")}, "max_speed"),
    ({"max_acceleration": 0.0}, "max_acceleration"),
    ({"gravity": float("inf")}, "gravity"),
    ({"max_iterations": 0}, "max_iterations"),
])
def test_bad_planner_parameters_are_refused(kwargs, name):
    move = {"rope_length": ROPE, "max_speed": VMAX, "max_acceleration": AMAX, **kwargs}
    with pytest.raises(InvalidParameterError) as error:
        TransferPlanner(**move)
    assert error.value.parameter == name


@pytest.mark.parametrize("call, name", [
    (lambda p: p.plan((0.0, 0.0, 0.0), 50.0), "state"),
    (lambda p: p.plan((0.0, float("nan"), 0.0, 0.0), 50.0), "state"),
    (lambda p: p.plan((0.0, 0.0, 2.0, 0.0), 50.0), "state"),
    (lambda p: p.plan((0.0, 0.0, 0.0, 0.0), float("inf")), "target"),
    (lambda p: p.plan((0.0, 0.0, 0.0, 0.0), 50.0, rope_length=0.0), "rope_length"),
    (lambda p: p.plan((0.0, 0.0, 0.0, 0.0), 50.0, elapsed=-1.0), "elapsed"),
])
def test_bad_plan_input_is_refused_before_any_work(call, name):
    planner = TransferPlanner(rope_length=ROPE, max_speed=VMAX, max_acceleration=AMAX)
    with pytest.raises(InvalidParameterError) as error:
        call(planner)
    assert error.value.parameter == name
    assert planner.last_plan is None


def test_bad_acceleration_input_is_refused():
    planner = AccelerationPlanner(rope_length=ROPE, max_acceleration=AMAX)
    with pytest.raises(InvalidParameterError) as error:
        planner.plan((0.0, 0.0, 0.0), 0.0)
    assert error.value.parameter == "target_speed"
    with pytest.raises(InvalidParameterError) as error:
        planner.plan((0.0, 0.0, 0.0, 0.0), 3.0)
    assert error.value.parameter == "state"


def test_bad_times_of_a_plan_are_refused(nominal):
    with pytest.raises(InvalidParameterError) as error:
        nominal.state(-1.0)
    assert error.value.parameter == "time"
