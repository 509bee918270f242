"""Lyapunov function (28), its rate (29) and the motor constraints (30)-(35) of Ban et al."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from crane_ocp.errors import InvalidParameterError
from crane_ocp.lyapunov import (
    MOTOR_AXES,
    dense_motor_constraints,
    evaluate_lyapunov,
    interval_end_constraints,
    limit_voltage,
    lyapunov_function,
    lyapunov_limiter,
    lyapunov_rate,
    motor_constraints,
    motor_speed_after,
)
from crane_ocp.models import linear_pendulum, overhead_crane, spherical_crane
from crane_ocp.simulate import PiecewiseConstant, simulate


def _flat(value) -> np.ndarray:
    return np.asarray(value, dtype=float).ravel()


SPEEDS = [1, 3, 5]  # indices of x2, x4, x6
VOLTAGES = [0, 1, 2]


def _random_point(rng: np.random.Generator, model_p: np.ndarray) -> tuple[np.ndarray, ...]:
    x = rng.normal(size=10)
    x[4] = rng.uniform(2.0, 30.0)
    u = rng.uniform(-10, 10, size=3)
    p = model_p * rng.uniform(0.5, 2.0, size=model_p.size)
    return x, u, p


def _explicit_rate(x, u, p, a, b, c):
    """Eq. (29) typed in from the paper."""
    rx, kx, tx, ry, ky, ty, rz, kz, tz = p[:9]
    return (
        a * x[1] * (rx * kx / tx * u[0] - x[1] / tx) + b * x[3] * (ry * ky / ty * u[1] - x[3] / ty)
        + c * x[5] * (rz * kz / tz * u[2] - x[5] / tz))


@pytest.mark.parametrize("factory", [overhead_crane, spherical_crane])
def test_value_and_rate_match_equations_28_and_29(factory):
    model = factory()
    rng = np.random.default_rng(1)
    a, b, c = 0.7, 2.0, 3.5
    value = model.function(lyapunov_function(model, a, b, c))
    rate = model.function(lyapunov_rate(model, a, b, c))
    for _ in range(200):
        x, u, p = _random_point(rng, model.parameter_values())
        expected_value = 0.5 * (a * x[1] ** 2 + b * x[3] ** 2 + c * x[5] ** 2)
        assert float(value(x, u, p)) == pytest.approx(expected_value, rel=1e-13)
        assert float(rate(x, u, p)) == pytest.approx(_explicit_rate(x, u, p, a, b, c),
                                                     rel=1e-12, abs=1e-12)


def test_weights_may_be_symbols():
    model = overhead_crane()
    weights = ca.SX.sym("w", 3)
    rate = lyapunov_rate(model, weights[0], weights[1], weights[2])
    f = ca.Function("r", [model.x, model.u, model.p, weights], [rate])
    rng = np.random.default_rng(2)
    x, u, p = _random_point(rng, model.parameter_values())
    w = np.array([0.3, 1.7, 4.0])
    assert float(f(x, u, p, w)) == pytest.approx(_explicit_rate(x, u, p, *w), rel=1e-12)


def test_rate_equals_finite_difference_of_v_along_a_simulation():
    model = overhead_crane()
    profile = PiecewiseConstant([2.0, 1.5, 2.5], [[8, -6, 3], [5, 2, -4], [4, -3, 6]])
    x0 = [0, 0.3, 0, -0.2, 12.0, 0.1, 0.05, 0.2, 0, -0.1]
    trajectory = simulate(model, profile, x0, method="cvodes", points_per_arc=401)
    samples = evaluate_lyapunov(trajectory, 1.0, 2.0, 0.5)
    worst = scale = 0.0
    for arc in range(3):
        sl = slice(arc * 401, (arc + 1) * 401)
        t, v, dv = samples.time[sl], samples.value[sl], samples.rate[sl]
        fd = (v[2:] - v[:-2]) / (t[2:] - t[:-2])
        worst = max(worst, float(np.max(np.abs(fd - dv[1:-1]))))
        scale = max(scale, float(np.max(np.abs(dv))))
    assert worst < 1e-4 * scale


def test_motor_constraints_are_speed_times_acceleration():
    model = overhead_crane()
    constraints = motor_constraints(model)
    assert [c.axis for c in constraints] == ["trolley", "girder", "hoist"]
    assert [c.speed_state for c in constraints] == ["trolley_speed", "girder_speed", "rope_speed"]
    g = ca.Function("g", [model.x, model.u, model.p], [ca.vertcat(*(c.expression
                                                                      for c in constraints))])
    rng = np.random.default_rng(3)
    for _ in range(100):
        x, u, p = _random_point(rng, model.parameter_values())
        xdot = model.evaluate(x, u, p)
        expected = x[SPEEDS] * xdot[SPEEDS]
        np.testing.assert_allclose(_flat(g(x, u, p)), expected, rtol=1e-13, atol=1e-14)
        # Their weighted sum is V' (29).
        assert float(ca.dot(ca.DM([1.0, 2.0, 3.0]), g(x, u, p))) == pytest.approx(
            _explicit_rate(x, u, p, 1.0, 2.0, 3.0), rel=1e-12, abs=1e-12)


def _random_axis(rng: np.random.Generator) -> dict[str, float]:
    return {"radius": rng.uniform(0.1, 0.6), "gain": rng.uniform(0.1, 3.0),
            "time_constant": rng.uniform(0.05, 2.0)}


def test_closed_form_speed_matches_simulation_of_the_model():
    model = overhead_crane()
    p = model.parameter_values()
    rng = np.random.default_rng(4)
    for _ in range(10):
        x0 = [0, rng.normal(), 0, rng.normal(), 10, rng.normal(), 0, 0, 0, 0]
        u = rng.uniform(-10, 10, size=3)
        trajectory = simulate(model, PiecewiseConstant([1.3], u[:, None]), x0, p, points_per_arc=30)
        for k, axis in enumerate(MOTOR_AXES):
            r, gain, tau = (p[model.parameter_index(n)]
                            for n in (axis.radius, axis.gain, axis.time_constant))
            exact = motor_speed_after(x0[SPEEDS[k]], u[k], r, gain, tau, trajectory.time)
            np.testing.assert_allclose(trajectory.state(axis.speed_state), exact, atol=1e-10)


def test_speed_is_monotone_and_both_ends_decide_the_whole_interval():
    """The lemma of the module docstring, on 4000 random intervals of constant voltage."""
    rng = np.random.default_rng(5)
    both_ends_ok = end_needed = not_monotone_g = 0
    for _ in range(4000):
        axis = _random_axis(rng)
        r, k, tau = axis["radius"], axis["gain"], axis["time_constant"]
        x0 = rng.normal() * rng.choice([1e-3, 1.0])
        u = rng.uniform(-10, 10)
        h = rng.uniform(0.01, 3.0) * tau
        t = np.linspace(0.0, h, 401)
        speed = motor_speed_after(x0, u, r, k, tau, t)
        step = np.diff(speed)
        assert np.all(step >= -1e-15) or np.all(step <= 1e-15)  # monotone
        g = speed * (r * k * u - speed) / tau
        if g[0] <= 0 and g[-1] <= 0:
            both_ends_ok += 1
            assert np.max(g) <= 1e-12 * max(1.0, np.max(np.abs(g)))
        elif g[0] <= 0 < g[-1]:
            end_needed += 1  # the start alone would have accepted this interval
        d = np.diff(g)
        if np.any(d > 1e-14) and np.any(d < -1e-14):
            not_monotone_g += 1
    assert both_ends_ok > 300
    assert end_needed > 50
    assert not_monotone_g > 50  # g itself is not monotone: only its sign is settled by the ends


def test_interval_end_constraints_equal_constraints_at_the_end_state():
    model = overhead_crane()
    h = 0.37
    end = ca.Function("end", [model.x, model.u, model.p], [interval_end_constraints(model, h)])
    g = ca.Function("g", [model.x, model.u, model.p],
                    [ca.vertcat(*(c.expression for c in motor_constraints(model)))])
    rng = np.random.default_rng(6)
    p = model.parameter_values()
    for _ in range(5):
        x0, u, _ = _random_point(rng, p)
        x0[[6, 8]] = x0[[0, 2]]
        trajectory = simulate(model, PiecewiseConstant([h], u[:, None]), x0, p, points_per_arc=2)
        np.testing.assert_allclose(_flat(end(x0, u, p)),
                                   _flat(g(trajectory.final_state, u, p)), rtol=1e-8,
                                   atol=1e-10)


def test_pointwise_limiter_is_33_to_35_for_both_signs():
    rng = np.random.default_rng(7)
    speed = rng.normal(size=5000)
    speed[:100] = 0.0
    raw = rng.uniform(-10, 10, size=5000)
    r, k = 0.25, 1.2
    limited = limit_voltage(speed, raw, r, k)
    hold = speed / (r * k)
    positive, negative, zero = speed > 0, speed < 0, speed == 0
    assert np.all(limited[positive] <= hold[positive])
    assert np.all(limited[negative] >= hold[negative])
    np.testing.assert_array_equal(limited[zero], raw[zero])  # 0 <= 0: no restriction at rest
    admissible = speed * (r * k * raw - speed) <= 0
    np.testing.assert_array_equal(limited[admissible], raw[admissible])
    assert np.all(speed * (r * k * limited - speed) <= 1e-14 * speed**2)  # round-off only


def test_interval_limiter_keeps_the_constraint_on_the_whole_sample():
    rng = np.random.default_rng(8)
    changed = 0
    for _ in range(3000):
        axis = _random_axis(rng)
        r, k, tau = axis["radius"], axis["gain"], axis["time_constant"]
        h = rng.uniform(0.001, 2.0) * tau
        x0 = 0.0 if rng.random() < 0.05 else rng.normal()
        raw = rng.uniform(-10, 10)
        u = float(limit_voltage(x0, raw, r, k, tau, sample_time=h))
        t = np.linspace(0.0, h, 201)
        speed = motor_speed_after(x0, u, r, k, tau, t)
        g = speed * (r * k * u - speed) / tau
        assert np.max(g) <= 1e-12 * max(1.0, x0**2 / tau)
        if x0 == 0.0:
            assert u == 0.0
        raw_speed = motor_speed_after(x0, raw, r, k, tau, t)
        raw_ok = np.all(raw_speed * (r * k * raw - raw_speed) / tau <= 0.0)
        if raw_ok:
            assert u == raw  # a projection: admissible voltages pass unchanged
        else:
            changed += 1
            # ... and the limited voltage is on the boundary of the admissible set
            assert (abs(u - x0 / (r * k)) < 1e-12 * max(1, abs(u))
                    or abs(speed[-1]) < 1e-12 * max(1.0, abs(x0)))
    assert changed > 500


def test_pointwise_limiter_fails_on_whole_samples_when_braking_through_zero():
    r, k, tau, h = 0.25, 1.2, 0.5, 0.2
    x0, raw = 0.05, -5.0  # braking hard from a small speed
    pointwise = float(limit_voltage(x0, raw, r, k))
    assert pointwise == raw
    end = motor_speed_after(x0, pointwise, r, k, tau, h)
    assert end < 0 and end * (r * k * pointwise - end) > 0
    sampled = float(limit_voltage(x0, raw, r, k, tau, sample_time=h))
    assert motor_speed_after(x0, sampled, r, k, tau, h) == pytest.approx(0.0, abs=1e-15)


def test_evaluate_lyapunov_and_dense_constraints_on_a_limited_simulation():
    model = overhead_crane()
    p = model.parameter_values()
    raw = PiecewiseConstant([2.0, 2.0], [[6, -4], [6, -2], [5, -5]])
    x0 = [0, 1.0, 0, 0.5, 10, 0.3, 0, 1.0, 0, 0.5]
    h = 0.02
    law = lyapunov_limiter(model, raw, p, sample_time=h)
    limited = simulate(model, law, x0, p, duration=6.0, method="rk4", time_step=h)
    unlimited = simulate(model, raw, x0, p, duration=6.0, method="rk4", time_step=h)
    samples = evaluate_lyapunov(limited, 1.0, 2.0, 3.0)
    expected = 0.5 * (limited.states[1] ** 2 + 2 * limited.states[3] ** 2
                      + 3 * limited.states[5] ** 2)
    np.testing.assert_allclose(samples.value, expected, rtol=1e-14)
    assert samples.relative_max_increase <= 1e-9
    assert samples.max_motor_constraint <= 1e-12
    assert np.all(dense_motor_constraints(limited) <= 1e-9)
    assert evaluate_lyapunov(unlimited).max_increase > 1e-3
    assert np.all(dense_motor_constraints(unlimited) > 1e-2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        samples.value = None  # type: ignore[misc]
    with pytest.raises(ValueError):
        samples.value[0] = 1.0


def _bad_time_constant(value: float) -> np.ndarray:
    bad = overhead_crane().parameter_values()
    bad[overhead_crane().parameter_index("girder_time_constant")] = value
    return bad


@pytest.mark.parametrize("call, name", [
    (lambda: lyapunov_function(overhead_crane(), 0.0), "trolley_weight"),
    (lambda: lyapunov_rate(overhead_crane(), 1.0, 1.0, float("nan")), "hoist_weight"),
    (lambda: motor_constraints(linear_pendulum()), "model"),
    (lambda: limit_voltage(1.0, 1.0, 0.0, 1.0), "radius"),
    (lambda: limit_voltage(1.0, 1.0, 0.3, -1.0), "gain"),
    (lambda: limit_voltage(1.0, 1.0, 0.3, 1.0, 0.0, sample_time=0.1), "time_constant"),
    (lambda: limit_voltage(1.0, 1.0, 0.3, 1.0, sample_time=0.1), "time_constant"),
    (lambda: limit_voltage(1.0, 1.0, 0.3, 1.0, 0.5, sample_time=-0.1), "sample_time"),
    (lambda: limit_voltage(float("nan"), 1.0, 0.3, 1.0), "speed"),
    (lambda: motor_speed_after(0.0, 1.0, 0.3, 1.0, -0.5, 1.0), "time_constant"),
    (lambda: motor_speed_after(0.0, 1.0, 0.3, 1.0, 0.5, -1.0), "elapsed"),
    (lambda: interval_end_constraints(overhead_crane(), 0.0), "interval"),
    (lambda: lyapunov_limiter(overhead_crane(), lambda t: [0, 0, 0], _bad_time_constant(0.0)),
     "girder_time_constant"),
    (lambda: lyapunov_limiter(overhead_crane(), lambda t: [0, 0, 0],
                              _bad_time_constant(float("nan"))), "girder_time_constant"),
])
def test_invalid_inputs_name_the_parameter(call, name):
    with pytest.raises(InvalidParameterError, match=name):
        call()


def test_motor_path_constraints_for_the_optimiser():
    problem = pytest.importorskip("crane_ocp.problem")
    from crane_ocp.lyapunov import motor_path_constraints

    constraints = motor_path_constraints(overhead_crane())
    assert all(isinstance(c, problem.PathConstraint) for c in constraints)
    assert [c.name for c in constraints] == ["lyapunov_trolley", "lyapunov_girder",
                                             "lyapunov_hoist"]
    assert all(c.upper == 0.0 and c.enforce == "intervals" for c in constraints)
