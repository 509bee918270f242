"""Baselines against independent references: superposition of step responses, closed-form
times and the textbook sensitivity of the ZV and ZVD shapers."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from crane_ocp import errors
from crane_ocp.baselines import (
    BASELINES,
    Baseline,
    convolve,
    hong_transfer,
    input_shaper,
    sensitivity_curve,
    shaped_transfer,
    transfer_baselines,
    unshaped_transfer,
)
from crane_ocp.patterns import BangBang, BangOffBang, Trapezoidal
from crane_ocp.simulate import PiecewiseConstant

G = 9.81


def superposition_sway(profile: PiecewiseConstant, rope_length: float) -> float:
    """Residual amplitude after the profile ends, by superposition of step responses.

    A step of size c at t_i gives phi = (c/g)(cos w(t - t_i) - 1) (eq. (2)); once the input is
    back to 0 the constants cancel and phi - i phi'/w = e^{iwt} sum_i (c_i/g) e^{-iwt_i},
    whose modulus is the amplitude sqrt(phi^2 + (phi'/w)^2).
    """
    w = math.sqrt(G / rope_length)
    levels = np.append(profile.values[0], 0.0)
    jumps = np.diff(np.concatenate([[0.0], levels]))
    times = profile.boundaries
    return abs(sum(c / G * cmath.exp(-1j * w * t) for c, t in zip(jumps, times, strict=True)))


def kinematics(profile: PiecewiseConstant) -> tuple[float, float, float]:
    """Final position, final speed and peak |speed| of a constant-acceleration arc sequence."""
    x = v = peak = 0.0
    for h, u in zip(profile.durations, profile.values[0], strict=True):
        x += v * h + 0.5 * u * h * h
        v += u * h
        peak = max(peak, abs(v))
    return x, v, peak


CASES = [(50.0, 20.0), (50.0, 7.0), (5.0, 20.0), (5.0, 7.0), (0.5, 3.0)]


@pytest.mark.parametrize(("distance", "rope"), CASES)
def test_every_baseline_sway_and_kinematics_match_independent_references(distance, rope):
    table = transfer_baselines(distance=distance, rope_length=rope, max_speed=3.0,
                               max_acceleration=1.0, nonlinear=False)
    assert set(table) == set(BASELINES)
    for name, item in table.items():
        assert isinstance(item, Baseline), (name, item)
        x, v, peak = kinematics(item.profile)
        assert x == pytest.approx(distance, abs=1e-9), name
        assert abs(v) < 1e-12, name
        assert item.final_position == pytest.approx(distance, abs=1e-9)
        assert peak <= 3.0 + 1e-12
        assert np.max(np.abs(item.profile.values)) <= 1.0 + 1e-12
        reference = superposition_sway(item.profile, rope)
        assert item.residual_sway == pytest.approx(reference, abs=1e-12), name
        if name == "unshaped":
            assert reference > 1e-3  # the unshaped move leaves the load swinging
        else:
            assert reference < 1e-12, name  # every recipe is sway-free on model (1)


@pytest.mark.parametrize("rope", [20.0, 7.0])
def test_hong_and_shaper_times_follow_their_closed_forms(rope):
    d, v, a = 50.0, 3.0, 1.0
    w = math.sqrt(G / rope)
    kw = {"distance": d, "rope_length": rope, "max_speed": v, "max_acceleration": a,
          "nonlinear": False}
    # Symmetric acceleration patterns cover v T_acc / 2 while accelerating, so the recipe
    # lasts T_acc + D / v.
    for name, kind in (("hong-bang-bang", BangBang), ("hong-bang-off-bang", BangOffBang),
                       ("hong-trapezoidal", Trapezoidal)):
        pattern = kind(rope_length=rope, max_speed=v, max_acceleration=a)
        assert hong_transfer(name, **kw).total_time == pytest.approx(
            pattern.acceleration_time + d / v, abs=1e-12)
    assert unshaped_transfer(**kw).total_time == pytest.approx(d / v + v / a, abs=1e-12)
    assert shaped_transfer("zv", **kw).total_time == pytest.approx(d / v + v / a + math.pi / w,
                                                                    abs=1e-12)
    assert shaped_transfer("zvd", **kw).total_time == pytest.approx(
        d / v + v / a + 2 * math.pi / w, abs=1e-12)


def test_table1_acceleration_times_enter_the_transfer_times():
    # Hong et al. Table 1: bang-bang acceleration 5.701 s (l = 20 m) and 4.116 s (7 m).
    for rope, t_acc in ((20.0, 5.701), (7.0, 4.116)):
        item = hong_transfer("hong-bang-bang", distance=50.0, rope_length=rope, max_speed=3.0,
                             max_acceleration=1.0, nonlinear=False)
        assert item.total_time == pytest.approx(t_acc + 50.0 / 3.0, abs=1e-3)


def test_short_moves_are_triangular_or_slower_patterns():
    d, a = 2.0, 1.0
    unshaped = unshaped_transfer(distance=d, rope_length=10.0, max_speed=3.0,
                                 max_acceleration=a, nonlinear=False)
    assert unshaped.total_time == pytest.approx(2 * math.sqrt(d / a), abs=1e-12)
    assert unshaped.cruise_speed == pytest.approx(math.sqrt(d * a))
    assert unshaped.notes
    for name in ("hong-bang-bang", "hong-bang-off-bang", "hong-trapezoidal"):
        item = hong_transfer(name, distance=d, rope_length=10.0, max_speed=3.0,
                             max_acceleration=a, nonlinear=False)
        assert item.cruise_speed < 3.0
        assert any("short move" in note for note in item.notes)
        # No cruise left: the acceleration covers half the distance.
        assert item.final_position == pytest.approx(d, abs=1e-9)


def test_nonlinear_sway_is_small_but_measured():
    item = hong_transfer("hong-bang-bang", distance=50.0, rope_length=20.0, max_speed=3.0,
                         max_acceleration=1.0)
    assert item.residual_sway < 1e-12
    assert 1e-6 < item.residual_sway_nonlinear < math.radians(0.5)


def test_shaper_sensitivity_matches_the_textbook_curves():
    """ZV: the residual is the unshaped one times |cos(pi w / (2 w_d))|, ZVD the square."""
    kw = {"distance": 50.0, "rope_length": 20.0, "max_speed": 3.0, "max_acceleration": 1.0,
          "nonlinear": False}
    unshaped = unshaped_transfer(**kw).profile
    errors_rel = np.linspace(-0.3, 0.3, 13)
    wd = math.sqrt(G / 20.0)
    for shaper, power in (("zv", 1), ("zvd", 2)):
        curve = sensitivity_curve(shaper, shaped_transfer(shaper, **kw).profile,
                                  design_rope_length=20.0, relative_errors=errors_rel)
        for length, sway in zip(curve.rope_lengths, curve.residual_sway, strict=True):
            w = math.sqrt(G / length)
            factor = abs(math.cos(math.pi * w / (2 * wd))) ** power
            assert sway == pytest.approx(superposition_sway(unshaped, length) * factor, abs=1e-12)
        assert curve.worst(0.0) < 1e-12
        assert curve.worst(0.3) == pytest.approx(np.max(curve.residual_sway))


def test_convolution_keeps_area_and_bounds():
    profile = PiecewiseConstant([1.0, 2.0, 1.5], [1.0, 0.0, -0.5])
    shaper = input_shaper("zvd", rope_length=5.0)
    shaped = convolve(profile, shaper)
    assert sum(shaper.amplitudes) == pytest.approx(1.0)
    assert shaped.total_duration == pytest.approx(profile.total_duration + shaper.duration)
    area = float(np.sum(profile.durations * profile.values[0]))
    assert float(np.sum(shaped.durations * shaped.values[0])) == pytest.approx(area, abs=1e-14)
    t = np.linspace(0.0, shaped.total_duration, 997, endpoint=False)
    expected = sum(amp * np.where((t - s >= 0) & (t - s < profile.total_duration),
                                  profile(np.clip(t - s, 0, None))[0], 0.0)
                   for amp, s in zip(shaper.amplitudes, shaper.times, strict=True))
    np.testing.assert_allclose(shaped(t)[0], expected, atol=1e-14)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: unshaped_transfer(distance=-5.0, rope_length=10.0, max_speed=3.0,
                                   max_acceleration=1.0), "distance"),
        (lambda: hong_transfer("hong-bang-bang", distance=5.0, rope_length=float("nan"),
                               max_speed=3.0, max_acceleration=1.0), "rope_length"),
        (lambda: shaped_transfer("zv", distance=5.0, rope_length=10.0, max_speed=0.0,
                                 max_acceleration=1.0), "max_speed"),
        (lambda: hong_transfer("hong-notched", distance=5.0, rope_length=10.0, max_speed=3.0,
                               max_acceleration=1.0), "pattern"),
        (lambda: input_shaper("zvdd", rope_length=5.0), "name"),
        (lambda: sensitivity_curve("x", PiecewiseConstant([1.0], [1.0]),
                                   design_rope_length=5.0, relative_errors=[-1.5]),
         "relative_errors")])
def test_bad_input_is_rejected(call, match):
    with pytest.raises(errors.CraneOCPError, match=match):
        call()
