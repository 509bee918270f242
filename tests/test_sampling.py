"""PLC-sampled setpoints: exact ZOH plan, drive-lag compensation, export formats, and the
file-only check (the exported CSV alone, integrated exactly, ends sway-free on target)."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest

from crane_ocp import PiecewiseConstant, simulate
from crane_ocp.cli.main import main
from crane_ocp.export import SETPOINT_COLUMNS
from crane_ocp.models.drive import lagged_pendulum
from crane_ocp.problems.sampling import sample_plan, speed_reference
from crane_ocp.problems.transfer import solve_transfer

G = 9.81


def _zoh_linear_pendulum(time: np.ndarray, acceleration: np.ndarray, rope_length: float,
                         gravity: float = G) -> np.ndarray:
    """Exact integration of x'' = a, phi'' = -(g/l) phi - a/l with ``a`` held from row k to
    row k + 1 (written here, from the textbook solution, independent of crane_ocp)."""
    w = math.sqrt(gravity / rope_length)
    x = v = phi = rate = 0.0
    for k in range(time.size - 1):
        h, a = time[k + 1] - time[k], acceleration[k]
        c, s = math.cos(w * h), math.sin(w * h)
        offset = -a / gravity  # static deflection under a
        x, v = x + v * h + a * h * h / 2, v + a * h
        phi, rate = (offset + (phi - offset) * c + rate / w * s,
                     -(phi - offset) * w * s + rate * c)
    return np.array([x, v, phi, rate])


def test_file_only_check_of_the_exported_plan(tmp_path, capsys):
    path = tmp_path / "plan.csv"
    code = main(["transfer", "--rope-length", "20", "--distance", "50", "--max-speed", "3",
                 "--max-accel", "1", "--max-jerk", "1", "--sample-time", "0.01",
                 "--drive-time-constant", "0.2", "--export", str(path), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["certified"]
    assert data["sample_time_s"] == 0.01 and data["max_jerk_m_s3"] == 1.0
    # At most a couple of cycles longer than the continuous optimum.
    assert 0.0 <= data["sampled_extra_time_s"] <= 2 * 0.01 + 1e-12
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == SETPOINT_COLUMNS
    table = {name: np.array([float(r[name]) for r in rows]) for name in SETPOINT_COLUMNS}
    t, a = table["time_s"], table["acceleration_m_s2"]
    np.testing.assert_allclose(np.diff(t), 0.01, rtol=0, atol=1e-12)
    final = _zoh_linear_pendulum(t, a, 20.0)
    w = math.sqrt(G / 20.0)
    sway_deg = math.degrees(math.hypot(final[2], final[3] / w))
    assert sway_deg < 1e-6
    assert abs(final[0] - 50.0) < 1e-6 and abs(final[1]) < 1e-6
    # The limits hold on the file: |a| <= a_max, |v| <= vmax, |delta a| <= J TS.
    assert np.max(np.abs(a)) <= 1.0 + 1e-9
    assert np.max(np.abs(table["speed_m_s"])) <= 3.0 + 1e-7
    assert np.max(np.abs(np.diff(np.concatenate([[0.0], a])))) <= 1.0 * 0.01 * (1 + 1e-6)
    # The speed reference is what the lagged drive needs: |v_ref| reported.
    assert data["peak_speed_reference_m_s"] == pytest.approx(
        np.max(np.abs(table["speed_reference_m_s"])), rel=1e-12)


def test_speed_reference_reproduces_the_planned_speed_through_the_lag():
    """CVODES on the first-order speed loop, driven by the held references, hits the
    planned speed at every cycle boundary."""
    ts, tau = 0.05, 0.3
    planned = np.concatenate([[0.0], np.cumsum(np.full(40, 0.8) * ts)])
    reference = speed_reference(planned, ts, tau)
    model = lagged_pendulum()
    p = model.parameter_values(rope_length=10.0, gravity=G, time_constant=tau)
    trajectory = simulate(model, PiecewiseConstant(np.full(40, ts), reference[None, :]),
                          np.zeros(4), p, points_per_arc=2, abstol=1e-13, reltol=1e-13)
    ends = trajectory.state("speed")[1::2]
    np.testing.assert_allclose(ends, planned[1:], rtol=0, atol=1e-9)
    # Continuous limit: v_ref -> v + tau a (a = 0.8 m/s^2) as TS -> 0, to O(TS).
    assert reference[-1] == pytest.approx(planned[-1] + tau * 0.8, abs=0.8 * ts)


@pytest.fixture(scope="module")
def coarse_plan():
    optimum = solve_transfer(distance=50.0, rope_length=20.0, max_speed=3.0,
                             max_acceleration=1.0, baselines=False, nonlinear=False)
    profile = optimum.profile
    end = profile.total_duration
    plan = sample_plan(lambda t: profile(np.minimum(t, np.nextafter(end, 0)))[0],
                       optimum.final_time, sample_time=0.1, distance=50.0, rope_length=20.0,
                       max_speed=3.0, max_acceleration=1.0, time_constant=0.2)
    return optimum, plan


def test_sampled_plan_is_a_whole_number_of_cycles_and_exact(coarse_plan):
    optimum, plan = coarse_plan
    assert plan.success
    assert plan.cycles == plan.tried[-1] and plan.tried[0] == math.ceil(
        optimum.final_time / 0.1)
    assert plan.final_time == pytest.approx(plan.cycles * 0.1, abs=1e-12)
    assert 0.0 <= plan.extra_time <= 2 * 0.1
    final = _zoh_linear_pendulum(plan.time, np.concatenate([plan.acceleration, [0.0]]), 20.0)
    np.testing.assert_allclose(final, [50.0, 0.0, 0.0, 0.0], rtol=0, atol=1e-9)


def test_json_and_structured_text_exports(coarse_plan, tmp_path):
    from crane_ocp.export import export_setpoints

    _, plan = coarse_plan
    table, meta = plan.table(), plan.metadata()
    document = json.loads(export_setpoints(tmp_path / "p.json", table, meta).read_text())
    assert document["columns"] == list(SETPOINT_COLUMNS)
    assert document["metadata"]["sample_time_s"] == 0.1
    assert document["metadata"]["drive_time_constant_s"] == 0.2
    assert document["metadata"]["rope_length_m"] == 20.0
    assert set(document["metadata"]["limits"]) == {"max_speed_m_s", "max_acceleration_m_s2",
                                                   "max_jerk_m_s3"}
    assert document["metadata"]["units"]["acceleration_m_s2"] == "m/s^2"
    np.testing.assert_array_equal(document["table"]["acceleration_m_s2"],
                                  table["acceleration_m_s2"])
    text = export_setpoints(tmp_path / "p.st", table, meta).read_text()
    rows = plan.cycles + 1
    for name in SETPOINT_COLUMNS:
        block = re.search(rf"CRANE_{name.upper()} : ARRAY\[0\.\.{rows - 1}\] OF REAL := \[(.*?)\];",
                          text, re.S)
        assert block is not None, name
        values = [float(v) for v in block.group(1).replace("\n", " ").split(",")]
        np.testing.assert_array_equal(values, table[name])
    assert "END_VAR" in text


@pytest.mark.parametrize("argv, word", [
    (["transfer", "--sample-time", "0"], "--sample-time"),
    (["transfer", "--sample-time", "-0.01"], "--sample-time"),
    (["transfer", "--sample-time", "3"], "--sample-time"),
    (["accel", "--sample-time", "0.5"], "--sample-time"),
    (["transfer", "--drive-time-constant", "-0.1"], "--drive-time-constant"),
    (["transfer", "--drive-time-constant", "nan"], "--drive-time-constant"),
    (["transfer", "--sample-time", "0.01", "--export", "plan.txt"], "--export"),
    (["accel", "--export", "plan.csv"], "--export"),
    (["accel", "--model", "nonlinear", "--max-jerk", "1"], "--max-jerk"),
    (["transfer", "--sample-time", "0.01", "--hoist-to", "10"], "--hoist-to"),
])
def test_cli_rejects_bad_sampling_input_before_solving(argv, word, capsys):
    assert main(argv) == 2
    assert word in capsys.readouterr().err
