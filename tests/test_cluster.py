"""Sweeps on a cluster: a Dask ``LocalCluster`` through ``Client.get_executor()`` and a local
Ray instance through its pool give the serial sweep's rows, each worker builds its problems
once, ``crane-ocp sweep --dask/--ray ADDRESS`` runs there, and no process outlives the
cluster.

Needs the ``cluster`` extra (``pip install ".[cluster]"``, installed by CI); skipped without
it. The reference is the serial sweep in this process: the chunks start cold like the serial
sweep's first case, the later cases are warm-started from a different case than serially,
and the refined optima still meet to far below the 1e-9 s asked of them (about 1e-13 s in
benchmarks/bench_sweep.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

import pytest

from crane_ocp import errors
from crane_ocp.cli.main import main
from crane_ocp.sweep import PoolExecutor, SweepRow, solver_builds, sweep

LENGTHS = (5.0, 20.0)
SPEEDS = (2.0, 3.0)
CHUNK = 1  # 4 tasks for 2 workers: at least one worker runs two chunks on one build

FLAGS = ("accel_success", "accel_certified", "transfer_success", "transfer_certified",
         "transfer_sequence")
NUMBERS = tuple(f.name for f in dataclasses.fields(SweepRow)
                if f.type in ("float", float) and f.name != "solve_time_s")


@pytest.fixture(scope="module")
def serial():
    return sweep(LENGTHS, max_speeds=SPEEDS)


def _same_rows(result, reference):
    assert len(result.rows) == len(reference.rows)
    for row, ref in zip(result.rows, reference.rows, strict=True):
        assert (row.rope_length, row.max_speed) == (ref.rope_length, ref.max_speed)
        for name in FLAGS:
            assert getattr(row, name) == getattr(ref, name), (row.rope_length, name)
        assert row.accel_certified and row.transfer_certified
        for name in NUMBERS:  # times (s) and switching angles (rad)
            a, b = getattr(row, name), getattr(ref, name)
            assert math.isnan(a) == math.isnan(b), (row.rope_length, name)
            if not math.isnan(b):
                assert abs(a - b) <= 1e-9, (row.rope_length, row.max_speed, name, a - b)


def _child_processes():
    psutil = pytest.importorskip("psutil")  # a dependency of distributed and ray
    return {p.pid: p for p in psutil.Process().children(recursive=True)}


def _no_new_processes(before):
    """Every process started since ``before`` ends, but the standard library's resource
    tracker (one per interpreter, started by the first spawned process; it ends with us)."""
    psutil = pytest.importorskip("psutil")
    new = [p for pid, p in _child_processes().items() if pid not in before
           and "multiprocessing.resource_tracker" not in " ".join(p.cmdline())]
    _, alive = psutil.wait_procs(new, timeout=15)
    assert not alive, [p.cmdline() for p in alive]


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    before = _child_processes()
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()
    _no_new_processes(before)


def test_dask_sweep_gives_the_serial_rows(serial, dask_client):
    calls = []
    result = sweep(LENGTHS, max_speeds=SPEEDS, executor=dask_client.get_executor(),
                   chunk_size=CHUNK, progress=lambda done, total, row: calls.append(
                       (done, total, row.rope_length, row.max_speed)))
    _same_rows(result, serial)
    assert result.chunks == (CHUNK,) * 4 and result.workers == 2
    assert result.executor == "ClientExecutor"
    # progress: once per row, counting up, each case exactly once (chunks finish in any order)
    total = len(serial.rows)
    assert [c[:2] for c in calls] == [(k, total) for k in range(1, total + 1)]
    assert sorted(c[2:] for c in calls) == sorted((r.rope_length, r.max_speed)
                                                  for r in serial.rows)
    # built once per worker process, reused for the other chunks (4 chunks, <= 2 builds)
    builds = dask_client.run(solver_builds)
    assert len(builds) == 2 and all(n <= 1 for n in builds.values())
    assert 1 <= sum(builds.values()) < len(result.chunks)


def test_dask_workers_sharing_a_process_are_refused():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client, \
            pytest.raises(errors.InvalidParameterError, match="separate processes"):
        sweep([5.0], executor=client.get_executor())


@pytest.fixture(scope="module")
def ray_pool():
    ray = pytest.importorskip("ray")
    from ray.util.multiprocessing import Pool

    before = _child_processes()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    pool = Pool(2)
    yield pool
    pool.terminate()
    ray.shutdown()
    _no_new_processes(before)


def test_ray_sweep_gives_the_serial_rows(serial, ray_pool):
    result = sweep(LENGTHS, max_speeds=SPEEDS, executor=PoolExecutor(ray_pool),
                   chunk_size=CHUNK)
    _same_rows(result, serial)
    assert result.workers == 2 and result.chunks == (CHUNK,) * 4
    assert result.executor.startswith("PoolExecutor(ray.")
    # a lambda travels by value (this module is not importable on the workers)
    builds = dict(ray_pool.map(lambda _: (os.getpid(), solver_builds()), range(4), chunksize=1))
    assert all(n <= 1 for n in builds.values())


def _cli_accel_rows(capsys, tmp_path, option, address):
    code = main(["sweep", "--rope-lengths", "20", "--max-speeds", "3", "--no-transfer",
                 option, address, "--out", str(tmp_path), "--quiet", "--no-plots", "--json"])
    assert code == 0
    return json.loads(capsys.readouterr().out)


def _same_acceleration_optima(data, reference):
    expected = {r.rope_length: r for r in reference.rows if r.max_speed == 3.0}
    assert [row["rope_length"] for row in data["rows"]] == [20.0]
    for row in data["rows"]:  # the acceleration problem alone: same optima as beside transfer
        ref = expected[row["rope_length"]]
        for name in ("accel_optimum_bang_bang_s", "accel_optimum_bang_off_bang_s"):
            assert abs(row[name] - getattr(ref, name)) <= 1e-9
        assert row["accel_certified"] and row["transfer_optimum_s"] is None


def test_cli_sweep_on_a_dask_scheduler(serial, dask_client, capsys, tmp_path):
    data = _cli_accel_rows(capsys, tmp_path, "--dask", dask_client.scheduler.address)
    assert data["executor"] == "ClientExecutor" and data["workers"] == 2
    _same_acceleration_optima(data, serial)


def test_cli_sweep_on_ray(serial, ray_pool, capsys, tmp_path):
    data = _cli_accel_rows(capsys, tmp_path, "--ray", "auto")  # the running local instance
    assert data["executor"].startswith("PoolExecutor(ray.") and data["workers"] == 2
    _same_acceleration_optima(data, serial)
