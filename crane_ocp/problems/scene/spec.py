"""The scene: trolley, hoist, stacks and clearance (all SI), validated once; from JSON or
built directly."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_ocp.errors import (
    InfeasibleProblemError,
    InvalidParameterError,
    require_finite,
    require_nonnegative,
    require_positive,
)
from crane_ocp.models import GRAVITY

CLEARANCE_TOLERANCE = 1e-6
#: The starts of the multi-start, in order: the engine's straight-line guess, the sequential
#: move, high over the stacks (lift to the shortest rope), just clear of each stack.
START_NAMES = ("straight", "sequential", "high", "just-clear")


@dataclass(frozen=True)
class TrolleyLimits:
    """Trolley travel: start and end position (m), speed (m/s) and acceleration (m/s^2).

    Parameters
    ----------
    start_m, end_m : float
        Trolley position at the start and at the end of the move (m).
    max_speed_m_s, max_accel_m_s2 : float
        Largest trolley speed (m/s) and acceleration (m/s^2), > 0.
    """

    start_m: float
    end_m: float
    max_speed_m_s: float
    max_accel_m_s2: float


@dataclass(frozen=True)
class HoistLimits:
    """Hoist: start and end rope length, rope limits (m), rope speed (m/s) and acceleration
    (m/s^2) limits.

    Parameters
    ----------
    start_rope_m, end_rope_m : float
        Rope length at the start and at the end of the move (m).
    min_rope_m, max_rope_m : float
        Shortest and longest admissible rope (m).
    max_speed_m_s, max_accel_m_s2 : float
        Largest rope speed ``|l'|`` (m/s) and acceleration ``|l''|`` (m/s^2), > 0.
    """

    start_rope_m: float
    end_rope_m: float
    min_rope_m: float
    max_rope_m: float
    max_speed_m_s: float
    max_accel_m_s2: float


@dataclass(frozen=True)
class Obstacle:
    """A stack occupying ``from_m <= x <= to_m`` (m) from the ground up to ``height_m`` (m).

    Parameters
    ----------
    from_m, to_m : float
        Extent of the stack along the rail (m), ``from_m <= to_m``.
    height_m : float
        Height of the stack above the ground (m).
    """

    from_m: float
    to_m: float
    height_m: float


@dataclass(frozen=True)
class Scene:
    """A container-terminal move, validated once (fields as in the JSON file, SI units).

    Parameters
    ----------
    rail_height_m : float
        Height of the trolley rail above the ground (m).
    trolley : TrolleyLimits
        Trolley travel and limits.
    hoist : HoistLimits
        Rope lengths and hoist limits.
    obstacles : sequence of Obstacle
        Non-overlapping stacks.
    clearance_m : float
        Smallest vertical distance of the load above a stack (m), >= 0.
    overlap_margin_m : float
        Horizontal safety margin of the ``overlapped`` baseline (m), >= 0.
    gravity : float
        g (m/s^2).

    Raises
    ------
    InvalidParameterError, InfeasibleProblemError
        Naming the field (``"hoist.max_rope_m"``, ``"obstacles[1].height_m"``) and the rule.
    """

    rail_height_m: float
    trolley: TrolleyLimits
    hoist: HoistLimits
    obstacles: tuple[Obstacle, ...] = ()
    clearance_m: float = 0.0
    overlap_margin_m: float = 2.0
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        for name, rule in (("rail_height_m", require_positive), ("clearance_m",
                           require_nonnegative), ("overlap_margin_m", require_nonnegative),
                           ("gravity", require_positive)):
            object.__setattr__(self, name, rule(name, getattr(self, name)))
        for name, kind in (("trolley", TrolleyLimits), ("hoist", HoistLimits)):
            if not isinstance(getattr(self, name), kind):
                raise InvalidParameterError(name, f"must be a {kind.__name__}",
                                            getattr(self, name))
        t, h, rail = self.trolley, self.hoist, self.rail_height_m
        start = require_finite("trolley.start_m", t.start_m)
        end = require_finite("trolley.end_m", t.end_m)
        if start == end:
            raise InvalidParameterError("trolley.end_m", "must differ from trolley.start_m "
                                        "(a scene is a trolley move)", end)
        require_positive("trolley.max_speed_m_s", t.max_speed_m_s)
        require_positive("trolley.max_accel_m_s2", t.max_accel_m_s2)
        lo = require_positive("hoist.min_rope_m", h.min_rope_m)
        hi = require_positive("hoist.max_rope_m", h.max_rope_m)
        if hi <= lo:
            raise InvalidParameterError("hoist.max_rope_m", f"must be > hoist.min_rope_m = "
                                        f"{lo:g} m", hi)
        if hi >= rail:
            raise InfeasibleProblemError("hoist.max_rope_m", f"must be < rail_height_m = "
                                         f"{rail:g} m (the load would touch the ground)", hi)
        for label in ("start_rope_m", "end_rope_m"):
            value = require_finite(f"hoist.{label}", getattr(h, label))
            if not lo <= value <= hi:
                raise InfeasibleProblemError(f"hoist.{label}", f"must lie in [hoist.min_rope_m,"
                                             f" hoist.max_rope_m] = [{lo:g}, {hi:g}] m", value)
        require_positive("hoist.max_speed_m_s", h.max_speed_m_s)
        require_positive("hoist.max_accel_m_s2", h.max_accel_m_s2)
        obstacles = tuple(self.obstacles)
        object.__setattr__(self, "obstacles", obstacles)
        highest = rail - lo - self.clearance_m
        for i, ob in enumerate(obstacles):
            if not isinstance(ob, Obstacle):
                raise InvalidParameterError(f"obstacles[{i}]", "must be an Obstacle", ob)
            a = require_finite(f"obstacles[{i}].from_m", ob.from_m)
            b = require_finite(f"obstacles[{i}].to_m", ob.to_m)
            if b <= a:
                raise InvalidParameterError(f"obstacles[{i}].to_m", f"must be > from_m = "
                                            f"{a:g} m", b)
            if require_positive(f"obstacles[{i}].height_m", ob.height_m) >= highest:
                raise InfeasibleProblemError(
                    f"obstacles[{i}].height_m", f"the load cannot clear it: at most "
                    f"rail_height_m - hoist.min_rope_m - clearance_m = {highest:g} m",
                    ob.height_m)
            for j, other in enumerate(obstacles[:i]):
                if a <= other.to_m and other.from_m <= b:
                    raise InvalidParameterError(
                        f"obstacles[{i}]", f"overlaps obstacles[{j}]; merge them into "
                        "non-overlapping stacks", [a, b])
        for label, x, rope in (("start", start, h.start_rope_m), ("end", end, h.end_rope_m)):
            for i, ob in enumerate(obstacles):
                if ob.from_m <= x <= ob.to_m and rail - rope < ob.height_m + self.clearance_m:
                    raise InfeasibleProblemError(
                        f"hoist.{label}_rope_m", f"the load at the {label} (x = {x:g} m) is "
                        f"inside obstacles[{i}] plus clearance_m: the rope must be <= "
                        f"{self.clearing_rope(ob):g} m", rope)

    @property
    def direction(self) -> float:
        """+1 when the trolley moves towards larger x, else -1."""
        return 1.0 if self.trolley.end_m > self.trolley.start_m else -1.0

    @property
    def distance(self) -> float:
        """Travel distance (m), > 0."""
        return abs(self.trolley.end_m - self.trolley.start_m)

    def along(self, x: float) -> float:
        """Travel coordinate of a position: distance from the start in the travel direction.

        Parameters
        ----------
        x : float
            Trolley position (m).
        """
        return self.direction * (x - self.trolley.start_m)

    def spans(self) -> list[tuple[float, float, Obstacle]]:
        """Every obstacle as ``(near edge, far edge, obstacle)`` in travel coordinates (m),
        sorted along the travel."""
        edges = [sorted((self.along(ob.from_m), self.along(ob.to_m))) for ob in self.obstacles]
        return sorted(((a, b, ob) for (a, b), ob in zip(edges, self.obstacles, strict=True)),
                      key=lambda item: item[0])

    def crossed(self) -> list[tuple[float, float, Obstacle]]:
        """The obstacles the move passes over (their span meets ``[0, distance]``)."""
        return [(a, b, ob) for a, b, ob in self.spans() if b >= 0.0 and a <= self.distance]

    def clearing_rope(self, obstacle: Obstacle) -> float:
        """Longest rope (m) whose hanging load clears ``obstacle`` by ``clearance_m``.

        Parameters
        ----------
        obstacle : Obstacle
            One of the scene's stacks.
        """
        return self.rail_height_m - obstacle.height_m - self.clearance_m


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidParameterError(name, "must be a number (SI units)", value)
    return require_finite(name, value)


def _keys(kind: type) -> list[str]:
    return [f.name for f in dataclasses.fields(kind)]


def _require_fields(prefix: str, data: Mapping[str, Any], keys: list[str],
                    required: list[str]) -> None:
    """Refuse a field of ``data`` outside ``keys`` or a missing one of ``required``, named
    with ``prefix`` (``"hoist."``)."""
    unknown = sorted(set(data) - set(keys))
    if unknown:
        raise InvalidParameterError(prefix + unknown[0], "unknown field; known: "
                                    + ", ".join(keys), data[unknown[0]])
    missing = [k for k in required if k not in data]
    if missing:
        raise InvalidParameterError(prefix + missing[0], "is required", None)


def _record(name: str, data: Any, kind: type) -> dict[str, float]:
    keys = _keys(kind)
    if not isinstance(data, Mapping):
        raise InvalidParameterError(name, "must be an object {" + ", ".join(keys) + "}", data)
    _require_fields(f"{name}.", data, keys, keys)
    return {k: _number(f"{name}.{k}", data[k]) for k in keys}


def scene_from_dict(data: Any) -> Scene:
    """A :class:`Scene` from a mapping shaped like the JSON file, validated.

    Parameters
    ----------
    data : mapping
        ``rail_height_m``, ``trolley``, ``hoist``, optional ``obstacles``, ``clearance_m``,
        ``overlap_margin_m``, ``gravity``.

    Returns
    -------
    Scene

    Raises
    ------
    InvalidParameterError, InfeasibleProblemError
        Naming the field and the rule.
    """
    if not isinstance(data, Mapping):
        raise InvalidParameterError("scene", "must be a JSON object", type(data).__name__)
    _require_fields("", data, sorted(_keys(Scene)), ["hoist", "rail_height_m", "trolley"])
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise InvalidParameterError("obstacles", "must be a list of objects", obstacles)
    return Scene(obstacles=tuple(Obstacle(**_record(f"obstacles[{i}]", item, Obstacle))
                                 for i, item in enumerate(obstacles)),
                 **{k: _number(k, data[k]) for k in ("clearance_m", "overlap_margin_m",
                                                     "gravity") if k in data},
                 rail_height_m=_number("rail_height_m", data["rail_height_m"]),
                 trolley=TrolleyLimits(**_record("trolley", data["trolley"], TrolleyLimits)),
                 hoist=HoistLimits(**_record("hoist", data["hoist"], HoistLimits)))


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a scene JSON file.

    Parameters
    ----------
    path : str or path-like
        A JSON file with the fields of :class:`Scene`.

    Returns
    -------
    Scene

    Raises
    ------
    InvalidParameterError
        Unreadable file, invalid JSON, or a field breaking a rule (named).
    """
    try:
        data = json.loads(Path(path).read_text())
    except OSError as error:
        raise InvalidParameterError("FILE", f"cannot be read: {error.strerror}",
                                    str(path)) from None
    except json.JSONDecodeError as error:
        raise InvalidParameterError("FILE", f"is not valid JSON: {error.msg} at line "
                                    f"{error.lineno} column {error.colno}", str(path)) from None
    return scene_from_dict(data)
