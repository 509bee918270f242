"""The time-optimal scene move: the multi-stage problem over the stacks, built once, solved
from several starts, with the clearance backed off until the dense check holds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from crane_ocp.errors import CraneOCPError, InvalidParameterError, require_choice, require_integer
from crane_ocp.problem import MIN_INTERVALS_PER_PERIOD, FreeTime, PathConstraint, Problem, Stage
from crane_ocp.problems import models
from crane_ocp.problems.scene.baselines import scene_baselines
from crane_ocp.problems.scene.checks import check_profile, grid_profile, load_xy, ramp_time
from crane_ocp.problems.scene.results import SceneResult, SceneStart
from crane_ocp.problems.scene.spec import CLEARANCE_TOLERANCE, START_NAMES, Scene
from crane_ocp.simulate import PiecewiseConstant, simulate
from crane_ocp.structure import detect_structure
from crane_ocp.transcription import RK4, Guess, MultipleShooting, SolverOptions, build

#: Re-solves with the stack constraints tightened before a scene move is given up on.
_BACKOFF_ROUNDS = 4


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
        self.model = models.hoisting(model == "nonlinear")
        self.intervals = require_integer("intervals", intervals, minimum=4)
        self.substeps = require_integer("substeps", substeps, minimum=1)
        self.layout = _layout(scene)
        h, t = scene.hoist, scene.trolley
        period = 2.0 * math.pi * math.sqrt(h.min_rope_m / scene.gravity)
        unshaped = ramp_time(scene.distance, t.max_speed_m_s, t.max_accel_m_s2)
        shortest = max(unshaped, ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s,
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
        unshaped = ramp_time(scene.distance, t.max_speed_m_s, t.max_accel_m_s2)
        longest = max(h.start_rope_m, h.end_rope_m)
        guess = unshaped + 0.5 * 2.0 * math.pi * math.sqrt(longest / scene.gravity)
        hoist = ramp_time(h.end_rope_m - h.start_rope_m, h.max_speed_m_s, h.max_accel_m_s2)
        guess = max(guess, hoist)
        crossed = scene.crossed()
        if crossed:
            rope = min(scene.clearing_rope(ob) for _, _, ob in crossed)
            up = ramp_time(min(rope - h.start_rope_m, 0.0), h.max_speed_m_s, h.max_accel_m_s2)
            down = ramp_time(min(rope - h.end_rope_m, 0.0), h.max_speed_m_s, h.max_accel_m_s2)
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
                    # between two stacks the back-off shrinks the gap from both sides, never
                    # past 45 % of it each: the band stays a band (an empty one is a bug,
                    # not bad input)
                    gap = crossed[j][0] - crossed[j - 1][1] if j > 0 else math.inf
                    shrink = min(backoff, 0.45 * gap)
                    far_prev = crossed[j - 1][1] + shrink if j > 0 else -math.inf
                    near = crossed[j][0] - shrink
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
        lx, _ = load_xy(scene, traj.states, model)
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
        check = check_profile(scene, grid_profile(solution))
        while (solution.success and check.min_clearance is not None
               and check.min_clearance < scene.clearance_m - CLEARANCE_TOLERANCE
               and rounds < _BACKOFF_ROUNDS):
            backoff += 1.5 * (scene.clearance_m - check.min_clearance) + CLEARANCE_TOLERANCE
            problem = self._problem(backoff)
            solution = self.transcribed.solve(problem=problem, initial_guess=solution)
            check = check_profile(scene, grid_profile(solution))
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
