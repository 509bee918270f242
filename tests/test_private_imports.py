"""No module imports another module's private names: what crosses a module boundary is public.

Every module under ``crane_ocp/`` is parsed with :mod:`ast` (module-level and function-level
imports alike, nothing is imported). A private import is ``from X import _name`` where ``X`` is
a ``crane_ocp`` module (absolute or relative) and ``_name`` is not a dunder, or any import that
names a private module (a dotted part starting with an underscore, such as
``from crane_ocp.problems import _models`` or ``import crane_ocp.problems._models``). A module
importing from itself cannot happen, so every hit crosses a module boundary.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "crane_ocp"

#: Private imports allowed package-wide (issue 18 brings them from 66 to this).
MAX_PRIVATE_IMPORTS = 5


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_imports(where: str, source_text: str) -> list[str]:
    """``"where:line module name"`` of every import of a private name or module in the module
    at ``where`` (its path relative to the repository root, e.g. ``crane_ocp/x/y.py``)."""
    parts = where.removesuffix(".py").split("/")
    package = parts[:-1]
    found: list[str] = []
    for node in ast.walk(ast.parse(source_text, filename=where)):
        if isinstance(node, ast.Import):
            names = [(alias.name, "") for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            source = ".".join([*base, *([node.module] if node.module else [])])
            names = [(source, alias.name) for alias in node.names]
        else:
            continue
        for source, name in names:
            if source.split(".")[0] != "crane_ocp":
                continue
            if any(_private(part) for part in [*source.split("."), name]):
                found.append(f"{where}:{node.lineno} {source} {name}".rstrip())
    return found


def test_the_count_sees_what_it_must() -> None:
    """Absolute, relative, function-level and private-module imports are all found; public
    names, dunders and third-party private names are not."""
    source = ("from crane_ocp.models.base import _build, Model\n"
              "from . import _hidden\n"
              "from .spec import __all__, Spec\n"
              "import crane_ocp.problems._models\n"
              "from numpy import _core\n"
              "def f():\n    from ..crane3d.link import _regrid\n")
    found = private_imports("crane_ocp/problems/scene/probe.py", source)
    assert [hit.split(" ", 1)[1] for hit in found] == [
        "crane_ocp.models.base _build", "crane_ocp.problems.scene _hidden",
        "crane_ocp.problems._models", "crane_ocp.problems.crane3d.link _regrid"]


def _offenders() -> list[str]:
    return [hit for path in sorted(ROOT.rglob("*.py"))
            for hit in private_imports(path.relative_to(ROOT.parent).as_posix(),
                                       path.read_text())]


def test_private_imports_stay_within_budget() -> None:
    offenders = _offenders()
    assert len(offenders) <= MAX_PRIVATE_IMPORTS, (
        f"{len(offenders)} private imports across modules (budget {MAX_PRIVATE_IMPORTS}):\n"
        + "\n".join(offenders))
