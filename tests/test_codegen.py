"""The generated planner (crane_ocp.codegen): C99 compiled with ``cc``, Structured Text parsed
by ``blark``, and the Python evaluation of the same instruction list.

References, each independent of the generated code:

- CasADi's own evaluation of the functions the code is generated from (bit for bit);
- Hong et al.'s closed form (20)-(24) where it is valid, and the full pipeline on a sample;
- exact propagation of the linear pendulum written here (a 3x3 matrix exponential by scaling
  and squaring of its Taylor series), which re-simulates every plan the C calls certified.

Tolerances: 1e-9 s against the closed form and the pipeline (the certificate's own scaled
terminal tolerance is 1e-9; Newton stops at a KKT residual of 1e-12); 1e-9 (scaled) for the
re-simulated end state; the C and the Python evaluation must agree exactly (same operations
in the same order on IEEE doubles).
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from crane_ocp.cli.main import main
from crane_ocp.codegen import STATUS, SWAY_LIMIT_DEG, build, generate
from crane_ocp.codegen.instructions import (
    Module,
    c_source,
    from_casadi,
    load_python,
    structured_text,
)
from crane_ocp.errors import InvalidParameterError, ValidityError
from crane_ocp.problems.acceleration import analytic_switching

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler ('cc') on the PATH")
GRAVITY = 9.81
#: A domain small enough that its map takes about a second.
RANGES = {"rope_length": (8.0, 30.0), "max_speed": (1.5, 3.0), "max_accel": (0.6, 1.2)}


def _blark(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "blark", "parse", str(path)],
                          capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def accel(tmp_path_factory: pytest.TempPathFactory):
    """The generated acceleration planner, compiled."""
    if CC is None:
        pytest.skip("no C compiler ('cc') on the PATH")
    generated = generate("accel", tmp_path_factory.mktemp("planner"), ranges=RANGES)
    return generated, build(generated)


def _expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a 20-term Taylor series (the test's own)."""
    norm = max(float(np.abs(matrix).sum(axis=1).max()), 1e-300)
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1)
    scaled = matrix / 2.0**squarings
    result, term = np.eye(len(matrix)), np.eye(len(matrix))
    for k in range(1, 21):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def _propagate(levels: np.ndarray, ends: np.ndarray, rope_length: float
               ) -> tuple[np.ndarray, list[float]]:
    """[speed, sway angle, sway rate] after the arcs from rest, and the speed at every arc
    end, by the matrix exponential of the augmented linear model (input as a state)."""
    w2 = GRAVITY / rope_length
    a = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0], [0.0, -w2, 0.0, -1.0 / rope_length],
                  [0.0, 0.0, 0.0, 0.0]])
    state = np.zeros(4)
    speeds = []
    start = 0.0
    for level, end in zip(levels, ends, strict=True):
        state[3] = level
        state = _expm(a * (end - start)) @ state
        speeds.append(state[0])
        start = end
    return state[:3], speeds


def test_instruction_list_is_the_same_arithmetic_in_c_python_and_casadi(tmp_path: Path):
    """A CasADi function with every operation the emitter maps, emitted as C (compiled) and
    Python, gives CasADi's numbers bit for bit on seeded random inputs; blark parses the ST."""
    if CC is None:
        pytest.skip("no C compiler ('cc') on the PATH")
    import ctypes

    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    e = ca.vertcat(ca.sin(x[0]) * p[0] + x[1] ** 2 - ca.cos(x[2]) / p[1],
                   ca.sqrt(x[2]) / p[1] + 3.5 * ca.exp(-x[0]) - ca.log(p[0]),
                   ca.fmax(x[0], x[1]) - ca.fmin(x[1], x[2]) + ca.fabs(x[0] - x[2]),
                   ca.if_else(x[0] < 0.3, x[1], -2 * x[2]) + ca.atan(x[1]) + x[0] ** 3.5)
    f = ca.Function("probe", [x, p], [e, ca.jacobian(e, x)], ["durations", "parameters"],
                    ["residual", "jacobian"])
    module = Module((from_casadi(f, "probe_values"),))
    source = tmp_path / "probe.c"
    source.write_text("#include <math.h>\n" + c_source(module, prefix=""))
    library = tmp_path / "probe.so"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-shared", "-fPIC",
                    "-o", str(library), str(source), "-lm"], check=True)
    compiled = ctypes.CDLL(str(library)).probe_values
    python = load_python(module)["probe_values"]
    pointer = ctypes.POINTER(ctypes.c_double)
    rng = np.random.default_rng(7)
    for _ in range(50):
        xv, pv = rng.uniform(0.05, 1.5, 3), rng.uniform(0.5, 2.0, 2)
        residual, jacobian = np.zeros(4), np.zeros(12)
        compiled(xv.ctypes.data_as(pointer), pv.ctypes.data_as(pointer),
                 residual.ctypes.data_as(pointer), jacobian.ctypes.data_as(pointer))
        py_residual, py_jacobian = [0.0] * 4, [0.0] * 12
        python(list(xv), list(pv), py_residual, py_jacobian)
        reference = f(xv, pv)
        np.testing.assert_array_equal(residual, np.array(reference[0]).ravel())
        np.testing.assert_array_equal(jacobian, np.array(reference[1]).ravel(order="F"))
        np.testing.assert_array_equal(py_residual, residual)
        np.testing.assert_array_equal(py_jacobian, jacobian)
    st = tmp_path / "probe.st"
    st.write_text(structured_text(module))
    parsed = _blark(st)
    assert parsed.returncode == 0, parsed.stderr[-2000:]


def test_blark_rejects_broken_structured_text(tmp_path: Path):
    """The parser used below is a real check: a statement with no right-hand side fails."""
    st = tmp_path / "broken.st"
    st.write_text("FUNCTION f : DINT\nVAR\n    x : LREAL;\nEND_VAR\n    x := ;\nEND_FUNCTION\n")
    assert _blark(st).returncode != 0


@needs_cc
def test_accel_planner_matches_closed_form_pipeline_and_resimulation(accel):
    """1,000 seeded random cases of the declared domain: status 0 in at least 99.9 % of them,
    each certified plan re-simulated exactly (speed reached, no sway, speed within [0, v]),
    equal to Hong's closed form to 1e-9 s where it is valid, and bit-identical to the Python
    evaluation of the instruction list the Structured Text is emitted from."""
    generated, library = accel
    python = load_python(generated.modules["accel"])["crane_plan_accel_core"]
    rng = np.random.default_rng(2026)
    statuses, closed_form_cases = [], 0
    for index in range(1000):
        rope = float(np.exp(rng.uniform(*np.log(RANGES["rope_length"]))))
        speed = float(rng.uniform(*RANGES["max_speed"]))
        amax = float(rng.uniform(*RANGES["max_accel"]))
        plan = library.plan_accel(rope, speed, amax)
        statuses.append(plan.status)
        if index < 300:  # the Python evaluation is slow: a third of the cases
            levels, switches, info = [0.0] * 16, [0.0] * 16, [0.0] * 2
            assert python([rope, speed, amax], levels, switches, info) == plan.status
            assert info == [float(plan.n_arcs), plan.final_time]
            assert levels == list(plan.level) and switches == list(plan.switch_time)
        if plan.status != 0:
            continue
        end, speeds = _propagate(plan.levels, plan.switch_times, rope)
        scale = np.array([speed, amax / GRAVITY, amax / GRAVITY * math.sqrt(GRAVITY / rope)])
        assert np.max(np.abs((end - [speed, 0.0, 0.0]) / scale)) < 1e-9
        assert min(speeds) >= -1e-9 * speed and max(speeds) <= speed * (1 + 1e-9)
        # bang arcs at +-a_max; a zero arc is a cruise on a speed bound (0 or v)
        bang = np.abs(np.abs(plan.levels) - amax) <= 1e-12 * amax
        cruise = plan.levels == 0.0
        assert np.all(bang | cruise)
        for arc in np.flatnonzero(cruise):
            assert min(abs(speeds[arc]), abs(speeds[arc] - speed)) <= 1e-9 * speed
        try:
            closed = analytic_switching(rope_length=rope, max_speed=speed,
                                        max_acceleration=amax, mode="bang-bang")
        except ValidityError:
            continue
        closed_form_cases += 1
        assert abs(plan.final_time - closed.final_time) < 1e-9
    assert statuses.count(0) >= 999, {s: statuses.count(s) for s in set(statuses)}
    assert closed_form_cases >= 500


@needs_cc
def test_accel_planner_matches_the_full_pipeline(accel):
    """Seeded random cases against the certified pipeline (grid, refinement, certificate)."""
    from crane_ocp.problems.acceleration import solve_acceleration

    _, library = accel
    rng = np.random.default_rng(11)
    for _ in range(4):
        rope = float(rng.uniform(*RANGES["rope_length"]))
        speed = float(rng.uniform(*RANGES["max_speed"]))
        amax = float(rng.uniform(*RANGES["max_accel"]))
        plan = library.plan_accel(rope, speed, amax)
        result = solve_acceleration(rope_length=rope, max_speed=speed, max_acceleration=amax,
                                    mode="bang-bang", global_check=True)
        assert plan.status == 0 and result.certified and result.global_check["passed"]
        assert abs(plan.final_time - result.as_dict()["refined"]["final_time_s"]) < 1e-9
        assert abs(plan.final_time - result.global_check["independent_time_s"]) < 1e-9


@needs_cc
def test_status_codes_and_safe_plans(accel):
    """Outside the domain: status 1 and a safe ZV-shaped plan that reaches the speed
    sway-free; NaN, infinite or non-positive input and a NULL out: status 4; the setpoint."""
    generated, library = accel
    high = RANGES["rope_length"][1] * 1.5
    plan = library.plan_accel(high, 2.0, 1.0)
    assert plan.status == 1 and plan.n_arcs > 0
    end, speeds = _propagate(plan.levels, plan.switch_times, high)
    scale = np.array([2.0, 1.0 / GRAVITY, 1.0 / GRAVITY * math.sqrt(GRAVITY / high)])
    assert np.max(np.abs((end - [2.0, 0.0, 0.0]) / scale)) < 1e-9
    assert max(speeds) <= 2.0 * (1 + 1e-12)
    for bad in [(math.nan, 2.0, 1.0), (20.0, math.inf, 1.0), (20.0, 2.0, 0.0), (-1.0, 2, 1)]:
        plan = library.plan_accel(*bad)
        assert plan.status == 4 and plan.n_arcs == 0 and plan.final_time == 0.0
    assert library._accel(20.0, 2.0, 1.0, None) == 4
    plan = library.plan_accel(20.0, 2.0, 1.0)
    assert plan.status == 0
    times = np.concatenate([[0.0], plan.switch_times[:-1]]) + 1e-9
    assert [library.setpoint(plan, t) for t in times] == list(plan.levels)
    assert library.setpoint(plan, -1.0) == 0.0
    assert library.setpoint(plan, plan.final_time) == 0.0
    assert all(code in STATUS for code in range(5))
    # the transfer was not generated in this library: its function says so (empty plan)
    assert library.plan_transfer(20.0, 30.0, 2.0, 1.0).status == 1


@needs_cc
def test_generated_c_is_plain_c99(accel):
    """No allocation, no mutable global, only <math.h>; compiles warning-free (checked by
    build) with -std=c99 -pedantic."""
    generated, _ = accel
    source = (generated.directory / "crane_planner.c").read_text()
    assert not re.search(r"\b(malloc|calloc|realloc|free|printf|M_PI)\b", source)
    includes = re.findall(r"#include\s*[<\"]([^>\"]+)[>\"]", source)
    assert includes == ["math.h", "crane_planner.h"]
    for line in source.splitlines():  # file-scope data is const
        if re.match(r"^(static\s+)?(double|int)\s+\w+\s*(\[|=|;)", line):
            pytest.fail(f"mutable global: {line}")
    readme = (generated.directory / "README.md").read_text()
    assert "Status codes" in readme and "Declared domain" in readme and "cc -std=c99" in readme


def _shape(line: str) -> str:
    """A line with its numbers and (lower-case) names abstracted: keywords and the standard
    functions of the generated ST are upper case."""
    line = re.sub(r"\d+(\.\d+)?([eE][-+]?\d+)?", "0", line.strip()).replace("(-0)", "0")
    if line.startswith("(*"):
        return "(* comment *)"
    return re.sub(r"\b[a-z_][a-z0-9_]*\b", "x", line)


@needs_cc
def test_blark_parses_the_structured_text(accel):
    """blark parses the generated ST: every function but the long straight-line ones (KKT,
    terminal conditions, switching function) and the Newton iterations and solvers of all
    but the smallest system, whose lines all have the shape (numbers and names abstracted) of
    a parsed line or of a line of a parsed sample function that holds one line of each shape
    (blark parses tens of lines a second: the whole file would take minutes)."""
    generated, _ = accel
    blocks = (generated.directory / "crane_planner.st").read_text().split("\n\n")
    sequences = generated.maps["accel"].sequences
    smallest = min(range(len(sequences)),
                   key=lambda i: len(sequences[i].levels) + sequences[i].conditions)
    size = len(sequences[smallest].levels) + sequences[smallest].conditions
    straight = re.compile(r"FUNCTION crane_accel_(kkt|ends|switching)_\d+")
    control = re.compile(r"FUNCTION crane_accel_(newton|solve)_(\d+)")
    parsed, skipped = [], []
    for block in blocks:
        match = control.search(block)
        keep = not straight.search(block) and not (
            match and int(match.group(2)) != (smallest if match.group(1) == "newton" else size))
        if keep and "CASE index OF" in block:  # a constant table: its first entries only
            lines = block.splitlines()
            first = lines.index("CASE index OF")
            end = lines.index("END_CASE;")
            skipped.append("\n".join(lines[first + 6:end]))
            block = "\n".join(lines[:first + 6] + lines[end:])
        (parsed if keep else skipped).append(block)
    simple = {_shape(line) for block in skipped for line in block.splitlines()
              if line.strip().endswith(";") and ":=" in line
              and not re.match(r"\s*(VAR|END_|RETURN|EXIT|\d+:)", line)}
    openers = {_shape(line) for block in skipped for line in block.splitlines()
               if re.match(r"\s*(IF .* THEN|FOR .* DO)$", line)}
    closing = {"IF": "END_IF;", "FOR": "END_FOR;"}
    wrapped = [f"{line}\n    x := 0;\n{closing[line.split()[0]]}" for line in sorted(openers)]
    sample = ["FUNCTION x : DINT", "VAR", "    x : DINT;", "END_VAR", *sorted(simple), *wrapped,
              "END_FUNCTION"]
    path = generated.directory / "parsed_subset.st"
    path.write_text("\n\n".join([*parsed, "\n".join(sample)]))
    result = _blark(path)
    assert result.returncode == 0, result.stderr[-2000:]
    known = {_shape(line) for block in parsed for line in block.splitlines()} | simple | openers
    header = re.compile(r"^(FUNCTION|VAR|END_VAR|x : )")
    for block in skipped:
        unknown = {_shape(line) for line in block.splitlines()} - known
        assert all(header.match(line) for line in unknown), sorted(unknown)[:5]


@pytest.fixture(scope="module")
def transfer(tmp_path_factory: pytest.TempPathFactory):
    """The generated transfer planner for its default (narrow) domain, compiled."""
    if CC is None:
        pytest.skip("no C compiler ('cc') on the PATH")
    generated = generate("transfer", tmp_path_factory.mktemp("transfer"))
    return generated, build(generated)


def _propagate_transfer(levels: np.ndarray, ends: np.ndarray, rope_length: float,
                        start: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """[position, speed, sway angle, sway rate] after the arcs from ``start`` and the speed
    at every arc end: the test's matrix exponential of the linear model with the input as a
    state."""
    w2 = GRAVITY / rope_length
    a = np.zeros((5, 5))
    a[0, 1], a[1, 4], a[2, 3], a[3, 2], a[3, 4] = 1.0, 1.0, 1.0, -w2, -1.0 / rope_length
    state = np.append(np.asarray(start, dtype=float), 0.0)
    speeds, begin = [], 0.0
    for level, end in zip(levels, ends, strict=True):
        state[4] = level
        state = _expm(a * (end - begin)) @ state
        speeds.append(state[1])
        begin = end
    return state[:4], speeds


@needs_cc
def test_transfer_planner_in_its_domain(transfer):
    """200 seeded random cases of the transfer's declared domain (from rest): status 0 in at
    least 199, every certified plan re-simulated exactly (target reached at rest, no sway,
    |speed| <= v), bit-identical to the Python evaluation on 20, and equal to the Python
    planner's cold certified plan (the full pipeline) on 3 to 1e-9 s. A swinging or moving
    start is outside the domain: status 1 and a safe plan that, from rest, reaches the target
    sway-free; NaN is invalid (status 4)."""
    from crane_ocp.planner import TransferPlanner

    generated, library = transfer
    ranges = generated.ranges["transfer"]
    python = load_python(generated.modules["transfer"])["crane_plan_transfer_core"]
    rng = np.random.default_rng(99)
    limit = math.radians(SWAY_LIMIT_DEG)
    statuses = []
    for index in range(200):
        rope, distance, speed, amax = (float(rng.uniform(*ranges[name])) for name in
                                       ("rope_length", "distance", "max_speed", "max_accel"))
        w = math.sqrt(GRAVITY / rope)
        start = [0.0, 0.0, float(rng.uniform(-limit, limit)),
                 float(rng.uniform(-limit, limit)) * w]
        plan = library.plan_transfer(rope, distance, speed, amax, start)
        statuses.append(plan.status)
        if index < 20:
            levels, switches, info = [0.0] * 16, [0.0] * 16, [0.0] * 2
            code = python([rope, distance, speed, amax, *start], levels, switches, info)
            assert code == plan.status and info == [float(plan.n_arcs), plan.final_time]
            assert levels == list(plan.level) and switches == list(plan.switch_time)
        if index < 3:
            cold = TransferPlanner(rope, speed, amax).plan(start, distance)
            assert cold.certified and abs(cold.final_time - plan.final_time) < 1e-9
        if plan.status != 0:
            continue
        end, speeds = _propagate_transfer(plan.levels, plan.switch_times, rope, np.array(start))
        scale = np.array([speed**2 / amax, speed, amax / GRAVITY, amax / GRAVITY * w])
        assert np.max(np.abs((end - [distance, 0.0, 0.0, 0.0]) / scale)) < 1e-9
        assert max(abs(v) for v in speeds) <= speed * (1 + 1e-9)
    assert statuses.count(0) >= 199, {s: statuses.count(s) for s in set(statuses)}
    moving = library.plan_transfer(20.0, 50.0, 3.0, 1.0, [0.0, 0.5, 0.0, 0.0])
    assert moving.status == 1 and moving.n_arcs > 0
    swinging = library.plan_transfer(20.0, 50.0, 3.0, 1.0, [0.0, 0.0, 0.01, 0.0])
    assert swinging.status == (0 if SWAY_LIMIT_DEG else 1)
    wide = library.plan_transfer(20.0, 80.0, 3.0, 1.0)   # outside the distance range
    end, speeds = _propagate_transfer(wide.levels, wide.switch_times, 20.0, np.zeros(4))
    assert wide.status == 1 and np.max(np.abs(end - [80.0, 0.0, 0.0, 0.0])) < 1e-9
    assert max(abs(v) for v in speeds) <= 3.0 * (1 + 1e-12)
    assert library.plan_transfer(20.0, math.nan, 3.0, 1.0).status == 4
    assert library.plan_transfer(20.0, 50.0, 3.0, 1.0, None).status == 0


def test_bad_input_is_refused_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture):
    """A bad range or problem: exit 2 naming the option; the API raises naming the range."""
    code = main(["codegen", "--problem", "accel", "--out", str(tmp_path / "x"),
                 "--rope-length-range", "30", "10"])
    assert code == 2 and "--rope-length-range" in capsys.readouterr().err
    code = main(["codegen", "--problem", "accel", "--out", str(tmp_path / "x"),
                 "--max-accel-range", "nan", "1"])
    assert code == 2 and "--max-accel-range" in capsys.readouterr().err
    with pytest.raises(InvalidParameterError, match="problem"):
        generate("crane", tmp_path)
    assert not (tmp_path / "x").exists()


@needs_cc
def test_cli_generates_compiles_and_plans(tmp_path: Path, capsys: pytest.CaptureFixture):
    """``crane-ocp codegen --compile`` on a small domain writes the four files and plans the
    domain's middle with status 0."""
    out = tmp_path / "gen"
    code = main(["codegen", "--problem", "accel", "--out", str(out), "--rope-length-range",
                 "15", "25", "--max-speed-range", "2", "3", "--max-accel-range", "0.8", "1.2",
                 "--compile"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "status 0" in printed
    assert {p.name for p in out.iterdir()} >= {"crane_planner.h", "crane_planner.c",
                                                "crane_planner.st", "README.md"}
