"""Hong's acceleration problem: refined optimum against the closed forms (20)-(24)."""

from __future__ import annotations

import json
import math

import pytest

from crane_ocp.cli.main import main
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.problems.acceleration import AccelerationSolver, solve_acceleration

# (rope length m, max speed m/s, max acceleration m/s^2), all inside assumption (iii)
# a_max >= vmax w / (2 pi) with margin, from short lab ropes to long container-crane ropes.
CASES = [(20.0, 3.0, 1.0), (7.0, 3.0, 1.0), (3.0, 1.0, 0.8), (35.0, 2.5, 0.6),
         (12.0, 4.0, 2.0), (1.5, 0.5, 0.3)]


@pytest.mark.parametrize("mode", ["bang-bang", "bang-off-bang"])
def test_refined_solution_equals_closed_form_over_a_sweep(mode):
    solver = AccelerationSolver(mode=mode, intervals=80)
    angles = bang_bang_angles if mode == "bang-bang" else bang_off_bang_angles
    for rope, speed, accel in CASES:
        res = solver.solve(rope_length=rope, max_speed=speed, max_acceleration=accel)
        assert res.success, (rope, res.status)
        xi, eta = angles(rope_length=rope, max_speed=speed, max_acceleration=accel)
        w = math.sqrt(9.81 / rope)
        # Independent reference: the closed form, switch times xi/w and (xi + eta)/w.
        assert res.refined.sequence == "+ - +"
        assert abs(res.refined.final_time - (2 * xi + eta) / w) < 1e-9
        assert abs(res.refined.switch_times[0] - xi / w) < 1e-9
        assert abs(res.refined.switch_times[1] - (xi + eta) / w) < 1e-9
        assert res.refinement.certificate.passed(terminal=1e-10, switching=1e-6)
        # The grid solution is within its resolution of the optimum.
        assert abs(res.grid.final_time - (2 * xi + eta) / w) < res.grid.final_time / 80


def test_outside_validity_the_solver_reports_more_switches():
    res = solve_acceleration(rope_length=20.0, max_speed=3.0, max_acceleration=0.2)
    assert res.analytic is None
    assert "assumption (iii)" in res.analytic_reason
    assert res.success
    assert len(res.refined.switch_times) > 2
    assert res.refined.xi is None
    assert res.refinement.certificate.terminal_error < 1e-9
    # Speed monotone limits: the acceleration can never beat vmax / a_max.
    assert res.refined.final_time > 3.0 / 0.2


def test_cli_accel_json(capsys):
    code = main(["accel", "--rope-length", "7", "--mode", "bang-off-bang", "--intervals", "50",
                 "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("mode", "success", "status", "analytic", "grid", "refined"):
        assert key in data
    for part in ("grid", "refined"):
        for key in ("final_time_s", "switch_times_s", "xi_rad", "eta_rad", "iterations",
                    "solve_time_s"):
            assert key in data[part]
    assert data["success"] is True
    assert abs(data["refined"]["final_time_s"] - data["analytic"]["final_time_s"]) < 1e-9


def test_cli_accel_plot_and_text(tmp_path, capsys):
    out = tmp_path / "accel.png"
    assert main(["accel", "--intervals", "40", "--plot", str(out)]) == 0
    text = capsys.readouterr().out
    assert "analytic" in text and "refined" in text and "certificate" in text
    assert out.stat().st_size > 10_000


def test_cli_accel_rejects_bad_input_and_failed_solves(capsys):
    assert main(["accel", "--rope-length", "-2"]) == 2
    assert "rope_length" in capsys.readouterr().err
    assert main(["accel", "--max-accel", "0"]) == 2
    assert "max_acceleration" in capsys.readouterr().err
    assert main(["accel", "--max-speed", "nan"]) == 2
    assert main(["accel", "--max-iterations", "2"]) == 1
    assert "solver failed" in capsys.readouterr().err


def test_cli_checks_the_figure_path_and_the_grid_before_solving(capsys, tmp_path):
    """Exit 2 with the rule, before any solve: a suffix that is no figure format, a folder,
    and a grid too coarse for the pendulum (N >= 8 (vmax / a_max) / period = 8 * 3 / 8.97)."""
    base = ["accel", "--rope-length", "20", "--max-speed", "3", "--max-accel", "1"]
    with pytest.raises(SystemExit) as info:
        main([*base, "--plot", str(tmp_path / "figure.txt")])
    assert info.value.code == 2
    assert "the suffix must name a figure format" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*base, "--plot", str(tmp_path)])
    assert "is a folder" in capsys.readouterr().err
    assert main([*base, "--intervals", "2"]) == 2
    assert "intervals = 2: must be >= 3" in capsys.readouterr().err
    capsys.readouterr()
    main([*base, "--intervals", "3", "--json"])  # at the rule's boundary: it solves
    assert json.loads(capsys.readouterr().out)["grid"]["iterations"] > 0
