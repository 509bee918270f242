"""Residual sway: exact propagation against ODE solvers, and each pattern measured."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_ocp.errors import InvalidParameterError
from crane_ocp.models import (
    Parameter,
    custom_model,
    hoisting_pendulum,
    linear_pendulum,
    nonlinear_pendulum,
)
from crane_ocp.patterns import (
    BangBang,
    BangOffBang,
    DoubleStage,
    SteppedFirst,
    SteppedSecond,
    Trapezoidal,
)
from crane_ocp.simulate import (
    PiecewiseConstant,
    PiecewisePolynomial,
    linear_sway_response,
    propagate_damped_pendulum,
    propagate_linear_pendulum,
    residual_sway,
    residual_sway_hoisting,
    simulate,
)

G = 9.81
CLASSES = (Trapezoidal, SteppedFirst, SteppedSecond, BangBang, BangOffBang)
SWAY_FREE = (Trapezoidal, SteppedFirst, BangBang, BangOffBang)
CASES = [(cls, length) for cls in CLASSES for length in (20.0, 7.0)]
IDS = [f"{cls.name}-{length:g}" for cls, length in CASES]
#: The double-stage move of Table 1: hoisting 20 m -> 7 m at 1 m/s.
HOIST = dict(initial_rope_length=20.0, final_rope_length=7.0, hoist_speed=1.0, max_speed=3.0,
             max_acceleration=1.0)


def make(cls, length, max_speed=3.0, max_acceleration=1.0):
    return cls(rope_length=length, max_speed=max_speed, max_acceleration=max_acceleration)


def cvodes_final(model, profile, parameters, x0=None):
    x0 = np.zeros(model.nx) if x0 is None else x0
    return simulate(model, profile, x0, parameters, method="cvodes", points_per_arc=2, abstol=1e-13,
                    reltol=1e-13).final_state


def rk4_final(model, profile, parameters, x0=None):
    x0 = np.zeros(model.nx) if x0 is None else x0
    return simulate(model, profile, x0, parameters, method="rk4", time_step=2e-3).final_state


@pytest.mark.parametrize(("cls", "length"), CASES, ids=IDS)
def test_exact_propagation_agrees_with_cvodes_to_1e8(cls, length):
    pattern = make(cls, length)
    exact = pattern.residual_sway("linear")
    model = linear_pendulum()
    final = cvodes_final(
        model, pattern.profile, model.parameter_values(rope_length=length, gravity=G))
    w = math.sqrt(G / length)
    assert abs(exact.sway_angle - final[2]) < 1e-8
    assert abs(exact.sway_rate / w - final[3] / w) < 1e-8
    assert abs(exact.residual_amplitude - math.hypot(final[2], final[3] / w)) < 1e-8
    assert exact.speed == pytest.approx(3.0, rel=1e-13)
    assert abs(final[1] - 3.0) < 1e-9
    assert exact.position == pytest.approx(pattern.distance, rel=1e-12)


@pytest.mark.parametrize(("cls", "length"), [(BangBang, 7.0), (SteppedSecond, 20.0)])
def test_exact_propagation_agrees_with_fine_rk4_to_1e8(cls, length):
    pattern = make(cls, length)
    model = linear_pendulum()
    final = rk4_final(model, pattern.profile, model.parameter_values(rope_length=length))
    exact = propagate_linear_pendulum(pattern.profile, length)
    assert abs(exact.sway_angle - final[2]) < 1e-8
    assert abs(exact.sway_rate - final[3]) < 1e-8


def test_dense_exact_response_matches_cvodes_everywhere():
    pattern = make(BangBang, 20.0)
    profile = pattern.profile.then(PiecewiseConstant([3.0], [0.0]))
    model = linear_pendulum()
    trajectory = simulate(model, profile, np.zeros(4), model.parameter_values(rope_length=20.0),
                          points_per_arc=40, abstol=1e-13, reltol=1e-13)
    # Arc boundaries appear twice in a trajectory; the exact response is right-continuous,
    # and states are continuous, so both samples agree with it.
    exact = linear_sway_response(profile, trajectory.time, 20.0)
    np.testing.assert_allclose(exact, trajectory.states, atol=1e-8)


@pytest.mark.parametrize("length", [20.0, 7.0])
@pytest.mark.parametrize("cls", SWAY_FREE)
def test_sway_free_patterns_leave_no_sway_on_the_linear_model(cls, length):
    assert make(cls, length).residual_sway("linear").residual_amplitude < 1e-12


@pytest.mark.parametrize("length", [20.0, 7.0])
def test_stepped_second_is_not_sway_free_and_matches_eq_5(length):
    pattern = make(SteppedSecond, length)
    result = pattern.residual_sway("linear")
    w, a = math.sqrt(G / length), 1.0
    t1, t2 = pattern.first_pulse_duration, pattern.second_pulse_start
    t3 = t2 + t1
    predicted = 4 * a / G * abs(math.sin(w * t1 / 2) * math.cos(w * t2 / 2))
    assert result.residual_amplitude == pytest.approx(predicted, rel=1e-12)
    assert result.residual_amplitude > 0.05  # rad, about 6 deg: far from sway-free
    # Eq. (5) gives phi(t) for t >= T3; the exact response must follow it while cruising.
    profile = pattern.profile.then(PiecewiseConstant([5.0], [0.0]))
    t = np.linspace(t3, t3 + 5.0, 50)
    expected = -4 * a / G * math.sin(w * t1 / 2) * math.cos(w * t2 / 2) * np.sin(w * (t - t3 / 2))
    np.testing.assert_allclose(linear_sway_response(profile, t, length)[2], expected, atol=1e-14)


def test_stepped_second_starts_its_pulse_where_the_sway_rate_vanishes():
    pattern = make(SteppedSecond, 20.0)
    t2 = pattern.second_pulse_start
    states = linear_sway_response(pattern.profile, [t2], 20.0)
    assert abs(states[3, 0]) < 1e-14  # phi' = 0 ...
    assert abs(states[2, 0]) > 0.05  # ... while phi is at its extreme


@pytest.mark.parametrize(("cls", "length"), CASES, ids=IDS)
def test_nonlinear_residual_sway_agrees_with_fine_rk4(cls, length):
    pattern = make(cls, length)
    result = residual_sway(pattern.profile, length, model="nonlinear")
    model = nonlinear_pendulum()
    final = rk4_final(model, pattern.profile, model.parameter_values(rope_length=length))
    assert abs(result.sway_angle - final[2]) < 1e-8
    assert abs(result.sway_rate - final[3]) < 1e-8
    assert result.speed == pytest.approx(3.0, rel=1e-9)


def test_nonlinear_residual_of_sway_free_patterns_scales_with_the_cube_of_the_amplitude():
    # Scaling vmax and a_max by s keeps xi and eta and scales the sway by s; the nonlinear
    # defect, cubic in the angle, then scales by s^3.
    full = make(BangBang, 7.0).residual_sway("nonlinear").residual_amplitude
    s = 0.25
    small = make(BangBang, 7.0, 3.0 * s, 1.0 * s).residual_sway("nonlinear").residual_amplitude
    assert full > 1e-4
    assert small / full == pytest.approx(s**3, rel=0.05)


def damped_model():
    parameters = (Parameter("damping", "1/s", default=0.0, lower=-np.inf),
                  Parameter("w0", "rad/s", default=1.0, lower=0.0),
                  Parameter("l_ave", "m", default=10.0, lower=0.0))

    def f(x, u, p):
        return [x[1], u[0], x[3], -2 * p[0] * x[3] - p[1] ** 2 * x[2] - u[0] / p[2]]

    return custom_model("damped30", ["position", "speed", "phi", "rate"], ["u"], f, parameters)


@pytest.mark.parametrize("reading", ["table1", "self-consistent"])
def test_double_stage_is_sway_free_on_model_30_checked_by_cvodes(reading):
    pattern = DoubleStage(reading=reading, **HOIST)
    exact = pattern.residual_sway("approximate")
    assert exact.residual_amplitude < 1e-12
    model = damped_model()
    final = cvodes_final(model, pattern.profile,
                         [pattern.damping, pattern.natural_frequency, pattern.average_rope_length])
    assert abs(final[2]) < 1e-9 and abs(final[3]) < 1e-9
    assert abs(final[1] - 3.0) < 1e-9
    # A profile that is not designed for (30): exact propagation still matches CVODES.
    profile = PiecewiseConstant([1.3, 2.0, 0.7], [0.4, -0.2, 0.9])
    result = propagate_damped_pendulum(profile, damping=pattern.damping,
                                       natural_frequency=pattern.natural_frequency,
                                       average_rope_length=pattern.average_rope_length)
    final = cvodes_final(
        model, profile, [pattern.damping, pattern.natural_frequency, pattern.average_rope_length])
    assert abs(result.sway_angle - final[2]) < 1e-9
    assert abs(result.sway_rate - final[3]) < 1e-9


@pytest.mark.parametrize("reading", ["table1", "self-consistent"])
def test_double_stage_on_the_exact_time_varying_model_25(reading):
    pattern = DoubleStage(reading=reading, **HOIST)
    result = pattern.residual_sway("linear")
    # Independent: RK4 on model (25) with the rope speed b from the start.
    model = hoisting_pendulum()
    two = PiecewiseConstant(pattern.durations, np.vstack([pattern.levels, [0.0, 0.0]]))
    final = rk4_final(model, two, model.parameter_values(), [0.0, 0.0, 20.0, -1.0, 0.0, 0.0])
    assert final[2] == pytest.approx(20.0 - pattern.acceleration_time, rel=1e-12)
    assert abs(result.sway_angle - final[4]) < 1e-8
    assert abs(result.sway_rate - final[5]) < 1e-8
    assert result.rope_length == pytest.approx(final[2], rel=1e-12)
    assert result.residual_amplitude > 1e-3  # measured, not sway-free on (25)
    after = pattern.residual_sway("linear", after_hoist=True)
    assert after.time == pytest.approx(13.0) and after.rope_length == pytest.approx(7.0)
    assert after.speed == pytest.approx(3.0, rel=1e-12)
    nonlinear = pattern.residual_sway("nonlinear")
    assert abs(nonlinear.residual_amplitude - result.residual_amplitude) < 1e-3
    with pytest.raises(InvalidParameterError):
        pattern.residual_sway("approximate", after_hoist=True)


def test_self_consistent_reading_leaves_less_sway_on_model_25_than_the_table1_reading():
    table1 = DoubleStage(reading="table1", **HOIST).residual_sway("linear")
    consistent = DoubleStage(reading="self-consistent", **HOIST).residual_sway("linear")
    assert consistent.residual_amplitude < 0.5 * table1.residual_amplitude


def test_hoisting_model_without_hoist_reduces_to_the_exact_linear_pendulum():
    profile = PiecewiseConstant([1.0, 0.8, 1.5], [1.0, -0.5, 0.7])
    hoisted = residual_sway_hoisting(profile, initial_rope_length=9.0, rope_speed=0.0)
    exact = propagate_linear_pendulum(profile, 9.0)
    assert abs(hoisted.sway_angle - exact.sway_angle) < 1e-9
    assert abs(hoisted.sway_rate - exact.sway_rate) < 1e-9
    assert hoisted.residual_amplitude == pytest.approx(exact.residual_amplitude, abs=1e-9)


def test_user_profile_and_initial_state():
    profile = PiecewiseConstant([0.5, 1.0, 0.25], [0.3, -0.1, 0.0])
    x0 = [1.0, 0.2, 0.01, -0.02]
    exact = propagate_linear_pendulum(profile, 12.0, initial_state=x0)
    model = linear_pendulum()
    final = cvodes_final(model, profile, model.parameter_values(rope_length=12.0), np.array(x0))
    np.testing.assert_allclose(
        [exact.position, exact.speed, exact.sway_angle, exact.sway_rate], final, atol=1e-10)


def test_sway_result_reports_degrees_for_people():
    result = make(SteppedSecond, 20.0).residual_sway()
    assert result.residual_amplitude_deg == pytest.approx(
        math.degrees(result.residual_amplitude), rel=1e-15)


def test_residual_sway_input_checks():
    two_rows = PiecewiseConstant([1.0], [[1.0], [0.0]])
    with pytest.raises(InvalidParameterError):
        propagate_linear_pendulum(two_rows, 10.0)
    with pytest.raises(InvalidParameterError):
        propagate_linear_pendulum([1.0], 10.0)  # type: ignore[arg-type]
    profile = PiecewiseConstant([1.0], [1.0])
    for length in (0.0, -2.0, math.nan, math.inf):
        with pytest.raises(InvalidParameterError):
            propagate_linear_pendulum(profile, length)
    with pytest.raises(InvalidParameterError):
        residual_sway(profile, 10.0, model="exact")
    with pytest.raises(InvalidParameterError):
        linear_sway_response(profile, [0.5, 1.5], 10.0)
    with pytest.raises(InvalidParameterError):
        propagate_linear_pendulum(profile, 10.0, initial_state=[0.0, 0.0])
    with pytest.raises(InvalidParameterError):
        residual_sway_hoisting(profile, initial_rope_length=1.0, rope_speed=-2.0)
    with pytest.raises(InvalidParameterError):
        residual_sway_hoisting(profile, initial_rope_length=5.0, rope_speed=-1.0, duration=0.5)
    with pytest.raises(InvalidParameterError):
        propagate_damped_pendulum(
            profile, damping=2.0, natural_frequency=1.0, average_rope_length=10.0)


def test_casadi_is_the_integrator_behind_the_nonlinear_numbers():
    # The nonlinear residual uses CVODES; a looser tolerance changes the result a little,
    # which shows the solver is really called (not a closed form in disguise).
    pattern = make(BangBang, 7.0)
    tight = residual_sway(pattern.profile, 7.0, model="nonlinear")
    loose = residual_sway(pattern.profile, 7.0, model="nonlinear", abstol=1e-4, reltol=1e-4)
    assert tight.sway_angle != loose.sway_angle
    assert abs(tight.sway_angle - loose.sway_angle) < 1e-3


def test_one_point_polynomial_profile_is_a_constant_also_on_an_empty_arc():
    # One interpolation point: its Lagrange polynomial is the constant 1, so the input is that
    # value everywhere; an arc of zero duration is evaluated (not integrated) at its start.
    rng = np.random.default_rng(18)
    pendulum = linear_pendulum()
    for _ in range(5):
        level, point = float(rng.uniform(-2.0, 2.0)), float(rng.uniform(0.0, 1.0))
        empty = PiecewisePolynomial([0.0], [point], [[[level]]])
        assert np.array_equal(empty([0.0, 0.0]), [[level, level]])
        still = simulate(pendulum, empty, [0.0, 0.0, 0.0, 0.0])
        assert np.array_equal(still.inputs, [[level]]) and np.array_equal(still.time, [0.0])
        duration, length = float(rng.uniform(0.5, 3.0)), float(rng.uniform(1.0, 30.0))
        moving = simulate(pendulum, PiecewisePolynomial([duration], [point], [[[level]]]),
                          [0.0, 0.0, 0.0, 0.0],
                          pendulum.parameter_values(rope_length=length, gravity=9.81),
                          points_per_arc=5)
        assert np.array_equal(moving.inputs, np.full((1, 5), level))
        # The same constant input propagated exactly (sin/cos): CVODES at 1e-12 agrees.
        exact = linear_sway_response(PiecewiseConstant([duration], [level]), moving.time,
                                     rope_length=length, gravity=9.81)
        assert np.max(np.abs(moving.states - exact)) < 1e-9
