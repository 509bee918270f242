"""The presentation layer's plumbing: one JSON encoder, the drive options as an option group."""

from __future__ import annotations

import argparse
import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest

from crane_ocp.cli import drive
from crane_ocp.cli.main import build_parser
from crane_ocp.errors import InvalidParameterError
from crane_ocp.export import json_default, to_json

PACKAGE = Path(__file__).resolve().parents[1] / "crane_ocp"
ENCODER = PACKAGE / "export.py"
#: ``json.dumps(..., default=repr)`` of the solver cache hashes a description of the build
#: (a cache key, not data for people); it sits below the export layer.
KEY_HASHING = PACKAGE / "transcription" / "cache.py"


def _json_encoders(path: Path) -> list[str]:
    """``def *json_default`` and ``json.dumps``/``json.dump`` calls given ``default=``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.FunctionDef) and node.name.endswith("json_default"):
            found.append(f"{path.name}:{node.lineno} def {node.name}")
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("dumps", "dump")
                and any(k.arg == "default" for k in node.keywords)):
            found.append(f"{path.name}:{node.lineno} json.{node.func.attr}(default=...)")
    return found


def test_one_json_encoder_in_the_package():
    elsewhere = [hit for path in sorted(PACKAGE.rglob("*.py"))
                 if path not in (ENCODER, KEY_HASHING) for hit in _json_encoders(path)]
    assert elsewhere == []
    assert len(_json_encoders(ENCODER)) == 2  # json_default and the call in to_json


def test_json_default_turns_numpy_into_python_values():
    assert json_default(np.int64(3)) == 3 and isinstance(json_default(np.int64(3)), int)
    assert json_default(np.float32(0.5)) == 0.5
    assert json_default(np.bool_(True)) is True
    assert json_default(np.float32(math.nan)) is None
    assert json_default(np.float64(math.inf)) is None
    assert json_default(np.arange(3)) == [0, 1, 2]
    assert json_default(Path("a/b")) == str(Path("a/b"))
    text = to_json({"n": np.int64(2), "x": np.array([0.25, 1.5]), "s": "t"}, indent=None)
    assert text == '{"n": 2, "x": [0.25, 1.5], "s": "t"}'
    assert json.loads(to_json({"a": [1, 2]})) == {"a": [1, 2]}


def _parse(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(list(argv))


def test_drive_options_are_an_option_group_of_transfer_and_accel():
    args = _parse("transfer", "--max-jerk", "2", "--distance", "30", "--rope-length", "10")
    assert drive.requested(args)
    spec = drive.spec(args, "transfer")
    assert (spec.kind, spec.distance, spec.rope_length, spec.max_jerk) == (
        "transfer", 30.0, 10.0, 2.0)
    assert not drive.requested(_parse("transfer"))
    assert drive.requested(_parse("accel", "--sample-time", "0.05"))
    parser = argparse.ArgumentParser()
    drive.add_arguments(parser, export=True)
    given = parser.parse_args(["--max-jerk", "1", "--drive-time-constant", "0.2",
                               "--sample-time", "0.01", "--export", "plan.st"])
    assert vars(given) == {"max_jerk": 1.0, "drive_time_constant": 0.2, "sample_time": 0.01,
                           "export": "plan.st"}
    with pytest.raises(InvalidParameterError, match="--sample-time"):
        drive.validate(_parse("transfer", "--sample-time", "-1"), "transfer")
    with pytest.raises(InvalidParameterError, match="--max-jerk"):
        drive.requested(_parse("transfer", "--model", "double-pendulum", "--max-jerk", "1"))


def test_drive_run_is_a_deprecated_alias_of_the_commands():
    with pytest.warns(DeprecationWarning, match="run_drive"):
        run = drive.run
    assert callable(run)
    with pytest.raises(AttributeError):
        drive.no_such_name  # noqa: B018
