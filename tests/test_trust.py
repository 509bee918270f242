"""Trustworthy answers (issue 9): success is re-simulated, optimality is checked globally,
bad inputs are refused by name, and every CLI path ends with the right exit code.

References are independent of the engine: hand-written exact propagation for the
re-simulation, Hong's closed forms, and the LP bisection / switching-time Newton of
:mod:`crane_ocp.global_check` (HiGHS, no IPOPT).
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from crane_ocp.checks import check_linear_move, model_validity, pendulum_states
from crane_ocp.cli.main import main
from crane_ocp.errors import InvalidParameterError
from crane_ocp.global_check import LinearMove, global_check, independent_optimum
from crane_ocp.problem import FreeTime, Stage
from crane_ocp.problems.acceleration import analytic_switching
from crane_ocp.problems.transfer import TransferResult, TransferSpec
from crane_ocp.results import Status

G = 9.81
ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ re-simulation check
def test_the_check_propagates_exactly_and_names_what_fails():
    # Hong's bang-bang acceleration (closed form): ends at vmax without sway.
    a = analytic_switching(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                           mode="bang-bang")
    t1, t2 = a.switch_times
    durations, values = [t1, t2 - t1, a.final_time - t2], [1.0, -1.0, 1.0]
    check = check_linear_move(durations, values, rope_length=20.0, gravity=G,
                              max_acceleration=1.0, input_bounds=(-1.0, 1.0),
                              target=(None, 3.0, 0.0, 0.0), max_speed=3.0,
                              length_scale=30.0)
    assert check.passed and check.worst[1] < 1e-12
    # 1 ms too short on the last arc: the speed misses vmax by 1e-3 m/s (scaled 3.3e-4).
    short = check_linear_move(durations[:2] + [durations[2] - 1e-3], values,
                              rope_length=20.0, gravity=G, max_acceleration=1.0,
                              input_bounds=(-1.0, 1.0), target=(None, 3.0, 0.0, 0.0),
                              max_speed=3.0, length_scale=30.0)
    assert not short.passed
    assert short.errors["terminal_speed"] == pytest.approx(1e-3 / 3.0, rel=1e-9)
    assert "terminal_speed" in short.failure or "terminal_sway" in short.failure
    # a bound violated by 1 %
    loud = check_linear_move(durations, [1.01, -1.0, 1.0], rope_length=20.0, gravity=G,
                             max_acceleration=1.0, input_bounds=(-1.0, 1.0),
                             target=(None, None, None, None), max_speed=None)
    assert loud.errors["input_bound"] == pytest.approx(0.01, rel=1e-9)


def test_exact_propagation_matches_a_fine_rk4():
    durations, values, l = [0.7, 1.3, 0.4], [0.8, -0.5, 0.2], 3.0
    x = np.zeros(4)
    for h_arc, u in zip(durations, values, strict=True):
        steps = 4000
        h = h_arc / steps
        f = lambda s, u=u: np.array([s[1], u, s[3], -(G * s[2] + u) / l])  # noqa: E731
        for _ in range(steps):
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(pendulum_states(durations, values, l, G)[:, -1], x,
                               atol=1e-12)


def test_a_result_the_re_simulation_rejects_is_a_failure(monkeypatch, capsys):
    from crane_ocp import checks

    real = checks.check_linear_move

    def off_target(*args, **kwargs):  # the reported move, 1 % short of its target
        kwargs["target"] = (kwargs["target"][0] * 1.01,) + tuple(kwargs["target"][1:])
        return real(*args, **kwargs)

    monkeypatch.setattr("crane_ocp.problems.transfer.check_linear_move", off_target)
    code = main(["transfer", "--distance", "20", "--rope-length", "10", "--json",
                 "--no-global-check"])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert code == 1 and not data["success"]
    assert data["status"].startswith("Check_Failed (terminal_position off by")
    assert data["check"]["errors"]["terminal_position"] == pytest.approx(0.01 / 1.01,
                                                                         rel=1e-6)
    assert "solver failed" in captured.err


def test_model_validity_is_reported_beyond_ten_degrees(capsys):
    assert main(["transfer", "--max-accel", "100", "--max-speed", "10", "--json",
                 "--no-global-check"]) in (0, 1)
    data = json.loads(capsys.readouterr().out)
    validity = data["model_validity"]
    assert data["max_sway_deg"] > 10.0 and not validity["valid"]
    assert validity["nonlinear_residual_deg"] == pytest.approx(
        data["residual_sway_nonlinear_deg"], rel=1e-12)
    assert "small-angle" in validity["warning"]
    assert model_validity(math.radians(3.0))["valid"]


# ------------------------------------------------------------------------ global check
@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_independent_solver_reproduces_the_closed_forms(mode):
    reference = analytic_switching(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                                   mode=mode).final_time
    found = independent_optimum(LinearMove.acceleration(20.0, 3.0, 1.0, mode))
    assert found.converged
    assert found.final_time == pytest.approx(reference, abs=1e-10)
    # the LP grid's time is an upper bound, O(h^2) above
    assert reference <= found.grid_upper_bound < reference + 1e-3


def test_global_check_rejects_a_slow_time():
    move = LinearMove.transfer(50.0, 20.0, 3.0, 1.0)
    cache: dict = {}
    good = global_check(move, 20.252228910, cache=cache)
    assert good["passed"] and good["converged"]
    slow = global_check(move, 20.252228910 + 1e-5, cache=cache)
    assert not slow["passed"] and slow["difference_s"] == pytest.approx(1e-5, abs=1e-8)


def test_certified_but_slow_acceleration_now_returns_the_better_optimum(capsys):
    """Issue 9: N = 100 refined to 16.843919 s and certified; the optimum (600 intervals,
    and the independent solver) is 16.843792 s."""
    code = main(["accel", "--mode", "bang-off-bang", "--rope-length", "2", "--max-speed",
                 "5", "--max-accel", "0.3", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["certified"]
    assert data["refined"]["final_time_s"] == pytest.approx(16.8437916228, abs=1e-8)
    assert data["global_check"]["passed"]


@pytest.mark.slow
def test_certified_but_slow_transfer_now_returns_the_better_optimum(capsys):
    """Issue 9: reported 89.843316 s certified at N = 150; 89.843128 s is the optimum (dips
    below the speed limit every period)."""
    code = main(["transfer", "--distance", "62.47338399760872", "--rope-length",
                 "6.6907505578897535", "--max-speed", "0.708955551526351", "--max-accel",
                 "0.421826205513292", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["certified"]
    assert data["final_time_s"] == pytest.approx(89.8431279317, abs=1e-8)
    assert data["global_check"]["independent_time_s"] == pytest.approx(89.8431279317,
                                                                       abs=1e-8)


# --------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("argv, word", [
    (["accel", "--rope-length", "1e300"], "rope_length"),
    (["transfer", "--distance", "1e9"], "distance"),
    (["simulate3d", "--duration", "1e9"], "--duration"),
    (["transfer", "--hoist-speed", "2"], "--hoist-speed"),
    (["transfer", "--hoist-accel", "2"], "--hoist-accel"),
    (["transfer", "--rope-limits", "5", "25"], "--rope-limits"),
    (["transfer", "--hoist-to", "7", "--no-global-check"], "--no-global-check"),
    (["transfer", "--distance", "120", "--rope-length", "3", "--intervals", "20"],
     "intervals"),
])
def test_bad_inputs_exit_2_naming_the_parameter(argv, word, capsys):
    assert main(argv) == 2
    assert word in capsys.readouterr().err


@pytest.mark.parametrize("path", ["/proc/x.png", "/sys/x.png"])
def test_an_output_path_that_cannot_be_created_is_refused_before_solving(path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["accel", "--plot", path])
    assert stop.value.code == 2
    assert "cannot be created" in capsys.readouterr().err


def test_an_output_path_that_can_be_created_is_left_absent(tmp_path):
    from crane_ocp.cli.main import figure_path

    target = tmp_path / "figure.png"
    assert figure_path(str(target)) == str(target) and not target.exists()


def test_integer_parameters_take_integer_valued_floats_or_are_refused_by_name():
    assert Stage(FreeTime(1.0), intervals=100.0).intervals == 100
    with pytest.raises(InvalidParameterError, match="intervals"):
        Stage(FreeTime(1.0), intervals=100.5)
    with pytest.raises(InvalidParameterError, match="intervals"):
        TransferSpec(50.0, 20.0, 3.0, 1.0).require_resolution(150.5)


def test_physical_magnitudes_are_checked_before_any_work():
    with pytest.raises(InvalidParameterError, match="rope_length"):
        TransferSpec(50.0, 1e300, 3.0, 1.0)
    assert TransferSpec(1e5, 1000.0, 3.0, 1e4).rope_length == 1000.0


def test_long_move_with_a_short_rope_gets_a_grid_sized_for_it():
    spec = TransferSpec(120.0, 1.0, 3.0, 1.0)
    n = spec.sized_intervals()
    assert n > 150 and spec.require_resolution(n) == n
    with pytest.raises(InvalidParameterError, match="intervals"):
        spec.require_resolution(150)


def test_hoisting_transfer_through_the_cli_does_not_crash(capsys):
    code = main(["transfer", "--hoist-to", "15", "--distance", "20", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == (0 if data["success"] else 1)
    assert "final_time_s" in data


def test_sweep_reports_the_certificate_and_exits_1_when_a_row_is_not(tmp_path, capsys,
                                                                     monkeypatch):
    from crane_ocp.structure import Certificate

    argv = ["sweep", "--rope-lengths", "20", "--no-acceleration", "--no-plots", "--quiet",
            "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "certified" in out and " yes" in out
    monkeypatch.setattr(Certificate, "passed", lambda self, *a, **k: False)
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert "no:transfer" in captured.out and "not certified" in captured.err


def test_the_check_figures_are_in_the_results():
    result = TransferResult  # the JSON keys of every transfer
    assert hasattr(result, "independent_check")
    assert Status.CHECK_FAILED.value == "check_failed"


# ---------------------------------------------------------------- reliability sample
def _benchmark():
    spec = importlib.util.spec_from_file_location("reliability",
                                                  ROOT / "benchmarks" / "reliability.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["reliability"] = module  # dataclasses resolve annotations through it
    spec.loader.exec_module(module)
    return module


def test_a_fixed_seed_sample_of_the_reliability_benchmark():
    bench = _benchmark()
    tallies, _ = bench.run(accel=8, transfers=2, seed=9, bad=False)
    inside, outside, transfers = tallies
    assert inside.cases + outside.cases == 8 and transfers.cases == 2
    # inside the closed forms' validity: within 1e-8 s of them, certified
    assert inside.within == inside.cases and inside.largest_error <= 1e-8
    # transfers: certified and within 1e-6 s of the independent solver
    assert transfers.within == transfers.cases
    text = bench.table(tallies, [], "sample")
    assert "| transfer | 2 |" in text
