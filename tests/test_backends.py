"""The solver backends and the solver cache use the NLP's public API only, and a build is
reused for another problem only when it is the NLP that problem would build.

The first part parses the sources (:mod:`ast`, nothing imported): the modules that work on a
:class:`~crane_ocp.transcription.nlp.TranscribedProblem` from outside (the IPOPT and Fatrop
backends, the disk cache) import no private name and read no underscore attribute of an object
other than ``self``. The second part checks
:meth:`~crane_ocp.transcription.nlp.TranscribedProblem.reusable_for` against fresh builds.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from crane_ocp.models import linear_pendulum
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.transcription import Exact, MultipleShooting, SolverOptions, build

PACKAGE = Path(__file__).resolve().parents[1] / "crane_ocp" / "transcription"
OUTSIDE_USERS = ("cache.py", "ipopt.py", "fatrop.py")


def private_uses(source: str) -> list[str]:
    """``from crane_ocp... import _name`` and ``obj._name`` with ``obj`` not ``self`` (dunder
    names such as ``casadi.__version__`` are public)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("crane_ocp"):
            found += [f"line {node.lineno}: imports {a.name}" for a in node.names
                      if a.name.startswith("_")]
        elif isinstance(node, ast.Attribute) and node.attr.startswith("_") \
                and not node.attr.startswith("__"):
            owner = node.value
            if not (isinstance(owner, ast.Name) and owner.id == "self"):
                found.append(f"line {node.lineno}: reads {ast.unparse(owner)}.{node.attr}")
    return found


def test_the_check_sees_private_imports_and_attributes():
    source = ("from crane_ocp.transcription.method import _hidden, Method\n"
              "import casadi as ca\n"
              "class A:\n"
              "    def f(self, other):\n"
              "        return self._own, other._theirs, ca.__version__, other.public\n")
    assert private_uses(source) == ["line 1: imports _hidden", "line 5: reads other._theirs"]


@pytest.mark.parametrize("name", OUTSIDE_USERS)
def test_backends_and_cache_use_public_api_only(name):
    assert private_uses((PACKAGE / name).read_text()) == []


# ------------------------------------------------------------------------ reuse of a build
MODEL = linear_pendulum()


def transfer(rope: float) -> Problem:
    """A rest-to-rest minimum-time move of 10 m on the linear pendulum with rope ``rope`` (m);
    every rope length gives the same structure (one model object, no expressions)."""
    rest = {"speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}
    return Problem(MODEL, [Stage(FreeTime(8.0), 40, input_bounds={"acceleration": (-1.0, 1.0)})],
                   initial_state={"position": 0.0, **rest},
                   final_state={"position": 10.0, **rest}, parameters={"rope_length": rope})


def test_a_build_is_reused_only_for_a_problem_with_its_squarings():
    """Exact propagation chooses its squarings from the rope length (the matrix norm): 3 for
    10 m and 20 m, 5 for 2 m. A build for 10 m is not reusable for 2 m; for 20 m it is, and
    solving there gives the fresh build's answer (the same NLP from the same start)."""
    method = MultipleShooting(Exact())
    options = SolverOptions(tolerance=1e-12, constraint_tolerance=1e-12)
    a, b, c = transfer(10.0), transfer(20.0), transfer(2.0)
    assert method.build_choices(a) == method.build_choices(b) != method.build_choices(c)
    built = build(a, method, options=options)
    assert built.reusable_for(a) and built.reusable_for(b)
    assert not built.reusable_for(c)
    reused = built.solve(problem=b)
    fresh = build(b, method, options=options).solve()
    assert reused.success and fresh.success
    assert abs(reused.final_time - fresh.final_time) < 1e-12
    assert fresh.final_time != pytest.approx(built.solve().final_time, abs=1e-3)
