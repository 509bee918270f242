"""``crane-ocp report --quick``: the tables agree with the API and every figure exists."""

from __future__ import annotations

import json
import math
import re

import pytest

from crane_ocp.baselines import BASELINES
from crane_ocp.cli.main import main
from crane_ocp.patterns import DoubleStage, bang_bang_angles, bang_off_bang_angles
from crane_ocp.problems.crane3d import TIME_TOLERANCE, VARIANTS, compare_crane3d
from crane_ocp.problems.transfer import solve_transfer
from crane_ocp.studies.ban_simulation import simulate_ban
from crane_ocp.table1 import table1_rows

ANGLES = {"bang-bang": bang_bang_angles, "bang-off-bang": bang_off_bang_angles}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(["report", "--quick", "--out", str(out)])
    text = (out / "report.md").read_text()
    data = json.loads((out / "report.json").read_text())
    return code, out, text, data


def test_report_runs_and_every_figure_exists(report):
    code, out, text, data = report
    assert code == 0
    assert data["failures"] == []
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(figures) >= 2
    for name in figures:
        assert (out / name).stat().st_size > 5_000, name


def test_table1_section_matches_the_api(report):
    _, _, text, data = report
    rows = table1_rows()
    assert len(data["table1"]) == len(rows)
    for entry, row in zip(data["table1"], rows, strict=True):
        assert entry["pattern"] == row.pattern
        assert entry["paper_time_s"] == row.paper_time_s
        assert entry["time_s"] == pytest.approx(row.time_s, abs=1e-12)
        assert entry["residual_sway_deg"] == pytest.approx(row.residual_sway_deg, abs=1e-12)
        if row.pattern in ANGLES:
            xi, eta = ANGLES[row.pattern](rope_length=row.rope_length_m, max_speed=3.0,
                                          max_acceleration=1.0)
            w = math.sqrt(9.81 / row.rope_length_m)
            assert entry["refined_time_s"] == pytest.approx((2 * xi + eta) / w, abs=1e-9)
            assert f"{entry['refined_time_s']:.6f}" in text
        if row.remark:
            assert row.remark in text


def test_angle_section_matches_closed_forms(report):
    _, _, _, data = report
    for mode, curve in data["angles"]["curves"].items():
        for rope, xi, eta, xi_num in zip(curve["rope_length_m"], curve["xi_closed_form_rad"],
                                         curve["eta_closed_form_rad"], curve["xi_refined_rad"],
                                         strict=True):
            ref = ANGLES[mode](rope_length=rope, max_speed=3.0, max_acceleration=1.0)
            assert (xi, eta) == pytest.approx(ref, abs=1e-14)
            assert xi_num == pytest.approx(xi, abs=1e-9)
    errors = data["angles"]["convergence"]["grid_final_time_error_s"]
    assert errors == sorted(errors, reverse=True)


def test_new_sections_and_their_figures(report):
    _, out, text, data = report
    for heading in ("## 3. Transfers", "### Accelerating while hoisting 20 m -> 7 m",
                    "### Transfer while hoisting 20 m -> 7 m",
                    "## 4. The 3D crane of Ban et al. (2005)",
                    "### Fig. 3 and Fig. 4: raw and limited voltages",
                    "### Time-optimal 3D transfers: three variants",
                    "### Link to Hong's acceleration problem"):
        assert heading in text
    referenced = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text))
    assert {"transfer_l20m.png", "transfer_l7m.png", "sensitivity_l20m.png",
            "sensitivity_l7m.png", "ban_fig3_fig4.png", "ban_lyapunov.png",
            "crane3d_transfer.png"} <= referenced  # each checked on disk above
    # The quick report skips the transfer while hoisting, and says so.
    assert data["transfers"]["hoisting_transfer"] is None
    assert "Skipped in quick mode" in text
    problems = {row["problem"] for row in data["solver"]}
    n_transfer, n_3d = data["transfers"]["intervals"], data["crane3d"]["intervals"]
    assert {f"transfer grid N={n_transfer}", f"robust transfer grid N={n_transfer}",
            f"3D unconstrained minimum time N={n_3d}",
            f"3D lyapunov-consistent minimum time N={n_3d}"} <= problems


def test_transfer_section_matches_the_api(report):
    _, _, text, data = report
    section = data["transfers"]
    rows = {(row["rope_length_m"], row["move"]): row for row in section["table"]}
    assert set(rows) == {(rope, move) for rope in (20.0, 7.0)
                         for move in ("optimum", "robust", *BASELINES)}
    result = solve_transfer(distance=section["distance_m"], rope_length=20.0, max_speed=3.0,
                            max_acceleration=1.0, intervals=section["intervals"],
                            nonlinear=False)
    optimum = rows[(20.0, "optimum")]
    assert optimum["time_s"] == pytest.approx(result.final_time, abs=1e-9)
    assert f"optimum {result.final_time:.4f} s" in text
    for name in ("hong-bang-bang", "unshaped", "zvd"):
        baseline = result.baseline(name)
        row = rows[(20.0, name)]
        assert row["time_s"] == pytest.approx(baseline.total_time, abs=1e-12)
        assert row["penalty_percent"] == pytest.approx(
            baseline.penalty_percent(result.final_time), abs=1e-6)
        assert row["residual_sway_deg"] == pytest.approx(math.degrees(baseline.residual_sway),
                                                         abs=1e-12)
    # The robust variant is slower and, over +-30 % rope error, sways less than the optimum.
    robust = rows[(20.0, "robust")]
    assert robust["penalty_percent"] > 0
    assert robust["worst_sway_30_percent_deg"] < optimum["worst_sway_30_percent_deg"]
    curves = section["sensitivity"]["20"]
    assert {"optimum", "robust", "zvd"} <= set(curves)
    design = curves["optimum"]["rope_lengths_m"].index(pytest.approx(20.0))
    assert curves["optimum"]["residual_sway_deg"][design] < 1e-6


def test_hoisting_rows_match_the_double_stage(report):
    _, _, text, data = report
    optimum, double = data["transfers"]["hoisting_acceleration_table"]
    pattern = DoubleStage(initial_rope_length=20.0, final_rope_length=7.0, hoist_speed=1.0,
                          max_speed=3.0, max_acceleration=1.0)
    assert double["time_s"] == pytest.approx(pattern.acceleration_time, abs=1e-12)
    assert double["sway_model25_deg"] == pytest.approx(
        pattern.residual_sway("linear").residual_amplitude_deg, abs=1e-9)
    assert optimum["time_s"] < double["time_s"]
    assert optimum["sway_model25_deg"] < 1e-6
    assert f"{double['time_s']:.4f} s" in text


def test_crane3d_section_matches_the_api(report):
    _, _, text, data = report
    section = data["crane3d"]
    ban = simulate_ban()
    assert section["ban"]["claims"] == ban.claims
    assert all(ban.claims.values())
    fig3, fig4 = section["ban_table"]
    assert fig3["max_final_speed_m_s"] == pytest.approx(ban.unconstrained.max_final_speed,
                                                        abs=1e-12)
    assert fig4["max_swing_deg"] == pytest.approx(math.degrees(ban.constrained.max_swing),
                                                  abs=1e-12)
    assert f"{fig4['max_swing_deg']:.4f}" in text
    first = [row for row in section["table"] if row["move"] == "(0, 0, 20) -> (20, 10, 12)"]
    assert [row["variant"] for row in first] == list(VARIANTS)
    # The unconstrained grid problem has local optima a few 1e-5 s apart; compare() re-solves
    # it from the braking variant when that is faster, so ask compare() for the reference (the
    # minimum times do not depend on the effort solves, skipped here for speed).
    again = compare_crane3d(start=(0, 0, 20), target=(20, 10, 12),
                            variants=("lyapunov-braking",), intervals=section["intervals"],
                            minimise_effort=False)
    reference = first[0]["time_s"]
    assert reference == pytest.approx(again.reference.final_time, abs=1e-9)
    assert first[1]["time_s"] == pytest.approx(again.result("lyapunov-braking").final_time,
                                               abs=1e-9)
    assert f"- {first[0]['move']}: unconstrained {reference:.6f} s" in text
    for row in first[1:]:
        assert row["time_cost_s"] == pytest.approx(row["time_s"] - reference, abs=1e-12)
        assert row["time_cost_s"] >= -TIME_TOLERANCE * reference
        assert row["lyapunov_max_violation"] < 1e-8
    for link in section["link"]:
        xi, eta = ANGLES[link["mode"]](rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
        hong = (2 * xi + eta) / math.sqrt(9.81 / 20.0)
        assert link["hong_time_s"] == pytest.approx(hong, abs=1e-12)
        assert link["refined_time_s"] == pytest.approx(hong, abs=1e-7)


def test_headline_is_written_into_a_readme(report, tmp_path):
    from crane_ocp.report import headline, update_readme

    _, _, _, data = report
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- headline:start -->\nold\n<!-- headline:end -->\noutro\n")
    update_readme(readme, data, "docs/")
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("outro\n")
    assert "old" not in text
    assert headline(data, "docs/") in text
    bang_bang = next(e for e in data["table1"] if e["pattern"] == "bang-bang")
    assert f"{bang_bang['refined_time_s']:.6f}" in text
    assert "docs/switching_angles.png" in text
    readme.write_text("no markers\n")
    with pytest.raises(Exception, match="headline"):
        update_readme(readme, data, "docs/")


def test_bad_output_places_are_rejected_before_the_run(monkeypatch, tmp_path, capsys):
    import crane_ocp.report as report_module

    def no_run(*args, **kwargs):
        raise AssertionError("the report ran for invalid input")

    # The subcommand imports write_report when it runs (matplotlib loads only then).
    monkeypatch.setattr(report_module, "write_report", no_run)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    with pytest.raises(SystemExit) as info:
        main(["report", "--quick", "--out", str(a_file)])
    assert info.value.code == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert main(["report", "--quick", "--out", str(tmp_path / "r"),
                 "--readme", str(tmp_path / "missing.md")]) == 2
    assert "readme" in capsys.readouterr().err
    assert main(["report", "--quick", "--out", str(tmp_path / "r"), "--readme", str(a_file)]) == 2
    assert "headline:start" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sweep", "--rope-lengths", "5,7", "--out", str(a_file)])
    assert "exists and is not a folder" in capsys.readouterr().err


def test_every_registered_section_is_numbered_in_order(report):
    from crane_ocp.report import SECTIONS

    _, _, text, data = report
    headings = re.findall(r"^## (\d+)\. (.+)$", text, flags=re.M)
    assert headings == [(str(i), s.title) for i, s in enumerate(SECTIONS, 1)]
    assert re.findall(r"^## (?!\d+\. )", text, flags=re.M) == []  # no unnumbered section
    for section in SECTIONS:  # each section's data is in report.json under its key
        value = data
        for name in section.key.split("."):
            value = value[name]
        assert value is not None, section.key


def test_write_report_numbers_and_files_the_sections_it_is_given(tmp_path):
    from crane_ocp.report import Part, Section, write_report

    def compute(value):
        def run_section(run):
            assert run.out == tmp_path and run.quick and run.intervals == 60
            return Part({"value": value}, facts={"text": f"body {value}\n"})
        return run_section

    sections = [Section(f"Title {k}", key, compute(k), lambda part, run: part.facts["text"])
                for k, key in ((1, "first"), (2, "nested.a"), (3, "nested.b"))]
    result = write_report(tmp_path, quick=True, progress=None, sections=sections)
    text = result.path.read_text()
    assert re.findall(r"^## .*$", text, flags=re.M) == ["## 1. Title 1", "## 2. Title 2",
                                                       "## 3. Title 3"]
    assert "## 2. Title 2\nbody 2\n" in text
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["first"] == {"value": 1}
    assert data["nested"] == {"a": {"value": 2}, "b": {"value": 3}}
    assert data["quick"] is True and data["failures"] == [] and result.figures == ()
