"""``crane-ocp report --quick``: the tables agree with the API and every figure exists."""

from __future__ import annotations

import json
import math
import re

import pytest

from crane_ocp.cli.main import main
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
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
