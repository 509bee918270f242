"""Double pendulum of a heavy hook: model, time-optimal transfer, baselines, CLI."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

from crane_ocp import (
    InvalidParameterError,
    PiecewiseConstant,
    simulate,
    solve_transfer,
)
from crane_ocp.cli.main import main
from crane_ocp.models import double_pendulum, natural_frequencies
from crane_ocp.problems.double_pendulum import (
    DoublePendulumSpec,
    double_pendulum_sway,
    propagate_double_pendulum,
    solve_double_pendulum,
)

G = 9.81
EXAMPLE = {"distance": 30.0, "rope_length": 10.0, "rigging_length": 5.0, "mass_ratio": 4.0,
           "max_speed": 2.0, "max_acceleration": 1.0}


def closed_form_frequencies(l1: float, l2: float, r: float, g: float = G) -> tuple[float, float]:
    """Roots of l1 l2 w^4 - (1 + r) g (l1 + l2) w^2 + (1 + r) g^2 = 0 (textbook)."""
    s = math.sqrt((l1 + l2) ** 2 - 4.0 * l1 * l2 / (1.0 + r))
    return tuple(math.sqrt((1.0 + r) * g * ((l1 + l2) + sign * s) / (2.0 * l1 * l2))
                 for sign in (-1.0, 1.0))


@pytest.mark.parametrize("l1, l2, r", [(10.0, 5.0, 4.0), (20.0, 1.0, 0.3), (3.0, 8.0, 50.0)])
def test_natural_frequencies_match_the_characteristic_equation(l1, l2, r):
    found = natural_frequencies(l1, l2, r, G)
    expected = closed_form_frequencies(l1, l2, r)
    # eigenvalues of a 6x6 state matrix against a closed form: rounding only
    np.testing.assert_allclose(found, expected, rtol=1e-12)


def _textbook_accelerations(x: np.ndarray, u: float, l1: float, l2: float, r: float):
    """Hand-written equations of the double pendulum on an accelerating trolley."""
    t1, w1, t2, w2 = x[2], x[3], x[4], x[5]
    d = t1 - t2
    mass = np.array([[(1 + r) * l1, r * l2 * math.cos(d)], [l1 * math.cos(d), l2]])
    rhs = np.array([-r * l2 * w2**2 * math.sin(d) - (1 + r) * G * math.sin(t1)
                    - (1 + r) * u * math.cos(t1),
                    l1 * w1**2 * math.sin(d) - G * math.sin(t2) - u * math.cos(t2)])
    return np.linalg.solve(mass, rhs)


def test_lagrange_derivation_matches_the_textbook_equations():
    model = double_pendulum()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = np.concatenate([[0.0, 1.0], rng.uniform(-0.8, 0.8, 4)])
        u, l1, l2, r = (rng.uniform(-1, 1), rng.uniform(2, 20), rng.uniform(1, 8),
                        rng.uniform(0.2, 9))
        xdot = model.evaluate(x, [u], [l1, l2, r, G])
        np.testing.assert_allclose(xdot[[3, 5]], _textbook_accelerations(x, u, l1, l2, r),
                                   rtol=1e-12, atol=1e-12)


def test_linearisation_is_the_jacobian_of_the_nonlinear_model_at_rest():
    nonlinear, linear = double_pendulum(), double_pendulum(linear=True)
    assert linear.is_linear and not nonlinear.is_linear
    p = [10.0, 5.0, 4.0, G]
    zero = np.zeros(6)

    def jacobians(model):
        f = ca.Function("j", [model.x, model.u, model.p],
                        [ca.jacobian(model.rhs, model.x), ca.jacobian(model.rhs, model.u)])
        return [np.asarray(m, dtype=float) for m in f(zero, [0.0], p)]

    for a, b in zip(jacobians(nonlinear), jacobians(linear), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)


def test_modal_propagation_matches_cvodes_on_the_linear_model():
    spec = DoublePendulumSpec(**EXAMPLE)
    profile = PiecewiseConstant([2.0, 3.1, 1.7, 2.0], [1.0, 0.0, -0.4, -0.6])
    model = double_pendulum(linear=True)
    ours = propagate_double_pendulum(profile, spec)
    cvodes = simulate(model, profile, np.zeros(6), model.parameter_values(spec.parameters),
                      points_per_arc=2, abstol=1e-13, reltol=1e-13).final_state
    # CVODES at 1e-13 local tolerance accumulates ~1e-10 over 8.8 s; the closed form is exact
    np.testing.assert_allclose(ours, cvodes, rtol=1e-8, atol=1e-9)


@pytest.fixture(scope="module")
def example():
    return solve_double_pendulum(DoublePendulumSpec(**EXAMPLE))


def test_example_transfer_is_sway_free_on_both_angles_and_certified(example):
    assert example.success and example.certified
    # exact modal propagation, independent of the engine: both modes at rest
    assert math.degrees(example.linear.hook) < 1e-6
    assert math.degrees(example.linear.payload) < 1e-6
    assert example.terminal_error < 1e-8
    # the nonlinear model is measured, not assumed: small but not zero
    assert 0.0 < math.degrees(example.nonlinear.payload) < 1.0
    # no faster than the trolley alone; every sway-free recipe is slower
    assert example.final_time >= 17.0 - 1e-9
    two = example.baselines["zv-two-mode"]
    assert two.total_time == pytest.approx(17.0 + sum(math.pi / w for w in
                                                      example.spec.frequencies), abs=1e-9)
    assert math.degrees(two.linear.largest) < 1e-9
    for name in ("zv-two-mode", "zv-single-mode", "hong-bang-bang"):
        assert example.baselines[name].total_time > example.final_time
    # the recipes that ignore the hook leave the payload swinging
    assert math.degrees(example.baselines["zv-single-mode"].linear.payload) > 1e-3


def test_sway_measure_of_a_pure_mode():
    spec = DoublePendulumSpec(**EXAMPLE)
    shapes = spec.modes["V"]
    state = np.zeros(6)
    state[[2, 4]] = 0.01 * shapes[:, 1]        # fast mode only, at its turning point
    sway = double_pendulum_sway(state, spec)
    assert sway.modal_amplitudes[0] == pytest.approx(0.0, abs=1e-15)
    assert sway.hook == pytest.approx(0.01, rel=1e-12)
    assert sway.payload == pytest.approx(0.01 * abs(shapes[1, 1]), rel=1e-12)


def test_vanishing_hook_mass_tends_to_the_single_pendulum_optimum():
    l1, l2 = 10.0, 5.0
    move = {"distance": 10.0, "max_speed": 2.0, "max_acceleration": 1.0}
    single = solve_transfer(rope_length=l1 + l2, baselines=False, nonlinear=False, **move)
    gaps = []
    for ratio, intervals in ((10.0, 100), (160.0, 300)):
        spec = DoublePendulumSpec(rope_length=l1, rigging_length=l2, mass_ratio=ratio,
                                  intervals=intervals, **move)
        result = solve_double_pendulum(spec, baselines=False)
        assert result.success and result.certified
        gaps.append(abs(result.final_time - single.final_time))
        # the slow mode tends to the pendulum of length l1 + l2 like 1/ratio
        assert spec.frequencies[0] == pytest.approx(math.sqrt(G / (l1 + l2)), rel=1.0 / ratio)
    # the gap shrinks like 1/ratio (16x the ratio: >= 8x smaller), to a few ms of 8.4 s
    assert gaps[1] < gaps[0] / 8.0
    assert gaps[1] < 3e-3


@pytest.mark.parametrize("field, value", [("mass_ratio", 0.0), ("rigging_length", -1.0),
                                          ("rope_length", math.nan), ("intervals", 10)])
def test_bad_input_names_the_field(field, value):
    with pytest.raises(InvalidParameterError) as error:
        DoublePendulumSpec(**{**EXAMPLE, field: value})
    assert error.value.parameter == field


def test_cli_json_keys_and_exit_codes(capsys, tmp_path):
    code = main(["transfer", "--model", "double-pendulum", "--rope-length", "10",
                 "--rigging-length", "5", "--mass-ratio", "4", "--distance", "30",
                 "--max-speed", "2", "--max-accel", "1", "--json",
                 "--export", str(tmp_path / "move.csv")])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("success", "status", "certified", "final_time_s", "residual_sway_deg",
                "residual_sway_hook_deg", "residual_sway_payload_deg", "baselines"):
        assert key in data
    assert data["residual_sway_deg"] == max(data["residual_sway_hook_deg"],
                                            data["residual_sway_payload_deg"])
    assert {"zv-two-mode", "zv-single-mode", "hong-bang-bang"} <= set(data["baselines"])
    header = (tmp_path / "move.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["time_s", "position_m", "speed_m_s", "acceleration_m_s2",
                          "sway_angle_rad", "rope_length_m", "hoist_speed_m_s"]
    assert main(["transfer", "--model", "double-pendulum", "--mass-ratio", "-2"]) == 2
    assert "mass_ratio" in capsys.readouterr().err
    assert main(["transfer", "--export", str(tmp_path / "x.csv")]) == 2


def test_the_old_solver_is_a_deprecated_alias_of_the_pipeline():
    """``DoublePendulumSolver`` keeps its signature and its answer (the grid's, to the last
    bit) and its checks, and says what replaces it."""
    from crane_ocp.problems.double_pendulum import DoublePendulumSolver

    spec = DoublePendulumSpec(**EXAMPLE)
    with pytest.warns(DeprecationWarning, match="GridSolver"):
        solver = DoublePendulumSolver(spec)
    old = solver.solve(refine_structure=False, baselines=False)
    new = solve_double_pendulum(spec, refine_structure=False, baselines=False)
    assert old.final_time == new.final_time and old.grid.iterations == new.grid.iterations
    with pytest.raises(InvalidParameterError, match="spec.intervals"):
        solver.solve(DoublePendulumSpec(**EXAMPLE, intervals=160))
    with pytest.raises(InvalidParameterError, match="spec"), pytest.warns(DeprecationWarning):
        DoublePendulumSolver(EXAMPLE)  # type: ignore[arg-type]
