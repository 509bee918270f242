"""Seeded smoke test of the scene family across its declared domain (issue 19).

Random in-domain scenes (:func:`crane_ocp.domains.random_scene`, the campaign's, one of each
stack count), each solved and checked independently of crane_ocp's engine: the exported
trajectory's inputs integrated by this file's own RK4 on the nonlinear hoisting pendulum
(``l phi'' + 2 l' phi' + g sin(phi) = -x'' cos(phi)``, numpy only), the load path recomputed
from that integration, and from it the clearance over every stack, the residual sway and the
terminal state. The full campaign (200 cases) is ``benchmarks/reliability.py``.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from crane_ocp.domains import random_scene
from crane_ocp.export import export_scene
from crane_ocp.problems.scene import CLEARANCE_TOLERANCE, scene_from_dict, solve_scene
from crane_ocp.problems.scene.results import SWAY_LIMIT

#: Seed of the smoke scenes (not the one the solver was tuned on).
SEED = 20261221
#: RK4 step (s) of the independent integration: w h <= 1.81 * 0.002 at the shortest rope
#: (3 m), so its global error (~ (w h)^4 per period) is far below the checked tolerances.
STEP = 0.002


def _scenes() -> list[dict]:
    """The first drawn scene with 1, 2 and 3 stacks."""
    rng = np.random.default_rng(SEED)
    found: dict[int, dict] = {}
    while len(found) < 3:
        data = random_scene(rng)
        found.setdefault(len(data["obstacles"]), data)
    return [found[k] for k in sorted(found)]


SCENES = _scenes()


def _derivative(state: np.ndarray, u: float, w: float, g: float) -> np.ndarray:
    x, v, l, dl, phi, dphi = state
    return np.array([v, u, dl, w, dphi, -(2 * dl * dphi + g * math.sin(phi) + u * math.cos(phi))
                     / l])


def _rk4(data: dict, durations: np.ndarray, inputs: np.ndarray, g: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """Times and states (rows) of the piecewise-constant ``inputs`` from the scene's start at
    rest, RK4 steps of at most :data:`STEP` inside each interval."""
    state = np.array([data["trolley"]["start_m"], 0.0, data["hoist"]["start_rope_m"], 0.0, 0.0,
                      0.0])
    times, states, now = [0.0], [state], 0.0
    for dt, (u, w) in zip(durations, inputs.T, strict=True):
        steps = max(1, math.ceil(dt / STEP))
        h = dt / steps
        for _ in range(steps):
            k1 = _derivative(state, u, w, g)
            k2 = _derivative(state + 0.5 * h * k1, u, w, g)
            k3 = _derivative(state + 0.5 * h * k2, u, w, g)
            k4 = _derivative(state + h * k3, u, w, g)
            state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            now += h
            times.append(now)
            states.append(state)
    return np.array(times), np.array(states).T


def test_the_smoke_scenes_have_one_two_and_three_stacks():
    # the generator's domain itself: tests/test_reliability.py
    assert [len(d["obstacles"]) for d in SCENES] == [1, 2, 3]


@pytest.mark.parametrize("data", SCENES, ids=["1 stack", "2 stacks", "3 stacks"])
def test_random_scene_answers_and_passes_an_independent_check(data, tmp_path):
    scene = scene_from_dict(data)
    result = solve_scene(scene, starts=("straight", "just-clear"), baselines=False)
    assert result.success and result.checks_passed, result.status
    # the exported trajectory is the reported plan: its trolley acceleration column is the
    # plan's input at the exported times (interval ends belong to either neighbour)
    path = export_scene(result, tmp_path / "move.csv")
    with open(path) as f:
        rows = list(csv.DictReader(f))
    times = np.array([float(r["time_s"]) for r in rows])
    exported = np.array([float(r["acceleration_m_s2"]) for r in rows])
    profile = result.profile
    edges = profile.boundaries
    inside = np.min(np.abs(times[:, None] - edges[None, :]), axis=1) > 1e-9
    assert np.max(np.abs(exported[inside] - profile(times[inside])[0])) <= 1e-12
    # the test's own RK4 of the plan's inputs on the nonlinear hoisting pendulum
    g = scene.gravity
    t, states = _rk4(data, profile.durations, profile.values, g)
    x, v, rope, rope_speed, phi, rate = states
    load_x, load_y = x + rope * np.sin(phi), scene.rail_height_m - rope * np.cos(phi)
    # terminal state: at the target at rest (the RK4 grid of the optimiser against this one:
    # 1e-6 m, m/s), residual sway below SWAY_LIMIT (1e-3 deg)
    end = [scene.trolley.end_m, 0.0, scene.hoist.end_rope_m, 0.0]
    assert np.max(np.abs(states[:4, -1] - end)) <= 1e-6
    assert math.hypot(phi[-1], rate[-1] / math.sqrt(g / rope[-1])) <= SWAY_LIMIT
    # clearance over each stack recomputed from this load path, sample by sample. The
    # package's dense check samples 12 points per interval; between its samples the height can
    # dip by at most max|y''| dt^2 / 8 (dt its longest sample spacing), which this denser path
    # may find: that is the only allowance beyond CLEARANCE_TOLERANCE.
    spacing = float(np.max(profile.durations)) / 12
    curvature = float(np.max(np.abs(np.diff(load_y, 2)))) / STEP**2
    allowance = CLEARANCE_TOLERANCE + curvature * spacing**2 / 8
    rope_limits = (scene.hoist.min_rope_m, scene.hoist.max_rope_m)
    assert rope_limits[0] - 1e-6 <= rope.min() and rope.max() <= rope_limits[1] + 1e-6
    assert np.max(np.abs(v)) <= scene.trolley.max_speed_m_s + 1e-6
    assert np.max(np.abs(rope_speed)) <= scene.hoist.max_speed_m_s + 1e-6
    over_any = False
    for ob in scene.obstacles:
        over = (load_x >= ob.from_m) & (load_x <= ob.to_m)
        if np.any(over):
            over_any = True
            assert float(np.min(load_y[over] - ob.height_m)) >= scene.clearance_m - allowance
    assert over_any == (result.min_clearance is not None)
    assert load_y.min() > 0.0
