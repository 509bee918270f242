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


@pytest.mark.parametrize(("distance", "max_acceleration"), [(4.0, 1.0), (30.0, 0.3)])
def test_a_toy_model_and_problem_in_a_temporary_package(tmp_path, monkeypatch, distance,
                                                        max_acceleration):
    package = tmp_path / "toycrane"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "model.py").write_text(textwrap.dedent(MODEL))
    (package / "problem.py").write_text(textwrap.dedent(PROBLEM))
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        problem = importlib.import_module("toycrane.problem")
        from crane_ocp.problems import pipeline

        spec = problem.ToySpec(distance, max_acceleration)
        result = pipeline.solve(problem.ToyFamily(), spec, intervals=40)
        exact = 2.0 * math.sqrt(distance / max_acceleration)
        assert result.success and result.certified
        # the refinement propagates the arcs exactly: the closed form to rounding
        assert result.solution.final_time == pytest.approx(exact, rel=1e-9)
        switches = result.refinement.structure.nonempty().boundaries
        assert len(switches) == 1 and switches[0] == pytest.approx(exact / 2, rel=1e-9)
        assert result.as_dict()["final_time_s"] == result.solution.final_time
        with pytest.raises(ValueError, match="distance"):
            problem.ToySpec(-1.0, 1.0)
    finally:
        for name in [m for m in sys.modules if m.startswith("toycrane")]:
            del sys.modules[name]
