"""Benchmark section: sweep throughput (problems per second) serially, on local processes and
on clusters.

The same sweep (rope lengths 3-40 m, vmax = 3 m/s, a_max = 1 m/s^2, D = 50 m, both problems
refined) runs on:

* serially in this process (1 worker);
* a :class:`~concurrent.futures.ProcessPoolExecutor` with 2 processes (forked on Linux
  at its first sweep, after the serial one: they inherit this process's built problems);
* a Dask ``LocalCluster`` with 2 single-threaded worker processes, through
  ``Client.get_executor()`` (with the ``cluster`` extra);
* a local Ray instance with a 2-process pool, through :class:`crane_ocp.sweep.PoolExecutor`
  (with the ``cluster`` extra).

Each executor is started once (``startup_s``); its first sweep (``first_run_s``) includes the
workers' imports and NLP builds, the later ones (``median_s``, the median of the repeats) only
the solves, since every worker keeps its built problems. All executors are up at once and the
repeats go round them in turn (the idle ones cost little: Ray's daemons take some CPU).
``problems_per_s`` is cases per median second and ``speedup`` its ratio to the serial row of
the same run. Every row's times are compared with the serial sweep's (``max_difference_s``,
over every time column).

Run alone with ``python benchmarks/bench_sweep.py [--quick]`` (prints the table).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import math
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_ocp.sweep import PoolExecutor, SweepResult, SweepRow, SweepSettings, sweep

WORKERS = 2
TIME_COLUMNS = tuple(f.name for f in dataclasses.fields(SweepRow)
                     if f.name.endswith("_s") and f.name != "solve_time_s")


@dataclass
class Row:
    executor: str
    workers: int
    cases: int
    chunks: int
    startup_s: float
    first_run_s: float
    median_s: float
    problems_per_s: float
    speedup: float
    max_difference_s: float


def max_difference(result: SweepResult, reference: SweepResult) -> float:
    """Largest |difference| (s) between two sweeps over every time column (nan where both)."""
    worst = 0.0
    for name in TIME_COLUMNS:
        a, b = result.column(name), reference.column(name)
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            return math.inf
        both = ~np.isnan(a)
        if both.any():
            worst = max(worst, float(np.max(np.abs(a[both] - b[both]))))
    return worst


@contextlib.contextmanager
def local_processes() -> Iterator[concurrent.futures.Executor]:
    with concurrent.futures.ProcessPoolExecutor(max_workers=WORKERS) as executor:
        yield executor


@contextlib.contextmanager
def dask_cluster() -> Iterator[concurrent.futures.Executor]:
    import distributed

    with distributed.LocalCluster(n_workers=WORKERS, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        # pure=False: a repeated sweep is solved again, not served from the scheduler's memory
        yield client.get_executor(pure=False)


@contextlib.contextmanager
def ray_pool() -> Iterator[concurrent.futures.Executor]:
    import ray
    from ray.util.multiprocessing import Pool

    ray.init(num_cpus=WORKERS, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    pool = Pool(WORKERS)
    try:
        yield PoolExecutor(pool)
    finally:
        pool.terminate()
        ray.shutdown()


def installed(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    """Run the section; returns rows and summary figures.

    Every executor is started first and the repeats go round them in turn, so a change of the
    machine's load during the run hits every row alike.
    """
    lengths = np.linspace(3.0, 40.0, 8 if quick else 16)
    repeats = 3 if quick else 5
    settings = SweepSettings()
    candidates: list[tuple[str, Callable[[], Any] | None, str | None]] = [
        ("serial", None, None),
        (f"{WORKERS} local processes", local_processes, None),
        (f"Dask LocalCluster, {WORKERS} workers", dask_cluster, "distributed"),
        (f"Ray, {WORKERS}-process pool", ray_pool, "ray"),
    ]
    skipped = [f"{label}: {module} not installed (pip install '.[cluster]')"
               for label, _, module in candidates if module is not None and not installed(module)]
    candidates = [c for c in candidates if c[2] is None or installed(c[2])]
    with contextlib.ExitStack() as stack:
        executors: dict[str, Any] = {}
        startup: dict[str, float] = {}
        for label, start, _ in candidates:
            progress(f"starting {label}")
            begin = time.perf_counter()
            executors[label] = stack.enter_context(start()) if start is not None else None
            startup[label] = time.perf_counter() - begin
        runs: dict[str, list[SweepResult]] = {label: [] for label in executors}
        for repeat in range(repeats + 1):  # the first round: cold workers (imports, builds)
            for label, executor in executors.items():
                progress(f"round {repeat}/{repeats}: {len(lengths)} cases on {label}")
                runs[label].append(sweep(lengths, settings=settings, executor=executor))
    reference = runs["serial"][0]
    rows = []
    for label, results in runs.items():
        median = statistics.median(r.wall_time for r in results[1:])
        rows.append(Row(label, results[-1].workers, len(lengths), len(results[-1].chunks),
                        startup[label], results[0].wall_time, median, len(lengths) / median,
                        math.nan, max(max_difference(r, reference) for r in results)))
    for row in rows:
        row.speedup = row.problems_per_s / rows[0].problems_per_s
    progress("sweep throughput:\n" + table(rows))
    return {"rows": rows, "skipped": skipped,
            "case": "acceleration problem (both modes) and transfer, refined",
            "rope_lengths_m": [round(float(v), 3) for v in lengths]}


def ratios(rows: list[Row]) -> dict[str, float]:
    """Problems per second of each executor against the serial row."""
    return {f"{r.executor} / serial [problems/s]": round(r.speedup, 3) for r in rows[1:]}


def table(rows: list[Row]) -> str:
    """A plain-text table of the rows."""
    lines = [f"{'executor':<30} {'workers':>7} {'cases':>5} {'startup s':>9} "
             f"{'first s':>8} {'median s':>8} {'problems/s':>10} {'speedup':>7} {'max diff s':>10}"]
    for r in rows:
        lines.append(f"{r.executor:<30} {r.workers:>7} {r.cases:>5} {r.startup_s:>9.2f} "
                     f"{r.first_run_s:>8.2f} {r.median_s:>8.2f} {r.problems_per_s:>10.3f} "
                     f"{r.speedup:>7.2f} {r.max_difference_s:>10.1e}")
    return "\n".join(lines)


if __name__ == "__main__":
    result = run("--quick" in sys.argv[1:],
                 lambda message: print(message, file=sys.stderr, flush=True))
    for line in result["skipped"]:
        print("skipped:", line)
