"""Container-terminal scenes: time-optimal simultaneous travel and hoisting over stacks.

A :class:`Scene` (from a JSON file or built directly, all fields SI) is a trolley move from
``trolley.start_m`` to ``trolley.end_m`` with the rope going from ``hoist.start_rope_m`` to
``hoist.end_rope_m``, under speed and acceleration limits of both drives and rope limits,
starting and ending at rest without sway. The load hangs at
``(x + l sin(theta), rail_height_m - l cos(theta))``; an obstacle (a container stack)
occupies ``from_m <= x_load <= to_m`` up to ``height_m``, and the load must stay
``clearance_m`` above it.

Formulation
-----------
The clearance is a disjunction (over the stack *or* beside it). The time-optimal move is
solved in the homotopy class "over every stack in turn" as a multi-stage problem on the
nonlinear hoisting pendulum (RK4 multiple shooting): a stage *before* stack j keeps the load
beside it (``x_load <= from_m``, in the travel direction), a stage *over* stack j keeps the
load ``clearance_m`` above it, and the stage durations are free, so the optimiser places the
moments where the load crosses the stack edges. The constraints hold at the nodes; between
nodes the dense re-simulation (CVODES from the initial state, every interval sampled, edge
crossings interpolated) measures the smallest clearance, and where it falls short by more than
:data:`CLEARANCE_TOLERANCE` the constraints are backed off by the shortfall and the problem
re-solved from the previous solution. Obstacles outside the travel span keep the load beside
them for the whole move.

Local optima are real (lift early or late, lower early or late, stay high between stacks or
dip): several starts from distinct classes of initial guesses are solved on one built NLP and
the best is reported with the others listed (:attr:`SceneResult.starts`).

Structure: the clearance constraint is a second-order state constraint on the load height (it
does not involve the inputs), which the refinement of :mod:`crane_ocp.structure` cannot turn
into input laws; where it is active the grid optimum is reported as such, verified by the
dense re-simulation, and :attr:`SceneResult.structure_note` says why it is not refined.

Baselines (:func:`scene_baselines`): ``sequential`` (hoist to a travel height that clears
every stack, travel by the constant-rope time-optimal sway-free transfer, lower; each phase
time-optimal for its own limits) and ``overlapped`` (the same phases overlapped in time as an
operator does by hand: the trolley starts early enough that it reaches the first stack, less a
fixed safety margin, when the lift ends, and lowering starts once the trolley is past the last
stack by the margin). Both are re-simulated on the nonlinear model like the optimum.
"""

from __future__ import annotations

import functools
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.baselines import merge_arcs
from crane_ocp.errors import (
    CraneOCPError,
    InfeasibleProblemError,
    InvalidParameterError,
    require_choice,
    require_finite,
    require_integer,
    require_nonnegative,
    require_positive,
)
from crane_ocp.models import GRAVITY, Model, hoisting_pendulum
from crane_ocp.problem import (
    MIN_INTERVALS_PER_PERIOD,
    FreeTime,
    PathConstraint,
    Problem,
    Stage,
)
from crane_ocp.problems.transfer import TransferSolver
from crane_ocp.simulate import PiecewiseConstant, Trajectory, simulate
from crane_ocp.solution import Solution
from crane_ocp.structure import detect_structure
from crane_ocp.transcription import RK4, Guess, MultipleShooting, SolverOptions, build

__all__ = [
    "CLEARANCE_TOLERANCE",
    "START_NAMES",
    "TrolleyLimits",
    "HoistLimits",
    "Obstacle",
    "Scene",
    "scene_from_dict",
    "load_scene",
    "SceneBaseline",
    "SceneStart",
    "SceneResult",
    "SceneSolver",
    "solve_scene",
    "scene_baselines",
    "clearance_along",
    "scene_report_section",
]

#: The dense re-simulation's smallest clearance may fall short of ``clearance_m`` by this (m).
CLEARANCE_TOLERANCE = 1e-6
#: The starts of the multi-start, in order: the engine's straight-line guess, the sequential
#: move, high over the stacks (lift to the shortest rope), just clear of each stack.
START_NAMES = ("straight", "sequential", "high", "just-clear")
_BACKOFF_ROUNDS = 4


# ------------------------------------------------------------------------------- scene
@dataclass(frozen=True)
class TrolleyLimits:
    """Trolley travel: start and end position (m), speed (m/s) and acceleration (m/s^2).

    Parameters
    ----------
    start_m, end_m : float
        Trolley position at the start and at the end of the move (m).
    max_speed_m_s : float
        Largest trolley speed (m/s), > 0.
    max_accel_m_s2 : float
        Largest trolley acceleration (m/s^2), > 0.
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
    max_speed_m_s : float
        Largest rope speed ``|l'|`` (m/s), > 0.
    max_accel_m_s2 : float
        Largest rope acceleration ``|l''|`` (m/s^2), > 0.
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
        object.__setattr__(self, "rail_height_m",
                           require_positive("rail_height_m", self.rail_height_m))
        object.__setattr__(self, "clearance_m", require_nonnegative("clearance_m",
                                                                    self.clearance_m))
        object.__setattr__(self, "overlap_margin_m",
                           require_nonnegative("overlap_margin_m", self.overlap_margin_m))
        object.__setattr__(self, "gravity", require_positive("gravity", self.gravity))
        if not isinstance(self.trolley, TrolleyLimits):
            raise InvalidParameterError("trolley", "must be a TrolleyLimits", self.trolley)
        if not isinstance(self.hoist, HoistLimits):
            raise InvalidParameterError("hoist", "must be a HoistLimits", self.hoist)
        t, h = self.trolley, self.hoist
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
        if hi >= self.rail_height_m:
            raise InfeasibleProblemError(
                "hoist.max_rope_m", f"must be < rail_height_m = {self.rail_height_m:g} m (the "
                "load would touch the ground)", hi)
        for label in ("start_rope_m", "end_rope_m"):
            value = require_finite(f"hoist.{label}", getattr(h, label))
            if not lo <= value <= hi:
                raise InfeasibleProblemError(f"hoist.{label}", f"must lie in [hoist.min_rope_m,"
                                             f" hoist.max_rope_m] = [{lo:g}, {hi:g}] m", value)
        require_positive("hoist.max_speed_m_s", h.max_speed_m_s)
        require_positive("hoist.max_accel_m_s2", h.max_accel_m_s2)
        obstacles = tuple(self.obstacles)
        object.__setattr__(self, "obstacles", obstacles)
        highest = self.rail_height_m - lo - self.clearance_m
        for i, ob in enumerate(obstacles):
            if not isinstance(ob, Obstacle):
                raise InvalidParameterError(f"obstacles[{i}]", "must be an Obstacle", ob)
            a = require_finite(f"obstacles[{i}].from_m", ob.from_m)
            b = require_finite(f"obstacles[{i}].to_m", ob.to_m)
            if b <= a:
                raise InvalidParameterError(f"obstacles[{i}].to_m", f"must be > from_m = "
                                            f"{a:g} m", b)
            height = require_positive(f"obstacles[{i}].height_m", ob.height_m)
            if height >= highest:
                raise InfeasibleProblemError(
                    f"obstacles[{i}].height_m", f"the load cannot clear it: at most "
                    f"rail_height_m - hoist.min_rope_m - clearance_m = {highest:g} m", height)
            for j, other in enumerate(obstacles[:i]):
                if a <= other.to_m and other.from_m <= b:
                    raise InvalidParameterError(
                        f"obstacles[{i}]", f"overlaps obstacles[{j}]; merge them into "
                        "non-overlapping stacks", [a, b])
        for label, x, rope in (("start", start, h.start_rope_m), ("end", end, h.end_rope_m)):
            for i, ob in enumerate(obstacles):
                if ob.from_m <= x <= ob.to_m and (self.rail_height_m - rope
                                                  < ob.height_m + self.clearance_m):
                    raise InfeasibleProblemError(
                        f"hoist.{label}_rope_m", f"the load at the {label} (x = {x:g} m) is "
                        f"inside obstacles[{i}] plus clearance_m: the rope must be <= "
                        f"{self.rail_height_m - ob.height_m - self.clearance_m:g} m", rope)

    # ---------------------------------------------------------------- derived numbers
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
        out = []
        for ob in self.obstacles:
            a, b = sorted((self.along(ob.from_m), self.along(ob.to_m)))
            out.append((a, b, ob))
        return sorted(out, key=lambda item: item[0])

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


_SCENE_KEYS = {"rail_height_m", "trolley", "hoist", "obstacles", "clearance_m",
               "overlap_margin_m", "gravity"}
_REQUIRED = {"rail_height_m", "trolley", "hoist"}
_TROLLEY_KEYS = ("start_m", "end_m", "max_speed_m_s", "max_accel_m_s2")
_HOIST_KEYS = ("start_rope_m", "end_rope_m", "min_rope_m", "max_rope_m", "max_speed_m_s",
               "max_accel_m_s2")
_OBSTACLE_KEYS = ("from_m", "to_m", "height_m")


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidParameterError(name, "must be a number (SI units)", value)
    return require_finite(name, value)


def _record(name: str, data: Any, keys: Sequence[str]) -> dict[str, float]:
    if not isinstance(data, Mapping):
        raise InvalidParameterError(name, "must be an object {" + ", ".join(keys) + "}",
                                    data)
    unknown = sorted(set(data) - set(keys))
    if unknown:
        raise InvalidParameterError(f"{name}.{unknown[0]}", "unknown field; known: "
                                    + ", ".join(keys), data[unknown[0]])
    missing = [k for k in keys if k not in data]
    if missing:
        raise InvalidParameterError(f"{name}.{missing[0]}", "is required", None)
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
    unknown = sorted(set(data) - _SCENE_KEYS)
    if unknown:
        raise InvalidParameterError(unknown[0], "unknown field; known: "
                                    + ", ".join(sorted(_SCENE_KEYS)), data[unknown[0]])
    missing = sorted(_REQUIRED - set(data))
    if missing:
        raise InvalidParameterError(missing[0], "is required", None)
    obstacles_data = data.get("obstacles", [])
    if not isinstance(obstacles_data, list):
        raise InvalidParameterError("obstacles", "must be a list of objects", obstacles_data)
    obstacles = tuple(Obstacle(**_record(f"obstacles[{i}]", item, _OBSTACLE_KEYS))
                      for i, item in enumerate(obstacles_data))
    optional = {k: _number(k, data[k]) for k in ("clearance_m", "overlap_margin_m", "gravity")
                if k in data}
    return Scene(rail_height_m=_number("rail_height_m", data["rail_height_m"]),
                 trolley=TrolleyLimits(**_record("trolley", data["trolley"], _TROLLEY_KEYS)),
                 hoist=HoistLimits(**_record("hoist", data["hoist"], _HOIST_KEYS)),
                 obstacles=obstacles, **optional)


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
    target = Path(path)
    try:
        text = target.read_text()
    except OSError as error:
        raise InvalidParameterError("FILE", f"cannot be read: {error.strerror}",
                                    str(path)) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise InvalidParameterError("FILE", f"is not valid JSON: {error.msg} at line "
                                    f"{error.lineno} column {error.colno}", str(path)) from None
    return scene_from_dict(data)


# ------------------------------------------------------------------------------ helpers
@functools.cache
def _hoisting(nonlinear: bool) -> Model:
    return hoisting_pendulum(nonlinear=nonlinear)


def _ramp_time(change: float, speed: float, acceleration: float) -> float:
    """Minimum rest-to-rest time (s) of a double integrator over ``|change|``."""
    change = abs(change)
    if change * acceleration >= speed**2:
        return change / speed + speed / acceleration
    return 2.0 * math.sqrt(change / acceleration)


def _hoist_profile(change: float, speed: float, acceleration: float) -> PiecewiseConstant:
    """The time-optimal (trapezoidal) rope acceleration for a signed rope change (m)."""
    if change == 0.0:
        return PiecewiseConstant([0.0], [0.0])
    sign = math.copysign(1.0, change)
    peak = min(speed, math.sqrt(abs(change) * acceleration))
    ramp = peak / acceleration
    cruise = max(abs(change) - peak * ramp, 0.0) / peak
    return merge_arcs(PiecewiseConstant([ramp, cruise, ramp],
                                        [sign * acceleration, 0.0, -sign * acceleration]))


def _rows(*parts: tuple[int, PiecewiseConstant, float]) -> PiecewiseConstant:
    """Two-input profile from single-row pieces ``(row, profile, start time s)`` (zero where
    a piece is not running)."""
    edges = {0.0}
    for _, profile, start in parts:
        edges.update((start + profile.boundaries).tolist())
    grid = np.array(sorted(edges))
    mids = 0.5 * (grid[:-1] + grid[1:])
    values = np.zeros((2, mids.size))
    for row, profile, start in parts:
        local = mids - start
        inside = (local >= 0.0) & (local < profile.total_duration)
        values[row, inside] += profile(local[inside])[0]
    keep = np.diff(grid) > 1e-12
    return merge_arcs(PiecewiseConstant(np.diff(grid)[keep], values[:, keep]), tolerance=1e-14)


def _load_xy(scene: Scene, states: np.ndarray, model: Model) -> tuple[np.ndarray, np.ndarray]:
    x = states[model.state_index("position")]
    length = states[model.state_index("rope_length")]
    phi = states[model.state_index("sway_angle")]
    return x + length * np.sin(phi), scene.rail_height_m - length * np.cos(phi)


def clearance_along(scene: Scene, load_x: np.ndarray, load_height: np.ndarray) -> float | None:
    """Smallest height of the load above any stack it passes over (m), from samples.

    Samples with ``from_m <= x <= to_m`` count, and where consecutive samples cross a stack
    edge the height at the crossing is interpolated (a load entering a stack sideways shows).

    Parameters
    ----------
    scene : Scene
        The scene whose stacks are checked.
    load_x, load_height : numpy.ndarray
        Load position samples (m).

    Returns
    -------
    float or None
        ``None`` when no sample is over a stack.
    """
    x, y = np.asarray(load_x, float), np.asarray(load_height, float)
    worst = math.inf
    for ob in scene.obstacles:
        inside = (x >= ob.from_m) & (x <= ob.to_m)
        if np.any(inside):
            worst = min(worst, float(np.min(y[inside] - ob.height_m)))
        for edge in (ob.from_m, ob.to_m):
            side = x - edge
            cross = np.flatnonzero(side[:-1] * side[1:] < 0.0)
            for k in cross:
                w = side[k] / (side[k] - side[k + 1])
                worst = min(worst, float(y[k] + w * (y[k + 1] - y[k]) - ob.height_m))
    return None if math.isinf(worst) else worst


def _residual_sway(model: Model, final: np.ndarray, gravity: float) -> float:
    omega = math.sqrt(gravity / final[model.state_index("rope_length")])
    return float(np.hypot(final[model.state_index("sway_angle")],
                          final[model.state_index("sway_rate")] / omega))


@dataclass(frozen=True)
class _Check:
    trajectory: Trajectory
    load_x: np.ndarray
    load_height: np.ndarray
    min_clearance: float | None
    residual_sway: float
    terminal_error: float


def _check(scene: Scene, profile: PiecewiseConstant, points: int = 12) -> _Check:
    """Dense re-simulation on the nonlinear hoisting model from the initial state."""
    model = _hoisting(True)
    t, h = scene.trolley, scene.hoist
    x0 = np.array([t.start_m, 0.0, h.start_rope_m, 0.0, 0.0, 0.0])
    traj = simulate(model, profile, x0, model.parameter_values(gravity=scene.gravity),
                    points_per_arc=points)
    lx, ly = _load_xy(scene, traj.states, model)
    final = traj.final_state
    target = np.array([t.end_m, 0.0, h.end_rope_m, 0.0])
    terminal = float(np.max(np.abs(final[:4] - target)))
    return _Check(traj, lx, ly, clearance_along(scene, lx, ly),
                  _residual_sway(model, final, scene.gravity), terminal)


# ---------------------------------------------------------------------------- baselines
@dataclass(frozen=True)
class SceneBaseline:
    """A hand-made plan for a scene, re-simulated on the nonlinear hoisting model.

    Attributes
    ----------
    name : str
    profile : PiecewiseConstant
        Trolley and rope accelerations (m/s^2, two rows).
    trajectory : Trajectory
        The dense re-simulation.
    load_x, load_height : numpy.ndarray
        Load position along it (m).
    min_clearance : float or None
        Smallest height above a stack (m); ``None`` without stacks on the way.
    residual_sway : float
        ``sqrt(phi^2 + (phi'/w)^2)`` at the end (rad).
    notes : tuple of str
    """

    name: str
    profile: PiecewiseConstant = field(repr=False)
    trajectory: Trajectory = field(repr=False)
    load_x: np.ndarray = field(repr=False)
    load_height: np.ndarray = field(repr=False)
    min_clearance: float | None
    residual_sway: float
    notes: tuple[str, ...] = ()

    @property
    def time(self) -> float:
        """Duration (s)."""
        return self.profile.total_duration

    def as_dict(self, optimum_time: float | None = None) -> dict[str, Any]:
        """JSON-ready (``time_s``, ``min_clearance_m``, ...; angles in degrees).

        Parameters
        ----------
        optimum_time : float, optional
            Time of the optimum (s); with it, the time penalty in percent is filled in.
        """
        saved = (None if optimum_time is None else 100.0 * (1.0 - optimum_time / self.time))
        return {"time_s": self.time, "min_clearance_m": self.min_clearance,
                "residual_sway_deg": math.degrees(self.residual_sway),
                "optimum_saves_percent": saved, "notes": list(self.notes)}


def _baseline(scene: Scene, name: str, profile: PiecewiseConstant,
              notes: Sequence[str]) -> SceneBaseline:
    check = _check(scene, profile)
    return SceneBaseline(name, profile, check.trajectory, check.load_x, check.load_height,
                         check.min_clearance, check.residual_sway, tuple(notes))


def _travel_intervals(scene: Scene, rope: float) -> int:
    period = 2.0 * math.pi * math.sqrt(rope / scene.gravity)
    unshaped = _ramp_time(scene.distance, scene.trolley.max_speed_m_s,
                          scene.trolley.max_accel_m_s2)
    return max(150, math.ceil(MIN_INTERVALS_PER_PERIOD * unshaped / period) + 1)


def _travel(scene: Scene, rope: float, refine_structure: bool) -> tuple[PiecewiseConstant,
                                                                        float, bool]:
    """The constant-rope time-optimal sway-free transfer over the scene's distance."""
    solver = TransferSolver(intervals=_travel_intervals(scene, rope))
    result = solver.solve(distance=scene.distance, rope_length=rope,
                          max_speed=scene.trolley.max_speed_m_s,
                          max_acceleration=scene.trolley.max_accel_m_s2,
                          gravity=scene.gravity, refine_structure=refine_structure,
                          baselines=False, nonlinear=False)
    profile = result.profile
    if scene.direction < 0:
        profile = PiecewiseConstant(profile.durations, -profile.values)
    return profile, result.final_time, result.success


def _travel_rope(scene: Scene) -> tuple[list[float], str]:
    """Candidate constant rope lengths (m) for the travel phase of the sequential move."""
    h = scene.hoist
    crossed = scene.crossed()
    if not crossed:
        return sorted({h.start_rope_m, h.end_rope_m}), "no stack on the way"
    limit = min(scene.clearing_rope(ob) for _, _, ob in crossed)
    candidates = sorted({min(limit, h.start_rope_m), min(limit, h.end_rope_m)})
    return [c for c in candidates if c >= h.min_rope_m], (
        f"travel rope <= {limit:g} m clears every stack by clearance_m")


def scene_baselines(scene: Scene) -> dict[str, SceneBaseline]:
    """The sequential and the overlapped move of a scene, re-simulated.

    Parameters
    ----------
    scene : Scene
        The validated scene.

    Returns
    -------
    dict of str to SceneBaseline
        ``"sequential"`` and ``"overlapped"``.
    """
    h = scene.hoist
    vh, ah = h.max_speed_m_s, h.max_accel_m_s2
    candidates, why = _travel_rope(scene)
    best: tuple[float, float, PiecewiseConstant, PiecewiseConstant, PiecewiseConstant] | None
    best = None
    for rope in candidates:
        lift = _hoist_profile(rope - h.start_rope_m, vh, ah)
        lower = _hoist_profile(h.end_rope_m - rope, vh, ah)
        travel, _, _ = _travel(scene, rope, refine_structure=False)
        total = lift.total_duration + travel.total_duration + lower.total_duration
        if best is None or total < best[0]:
            best = (total, rope, lift, travel, lower)
    if best is None:  # pragma: no cover - Scene validation guarantees a candidate
        raise InfeasibleProblemError("hoist.min_rope_m", "no travel rope clears the stacks",
                                     h.min_rope_m)
    _, rope, lift, _, lower = best
    travel, travel_time, _ = _travel(scene, rope, refine_structure=True)
    t_lift = lift.total_duration if lift.durations.sum() > 0 else 0.0
    sequential = _rows((1, lift, 0.0), (0, travel, t_lift),
                       (1, lower, t_lift + travel_time))
    out = {"sequential": _baseline(scene, "sequential", sequential, (
        f"hoist to {rope:g} m ({t_lift:.4g} s), travel by the constant-rope optimum "
        f"({travel_time:.4g} s), lower ({lower.total_duration:.4g} s); {why}",))}
    # Overlapped: the same phases, the trolley starting before the lift ends.
    margin = scene.overlap_margin_m
    crossed = scene.crossed()
    speed_edges = np.concatenate([[0.0], np.cumsum(travel.durations * travel.values[0])])
    edges = travel.boundaries

    def position(t: float) -> float:
        k = int(np.clip(np.searchsorted(edges, t, side="right") - 1, 0, edges.size - 2))
        v0 = speed_edges[k]
        u = travel.values[0, k]
        before = float(np.sum(travel.durations[:k] * (speed_edges[:k] + 0.5 * travel.values[0, :k]
                                                      * travel.durations[:k])))
        dt = t - edges[k]
        return scene.direction * (before + v0 * dt + 0.5 * u * dt * dt)

    def reach(target: float) -> float:
        """First time (s) the trolley's travel coordinate reaches ``target`` (bisection)."""
        if target <= 0.0:
            return 0.0
        lo_t, hi_t = 0.0, travel_time
        for _ in range(100):
            mid = 0.5 * (lo_t + hi_t)
            if position(mid) >= target:
                hi_t = mid
            else:
                lo_t = mid
        return hi_t

    if crossed:
        near, far = crossed[0][0] - margin, crossed[-1][1] + margin
    else:
        near, far = scene.distance, 0.0
    start = max(0.0, t_lift - reach(near))
    lowering = max(start + reach(min(far, scene.distance)), t_lift)
    overlapped = _rows((1, lift, 0.0), (0, travel, start), (1, lower, lowering))
    out["overlapped"] = _baseline(scene, "overlapped", overlapped, (
        f"the sequential phases overlapped with a {margin:g} m safety margin: the trolley "
        f"starts at {start:.4g} s so that it is {margin:g} m before the first stack when the "
        f"lift ends, lowering starts at {lowering:.4g} s, {margin:g} m past the last stack",))
    return out


# ------------------------------------------------------------------------------ problem
@dataclass(frozen=True)
class _Layout:
    """The multi-stage layout of a scene: one entry per stage."""

    kinds: tuple[str, ...]          # "free", "before", "over"
    obstacles: tuple[int, ...]      # index into scene.crossed() (-1 for none)


def _layout(scene: Scene) -> _Layout:
    kinds: list[str] = []
    index: list[int] = []
    d = scene.distance
    crossed = scene.crossed()
    for j, (a, _, _) in enumerate(crossed):
        if a > 0.0:
            kinds.append("before")
            index.append(j)
        kinds.append("over")
        index.append(j)
    if not crossed or crossed[-1][1] < d:
        kinds.append("free" if not crossed else "after")
        index.append(len(crossed) - 1)
    return _Layout(tuple(kinds), tuple(index))


class SceneSolver:
    """A scene's time-optimal move, built once and solved from several starts.

    Parameters
    ----------
    scene : Scene
        The validated scene.
    intervals : int
        Control intervals N over all stages (distributed by the guessed stage durations).
    substeps : int
        RK4 steps per interval.
    model : {"nonlinear", "linear"}
        The hoisting pendulum the optimiser sees: nonlinear (default) or model (25); the
        dense re-simulation always uses the nonlinear model.
    options : SolverOptions, optional
        IPOPT options (default: :class:`~crane_ocp.transcription.SolverOptions` ``()``).
    """

    def __init__(self, scene: Scene, *, intervals: int = 150, substeps: int = 4,
                 model: str = "nonlinear", options: SolverOptions | None = None) -> None:
        if not isinstance(scene, Scene):
            raise InvalidParameterError("scene", "must be a Scene", type(scene).__name__)
        self.scene = scene
        require_choice("model", model, ("nonlinear", "linear"))
        self.model = _hoisting(model == "nonlinear")
        self.intervals = require_integer("intervals", intervals, minimum=4)
        self.substeps = require_integer("substeps", substeps, minimum=1)
        self.layout = _layout(scene)
        h, t = scene.hoist, scene.trolley
        period = 2.0 * math.pi * math.sqrt(h.min_rope_m / scene.gravity)
        unshaped = _ramp_time(scene.distance, t.max_speed_m_s, t.max_accel_m_s2)
        shortest = max(unshaped, _ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s,
                                            h.max_accel_m_s2))
        needed = math.ceil(MIN_INTERVALS_PER_PERIOD * shortest / period)
        if self.intervals < max(needed, 8 * len(self.layout.kinds)):
            raise InvalidParameterError(
                "intervals", f"must be >= {max(needed, 8 * len(self.layout.kinds))} for this "
                f"scene: it lasts at least {shortest:.4g} s, the grid needs "
                f"{MIN_INTERVALS_PER_PERIOD} intervals per pendulum period at the shortest rope"
                f" ({period:.4g} s) and 8 per stage ({len(self.layout.kinds)} stages)",
                self.intervals)
        x, m = self.model.x, self.model
        length, phi = x[m.state_index("rope_length")], x[m.state_index("sway_angle")]
        self._along = scene.direction * (x[m.state_index("position")] + length * ca.sin(phi)
                                         - t.start_m)
        self._height = scene.rail_height_m - length * ca.cos(phi)
        self._durations = self._duration_guess()
        total = float(np.sum(self._durations))
        weights = self._durations / total
        spare = self.intervals - 8 * len(weights)
        counts = 8 + np.floor(weights * spare).astype(int)
        counts[int(np.argmax(weights))] += self.intervals - int(np.sum(counts))
        self._counts = tuple(int(c) for c in counts)
        self.problem = self._problem(0.0)
        self.transcribed = build(self.problem, MultipleShooting(RK4(self.substeps)),
                                 options=options)

    # ---------------------------------------------------------------- formulation
    def _duration_guess(self) -> np.ndarray:
        """Stage durations (s) of the cosine travel guess with the total time of
        :meth:`_total_guess`."""
        total = self._total_guess()
        cuts = self._cut_times(total)
        return np.diff(np.concatenate([[0.0], cuts, [total]]))

    def _total_guess(self) -> float:
        scene = self.scene
        t, h = scene.trolley, scene.hoist
        unshaped = _ramp_time(scene.distance, t.max_speed_m_s, t.max_accel_m_s2)
        longest = max(h.start_rope_m, h.end_rope_m)
        guess = unshaped + 0.5 * 2.0 * math.pi * math.sqrt(longest / scene.gravity)
        hoist = _ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s, h.max_accel_m_s2)
        guess = max(guess, hoist)
        crossed = scene.crossed()
        if crossed:
            rope = min(scene.clearing_rope(ob) for _, _, ob in crossed)
            up = _ramp_time(min(rope - h.start_rope_m, 0.0), h.max_speed_m_s, h.max_accel_m_s2)
            down = _ramp_time(min(rope - h.end_rope_m, 0.0), h.max_speed_m_s, h.max_accel_m_s2)
            span = (crossed[-1][1] - crossed[0][0]) / t.max_speed_m_s
            guess = max(guess, up + down + span)
        return guess

    def _cut_times(self, total: float) -> np.ndarray:
        """Stage boundaries (s) where a cosine travel profile of ``total`` s crosses the
        stack edges."""
        d = self.scene.distance
        crossed = self.scene.crossed()
        fractions: list[float] = []
        for kind, j in zip(self.layout.kinds[:-1], self.layout.obstacles[:-1], strict=True):
            edge = crossed[j][0] if kind == "before" else crossed[j][1]
            ratio = min(max(edge / d, 0.0), 1.0)
            fractions.append(total / math.pi * math.acos(1.0 - 2.0 * ratio))
        cuts = np.array(fractions, dtype=float)
        # strictly increasing and inside (0, total)
        floor = 1e-3 * total
        for i in range(cuts.size):
            cuts[i] = max(cuts[i], (cuts[i - 1] if i else 0.0) + floor)
        return np.minimum(cuts, total - floor * (cuts.size - np.arange(cuts.size)))

    def _problem(self, backoff: float) -> Problem:
        scene = self.scene
        t, h = scene.trolley, scene.hoist
        crossed = scene.crossed()
        beside = []
        for a, b, _ in scene.spans():
            if b < 0.0:
                beside.append(PathConstraint(self._along, lower=b + backoff, upper=math.inf,
                                             name="beside a stack behind", enforce="nodes"))
            elif a > scene.distance:
                beside.append(PathConstraint(self._along, lower=-math.inf, upper=a - backoff,
                                             name="beside a stack ahead", enforce="nodes"))
        upper = 10.0 * float(np.sum(self._durations))
        stages = []
        for s, (kind, j) in enumerate(zip(self.layout.kinds, self.layout.obstacles,
                                          strict=True)):
            constraints = list(beside)
            if kind == "over":
                ob = crossed[j][2]
                constraints.append(PathConstraint(
                    self._height, lower=ob.height_m + scene.clearance_m + backoff,
                    upper=math.inf, name=f"clear stack {j}", enforce="nodes"))
            if kind in ("before", "after"):
                if kind == "before":
                    far_prev = crossed[j - 1][1] + backoff if j > 0 else -math.inf
                    near = crossed[j][0] - backoff
                else:
                    far_prev, near = crossed[j][1] + backoff, math.inf
                constraints.append(PathConstraint(self._along, lower=far_prev, upper=near,
                                                  name=f"beside stack {j}", enforce="nodes"))
            stages.append(Stage(
                duration=FreeTime(float(self._durations[s]), lower=0.0, upper=upper),
                intervals=self._counts[s],
                input_bounds={"acceleration": (-t.max_accel_m_s2, t.max_accel_m_s2),
                              "hoist_acceleration": (-h.max_accel_m_s2, h.max_accel_m_s2)},
                state_bounds={"speed": (-t.max_speed_m_s, t.max_speed_m_s),
                              "rope_speed": (-h.max_speed_m_s, h.max_speed_m_s),
                              "rope_length": (h.min_rope_m, h.max_rope_m)},
                path_constraints=tuple(constraints), name=f"{kind} {j}"))
        rest = {"speed": 0.0, "rope_speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}
        return Problem(self.model, stages,
                       initial_state={**rest, "position": t.start_m,
                                      "rope_length": h.start_rope_m},
                       final_state={**rest, "position": t.end_m, "rope_length": h.end_rope_m},
                       parameters={"gravity": scene.gravity})

    # ----------------------------------------------------------------------- guesses
    def _node_times(self, durations: np.ndarray) -> np.ndarray:
        steps = np.repeat(durations / np.array(self._counts), self._counts)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def _kinematic_guess(self, over_rope: Sequence[float]) -> Guess:
        """Cosine travel, rope piecewise linear: start -> ``over_rope[j]`` over stack j ->
        end, no sway."""
        scene = self.scene
        t, h = scene.trolley, scene.hoist
        total = self._total_guess()
        cuts = self._cut_times(total)
        bounds = np.concatenate([[0.0], cuts, [total]])
        durations = np.diff(bounds)
        knots_t, knots_l = [0.0], [h.start_rope_m]
        for s, (kind, j) in enumerate(zip(self.layout.kinds, self.layout.obstacles,
                                          strict=True)):
            if kind == "over":
                knots_t += [bounds[s], bounds[s + 1]]
                knots_l += [over_rope[j], over_rope[j]]
        knots_t.append(total)
        knots_l.append(h.end_rope_m)
        order = np.argsort(knots_t, kind="stable")
        kt, kl = np.asarray(knots_t)[order], np.asarray(knots_l)[order]
        kt = np.maximum.accumulate(kt + 1e-9 * np.arange(kt.size))
        nodes = self._node_times(durations)
        w = math.pi / total
        span = t.end_m - t.start_m
        position = t.start_m + span * 0.5 * (1.0 - np.cos(w * nodes))
        speed = span * 0.5 * w * np.sin(w * nodes)
        rope = np.interp(nodes, kt, kl)
        rope_speed = np.gradient(rope, nodes)
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        acc = np.clip(span * 0.5 * w * w * np.cos(w * mids), -t.max_accel_m_s2,
                      t.max_accel_m_s2)
        hoist = np.clip(np.diff(rope_speed) / np.diff(nodes), -h.max_accel_m_s2,
                        h.max_accel_m_s2)
        states = np.vstack([position, speed, rope, rope_speed, np.zeros_like(nodes),
                            np.zeros_like(nodes)])
        return Guess(durations=durations, states=states, inputs=np.vstack([acc, hoist]))

    def _trajectory_guess(self, profile: PiecewiseConstant) -> Guess | None:
        """A guess from a plan (e.g. the sequential move): stage boundaries where its load
        crosses the stack edges, states and inputs sampled from its simulation."""
        scene = self.scene
        model = self.model
        x0 = np.array([scene.trolley.start_m, 0.0, scene.hoist.start_rope_m, 0.0, 0.0, 0.0])
        traj = simulate(model, profile, x0, model.parameter_values(gravity=scene.gravity),
                        points_per_arc=12)
        lx, _ = _load_xy(scene, traj.states, model)
        along = scene.direction * (lx - scene.trolley.start_m)
        crossed = scene.crossed()
        cuts = []
        for kind, j in zip(self.layout.kinds[:-1], self.layout.obstacles[:-1], strict=True):
            edge = crossed[j][0] if kind == "before" else crossed[j][1]
            after = np.flatnonzero(along >= edge)
            if after.size == 0:
                return None
            cuts.append(float(traj.time[after[0]]))
        total = profile.total_duration
        bounds = np.concatenate([[0.0], cuts, [total]])
        durations = np.diff(bounds)
        if np.any(durations <= 0.0):
            return None
        nodes = self._node_times(durations)
        time, unique = np.unique(traj.time, return_index=True)
        states = np.vstack([np.interp(nodes, time, row[unique]) for row in traj.states])
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        return Guess(durations=durations, states=states, inputs=profile(mids))

    def guess(self, name: str, sequential: PiecewiseConstant | None = None) -> Guess | None:
        """The initial guess of the start called ``name`` (one of :data:`START_NAMES`).

        Parameters
        ----------
        name : str
            Name of the start.
        sequential : PiecewiseConstant, optional
            The sequential move's inputs (needed by the ``"sequential"`` start).

        Returns
        -------
        Guess or None
            ``None`` for ``"straight"`` (the engine's straight lines) or when the start does
            not apply to this scene.
        """
        require_choice("name", name, START_NAMES)
        scene = self.scene
        crossed = scene.crossed()
        if name == "straight":
            return None
        if name == "sequential":
            return None if sequential is None else self._trajectory_guess(sequential)
        if not crossed:
            return None
        if name == "high":
            ropes = [scene.hoist.min_rope_m] * len(crossed)
        else:
            ropes = [max(scene.hoist.min_rope_m, scene.clearing_rope(ob) - 0.5)
                     for _, _, ob in crossed]
        return self._kinematic_guess(ropes)

    # -------------------------------------------------------------------------- solve
    def _solve_start(self, name: str, guess: Guess | None) -> SceneStart:
        scene = self.scene
        backoff = 0.0
        problem = self.problem
        solution = self.transcribed.solve(problem=problem, initial_guess=guess)
        rounds = 0
        check = _check(scene, _grid_profile(solution))
        while (solution.success and check.min_clearance is not None
               and check.min_clearance < scene.clearance_m - CLEARANCE_TOLERANCE
               and rounds < _BACKOFF_ROUNDS):
            backoff += 1.5 * (scene.clearance_m - check.min_clearance) + CLEARANCE_TOLERANCE
            problem = self._problem(backoff)
            solution = self.transcribed.solve(problem=problem, initial_guess=solution)
            check = _check(scene, _grid_profile(solution))
            rounds += 1
        return SceneStart(name, solution, check, backoff, rounds, scene.clearance_m)

    def solve(self, *, starts: Sequence[str] = START_NAMES, baselines: bool = True
              ) -> SceneResult:
        """Solve from every start, keep the best verified one, and build the baselines.

        Parameters
        ----------
        starts : sequence of str
            Names of :data:`START_NAMES` to try (those that do not apply are skipped).
        baselines : bool
            Also build the sequential and the overlapped move (the ``"sequential"`` start
            needs them).

        Returns
        -------
        SceneResult
        """
        if not starts:
            raise InvalidParameterError("starts", "must name at least one start", starts)
        for name in starts:
            require_choice("starts", name, START_NAMES)
        scene = self.scene
        table = scene_baselines(scene) if baselines else {}
        sequential = table["sequential"].profile if "sequential" in table else None
        tried: list[SceneStart] = []
        for name in dict.fromkeys(starts):
            guess = self.guess(name, sequential)
            if guess is None and name != "straight":
                continue
            tried.append(self._solve_start(name, guess))
        verified = [s for s in tried if s.solution.success and s.clearance_ok]
        pool = verified or [s for s in tried if s.solution.success] or tried
        best = min(pool, key=lambda s: s.solution.final_time)
        return SceneResult(scene, best, tuple(tried), table, self._structure_note(best))

    def _structure_note(self, best: SceneStart) -> str:
        solution = best.solution
        if not solution.success:
            return "not refined: the solve failed"
        active = []
        first = np.concatenate([[0], np.cumsum(solution.intervals)])
        for s, stage in enumerate(solution.problem.stages):
            for pc in stage.path_constraints:
                f = self.model.function(pc.expression)
                k0, k1 = first[s], first[s + 1] + 1
                values = np.asarray(f(solution.states[:, k0:k1],
                                      np.hstack([solution.inputs, solution.inputs[:, -1:]])
                                      [:, k0:k1],
                                      np.repeat(solution.parameters[:, None], k1 - k0, axis=1)
                                      )).ravel()
                gap = np.minimum(values - pc.lower, pc.upper - values)
                if np.any(gap <= 1e-6 * max(1.0, abs(pc.lower) if math.isfinite(pc.lower)
                                            else abs(pc.upper))):
                    active.append(pc.name)
        if active:
            return ("not refined: " + ", ".join(sorted(set(active))) + " active; the clearance "
                    "and edge constraints are second-order state constraints on the load "
                    "position (no input appears in them), which the structure refinement cannot"
                    " turn into input laws. The grid optimum is verified by the dense "
                    "re-simulation instead.")
        try:
            structure = detect_structure(solution, state_tolerance=1e-5)
            arcs = f"{len(structure.arcs)} arcs on the grid ({structure.sequence})"
        except CraneOCPError as error:  # pragma: no cover - detection of a solved grid
            arcs = f"no readable arcs ({error})"
        return (f"not refined: {arcs}, with interior arcs of the trolley and the hoist "
                "(singular or unresolved); refining that many arcs of the two-input nonlinear "
                "model by CVODES does not finish in minutes, so the grid optimum is verified "
                "by the dense re-simulation instead.")


def _grid_profile(solution: Solution) -> PiecewiseConstant:
    return PiecewiseConstant(np.maximum(solution.interval_durations, 0.0), solution.inputs)


@dataclass(frozen=True)
class SceneStart:
    """One start of the multi-start.

    Attributes
    ----------
    name : str
        One of :data:`START_NAMES`.
    solution : Solution
        The grid solution (after the back-off rounds).
    check : object
        Its dense re-simulation (trajectory, load path, clearance, residual sway).
    backoff : float
        Amount (m) by which the stack constraints were tightened so that the dense clearance
        holds between nodes.
    rounds : int
        Back-off re-solves.
    required_clearance : float
        The scene's ``clearance_m`` (m).
    """

    name: str
    solution: Solution = field(repr=False)
    check: _Check = field(repr=False)
    backoff: float
    rounds: int
    required_clearance: float

    @property
    def clearance_ok(self) -> bool:
        """Dense clearance at least ``clearance_m - CLEARANCE_TOLERANCE`` (or no stack)."""
        clearance = self.check.min_clearance
        return clearance is None or clearance >= self.required_clearance - CLEARANCE_TOLERANCE

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        sol = self.solution
        return {"name": self.name, "success": sol.success, "status": sol.status.status,
                "final_time_s": sol.final_time, "min_clearance_m": self.check.min_clearance,
                "clearance_ok": self.clearance_ok,
                "residual_sway_deg": math.degrees(self.check.residual_sway),
                "terminal_error": self.check.terminal_error,
                "backoff_m": self.backoff, "backoff_rounds": self.rounds,
                "iterations": sol.iterations, "solve_time_s": sol.solve_time}


#: Largest residual sway (rad) on the dense re-simulation of a move that passes its checks.
SWAY_LIMIT = math.radians(1e-3)


@dataclass(frozen=True)
class SceneResult:
    """The time-optimal move of a scene, verified, beside the sequential and overlapped moves.

    Attributes
    ----------
    scene : Scene
    best : SceneStart
        The fastest start that solved and keeps the clearance on the dense re-simulation.
    starts : tuple of SceneStart
        Every start tried, in order.
    baselines : mapping of str to SceneBaseline
    structure_note : str
        Whether and why the structure was not refined.
    """

    scene: Scene
    best: SceneStart = field(repr=False)
    starts: tuple[SceneStart, ...] = field(repr=False)
    baselines: Mapping[str, SceneBaseline] = field(default_factory=dict, repr=False)
    structure_note: str = ""

    @property
    def solution(self) -> Solution:
        """The best grid solution."""
        return self.best.solution

    @property
    def success(self) -> bool:
        """IPOPT solved the best start."""
        return self.solution.success

    @property
    def status(self) -> str:
        """IPOPT status of the best start."""
        return self.solution.status.status

    @property
    def final_time(self) -> float:
        """Duration of the optimal move (s)."""
        return self.solution.final_time

    @property
    def dense(self) -> Trajectory:
        """Dense re-simulation of the optimum on the nonlinear hoisting model (CVODES)."""
        return self.best.check.trajectory

    @property
    def load_x(self) -> np.ndarray:
        """Load position along the dense re-simulation (m)."""
        return self.best.check.load_x

    @property
    def load_height(self) -> np.ndarray:
        """Load height along the dense re-simulation (m)."""
        return self.best.check.load_height

    @property
    def min_clearance(self) -> float | None:
        """Smallest height above a stack on the dense re-simulation (m); ``None`` without
        stacks on the way."""
        return self.best.check.min_clearance

    @property
    def residual_sway(self) -> float:
        """``sqrt(phi^2 + (phi'/w)^2)`` at the end of the dense re-simulation (rad)."""
        return self.best.check.residual_sway

    @property
    def checks_passed(self) -> bool:
        """Solved, clearance kept on the dense re-simulation, residual sway below
        :data:`SWAY_LIMIT`."""
        return (self.success and self.best.clearance_ok
                and self.residual_sway <= SWAY_LIMIT)

    @property
    def profile(self) -> PiecewiseConstant:
        """Trolley and rope accelerations (m/s^2, two rows) of the optimum."""
        return _grid_profile(self.solution)

    def saved_percent(self, name: str) -> float | None:
        """Time saved by the optimum against a baseline (%), ``None`` when not solved.

        Parameters
        ----------
        name : str
            Name of a baseline in :attr:`baselines`.
        """
        if not self.success or name not in self.baselines:
            return None
        return 100.0 * (1.0 - self.final_time / self.baselines[name].time)

    @property
    def note(self) -> str:
        """One sentence on the time saved."""
        if not self.success:
            return f"the solve failed ({self.status}): no optimum to compare"
        parts = [f"{self.saved_percent(n):.1f} % faster than the {n} move "
                 f"({self.baselines[n].time:.3f} s)" for n in self.baselines]
        return (f"optimum {self.final_time:.3f} s: " + ", ".join(parts)) if parts else (
            f"optimum {self.final_time:.3f} s")

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``crane-ocp scene --json``)."""
        sol = self.solution
        scene = self.scene
        return {
            "problem": "scene",
            "success": self.success,
            "status": self.status,
            "checks_passed": self.checks_passed,
            "final_time_s": self.final_time,
            "min_clearance_m": self.min_clearance,
            "required_clearance_m": scene.clearance_m,
            "residual_sway_deg": math.degrees(self.residual_sway),
            "max_sway_angle_deg": math.degrees(float(np.max(np.abs(
                self.dense.state("sway_angle"))))),
            "terminal_error": self.best.check.terminal_error,
            "best_start": self.best.name,
            "starts": [s.as_dict() for s in self.starts],
            "stages": [stage.name for stage in sol.problem.stages],
            "stage_durations_s": list(sol.stage_durations),
            "grid": {"intervals": int(sol.inputs.shape[1]), "iterations": sol.iterations,
                     "solve_time_s": sol.solve_time, "build_time_s": sol.build_time},
            "structure": self.structure_note,
            "baselines": {name: b.as_dict(self.final_time if self.success else None)
                          for name, b in self.baselines.items()},
            "time_saved_percent": {name: self.saved_percent(name) for name in self.baselines},
            "note": self.note,
        }


def solve_scene(scene: Scene, *, intervals: int = 150, substeps: int = 4,
                model: str = "nonlinear", starts: Sequence[str] = START_NAMES,
                baselines: bool = True, options: SolverOptions | None = None) -> SceneResult:
    """Build and solve a scene; see :class:`SceneSolver`.

    Parameters
    ----------
    scene : Scene
        The validated scene.
    intervals, substeps, model, options
        See :class:`SceneSolver`.
    starts, baselines
        See :meth:`SceneSolver.solve`.

    Returns
    -------
    SceneResult
    """
    return SceneSolver(scene, intervals=intervals, substeps=substeps, model=model,
                       options=options).solve(starts=starts, baselines=baselines)


def scene_report_section(result: SceneResult, figure: str | None = None) -> str:
    """A markdown section: the optimum, every start and the baselines.

    Parameters
    ----------
    result : SceneResult
        E.g. :func:`solve_scene`.
    figure : str, optional
        File name of the figure to reference.

    Returns
    -------
    str
    """
    scene = result.scene
    data = result.as_dict()
    lines = [
        "## Container-terminal scene: hoisting over the stacks\n",
        f"Trolley {scene.trolley.start_m:g} m -> {scene.trolley.end_m:g} m, rope "
        f"{scene.hoist.start_rope_m:g} m -> {scene.hoist.end_rope_m:g} m (limits "
        f"{scene.hoist.min_rope_m:g}..{scene.hoist.max_rope_m:g} m), "
        f"{len(scene.obstacles)} stack(s), clearance {scene.clearance_m:g} m, rail at "
        f"{scene.rail_height_m:g} m. Nonlinear hoisting pendulum, RK4 multiple shooting, one "
        "stage per passage beside/over a stack; clearance and sway from the dense CVODES "
        "re-simulation. " + result.note + ".\n",
        "| move | time (s) | saved by the optimum (%) | min clearance (m) | residual sway (deg) "
        "|",
        "|---|---|---|---|---|",
        f"| optimum (start {result.best.name}, {data['status']}) | {result.final_time:.4f} | 0 |"
        f" {_fmt(result.min_clearance)} | {math.degrees(result.residual_sway):.2e} |",
    ]
    for name, b in result.baselines.items():
        lines.append(f"| {name} | {b.time:.4f} | {_fmt(result.saved_percent(name))} | "
                     f"{_fmt(b.min_clearance)} | {math.degrees(b.residual_sway):.3g} |")
    lines += ["", "Starts of the multi-start (distinct homotopy classes of the guess):", "",
              "| start | status | time (s) | min clearance (m) | back-off (m) |",
              "|---|---|---|---|---|"]
    for s in result.starts:
        lines.append(f"| {s.name} | {s.solution.status.status} | {s.solution.final_time:.4f} |"
                     f" {_fmt(s.check.min_clearance)} | {s.backoff:.2e} |")
    lines += ["", f"Structure: {result.structure_note}", ""]
    if figure:
        lines.append(f"![scene]({figure})\n")
    return "\n".join(lines) + "\n"


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.6g}"
