"""Inputs and outputs checked before any work, and exit codes that mean what they say.

Exit 2 names the parameter the user gave; an output path that cannot be written is refused
before the solve; a flag of another model is refused rather than ignored; a grid the user did
not give is sized for the move instead of being refused in the name of ``--intervals``.
"""

from __future__ import annotations

import argparse
import json

import pytest

from crane_ocp.cli import drive
from crane_ocp.cli.main import main
from crane_ocp.problem import MIN_INTERVALS_PER_PERIOD
from crane_ocp.problems.double_pendulum import DoublePendulumSpec
from crane_ocp.problems.drive import JerkSpec

UNWRITABLE = "/proc/crane_ocp_cannot_write_here/out.csv"


@pytest.mark.parametrize(("argv", "named"), [
    (["crane3d", "--start", "0", "0", "20", "--target", "1e308", "10", "12"], "target[0]"),
    (["crane3d", "--start", "0", "1e9", "20", "--target", "5", "10", "12"], "start[1]"),
    (["crane3d", "--start", "0", "0", "1e6", "--target", "5", "10", "12"], "start[2]"),
    (["transfer", "--distance", "10", "--rope-length", "5", "--rigging-length", "5"],
     "--rigging-length"),
    (["transfer", "--distance", "10", "--rope-length", "5", "--mass-ratio", "2"], "--mass-ratio")])
def test_invalid_input_exits_2_naming_the_parameter(capsys, argv, named):
    assert main(argv) == 2
    assert named in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["transfer", "--model", "double-pendulum", "--export", UNWRITABLE],
    ["transfer", "--max-jerk", "1", "--sample-time", "0.01", "--export", UNWRITABLE],
    ["scene", "--export", UNWRITABLE, "scene.json"],
    ["robustness", "--table", UNWRITABLE]])
def test_unwritable_outputs_are_refused_before_any_solve(capsys, argv):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert "cannot be created or written" in capsys.readouterr().err


def _args(**given: float | None) -> argparse.Namespace:
    values = {"intervals": None, "max_jerk": 1.0, "distance": 50.0, "rope_length": 20.0,
              "max_speed": 3.0, "max_accel": 1.0, "gravity": 9.81, "mode": "bang-bang"}
    return argparse.Namespace(**{**values, **given})


def test_the_jerk_limited_grid_is_sized_for_a_long_move():
    """A 400 m move on a 2 m rope needs more than the tuned 150 intervals: without
    ``--intervals`` the grid is sized (MIN_INTERVALS_PER_PERIOD per period over the S-curve's
    time), with it the user's N is kept and the rule names ``intervals``."""
    args = _args(distance=400.0, rope_length=2.0)
    spec = JerkSpec("transfer", 400.0, 2.0, 3.0, 1.0, 1.0)
    shortest, period = spec.resolution_span()
    n = drive.grid_size(args, "transfer")
    assert n == -(-MIN_INTERVALS_PER_PERIOD * shortest // period) > 150
    assert spec.require_resolution(n) == n
    assert drive.grid_size(_args(intervals=150), "transfer") == 150
    assert drive.grid_size(_args(), "transfer") == 150  # the tuned grid where it suffices
    with pytest.raises(ValueError, match="intervals"):
        spec.require_resolution(150)


def test_the_double_pendulum_grid_is_sized_without_intervals(capsys):
    """A 60 m move whose fast mode needs more than 150 intervals solves without
    ``--intervals`` (the default grid used to be refused naming it)."""
    argv = ["transfer", "--model", "double-pendulum", "--distance", "60", "--rope-length",
            "8", "--rigging-length", "1", "--max-speed", "2", "--max-accel", "1",
            "--no-refine", "--json"]
    probe = DoublePendulumSpec(60.0, 8.0, 1.0, 4.0, 2.0, 1.0, intervals=10**9)
    needed = -(-MIN_INTERVALS_PER_PERIOD * probe.resolution_span()[0] // probe.resolution_span()[1])
    assert needed > 150  # the old default grid was refused for this move
    code = main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    assert json.loads(out.out)["grid"]["intervals"] == probe.sized_intervals() == needed
