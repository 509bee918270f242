"""Sweeps: closed forms against numerical optima inside validity, serial against parallel,
files, progress and bad input."""

from __future__ import annotations

import concurrent.futures
import csv
import importlib
import json
import math
import multiprocessing
import sys
from multiprocessing.pool import ThreadPool

import numpy as np
import pytest

from crane_ocp import errors
from crane_ocp.cli.main import main
from crane_ocp.cli.sweep import parse_values
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.plots.transfer import write_sweep_figures
from crane_ocp.sweep import PoolExecutor, SweepSettings, sweep

LENGTHS = (5.0, 12.0, 20.0, 35.0)


@pytest.fixture(scope="module")
def serial():
    calls = []
    result = sweep(LENGTHS, progress=lambda done, total, row: calls.append((done, total)))
    return result, calls


def test_closed_forms_and_numerical_optima_agree_inside_validity(serial):
    result, _ = serial
    for row in result.rows:
        assert row.accel_success and row.transfer_success and row.transfer_certified
        xi, eta = bang_bang_angles(row.rope_length, row.max_speed, row.max_acceleration)
        w = math.sqrt(9.81 / row.rope_length)
        # Closed form columns are the eqs. (20)-(24) values ...
        assert row.xi_bang_bang_closed == pytest.approx(xi, abs=1e-12)
        assert row.accel_bang_bang_s == pytest.approx((2 * xi + eta) / w, abs=1e-12)
        xi2, eta2 = bang_off_bang_angles(row.rope_length, row.max_speed, row.max_acceleration)
        assert row.eta_bang_off_bang_closed == pytest.approx(eta2, abs=1e-12)
        # ... and the refined numerical optima meet them to 1e-9.
        assert abs(row.accel_optimum_bang_bang_s - row.accel_bang_bang_s) < 1e-9
        assert abs(row.accel_optimum_bang_off_bang_s - row.accel_bang_off_bang_s) < 1e-9
        for mode in ("bang_bang", "bang_off_bang"):
            for angle in ("xi", "eta"):
                closed = getattr(row, f"{angle}_{mode}_closed")
                numeric = getattr(row, f"{angle}_{mode}_numeric")
                assert abs(closed - numeric) < 1e-8, (row.rope_length, mode, angle)
        # Stepped pattern #1 takes as long as bang-off-bang (Hong et al. section 3.3).
        assert row.accel_stepped_1_s == pytest.approx(row.accel_bang_off_bang_s, abs=1e-12)
        # The optimal transfer beats every sway-free recipe.
        for name in ("hong_bang_bang", "hong_bang_off_bang", "hong_trapezoidal", "zv", "zvd"):
            assert row.transfer_optimum_s < getattr(row, f"transfer_{name}_s")


def test_outside_validity_closed_forms_are_absent_but_numbers_remain():
    result = sweep([20.0], max_accelerations=[0.2], settings=SweepSettings(transfer=False))
    (row,) = result.rows
    assert math.isnan(row.accel_bang_bang_s) and math.isnan(row.xi_bang_bang_closed)
    assert row.accel_success and row.accel_optimum_bang_bang_s > 3.0 / 0.2
    assert math.isnan(row.xi_bang_bang_numeric)  # not the two-switch structure
    assert math.isnan(row.transfer_optimum_s)


def test_progress_is_reported_for_every_case(serial):
    result, calls = serial
    assert calls == [(k, len(LENGTHS)) for k in range(1, len(LENGTHS) + 1)]
    assert result.workers == 1 and result.problems_per_second > 0


def test_parallel_runs_give_the_serial_rows(serial):
    result, _ = serial
    processes = sweep(LENGTHS[:2], workers=2)  # local ProcessPoolExecutor
    with multiprocessing.Pool(2) as pool:  # a multiprocessing-style pool (like Ray's)
        pooled = sweep(LENGTHS[2:], executor=PoolExecutor(pool), chunk_size=1)
    assert processes.chunks == (1, 1) and pooled.chunks == (1, 1)
    for other, rows in ((processes, result.rows[:2]), (pooled, result.rows[2:])):
        assert len(other.rows) == len(rows)
        for a, b in zip(other.rows, rows, strict=True):
            assert a.rope_length == b.rope_length
            assert a.transfer_optimum_s == pytest.approx(b.transfer_optimum_s, abs=1e-8)
            assert a.accel_optimum_bang_bang_s == pytest.approx(b.accel_optimum_bang_bang_s,
                                                                abs=1e-9)


def test_files_are_written(serial, tmp_path):
    result, _ = serial
    paths = {**result.write(tmp_path), **write_sweep_figures(result, tmp_path)}
    with paths["csv"].open() as stream:
        rows = list(csv.DictReader(stream))
    assert [float(r["rope_length"]) for r in rows] == list(LENGTHS)
    data = json.loads(paths["json"].read_text())
    assert data["cases"] == len(LENGTHS)
    assert data["rows"][0]["transfer_optimum_s"] == pytest.approx(result.rows[0].transfer_optimum_s)
    for key in ("times", "angles"):
        assert paths[key].stat().st_size > 10_000
    np.testing.assert_allclose(result.column("rope_length"), LENGTHS)
    # the data files alone; the old keyword is deprecated, and refused where it would draw
    with pytest.warns(DeprecationWarning):
        assert set(result.write(tmp_path / "data", plots=False)) == {"csv", "json"}
    with pytest.raises(errors.InvalidParameterError, match="write_sweep_figures"):
        result.write(tmp_path, plots=True)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: sweep([]), "rope_lengths"),
        (lambda: sweep([5.0, -2.0]), "rope_lengths"),
        (lambda: sweep([5.0], max_speeds=[float("nan")]), "max_speeds"),
        (lambda: sweep([5.0], workers=0), "workers"),
        (lambda: SweepSettings(distance=-1.0), "distance"),
        (lambda: sweep([5.0], settings=SweepSettings(acceleration=False, transfer=False)),
         "settings"),
        (lambda: parse_values("--rope-lengths", "5:40"), "START:STOP:COUNT"),
        (lambda: parse_values("--rope-lengths", "5,abc"), "comma list"),
        (lambda: PoolExecutor(object()), "apply_async")])
def test_bad_input_is_rejected(call, match):
    with pytest.raises(errors.CraneOCPError, match=match):
        call()


def test_an_unresolvable_case_is_rejected_before_any_solve(monkeypatch):
    sweep_module = importlib.import_module("crane_ocp.sweep")  # the package exports sweep()

    def no_solver(*args, **kwargs):
        raise AssertionError("a solver was built for invalid input")

    monkeypatch.setattr(sweep_module, "TransferSolver", no_solver)
    monkeypatch.setattr(sweep_module, "AccelerationSolver", no_solver)
    with pytest.raises(errors.InvalidParameterError,
                       match=r"must be >= 168 .*\(rope length 0.5 m, max speed 3 m/s") as info:
        sweep([20.0, 0.5], settings=SweepSettings(distance=80.0))
    assert info.value.parameter == "settings.transfer_intervals"


def test_thread_pools_are_refused():
    with concurrent.futures.ThreadPoolExecutor(1) as executor, pytest.raises(
            errors.InvalidParameterError, match="processes"):
        sweep([5.0], executor=executor)
    with ThreadPool(1) as pool, pytest.raises(errors.InvalidParameterError, match="processes"):
        sweep([5.0], executor=PoolExecutor(pool))


def test_cli_sweep_writes_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["sweep", "--rope-lengths", "7,20", "--no-transfer", "--out", str(out),
                 "--quiet", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["cases"] == 2 and (out / "sweep.csv").exists() and (out / "sweep_angles.png")
    assert main(["sweep", "--rope-lengths", "0:5:3"]) == 2


@pytest.mark.parametrize(("option", "module"), [("--dask", "distributed"), ("--ray", "ray")])
def test_cli_cluster_options_without_the_extra_fail_cleanly(monkeypatch, capsys, option,
                                                            module):
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    assert main(["sweep", "--rope-lengths", "5", option, "tcp://127.0.0.1:1"]) == 2
    assert "cluster extra" in capsys.readouterr().err
