"""Closed-loop anti-sway: the ideal case equals the sampled optimum, the estimator learns the
rope, the export replays without crane_ocp, the open-loop plans agree with the robustness
study, an operator's new target is reached, fallbacks are handled and counted, and bad input
exits 2 naming the option.

A short move (D = 20 m, l = 5 m, vmax = 2 m/s, a_max = 1 m/s^2) and a 5 s tail keep the runs
small; the plans are built once per module."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest

from crane_ocp.cli.main import main
from crane_ocp.closed_loop import (
    PLAN_NAMES,
    ClosedLoopSpec,
    closed_loop,
    closed_loop_plans,
    run_samples,
)
from crane_ocp.closed_loop.campaign import default_planner
from crane_ocp.closed_loop.controllers import drive_transition, pendulum_transition
from crane_ocp.errors import InvalidParameterError
from crane_ocp.studies.robustness import Plan, free_swing_amplitude, simulate_plan

SMALL = {"distance": 20.0, "rope_length": 5.0, "max_speed": 2.0, "max_acceleration": 1.0,
         "gust_duration": 2.0, "tail": 5.0}
#: No uncertainty, disturbance or noise: every flag of the issue's ideal case at 0.
IDEAL = {"rope_error": 0.0, "tau_error": 0.0, "gust": 0.0, "sensor_noise": 0.0,
         "sensor_delay": 0}


def _draws(spec: ClosedLoopSpec) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(spec.seed)
    n = spec.samples
    return {"rope_length": spec.rope_length * (1 + rng.uniform(-spec.rope_error,
                                                                spec.rope_error, n)),
            "time_constant": spec.time_constant * (1 + rng.uniform(-spec.tau_error,
                                                                   spec.tau_error, n)),
            "gust": spec.gust * rng.choice([-1.0, 1.0], n),
            "gust_fraction": rng.uniform(0.0, 1.0, n)}


@pytest.fixture(scope="module")
def plans():
    return closed_loop_plans(ClosedLoopSpec(**SMALL))


def test_the_transitions_are_the_exact_solutions():
    """The LQR's models against an independent reference: a fine RK4 of the same ODEs."""
    rope, g, ts, tau = 5.0, 9.81, 0.01, 0.2
    rng = np.random.default_rng(1)
    for _ in range(3):
        x0, u = rng.normal(size=4) * [1, 1, 0.05, 0.05], float(rng.normal())
        a, b = pendulum_transition(rope, g, ts)
        a2, b2 = drive_transition(rope, g, ts, tau)

        def rhs(z: np.ndarray, acc: float | None, u: float = u) -> np.ndarray:
            accel = (u - z[1]) / tau if acc is None else acc
            return np.array([z[1], accel, z[3], -(g / rope) * z[2] - accel / rope])

        for matrix, vector, acc in ((a, b, u), (a2, b2, None)):
            z, h = x0.copy(), ts / 200
            for _ in range(200):
                k1 = rhs(z, acc)
                k2 = rhs(z + h / 2 * k1, acc)
                k3 = rhs(z + h / 2 * k2, acc)
                k4 = rhs(z + h * k3, acc)
                z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            np.testing.assert_allclose(matrix @ x0 + vector * u, z, rtol=0, atol=1e-12)


def test_ideal_case_equals_the_sampled_optimum(plans):
    """All uncertainty, disturbance and noise off: the closed loop re-plans onto the same
    optimum, ends with it (0.05 s) and leaves at most 0.01 deg, where the open-loop optimum
    itself leaves the nonlinear pendulum's residual."""
    spec = ClosedLoopSpec(**SMALL, **IDEAL, samples=1)
    chunk = run_samples(spec, plans, [0], _draws(spec), names=("closed-loop", "optimum"))
    rows = {row["plan"]: row for row in chunk.rows}
    closed, optimum = rows["closed-loop"], rows["optimum"]
    sampled = plans.times["optimum"]
    assert abs(closed["planned_end_s"] - sampled) <= 0.05
    assert closed["time_s"] <= sampled + 0.05
    assert closed["residual_sway_deg"] <= 0.01
    assert closed["load_position_error_m"] <= 0.01
    assert closed["residual_sway_deg"] < optimum["residual_sway_deg"]
    assert chunk.paths.get("warm", 0) > 0


def test_the_estimator_learns_the_rope_length_on_a_noiseless_run(plans):
    """Rope 10 % off the design, no noise, gust or delay: the EKF's rope length is within
    1 % of the true one once the move has excited the sway, and stays there."""
    spec = ClosedLoopSpec(**SMALL, **{**IDEAL, "rope_error": 0.1, "tau_error": 0.25},
                          samples=2)
    draws = _draws(spec)
    chunk = run_samples(spec, plans, [1], draws, names=("optimum+feedback",), record=1,
                        record_plans=("optimum+feedback",))
    run = chunk.recorded["optimum+feedback"]
    true = draws["rope_length"][1]
    assert abs(true / spec.rope_length - 1.0) > 0.03  # the design is well off
    late = run["time_s"] >= 0.5 * plans.times["optimum"]
    assert np.max(np.abs(run["estimated_rope_length_m"][late] / true - 1.0)) <= 0.01
    assert abs(run["estimated_rope_length_m"][0] / spec.rope_length - 1.0) <= 0.01


def _replay(rows: list[dict[str, float]], rope: float, gravity: float) -> np.ndarray:
    """The sway of l phi'' = -g sin(phi) - a cos(phi) + w cos(phi), a and w held from a
    row to the next, by 8 RK4 steps per row (own code, not crane_ocp's)."""
    phi, rate = rows[0]["sway_angle_rad"], rows[0]["sway_rate_rad_s"]
    out = [phi]
    for row, after in zip(rows, rows[1:], strict=False):
        a, w = row["trolley_acceleration_m_s2"], row["gust_m_s2"]
        h = (after["time_s"] - row["time_s"]) / 8

        def f(p: float, r: float, a: float = a, w: float = w) -> tuple[float, float]:
            return r, (-gravity * math.sin(p) - (a - w) * math.cos(p)) / rope

        for _ in range(8):
            k1 = f(phi, rate)
            k2 = f(phi + h / 2 * k1[0], rate + h / 2 * k1[1])
            k3 = f(phi + h / 2 * k2[0], rate + h / 2 * k2[1])
            k4 = f(phi + h * k3[0], rate + h * k3[1])
            phi += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            rate += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        out.append(phi)
    return np.array(out)


def test_cli_json_keys_export_replay_and_plot(tmp_path, capsys):
    """One CLI run: the issue's JSON keys, the exported run replays through the plant's
    equation to 1e-6 rad, the figure is written."""
    export, figure = tmp_path / "run.csv", tmp_path / "run.png"
    code = main(["closed-loop", "--distance", "20", "--rope-length", "5", "--max-speed", "2",
                 "--max-accel", "1", "--gust-duration", "2", "--samples", "1", "--workers",
                 "1", "--json", "--export", str(export), "--export-sample", "0", "--plot",
                 str(figure)])
    out = capsys.readouterr()
    assert code == 0, out.err
    data = json.loads(out.out)
    assert data["nominal_optimum_s"] > 0
    assert set(data["plans"]) >= {"closed-loop", "optimum", "robust", "zvd", "feedback",
                                  "optimum+feedback"}
    for name, item in data["plans"].items():
        assert set(item["time_s"]) == {"median", "p95"}, name
        assert set(item["residual_sway_deg"]) == {"median", "p95", "max"}, name
        assert set(item["load_position_error_m"]) == {"p95", "max"}, name
    closed = data["plans"]["closed-loop"]
    assert set(closed["replan_ms"]) == {"median", "p99", "max"}
    assert isinstance(closed["fallbacks"], int) and closed["replan_ms"]["median"] > 0
    assert "closed-loop:" in out.err  # progress
    assert figure.stat().st_size > 0
    with export.open() as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames or ()) == (
            "time_s", "acceleration_command_m_s2", "trolley_acceleration_m_s2",
            "trolley_position_m", "trolley_speed_m_s", "sway_angle_rad", "sway_rate_rad_s",
            "gust_m_s2", "measured_sway_rad", "estimated_rope_length_m", "replanned")
        rows = [{k: float(v) for k, v in row.items()} for row in reader]
    meta = json.loads(export.with_suffix(".json").read_text())
    assert {"rope_length_m", "gravity_m_s2", "sample_time_s", "equations"} <= set(meta)
    times = np.array([r["time_s"] for r in rows])
    assert np.max(np.diff(times)) <= meta["sample_time_s"] + 1e-12  # >= one row per cycle
    assert any(r["gust_m_s2"] != 0.0 for r in rows) and any(r["replanned"] for r in rows)
    sway = _replay(rows, meta["rope_length_m"], meta["gravity_m_s2"])
    assert np.max(np.abs(sway - [r["sway_angle_rad"] for r in rows])) <= 1e-6


def test_open_loop_plans_agree_with_the_robustness_study(plans):
    """Same seed, same draws, the same lag-compensated setpoints: the open-loop optimum's
    residual sway statistics are the robustness study's simulation of it
    (:func:`~crane_ocp.studies.robustness.simulate_plan`, CVODES at 1e-10 on its continuous
    drive lag and gust, against this plant's holds per TS/4 step: an O(h^2) difference,
    measured ~1e-6 deg)."""
    spec = ClosedLoopSpec(**SMALL, samples=3, seed=3)
    draws = _draws(spec)
    chunk = run_samples(spec, plans, range(3), draws, names=("optimum",))
    mine = np.array([r["residual_sway_deg"] for r in chunk.rows])
    setpoints = Plan("optimum", plans.times["optimum"], np.zeros(1),
                     plans.references["optimum"])
    theirs = []
    for i in range(3):
        start = draws["gust_fraction"][i] * (plans.times["optimum"] - spec.gust_duration)
        final = simulate_plan(setpoints, rope_length=float(draws["rope_length"][i]),
                              time_constant=float(draws["time_constant"][i]),
                              gust=float(draws["gust"][i]), gust_start=float(start),
                              gust_duration=spec.gust_duration, sample_time=spec.sample_time)
        omega = math.sqrt(spec.gravity / draws["rope_length"][i])
        theirs.append(math.degrees(float(free_swing_amplitude(final[2], final[3], omega))))
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-4)
    for stat in (np.median, np.max):
        assert stat(mine) == pytest.approx(stat(theirs), abs=1e-4)


def test_an_operator_change_reaches_the_new_target_sway_free(plans):
    """The target moves from 20 m to 14 m at 2 s (while accelerating): the re-plan stops the
    load at 14 m without sway."""
    spec = ClosedLoopSpec(**SMALL, **IDEAL, new_target=14.0, at=2.0, samples=1)
    chunk = run_samples(spec, plans, [0], _draws(spec), names=("closed-loop",), record=0)
    row = chunk.rows[0]
    run = chunk.recorded["closed-loop"]
    assert row["residual_sway_deg"] <= 0.05 and row["load_position_error_m"] <= 0.05
    assert math.isfinite(row["time_s"])
    assert abs(run["trolley_position_m"][-1] - 14.0) <= 0.05
    assert np.max(run["trolley_position_m"]) <= 14.05  # it never heads on to 20 m
    after = (run["time_s"] > 2.0) & (run["replanned"] == 1.0)
    assert np.any(after)  # a plan to the new target was adopted


@dataclasses.dataclass
class _StuckPlanner:
    """Certified the first time (the real planner's plan from rest), then always the
    fallback, as a planner that can no longer certify anything."""

    inner: Any
    calls: int = 0

    def plan(self, state: np.ndarray, target: float, rope_length: float | None = None,
             **options: Any) -> Any:
        self.calls += 1
        first = self.inner.plan(state, target, rope_length=rope_length, **options)
        if self.calls == 1:
            return first
        return dataclasses.replace(first, path="fallback", certified=False,
                                   status="fallback: test")


def test_fallbacks_are_handled_and_counted(plans):
    """A planner stuck on its fallback: every re-plan after the first is counted, the lane
    keeps tracking its last valid plan with the LQR, exactly as optimum+feedback does."""
    spec = ClosedLoopSpec(**SMALL, samples=1, margin=0.0)
    chunk = run_samples(spec, plans, [0], _draws(spec),
                        names=("closed-loop", "optimum+feedback"),
                        planner_factory=lambda s: _StuckPlanner(default_planner(s)))
    rows = {row["plan"]: row for row in chunk.rows}
    closed = rows["closed-loop"]
    assert closed["replans"] > 10 and closed["fallbacks"] == closed["replans"] - 1
    assert chunk.paths["fallback"] == closed["fallbacks"]
    # the same optimum by two routes (the planner's first plan, solve_transfer's profile):
    # they agree to ~1e-9 s, which the loop leaves at ~1e-6 relative
    for key in ("residual_sway_deg", "load_position_error_m"):
        assert closed[key] == pytest.approx(rows["optimum+feedback"][key], rel=1e-4)


@pytest.mark.parametrize(("flags", "option"), [
    (["--sample-time", "0"], "--sample-time"),
    (["--samples", "0"], "--samples"),
    (["--at", "8"], "--at"),
    (["--new-target", "35"], "--new-target"),
    (["--samples", "3", "--export", "{tmp}/a.csv", "--export-sample", "3"],
     "--export-sample"),
    (["--export-sample", "1"], "--export-sample"),
    (["--rope-length", "nan"], "--rope-length"),
    (["--sensor-noise-deg", "-1"], "--sensor-noise-deg"),
    (["--sensor-delay-cycles", "-1"], "--sensor-delay-cycles"),
    (["--replan-every", "0"], "--replan-every"),
    (["--drive-time-constant", "-0.1"], "--drive-time-constant"),
    (["--max-accel", "inf"], "--max-accel"),
    (["--export", "{tmp}/a.txt"], "--export"),
])
def test_bad_input_exits_2_naming_the_option(flags, option, tmp_path, capsys, monkeypatch):
    """Refused before any solve (the plans' builder is never reached)."""
    import crane_ocp.closed_loop.campaign as campaign

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a solve ran")

    monkeypatch.setattr(campaign, "closed_loop_plans", refuse)
    code = main(["closed-loop", *[f.format(tmp=tmp_path) for f in flags]])
    assert code == 2
    assert option in capsys.readouterr().err


@pytest.mark.parametrize("flags", [["--plot", "/proc/no/such.png"],
                                   ["--export", "/proc/no/such.csv"],
                                   ["--plot", "figure.nosuchformat"]])
def test_unwritable_outputs_are_refused_before_any_work(flags, capsys):
    with pytest.raises(SystemExit) as raised:
        main(["closed-loop", *flags])
    assert raised.value.code == 2
    assert flags[0] in capsys.readouterr().err


def test_spec_rules_name_the_parameter():
    with pytest.raises(InvalidParameterError, match="at"):
        ClosedLoopSpec(new_target=35.0)
    with pytest.raises(InvalidParameterError, match="sensor_delay"):
        ClosedLoopSpec(sensor_delay=1.5)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="names"):
        closed_loop(ClosedLoopSpec(samples=1), names=("nope",))
    assert PLAN_NAMES[0] == "closed-loop"
