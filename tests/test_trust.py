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
from crane_ocp.integrators import rk4_steps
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
        x = rk4_steps(lambda s, u=u: np.array([s[1], u, s[3], -(G * s[2] + u) / l]), x, h_arc,
                      4000)
    np.testing.assert_allclose(pendulum_states(durations, values, l, G)[:, -1], x,
                               atol=1e-12)


def test_a_result_the_re_simulation_rejects_is_a_failure(monkeypatch, capsys):
    from crane_ocp import checks

    real = checks.check_linear_move

    def off_target(*args, **kwargs):  # the reported move, 1 % short of its target
        kwargs["target"] = (kwargs["target"][0] * 1.01,) + tuple(kwargs["target"][1:])
        return real(*args, **kwargs)

    monkeypatch.setattr("crane_ocp.problems.transfer.constant_rope.check_linear_move", off_target)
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


def test_a_vanishing_cruise_stays_a_touch_point_of_the_speed_limit():
    # Case 66 of the 200-transfer run: the LP's arcs are + c+ - + c+ -, and the first cruise
    # vanishes while polishing. Dropped, the polish converged to arcs above vmax (3.98 >
    # 3.85 m/s) and the check fell back to the LP bound; kept as a touch point (zero length,
    # speed on the limit) it converges, and agrees with crane_ocp's certified optimum.
    from crane_ocp.problems.transfer import solve_transfer

    d, l, v, a = 29.493779620219815, 30.12008559010763, 3.8524063755092706, 1.0153868981105223
    found = independent_optimum(LinearMove.transfer(d, l, v, a))
    assert found.converged
    ends = np.cumsum(np.array(found.durations) * np.array(found.values))  # speed after arcs
    assert np.max(ends) <= v * (1 + 1e-9)
    result = solve_transfer(distance=d, rope_length=l, max_speed=v, max_acceleration=a,
                            baselines=False, nonlinear=False)
    assert result.certified
    assert result.final_time == pytest.approx(found.final_time, abs=1e-9)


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


# ------------------------------------------------------------ scaling: extreme corners
def _three_pulse_time(rope_length, max_speed, max_acceleration):
    """Bang-bang with vmax / a_max far below the period: three full-drive velocity steps
    (up, down, up) whose centres are a sixth of a period apart cancel the sway
    (1 - e^{i pi/3} + e^{i 2 pi/3} = 0): T = period / 3 + vmax / a_max."""
    return 2.0 * math.pi * math.sqrt(rope_length / G) / 3.0 + max_speed / max_acceleration


def test_a_pulse_far_shorter_than_a_grid_interval_refines_onto_the_closed_form():
    from crane_ocp.problems.acceleration import AccelerationSpec, solve_acceleration

    # the case: a 0.15 ms pulse against a 9 s period; the grid (45 ms intervals)
    # reads it as nothing, the closed form's arcs are refined and certified
    spec = AccelerationSpec(20.0, 3.0, 1e4, "bang-off-bang")
    result = solve_acceleration(rope_length=20.0, max_speed=3.0, max_acceleration=1e4,
                                mode="bang-off-bang", intervals=spec.sized_intervals())
    assert result.success and result.certified
    assert result.refined.sequence == "+ - +"
    errors = result.errors()
    assert errors["final_time_s"] < 1e-9 and errors["switch_times_s"] < 1e-9


@pytest.mark.parametrize("argv, reference", [
    # the 1e-6 m/s speed change (closed form invalid: the notch would reverse the
    # trolley)
    (["--max-speed", "1e-6"], "three pulses"),
    # corners of the sweep: 1000 m rope, 1e4 m/s^2 drive, both speeds
    (["--rope-length", "1000", "--max-speed", "0.001", "--max-accel", "1e4"], "three pulses"),
    (["--rope-length", "1000", "--max-speed", "100", "--max-accel", "1e4"], "three pulses"),
])
def test_pulses_far_shorter_than_a_grid_interval_solve_and_certify(argv, reference, capsys):
    assert main(["accel", *argv, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["success"] and data["certified"]
    l, v, a = data["rope_length_m"], data["max_speed_m_s"], data["max_acceleration_m_s2"]
    if reference == "closed form":
        expected, tolerance = data["analytic"]["final_time_s"], 1e-9
    else:
        # the whole move sways by about vmax / sqrt(g l) (7e-8 rad at 1e-6 m/s): the
        # terminal conditions fix T to about 1e-8 of it, far below a grid interval (1e-2)
        expected, tolerance = _three_pulse_time(l, v, a), 1e-7
    assert data["refined"]["final_time_s"] == pytest.approx(expected, rel=tolerance)
    assert data["check"]["passed"]


@pytest.mark.slow
def test_pulses_of_a_ten_millionth_of_a_period_are_solved_in_their_own_units(capsys):
    # 1e-7 s pulses against a 0.45 s period. Unscaled, IPOPT stopped at the right point
    # with Search_Direction_Becomes_Too_Small; solved with every arc in units of its own
    # duration (FreeTime.scale) from a gap-free start (refine(guess="arcs")), it converges
    # and certifies. Reference: three velocity steps a sixth of a period apart cancel the
    # sway (1 - e^{i pi/3} + e^{i 2 pi/3} = 0), so T = period / 3 + vmax / a_max.
    code = main(["accel", "--rope-length", "0.05", "--max-speed", "0.001", "--max-accel",
                 "1e4", "--no-global-check", "--json"])
    data = json.loads(capsys.readouterr().out)
    period = 2 * math.pi * math.sqrt(0.05 / 9.81)
    assert code == 0 and data["certified"] is True
    # 1e-12 s: rounding of a 0.15 s sum of arcs of 1e-7 s and 7e-2 s
    assert data["refined"]["final_time_s"] == pytest.approx(period / 3 + 1e-7, abs=1e-12)


# --------------------------------------------------------------- nonlinear pendulum
def _sway(model_name, durations, values, rope_length):
    """Residual sway amplitude (rad) of a piecewise-constant input on ``model_name``,
    by CVODES at 1e-12."""
    from crane_ocp.models import linear_pendulum, nonlinear_pendulum
    from crane_ocp.simulate import PiecewiseConstant, simulate

    model = nonlinear_pendulum() if model_name == "nonlinear" else linear_pendulum()
    keep = np.asarray(durations) > 0
    end = simulate(model, PiecewiseConstant(np.asarray(durations)[keep],
                                            np.asarray(values)[keep]), np.zeros(4),
                   model.parameter_values(rope_length=rope_length, gravity=G),
                   abstol=1e-12, reltol=1e-12).final_state
    return math.hypot(end[2], end[3] / math.sqrt(G / rope_length))


def test_nonlinear_acceleration_is_sway_free_on_its_model_and_near_the_linear_one():
    from crane_ocp.problems.acceleration import solve_acceleration

    kwargs = {"rope_length": 20.0, "max_speed": 3.0, "max_acceleration": 1.0}
    linear = solve_acceleration(**kwargs)
    nonlinear = solve_acceleration(**kwargs, model="nonlinear")
    assert nonlinear.success and nonlinear.certified and nonlinear.model == "nonlinear"
    theta = nonlinear.independent_check().max_sway_rad  # about 7 deg
    t_lin, t_non = linear.refined.final_time, nonlinear.refined.final_time
    # the optima differ by O(theta^2) of the time, and by more than the grids' accuracy
    assert 1e-9 < abs(t_non - t_lin) / t_lin <= theta**2
    plan = {m: (r.refinement.solution.interval_durations, r.refinement.solution.inputs[0])
            for m, r in (("linear", linear), ("nonlinear", nonlinear))}
    # strictly consistent: each optimum is sway-free on its own model only
    assert _sway("nonlinear", *plan["nonlinear"], 20.0) < 1e-6
    assert _sway("linear", *plan["linear"], 20.0) < 1e-9
    assert _sway("nonlinear", *plan["linear"], 20.0) > 1e-4
    data = nonlinear.as_dict()
    assert data["global_check"]["applicable"] is False and data["global_check"]["passed"] is None
    assert "nonlinear" in data["check"]["method"]


@pytest.mark.slow
def test_nonlinear_transfer_ends_sway_free_where_the_linear_plan_leaves_degrees():
    from crane_ocp.problems.transfer import solve_transfer

    # the example (crane-ocp transfer --max-accel 100 --max-speed 10): 41 deg of
    # swing on the way
    kwargs = {"distance": 50.0, "rope_length": 20.0, "max_speed": 10.0,
              "max_acceleration": 100.0, "intervals": 150, "baselines": False}
    linear = solve_transfer(**kwargs)
    assert linear.success and math.degrees(linear.residual_sway_nonlinear) > 10.0
    nonlinear = solve_transfer(**kwargs, model="nonlinear")
    assert nonlinear.success and nonlinear.model == "nonlinear"
    plan = (nonlinear.solution.interval_durations, nonlinear.solution.inputs[0])
    assert _sway("nonlinear", *plan, 20.0) < 1e-6  # independent CVODES, not the engine's
    assert _sway("nonlinear", linear.solution.interval_durations,
                 linear.solution.inputs[0], 20.0) > math.radians(10.0)
    data = nonlinear.as_dict()
    assert data["check"]["passed"] and data["global_check"]["passed"] is None
    assert nonlinear.final_time > linear.final_time


@pytest.mark.parametrize("argv, word", [
    (["transfer", "--model", "nonlinear", "--hoist-to", "10"], "--model"),
    (["transfer", "--model", "nonlinear", "--no-global-check"], "--no-global-check"),
])
def test_nonlinear_model_is_refused_where_it_does_not_apply(argv, word, capsys):
    assert main(argv) == 2
    assert word in capsys.readouterr().err
