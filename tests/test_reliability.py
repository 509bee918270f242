"""The declared domains (crane_ocp.domains) and a seeded smoke subset of the reliability
campaign (benchmarks/reliability.py).

The smoke subset runs the first cases of the campaign's own streams (seed 9) through
``crane-ocp`` in this process (no interpreter start-up per case; built solvers are reused) and
checks every answer independently of crane_ocp's engine with the campaign's checkers: exact
re-simulation with numpy sin/cos (linear pendulum, jerk arcs, the double pendulum's modes),
the exported files integrated alone, an RK4 of the nonlinear hoisting pendulum for the scene
and the hoisting transfer, clearance from the load path, the rigid-body lower bounds, the LP
global check. A case that is not certified, or a failed independent check, fails the test.
The checkers themselves are shown to reject wrong answers (tampered switch times, a plan
faster than the trolley alone, a stack in the load's way).

Cheapest honest subset (the suite is at its time budget): every family's checker runs at
least once, on 2 accelerations and 1 case of each other family (:data:`SMOKE`); the families
with their own seeded smoke tests (``test_reliability_jerk``, ``_double_pendulum``, ``_scene``,
``_hoisting``: 3-5 cases each, each checked independently) need no more here, and the
acceleration and transfer families have the fixed-seed legacy sample of ``test_trust``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from crane_ocp import domains
from crane_ocp.cli.main import given_flags, main

ROOT = Path(__file__).resolve().parents[1]
SEED = 9


def _benchmark():
    spec = importlib.util.spec_from_file_location("reliability_campaign",
                                                  ROOT / "benchmarks" / "reliability.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["reliability_campaign"] = module  # dataclasses resolve annotations through it
    spec.loader.exec_module(module)
    return module


bench = _benchmark()

#: Cases per family of the smoke subset.
SMOKE = {"acceleration": 2, "transfer": 1, "jerk-limited": 1, "drive-lag": 1,
         "double-pendulum": 1, "scene": 1, "crane3d": 1, "crane3d-consistent": 1}


# ------------------------------------------------------------------------ domains
def test_every_family_has_a_domain_and_a_checker():
    assert [d.family for d in domains.DOMAINS] == list(bench.FAMILIES)
    for item in domains.DOMAINS:
        assert domains.domain(item.family) is item
        assert item in domains.domains_of(item.command)
    with pytest.raises(domains.InvalidParameterError, match="family"):
        domains.domain("no such family")


def test_drawn_values_cover_their_ranges_and_follow_their_distribution():
    rng = np.random.default_rng(19)
    for item in domains.DOMAINS:
        for declared in item.ranges:
            values = np.array([declared.draw(rng) for _ in range(400)])
            magnitudes = np.abs(values)
            assert magnitudes.min() >= declared.low and magnitudes.max() <= declared.high
            assert all(declared.contains(v) for v in values)
            # the middle of the distribution: the geometric mean for log-uniform, else the
            # arithmetic one; 400 draws put it within 0.5 +- 0.1 (5 standard deviations)
            middle = (math.sqrt(declared.low * declared.high)
                      if declared.distribution == "log-uniform"
                      else 0.5 * (declared.low + declared.high))
            assert 0.4 < np.mean(magnitudes < middle) < 0.6, declared
            if declared.signed:
                assert 0.4 < np.mean(values < 0) < 0.6


def test_cases_are_reproducible_and_inside_their_domain():
    for family in bench.FAMILIES:
        first = [bench.draw_case(family, i, SEED) for i in range(20)]
        assert first == [bench.draw_case(family, i, SEED) for i in range(20)]
        assert first != [bench.draw_case(family, i, SEED + 1) for i in range(20)]
        item = domains.domain(family)
        for case in first:
            assert item.selects(case) and item.contains(case), (family, case)
            assert domains.select(item.command, case) is item or item.command == "crane3d"


def test_the_hoisting_rule_and_values_outside_are_reported():
    hoisting = domains.domain("hoisting")
    rng = np.random.default_rng(3)
    cases = [hoisting.draw(rng) for _ in range(300)]
    assert min(abs(c["--hoist-to"] - c["--rope-length"]) for c in cases) >= 1.0
    case = dict(cases[0], **{"--hoist-to": cases[0]["--rope-length"] + 0.5})
    assert not hoisting.contains(case)
    assert hoisting.violations(case) == ["--hoist-to at least 1 m from --rope-length: "
                                         "does not hold"]
    transfer = domains.domain("transfer")
    case = bench.draw_case("transfer", 0, SEED)
    assert transfer.violations({**case, "--rope-length": 0.3}) == ["--rope-length 0.3 outside "
                                                                   "3-40 m"]
    assert not transfer.selects({**case, "--max-jerk": 1.0})
    assert domains.select("transfer", {**case, "--max-jerk": 1.0, "--sample-time": 0.005}) \
        is domains.domain("jerk-limited")


def test_random_scenes_are_valid_scenes_of_the_declared_shape():
    from crane_ocp.problems.scene import scene_from_dict

    scene_domain = domains.domain("scene")
    counts, directions = set(), set()
    for index in range(200):
        data = domains.random_scene(np.random.default_rng([SEED, index]))
        scene = scene_from_dict(data)  # the validator accepts every drawn scene
        counts.add(len(scene.obstacles))
        directions.add(scene.direction)
        assert scene_domain.contains({domains.SCENE_FILE: data}), scene_domain.violations(
            {domains.SCENE_FILE: data})
        start = scene.trolley.start_m
        assert not any(o.from_m <= start <= o.to_m for o in scene.obstacles)
    assert counts == {1, 2, 3} and directions == {1.0, -1.0}
    wider = domains.random_scene(np.random.default_rng(1))
    wider["rail_height_m"] = 50.0
    assert any("rail_height_m" in v for v in scene_domain.violations(
        {domains.SCENE_FILE: wider}))


# ---------------------------------------------------------------------------- CLI
def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as stop:
            code = int(stop.code or 0)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("command", ["accel", "transfer", "scene", "crane3d"])
def test_help_names_the_declared_domain(command):
    code, text, _ = _run([command, "--help"])
    assert code == 0
    flat = "".join(text.split())
    assert "Declareddomain(testedbybenchmarks/reliability.py):" in flat
    for item in domains.domains_of(command):
        for declared in item.ranges:
            assert "".join(declared.describe().split()) in flat, declared
    code, text, _ = _run(["table1", "--help"])
    assert code == 0 and "Declared domain" not in text


def test_a_run_outside_the_domain_says_so_once_on_stderr():
    code, out, err = _run(["accel", "--rope-length", "0.3", "--json"])
    assert code == 0 and json.loads(out)["certified"]
    notes = [line for line in err.splitlines() if "outside the tested domain" in line]
    assert len(notes) == 1 and "--rope-length 0.3 outside 0.5-40 m" in notes[0]
    code, out, err = _run(["accel", "--json"])  # the defaults lie inside
    assert code == 0 and "outside the tested domain" not in err
    code, _, err = _run(["accel", "--rope-length", "1e300"])  # a refusal says only why
    assert code == 2 and "outside the tested domain" not in err


@pytest.mark.parametrize("argv, expected", [
    (["transfer"], None),
    (["transfer", "--hoist-to", "15"], None),
    (["transfer", "--model", "double-pendulum"], None),  # its defaults lie inside
    (["crane3d"], None),
    (["crane3d", "--variant", "all"], None),
    (["transfer", "--no-refine"], "transfer: --no-refine given"),
    (["transfer", "--distance", "200"], "transfer: --distance 200 outside 2-120 m"),
    (["transfer", "--model", "nonlinear"], "no declared family"),
    (["transfer", "--max-jerk", "2"], "no declared family"),
    (["crane3d", "--target", "40", "10", "12"],
     "crane3d: trolley move (target x - start x) 40 outside +-2-30 m"),
    (["table1"], None),
])
def test_the_note_names_what_lies_outside(argv, expected):
    from crane_ocp.cli.main import build_parser, domain_note

    note = domain_note(build_parser().parse_args(argv), argv)
    if expected is None:
        assert note is None
    else:
        assert note is not None and expected in note and "\n" not in note


def test_a_scene_file_outside_the_domain_is_noted(tmp_path):
    from crane_ocp.cli.main import build_parser, domain_note

    scene = domains.random_scene(np.random.default_rng(5))
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    assert domain_note(build_parser().parse_args(["scene", str(path)]), ["scene"]) is None
    scene["clearance_m"] = 3.0
    path.write_text(json.dumps(scene))
    note = domain_note(build_parser().parse_args(["scene", str(path)]), ["scene"])
    assert note is not None and "clearance_m 3 outside 0.5-1.5" in note


def test_given_flags_reads_prefixes_and_equals_signs():
    known = ["--rope-length", "--max-speed", "--max-accel", "--json"]
    assert given_flags(["--rope", "3", "--max-speed=2", "--json", "x"], known) == {
        "--rope-length", "--max-speed", "--json"}
    assert given_flags(["--max", "1"], known) == {"--max"}  # ambiguous: kept as written


# ------------------------------------------------------------ the checkers reject
def _sway_free_transfer(rope_length=9.81, acceleration=0.5, cruise=3.0):
    """Full drive for one period, a cruise, full brake for one period: sway-free at both
    ends (phi = -a/g (1 - cos w t) vanishes with its rate after a period), and exactly as
    fast as the trolley alone (T = D/v + v/a with v = a P)."""
    period = 2 * math.pi * math.sqrt(rope_length / 9.81)
    speed = acceleration * period
    distance = acceleration * period ** 2 + speed * cruise
    case = {"--distance": distance, "--rope-length": rope_length, "--max-speed": speed,
            "--max-accel": acceleration}
    data = {"final_time_s": 2 * period + cruise, "sequence": "+ 0* -",
            "switch_times_s": [period, period + cruise], "gravity_m_s2": 9.81}
    return case, data


def test_the_transfer_checks_accept_an_exact_plan_and_reject_wrong_ones():
    case, data = _sway_free_transfer()
    assert bench.check_transfer(case, data, None).failures == []
    assert bench.rigid_body_time(case["--distance"], case["--max-speed"], case["--max-accel"]) \
        == pytest.approx(data["final_time_s"], rel=1e-15)
    shifted = dict(data, switch_times_s=[data["switch_times_s"][0] * (1 + 1e-4),
                                         data["switch_times_s"][1]])
    failures = bench.check_transfer(case, shifted, None).failures
    assert any("terminal state" in f for f in failures)
    faster = {**case, "--distance": case["--distance"] * 1.01}  # same plan, longer move
    failures = bench.check_transfer(faster, data, None).failures
    assert any("lower bound" in f for f in failures) and any("position" in f for f in failures)
    slower = {**case, "--max-speed": case["--max-speed"] * 0.99}
    assert any("speed bound" in f for f in bench.check_transfer(slower, data, None).failures)


def _setpoint_file(path, accelerations, sample_time, rope_length):
    """A setpoint CSV of held accelerations, its states propagated exactly."""
    state, rows = np.zeros(4), []
    for k, a in enumerate([*accelerations, 0.0]):
        rows.append([k * sample_time, state[0], state[1], a, state[1], state[2]])
        state = bench.pendulum_arc(state, a, 0.0, sample_time, rope_length, 9.81)
    header = "time_s,position_m,speed_m_s,acceleration_m_s2,speed_reference_m_s,sway_angle_rad"
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(x)) for x in row)
                                              for row in rows) + "\n")
    return rows


def test_the_setpoint_check_integrates_the_file_and_sees_a_wrong_one(tmp_path):
    # full drive for one period (2 s, 200 cycles), cruise 300 cycles, full brake one period
    sample, rope = 0.01, 9.81 / math.pi ** 2
    held = [0.5] * 200 + [0.0] * 300 + [-0.5] * 200
    rows = _setpoint_file(tmp_path / "plan.csv", held, sample, rope)
    distance, final = rows[-1][1], rows[-1][0]
    data = {"sampled_final_time_s": final}

    def failures(jerk=None, path=tmp_path / "plan.csv", moved=distance):
        found = bench.Findings()
        bench.check_setpoints(found, path, moved, rope, 9.81, 1.0, 0.5, jerk, sample, data)
        return found.failures

    assert failures() == [] and failures(jerk=50.0) == []
    assert any("jerk limit" in f for f in failures(jerk=10.0))
    assert any("terminal state" in f for f in failures(moved=distance * 1.001))
    wrong = _setpoint_file(tmp_path / "wrong.csv", held[:-1] + [-0.45], sample, rope)
    assert wrong and any("terminal state" in f for f in failures(path=tmp_path / "wrong.csv"))


def test_the_bounds_are_the_closed_forms():
    assert bench.rigid_body_time(2.0, 4.0, 2.0) == pytest.approx(2.0)  # triangle 2 sqrt(D/a)
    assert bench.rigid_body_time(20.0, 2.0, 1.0) == pytest.approx(12.0)  # trapezoid
    # the first-order drive, bang-bang: t1 - tau ln(2 - e^{-t1/tau}) = D/V, T = t1 + s
    for distance, speed, tau in ((8.0, 1.0, 0.3), (0.05, 3.0, 0.5), (25.0, 2.0, 0.8)):
        total = bench.lag_drive_time(distance, speed, tau)
        low, high = 0.0, total
        for _ in range(100):  # the switch after which full reverse stops exactly at ``total``
            switch = 0.5 * (low + high)
            v1 = speed * (1 - math.exp(-switch / tau))
            rest = switch + tau * math.log((v1 + speed) / speed)
            low, high = (switch, high) if rest < total else (low, switch)
        # the distance that drive covers, integrated on a fine grid (trapezoidal rule)
        times = np.linspace(0.0, total, 400001)
        v = np.where(times <= switch, speed * (1 - np.exp(-times / tau)),
                     -speed + (v1 + speed) * np.exp(-(times - switch) / tau))
        covered = float(np.sum((v[1:] + v[:-1]) / 2 * np.diff(times)))
        assert covered == pytest.approx(distance, rel=1e-6)


def test_the_double_pendulum_modes_are_those_of_the_chain():
    # equal masses tiny below a heavy hook: the hook alone swings at sqrt(g / l1)
    w, _, _ = bench.double_pendulum_modes(10.0, 1e-6, 1e-9, 9.81)
    assert w[0] == pytest.approx(math.sqrt(9.81 / 10.0), rel=1e-6)
    # two equal masses on equal lengths: w^2 = (2 -+ sqrt(2)) g / l
    w, _, _ = bench.double_pendulum_modes(2.0, 2.0, 1.0, 9.81)
    assert w == pytest.approx(np.sqrt([(2 - math.sqrt(2)) * 9.81 / 2, (2 + math.sqrt(2))
                                       * 9.81 / 2]), rel=1e-12)


# -------------------------------------------------------------------- smoke cases
class KnownIssue(AssertionError):
    """An independent check that fails on main, reported to the family's owner: the test is
    an expected failure (strict: it fails as soon as the case passes, so that the mark is
    removed); any other failure of the same case fails the test."""


#: ``(family, case): what fails`` on main (issue 19). Empty: the scene's case 0, whose dense
#: rope dipped 1.2 mm below hoist.min_rope_m = 3 m between two nodes, now backs its rope bound
#: off until the dense rope keeps it (``rope limits`` of ``SceneStart.failed_checks``).
KNOWN_ISSUES: dict[tuple[str, int], str] = {}


def _smoke(family):
    marks = []
    known = [index for (name, index) in KNOWN_ISSUES if name == family
             and index < SMOKE[family]]
    if known:
        marks.append(pytest.mark.xfail(raises=KnownIssue, strict=True, reason=(
            f"{family} case(s) {known}: " + "; ".join(KNOWN_ISSUES[(family, i)] for i in known)
            + " (an independent check fails on main; see docs/reliability.md)")))
    return pytest.param(family, marks=marks)


@pytest.mark.parametrize("family", [_smoke(family) for family in SMOKE])
def test_smoke_cases_are_certified_and_pass_the_independent_checks(family, tmp_path):
    known: list[str] = []
    for index in range(SMOKE[family]):
        folder = tmp_path / str(index)
        folder.mkdir()
        outcome, case, data, export = bench.solve_case(family, index, SEED, folder,
                                                       in_process=True)
        assert outcome.outcome == "certified", (outcome.command, outcome.message)
        expected = KNOWN_ISSUES.get((family, index))
        other = [f for f in outcome.check_failures if not (expected and f.startswith(expected))]
        assert other == [], (outcome.command, other)
        known += [f for f in outcome.check_failures if f not in other]
        assert outcome.checked >= 4, outcome
        if family == "scene":
            _the_scene_check_sees_a_stack_in_the_way(case, data, export)
        if domains.domain(family).exports:
            assert export is not None
    if known:
        raise KnownIssue("; ".join(known))


def _the_scene_check_sees_a_stack_in_the_way(case, data, export):
    table = bench.read_columns(export)
    scene = json.loads(json.dumps(case[domains.SCENE_FILE]))
    middle = len(table["time_s"]) // 2
    x = float(table["load_x_m"][middle])
    scene["obstacles"] = [{"from_m": x - 0.5, "to_m": x + 0.5,
                           "height_m": float(table["load_height_m"][middle])}]
    failures = bench.check_scene({domains.SCENE_FILE: scene}, data, export).failures
    assert any("clearance" in f for f in failures)


def test_hoisting_resimulated_by_rk4_from_the_grid_inputs():
    """The CLI's hoisting JSON has no input profile, so this family is checked through the
    API: the grid's held trolley and hoist accelerations integrated by the test's RK4 on
    model (25)."""
    from crane_ocp.problems.hoisting import solve_hoisting_transfer

    for index in range(2):
        case = bench.draw_case("hoisting", index, SEED)
        result = solve_hoisting_transfer(
            distance=case["--distance"], initial_rope_length=case["--rope-length"],
            final_rope_length=case["--hoist-to"], max_speed=case["--max-speed"],
            max_acceleration=case["--max-accel"], max_hoist_speed=case["--hoist-speed"],
            max_hoist_acceleration=case["--hoist-accel"], intervals=150)
        assert result.success, case
        grid = result.grid
        durations, inputs = grid.interval_durations, np.asarray(grid.inputs)
        state = np.array([0.0, 0.0, case["--rope-length"], 0.0, 0.0, 0.0])
        for h, (a, rope_a) in zip(durations, inputs.T, strict=True):
            state = _rk4_linear_hoisting(state, float(a), float(rope_a), float(h), 40)
        w = math.sqrt(9.81 / case["--hoist-to"])
        assert abs(state[0] - case["--distance"]) <= 1e-6 * case["--distance"]
        assert abs(state[2] - case["--hoist-to"]) <= 1e-6 * case["--hoist-to"]
        assert abs(state[1]) <= 1e-6 * case["--max-speed"]
        assert abs(state[3]) <= 1e-6 * case["--hoist-speed"]
        # the hoisting pendulum's rule (as the scene's): residual sway within 1e-3 deg; the
        # grid answer (RK4, not refined) leaves 1e-8 to 1e-6 rad, as crane_ocp's CVODES finds
        # (on its merged arcs; the two integrations agree to about 1e-9 rad)
        assert math.hypot(state[4], state[5] / w) <= math.radians(bench.SCENE_SWAY_DEG), state
        assert math.hypot(state[4], state[5] / w) == pytest.approx(result.residual_sway,
                                                                   rel=1e-2, abs=1e-8)
        assert np.max(np.abs(inputs[0])) <= case["--max-accel"] * (1 + 1e-9)
        assert np.max(np.abs(inputs[1])) <= case["--hoist-accel"] * (1 + 1e-9)
        bound = bench.rigid_body_time(case["--distance"], case["--max-speed"],
                                      case["--max-accel"])
        assert grid.final_time >= bound


def _rk4_linear_hoisting(state, acceleration, rope_acceleration, duration, steps):
    """Model (25): l phi'' + 2 l' phi' + g phi = -x''."""
    def rhs(s):
        return np.array([s[1], acceleration, s[3], rope_acceleration, s[5],
                         -(2 * s[3] * s[5] + 9.81 * s[4] + acceleration) / s[2]])

    h = duration / steps
    for _ in range(steps):
        k1 = rhs(state)
        k2 = rhs(state + h / 2 * k1)
        k3 = rhs(state + h / 2 * k2)
        k4 = rhs(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def test_the_campaign_table_counts_every_outcome():
    outcomes = [bench.Outcome("transfer", 0, "crane-ocp transfer a", "certified", 0, 1.0),
                bench.Outcome("transfer", 1, "crane-ocp transfer b", "not certified", 1, 3.0,
                              message="solver failed"),
                bench.Outcome("transfer", 2, "crane-ocp transfer c", "certified", 0, 2.0,
                              ["speed bound: 3.1 > 3"])]
    text = bench.campaign_table(outcomes, "python benchmarks/reliability.py --cases 3")
    assert "| transfer | 3 | 2 | 1 | 0 | 0 | 0 | 1 | 2.0 |" in text and "| - |" in text
    assert "`crane-ocp transfer b`" in text and "speed bound" in text
    assert "`crane-ocp transfer a`" not in text
