"""The package's public face: every name in ``crane_ocp.__all__`` resolves, nothing heavy is
imported by ``import crane_ocp`` (names load their module on first use), and functions named
like their modules stay functions."""

from __future__ import annotations

import subprocess
import sys

import crane_ocp


def test_every_public_name_resolves():
    missing = [name for name in crane_ocp.__all__ if getattr(crane_ocp, name, None) is None]
    assert not missing
    assert set(crane_ocp.__all__) <= set(dir(crane_ocp))


def test_import_loads_no_engine_problem_or_plot_module():
    code = ("import sys, crane_ocp; heavy = [m for m in sys.modules if m.startswith("
            "('crane_ocp.problems', 'crane_ocp.transcription', 'crane_ocp.plots', "
            "'crane_ocp.structure', 'matplotlib'))]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_functions_named_like_their_modules_stay_functions():
    import crane_ocp.simulate
    import crane_ocp.sweep  # noqa: F401  (the import sets the module on the package)

    assert callable(crane_ocp.simulate) and crane_ocp.simulate.__module__ == "crane_ocp.simulate"
    assert callable(crane_ocp.sweep) and crane_ocp.sweep.__module__ == "crane_ocp.sweep"
    assert crane_ocp.models.__name__ == "crane_ocp.models"  # subpackages load on use


def test_unknown_names_raise_attribute_error():
    try:
        crane_ocp.no_such_name  # noqa: B018
    except AttributeError as error:
        assert "no_such_name" in str(error)
    else:
        raise AssertionError("no AttributeError")


def test_type_checking_imports_and_all_name_every_export():
    import ast
    from pathlib import Path

    tree = ast.parse(Path(crane_ocp.__file__).read_text())
    guarded = next(node for node in tree.body if isinstance(node, ast.If))
    imported = {f"{node.module}:{alias.name}" for node in guarded.body
                if isinstance(node, ast.ImportFrom) for alias in node.names}
    assert imported == {f"{module}:{name}" for name, module in crane_ocp._EXPORTS.items()}
    assert sorted(crane_ocp.__all__) == sorted(crane_ocp._EXPORTS)
