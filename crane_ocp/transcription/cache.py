"""Built solvers cached across processes (CasADi serialization).

Building a problem's NLP and its IPOPT solver takes tens of milliseconds, and one ``crane-ocp``
call builds several (the grid, the refinement). :func:`cached_build` stores every solver it
builds under a fingerprint of the problem's structure (:func:`fingerprint`), so a later process
that builds the same structure loads the solver instead. :func:`~crane_ocp.transcription.build`
uses it when asked (``build(..., cache=True)`` or a directory); the command line asks by default
(``--no-cache`` to turn it off).

The key
    A SHA-256 of everything that shapes the NLP: a CasADi serialization of every expression
    the NLP is built from (dynamics, the inputs each stage applies, path constraints, final
    constraints, cost terms), the model's symbol names, interval counts, ``enforce`` modes,
    cost weights, duration-sum members, the method (its ``repr`` and its
    :meth:`~crane_ocp.transcription.method.Method.build_choices`, e.g. the squarings of exact
    propagation), every solver option, the CasADi and crane_ocp versions, and a hash of the
    source of the modules that build the NLP (so an edited checkout never loads a stale
    solver). Bounds, boundary values, stage durations and parameter values are not in it:
    they are solver arguments, and a problem that differs only in them loads the same solver.
    Only the built-in methods (:class:`MultipleShooting`, :class:`DirectCollocation`) are
    cached; a method of one's own is always built.
The files
    ``<directory>/<casadi version>/<key>.casadi`` (the serialized solver) and ``<key>.json``
    (the Python state beside it and the solver file's length and CRC-32). Both are written
    atomically (a temporary file, then ``os.replace``). A missing, truncated or corrupt entry
    is rebuilt, never an error, so the directory is safe to delete at any time
    (:func:`clear`). Above :data:`MAX_BYTES` (1 GiB) the least recently used entries are
    removed.
The directory
    ``$CRANE_OCP_CACHE`` when set, else the platform's cache folder (``$XDG_CACHE_HOME`` or
    ``~/.cache``, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows) with
    ``crane_ocp`` appended (:func:`default_directory`).
Turning it off
    ``CRANE_OCP_NO_CACHE=1`` turns every use off (the command line's and explicit
    ``build(..., cache=...)`` calls alike).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib
import importlib.metadata
import json
import os
import shutil
import sys
import tempfile
import time
import zlib
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Union

import casadi as ca

from crane_ocp.errors import InvalidParameterError
from crane_ocp.problem import Problem
from crane_ocp.transcription.collocation import DirectCollocation
from crane_ocp.transcription.ipopt import IpoptBackend
from crane_ocp.transcription.method import Method
from crane_ocp.transcription.multiple_shooting import MultipleShooting
from crane_ocp.transcription.nlp import TranscribedProblem, running_cost, stage_constraints
from crane_ocp.transcription.options import SolverOptions

__all__ = ["fingerprint", "default_directory", "resolve", "cached_build", "load", "store",
           "clear", "set_default", "default_setting", "using"]

#: Version of the file format; part of every key.
FORMAT = 3

#: Size (bytes) above which storing an entry removes the least recently used ones of the same
#: CasADi version until the folder is under three quarters of it.
MAX_BYTES = 1 << 30

#: ``True`` (the default directory), ``False``/``None`` (no cache) or a directory.
CacheSetting = Union[bool, str, "os.PathLike[str]", None]

# The modules whose code decides how a problem becomes an NLP: their source is in the key.
_NLP_MODULES = ("crane_ocp.transcription.method", "crane_ocp.transcription.nlp",
                "crane_ocp.transcription.ipopt", "crane_ocp.transcription.multiple_shooting",
                "crane_ocp.transcription.collocation", "crane_ocp.transcription.options",
                "crane_ocp.transcription.cache", "crane_ocp.integrators", "crane_ocp.problem",
                "crane_ocp.models.base", "crane_ocp.simulate")

_default: CacheSetting = False


# ---------------------------------------------------------------------- the key
@lru_cache(maxsize=1)
def _code_digest() -> str:
    digest = hashlib.sha256()
    for name in _NLP_MODULES:
        digest.update(name.encode())
        digest.update(Path(str(importlib.import_module(name).__file__)).read_bytes())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def _version() -> str:
    try:
        return importlib.metadata.version("crane_ocp")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _expression_digest(problem: Problem) -> str:
    """SHA-256 of a CasADi serialization of every expression the NLP is built from."""
    model = problem.model
    outputs = [ca.SX(model.rhs)]
    for s in range(len(problem.stages)):
        outputs.append(ca.SX(problem.applied_inputs(s)))
        outputs.extend(ca.SX(e) for e, _, _, _ in stage_constraints(problem, s))
    outputs.extend(ca.SX(c) for c in problem.final_constraints)
    lagrange = running_cost(problem)
    if lagrange is not None:
        outputs.append(ca.SX(lagrange))
    outputs.extend(ca.SX(term.expression) for _, term in problem.cost.terms()
                   if hasattr(term, "expression"))
    function = ca.Function("crane_ocp_fingerprint", [model.t, model.x, model.u, model.p], outputs)
    return hashlib.sha256(function.serialize().encode()).hexdigest()


def fingerprint(problem: Problem, method: Method, options: SolverOptions) -> str | None:
    """The cache key of building ``problem`` with ``method`` and ``options``.

    Parameters
    ----------
    problem : Problem
        Its structure is in the key; its bounds, boundary values, durations and parameter
        values are not.
    method : Method
        A :class:`MultipleShooting` or :class:`DirectCollocation` (exactly those types).
    options : SolverOptions
        Every field, and every option that reaches ``casadi.nlpsol``, is in the key.

    Returns
    -------
    str or None
        32 hexadecimal digits, or ``None`` when the build cannot be cached (a method of
        one's own, expressions CasADi cannot serialize, or a solver other than IPOPT: the
        cache holds IPOPT solvers only); it is then simply built.
    """
    if type(method) not in (MultipleShooting, DirectCollocation) or options.solver != "ipopt":
        return None
    try:
        expressions = _expression_digest(problem)
        model = problem.model
        description = {
            "format": FORMAT,
            "crane_ocp": _version(),
            "casadi": ca.__version__,
            "code": _code_digest(),
            "method": [type(method).__qualname__, repr(method),
                       list(method.build_choices(problem))],
            # Every field (a new one, e.g. a choice of solver, cannot be missed) and what
            # reaches casadi.nlpsol.
            "options": json.dumps({"fields": {f.name: getattr(options, f.name)
                                              for f in dataclasses.fields(options)},
                                   "nlpsol": options.ipopt()}, sort_keys=True, default=repr),
            "model": [model.name, model.state_names, model.input_names,
                      [p.name for p in model.parameters]],
            "stages": [[stage.intervals, [pc.enforce for pc in stage.path_constraints],
                        sorted(stage.input_laws)] for stage in problem.stages],
            "cost": [[repr(float(weight)), type(term).__name__]
                     for weight, term in problem.cost.terms()],
            "duration_sums": [None if d.stages is None else list(d.stages)
                              for d in problem.duration_sums],
            "expressions": expressions}
    except Exception:  # any failure only means "not cached": the build itself reports errors
        return None
    text = json.dumps(description, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


# ---------------------------------------------------------------------- where
def _disabled() -> bool:
    return os.environ.get("CRANE_OCP_NO_CACHE", "").strip() not in ("", "0")


def default_directory() -> Path:
    """``$CRANE_OCP_CACHE``, else the platform's cache folder with ``crane_ocp`` appended."""
    explicit = os.environ.get("CRANE_OCP_CACHE")
    if explicit:
        return Path(explicit).expanduser()
    if sys.platform == "win32":
        root = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        root = Path.home() / "Library" / "Caches"
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "crane_ocp"


def resolve(cache: CacheSetting) -> Path | None:
    """The cache directory a ``cache`` argument means, or ``None`` for no cache.

    Parameters
    ----------
    cache : bool, str, path or None
        ``None``: the process default (:func:`set_default`; off unless the command line
        turned it on); ``True``: :func:`default_directory`; ``False``: off; a path: that
        directory. ``CRANE_OCP_NO_CACHE=1`` turns every setting off.
    """
    cache = _default if cache is None else _checked(cache)
    if _disabled() or cache is None or cache is False:
        return None
    if cache is True:
        return default_directory()
    return Path(os.fspath(cache)).expanduser()


def _checked(cache: CacheSetting) -> CacheSetting:
    if cache is not None and not isinstance(cache, (bool, str, os.PathLike)) or cache == "":
        raise InvalidParameterError("cache", "must be True, False, None or a directory path", cache)
    return cache


def set_default(cache: CacheSetting) -> None:
    """Set what ``build(..., cache=None)`` does in this process (initially: no cache).

    Parameters
    ----------
    cache : bool, str, path or None
        As for :func:`resolve`; ``None`` turns the default off.
    """
    global _default
    _default = False if cache is None else _checked(cache)


def default_setting() -> CacheSetting:
    """What ``build(..., cache=None)`` does in this process (see :func:`set_default`)."""
    return _default


@contextlib.contextmanager
def using(cache: CacheSetting) -> Iterator[None]:
    """:func:`set_default` for the duration of a ``with`` block (the command line's default).

    Parameters
    ----------
    cache : bool, str, path or None
        As for :func:`set_default`.
    """
    previous = _default
    set_default(cache)
    try:
        yield
    finally:
        set_default(previous)


def _paths(directory: Path, key: str) -> tuple[Path, Path]:
    folder = directory / ca.__version__
    return folder / f"{key}.casadi", folder / f"{key}.json"


# ---------------------------------------------------------------------- load and store
def load(directory: Path, key: str, problem: Problem, method: Method,
         options: SolverOptions) -> TranscribedProblem | None:
    """The cached build of ``key`` for ``problem``, or ``None`` when there is none usable
    (missing, truncated, corrupt, or not fitting the problem).

    Parameters
    ----------
    directory : pathlib.Path
        The cache directory.
    key : str
        :func:`fingerprint` of ``(problem, method, options)``.
    problem : Problem
    method : Method
    options : SolverOptions
    """
    start = time.perf_counter()
    solver_path, meta_path = _paths(directory, key)
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        data = solver_path.read_bytes()
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict) or meta.get("key") != key or meta.get("format") != FORMAT \
            or meta.get("checksum") != _checksum(data):
        return None
    try:
        stream = ca.StringDeserializer(data.decode("ascii"))
        solver, close_solver = stream.unpack(), stream.unpack()
        loaded = TranscribedProblem.restore(
            problem, method, options, meta["metadata"],
            lambda tp: IpoptBackend(tp, solver, close_solver), time.perf_counter() - start)
    except (RuntimeError, ValueError, TypeError, KeyError, AttributeError, IndexError):
        return None
    with contextlib.suppress(OSError):
        os.utime(meta_path)  # recently used: pruned last
    return loaded


def _checksum(data: bytes) -> list[int]:
    """Length and CRC-32 of a solver file: against truncation and damage (not an adversary:
    whoever can write the folder can write a solver), at a fraction of a hash's cost."""
    return [len(data), zlib.crc32(data)]


def _write_atomic(path: Path, data: bytes) -> None:
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise


def store(directory: Path, key: str, transcribed: TranscribedProblem) -> bool:
    """Write ``transcribed``'s solver and state under ``key``; ``False`` (and nothing
    written) when the solver cannot be serialized or the directory cannot be written.

    Parameters
    ----------
    directory : pathlib.Path
        The cache directory (created when missing).
    key : str
        :func:`fingerprint` of the build.
    transcribed : TranscribedProblem
        A freshly built problem.
    """
    backend = transcribed.backend
    if not isinstance(backend, IpoptBackend):
        return False
    try:
        # Both IPOPT solvers: the default one and the close-start one (built here if it was
        # not yet), so that a loaded problem solves exactly as a built one.
        stream = ca.StringSerializer()
        stream.pack(backend.solver)
        stream.pack(backend.close_start_solver())
        data = stream.encode().encode("ascii")
    except (RuntimeError, UnicodeEncodeError):  # a plugin CasADi cannot serialize
        return False
    meta = {"format": FORMAT, "key": key, "casadi": ca.__version__,
            "crane_ocp": _version(), "checksum": _checksum(data),
            "metadata": transcribed.metadata()}
    solver_path, meta_path = _paths(directory, key)
    try:
        solver_path.parent.mkdir(parents=True, exist_ok=True)
        _write_atomic(solver_path, data)  # the solver first: the JSON names its checksum
        _write_atomic(meta_path, json.dumps(meta).encode("utf-8"))
    except OSError:
        return False
    with contextlib.suppress(OSError):
        _prune(solver_path.parent, keep=key)
    return True


def _prune(folder: Path, keep: str) -> None:
    """Remove the least recently used entries while ``folder`` holds more than
    :data:`MAX_BYTES`, down to three quarters of it (never the entry ``keep``)."""
    entries = []
    for solver_path in folder.glob("*.casadi"):
        meta_path = solver_path.with_suffix(".json")
        try:
            size = solver_path.stat().st_size
            used = meta_path.stat().st_mtime if meta_path.exists() else 0.0
        except OSError:
            continue
        entries.append((used, size, solver_path, meta_path))
    total = sum(size for _, size, _, _ in entries)
    if total <= MAX_BYTES:
        return
    for _, size, solver_path, meta_path in sorted(entries, key=lambda e: e[0]):
        if total <= 0.75 * MAX_BYTES:
            break
        if solver_path.stem == keep:
            continue
        for path in (meta_path, solver_path):  # the JSON first: no entry without its solver
            with contextlib.suppress(OSError):
                path.unlink()
        total -= size


def cached_build(problem: Problem, method: Method, options: SolverOptions,
                 directory: Path | None) -> TranscribedProblem:
    """Load the build from ``directory`` when cached, else build it and store it there.

    Parameters
    ----------
    problem : Problem
    method : Method
    options : SolverOptions
    directory : pathlib.Path or None
        ``None`` builds without a cache.

    Returns
    -------
    TranscribedProblem
        ``from_cache`` says whether it was loaded; its ``build_time`` includes the
        fingerprint and the load.
    """
    start = time.perf_counter()
    key = None if directory is None else fingerprint(problem, method, options)
    if directory is None or key is None:
        return TranscribedProblem(problem, method, options)
    loaded = load(directory, key, problem, method, options)
    if loaded is not None:
        loaded.build_time = time.perf_counter() - start
        return loaded
    built = TranscribedProblem(problem, method, options)
    store(directory, key, built)
    return built


def clear(directory: CacheSetting = True) -> None:
    """Delete the cache directory (safe at any time: what is missing is rebuilt).

    Parameters
    ----------
    directory : bool, str or path
        ``True``: :func:`default_directory`; a path: that directory.
    """
    if directory is None or directory is False:
        return
    target = default_directory() if directory is True else Path(os.fspath(directory))
    shutil.rmtree(target, ignore_errors=True)
