"""Closed-form velocity patterns of Hong et al. (1997), checked against independent formulas."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from crane_ocp.errors import InvalidParameterError, ValidityError
from crane_ocp.patterns import (
    BangBang,
    BangOffBang,
    DoubleStage,
    SteppedFirst,
    SteppedSecond,
    Trapezoidal,
    bang_bang_angles,
    bang_bang_eta,
    bang_off_bang_angles,
    periodic_notches,
    solve_bang_bang_xi,
)
from crane_ocp.simulate import PiecewiseConstant, propagate_damped_pendulum
from crane_ocp.table1 import PAPER_TABLE1

G = 9.81
VMAX, AMAX = 3.0, 1.0
CONSTANT_CLASSES = (Trapezoidal, SteppedFirst, SteppedSecond, BangBang, BangOffBang)
TABLE = {"rope_length": 20.0, "max_speed": VMAX, "max_acceleration": AMAX}


def make(cls, rope_length=20.0, **overrides):
    kwargs = {"rope_length": rope_length, "max_speed": VMAX, "max_acceleration": AMAX}
    kwargs.update(overrides)
    return cls(**kwargs)


def hoist(reading="table1", **overrides):
    kwargs = dict(initial_rope_length=20.0, final_rope_length=7.0, hoist_speed=1.0, max_speed=VMAX,
                  max_acceleration=AMAX, reading=reading)
    kwargs.update(overrides)
    return DoubleStage(**kwargs)


def omega(length):
    return math.sqrt(G / length)


# ------------------------------------------------------------------------------ Table 1
def test_paper_values_are_transcribed_as_published():
    # Table 1 as printed in the paper (a guard against a typo in PAPER_TABLE1).
    published = {"trapezoidal": (8.971, 5.307), "stepped-1": (5.986, 4.154),
                 "stepped-2": (4.493, 3.577), "bang-bang": (5.701, 4.116),
                 "bang-off-bang": (5.986, 4.154)}
    for name, (long_rope, short_rope) in published.items():
        assert PAPER_TABLE1[(name, 20.0)] == long_rope
        assert PAPER_TABLE1[(name, 7.0)] == short_rope
    assert PAPER_TABLE1[("double-stage", 20.0)] == 7.418


@pytest.mark.parametrize("length", [20.0, 7.0])
@pytest.mark.parametrize("cls", CONSTANT_CLASSES)
def test_constant_rope_rows_of_table1_within_1e3(cls, length):
    pattern = make(cls, length)
    assert abs(pattern.acceleration_time - PAPER_TABLE1[(cls.name, length)]) < 1e-3


@pytest.mark.parametrize("length", [20.0, 7.0])
def test_acceleration_times_against_the_papers_formulas(length):
    w = omega(length)
    t1 = VMAX / (2 * AMAX)
    assert make(Trapezoidal, length).acceleration_time == pytest.approx(2 * math.pi / w, 1e-14)
    # Section 2.1: T3 = pi/w + vmax/(2 a); section 2.2: T3' = pi/(2w) + T1/2 + T1.
    assert make(SteppedFirst, length).acceleration_time == pytest.approx(math.pi / w + t1, 1e-14)
    assert make(SteppedSecond, length).acceleration_time == pytest.approx(
        math.pi / (2 * w) + 1.5 * t1, 1e-14)


def test_double_stage_table1_reading_reproduces_7418_with_the_hoisting_duration():
    pattern = hoist("table1")
    assert pattern.averaging_time == pytest.approx(13.0, abs=1e-14)
    # Independent evaluation of (27)-(30) with T_d = 13 s inside.
    a, b, td = 20.0, -1.0, 13.0
    zeta = (b / a + b / (a + b * td)) / 2
    w0_squared = 2 * G / (2 * a + b * td)
    period = 2 * math.pi / math.sqrt(w0_squared - zeta**2)
    assert pattern.acceleration_time == pytest.approx(period, rel=1e-13)
    assert abs(pattern.acceleration_time - PAPER_TABLE1[("double-stage", 20.0)]) < 1e-3
    assert pattern.damping == pytest.approx(zeta, rel=1e-14)
    assert pattern.average_rope_length == pytest.approx((2 * a + b * td) / 2, rel=1e-14)


def test_double_stage_self_consistent_reading_is_a_fixed_point_and_disagrees_with_table1():
    pattern = hoist("self-consistent")
    a, b, td = 20.0, -1.0, pattern.averaging_time
    zeta = (b / a + b / (a + b * td)) / 2
    wd = math.sqrt(2 * G / (2 * a + b * td) - zeta**2)
    assert td == pytest.approx(2 * math.pi / wd, rel=1e-12, abs=1e-12)
    assert pattern.acceleration_time == pytest.approx(td, rel=1e-12)
    assert pattern.acceleration_time - PAPER_TABLE1[("double-stage", 20.0)] > 0.5


@pytest.mark.parametrize("reading", ["table1", "self-consistent"])
def test_double_stage_levels_follow_eq_35_and_reach_max_speed(reading):
    pattern = hoist(reading)
    wd, zeta = pattern.damped_frequency, pattern.damping
    assert pattern.beta == pytest.approx(pattern.alpha * math.exp(-zeta * math.pi / wd), 1e-14)
    assert pattern.arcs[0][0] == pytest.approx(math.pi / wd, 1e-14)
    assert pattern.arcs[1][0] == pytest.approx(math.pi / wd, 1e-14)
    assert pattern.final_speed == pytest.approx(VMAX, rel=1e-14)
    assert max(pattern.alpha, pattern.beta) <= AMAX
    # Eq. (34): at T_d/2, phi = -alpha/g (1 + exp(-zeta pi / w_d)) and phi' = 0 on model (30).
    half = propagate_damped_pendulum(PiecewiseConstant([pattern.arcs[0][0]], [pattern.alpha]),
                                     damping=zeta, natural_frequency=pattern.natural_frequency,
                                     average_rope_length=pattern.average_rope_length)
    ratio = math.exp(-zeta * math.pi / wd)
    assert half.sway_angle == pytest.approx(-pattern.alpha / G * (1 + ratio), rel=1e-12)
    assert abs(half.sway_rate) < 1e-14
    # Eq. (33): constant alpha for a whole period leaves phi(T_d) = -alpha/g (1 - e^{-zeta T_d}).
    full = propagate_damped_pendulum(PiecewiseConstant([pattern.period], [pattern.alpha]),
                                     damping=zeta, natural_frequency=pattern.natural_frequency,
                                     average_rope_length=pattern.average_rope_length)
    expected = -pattern.alpha / G * (1 - math.exp(-zeta * pattern.period))
    assert full.sway_angle == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------- bang-bang, eqs. (20)-(21)
@pytest.mark.parametrize("length", [20.0, 7.0, 3.0, 50.0])
def test_bang_bang_angles_satisfy_20_and_21(length):
    xi, eta = bang_bang_angles(length, VMAX, AMAX)
    k = VMAX * omega(length) / AMAX
    assert abs(eta - 2 * math.atan(math.sin(xi) / (2 - math.cos(xi)))) < 1e-12
    assert abs(2 * xi - eta - k) < 1e-12
    pattern = make(BangBang, length)
    assert (pattern.xi, pattern.eta) == (xi, eta)
    w = omega(length)
    expected = ((xi / w, AMAX), (eta / w, -AMAX), (xi / w, AMAX))
    np.testing.assert_allclose(np.array(pattern.arcs), np.array(expected), rtol=1e-15)
    np.testing.assert_allclose(
        pattern.switch_times, [xi / w, (xi + eta) / w, (2 * xi + eta) / w], rtol=1e-14)


def test_left_side_of_21_is_strictly_increasing_so_the_root_is_unique():
    xi = np.linspace(1e-6, 2 * math.pi - 1e-6, 200001)
    left = 2 * xi - 2 * np.arctan(np.sin(xi) / (2 - np.cos(xi)))
    assert np.all(np.diff(left) > 0)
    # Analytic derivative 12 (1 - cos xi) / (5 - 4 cos xi) > 0, checked against differences.
    derivative = 12 * (1 - np.cos(xi)) / (5 - 4 * np.cos(xi))
    assert np.all(derivative > 0)
    centred = np.gradient(left, xi)
    np.testing.assert_allclose(centred[1:-1], derivative[1:-1], atol=1e-6)
    # f(0) = 0 and f(pi) = 2 pi: every K in (0, 2 pi] has exactly one root in (0, pi].
    assert bang_bang_eta(0.0) == 0.0
    assert 2 * math.pi - bang_bang_eta(math.pi) == pytest.approx(2 * math.pi, abs=1e-15)


@pytest.mark.parametrize("k", np.linspace(0.01, 2 * math.pi, 37))
def test_solver_finds_the_single_root_for_any_rope_parameter(k):
    xi = solve_bang_bang_xi(k)
    assert 0.0 < xi <= math.pi
    assert abs(2 * xi - bang_bang_eta(xi) - k) < 1e-12
    grid = np.linspace(0.0, math.pi, 4001)
    residual = 2 * grid - bang_bang_eta(grid) - k
    assert np.count_nonzero(np.diff(np.sign(residual)) != 0) <= 1


def test_bang_bang_eta_is_vectorised():
    xi = np.array([[0.5, 1.0], [2.0, 3.0]])
    np.testing.assert_allclose(
        bang_bang_eta(xi), 2 * np.arctan(np.sin(xi) / (2 - np.cos(xi))), rtol=1e-15)
    assert isinstance(bang_bang_eta(1.0), float)


# ------------------------------------------------------------ bang-off-bang, eqs. (22)-(24)
@pytest.mark.parametrize("length", [20.0, 7.0, 3.0, 50.0])
def test_bang_off_bang_angles_satisfy_22_to_24(length):
    xi, eta = bang_off_bang_angles(length, VMAX, AMAX)
    w = omega(length)
    assert abs(xi / w - VMAX / (2 * AMAX)) < 1e-12  # (23)
    assert abs(math.tan(eta / 2) - math.sin(xi) / (1 - math.cos(xi))) < 1e-12  # (22)
    pattern = make(BangOffBang, length)
    assert abs(pattern.arcs[1][0] - eta / w) < 1e-12  # (24)
    assert pattern.arcs[1][1] == 0.0
    assert abs(2 * AMAX * xi / w - VMAX) < 1e-12  # speed condition before (23)
    assert eta == pytest.approx(math.pi - xi, abs=1e-14)


@pytest.mark.parametrize("length", [20.0, 7.0, 3.0, 50.0])
def test_bang_off_bang_equals_stepped_first(length):
    off, stepped = make(BangOffBang, length), make(SteppedFirst, length)
    np.testing.assert_allclose(np.array(off.arcs), np.array(stepped.arcs), rtol=1e-13)
    t = np.linspace(-1.0, off.acceleration_time + 2.0, 1001)
    np.testing.assert_allclose(off.speed(t), stepped.speed(t), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(off.position(t), stepped.position(t), rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------- shared behaviour
ALL_PATTERNS = [make(cls, length) for cls in CONSTANT_CLASSES for length in (20.0, 7.0)] + [
    hoist("table1"),
    hoist("self-consistent")]
IDS = [f"{p.name}-{getattr(p, 'rope_length', getattr(p, 'reading', ''))}" for p in ALL_PATTERNS]


@pytest.mark.parametrize("pattern", ALL_PATTERNS, ids=IDS)
def test_final_speed_equals_max_speed_and_speed_stays_in_range(pattern):
    assert pattern.final_speed == pytest.approx(VMAX, rel=1e-13)
    t = np.linspace(0.0, pattern.acceleration_time, 5001)
    speed = pattern.speed(t)
    assert np.all(speed >= -1e-12) and np.all(speed <= VMAX + 1e-12)  # assumption (ii)
    assert pattern.peak_speed == pytest.approx(np.max(speed), rel=1e-12)
    assert np.all(np.abs(pattern.levels) <= AMAX + 1e-15)


@pytest.mark.parametrize("pattern", ALL_PATTERNS, ids=IDS)
def test_speed_and_position_integrate_acceleration(pattern):
    end = pattern.acceleration_time + 1.0
    t = np.linspace(-0.5, end, 400001)
    acceleration = pattern.acceleration(t)
    speed = np.concatenate(
        [[0.0], np.cumsum(0.5 * (acceleration[1:] + acceleration[:-1]) * np.diff(t))])
    np.testing.assert_allclose(pattern.speed(t), speed, atol=2e-4)
    exact_speed = pattern.speed(t)
    position = np.concatenate(
        [[0.0], np.cumsum(0.5 * (exact_speed[1:] + exact_speed[:-1]) * np.diff(t))])
    np.testing.assert_allclose(pattern.position(t), position, atol=1e-8)
    assert pattern.distance == pytest.approx(
        float(pattern.position(pattern.acceleration_time)), rel=1e-15)
    # Cruise after the acceleration, rest before it.
    assert pattern.acceleration(end) == 0.0 and pattern.acceleration(-0.1) == 0.0
    assert pattern.speed(-0.1) == 0.0 and pattern.position(-0.1) == 0.0
    assert pattern.position(end) == pytest.approx(pattern.distance + VMAX * 1.0, rel=1e-14)


def test_evaluation_keeps_shapes_and_returns_floats_for_scalars():
    pattern = make(BangBang)
    t = np.linspace(0.0, 6.0, 12).reshape(3, 4)
    for method in (pattern.acceleration, pattern.speed, pattern.position):
        assert method(t).shape == (3, 4)
        assert isinstance(method(1.0), float)
    with pytest.raises(InvalidParameterError):
        pattern.speed([0.0, math.nan])


def test_trapezoidal_distance_is_half_max_speed_times_period():
    pattern = make(Trapezoidal)
    assert pattern.distance == pytest.approx(math.pi * VMAX * math.sqrt(20.0 / G), rel=1e-14)


@pytest.mark.parametrize("cls", CONSTANT_CLASSES)
def test_deceleration_is_the_mirror_and_brings_the_trolley_to_rest(cls):
    pattern = make(cls, 7.0)
    arcs, mirror = pattern.arcs, pattern.deceleration_arcs
    assert mirror == tuple((d, -a) for d, a in reversed(arcs))
    whole = pattern.profile.then(PiecewiseConstant([2.0], [0.0])).then(pattern.deceleration_profile)
    assert float(np.sum(whole.durations * whole.values[0])) == pytest.approx(0.0, abs=1e-12)


def test_stepped_switch_times_are_t1_t2_t3():
    w = omega(20.0)
    t1 = VMAX / (2 * AMAX)
    first, second = make(SteppedFirst), make(SteppedSecond)
    np.testing.assert_allclose(first.switch_times, [t1, math.pi / w, math.pi / w + t1])
    t2 = math.pi / (2 * w) + t1 / 2
    np.testing.assert_allclose(second.switch_times, [t1, t2, t2 + t1])


def test_patterns_are_immutable_and_keyword_only():
    pattern = make(BangBang)
    with pytest.raises(dataclasses.FrozenInstanceError):
        pattern.rope_length = 7.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        BangBang(20.0, 3.0, 1.0)  # type: ignore[misc]
    assert make(BangBang) == pattern and hash(make(BangBang)) == hash(pattern)


# ---------------------------------------------------------------------- validity rules
CONSTANT_FIELDS = ("rope_length", "max_speed", "max_acceleration", "gravity")
BAD_NUMBERS = (0.0, -1.0, math.nan, math.inf, -math.inf, True, "three")


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=repr)
@pytest.mark.parametrize("name", CONSTANT_FIELDS)
@pytest.mark.parametrize("cls", CONSTANT_CLASSES)
def test_invalid_numbers_are_rejected_by_name(cls, name, bad):
    kwargs = {**TABLE, "gravity": G, name: bad}
    with pytest.raises(InvalidParameterError) as error:
        cls(**kwargs)
    assert error.value.parameter == name


@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=repr)
@pytest.mark.parametrize(
    "name",
    ["initial_rope_length", "final_rope_length", "hoist_speed", "max_speed", "max_acceleration",
     "gravity"])
def test_double_stage_rejects_invalid_numbers_by_name(name, bad):
    with pytest.raises(InvalidParameterError) as error:
        hoist(**{name: bad})
    assert error.value.parameter == name


@pytest.mark.parametrize("function", [bang_bang_angles, bang_off_bang_angles])
@pytest.mark.parametrize("position", range(4))
def test_angle_functions_reject_invalid_numbers(function, position):
    args = [20.0, VMAX, AMAX, G]
    args[position] = math.nan
    with pytest.raises(InvalidParameterError):
        function(*args)


def least_acceleration(length):
    return VMAX / (2 * math.pi / omega(length))


def test_trapezoidal_needs_the_drive_to_give_vmax_over_t():
    with pytest.raises(ValidityError) as error:
        make(Trapezoidal, max_acceleration=0.99 * least_acceleration(20.0))
    assert error.value.parameter == "max_acceleration"
    assert "max_speed / T" in error.value.rule
    make(Trapezoidal, max_acceleration=least_acceleration(20.0) * (1 + 1e-12))


@pytest.mark.parametrize("cls", [SteppedFirst, SteppedSecond])
def test_stepped_needs_the_first_pulse_to_end_before_the_second(cls):
    with pytest.raises(ValidityError) as error:
        make(cls, max_acceleration=0.99 * least_acceleration(20.0))
    assert error.value.parameter == "max_acceleration"
    assert "T1" in error.value.rule and "(iii)" in error.value.rule
    pattern = make(cls, max_acceleration=1.001 * least_acceleration(20.0))
    assert pattern.arcs[1][0] >= 0.0


@pytest.mark.parametrize("cls", [BangBang, BangOffBang])
def test_two_switch_forms_need_assumption_iii(cls):
    with pytest.raises(ValidityError) as error:
        make(cls, max_acceleration=0.99 * least_acceleration(20.0))
    assert error.value.parameter == "max_acceleration"
    assert "(iii)" in error.value.rule
    # At the border the notch / coast vanishes: both become the trapezoidal pattern.
    border = make(cls, max_acceleration=least_acceleration(20.0) * (1 + 1e-9))
    assert border.eta == pytest.approx(0.0, abs=1e-3)
    assert border.acceleration_time == pytest.approx(make(Trapezoidal).acceleration_time, 1e-3)


def test_bang_off_bang_coasting_rule_is_named_in_the_message():
    with pytest.raises(ValidityError) as error:
        bang_off_bang_angles(20.0, VMAX, 0.3)
    assert "coasting time" in error.value.rule


def test_bang_bang_needs_assumption_ii_for_large_accelerations():
    w = omega(20.0)
    largest = 3 * VMAX * w / math.pi  # K_l = pi / 3: eta = xi
    xi, eta = bang_bang_angles(20.0, VMAX, largest * (1 - 1e-9))
    assert eta == pytest.approx(xi, abs=1e-6)
    with pytest.raises(ValidityError) as error:
        make(BangBang, max_acceleration=1.01 * largest)
    assert error.value.parameter == "max_acceleration"
    assert "(ii)" in error.value.rule
    # Without the check the root exists, but the trolley reverses during the notch.
    xi, eta = bang_bang_angles(20.0, VMAX, 2 * largest, enforce_assumption_ii=False)
    assert eta > xi
    assert 2 * largest * (xi - eta) / w < 0.0


def test_solver_rejects_rope_parameters_outside_its_range():
    with pytest.raises(ValidityError):
        solve_bang_bang_xi(2 * math.pi * 1.001)
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(InvalidParameterError):
            solve_bang_bang_xi(bad)


def test_double_stage_needs_a_change_of_rope_length():
    with pytest.raises(ValidityError) as error:
        hoist(final_rope_length=20.0)
    assert error.value.parameter == "final_rope_length"


@pytest.mark.parametrize("reading", ["table1", "self-consistent"])
def test_double_stage_needs_positive_wd_squared(reading):
    with pytest.raises(ValidityError) as error:
        hoist(reading, hoist_speed=30.0)
    assert error.value.parameter == "hoist_speed"
    assert "w_d^2" in error.value.rule


def test_double_stage_acceleration_must_end_before_the_hoist_table1_reading():
    with pytest.raises(ValidityError) as error:
        hoist("table1", final_rope_length=15.0)  # 5 s hoist, T_d = 8.4 s
    assert error.value.parameter == "final_rope_length"
    assert "hoisting duration" in error.value.rule


def test_double_stage_self_consistent_reading_needs_a_fixed_point_within_the_hoist():
    with pytest.raises(ValidityError) as error:
        hoist("self-consistent", final_rope_length=15.0)
    assert error.value.parameter == "final_rope_length"
    assert "fixed point" in error.value.rule


@pytest.mark.parametrize("reading", ["table1", "self-consistent"])
def test_double_stage_levels_must_not_exceed_max_acceleration(reading):
    pattern = hoist(reading)
    with pytest.raises(ValidityError) as error:
        hoist(reading, max_acceleration=0.999 * max(pattern.alpha, pattern.beta))
    assert error.value.parameter == "max_acceleration"
    assert "beta" in error.value.rule


def test_double_stage_rejects_unknown_reading_and_lowers_too():
    with pytest.raises(InvalidParameterError):
        hoist("average")
    lowering = hoist(initial_rope_length=7.0, final_rope_length=20.0)
    assert lowering.hoist_rate == 1.0 and lowering.damping > 0.0
    assert lowering.beta < lowering.alpha
    assert lowering.rope_length_at(100.0) == 20.0


# ------------------------------------------------------------------ periodic notches
def _sway_and_speed(pattern, omega):
    """Speed and ``|int a e^{i w t} dt|`` (m/s) of the pattern's arcs, in closed form: the
    sway angle and rate of the linear pendulum at T are ``-Im`` and ``-Re`` of it over
    ``l w``, so 0 means sway-free at rest relative to the trolley."""
    edges = np.concatenate([[0.0], np.cumsum(pattern.durations)])
    levels = np.array(pattern.levels)
    phasor = np.sum(levels * (np.exp(1j * omega * edges[1:]) - np.exp(1j * omega * edges[:-1]))
                    / (1j * omega))
    return float(levels @ np.diff(edges)), abs(phasor)


@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_one_notch_is_hongs_closed_form(mode):
    rng = np.random.default_rng(11)
    angles = bang_bang_angles if mode == "bang-bang" else bang_off_bang_angles
    for _ in range(40):
        length, speed = float(rng.uniform(2.0, 40.0)), float(rng.uniform(0.5, 4.0))
        omega = math.sqrt(G / length)
        least = speed * omega / (2 * math.pi)  # assumption (iii)
        most = 3 * speed * omega / math.pi if mode == "bang-bang" else 10 * least  # (ii)
        accel = float(rng.uniform(1.01 * least, most))
        xi, eta = angles(length, speed, accel)
        pattern = periodic_notches(rope_length=length, max_speed=speed,
                                   max_acceleration=accel, mode=mode)
        assert pattern.notches == 1
        # bisection to adjacent floats in both: the same T and switches to 1e-12 s
        assert pattern.final_time == pytest.approx((2 * xi + eta) / omega, abs=1e-12)
        assert pattern.switch_times == pytest.approx((xi / omega, (xi + eta) / omega),
                                                     abs=1e-12)


@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_many_notches_reach_the_speed_sway_free_and_are_extremals(mode):
    rng = np.random.default_rng(12)
    solved = 0
    for _ in range(30):
        length = float(np.exp(rng.uniform(np.log(0.5), np.log(5.0))))
        speed, accel = float(rng.uniform(1.0, 5.0)), float(rng.uniform(0.1, 0.3))
        omega, period = math.sqrt(G / length), 2 * math.pi * math.sqrt(length / G)
        try:
            pattern = periodic_notches(rope_length=length, max_speed=speed,
                                       max_acceleration=accel, mode=mode)
        except ValidityError as error:  # an end inside a notch: rare, and said
            assert "end of the move" in str(error)
            continue
        solved += 1
        final, n, delta = pattern.final_time, pattern.notches, pattern.notch_duration
        assert n == math.floor(final / period) + 1 and n >= 2
        reached, sway = _sway_and_speed(pattern, omega)
        assert reached == pytest.approx(speed, abs=1e-12)
        assert sway < 1e-12 * speed
        # the minimum principle: the switching function (-1)^(n-1) cos(w (t - T/2)) -
        # cos(w delta / 2) is positive exactly on the notches (the low level) and the
        # notches fill every period that T spans; being linear, the problem has no other
        # extremal, so this is the optimum
        t = np.linspace(0.0, final, 200001)
        switching = (-1) ** (n - 1) * np.cos(omega * (t - final / 2)) - np.cos(omega * delta / 2)
        edges = np.array(pattern.switch_times)
        on_notch = np.searchsorted(edges, t, side="right") % 2 == 1
        margin = np.abs(switching) > 1e-9
        assert np.array_equal((switching > 0)[margin], on_notch[margin])
        # not slower than the trolley alone by more than the notches' lost speed
        low = -accel if mode == "bang-bang" else 0.0
        assert final == pytest.approx(speed / accel + n * (accel - low) * delta / accel,
                                      abs=1e-12)
    assert solved >= 25  # an end inside a notch is rare: the check is not vacuous


def test_the_notched_optimum_is_solved_and_certified_where_the_grid_cannot_show_it():
    from crane_ocp.problems.acceleration import solve_acceleration

    # campaign case (seed 9, acceleration #8): 8.8 sway periods, 9 notches of 2.07 deg; before
    # the periodic-notch seed the refinement stopped at 7 notches (4.8e-6 s slower) and the
    # LP's arcs led the independent Newton to another local optimum (9.1e-6 s slower)
    move = {"rope_length": 1.5623546122913226, "max_speed": 2.597323787814412,
            "max_acceleration": 0.11783063962572342}
    pattern = periodic_notches(**move)
    assert pattern.notches == 9
    result = solve_acceleration(**move, mode="bang-bang", intervals=100, global_check=True)
    assert result.success and result.certified, result.status
    assert result.refinement.solution.final_time == pytest.approx(pattern.final_time, abs=1e-9)
    check = result.global_check
    assert check["reference_start"] == "periodic notches" and check["passed"]
    assert abs(check["independent_time_s"] - pattern.final_time) < 1e-9
