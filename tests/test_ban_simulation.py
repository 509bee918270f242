"""Fig. 3 / Fig. 4 of Ban et al. (2005): simulation, claims, figures, ``crane-ocp simulate3d``."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from crane_ocp.cli.main import main
from crane_ocp.errors import InvalidParameterError
from crane_ocp.lyapunov import dense_motor_constraints, evaluate_lyapunov
from crane_ocp.plots.crane3d import lyapunov_figure, response_figure, summary_figure
from crane_ocp.simulate import PiecewiseConstant, simulate
from crane_ocp.studies.ban_simulation import (
    BanSimulation,
    default_raw_voltages,
    simulate_ban,
    swing_angle,
)

SPEED_STATES = ("trolley_speed", "girder_speed", "rope_speed")


@pytest.fixture(scope="module")
def result() -> BanSimulation:
    return simulate_ban()


def _drive_factors(result: BanSimulation) -> np.ndarray:
    """r K per drive (m/(s V)) from the parameter vector."""
    model = result.unconstrained.trajectory.model
    p = result.parameters
    return np.array([p[model.parameter_index(f"{axis}_radius")]
                     * p[model.parameter_index(f"{axis}_gain")]
                     for axis in ("trolley", "girder", "hoist")])


def test_paper_claims_hold_in_the_default_scenario(result):
    assert result.claims == {
        "constrained_converges": True,
        "constrained_lyapunov_non_increasing": True,
        "unconstrained_does_not_converge": True,
    }
    # raw: the drives end at the steady speed r K u of the last raw level (13)-(15)
    last_raw = result.raw_voltages.values[:, -1]
    np.testing.assert_allclose(result.unconstrained.final_speeds,
                               _drive_factors(result) * last_raw, rtol=1e-9)
    assert result.unconstrained.tail_travel > 1.0
    # limited: stopped, and stopped for good
    assert result.constrained.max_final_speed <= 1e-12
    assert result.constrained.tail_travel <= 1e-12
    assert result.constrained.relative_lyapunov_increase <= 1e-9
    assert result.unconstrained.relative_lyapunov_increase > 1e-3


def test_limited_voltages_respect_33_to_35_and_stop_each_motor(result):
    trajectory = result.constrained.trajectory
    hold = trajectory.states[[1, 3, 5]] / _drive_factors(result)[:, None]  # x_v / (r K) (V)
    u = trajectory.inputs
    moving_forward, moving_back = hold > 0, hold < 0
    assert np.all(u[moving_forward] <= hold[moving_forward] * (1 + 1e-12))  # (33)-(35)
    assert np.all(u[moving_back] >= hold[moving_back] * (1 + 1e-12))
    stopped = hold == 0
    assert np.any(stopped) and np.all(u[stopped] == 0.0)
    # once stopped, a motor stays stopped
    for row in stopped:
        first = int(np.argmax(row))
        assert row[first:].all()


def test_constraints_hold_under_dense_simulation(result):
    """Re-integrated by CVODES inside every RK4 step, and chained from the initial state."""
    assert np.all(dense_motor_constraints(result.constrained.trajectory) <= 1e-9)
    assert np.all(dense_motor_constraints(result.unconstrained.trajectory) > 1e-2)
    trajectory = result.constrained.trajectory
    profile = PiecewiseConstant(np.diff(trajectory.time), trajectory.inputs[:, :-1])
    dense = simulate(trajectory.model, profile, trajectory.states[:, 0], trajectory.parameters,
                     method="cvodes", points_per_arc=4)
    samples = evaluate_lyapunov(dense)
    assert samples.max_increase <= 1e-9 * np.max(samples.value)
    assert samples.max_motor_constraint <= 1e-9
    np.testing.assert_allclose(dense.final_state, trajectory.final_state, atol=1e-7)


def test_swing_amplitude_constant_when_limited_and_falling_with_rope_when_raw(result):
    limited, raw = result.constrained, result.unconstrained
    time = limited.time
    stop = time[np.max([np.argmax(limited.trajectory.state(n) == 0) for n in SPEED_STATES])]
    peaks_limited = _peaks(limited.swing[time > stop + 1.0])
    assert len(peaks_limited) >= 5
    assert np.ptp(peaks_limited) <= 1e-3 * np.max(peaks_limited)  # Fig. 4 (d)
    peaks_raw = _peaks(raw.swing[raw.time > 8.0])
    assert len(peaks_raw) >= 5
    assert np.all(np.diff(peaks_raw) < 0)  # Fig. 3 (d): the amplitude falls as the rope pays out
    assert limited.max_swing < raw.max_swing


def _peaks(signal: np.ndarray) -> np.ndarray:
    inner = signal[1:-1]
    return inner[(inner > signal[:-2]) & (inner >= signal[2:])]


def test_spherical_resimulation(result):
    for constrained in (False, True):
        small, exact = result.run(constrained), result.run(constrained, spherical=True)
        difference = result.model_difference(constrained)
        assert difference["voltage_V"] == 0.0  # same drives, so the same limited voltages
        for name in SPEED_STATES:
            np.testing.assert_array_equal(small.trajectory.state(name),
                                          exact.trajectory.state(name))
        assert difference["swing_rad"] <= 0.05 * small.max_swing
        np.testing.assert_allclose(exact.swing, swing_angle(exact.trajectory))
    assert result.spherical_constrained.converged()


def test_pointwise_limiter_lets_the_crane_creep():
    """(33)-(35) applied pointwise and held over a step: a speed overshoots zero and is held."""
    creep = {}
    for step in (0.02, 0.01):
        run = simulate_ban(duration=12.0, time_step=step, limiter="pointwise")
        assert not run.claims["constrained_converges"]
        assert np.max(dense_motor_constraints(run.constrained.trajectory)) > 1e-4
        creep[step] = run.constrained.max_final_speed
    assert creep[0.01] < creep[0.02]  # an artefact of the hold period, O(h)
    exact = simulate_ban(duration=12.0, time_step=0.02)
    assert exact.constrained.converged()


def test_from_rest_the_limiter_never_starts_a_motor():
    run = simulate_ban(duration=6.0, time_step=0.02, initial_speeds=(0.0, 0.0, 0.0))
    assert np.all(run.constrained.lyapunov.value == 0.0)
    assert np.all(run.constrained.trajectory.inputs == 0.0)
    assert run.constrained.max_swing == 0.0
    assert run.unconstrained.final_positions[0] > 1.0


def test_result_is_immutable(result):
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.constrained = result.unconstrained  # type: ignore[misc]
    with pytest.raises(ValueError):
        result.constrained.trajectory.states[0, 0] = 1.0
    with pytest.raises(ValueError):
        result.constrained.swing[0] = 1.0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"initial_rope_length": 0.0}, "initial_rope_length"),
        ({"initial_rope_length": float("nan")}, "initial_rope_length"),
        ({"duration": -1.0}, "duration"),
        ({"time_step": 0.0}, "time_step"),
        ({"duration": 1.0, "time_step": 2.0}, "time_step"),
        ({"time_step": 0.31}, "time_step"),  # > the hoist's time constant 0.3 s
        ({"time_step": 0.25, "parameters": {"girder_time_constant": 0.2}}, "time_step"),
        ({"parameters": {"trolley_time_constant": 0.0}}, "trolley_time_constant"),
        ({"parameters": {"hoist_time_constant": -0.3}}, "hoist_time_constant"),
        ({"parameters": {"girder_radius": 0.0}}, "girder_radius"),
        ({"parameters": {"trolley_gain": float("nan")}}, "trolley_gain"),
        ({"parameters": {"no_such": 1.0}}, "parameters"),
        ({"initial_speeds": (1.0, 2.0)}, "initial_speeds"),
        ({"initial_speeds": (1.0, float("nan"), 0.0)}, "initial_speeds"),
        ({"limiter": "soft"}, "limiter"),
        ({"weights": (1.0, 0.0, 1.0)}, "girder_weight"),
        ({"raw_voltages": PiecewiseConstant([1.0], [[1.0], [1.0]])}, "raw_voltages"),
    ],
)
def test_invalid_arguments_name_the_parameter(kwargs, name):
    with pytest.raises(InvalidParameterError, match=name):
        simulate_ban(**kwargs)


def test_a_rope_hoisted_to_zero_length_is_an_error():
    hoist_up = PiecewiseConstant([5.0], [[0.0], [0.0], [-10.0]])
    with pytest.raises(InvalidParameterError, match="raw_voltages"):
        simulate_ban(duration=5.0, time_step=0.02, initial_rope_length=2.0,
                     initial_speeds=(0.0, 0.0, 0.0), raw_voltages=hoist_up)


def test_default_raw_voltages_move_all_three_axes_and_lengthen_the_rope():
    raw = default_raw_voltages()
    assert raw.n_inputs == 3
    assert np.all(raw.values[:, 0] > 0) and np.all(raw.values[:, -1] > 0)
    assert np.all(raw.values.min(axis=1) < 0)  # a brake pulse, which the limiter passes


def test_figures(result, tmp_path):
    figure = response_figure(result, tmp_path / "fig34.png", spherical=True)
    assert isinstance(figure, Figure) and len(figure.axes) == 4
    assert (tmp_path / "fig34.png").stat().st_size > 10_000
    assert len(figure.axes[0].lines) == 4
    swing_line = figure.axes[3].lines[1]
    np.testing.assert_allclose(swing_line.get_ydata(), np.degrees(result.constrained.swing))
    figure = lyapunov_figure(result, tmp_path / "v.png")
    np.testing.assert_allclose(figure.axes[0].lines[1].get_ydata(),
                               result.constrained.lyapunov.value)
    assert (tmp_path / "v.png").exists()
    assert len(summary_figure(result).axes) == 6
    lyapunov_figure(result, tmp_path / "new" / "v.png")  # creates the folder
    assert (tmp_path / "new" / "v.png").stat().st_size > 5_000


def test_cli_json_and_plot(tmp_path, capsys):
    plot = tmp_path / "s3d.png"
    code = main(["simulate3d", "--constrained", "--duration", "12", "--json", "--plot",
                 str(plot)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["run"] == "constrained" and out["converged"] is True
    assert out["max_final_speed_m_per_s"] <= 1e-12
    assert out["relative_lyapunov_increase"] <= 1e-9
    assert 0 < out["max_swing_deg"] < 90 and plot.stat().st_size > 10_000
    code = main(["simulate3d", "--duration", "12"])
    text = capsys.readouterr().out
    assert code == 0 and "converged (|speed| <= 1e-06 m/s): no" in text
    assert "max V increase between samples" in text and "max swing angle" in text


def test_cli_exit_codes(capsys):
    assert main(["simulate3d", "--constrained", "--limiter", "pointwise", "--duration",
                 "12"]) == 1
    capsys.readouterr()
    assert main(["simulate3d", "--duration", "-1"]) == 2
    assert "duration" in capsys.readouterr().err


def test_non_increasing_v_does_not_make_the_crane_stop():
    """Raw voltages that never brake: the limiter holds the cruise, V' = 0, nothing converges."""
    steady_drive = PiecewiseConstant([1.0], [[3.0], [3.0], [3.0]])
    run = simulate_ban(duration=10.0, time_step=0.02, raw_voltages=steady_drive)
    assert run.claims["constrained_lyapunov_non_increasing"]
    assert not run.claims["constrained_converges"]
    np.testing.assert_allclose(run.constrained.final_speeds, run.initial_state[[1, 3, 5]],
                               rtol=1e-12)
