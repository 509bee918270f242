"""The two recipes of CONTRIBUTING.md, followed in a temporary package.

A toy crane model (a trolley without a load, a double integrator) is written as one model file,
and a ready-made problem on it (rest-to-rest in minimum time) as one problem file with a spec, a
:class:`~crane_ocp.problems.pipeline.Family` and a result. The pipeline solves it, and the answer
is compared with the closed form ``T = 2 sqrt(D / a_max)`` and its single switch at ``T / 2``
(the bang-bang optimum of the minimum principle).
"""

from __future__ import annotations

import importlib
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "CONTRIBUTING.md"

MODEL = '''
import crane_ocp as co


def trolley():
    """A trolley alone: position (m) and speed (m/s), driven by its acceleration (m/s^2)."""
    return co.custom_model("toy_trolley", [("position", "m"), ("speed", "m/s")],
                           [("acceleration", "m/s^2")], lambda x, u, p: [x[1], u[0]])
'''

PROBLEM = '''
import math
from dataclasses import dataclass, field

from crane_ocp.errors import require_positive
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems.pipeline import Family, Run
from crane_ocp.results import RefinedResult
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement
from crane_ocp.transcription import Exact, MultipleShooting

from toycrane.model import trolley


@dataclass(frozen=True)
class ToySpec:
    distance: float
    max_acceleration: float

    def __post_init__(self):
        require_positive("distance", self.distance)
        require_positive("max_acceleration", self.max_acceleration)


@dataclass(frozen=True)
class ToyResult(RefinedResult):
    spec: ToySpec
    grid: Solution = field(repr=False)
    refinement: Refinement | None = field(repr=False)

    def _payload(self):
        return {"final_time_s": self.solution.final_time}


class ToyFamily(Family):
    def __init__(self):
        self.model = trolley()

    def formulate(self, spec, intervals):
        a = spec.max_acceleration
        guess = 2.0 * math.sqrt(spec.distance / a)
        stage = Stage(FreeTime(1.5 * guess, lower=0.0, upper=10.0 * guess),
                      intervals=intervals, input_bounds={"acceleration": (-a, a)})
        return Problem(self.model, [stage], initial_state={"position": 0.0, "speed": 0.0},
                       final_state={"position": spec.distance, "speed": 0.0})

    def template(self, intervals):
        return self.formulate(ToySpec(1.0, 1.0), intervals)

    def grid_method(self):
        return MultipleShooting(Exact())

    def parameters(self, spec):
        return {}

    def assemble(self, run: Run):
        return ToyResult(run.spec, run.grid, run.refinement)
'''


def test_the_recipes_name_their_files():
    text = README.read_text()
    for name in ("Recipe 1: add a crane model", "Recipe 2: add a ready-made problem",
                 "crane_ocp/models/", "crane_ocp/problems/", "Family", "formulate",
                 "template", "assemble", "independent_move", "seeds"):
        assert name in text, name


@pytest.fixture
def toycrane(tmp_path, monkeypatch):
    """The recipes' model and problem files, written in a temporary package and imported."""
    package = tmp_path / "toycrane"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "model.py").write_text(textwrap.dedent(MODEL))
    (package / "problem.py").write_text(textwrap.dedent(PROBLEM))
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        yield importlib.import_module("toycrane.problem")
    finally:
        for name in [m for m in sys.modules if m.startswith("toycrane")]:
            del sys.modules[name]


@pytest.mark.parametrize(("distance", "max_acceleration"), [(4.0, 1.0), (30.0, 0.3)])
def test_a_toy_model_and_problem_in_a_temporary_package(toycrane, distance, max_acceleration):
    from crane_ocp.problems import pipeline

    spec = toycrane.ToySpec(distance, max_acceleration)
    result = pipeline.solve(toycrane.ToyFamily(), spec, intervals=40)
    exact = 2.0 * math.sqrt(distance / max_acceleration)
    assert result.success and result.certified
    # the refinement propagates the arcs exactly: the closed form to rounding
    assert result.solution.final_time == pytest.approx(exact, rel=1e-9)
    switches = result.refinement.structure.nonempty().boundaries
    assert len(switches) == 1 and switches[0] == pytest.approx(exact / 2, rel=1e-9)
    assert result.as_dict()["final_time_s"] == result.solution.final_time
    with pytest.raises(ValueError, match="distance"):
        toycrane.ToySpec(-1.0, 1.0)


def test_named_starts_and_a_dense_check_that_backs_a_constraint_off(toycrane):
    """Recipe 2's optional parts: two named starts, and a dense check that asks for a speed
    band of 0.5 m/s below the formulated 3 m/s limit. Each start is solved at the limit, backed
    off by what the check missed (a round or two), and refined: the trapezoid at 2.5 m/s,
    ``T = D / v + v / a`` (the cruise arc on the speed bound), to rounding."""
    from crane_ocp.problems import pipeline

    class Banded(toycrane.ToyFamily):
        margin_rounds = 3

        def formulate(self, spec, intervals):
            return self.tightened(spec, intervals, 0.0)

        def tightened(self, spec, intervals, margin):
            problem = super().formulate(spec, intervals)
            stage = problem.stages[0].with_(state_bounds={"speed": (-30.0, 3.0 - margin)})
            return problem.with_(stages=[stage])

        def starts(self, spec, problem):
            return {"default": None, "again": None}

        def tighten(self, spec, grid, margin):
            # IPOPT relaxes a bound by up to 1e-8 of its size: 1e-7 m/s is within the check
            shortfall = float(np.max(grid.states[1])) - 2.5
            return None if shortfall <= 1e-7 else margin + shortfall

    spec = toycrane.ToySpec(30.0, 0.5)
    family = Banded()
    attempts = pipeline.GridSolver(family, 40).attempts(spec)
    assert [a.name for a in attempts] == ["default", "again"]
    for attempt in attempts:
        assert attempt.passed and attempt.rounds in (1, 2)
        assert attempt.margin == pytest.approx(0.5, abs=1e-7)
        assert np.max(attempt.grid.states[1]) <= 2.5 + 1e-7
    result = pipeline.solve(family, spec, intervals=40)
    assert result.success and result.certified
    cruise = 3.0 - pipeline.best_attempt(attempts).margin  # 2.5 m/s to the check's 1e-7
    assert result.solution.final_time == pytest.approx(30.0 / cruise + cruise / 0.5, rel=1e-9)
    never = type("Never", (Banded,), {"margin_rounds": 0})()
    (unchecked,) = {a.passed for a in pipeline.GridSolver(never, 40).attempts(spec)}
    assert not unchecked  # no round allowed: the check's failure is reported, not hidden


@pytest.mark.parametrize(("position", "speed"), [(0.0, 1.0), (5.0, -2.0), (27.0, 3.0)])
def test_a_move_from_a_measured_state(toycrane, position, speed):
    """Any family moves from a measured state (the pipeline poses it once): the bang-bang
    optimum of the minimum principle from ``(x0, v0)`` to rest at D with ``|u| <= a``: the
    move brakes (or not) and then goes ``|s|`` in ``2 sqrt(|s| / a)`` (closed forms below);
    the last case, 3 m/s with 3 m to go at 0.5 m/s^2, overshoots and comes back."""
    from crane_ocp.problems import pipeline

    distance, a = 30.0, 0.5
    spec = toycrane.ToySpec(distance, a)
    result = pipeline.solve(toycrane.ToyFamily(), spec, intervals=40,
                            initial_state={"position": position, "speed": speed})
    to_go = distance - position
    if speed * to_go > 0 and speed**2 > 2 * a * abs(to_go):  # overshoots: brake, come back
        exact = abs(speed) / a + 2 * math.sqrt((speed**2 / (2 * a) - abs(to_go)) / a)
    else:  # towards the target with room to stop (or away from it): peak speed vp
        direction = math.copysign(1.0, to_go)
        along = speed * direction
        peak = math.sqrt(along**2 / 2 + a * abs(to_go))
        exact = (2 * peak - along) / a
    assert result.success and result.certified
    assert result.solution.final_time == pytest.approx(exact, rel=1e-9)
    assert result.grid.states[:, 0] == pytest.approx([position, speed], abs=1e-12)
    with pytest.raises(ValueError, match="initial_state"):
        pipeline.solve(toycrane.ToyFamily(), spec, intervals=40,
                       initial_state={"position": math.nan})


def test_the_principle_of_optimality_on_the_toy(toycrane):
    """Started from the state of the optimal plan at time t (the bang-bang from rest, switch at
    T / 2, integrated by hand), the remaining time is T - t."""
    from crane_ocp.problems import pipeline

    distance, a = 30.0, 0.5
    spec = toycrane.ToySpec(distance, a)
    family = toycrane.ToyFamily()
    total = pipeline.solve(family, spec, intervals=40).solution.final_time
    for t in (0.2 * total, 0.45 * total, 0.7 * total):
        left = total - t
        x, v = ((a * t**2 / 2, a * t) if t <= total / 2
                else (distance - a * left**2 / 2, a * left))
        rest = pipeline.solve(family, spec, intervals=40,
                              initial_state={"position": x, "speed": v})
        assert rest.certified
        assert rest.solution.final_time == pytest.approx(left, abs=1e-7)
