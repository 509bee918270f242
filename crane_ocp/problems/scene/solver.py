"""The time-optimal scene move as a :class:`~crane_ocp.problems.pipeline.Family`: the
multi-stage problem over the stacks, built once, solved from several starts, with the clearance
backed off until the dense check holds."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import casadi as ca
import numpy as np

from crane_ocp.errors import CraneOCPError, InvalidParameterError, require_choice, require_integer
from crane_ocp.problem import MIN_INTERVALS_PER_PERIOD, FreeTime, PathConstraint, Problem, Stage
from crane_ocp.problems import models
from crane_ocp.problems.moves import pendulum_period, time_guess
from crane_ocp.problems.pipeline import Family, GridSolver, Run, best_attempt, solve
from crane_ocp.problems.scene.baselines import SceneBaseline, scene_baselines
from crane_ocp.problems.scene.checks import (
    SceneCheck,
    check_profile,
    grid_profile,
    load_xy,
    ramp_time,
    resimulate,
)
from crane_ocp.problems.scene.results import (
    ROPE_TOLERANCE,
    SWAY_LIMIT_TOLERANCE,
    SceneResult,
    SceneStart,
)
from crane_ocp.problems.scene.spec import CLEARANCE_TOLERANCE, START_NAMES, Scene
from crane_ocp.simulate import PiecewiseConstant
from crane_ocp.solution import Solution
from crane_ocp.structure import detect_structure
from crane_ocp.transcription import RK4, Guess, Method, MultipleShooting, SolverOptions

#: Re-solves with the stack constraints tightened before a scene move is given up on.
_BACKOFF_ROUNDS = 4
#: The grid size of a scene when none is given and the move is short (see scene_intervals).
DEFAULT_INTERVALS = 150
#: The largest grid chosen automatically.
MOST_INTERVALS = 1200
#: The finest RK4 steps per interval a move is solved again with when its dense check fails.
MAX_SUBSTEPS = 16

#: The states a scene move may start from beside its own position and rope length (SI units).
MOVING_STATES = ("speed", "rope_speed", "sway_angle", "sway_rate")


class _Layout(NamedTuple):
    """The multi-stage layout of a scene: per stage its kind ("free", "before", "over",
    "after") and its obstacle's index in ``scene.crossed()`` (-1 for none)."""

    kinds: tuple[str, ...]
    obstacles: tuple[int, ...]


def _layout(scene: Scene) -> _Layout:
    kinds: list[str] = []
    index: list[int] = []
    crossed = scene.crossed()
    for j, (a, _, _) in enumerate(crossed):
        kinds += ["before", "over"] if a > 0.0 else ["over"]
        index += [j, j] if a > 0.0 else [j]
    if not crossed or crossed[-1][1] < scene.distance:
        kinds.append("free" if not crossed else "after")
        index.append(len(crossed) - 1)
    return _Layout(tuple(kinds), tuple(index))


def scene_resolution(scene: Scene) -> tuple[float, float, int]:
    """The grid rule of a scene: a lower bound of its duration (s, the trolley's or the
    hoist's own time-optimal ramp), the pendulum period at the shortest rope (s), and the
    fewest control intervals: :data:`~crane_ocp.problem.MIN_INTERVALS_PER_PERIOD` per period
    over that duration, and 8 per stage.

    Parameters
    ----------
    scene : Scene
        The validated scene.

    Returns
    -------
    tuple of (float, float, int)
    """
    h, t = scene.hoist, scene.trolley
    period = pendulum_period(h.min_rope_m, scene.gravity)
    shortest = max(ramp_time(scene.distance, t.max_speed_m_s, t.max_accel_m_s2),
                   ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s, h.max_accel_m_s2))
    needed = max(math.ceil(MIN_INTERVALS_PER_PERIOD * shortest / period),
                 8 * len(_layout(scene).kinds))
    return shortest, period, needed


def scene_intervals(scene: Scene) -> int:
    """The grid size of a scene when none is given: :data:`DEFAULT_INTERVALS`, or the
    resolution rule's minimum (:func:`scene_resolution`) for a long move, up to
    :data:`MOST_INTERVALS`.

    Parameters
    ----------
    scene : Scene
        The validated scene.

    Raises
    ------
    InvalidParameterError
        When the rule needs more than :data:`MOST_INTERVALS`, naming the limit that makes the
        move that long (not ``intervals``, which the caller did not give).
    """
    shortest, period, needed = scene_resolution(scene)
    if needed > MOST_INTERVALS:
        h, t = scene.hoist, scene.trolley
        hoisting = ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s,
                             h.max_accel_m_s2) >= shortest
        raise InvalidParameterError(
            "hoist.max_speed_m_s" if hoisting else "trolley.max_speed_m_s",
            f"the move lasts at least {shortest:.4g} s, {shortest / period:.4g} pendulum "
            f"periods of {period:.4g} s at hoist.min_rope_m: a grid that resolves the sway "
            f"needs {needed} intervals, more than the {MOST_INTERVALS} chosen automatically "
            "(give intervals to insist)", h.max_speed_m_s if hoisting else t.max_speed_m_s)
    return max(DEFAULT_INTERVALS, needed)


def _required_intervals(scene: Scene, intervals: int) -> int:
    """``intervals`` as given, refused (naming ``intervals``) below the resolution rule."""
    shortest, period, needed = scene_resolution(scene)
    if intervals < needed:
        raise InvalidParameterError(
            "intervals", f"must be >= {needed} for this scene: it lasts at least "
            f"{shortest:.4g} s, the grid needs {MIN_INTERVALS_PER_PERIOD} intervals per "
            f"pendulum period at the shortest rope ({period:.4g} s) and 8 per stage "
            f"({len(_layout(scene).kinds)} stages)", intervals)
    return intervals


def _spaced(cuts: np.ndarray, total: float) -> np.ndarray:
    """Stage boundaries ``cuts`` (s) made strictly increasing inside ``(0, total)``, at least
    ``1e-3 total`` apart (two stack edges crossed at once still leave each stage a duration)."""
    cuts = np.array(cuts, dtype=float)
    floor = 1e-3 * total
    for i in range(cuts.size):
        cuts[i] = max(cuts[i], (cuts[i - 1] if i else 0.0) + floor)
    return np.minimum(cuts, total - floor * (cuts.size - np.arange(cuts.size)))


def _kept(tried: Sequence[SceneStart], sway_limit: float | None,
          fallback: SceneStart | None = None) -> SceneStart:
    """The fastest start that passes every check of the dense re-simulation
    (:meth:`SceneStart.failed_checks`), else ``fallback`` (default: the fastest solved one,
    else the last)."""
    passing = [s for s in tried if not s.failed_checks(sway_limit)]
    if passing:
        return min(passing, key=lambda s: s.solution.final_time)
    if fallback is not None:
        return fallback
    solved = [s for s in tried if s.solution.success]
    return min(solved, key=lambda s: s.solution.final_time) if solved else tried[-1]


class SceneSolver(Family[Scene, SceneResult]):
    """A scene's time-optimal move, built once and solved from several starts: the family of
    one scene, solved by :func:`crane_ocp.problems.pipeline.solve` (its starts are the named
    guesses, its dense check backs the stack constraints off, :attr:`margin_rounds` times).

    Parameters
    ----------
    scene : Scene
        The validated scene.
    intervals : int, optional
        Control intervals N over all stages (distributed by the guessed stage durations).
        Default: :func:`scene_intervals`, sized for the move; a given N below the resolution
        rule (:func:`scene_resolution`) is refused, naming ``intervals``.
    substeps : int
        RK4 steps per interval.
    model : {"nonlinear", "linear"}
        The hoisting pendulum the optimiser sees: nonlinear (default) or model (25); the
        dense re-simulation always uses the nonlinear model.
    options : SolverOptions, optional
        IPOPT options (default: :class:`~crane_ocp.transcription.SolverOptions` ``()``).
    """

    margin_rounds = _BACKOFF_ROUNDS
    close_starts = False
    refines = False

    def __init__(self, scene: Scene, *, intervals: int | None = None, substeps: int = 4,
                 model: str = "nonlinear", options: SolverOptions | None = None) -> None:
        if not isinstance(scene, Scene):
            raise InvalidParameterError("scene", "must be a Scene", type(scene).__name__)
        self.scene = scene
        require_choice("model", model, ("nonlinear", "linear"))
        self.model = models.hoisting(model == "nonlinear")
        self.substeps = require_integer("substeps", substeps, minimum=1)
        self.model_name = model
        self.options = options
        self.layout = _layout(scene)
        self.intervals = scene_intervals(scene) if intervals is None else _required_intervals(
            scene, require_integer("intervals", intervals, minimum=4))
        t, stages = scene.trolley, len(self.layout.kinds)
        x, m = self.model.x, self.model
        length, phi = x[m.state_index("rope_length")], x[m.state_index("sway_angle")]
        self._along = scene.direction * (x[m.state_index("position")] + length * ca.sin(phi)
                                         - t.start_m)
        self._height = scene.rail_height_m - length * ca.cos(phi)
        total = self._total_guess()
        self._bounds = np.concatenate([[0.0], self._cut_times(total), [total]])
        self._durations = np.diff(self._bounds)
        weights = self._durations / float(np.sum(self._durations))
        counts = 8 + np.floor(weights * (self.intervals - 8 * stages)).astype(int)
        counts[int(np.argmax(weights))] += self.intervals - int(np.sum(counts))
        self._counts = tuple(int(c) for c in counts)
        self._rope_backoffs = (0.0, 0.0)  # m below hoist.max_rope_m, above hoist.min_rope_m
        self.problem = self._problem(0.0)
        self.grid = GridSolver(self, self.intervals, options=options)
        self.transcribed = self.grid.transcribed
        self._names: Sequence[str] = START_NAMES
        self._table: Mapping[str, SceneBaseline] = {}
        self._checks: dict[int, tuple[Solution, SceneCheck]] = {}
        self._initial: dict[str, float] = {}
        self._sway_limit: float | None = None
        self._sway_backoff = 0.0
        self._seed: tuple[str, Solution] | None = None
        self._backoffs = (0.0, 0.0)

    # ---------------------------------------------------------------- formulation
    def _total_guess(self) -> float:
        scene = self.scene
        t, h = scene.trolley, scene.hoist
        guess = max(time_guess(scene.distance, max(h.start_rope_m, h.end_rope_m),
                               t.max_speed_m_s, t.max_accel_m_s2, scene.gravity),
                    ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s, h.max_accel_m_s2))
        crossed = scene.crossed()
        if crossed:
            rope = min(scene.clearing_rope(ob) for _, _, ob in crossed)
            up, down = (ramp_time(min(rope - end, 0.0), h.max_speed_m_s, h.max_accel_m_s2)
                        for end in (h.start_rope_m, h.end_rope_m))
            guess = max(guess, up + down + (crossed[-1][1] - crossed[0][0]) / t.max_speed_m_s)
        return guess

    def _edges(self) -> list[float]:
        """The travel coordinate (m) of each stage's end but the last: a stack edge."""
        crossed = self.scene.crossed()
        return [crossed[j][0] if kind == "before" else crossed[j][1] for kind, j in
                zip(self.layout.kinds[:-1], self.layout.obstacles[:-1], strict=True)]

    def _cut_times(self, total: float) -> np.ndarray:
        """Stage boundaries (s) where a cosine travel profile of ``total`` s crosses the
        stack edges, strictly increasing inside ``(0, total)``."""
        d = self.scene.distance
        cuts = np.array([total / math.pi * math.acos(1.0 - 2.0 * min(max(edge / d, 0.0), 1.0))
                         for edge in self._edges()], dtype=float)
        return _spaced(cuts, total)

    def _problem(self, backoff: float, horizontal: float | None = None) -> Problem:
        """The multi-stage problem with the stack constraints tightened: the clearance over
        a stack by ``backoff`` (m), the bounds beside a stack by ``horizontal`` (m, default
        ``backoff``), never past 45 % of the room between a stack and the next stack or the
        start or the end (a band stays a band: an empty one is a bug, not bad input)."""
        scene = self.scene
        t, h = scene.trolley, scene.hoist
        crossed = scene.crossed()
        side = backoff if horizontal is None else horizontal
        end = scene.distance

        def shrink(room: float) -> float:
            return min(side, 0.45 * max(room, 0.0))

        beside = [PathConstraint(self._along, lower=b + shrink(-b), upper=math.inf,
                                 name="beside a stack behind", enforce="nodes") if b < 0.0
                  else PathConstraint(self._along, lower=-math.inf, upper=a - shrink(a - end),
                                      name="beside a stack ahead", enforce="nodes")
                  for a, b, _ in scene.spans() if b < 0.0 or a > end]
        upper = 10.0 * float(np.sum(self._durations))
        inputs = {"acceleration": (-t.max_accel_m_s2, t.max_accel_m_s2),
                  "hoist_acceleration": (-h.max_accel_m_s2, h.max_accel_m_s2)}
        states = {"speed": (-t.max_speed_m_s, t.max_speed_m_s),
                  "rope_speed": (-h.max_speed_m_s, h.max_speed_m_s),
                  "rope_length": (h.min_rope_m + self._rope_backoffs[0],
                                  h.max_rope_m - self._rope_backoffs[1])}
        stages = []
        for s, (kind, j) in enumerate(zip(*self.layout, strict=True)):
            constraints = list(beside)
            if kind == "over":
                constraints.append(PathConstraint(
                    self._height, lower=crossed[j][2].height_m + scene.clearance_m + backoff,
                    upper=math.inf, name=f"clear stack {j}", enforce="nodes"))
                # over stack j the load stays off the neighbouring stacks' sides: a long rope
                # can swing it back under the previous stack's top between two stages
                lower = (crossed[j - 1][1] + shrink(crossed[j][0] - crossed[j - 1][1])
                         if j > 0 else -math.inf)
                higher = (crossed[j + 1][0] - shrink(crossed[j + 1][0] - crossed[j][1])
                          if j + 1 < len(crossed) else math.inf)
                if math.isfinite(lower) or math.isfinite(higher):
                    constraints.append(PathConstraint(
                        self._along, lower=lower, upper=higher,
                        name=f"off the stacks next to stack {j}", enforce="nodes"))
            elif kind == "before":
                near = crossed[j][0]
                band = ((crossed[j - 1][1] + shrink(near - crossed[j - 1][1]), near - shrink(
                    near - crossed[j - 1][1])) if j > 0 else (-math.inf, near - shrink(near)))
            elif kind == "after":
                far = crossed[j][1]
                band = (far + shrink(end - far), math.inf)
            if kind in ("before", "after"):
                constraints.append(PathConstraint(self._along, lower=band[0], upper=band[1],
                                                  name=f"beside stack {j}", enforce="nodes"))
            stages.append(Stage(
                duration=FreeTime(float(self._durations[s]), lower=0.0, upper=upper),
                intervals=self._counts[s], input_bounds=inputs, state_bounds=states,
                path_constraints=tuple(constraints), name=f"{kind} {j}"))
        rest = {"speed": 0.0, "rope_speed": 0.0, "sway_angle": 0.0, "sway_rate": 0.0}
        return Problem(self.model, stages,
                       initial_state={**rest, "position": t.start_m,
                                      "rope_length": h.start_rope_m},
                       final_state={**rest, "position": t.end_m, "rope_length": h.end_rope_m},
                       parameters={"gravity": scene.gravity})

    # --------------------------------------------------------- the family's parts
    def formulate(self, spec: Scene, intervals: int) -> Problem:
        return self.problem

    def template(self, intervals: int) -> Problem:
        return self.problem

    def _shortfalls(self, grid: Solution, check: SceneCheck) -> tuple[float, float]:
        """How far (m) the dense load path of ``grid`` enters a stack plus ``clearance_m``:
        the largest shortfall below the clearance height in a stage over that stack
        (vertical), and the largest depth past a stack's side in a stage beside it
        (horizontal): each is backed off on the constraints of its own kind."""
        scene = self.scene
        bounds = np.concatenate([[0.0], np.cumsum(grid.stage_durations)])
        stage = np.clip(np.searchsorted(bounds, check.trajectory.time, side="right") - 1, 0,
                        len(self.layout.kinds) - 1)
        along = scene.direction * (check.load_x - scene.trolley.start_m)
        crossed = [ob for _, _, ob in scene.crossed()]
        vertical = horizontal = 0.0
        for a, b, ob in scene.spans():
            top = ob.height_m + scene.clearance_m - CLEARANCE_TOLERANCE
            inside = np.flatnonzero((along >= a) & (along <= b) & (check.load_height < top))
            for k in inside:
                kind, j = self.layout.kinds[stage[k]], self.layout.obstacles[stage[k]]
                if kind == "over" and crossed[j] == ob:
                    vertical = max(vertical, top - float(check.load_height[k]))
                else:
                    horizontal = max(horizontal, float(min(along[k] - a, b - along[k])))
        return vertical, horizontal

    def tightened(self, spec: Scene, intervals: int, margin: float) -> Problem:
        problem = self._problem(*self._backoffs)
        if self._sway_limit is None or self._sway_backoff == 0.0:
            return problem
        b = self._sway_limit - self._sway_backoff
        return problem.with_(stages=[stage.with_(state_bounds={
            **stage.state_bounds, "sway_angle": (-b, b)}) for stage in problem.stages])

    def grid_method(self) -> Method:
        return MultipleShooting(RK4(self.substeps))

    def parameters(self, spec: Scene) -> dict[str, float]:
        return {}

    def starts(self, spec: Scene, problem: Problem) -> dict[str, Guess | Solution | None]:
        if self._seed is not None:
            return {self._seed[0]: self._seed[1]}
        sequential = self._table["sequential"].profile if "sequential" in self._table else None
        guesses = {name: self.guess(name, sequential) for name in dict.fromkeys(self._names)}
        return {name: g for name, g in guesses.items() if g is not None or name == "straight"}

    def _dense(self, grid: Solution) -> SceneCheck:
        """The dense check of ``grid``, simulated once per solve."""
        if self._checks.get(id(grid), (None,))[0] is not grid:
            self._checks[id(grid)] = (grid, check_profile(self.scene, grid_profile(grid),
                                                          initial_state=self._initial))
        return self._checks[id(grid)][1]

    def tighten(self, spec: Scene, grid: Solution, margin: float) -> float | None:
        """The dense check: the clearance, and the sway limit where there is one. A load path
        short of ``clearance_m - CLEARANCE_TOLERANCE`` by ``d`` over a stack backs the
        clearance constraints off by ``1.5 d + CLEARANCE_TOLERANCE``, one past a stack's side
        by ``d`` the bounds beside the stacks (:meth:`_shortfalls`); a
        dense sway beyond the limit by ``e`` backs the node bound ``|sway| <= limit`` off by
        ``1.5 e + SWAY_LIMIT_TOLERANCE`` (never below the initial sway), and the clearance by
        at least ``CLEARANCE_TOLERANCE`` so that every round has a larger margin (the sway
        back-off restarts with each start, at margin 0).

        Parameters
        ----------
        spec : Scene
            The scene.
        grid : Solution
            A successful grid solution.
        margin : float
            The clearance back-off (m) it was solved with.
        """
        check = self._dense(grid)
        if margin == 0.0:
            self._sway_backoff, self._backoffs = 0.0, (0.0, 0.0)
            self._rope_backoffs = (0.0, 0.0)
        clearance, step = check.min_clearance, 0.0
        if clearance is not None and clearance < spec.clearance_m - CLEARANCE_TOLERANCE:
            vertical, horizontal = self._shortfalls(grid, check)
            if vertical == 0.0 and horizontal == 0.0:
                vertical = spec.clearance_m - CLEARANCE_TOLERANCE - clearance
            steps = [1.5 * d + abs(CLEARANCE_TOLERANCE) if d > 0.0 else 0.0
                     for d in (vertical, horizontal)]
            self._backoffs = (self._backoffs[0] + steps[0], self._backoffs[1] + steps[1])
            step = max(steps)
        limit = self._sway_limit
        if limit is not None and check.max_sway > limit + SWAY_LIMIT_TOLERANCE:
            room = limit - abs(self._initial.get("sway_angle", 0.0))
            self._sway_backoff = min(self._sway_backoff + 1.5 * (check.max_sway - limit)
                                     + SWAY_LIMIT_TOLERANCE, 0.5 * room)
            step = max(step, CLEARANCE_TOLERANCE)
        # a rope past its limits between the nodes by d: the node bound backed off by
        # 1.5 d + ROPE_TOLERANCE, never past half the room the start and end ropes leave
        h = spec.hoist
        rope = check.trajectory.state("rope_length")
        ends = (h.start_rope_m, h.end_rope_m)
        rooms = (min(ends) - h.min_rope_m, h.max_rope_m - max(ends))
        excess = (h.min_rope_m - float(np.min(rope)), float(np.max(rope)) - h.max_rope_m)
        backoffs = list(self._rope_backoffs)
        for side in (0, 1):
            if excess[side] > ROPE_TOLERANCE and backoffs[side] < 0.5 * rooms[side]:
                backoffs[side] = min(backoffs[side] + 1.5 * excess[side] + ROPE_TOLERANCE,
                                     0.5 * rooms[side])
                step = max(step, CLEARANCE_TOLERANCE)
        self._rope_backoffs = (backoffs[0], backoffs[1])
        return None if step == 0.0 else margin + step

    def assemble(self, run: Run[Scene]) -> SceneResult:
        scene = run.spec
        limits = (scene.hoist.min_rope_m, scene.hoist.max_rope_m)
        tried = tuple(SceneStart(a.name, a.grid, self._dense(a.grid), a.margin, a.rounds,
                                 scene.clearance_m, limits) for a in run.attempts)
        kept = best_attempt(run.attempts)
        best = _kept(tried, run.pose.sway_limit,
                     next(s for s, a in zip(tried, run.attempts, strict=True) if a is kept))
        return SceneResult(scene, best, tried, self._table, self._structure_note(best),
                           dict(run.initial_state), run.pose.sway_limit)

    # ----------------------------------------------------------------------- guesses
    def _node_times(self, durations: np.ndarray) -> np.ndarray:
        steps = np.repeat(durations / np.array(self._counts), self._counts)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def _kinematic_guess(self, over_rope: Sequence[float]) -> Guess:
        """Cosine travel, rope piecewise linear: start -> ``over_rope[j]`` over stack j ->
        end, no sway."""
        t, h, bounds = self.scene.trolley, self.scene.hoist, self._bounds
        total = bounds[-1]
        knots_t, knots_l = [0.0], [h.start_rope_m]
        for s, (kind, j) in enumerate(zip(*self.layout, strict=True)):
            if kind == "over":
                knots_t += [bounds[s], bounds[s + 1]]
                knots_l += [over_rope[j], over_rope[j]]
        order = np.argsort(knots_t + [total], kind="stable")
        kt = np.asarray(knots_t + [total])[order]
        kl = np.asarray(knots_l + [h.end_rope_m])[order]
        kt = np.maximum.accumulate(kt + 1e-9 * np.arange(kt.size))
        nodes = self._node_times(np.diff(bounds))
        w, span = math.pi / total, t.end_m - t.start_m
        rope = np.interp(nodes, kt, kl)
        rope_speed = np.gradient(rope, nodes)
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        acc = np.clip(span * 0.5 * w * w * np.cos(w * mids), -t.max_accel_m_s2,
                      t.max_accel_m_s2)
        hoist = np.clip(np.diff(rope_speed) / np.diff(nodes), -h.max_accel_m_s2,
                        h.max_accel_m_s2)
        zero = np.zeros_like(nodes)
        states = np.vstack([t.start_m + span * 0.5 * (1.0 - np.cos(w * nodes)),
                            span * 0.5 * w * np.sin(w * nodes), rope, rope_speed, zero, zero])
        return Guess(durations=np.diff(bounds), states=states, inputs=np.vstack([acc, hoist]))

    def _trajectory_guess(self, profile: PiecewiseConstant) -> Guess | None:
        """A guess from a plan (e.g. the sequential move): stage boundaries where its load
        crosses the stack edges, states and inputs sampled from its simulation."""
        scene = self.scene
        traj = resimulate(scene, profile, self.model)
        along = scene.direction * (load_xy(scene, traj.states, self.model)[0]
                                   - scene.trolley.start_m)
        cuts = []
        for edge in self._edges():
            after = np.flatnonzero(along >= edge)
            if after.size == 0:
                return None
            k = int(after[0])
            if k == 0 or along[k] == along[k - 1]:
                cuts.append(float(traj.time[k]))
            else:  # the crossing between two samples (a narrow gap falls between them)
                w = (edge - along[k - 1]) / (along[k] - along[k - 1])
                cuts.append(float(traj.time[k - 1] + w * (traj.time[k] - traj.time[k - 1])))
        total = profile.total_duration
        durations = np.diff(np.concatenate([[0.0], _spaced(np.array(cuts), total), [total]]))
        if np.any(durations <= 0.0):
            return None
        nodes = self._node_times(durations)
        time, unique = np.unique(traj.time, return_index=True)
        states = np.vstack([np.interp(nodes, time, row[unique]) for row in traj.states])
        return Guess(durations=durations, states=states,
                     inputs=profile(0.5 * (nodes[:-1] + nodes[1:])))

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
        if name == "sequential":
            return None if sequential is None else self._trajectory_guess(sequential)
        if name == "straight" or not crossed:
            return None
        low = scene.hoist.min_rope_m
        return self._kinematic_guess([low if name == "high" else max(
            low, scene.clearing_rope(ob) - 0.5) for _, _, ob in crossed])

    # -------------------------------------------------------------------------- solve
    def solve(self, *, starts: Sequence[str] = START_NAMES, baselines: bool = True,
              initial_state: Mapping[str, float] | None = None,
              sway_limit: float | None = None) -> SceneResult:
        """Solve from every start, keep the best verified one, and build the baselines.

        Parameters
        ----------
        starts : sequence of str
            Names of :data:`START_NAMES` to try (those that do not apply are skipped).
        baselines : bool
            Also build the sequential and the overlapped move (the ``"sequential"`` start
            needs them). They are rest-to-rest moves: from a moving state there are none.
        initial_state : mapping of str to float, optional
            The measured speeds, sway and sway rate the move starts with (names of
            :data:`MOVING_STATES`, SI units; the position and rope length are the scene's);
            checked against the scene's limits by the posed problem, before any solve.
        sway_limit : float, optional
            Largest ``|sway angle|`` (rad) during the move: a node bound, backed off while the
            dense re-simulation exceeds it (:meth:`tighten`); :attr:`SceneResult.sway_limit_ok`
            says whether the dense re-simulation keeps it.

        Returns
        -------
        SceneResult
        """
        if not starts:
            raise InvalidParameterError("starts", "must name at least one start", starts)
        for name in starts:
            require_choice("starts", name, START_NAMES)
        moving = {name: float(v) for name, v in (initial_state or {}).items() if v != 0.0}
        for name in moving:
            require_choice("initial_state", name, MOVING_STATES)
        self._names = tuple(starts)
        self._table = scene_baselines(self.scene) if baselines and not moving else {}
        result = self._run(moving, sway_limit)
        substeps = self.substeps
        while (result.solution.success and result.failed_checks
               and set(result.failed_checks) <= {"residual sway", "terminal state"}
               and substeps < MAX_SUBSTEPS and self.model_name == "nonlinear"):
            # the dense check misses what the grid's RK4 steps cannot show (a residual sway of
            # their error) or the target (a point IPOPT solved to its acceptable level only):
            # the best move again, from itself, with RK4 steps of half the length (a short
            # clearance is the back-off's to mend)
            substeps *= 2
            finer = SceneSolver(self.scene, intervals=self.intervals, substeps=substeps,
                                model=self.model_name, options=self.options)
            finer.close_starts = True
            finer._seed = (f"{result.best.name.split(' (')[0]} (RK4 x{substeps})",
                           result.solution)
            finer._table = self._table
            again = finer._run(moving, sway_limit)
            tried = result.starts + again.starts
            best = _kept(tried, sway_limit)
            result = SceneResult(self.scene, best, tried, self._table,
                                 self._structure_note(best), dict(result.initial_state),
                                 sway_limit)
        return result

    def _run(self, moving: dict[str, float], sway_limit: float | None) -> SceneResult:
        """The pipeline's solve of this built grid from this solver's starts."""
        self._checks, self._initial = {}, moving
        self._sway_limit, self._sway_backoff = sway_limit, 0.0
        return solve(self, self.scene, intervals=self.intervals, solver=self.grid,
                     refine_structure=False, initial_state=moving or None,
                     sway_limit=sway_limit)

    def _structure_note(self, best: SceneStart) -> str:
        solution = best.solution
        if not solution.success:
            return "not refined: the solve failed"
        active = []
        first = np.concatenate([[0], np.cumsum(solution.intervals)])
        inputs = np.hstack([solution.inputs, solution.inputs[:, -1:]])
        for s, stage in enumerate(solution.problem.stages):
            k0, k1 = first[s], first[s + 1] + 1
            for pc in stage.path_constraints:
                values = np.asarray(self.model.function(pc.expression)(
                    solution.states[:, k0:k1], inputs[:, k0:k1],
                    np.repeat(solution.parameters[:, None], k1 - k0, axis=1))).ravel()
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


def solve_scene(scene: Scene, *, intervals: int | None = None, substeps: int = 4,
                model: str = "nonlinear", starts: Sequence[str] = START_NAMES,
                baselines: bool = True, options: SolverOptions | None = None,
                initial_state: Mapping[str, float] | None = None,
                sway_limit: float | None = None) -> SceneResult:
    """Build and solve a scene; see :class:`SceneSolver`.

    Parameters
    ----------
    scene : Scene
        The validated scene.
    intervals, substeps, model, options
        See :class:`SceneSolver`.
    starts, baselines, initial_state, sway_limit
        See :meth:`SceneSolver.solve`.

    Returns
    -------
    SceneResult
    """
    return SceneSolver(scene, intervals=intervals, substeps=substeps, model=model,
                       options=options).solve(starts=starts, baselines=baselines,
                                              initial_state=initial_state,
                                              sway_limit=sway_limit)
