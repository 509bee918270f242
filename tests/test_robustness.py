"""Robustness Monte Carlo: seeded draws, RK4 confirmed by CVODES, zero-disturbance limit,
physics of the comparison, CLI (table, figure, JSON) and input rules."""

from __future__ import annotations

import csv
import dataclasses
import importlib
import json
import math

import numpy as np
import pytest

from crane_ocp.cli.main import main
from crane_ocp.cli.robustness import _OPTIONS
from crane_ocp.problems.transfer import solve_transfer
from crane_ocp.studies.robustness import (
    PLAN_NAMES,
    RobustnessSpec,
    _rk4_chunk,
    free_swing_amplitude,
    robustness,
)

#: A short move (fast plans): D = 20 m, l = 5 m, vmax = 2 m/s, a_max = 1 m/s^2.
SMALL = {"distance": 20.0, "rope_length": 5.0, "max_speed": 2.0, "max_acceleration": 1.0,
         "max_jerk": 2.0, "gust_duration": 2.0}


@pytest.fixture(scope="module")
def study():
    return robustness(RobustnessSpec(**SMALL, samples=12, seed=3))


def test_every_plan_is_simulated_and_confirmed_by_cvodes(study):
    assert study.success and not study.unavailable
    assert tuple(study.plans) == PLAN_NAMES
    data = study.as_dict()
    for name, row in data["plans"].items():
        sway = row["residual_sway_deg"]
        assert 0.0 < sway["median"] <= sway["p95"] <= sway["max"], name
        # RK4 (TS/4 steps) against CVODES (1e-10) on the first sample.
        assert row["integrator_check_deg"] < 1e-4, name  # RK4 error ~1e-5 deg
    times = {n: r["time_s"] for n, r in data["plans"].items()}
    assert times["optimum"] < min(t for n, t in times.items() if n != "optimum")
    assert times["zv"] < times["zvd"]


def test_draws_are_seeded_and_within_their_bounds(study):
    again = robustness(RobustnessSpec(**SMALL, samples=12, seed=3))
    for name in study.plans:
        np.testing.assert_array_equal(study.plans[name].sway, again.plans[name].sway)
    draws = study.draws
    assert np.all(np.abs(draws["rope_length"] / 5.0 - 1.0) <= 0.1)
    assert np.all(np.abs(draws["time_constant"] / 0.2 - 1.0) <= 0.25)
    assert set(np.abs(draws["gust"])) == {0.05}


def test_chunks_are_independent_of_the_split(study):
    plan = study.setpoints["zv"]
    references = plan.reference[None, :]
    rope, tau = np.array([4.6, 5.3, 5.1]), np.array([0.17, 0.22, 0.2])
    gust, start = np.array([0.05, -0.05, 0.05]), np.array([[1.0, 4.0, 7.0]])
    whole = _rk4_chunk(references, 0.01, 9.81, rope, tau, gust, start, 2.0, 2.5)
    first = _rk4_chunk(references, 0.01, 9.81, rope[:1], tau[:1], gust[:1], start[:, :1], 2.0,
                       2.5)
    assert whole[0, 0] == first[0, 0]


def test_without_disturbances_the_residual_is_the_nonlinear_pendulums(study):
    """True rope, true tau, no gust: what remains is the plan's own residual on the nonlinear
    pendulum (CVODES on the acceleration input, solve_transfer) plus the effect of 10 ms
    cycles through the lag (the speed is exact at the cycle boundaries only): < 2e-3 deg."""
    optimum = solve_transfer(distance=20.0, rope_length=5.0, max_speed=2.0,
                             max_acceleration=1.0, baselines=False)
    plan = study.setpoints["optimum"]
    sway = _rk4_chunk(plan.reference[None, :], 0.01, 9.81, np.array([5.0]), np.array([0.2]),
                      np.array([0.0]), np.array([[0.0]]), 2.0, 2.0)
    assert math.degrees(sway[0, 0]) == pytest.approx(
        math.degrees(optimum.residual_sway_nonlinear), abs=2e-3)


def test_robust_plans_beat_the_optimum_under_rope_error(study):
    p95 = {n: s.summary()["p95"] for n, s in study.plans.items()}
    assert p95["robust"] < p95["optimum"] and p95["zvd"] < p95["optimum"]


def test_free_swing_amplitude_is_the_small_angle_measure_for_small_angles():
    w = math.sqrt(9.81 / 20.0)
    assert free_swing_amplitude(1e-4, 2e-4, w) == pytest.approx(math.hypot(1e-4, 2e-4 / w),
                                                                rel=1e-6)
    assert free_swing_amplitude(0.5, 0.0, w) == pytest.approx(0.5, rel=1e-12)


def test_cli_writes_table_figure_and_json(tmp_path, capsys):
    table, figure = tmp_path / "rob.csv", tmp_path / "rob.png"
    code = main(["robustness", "--distance", "20", "--rope-length", "5", "--max-speed", "2",
                 "--max-jerk", "2", "--gust-duration", "2", "--samples", "4", "--workers", "2",
                 "--table", str(table), "--plot", str(figure), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["plans"]) == set(PLAN_NAMES)
    for row in data["plans"].values():
        assert set(row["residual_sway_deg"]) == {"median", "p95", "max"} and row["time_s"] > 0
    with table.open() as handle:
        assert len(list(csv.DictReader(handle))) == len(PLAN_NAMES)
    assert figure.stat().st_size > 10_000


def test_every_spec_field_is_an_option():
    assert set(_OPTIONS) == {item.name for item in dataclasses.fields(RobustnessSpec)}


@pytest.mark.parametrize("argv, word", [
    (["--rope-error", "-0.1"], "--rope-error"),
    (["--rope-error", "nan"], "--rope-error"),
    (["--samples", "0"], "--samples"),
    (["--sample-time", "0"], "--sample-time"),
    (["--drive-time-constant", "0"], "--drive-time-constant"),
    (["--gust-duration", "100"], "--gust-duration"),
    (["--gust", "-1"], "--gust"),
    (["--max-jerk", "0"], "--max-jerk"),
    (["--table", "rob.txt"], "--table"),
])
def test_cli_rejects_bad_input_before_solving(argv, word, capsys):
    assert main(["robustness", *argv]) == 2
    assert word in capsys.readouterr().err


@pytest.mark.parametrize("old, new", [
    ("crane_ocp.problems.robustness", "crane_ocp.studies.robustness"),
    ("crane_ocp.problems.ban_simulation", "crane_ocp.studies.ban_simulation"),
    ("crane_ocp.problems.sensitivity", "crane_ocp.models.sensitivity"),
])
def test_old_paths_warn_and_forward(old, new):
    alias, module = importlib.import_module(old), importlib.import_module(new)
    for name in module.__all__:
        with pytest.warns(DeprecationWarning, match=f"import {name} from {new}"):
            assert getattr(alias, name) is getattr(module, name)
    with pytest.raises(AttributeError):
        alias.no_such_name  # noqa: B018
