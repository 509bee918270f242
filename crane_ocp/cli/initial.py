"""The measured state a move starts from: an option group of every command that plans a move.

A crane is rarely planned from rest: the operator moves the target mid-move, the load already
swings, the trolley is moving. Each state of the command's model that may start anywhere gets one
flag, ``--initial-<name>``, in the state's SI unit except angles, which people give in degrees
(``--initial-sway-deg``, ``--initial-sway-rate-deg-s``); every flag defaults to 0 (rest). The
values become the ``initial_state`` of :func:`crane_ocp.problems.pipeline.solve`, which poses
them once for every problem; the target stays where the command puts it (``--distance`` from
the origin).

:func:`add_arguments` adds the flags of the named states; :func:`initial_state` reads them back
in SI units (empty at rest, so a move from rest is exactly the problem as formulated).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from crane_ocp.errors import InvalidParameterError, require_finite

__all__ = ["StateFlag", "STATE_FLAGS", "add_arguments", "initial_state", "sway_limit"]


@dataclass(frozen=True)
class StateFlag:
    """The flag of one model state.

    Attributes
    ----------
    flag : str
        The option (``--initial-...``).
    unit : str
        The unit the user gives (``"m"``, ``"m/s"``, ``"deg"``, ``"deg/s"``).
    to_si : float
        Factor from :attr:`unit` to the state's SI unit (``pi / 180`` for degrees).
    what : str
        What the state is, for ``--help``.
    largest : float
        Largest magnitude accepted, in :attr:`unit` (beyond it the move is not a crane's).
    """

    flag: str
    unit: str
    to_si: float
    what: str
    largest: float

    @property
    def dest(self) -> str:
        """The argparse destination of :attr:`flag`."""
        return self.flag.lstrip("-").replace("-", "_")


_DEG = math.pi / 180.0

#: The flag of each model state that a move may start from (state names of
#: :mod:`crane_ocp.models`).
STATE_FLAGS: Mapping[str, StateFlag] = {
    "position": StateFlag("--initial-position", "m", 1.0, "trolley position", 1e7),
    "speed": StateFlag("--initial-speed", "m/s", 1.0,
                       "trolley speed (negative: away from the target)", 1e3),
    "acceleration": StateFlag("--initial-acceleration", "m/s^2", 1.0,
                              "trolley acceleration (with --max-jerk)", 1e6),
    "sway_angle": StateFlag("--initial-sway-deg", "deg", _DEG,
                            "sway angle of the rope from the vertical, phi'' = -(g/l) phi - a/l",
                            60.0),
    "sway_rate": StateFlag("--initial-sway-rate-deg-s", "deg/s", _DEG, "sway rate", 360.0),
    "rope_speed": StateFlag("--initial-rope-speed", "m/s", 1.0, "rope speed (hoisting)", 1e3),
    "hook_angle": StateFlag("--initial-hook-sway-deg", "deg", _DEG, "hook sway angle", 60.0),
    "hook_rate": StateFlag("--initial-hook-sway-rate-deg-s", "deg/s", _DEG, "hook sway rate",
                           360.0),
    "payload_angle": StateFlag("--initial-payload-sway-deg", "deg", _DEG,
                               "payload sway angle (from the vertical)", 60.0),
    "payload_rate": StateFlag("--initial-payload-sway-rate-deg-s", "deg/s", _DEG,
                              "payload sway rate", 360.0),
    # the 3D crane (crane_ocp.problems.crane3d.spec.MOTIONS: its drives' speeds and the swing
    # outputs asin((X - x)/l), asin((Y - y)/l) of overhead_crane, from which the load is placed)
    "trolley_speed": StateFlag("--initial-trolley-speed", "m/s", 1.0, "trolley speed", 1e3),
    "girder_speed": StateFlag("--initial-girder-speed", "m/s", 1.0, "girder speed", 1e3),
    "swing_x": StateFlag("--initial-sway-x-deg", "deg", _DEG,
                         "swing along the trolley axis, asin((X - x)/l)", 60.0),
    "swing_x_rate": StateFlag("--initial-sway-x-rate-deg-s", "deg/s", _DEG,
                              "swing rate along the trolley axis", 360.0),
    "swing_y": StateFlag("--initial-sway-y-deg", "deg", _DEG,
                         "swing along the girder axis, asin((Y - y)/l)", 60.0),
    "swing_y_rate": StateFlag("--initial-sway-y-rate-deg-s", "deg/s", _DEG,
                              "swing rate along the girder axis", 360.0),
}


def add_arguments(parser: argparse.ArgumentParser, states: Sequence[str]) -> None:
    """Add ``--initial-...`` for each of ``states``, defaulting to 0 (rest).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    states : sequence of str
        Model state names, keys of :data:`STATE_FLAGS`.
    """
    group = parser.add_argument_group(
        "initial state", "the measured state the move starts from (default: at rest)")
    for name in states:
        flag = STATE_FLAGS[name]
        unit = flag.unit.replace("/", "_").replace("^", "")
        group.add_argument(flag.flag, type=float, default=0.0, metavar=unit.upper(),
                           help=f"{flag.what} at the start ({flag.unit}; default: 0)")


def initial_state(args: argparse.Namespace, states: Sequence[str]) -> dict[str, float]:
    """The initial state the flags give, in SI units by state name; empty at rest.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    states : sequence of str
        The states :func:`add_arguments` added.

    Raises
    ------
    InvalidParameterError
        A value that is not finite, or larger in magnitude than :attr:`StateFlag.largest`
        (the message names the flag).
    """
    given = {}
    for name in states:
        flag = STATE_FLAGS[name]
        value = require_finite(flag.flag, getattr(args, flag.dest))
        if abs(value) > flag.largest:
            raise InvalidParameterError(flag.flag, f"must lie in [-{flag.largest:g}, "
                                        f"{flag.largest:g}] {flag.unit}", value)
        given[name] = value * flag.to_si
    return given if any(value != 0.0 for value in given.values()) else {}


def sway_limit(args: argparse.Namespace) -> float | None:
    """``--max-sway-deg`` in rad (``None`` when not given), checked before any solve.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (its ``max_sway_deg``).

    Raises
    ------
    InvalidParameterError
        A limit that is not a finite number in (0, 60] deg (the message names the flag).
    """
    degrees = getattr(args, "max_sway_deg", None)
    if degrees is None:
        return None
    value = require_finite("--max-sway-deg", degrees)
    if not 0.0 < value <= 60.0:
        raise InvalidParameterError("--max-sway-deg", "must lie in (0, 60] deg", degrees)
    return math.radians(value)
