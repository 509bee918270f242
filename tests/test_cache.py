"""The solver cache (crane_ocp.transcription.cache) against fresh builds.

References: a fresh build of the same problem in the same process (a cached solver must solve
to the same iterates), and the key's contract (structure in, bounds and parameters out).
Every cache lives in ``tmp_path``; the user's home is never written.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from crane_ocp.cli.main import main
from crane_ocp.errors import InvalidParameterError
from crane_ocp.models import linear_pendulum, nonlinear_pendulum
from crane_ocp.problem import Lagrange, MinimumTime, PathConstraint, Problem
from crane_ocp.problems.acceleration import acceleration_problem
from crane_ocp.transcription import (
    RK4,
    DirectCollocation,
    Exact,
    MultipleShooting,
    SolverOptions,
    build,
    cache,
)
from crane_ocp.transcription.multiple_shooting import interval_bound

METHOD = MultipleShooting(RK4())
OPTIONS = SolverOptions()


@pytest.fixture(autouse=True)
def _cache_allowed(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # conftest turns the cache off for the rest of the suite; here it is what is tested, and
    # the default directory points into tmp_path.
    monkeypatch.delenv("CRANE_OCP_NO_CACHE", raising=False)
    monkeypatch.setenv("CRANE_OCP_CACHE", str(tmp_path / "default"))


def accel(**changes) -> Problem:
    spec = {"rope_length": 20.0, "max_speed": 3.0, "max_acceleration": 1.0,
            "mode": "bang-bang", "intervals": 40}
    spec.update(changes)
    return acceleration_problem(**spec)


def key(problem: Problem, method=METHOD, options=OPTIONS) -> str:
    value = cache.fingerprint(problem, method, options)
    assert value is not None
    return value


def entries(directory: Path) -> list[Path]:
    return sorted(directory.rglob("*.casadi")) if directory.exists() else []


def assert_same_solution(a, b) -> None:
    assert a.success and b.success
    assert abs(a.final_time - b.final_time) <= 1e-12
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.inputs, b.inputs, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ the key
def test_key_ignores_bounds_boundary_values_durations_and_parameters():
    base = key(accel())
    # Other rope length (a parameter), speed (state bound and final value), acceleration
    # (input bounds), mode (input bounds), and so other duration guesses and bounds.
    for other in (accel(rope_length=7.0), accel(max_speed=2.0), accel(max_acceleration=0.4),
                  accel(mode="bang-off-bang"), accel(gravity=9.7)):
        assert key(other) == base
    # A fresh model object (new CasADi symbols) of the same content: the key is by content.
    assert key(accel().with_(model=linear_pendulum())) == base
    problem = accel()
    assert key(problem.with_(parameters={"rope_length": 3.0, "gravity": 9.81})) == base


def test_key_separates_structures():
    problem = accel()
    stage = problem.stages[0]
    x = problem.model.x
    sway = PathConstraint(x[2], -0.1, 0.1)
    variants = {
        "base": problem,
        "intervals": accel(intervals=41),
        "model": problem.with_(model=nonlinear_pendulum()),
        "path constraint": problem.with_(stages=[stage.with_(path_constraints=(sway,))]),
        "enforce": problem.with_(stages=[stage.with_(path_constraints=(
            PathConstraint(x[2], -0.1, 0.1, enforce="nodes"),))]),
        "constraint expression": problem.with_(stages=[stage.with_(path_constraints=(
            PathConstraint(2.0 * x[2], -0.1, 0.1),))]),
        "final constraint": problem.with_(final_constraints=[x[0] - x[1]]),
        "cost weight": problem.with_(cost=2.0 * MinimumTime()),
        "cost term": problem.with_(cost=MinimumTime() + 0.1 * Lagrange(x[2] ** 2)),
        "input law": problem.with_(stages=[stage.with_(input_laws={"acceleration": -x[2]})]),
        "two stages": problem.with_(stages=[stage.with_(intervals=20), stage.with_(intervals=20)])}
    keys = {name: key(p) for name, p in variants.items()}
    keys["method"] = key(problem, MultipleShooting(RK4(4)))
    keys["collocation"] = key(problem, DirectCollocation(3))
    keys["options"] = key(problem, options=SolverOptions(tolerance=1e-10))
    keys["ipopt extra"] = key(problem, options=SolverOptions(extra={"mu_init": 1e-6}))
    assert len(set(keys.values())) == len(keys), keys


def test_key_of_exact_propagation_follows_the_squarings_it_chooses():
    method = MultipleShooting(Exact())
    exact = method.integrator

    def count(p: Problem) -> int:
        return exact.squaring_count(p.model, interval_bound(p), p.parameter_values())

    short, long = accel(rope_length=1.0), accel(rope_length=20.0)
    assert count(short) != count(long)  # the precondition of this test
    assert key(short, method) != key(long, method)
    same = accel(rope_length=19.0)
    assert count(same) == count(long)
    assert key(same, method) == key(long, method)
    fixed = MultipleShooting(Exact(squarings=6))
    assert key(short, fixed) == key(long, fixed)


def test_a_method_of_ones_own_is_not_cached(tmp_path):
    class Mine(MultipleShooting):
        pass

    assert cache.fingerprint(accel(), Mine(), OPTIONS) is None
    built = build(accel(), Mine(), cache=tmp_path)
    assert not built.from_cache and entries(tmp_path) == []
    assert built.solve().success


def test_fatrop_builds_are_not_cached():
    # The cache holds IPOPT solvers; a Fatrop build loaded from it would silently run IPOPT.
    fatrop = SolverOptions(solver="fatrop")
    assert cache.fingerprint(accel(), MultipleShooting(Exact()), fatrop) is None


# ------------------------------------------------------------------ loading
def test_cached_build_solves_like_a_fresh_build(tmp_path):
    problem = accel()
    fresh = build(problem, METHOD)
    first = build(problem, METHOD, cache=tmp_path)
    assert not fresh.from_cache and not first.from_cache
    assert len(entries(tmp_path)) == 1
    loaded = build(problem, METHOD, cache=tmp_path)
    assert loaded.from_cache and loaded.build_time > 0
    assert_same_solution(loaded.solve(), fresh.solve())
    # Another problem of the same structure (bounds, parameters) loads the same entry and
    # solves like a fresh build of it, warm start and multipliers included.
    other = accel(rope_length=8.0, max_speed=2.0, mode="bang-off-bang")
    again = build(other, METHOD, cache=tmp_path)
    assert again.from_cache and len(entries(tmp_path)) == 1
    reference = build(other, METHOD)
    a, b = again.solve(), reference.solve()
    assert_same_solution(a, b)
    assert_same_solution(again.solve(initial_guess=a), reference.solve(initial_guess=b))
    np.testing.assert_allclose(again.multipliers(a)["continuity"],
                               reference.multipliers(b)["continuity"], rtol=0, atol=1e-12)


def test_a_second_process_loads_the_cached_solver(tmp_path):
    problem = accel()
    fresh = build(problem, METHOD, cache=tmp_path).solve()
    code = (
        "import json, sys\n"
        "from crane_ocp.problems.acceleration import acceleration_problem\n"
        "from crane_ocp.transcription import RK4, MultipleShooting, build\n"
        "p = acceleration_problem(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,"
        " mode='bang-bang', intervals=40)\n"
        "t = build(p, MultipleShooting(RK4()), cache=sys.argv[1])\n"
        "s = t.solve()\n"
        "print(json.dumps({'from_cache': t.from_cache, 'time': s.final_time,"
        " 'states': s.states.tolist()}))\n")
    env = {k: v for k, v in os.environ.items() if k != "CRANE_OCP_NO_CACHE"}
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                         text=True, check=True, env=env, timeout=120)
    child = json.loads(out.stdout.strip().splitlines()[-1])
    assert child["from_cache"] is True
    assert abs(child["time"] - fresh.final_time) <= 1e-12
    np.testing.assert_allclose(np.array(child["states"]), fresh.states, rtol=0, atol=1e-12)


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "json", "swap", "forged"])
def test_a_damaged_entry_is_rebuilt(tmp_path, damage):
    problem = accel()
    reference = build(problem, METHOD).solve()
    build(problem, METHOD, cache=tmp_path)
    (solver_file,) = entries(tmp_path)
    meta_file = solver_file.with_suffix(".json")
    data = solver_file.read_bytes()
    if damage == "garbage":
        solver_file.write_bytes(b"not a casadi function" * 100)
    elif damage == "truncated":
        solver_file.write_bytes(data[:len(data) // 2])
    elif damage == "empty":
        solver_file.write_bytes(b"")
    elif damage == "json":
        meta_file.write_text("{\"key\": ")
    else:  # behind a valid checksum: a solver of another structure, or a damaged stream
        if damage == "swap":
            other = build(accel(intervals=41), METHOD)
            solver_file.write_bytes(other.solver.serialize().encode("ascii"))
        else:
            solver_file.write_bytes(data[:len(data) // 3] + b"x" * 1000)
        meta = json.loads(meta_file.read_text())
        data = solver_file.read_bytes()
        meta["checksum"] = [len(data), zlib.crc32(data)]
        meta_file.write_text(json.dumps(meta))
    rebuilt = build(problem, METHOD, cache=tmp_path)
    assert not rebuilt.from_cache
    assert_same_solution(rebuilt.solve(), reference)
    # ... and written again, whole.
    assert build(problem, METHOD, cache=tmp_path).from_cache


def test_deleting_the_directory_is_safe(tmp_path):
    problem = accel()
    loaded = build(problem, METHOD, cache=tmp_path)
    loaded = build(problem, METHOD, cache=tmp_path)
    assert loaded.from_cache
    cache.clear(tmp_path)
    assert not tmp_path.exists()
    assert loaded.solve().success  # a loaded solver does not need its file
    assert not build(problem, METHOD, cache=tmp_path).from_cache
    assert build(problem, METHOD, cache=tmp_path).from_cache
    shutil.rmtree(tmp_path / ca.__version__)
    assert not build(problem, METHOD, cache=tmp_path).from_cache


# ------------------------------------------------------------------ when it is used
def test_off_by_default_in_python_and_turned_off_by_the_environment(tmp_path, monkeypatch):
    default = Path(cache.default_directory())
    assert default == tmp_path / "default"
    assert not build(accel(), METHOD).from_cache
    assert not build(accel(), METHOD).from_cache and entries(default) == []
    build(accel(), METHOD, cache=True)
    assert len(entries(default)) == 1
    with cache.using(True):
        assert build(accel(), METHOD).from_cache
    assert not build(accel(), METHOD).from_cache  # the default is restored
    monkeypatch.setenv("CRANE_OCP_NO_CACHE", "1")
    assert not build(accel(), METHOD, cache=True).from_cache
    assert not build(accel(), METHOD, cache=tmp_path / "other").from_cache
    assert entries(tmp_path / "other") == []
    for bad in (3, "", [tmp_path]):
        with pytest.raises(InvalidParameterError, match="cache"):
            build(accel(), METHOD, cache=bad)


def test_cli_caches_by_default_and_not_with_no_cache(tmp_path, capsys):
    default = tmp_path / "default"
    args = ["accel", "--rope-length", "20", "--max-speed", "3", "--max-accel", "1",
            "--intervals", "40", "--no-refine", "--json"]
    assert main([*args, "--no-cache"]) == 0
    assert entries(default) == []
    first = json.loads(capsys.readouterr().out)
    assert main(args) == 0
    (entry,) = entries(default)
    written = entry.stat().st_mtime_ns
    second = json.loads(capsys.readouterr().out)
    assert main(args) == 0
    third = json.loads(capsys.readouterr().out)
    assert entries(default) == [entry] and entry.stat().st_mtime_ns == written  # loaded
    for data in (second, third):
        assert data["grid"]["final_time_s"] == pytest.approx(first["grid"]["final_time_s"],
                                                             abs=1e-12)
    assert cache.default_setting() is False  # the command's default did not leak


def test_an_unwritable_directory_only_means_no_cache(tmp_path):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    built = build(accel(), METHOD, cache=blocker / "cache")
    assert not built.from_cache and built.solve().success
    assert blocker.read_text() == "not a folder"


def test_the_least_recently_used_entries_go_above_the_size_limit(tmp_path, monkeypatch):
    problems = [accel(intervals=n) for n in (40, 41, 42)]
    build(problems[0], METHOD, cache=tmp_path)
    (first,) = entries(tmp_path)
    # Three entries (about 3.05 sizes) exceed it; two (about 2.05) are under 3/4 of it.
    monkeypatch.setattr(cache, "MAX_BYTES", int(2.9 * first.stat().st_size))
    build(problems[1], METHOD, cache=tmp_path)
    os.utime(first.with_suffix(".json"), (1.0, 1.0))  # the oldest use
    assert len(entries(tmp_path)) == 2
    build(problems[2], METHOD, cache=tmp_path)  # over the limit: the oldest goes
    left = entries(tmp_path)
    assert len(left) == 2 and first not in left
    assert all(p.with_suffix(".json").exists() for p in left)
    assert build(problems[2], METHOD, cache=tmp_path).from_cache
    assert not build(problems[0], METHOD, cache=tmp_path).from_cache


def test_a_cached_collocation_with_polynomial_inputs_solves_like_a_fresh_build(tmp_path):
    # Its own variable block and several input columns per interval: metadata beyond shooting.
    method = DirectCollocation(3, inputs="polynomial")
    problem = accel(intervals=20)
    build(problem, method, cache=tmp_path)
    loaded = build(problem, method, cache=tmp_path)
    fresh = build(problem, method)
    assert loaded.from_cache
    a, b = loaded.solve(), fresh.solve()
    assert_same_solution(a, b)
    np.testing.assert_allclose(loaded.variables(a)["collocation_states"],
                               fresh.variables(b)["collocation_states"], rtol=0, atol=1e-12)
