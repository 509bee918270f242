"""Parameter sweeps of the acceleration and transfer problems on built parametric problems.

:func:`sweep` solves Hong's acceleration problem (both modes) and the rest-to-rest transfer
for every combination of rope length, maximum speed and maximum acceleration, and sets the
closed forms of :mod:`crane_ocp.patterns` and the recipes of :mod:`crane_ocp.baselines` beside
the optima. Each worker process builds every NLP once (rope length and gravity are NLP
parameters, the limits are bounds; :func:`solver_builds` counts the builds) and walks its
chunks of consecutive rope lengths, each solve warm-started from the previous one and the first
of a chunk cold, so the rows depend on the chunks only, not on where or in what order they ran.

Parallel runs: each chunk is one picklable task ``executor.submit(run_chunk, chunk,
settings)`` on any :class:`concurrent.futures.Executor` (``workers > 1`` alone starts a local
:class:`~concurrent.futures.ProcessPoolExecutor`): a Dask ``client.get_executor()`` (with
``pure=False`` to time repeated identical sweeps), or Ray's ``ray.util.multiprocessing.Pool``
through :class:`PoolExecutor`; the README's "Sweeps on a cluster" shows both. Workers must be
processes with one thread each: the CasADi functions of one process are not thread-safe, so
thread pools and threaded or in-process Dask workers are refused, and tasks of one process are
serialised on a lock all the same.

Results: :class:`SweepResult`, one :class:`SweepRow` per case, written as CSV and JSON; its
figures are :func:`crane_ocp.plots.transfer.write_sweep_figures`.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import itertools
import math
import os
import socket
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from multiprocessing.pool import ThreadPool
from pathlib import Path
from typing import Any, cast

import numpy as np

from crane_ocp.baselines import BASELINES, Baseline, transfer_baselines
from crane_ocp.errors import (
    InvalidParameterError,
    ValidityError,
    require_integer,
    require_positive,
)
from crane_ocp.export import to_json
from crane_ocp.models import GRAVITY
from crane_ocp.patterns import BangBang, BangOffBang, SteppedFirst, SteppedSecond, Trapezoidal
from crane_ocp.problems.acceleration import AccelerationSolver, acceleration_problem
from crane_ocp.problems.transfer import TransferSolver, transfer_problem

__all__ = ["SweepSettings", "SweepRow", "SweepResult", "PoolExecutor", "sweep", "run_chunk",
           "solver_builds", "PATTERN_COLUMNS", "BASELINE_COLUMNS"]

#: Closed-form acceleration patterns in the sweep, column name -> pattern class.
PATTERN_COLUMNS = {"trapezoidal": Trapezoidal, "stepped_1": SteppedFirst,
                   "stepped_2": SteppedSecond, "bang_bang": BangBang, "bang_off_bang": BangOffBang}
#: Transfer baselines in the sweep, column name -> baseline name.
BASELINE_COLUMNS = {name.replace("-", "_"): name for name in BASELINES}


@dataclass(frozen=True)
class SweepSettings:
    """What every case of a sweep solves.

    Attributes
    ----------
    distance : float
        Transfer distance D (m).
    gravity : float
        g (m/s^2).
    acceleration_intervals, transfer_intervals : int
        Control intervals N of the two grid problems.
    acceleration, transfer : bool
        Which problems to solve.
    refine : bool
        Refine the switching structures.
    warm_start : bool
        Start each solve from the previous case's solution (same worker, same chunk).
    """

    distance: float = 50.0
    gravity: float = GRAVITY
    acceleration_intervals: int = 100
    transfer_intervals: int = 150
    acceleration: bool = True
    transfer: bool = True
    refine: bool = True
    warm_start: bool = True

    def __post_init__(self) -> None:
        require_positive("SweepSettings.distance", self.distance)
        require_positive("SweepSettings.gravity", self.gravity)
        require_integer("SweepSettings.acceleration_intervals", self.acceleration_intervals,
                        minimum=2)
        require_integer("SweepSettings.transfer_intervals", self.transfer_intervals, minimum=2)


@dataclass(frozen=True)
class SweepRow:
    """One case of a sweep. Times in s, angles in rad; ``nan`` where not available.

    Attributes
    ----------
    rope_length : float
        l (m).
    max_speed, max_acceleration : float
        vmax (m/s) and a_max (m/s^2).
    distance : float
        Transfer distance D (m).
    accel_trapezoidal_s, accel_stepped_1_s, accel_stepped_2_s : float
        Closed-form acceleration times of the trapezoidal and stepped patterns (s).
    accel_bang_bang_s, accel_bang_off_bang_s : float
        Closed-form acceleration times of the bang-bang and bang-off-bang patterns (s).
    accel_optimum_bang_bang_s, accel_optimum_bang_off_bang_s : float
        Numerical optima of the acceleration problem with ``|u| <= a_max`` (bang-bang) and
        ``0 <= u <= a_max`` (bang-off-bang) (s): refined, or the grid solution unrefined.
    xi_bang_bang_closed, xi_bang_bang_numeric, eta_bang_bang_closed, eta_bang_bang_numeric : float
        Switching angles of eqs. (20)-(21) and of the refined bang-bang optimum (rad; the
        numeric ones ``nan`` unless its structure is ``+ * +``).
    xi_bang_off_bang_closed, xi_bang_off_bang_numeric : float
        Pulse angle of eqs. (22)-(24) and of the refined bang-off-bang optimum (rad).
    eta_bang_off_bang_closed, eta_bang_off_bang_numeric : float
        Coast angle of eqs. (22)-(24) and of the refined bang-off-bang optimum (rad).
    accel_success : bool
        Whether every acceleration optimum of the case was solved.
    accel_certified : bool
        Whether every refined acceleration optimum of the case passed its certificate.
    transfer_optimum_s : float
        Time of the time-optimal transfer (s).
    transfer_sequence : str
        Its arc sequence (:func:`~crane_ocp.problems.transfer.structure_sequence`).
    transfer_certified, transfer_success : bool
        Whether its minimum-principle certificate passed, and whether it was solved.
    transfer_hong_bang_bang_s, transfer_hong_bang_off_bang_s, transfer_hong_trapezoidal_s : float
        Times of Hong's recipes for the transfer (s).
    transfer_unshaped_s, transfer_zv_s, transfer_zvd_s : float
        Times of the unshaped, ZV- and ZVD-shaped moves (s).
    solve_time_s : float
        Wall time spent on this case (s).
    """

    rope_length: float
    max_speed: float
    max_acceleration: float
    distance: float
    accel_trapezoidal_s: float = math.nan
    accel_stepped_1_s: float = math.nan
    accel_stepped_2_s: float = math.nan
    accel_bang_bang_s: float = math.nan
    accel_bang_off_bang_s: float = math.nan
    accel_optimum_bang_bang_s: float = math.nan
    accel_optimum_bang_off_bang_s: float = math.nan
    xi_bang_bang_closed: float = math.nan
    xi_bang_bang_numeric: float = math.nan
    eta_bang_bang_closed: float = math.nan
    eta_bang_bang_numeric: float = math.nan
    xi_bang_off_bang_closed: float = math.nan
    xi_bang_off_bang_numeric: float = math.nan
    eta_bang_off_bang_closed: float = math.nan
    eta_bang_off_bang_numeric: float = math.nan
    accel_success: bool = False
    accel_certified: bool = False
    transfer_optimum_s: float = math.nan
    transfer_sequence: str = ""
    transfer_certified: bool = False
    transfer_success: bool = False
    transfer_hong_bang_bang_s: float = math.nan
    transfer_hong_bang_off_bang_s: float = math.nan
    transfer_hong_trapezoidal_s: float = math.nan
    transfer_unshaped_s: float = math.nan
    transfer_zv_s: float = math.nan
    transfer_zvd_s: float = math.nan
    solve_time_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """Field name -> value, ``nan`` as ``None`` (JSON has no NaN)."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = None if isinstance(value, float) and math.isnan(value) else value
        return out


# ------------------------------------------------------------------------- worker side
#: The built solvers of this process, by the settings that shape them (built on first use,
#: then reused by every chunk this process runs). A process-wide cache, not a thread-local
#: one: a Dask worker or a Ray actor builds once however its runtime threads its tasks.
_SOLVERS: dict[tuple[int, int, bool, bool], dict[str, Any]] = {}
#: Held while this process builds or runs solvers: the CasADi functions of one process are
#: not thread-safe, so two tasks running in threads of one worker process take turns.
_LOCK = threading.RLock()
_BUILDS = 0


def _new_lock_in_child() -> None:
    """A forked worker starts with a free lock (a thread of the parent may hold it)."""
    global _LOCK
    _LOCK = threading.RLock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_new_lock_in_child)


def _solvers(settings: SweepSettings) -> dict[str, Any]:
    """The built solvers of this process for ``settings`` (call with :data:`_LOCK` held)."""
    global _BUILDS
    key = (settings.acceleration_intervals, settings.transfer_intervals,
           settings.acceleration, settings.transfer)
    if key not in _SOLVERS:
        built: dict[str, Any] = {}
        if settings.acceleration:
            for mode in ("bang-bang", "bang-off-bang"):
                built[mode] = AccelerationSolver(mode=mode,
                                                 intervals=settings.acceleration_intervals)
        if settings.transfer:
            built["transfer"] = TransferSolver(intervals=settings.transfer_intervals)
        _SOLVERS[key] = built
        _BUILDS += 1
    return _SOLVERS[key]


def solver_builds() -> int:
    """How many solver sets this process has built (one per distinct grid of the settings).

    A worker that ran many chunks of one sweep reports 1: it built its problems on the first
    chunk and reused them. Run it on the workers, e.g. ``client.run(solver_builds)`` (Dask).

    Returns
    -------
    int
    """
    return _BUILDS


def _closed_form_times(length: float, speed: float, accel: float,
                       gravity: float) -> dict[str, float]:
    out = {}
    for column, kind in PATTERN_COLUMNS.items():
        try:
            out[f"accel_{column}_s"] = kind(rope_length=length, max_speed=speed,
                                            max_acceleration=accel,
                                            gravity=gravity).acceleration_time
        except ValidityError:
            out[f"accel_{column}_s"] = math.nan
    return out


def _solve_case(case: tuple[float, float, float], settings: SweepSettings,
                solvers: dict[str, Any]) -> SweepRow:
    length, speed, accel = case
    g = settings.gravity
    start = time.perf_counter()
    values: dict[str, Any] = _closed_form_times(length, speed, accel, g)
    if settings.acceleration:
        ok = certified = True
        for mode in ("bang-bang", "bang-off-bang"):
            column = mode.replace("-", "_")
            result = solvers[mode].solve(rope_length=length, max_speed=speed,
                                         max_acceleration=accel, gravity=g,
                                         refine_structure=settings.refine,
                                         warm_start=settings.warm_start)
            ok = ok and result.success
            certified = certified and result.certified is not False
            numeric = result.refined if result.refined is not None else result.grid
            values[f"accel_optimum_{column}_s"] = numeric.final_time if result.success \
                else math.nan
            if result.analytic is not None:
                values[f"xi_{column}_closed"] = result.analytic.xi
                values[f"eta_{column}_closed"] = result.analytic.eta
            if result.success and numeric.xi is not None:
                values[f"xi_{column}_numeric"] = numeric.xi
                values[f"eta_{column}_numeric"] = numeric.eta
        values["accel_success"] = ok
        values["accel_certified"] = ok and certified
    if settings.transfer:
        result = solvers["transfer"].solve(distance=settings.distance, rope_length=length,
                                           max_speed=speed, max_acceleration=accel, gravity=g,
                                           refine_structure=settings.refine,
                                           warm_start=settings.warm_start, baselines=False,
                                           nonlinear=False)
        values["transfer_success"] = result.success
        values["transfer_optimum_s"] = result.final_time if result.success else math.nan
        values["transfer_sequence"] = result.sequence
        values["transfer_certified"] = result.success and result.certified is not False
        recipes = transfer_baselines(distance=settings.distance, rope_length=length,
                                     max_speed=speed, max_acceleration=accel, gravity=g,
                                     nonlinear=False)
        for column, name in BASELINE_COLUMNS.items():
            item = recipes[name]
            values[f"transfer_{column}_s"] = (item.total_time if isinstance(item, Baseline)
                                              else math.nan)
    values["solve_time_s"] = time.perf_counter() - start
    return SweepRow(length, speed, accel, settings.distance, **values)


def run_chunk(cases: Sequence[tuple[float, float, float]],
              settings: SweepSettings) -> list[SweepRow]:
    """Solve consecutive cases ``(rope_length m, max_speed m/s, max_acceleration m/s^2)`` on
    this process's built problems, warm-starting each from the previous one: the task a sweep
    submits to its executor (see the module docstring).

    Parameters
    ----------
    cases : sequence of (float, float, float)
        ``(rope_length (m), max_speed (m/s), max_acceleration (m/s^2))`` for each case.
    settings : SweepSettings
        What to solve (shared by all cases).

    Returns
    -------
    list of SweepRow
        One row per case, in order.
    """
    return list(_run_cases(cases, settings))


def _run_cases(cases: Sequence[tuple[float, float, float]],
               settings: SweepSettings) -> Iterable[SweepRow]:
    """Rows of consecutive cases, one at a time (the first cold, the others warm-started
    when ``settings.warm_start``), with this process's solvers locked meanwhile."""
    with _LOCK:
        solvers = _solvers(settings)
        for i, case in enumerate(cases):
            case_settings = settings if i > 0 or not settings.warm_start else \
                dataclasses.replace(settings, warm_start=False)
            yield _solve_case(cast("tuple[float, float, float]", tuple(map(float, case))),
                              case_settings, solvers)


class PoolExecutor(concurrent.futures.Executor):
    """A :class:`concurrent.futures.Executor` on top of a ``multiprocessing``-style pool.

    Parameters
    ----------
    pool : object
        Anything with ``apply_async(fn, args, kwds, callback, error_callback)``:
        :class:`multiprocessing.pool.Pool`, :class:`multiprocessing.pool.ThreadPool`,
        ``ray.util.multiprocessing.Pool``. The pool is not closed by :meth:`shutdown`.
    """

    def __init__(self, pool: Any) -> None:
        if not callable(getattr(pool, "apply_async", None)):
            raise InvalidParameterError("pool", "must have an apply_async method", type(pool))
        self.pool = pool

    def submit(self, fn: Callable[..., Any], /, *args: Any,
               **kwargs: Any) -> concurrent.futures.Future:
        """Schedule ``fn(*args, **kwargs)`` on a worker process of the pool.

        Parameters
        ----------
        fn : callable
            Picklable function to run (a module-level function such as :func:`run_chunk`).
        *args, **kwargs
            Its positional and keyword arguments (picklable).

        Returns
        -------
        concurrent.futures.Future
            Resolves to ``fn``'s return value, or raises the exception it raised.
        """
        future: concurrent.futures.Future = concurrent.futures.Future()
        future.set_running_or_notify_cancel()
        self.pool.apply_async(fn, args, kwargs, callback=future.set_result,
                              error_callback=future.set_exception)
        return future


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class SweepResult:
    """Rows of a sweep with how they were computed.

    Attributes
    ----------
    rows : tuple of SweepRow
        Ordered like the cases (rope length fastest).
    settings : SweepSettings
    wall_time : float
        Elapsed time of the whole sweep (s).
    workers : int
        Parallel tasks in flight (1: serial in this process, or an executor with one
        worker).
    executor : str
        Kind of executor used.
    chunks : tuple of int
        Number of cases in each task submitted to the executor.
    """

    rows: tuple[SweepRow, ...]
    settings: SweepSettings
    wall_time: float
    workers: int
    executor: str = "serial"
    chunks: tuple[int, ...] = field(default=(), repr=False)

    @property
    def problems_per_second(self) -> float:
        """Cases per wall-clock second (each case: the problems of :attr:`settings`)."""
        return len(self.rows) / self.wall_time if self.wall_time > 0 else math.inf

    def column(self, name: str) -> np.ndarray:
        """Values of one :class:`SweepRow` field over the rows.

        Parameters
        ----------
        name : str
            Name of a :class:`SweepRow` field.
        """
        if name not in {f.name for f in dataclasses.fields(SweepRow)}:
            raise InvalidParameterError("name", "is not a SweepRow field", name)
        return np.array([getattr(row, name) for row in self.rows])

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: settings, wall time (s), workers, executor, throughput and rows.

        Returns
        -------
        dict
            ``settings``, ``wall_time_s``, ``workers``, ``executor``, ``cases``,
            ``problems_per_second`` and ``rows`` (:meth:`SweepRow.as_dict` each).
        """
        return {"settings": dataclasses.asdict(self.settings), "wall_time_s": self.wall_time,
                "workers": self.workers, "executor": self.executor, "cases": len(self.rows),
                "problems_per_second": self.problems_per_second,
                "rows": [row.as_dict() for row in self.rows]}

    def write_csv(self, path: str | Path) -> Path:
        """One line per case, one column per :class:`SweepRow` field (``nan`` empty).

        Parameters
        ----------
        path : str or Path
            File to write (its folder is created if needed).
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        names = [f.name for f in dataclasses.fields(SweepRow)]
        with path.open("w", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=names)
            writer.writeheader()
            for row in self.rows:
                writer.writerow({k: ("" if v is None else v) for k, v in row.as_dict().items()})
        return path

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`as_dict` as indented JSON to ``path``; returns the path.

        Parameters
        ----------
        path : str or Path
            As for :meth:`write_csv`.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(to_json(self.as_dict()))
        return path

    def write(self, directory: str | Path, *, stem: str = "sweep",
              plots: bool | None = None) -> dict[str, Path]:
        """Write ``<stem>.csv`` and ``<stem>.json`` into ``directory``; returns the paths by
        kind (``"csv"``, ``"json"``).

        The figures are drawn by :func:`crane_ocp.plots.transfer.write_sweep_figures` (this
        module computes, the plots draw).

        Parameters
        ----------
        directory : str or Path
            Folder to write into (created if needed).
        stem : str
            File name stem.
        plots : bool, optional
            Deprecated: this method no longer draws. ``False`` is accepted with a
            :class:`DeprecationWarning`; ``True`` is refused (use ``write_sweep_figures``).

        Returns
        -------
        dict of str to Path
        """
        if plots is not None:
            if plots:
                raise InvalidParameterError(
                    "plots", "SweepResult.write no longer draws figures: call "
                    "crane_ocp.plots.transfer.write_sweep_figures(result, directory)", plots)
            warnings.warn("SweepResult.write(plots=False) is deprecated: it never draws now",
                          DeprecationWarning, stacklevel=2)
        directory = Path(directory)
        return {"csv": self.write_csv(directory / f"{stem}.csv"),
                "json": self.write_json(directory / f"{stem}.json")}


# ------------------------------------------------------------------------------- driver
def _values(name: str, values: float | Iterable[float]) -> tuple[float, ...]:
    items = (values,) if isinstance(values, (int, float)) else tuple(values)
    if not items:
        raise InvalidParameterError(name, "must not be empty", items)
    out = []
    for item in items:
        if isinstance(item, bool):
            raise InvalidParameterError(name, "must hold numbers", item)
        number = float(item)
        if not math.isfinite(number) or number <= 0.0:
            raise InvalidParameterError(name, "every value must be finite and > 0", item)
        out.append(number)
    return tuple(out)


def _check_case(settings: SweepSettings, length: float, speed: float, accel: float) -> None:
    """Apply the problems' own rules to one case (no solver is built); a grid too coarse for
    it is reported against the settings field that sets the grid."""
    field_name = "acceleration_intervals"
    try:
        if settings.acceleration:
            acceleration_problem(rope_length=length, max_speed=speed, max_acceleration=accel,
                                 gravity=settings.gravity,
                                 intervals=settings.acceleration_intervals)
        field_name = "transfer_intervals"
        if settings.transfer:
            transfer_problem(distance=settings.distance, rope_length=length, max_speed=speed,
                             max_acceleration=accel, gravity=settings.gravity,
                             intervals=settings.transfer_intervals)
    except InvalidParameterError as error:
        if error.parameter != "intervals":
            raise
        raise InvalidParameterError(
            f"settings.{field_name}", f"{error.rule} (rope length {length:g} m, max speed "
            f"{speed:g} m/s, max acceleration {accel:g} m/s^2)", error.value) from None


def sweep(rope_lengths: float | Iterable[float], *, max_speeds: float | Iterable[float] = 3.0,
          max_accelerations: float | Iterable[float] = 1.0, settings: SweepSettings | None = None,
          workers: int = 1, executor: concurrent.futures.Executor | None = None,
          chunk_size: int | None = None,
          progress: Callable[[int, int, SweepRow], None] | None = None) -> SweepResult:
    """Solve every combination of rope length (m), maximum speed (m/s), maximum acceleration
    (m/s^2).

    Parameters
    ----------
    rope_lengths, max_speeds, max_accelerations : float or iterable of float
        Values, each finite and > 0. Rope length varies fastest, so consecutive cases (one
        chunk) differ only in rope length.
    settings : SweepSettings, optional
        What to solve (default: both problems, refined, warm-started, D = 50 m).
    workers : int
        Tasks in flight. 1 (default) runs in this process; more start a local
        :class:`~concurrent.futures.ProcessPoolExecutor` with that many processes unless
        ``executor`` is given. With an executor, 1 means "as many as it has": the workers of
        a Dask client, the processes of a pool (else 1).
    executor : concurrent.futures.Executor, optional
        Where to run the chunks, in separate processes (see the module docstring: Dask, Ray,
        and what is refused); it is not shut down here.
    chunk_size : int, optional
        Cases per task; default: the cases split evenly over ``2 * workers`` tasks (one task
        when serial).
    progress : callable, optional
        ``progress(done, total, row)`` after every finished case (serial) or chunk (parallel:
        called for each row of the chunk).

    Returns
    -------
    SweepResult
    """
    settings = settings or SweepSettings()
    lengths = _values("rope_lengths", rope_lengths)
    speeds = _values("max_speeds", max_speeds)
    accels = _values("max_accelerations", max_accelerations)
    workers = require_integer("workers", workers, minimum=1)
    if not settings.acceleration and not settings.transfer:
        raise InvalidParameterError("settings", "choose the acceleration or the transfer "
                                    "problem (or both)", settings)
    cases = [(length, speed, accel) for speed, accel in itertools.product(speeds, accels)
             for length in lengths]
    for case in cases:  # every case's bad input, before any solve
        _check_case(settings, *case)
    total = len(cases)
    parallel = executor is not None or workers > 1
    if chunk_size is not None:
        chunk_size = require_integer("chunk_size", chunk_size, minimum=1)
    start = time.perf_counter()
    rows: list[SweepRow] = []
    if not parallel:
        for row in _run_cases(cases, settings):
            rows.append(row)
            if progress is not None:
                progress(len(rows), total, rows[-1])
        return SweepResult(tuple(rows), settings, time.perf_counter() - start, 1, "serial",
                           (total,))
    if executor is not None:
        _check_processes(executor)
        if workers == 1:
            workers = _executor_workers(executor) or 1
    if chunk_size is None:
        chunk_size = max(1, math.ceil(total / (2 * workers)))
    chunks = [cases[i:i + chunk_size] for i in range(0, total, chunk_size)]
    own = executor is None
    pool = executor or concurrent.futures.ProcessPoolExecutor(max_workers=workers)
    try:
        futures = {pool.submit(run_chunk, chunk, settings): i for i, chunk in enumerate(chunks)}
        results: dict[int, list[SweepRow]] = {}
        done = 0
        for future in _completed(list(futures)):
            chunk_rows = future.result()
            results[futures[future]] = chunk_rows
            for row in chunk_rows:
                done += 1
                if progress is not None:
                    progress(done, total, row)
    finally:
        if own:
            pool.shutdown()
    for i in range(len(chunks)):
        rows += results[i]
    return SweepResult(tuple(rows), settings, time.perf_counter() - start, workers,
                       "local processes" if own else _executor_kind(pool),
                       tuple(len(c) for c in chunks))


def _dask_client(executor: Any) -> Any:
    """The ``distributed.Client`` behind ``client.get_executor()``, else None."""
    if type(executor).__module__.partition(".")[0] != "distributed":
        return None
    return getattr(executor, "_client", None)


def _check_processes(executor: Any) -> None:
    """Refuse executors whose tasks share a process (thread pools, threaded Dask workers):
    the CasADi functions of one process are not thread-safe, so such tasks would take turns
    on this module's lock instead of running in parallel."""
    rule = ("must run tasks in separate processes: CasADi functions (solvers, integrators) "
            "are shared inside a process and are not thread-safe")
    if isinstance(executor, concurrent.futures.ThreadPoolExecutor) or (
            isinstance(executor, PoolExecutor) and isinstance(executor.pool, ThreadPool)):
        raise InvalidParameterError("executor", rule, type(executor).__name__)
    client = _dask_client(executor)
    if client is None:
        return
    threads = client.nthreads()
    processes = list(client.run(_process_identity).values())
    if any(n > 1 for n in threads.values()) or len(set(processes)) < len(processes) \
            or _process_identity() in processes:
        raise InvalidParameterError(
            "executor", f"{rule}; give every Dask worker its own process and one thread "
            "(LocalCluster(processes=True, threads_per_worker=1), dask worker --nthreads 1)",
            {"threads per worker": threads, "worker processes (host, pid)": processes})


def _process_identity() -> tuple[str, int]:
    """(host name, process id): unique per process across hosts (containers reuse pids)."""
    return socket.gethostname(), os.getpid()


def _executor_workers(executor: Any) -> int | None:
    """Worker processes behind an executor when it tells (Dask, process and Ray pools)."""
    client = _dask_client(executor)
    if client is not None:
        return len(client.nthreads()) or None
    pool = getattr(executor, "pool", None)
    for value in (getattr(executor, "_max_workers", None),  # ProcessPoolExecutor
                  getattr(pool, "_processes", None),  # multiprocessing.pool.Pool
                  len(getattr(pool, "_actor_pool", ())) or None):  # Ray's Pool
        if isinstance(value, int) and value > 0:
            return value
    return None


def _executor_kind(executor: Any) -> str:
    """``"ClientExecutor"``, ``"PoolExecutor(ray.util.multiprocessing.pool.Pool)"``, ..."""
    kind = type(executor).__name__
    if isinstance(executor, PoolExecutor):
        pool = type(executor.pool)
        kind += f"({pool.__module__}.{pool.__qualname__})"
    return kind


def _completed(futures: list[Any]) -> Iterable[Any]:
    """Futures in completion order when they are standard futures, else in order."""
    if all(isinstance(f, concurrent.futures.Future) for f in futures):
        return concurrent.futures.as_completed(futures)
    return iter(futures)


def default_workers() -> int:
    """Processes for a local parallel sweep: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


__all__ += ["default_workers"]
