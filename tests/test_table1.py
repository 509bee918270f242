"""Table 1 rows, the ``crane-ocp table1`` command and the pattern figures."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from crane_ocp.cli.main import main
from crane_ocp.errors import InvalidParameterError
from crane_ocp.patterns import BangBang, BangOffBang, DoubleStage, SteppedSecond
from crane_ocp.plots.patterns import phase_plane_figure, velocity_patterns_figure
from crane_ocp.simulate import PiecewiseConstant
from crane_ocp.table1 import PAPER_TABLE1, format_table1, table1_json, table1_rows

ROOT = Path(__file__).resolve().parents[1]
PATTERNS = {"trapezoidal", "stepped-1", "stepped-2", "bang-bang", "bang-off-bang", "double-stage"}
REQUIRED_KEYS = {"pattern", "rope_length_m", "paper_time_s", "time_s", "residual_sway_deg",
                 "residual_sway_nonlinear_deg", "remark"}
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def rows():
    return table1_rows()


def test_every_row_of_the_paper_is_present_once_per_reading(rows):
    keys = [(r.pattern, r.rope_length_m, r.reading) for r in rows]
    assert len(keys) == len(set(keys)) == 12
    assert {(r.pattern, r.rope_length_m) for r in rows} == set(PAPER_TABLE1)
    readings = {r.reading for r in rows if r.pattern == "double-stage"}
    assert readings == {"table1", "self-consistent"}
    double = [r for r in rows if r.pattern == "double-stage"]
    assert all(r.rope_length_end_m == 7.0 for r in double)


def test_rows_agree_with_the_paper_where_the_formula_reproduces_it(rows):
    for row in rows:
        assert row.paper_time_s == PAPER_TABLE1[(row.pattern, row.rope_length_m)]
        reproduces = row.reading != "self-consistent"
        assert (abs(row.time_s - row.paper_time_s) < 1e-3) == reproduces, row
        assert row.agrees_with_paper == reproduces
        assert row.final_speed_m_s == pytest.approx(3.0, rel=1e-12)


def test_rows_say_in_words_when_not_sway_free_or_disagreeing(rows):
    for row in rows:
        if not row.sway_free or not row.agrees_with_paper:
            assert row.remark, row
        if row.pattern == "stepped-2":
            assert not row.sway_free and "not sway-free" in row.remark
            assert row.residual_sway_deg > 3.0
        if row.pattern in {"trapezoidal", "stepped-1", "bang-bang", "bang-off-bang"}:
            assert row.sway_free and row.residual_sway_deg < 1e-10
            assert 0.0 < row.residual_sway_nonlinear_deg < 0.1
    double = {r.reading: r for r in rows if r.pattern == "double-stage"}
    for row in double.values():
        assert row.residual_sway_approximate_deg < 1e-10
        assert row.residual_sway_deg > 0.1 and "(25)" in row.remark
        assert row.residual_sway_after_hoist_deg > 0.0
    assert "disagrees" in double["self-consistent"].remark


def test_residual_sway_in_rows_is_the_patterns_own_measurement(rows):
    bang = next(r for r in rows if r.pattern == "bang-bang" and r.rope_length_m == 7.0)
    pattern = BangBang(rope_length=7.0, max_speed=3.0, max_acceleration=1.0)
    measured = pattern.residual_sway("nonlinear").residual_amplitude
    assert bang.residual_sway_nonlinear_deg == pytest.approx(math.degrees(measured), rel=1e-12)


def test_json_is_serialisable_and_human_table_lists_every_row(rows):
    text = json.dumps(table1_json(rows))
    data = json.loads(text)
    assert len(data["rows"]) == 12
    table = format_table1(rows)
    for name in PATTERNS:
        assert name in table
    assert "Notes:" in table and "self-consistent" in table


def test_cli_json_keys_and_exit_code(capsys):
    assert main(["table1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {row["pattern"] for row in data["rows"]} == PATTERNS
    for row in data["rows"]:
        assert set(row) >= REQUIRED_KEYS
        assert isinstance(row["time_s"], float) and isinstance(row["residual_sway_deg"], float)
    double = [row for row in data["rows"] if row["pattern"] == "double-stage"]
    assert all(row["rope_length_end_m"] == 7.0 and row["reading"] for row in double)


def test_cli_human_table(capsys):
    assert main(["table1"]) == 0
    out = capsys.readouterr().out
    assert "Table 1" in out and "bang-off-bang" in out and "not sway-free" in out


def test_cli_plot_writes_a_png_and_keeps_json_on_stdout(tmp_path, capsys):
    target = tmp_path / "patterns.png"
    assert main(["table1", "--json", "--plot", str(target)]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert str(target) in captured.err
    assert target.read_bytes()[:8] == PNG


def test_python_dash_m_runs_the_command():
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run([sys.executable, "-m", "crane_ocp", "table1", "--json"], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert len(json.loads(done.stdout)["rows"]) == 12


def test_phase_plane_of_a_pattern_and_of_a_bare_profile(tmp_path):
    target = tmp_path / "phase.png"
    figure = phase_plane_figure(
        BangBang(rope_length=20.0, max_speed=3.0, max_acceleration=1.0), path=target)
    assert isinstance(figure, Figure) and target.read_bytes()[:8] == PNG
    axis = figure.axes[0]
    # Arc centres phi_c = -u/g are marked (deg) at +-a/g.
    crosses = [line for line in axis.lines if line.get_marker() == "x"]
    centres = sorted(float(line.get_xdata()[0]) for line in crosses)
    assert centres == pytest.approx([-math.degrees(1 / 9.81), math.degrees(1 / 9.81)])
    profile = PiecewiseConstant([1.0, 2.0], [0.5, -0.5])
    assert isinstance(phase_plane_figure(profile, rope_length=10.0), Figure)
    import matplotlib.pyplot as plt

    _, axes = plt.subplots(1, 2)
    off = BangOffBang(rope_length=7.0, max_speed=3.0, max_acceleration=1.0)
    assert phase_plane_figure(off, ax=axes[1]) is axes[1].figure
    with pytest.raises(InvalidParameterError):
        phase_plane_figure(profile)
    hoisting = DoubleStage(initial_rope_length=20.0, final_rope_length=7.0, hoist_speed=1.0,
                           max_speed=3.0, max_acceleration=1.0)
    with pytest.raises(InvalidParameterError):
        phase_plane_figure(hoisting)  # type: ignore[arg-type]
    plt.close("all")


def test_velocity_patterns_figure_of_chosen_patterns(tmp_path):
    chosen = [SteppedSecond(rope_length=20.0, max_speed=3.0, max_acceleration=1.0),
              BangBang(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)]
    target = tmp_path / "two.png"
    figure = velocity_patterns_figure(chosen, path=target)
    assert len(figure.axes) == 2 and target.read_bytes()[:8] == PNG
    with pytest.raises(InvalidParameterError):
        velocity_patterns_figure([])
