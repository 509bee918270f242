"""The declared domains: the inputs each problem family is tested on (issue 19).

Pure data: for every family of ``crane-ocp`` problems the ranges of its inputs (name, flag,
SI unit, low, high, uniform or log-uniform), the choices drawn among, and a one-line
description. ``benchmarks/reliability.py`` draws its seeded random cases from here
(:meth:`Domain.draw`), ``crane-ocp SUB --help`` names them in its epilog (:func:`epilog`), and
the CLI notes on standard error when a command runs outside them (:func:`outside_note`).
Nothing here solves anything or imports a problem family.

A case is a dict of CLI flags and values: ``{"--rope-length": 12.5, "--mode": "bang-bang"}``
(``None`` for a flag given without a value, a tuple for a flag of several numbers); the
scene's case is ``{"FILE.json": scene}``, the scene as the JSON file holds it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crane_ocp.errors import InvalidParameterError

__all__ = ["DISTRIBUTIONS", "PRESENTATION_FLAGS", "Range", "Choice", "Relation", "Domain",
           "Crane3DDomain", "SceneDomain", "DOMAINS", "domain", "domains_of", "select",
           "epilog", "outside_note", "random_scene", "SCENE_FILE"]

#: How a range is drawn: uniformly, or uniformly in the logarithm.
DISTRIBUTIONS: tuple[str, ...] = ("uniform", "log-uniform")
#: Flags that change what is printed or written, never the problem: allowed with every domain.
PRESENTATION_FLAGS: tuple[str, ...] = ("--json", "--plot", "--export", "--no-cache")
#: The key of the scene file in a scene case.
SCENE_FILE = "FILE.json"
#: Relative slack of :meth:`Range.contains` at the ends of a range (printed values).
_SLACK = 1e-9


@dataclass(frozen=True)
class Range:
    """One declared range of an input.

    Parameters
    ----------
    name : str
        The parameter, full words (``"rope_length"``).
    flag : str
        Its CLI flag (``"--rope-length"``), or how it is read from the flags (crane3d).
    unit : str
        Its SI unit (``"m"``, ``"m/s"``, ``""`` for a ratio).
    low, high : float
        The range, ``0 < low < high`` (of the magnitude when ``signed``).
    distribution : {"uniform", "log-uniform"}
        How :meth:`draw` draws it.
    signed : bool
        Both directions: the magnitude lies in the range, the sign is drawn (half each).
    optional : bool
        Given in half the drawn cases only (absent is inside the domain).
    default : float or None
        The command's value when the flag is not given (then inside the domain too).
    """

    name: str
    flag: str
    unit: str
    low: float
    high: float
    distribution: str = "uniform"
    signed: bool = False
    optional: bool = False
    default: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high)
                and 0.0 < self.low < self.high):
            raise InvalidParameterError(f"Range {self.name!r}", "needs 0 < low < high, finite",
                                        (self.low, self.high))
        if self.distribution not in DISTRIBUTIONS:
            raise InvalidParameterError(f"Range {self.name!r}", f"distribution must be one of "
                                        f"{DISTRIBUTIONS}", self.distribution)

    def draw(self, rng: np.random.Generator) -> float:
        """A value of the range.

        Parameters
        ----------
        rng : numpy.random.Generator
            The source of randomness (seeded by the caller).

        Returns
        -------
        float
            In ``[low, high]`` (its magnitude when ``signed``).
        """
        if self.distribution == "log-uniform":
            value = math.exp(rng.uniform(math.log(self.low), math.log(self.high)))
        else:
            value = float(rng.uniform(self.low, self.high))
        if self.signed and rng.integers(2):
            value = -value
        return float(value)

    def contains(self, value: float) -> bool:
        """True when ``value`` (its magnitude when ``signed``) lies in the range.

        Parameters
        ----------
        value : float
            In the unit of the range.
        """
        try:
            number = float(value)
        except (TypeError, ValueError):
            return False
        if not math.isfinite(number) or (number < 0.0 and not self.signed):
            return False
        magnitude = abs(number)
        return (self.low * (1.0 - _SLACK) <= magnitude <= self.high * (1.0 + _SLACK))

    def span(self) -> str:
        """``0.5-40 m`` (``+-2-30 m`` when signed)."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{'+-' if self.signed else ''}{self.low:g}-{self.high:g}{unit}"

    def describe(self) -> str:
        """``--rope-length 0.5-40 m (log-uniform)``: the flag, the range, its unit and how it
        is drawn when not uniform."""
        extras = [e for e in ((self.distribution if self.distribution != "uniform" else ""),
                              ("in half the cases" if self.optional else "")) if e]
        return f"{self.flag} {self.span()}" + (f" ({', '.join(extras)})" if extras else "")


@dataclass(frozen=True)
class Choice:
    """A flag whose value is drawn among ``options`` (each equally likely).

    Parameters
    ----------
    flag : str
        The CLI flag (``"--mode"``).
    options : tuple of str
        The values drawn.
    """

    flag: str
    options: tuple[str, ...]

    def describe(self) -> str:
        """``--mode bang-bang or bang-off-bang``."""
        return f"{self.flag} {' or '.join(self.options)}"


@dataclass(frozen=True)
class Relation:
    """A rule between inputs of a domain, beside their ranges: the drawn cases keep to it
    (drawn again until they do) and a command that breaks it is outside the domain.

    Parameters
    ----------
    text : str
        The rule for people, in flags (``"--hoist-to at least 1 m from --rope-length"``).
    names : tuple of str
        The parameters (:attr:`Range.name`) it reads; it holds when one is absent.
    holds : callable
        Of the values of :attr:`names`, in order (floats in SI units): True when it holds.
    """

    text: str
    names: tuple[str, ...]
    holds: Callable[..., bool]

    def holds_for(self, values: Mapping[str, Any]) -> bool:
        """True when the inputs ``values`` (by parameter name) keep to the rule.

        Parameters
        ----------
        values : mapping
            By parameter name; a parameter absent leaves the rule holding.
        """
        if not all(name in values for name in self.names):
            return True
        return bool(self.holds(*(float(values[name]) for name in self.names)))


@dataclass(frozen=True)
class Domain:
    """The declared domain of one family of problems.

    Parameters
    ----------
    family : str
        Its name in the campaign (``"jerk-limited"``).
    command : str
        The ``crane-ocp`` subcommand that solves it.
    description : str
        One line: what the family is.
    ranges : tuple of Range
        The drawn inputs.
    choices : tuple of Choice
        Flags drawn among values.
    fixed : mapping of str to tuple of (str or None)
        Flags that select the family, with the values that do (the first is the one given:
        ``{"--model": ("double-pendulum",)}``; ``("pendulum", "linear")`` accepts either).
    exports : str or None
        The suffix of the ``--export`` file every case writes (``"csv"``), or ``None``.
    relations : tuple of Relation
        Rules between the inputs beside their ranges.
    """

    family: str
    command: str
    description: str
    ranges: tuple[Range, ...] = ()
    choices: tuple[Choice, ...] = ()
    fixed: Mapping[str, tuple[str | None, ...]] = field(default_factory=dict)
    exports: str | None = None
    relations: tuple[Relation, ...] = ()

    # ------------------------------------------------------------------ drawing
    def draw_parameters(self, rng: np.random.Generator) -> dict[str, Any]:
        """The drawn inputs by parameter name (before they become flags).

        Parameters
        ----------
        rng : numpy.random.Generator
            Seeded by the caller.
        """
        while True:
            values: dict[str, Any] = {}
            for item in self.ranges:
                given = not item.optional or bool(rng.integers(2))
                value = item.draw(rng)  # drawn either way: the stream does not depend on it
                if given:
                    values[item.name] = value
            for choice in self.choices:
                values[choice.flag] = choice.options[int(rng.integers(len(choice.options)))]
            if all(relation.holds_for(values) for relation in self.relations):
                return values

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """A random case of the domain: CLI flags and their values.

        Parameters
        ----------
        rng : numpy.random.Generator
            Seeded by the caller; the same stream gives the same case.

        Returns
        -------
        dict
            ``{flag: value}``, the selecting flags (:attr:`fixed`) included.
        """
        return self.flags(self.draw_parameters(rng))

    def flags(self, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """The CLI flags of drawn ``parameters`` (:meth:`draw_parameters`).

        Parameters
        ----------
        parameters : mapping
            By parameter name (and flag for the choices).
        """
        case: dict[str, Any] = {flag: values[0] for flag, values in self.fixed.items()}
        for item in self.ranges:
            if item.name in parameters:
                case[item.flag] = parameters[item.name]
        for choice in self.choices:
            case[choice.flag] = parameters[choice.flag]
        return case

    def parameters(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The inputs of a case by parameter name: the inverse of :meth:`flags`; a flag that
        is absent (or ``None``) takes its range's :attr:`Range.default`, or is left out.

        Parameters
        ----------
        values : mapping
            ``{flag: value}`` (a case, or the parsed command line).
        """
        found = {item.name: values[item.flag] if values.get(item.flag) is not None
                 else item.default for item in self.ranges
                 if values.get(item.flag) is not None or item.default is not None}
        found.update({c.flag: values[c.flag] for c in self.choices
                      if values.get(c.flag) is not None})
        return found

    # ---------------------------------------------------------------- checking
    def selects(self, values: Mapping[str, Any]) -> bool:
        """True when the flags ``values`` pose this family's problem (its :attr:`fixed`
        flags hold; the optional ranges aside, its ranges are given).

        Parameters
        ----------
        values : mapping
            ``{flag: value}``; the flags not given are absent or ``None``.
        """
        return not self.mismatches(values)

    def mismatches(self, values: Mapping[str, Any]) -> list[str]:
        """Why the flags ``values`` do not pose this family's problem (empty when they do).

        Parameters
        ----------
        values : mapping
            ``{flag: value}``; the flags not given are absent or ``None``.
        """
        out = [(f"{flag} not given" if values.get(flag) is None else f"{flag} given"
                if accepted == (None,) else f"{flag} {values.get(flag)} (declared: "
                + " or ".join(str(v) for v in accepted) + ")")
               for flag, accepted in self.fixed.items() if values.get(flag) not in accepted]
        out += [f"{item.flag} not given" for item in self.ranges
                if not item.optional and item.default is None and values.get(item.flag) is None]
        return out

    def violations(self, values: Mapping[str, Any]) -> list[str]:
        """What lies outside the domain, one phrase each (empty when inside).

        Parameters
        ----------
        values : mapping
            ``{flag: value}`` (a case, or the parsed command line).
        """
        found = self.parameters(values)
        out: list[str] = []
        for item in self.ranges:
            if item.name not in found:
                if not item.optional:
                    out.append(f"{item.flag} not given")
                continue
            if not item.contains(found[item.name]):
                out.append(f"{item.flag} {_number(found[item.name])} outside {item.span()}")
        for choice in self.choices:
            if found.get(choice.flag) not in choice.options:
                out.append(f"{choice.flag} {found.get(choice.flag)} not among "
                           f"{', '.join(choice.options)}")
        out += [f"{relation.text}: does not hold" for relation in self.relations
                if not relation.holds_for(found)]
        return out

    def contains(self, values: Mapping[str, Any]) -> bool:
        """True when the case ``values`` lies in the domain.

        Parameters
        ----------
        values : mapping
            ``{flag: value}`` (a case, or the parsed command line).
        """
        return self.selects(values) and not self.violations(values)

    def declared_flags(self) -> set[str]:
        """The flags the domain sets (ranges, choices, selecting flags, ``--export``)."""
        return ({item.flag for item in self.ranges} | {c.flag for c in self.choices}
                | set(self.fixed))

    def describe(self) -> str:
        """The domain in one paragraph, for ``--help`` and the docs."""
        parts = [item.describe() for item in self.ranges]
        parts += [choice.describe() for choice in self.choices]
        parts += [relation.text for relation in self.relations]
        if self.exports:
            parts.append(f"--export FILE.{self.exports}")
        selected = ", ".join(f"{flag} {values[0]}" for flag, values in self.fixed.items()
                             if values[0] is not None and len(values) == 1)
        head = f"{self.family} ({self.description}" + (f"; {selected}" if selected else "")
        return f"{head}): " + ", ".join(parts)

    def argv(self, case: Mapping[str, Any]) -> list[str]:
        """The command line of ``case`` after ``crane-ocp`` (no ``--json``/``--export``).

        Parameters
        ----------
        case : mapping
            From :meth:`draw`.
        """
        words = [self.command]
        for flag, value in case.items():
            if value is None:
                continue
            words.append(flag)
            if isinstance(value, (tuple, list)):
                words += [repr(float(v)) for v in value]
            elif isinstance(value, float):
                words.append(repr(value))
            else:
                words.append(str(value))
        return words


def _number(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return " ".join(_number(v) for v in value)
    try:
        return f"{float(value):.6g}"
    except (TypeError, ValueError):
        return str(value)


# ------------------------------------------------------------------------ crane3d
@dataclass(frozen=True)
class Crane3DDomain(Domain):
    """The 3D crane: ranges of the move per axis, read from ``--start X Y L`` and
    ``--target X Y L`` (the start at ``x = y = 0``)."""

    def flags(self, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """``--start 0 0 L0 --target DX DY L1`` and the selecting flags.

        Parameters
        ----------
        parameters : mapping
            ``trolley_move``, ``girder_move``, ``start_rope_length``, ``target_rope_length``.
        """
        case: dict[str, Any] = {flag: values[0] for flag, values in self.fixed.items()}
        case["--start"] = (0.0, 0.0, parameters["start_rope_length"])
        case["--target"] = (parameters["trolley_move"], parameters["girder_move"],
                            parameters["target_rope_length"])
        return case

    def parameters(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The moves per axis and the two rope lengths of ``--start`` and ``--target``.

        Parameters
        ----------
        values : mapping
            ``{flag: value}`` with ``--start`` and ``--target`` (3 numbers each).
        """
        start, target = values.get("--start"), values.get("--target")
        if start is None or target is None or len(start) != 3 or len(target) != 3:
            return {}
        return {"trolley_move": float(target[0]) - float(start[0]),
                "girder_move": float(target[1]) - float(start[1]),
                "start_rope_length": float(start[2]),
                "target_rope_length": float(target[2])}

    def selects(self, values: Mapping[str, Any]) -> bool:
        """True for ``crane3d`` with this domain's ``--variant`` (``all`` included).

        Parameters
        ----------
        values : mapping
            ``{flag: value}``.
        """
        return all(values.get(flag) in accepted for flag, accepted in self.fixed.items())

    def declared_flags(self) -> set[str]:
        """``--start``, ``--target`` and ``--variant``."""
        return {"--start", "--target", *self.fixed}


# -------------------------------------------------------------------------- scene
#: The scene domain's numbers (m, m/s, m/s^2), as the issue declares them.
SCENE_RANGES: dict[str, tuple[float, float]] = {
    "rail_height_m": (20.0, 40.0),
    "stacks": (1, 3),
    "stack_width_m": (3.0, 10.0),
    "stack_height_m": (3.0, 8.0),  # from 3 m to rail_height_m minus 8 m
    "gap_m": (0.5, 5.0),
    "first_stack_m": (2.0, 6.0),
    "move_m": (20.0, 60.0),
    "trolley_speed_m_s": (1.0, 4.0),
    "trolley_accel_m_s2": (0.3, 1.5),
    "hoist_speed_m_s": (0.5, 2.0),
    "hoist_accel_m_s2": (0.3, 1.0),
    "clearance_m": (0.5, 1.5),
    "rope_m": (3.0, 1.0),  # from 3 m to rail_height_m minus 1 m
}


def random_scene(rng: np.random.Generator) -> dict[str, Any]:
    """A random scene of the declared domain, as the JSON file of ``crane-ocp scene`` holds it.

    Rail height 20-40 m; 1-3 stacks, each 3-10 m wide and from 3 m to (rail height - 8 m)
    high, 0.5-5 m apart, the first 2-6 m from the start; the move 20-60 m long, towards
    negative x in half the cases (from x = 0); trolley speed 1-4 m/s, acceleration
    0.3-1.5 m/s^2; hoist speed 0.5-2 m/s, acceleration 0.3-1 m/s^2; clearance 0.5-1.5 m; rope
    limits 3 m and rail height - 1 m; start and end ropes 3 m to rail height - 1 m, the end's
    at most the rope that clears a stack under it (the start is beside the stacks). All
    uniform.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded by the caller.

    Returns
    -------
    dict
        ``rail_height_m``, ``trolley``, ``hoist``, ``obstacles``, ``clearance_m``.
    """
    r = SCENE_RANGES
    rail = float(rng.uniform(*r["rail_height_m"]))
    direction = 1.0 if rng.integers(2) else -1.0
    move = float(rng.uniform(*r["move_m"]))
    count = int(rng.integers(int(r["stacks"][0]), int(r["stacks"][1]) + 1))
    clearance = float(rng.uniform(*r["clearance_m"]))
    spans: list[tuple[float, float, float]] = []  # near edge, far edge (along), height
    edge = float(rng.uniform(*r["first_stack_m"]))
    for index in range(count):
        if index:
            edge += float(rng.uniform(*r["gap_m"]))
        width = float(rng.uniform(*r["stack_width_m"]))
        height = float(rng.uniform(r["stack_height_m"][0], rail - r["stack_height_m"][1]))
        spans.append((edge, edge + width, height))
        edge += width
    longest = rail - r["rope_m"][1]
    start_rope = float(rng.uniform(r["rope_m"][0], longest))
    end_longest = min([longest] + [rail - h - clearance for a, b, h in spans if a <= move <= b])
    end_rope = float(rng.uniform(r["rope_m"][0], end_longest))
    obstacles = [{"from_m": min(direction * a, direction * b),
                  "to_m": max(direction * a, direction * b), "height_m": h}
                 for a, b, h in spans]
    return {
        "rail_height_m": rail,
        "trolley": {"start_m": 0.0, "end_m": direction * move,
                    "max_speed_m_s": float(rng.uniform(*r["trolley_speed_m_s"])),
                    "max_accel_m_s2": float(rng.uniform(*r["trolley_accel_m_s2"]))},
        "hoist": {"start_rope_m": start_rope, "end_rope_m": end_rope,
                  "min_rope_m": r["rope_m"][0], "max_rope_m": longest,
                  "max_speed_m_s": float(rng.uniform(*r["hoist_speed_m_s"])),
                  "max_accel_m_s2": float(rng.uniform(*r["hoist_accel_m_s2"]))},
        "obstacles": obstacles,
        "clearance_m": clearance,
    }


def _within(value: Any, low: float, high: float) -> bool:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return False
    slack = _SLACK * max(abs(low), abs(high), 1.0)
    return math.isfinite(number) and low - slack <= number <= high + slack


@dataclass(frozen=True)
class SceneDomain(Domain):
    """The container scene: a whole scene file (:func:`random_scene`), not flags."""

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """``{"FILE.json": scene}`` with a :func:`random_scene`.

        Parameters
        ----------
        rng : numpy.random.Generator
            Seeded by the caller.
        """
        return {SCENE_FILE: random_scene(rng)}

    def selects(self, values: Mapping[str, Any]) -> bool:
        """True when a scene is given (``FILE.json`` or the parsed ``--file``).

        Parameters
        ----------
        values : mapping
            ``{flag: value}``.
        """
        return values.get(SCENE_FILE, values.get("--file")) is not None

    def declared_flags(self) -> set[str]:
        """The scene file."""
        return {SCENE_FILE, "--file"}

    def violations(self, values: Mapping[str, Any]) -> list[str]:
        """What of the scene lies outside the domain (an unreadable file: nothing, the
        command reports it).

        Parameters
        ----------
        values : mapping
            ``{"FILE.json": scene dict}``, or ``{"--file": path}`` of the command line.
        """
        scene = values.get(SCENE_FILE)
        if scene is None and values.get("--file") is not None:
            try:
                scene = json.loads(Path(str(values["--file"])).read_text())
            except (OSError, ValueError):
                return []
        try:
            return _scene_violations(scene)
        except (TypeError, KeyError, ValueError, AttributeError):
            return ["the scene file's fields"]

    def describe(self) -> str:
        """The scene domain in one paragraph."""
        return ("scene (a scene file: container stacks, nonlinear hoisting pendulum): rail "
                "height 20-40 m; 1-3 stacks 3-10 m wide and 3 m to (rail height - 8 m) high, "
                "0.5-5 m apart, the first 2-6 m from the start; move 20-60 m in either "
                "direction; trolley speed 1-4 m/s, acceleration 0.3-1.5 m/s^2; hoist speed "
                "0.5-2 m/s, acceleration 0.3-1 m/s^2; clearance 0.5-1.5 m; rope limits 3 m and "
                "rail height - 1 m; start and end ropes 3 m to rail height - 1 m, the load "
                "clear of the ground and of the stacks at both ends (uniform; "
                "crane_ocp.domains.random_scene)")


def _scene_violations(scene: Any) -> list[str]:
    r = SCENE_RANGES
    out: list[str] = []
    rail = float(scene["rail_height_m"])
    trolley, hoist = scene["trolley"], scene["hoist"]
    checks = [("rail_height_m", rail, *r["rail_height_m"]),
              ("trolley.max_speed_m_s", trolley["max_speed_m_s"], *r["trolley_speed_m_s"]),
              ("trolley.max_accel_m_s2", trolley["max_accel_m_s2"], *r["trolley_accel_m_s2"]),
              ("hoist.max_speed_m_s", hoist["max_speed_m_s"], *r["hoist_speed_m_s"]),
              ("hoist.max_accel_m_s2", hoist["max_accel_m_s2"], *r["hoist_accel_m_s2"]),
              ("clearance_m", scene.get("clearance_m", 0.0), *r["clearance_m"]),
              ("hoist.min_rope_m", hoist["min_rope_m"], r["rope_m"][0], r["rope_m"][0]),
              ("hoist.max_rope_m", hoist["max_rope_m"], rail - r["rope_m"][1],
               rail - r["rope_m"][1])]
    start, end = float(trolley["start_m"]), float(trolley["end_m"])
    checks.append(("the move", abs(end - start), *r["move_m"]))
    for label in ("start_rope_m", "end_rope_m"):
        checks.append((f"hoist.{label}", hoist[label], r["rope_m"][0], rail - r["rope_m"][1]))
    direction = 1.0 if end > start else -1.0
    spans = sorted(sorted((direction * (float(o["from_m"]) - start),
                           direction * (float(o["to_m"]) - start))) + [float(o["height_m"])]
                   for o in scene.get("obstacles", []))
    if not r["stacks"][0] <= len(spans) <= r["stacks"][1]:
        out.append(f"{len(spans)} stacks (declared {r['stacks'][0]}-{r['stacks'][1]})")
    for i, (a, b, height) in enumerate(spans):
        checks.append((f"stack {i + 1} width", b - a, *r["stack_width_m"]))
        checks.append((f"stack {i + 1} height", height, r["stack_height_m"][0],
                       rail - r["stack_height_m"][1]))
        if i == 0:
            checks.append(("the first stack's distance from the start", a, *r["first_stack_m"]))
        else:
            checks.append((f"the gap before stack {i + 1}", a - spans[i - 1][1], *r["gap_m"]))
    for name, value, low, high in checks:
        if not _within(value, low, high):
            out.append(f"{name} {_number(value)} outside {low:g}-{high:g}")
    for key in ("overlap_margin_m", "gravity"):
        if key in scene:
            out.append(f"{key} given (the domain uses the default)")
    return out


# ----------------------------------------------------------------------- registry
_PENDULUM = ("pendulum", "linear")
_MOVE_OF_THE_DRIVE = (
    Range("distance", "--distance", "m", 5.0, 80.0),
    Range("rope_length", "--rope-length", "m", 3.0, 30.0),
    Range("max_speed", "--max-speed", "m/s", 0.5, 3.0),
    Range("max_acceleration", "--max-accel", "m/s^2", 0.2, 1.5),
)
_CRANE3D_RANGES = (
    Range("trolley_move", "trolley move (target x - start x)", "m", 2.0, 30.0, signed=True),
    Range("girder_move", "girder move (target y - start y)", "m", 1.0, 15.0, signed=True),
    Range("start_rope_length", "start rope (--start L)", "m", 5.0, 25.0),
    Range("target_rope_length", "target rope (--target L)", "m", 5.0, 25.0),
)
_CRANE3D = "3D overhead crane of Ban et al. (16), default drives (3, 2, 1 m/s at 10 V)"

#: Every declared domain, in the campaign's order.
DOMAINS: tuple[Domain, ...] = (
    Domain("acceleration", "accel", "Hong's acceleration to a target speed, linear pendulum",
           (Range("rope_length", "--rope-length", "m", 0.5, 40.0, "log-uniform"),
            Range("max_speed", "--max-speed", "m/s", 0.3, 5.0, "log-uniform"),
            Range("max_acceleration", "--max-accel", "m/s^2", 0.1, 3.0, "log-uniform")),
           (Choice("--mode", ("bang-bang", "bang-off-bang")),),
           {"--model": ("linear",), "--max-jerk": (None,), "--drive-time-constant": (None,),
            "--sample-time": (None,)}),
    Domain("transfer", "transfer", "rest-to-rest transfer, linear pendulum, constant rope",
           (Range("distance", "--distance", "m", 2.0, 120.0),
            Range("rope_length", "--rope-length", "m", 3.0, 40.0),
            Range("max_speed", "--max-speed", "m/s", 0.5, 4.0),
            Range("max_acceleration", "--max-accel", "m/s^2", 0.2, 2.0)),
           fixed={"--model": _PENDULUM, "--hoist-to": (None,), "--max-jerk": (None,),
                  "--drive-time-constant": (None,), "--sample-time": (None,)}),
    Domain("jerk-limited", "transfer", "jerk-limited transfer re-planned on the PLC cycle, "
           "from rest",
           (*_MOVE_OF_THE_DRIVE,
            Range("max_jerk", "--max-jerk", "m/s^3", 0.5, 5.0),
            Range("sample_time", "--sample-time", "s", 0.002, 0.01)),
           fixed={"--model": _PENDULUM, "--hoist-to": (None,),
                  "--drive-time-constant": (None,)},
           exports="csv"),
    Domain("drive-lag", "transfer", "transfer through a first-order speed loop, with or "
           "without a jerk limit",
           (*_MOVE_OF_THE_DRIVE,
            Range("max_jerk", "--max-jerk", "m/s^3", 0.5, 5.0, optional=True),
            Range("drive_time_constant", "--drive-time-constant", "s", 0.05, 0.5)),
           fixed={"--model": _PENDULUM, "--hoist-to": (None,), "--sample-time": (None,)}),
    Domain("hoisting", "transfer", "transfer while hoisting, model (25)",
           (Range("distance", "--distance", "m", 10.0, 60.0),
            Range("rope_length", "--rope-length", "m", 5.0, 25.0),
            Range("hoist_to", "--hoist-to", "m", 5.0, 25.0),
            Range("max_hoist_speed", "--hoist-speed", "m/s", 0.5, 2.0, default=1.0),
            Range("max_hoist_acceleration", "--hoist-accel", "m/s^2", 0.3, 1.0, default=0.5),
            Range("max_speed", "--max-speed", "m/s", 0.5, 3.0),
            Range("max_acceleration", "--max-accel", "m/s^2", 0.2, 1.5)),
           fixed={"--model": _PENDULUM, "--max-jerk": (None,),
                  "--drive-time-constant": (None,), "--sample-time": (None,)},
           relations=(Relation("--hoist-to at least 1 m from --rope-length",
                               ("hoist_to", "rope_length"), lambda to, at: abs(to - at) >= 1.0),
                      )),
    Domain("double-pendulum", "transfer", "heavy hook and payload, both modes at rest",
           (Range("distance", "--distance", "m", 5.0, 60.0),
            Range("rope_length", "--rope-length", "m", 3.0, 25.0),
            Range("rigging_length", "--rigging-length", "m", 1.0, 8.0, default=5.0),
            Range("mass_ratio", "--mass-ratio", "", 0.5, 6.0, default=4.0),
            Range("max_speed", "--max-speed", "m/s", 0.5, 3.0),
            Range("max_acceleration", "--max-accel", "m/s^2", 0.2, 1.5)),
           fixed={"--model": ("double-pendulum",)}, exports="csv"),
    SceneDomain("scene", "scene", "container stacks", exports="csv"),
    Crane3DDomain("crane3d", "crane3d", _CRANE3D + ", unconstrained", _CRANE3D_RANGES,
                  fixed={"--variant": ("unconstrained", "all")}),
    Crane3DDomain("crane3d-braking", "crane3d", _CRANE3D + ", Lyapunov braking stage",
                  _CRANE3D_RANGES, fixed={"--variant": ("lyapunov-braking",)}),
    Crane3DDomain("crane3d-consistent", "crane3d", _CRANE3D + ", Lyapunov-consistent stages",
                  _CRANE3D_RANGES, fixed={"--variant": ("lyapunov-consistent",)}),
)


def domain(family: str) -> Domain:
    """The declared domain of ``family`` (a :attr:`Domain.family` of :data:`DOMAINS`).

    Parameters
    ----------
    family : str
        E.g. ``"double-pendulum"``.

    Raises
    ------
    InvalidParameterError
        An unknown family, naming the known ones.
    """
    for item in DOMAINS:
        if item.family == family:
            return item
    raise InvalidParameterError("family", "must be one of "
                                + ", ".join(d.family for d in DOMAINS), family)


def domains_of(command: str) -> tuple[Domain, ...]:
    """The domains of ``crane-ocp command`` (none for a command without one).

    Parameters
    ----------
    command : str
        A subcommand name (``"transfer"``).
    """
    return tuple(item for item in DOMAINS if item.command == command)


def select(command: str, values: Mapping[str, Any]) -> Domain | None:
    """The family ``crane-ocp command`` poses with the flags ``values``, or ``None``.

    Parameters
    ----------
    command : str
        The subcommand.
    values : mapping
        ``{flag: value}``; flags not given absent or ``None``.
    """
    return next((item for item in domains_of(command) if item.selects(values)), None)


def epilog(command: str) -> str | None:
    """The ``--help`` epilog of ``crane-ocp command``: its declared domains, or ``None``.

    Parameters
    ----------
    command : str
        The subcommand.
    """
    found = domains_of(command)
    if not found:
        return None
    seen: list[str] = []
    for item in found:
        text = item.describe()
        if isinstance(item, Crane3DDomain):
            text = "crane3d (" + _CRANE3D + ", each --variant): " + text.partition("): ")[2]
        if text not in seen:
            seen.append(text)
    return ("Declared domain (tested by benchmarks/reliability.py): " + "; ".join(seen)
            + ". Uniform unless said. Outside it the command still runs and says so on "
            "standard error.")


def outside_note(command: str, values: Mapping[str, Any], given: Iterable[str]) -> str | None:
    """The one line the CLI prints on standard error for a run outside every declared
    domain of ``command``, or ``None`` (inside one, or a command without domains).

    Parameters
    ----------
    command : str
        The subcommand.
    values : mapping
        ``{flag: value}`` of the parsed command line (every flag; ``None`` when not given).
    given : iterable of str
        The flags the user gave (their value differs from the default).
    """
    found = domains_of(command)
    if not found:
        return None
    chosen = select(command, values)
    prefix = f"crane-ocp {command}: note: outside the tested domain ("
    suffix = "; see --help and docs/reliability.md)"
    if chosen is None:
        closest = min(found, key=lambda item: len(item.mismatches(values)))
        return (prefix + f"no declared family; closest {closest.family}: "
                + "; ".join(closest.mismatches(values)) + suffix)
    allowed = chosen.declared_flags() | set(PRESENTATION_FLAGS)
    reasons = chosen.violations(values)
    reasons += [f"{flag} given" for flag in sorted(set(given) - allowed)]
    if not reasons:
        return None
    return prefix + f"{chosen.family}: " + "; ".join(reasons) + suffix
