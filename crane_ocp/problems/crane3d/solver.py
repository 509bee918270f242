"""The 3D transfer on the shared pipeline: :class:`Crane3DFamily` (one variant, minimum time),
:class:`Crane3DEffortFamily` (minimum effort at that time) and :class:`Crane3DSolver`, which
keeps one :class:`~crane_ocp.problems.pipeline.GridSolver` per NLP structure and compares
variants."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_integer
from crane_ocp.problem import Lagrange, Problem
from crane_ocp.problems import models
from crane_ocp.problems.crane3d.formulation import (
    braking_speed_signs,
    braking_start,
    crane3d_stages,
    effort_expression,
    final_speed_signs,
    regrid,
    rest_to_rest,
    stage_intervals,
    structure_signature,
)
from crane_ocp.problems.crane3d.results import Crane3DComparison, Crane3DResult, analyse
from crane_ocp.problems.crane3d.spec import (
    EFFORT_TIME_SLACK,
    TIME_TOLERANCE,
    VARIANTS,
    Crane3DSpec,
    crane3d_spec,
    crane_state,
)
from crane_ocp.problems.pipeline import Attempt, Family, GridSolver, Pose, Run, posed
from crane_ocp.solution import Solution
from crane_ocp.transcription import RK4, Guess, Method, MultipleShooting, SolverOptions

__all__ = ["Crane3DFamily", "Crane3DEffortFamily", "Crane3DSolver", "solve_crane3d",
           "compare_crane3d", "moving_start", "MOVING_VARIANTS"]

#: How :meth:`Crane3DSolver.compare` starts the constrained variants (package docstring).
#: ``"warm"`` (default): the braking variant in the linear form with the speed signs in which
#: the unconstrained optimum ends, from that optimum re-gridded on its own braking tail; the
#: consistent variant from that optimum with :data:`WARM_IPOPT`, as the unconstrained re-solve
#: from a faster variant; either falls back to ``"previous"`` when its solve fails.
#: ``"previous"``: the braking variant in the product form from the unconstrained optimum, the
#: consistent one from the default start and from that optimum stretched in time by
#: :data:`CONSISTENT_STRETCHES`, the fastest success kept.
STRATEGIES: tuple[str, ...] = ("warm", "previous")

#: Time stretches of the unconstrained optimum tried as starts of the consistent variant by
#: ``"previous"`` (it is slower than the unconstrained move; other starts, other local optima).
CONSISTENT_STRETCHES = (1.1, 1.2)

#: IPOPT options of the consistent variant's start from the unconstrained optimum (faster
#: local optima than the monotone barrier update) and of the unconstrained re-solve from a
#: faster variant (half the iterations); the other solves keep the monotone update.
WARM_IPOPT = {"mu_strategy": "adaptive"}

#: Most IPOPT iterations of the minimum-effort solve (step 2). It converges in 18-108 on 20
#: campaign moves; past that it is on its way to declaring the pinned time infeasible (one
#: consistent move took 103 s CPU to "Infeasible_Problem_Detected", 43 s for 300 iterations),
#: and the minimum-time solution is reported instead, as for any failed effort solve.
EFFORT_ITERATIONS = 150

Starts = Mapping[str, Guess | Solution | None]

#: The variants that may start from a moving state. The free drive stage of
#: ``"lyapunov-braking"`` takes any start and its braking stage (30)-(32) needs none; the
#: ``"lyapunov-consistent"`` variant's linear form rests on a start at rest (a speed that only
#: rises in magnitude, then falls, never changes sign only from rest, and an axis without a
#: displacement is held at 0 V), so it refuses a moving start.
MOVING_VARIANTS: tuple[str, ...] = ("unconstrained", "lyapunov-braking")


def moving_start(spec: Crane3DSpec, variants: Sequence[str],
                 initial_state: Mapping[str, float] | None) -> dict[str, float]:
    """The measured state of (16) the move starts from, by state name (SI units), over the
    rest state at ``spec.start`` (empty: from rest), checked before any solve.

    Parameters
    ----------
    spec : Crane3DSpec
        The validated transfer.
    variants : sequence of str
        The variants to solve.
    initial_state : mapping of str to float, optional
        States of (16) (e.g. :func:`~crane_ocp.problems.crane3d.spec.crane_state` with a
        motion); entries equal to the rest state's are dropped.

    Raises
    ------
    InvalidParameterError
        A moving start of a variant outside :data:`MOVING_VARIANTS`; unknown names, values
        and bounds are checked by the posed problem.
    """
    rest = crane_state(spec.start)
    moving = {name: float(v) for name, v in (initial_state or {}).items()
              if name not in rest or float(v) != rest[name]}
    refused = [v for v in variants if v not in MOVING_VARIANTS]
    if moving and refused:
        raise InvalidParameterError("initial_state", f"the {refused[0]!r} variant assumes a "
                                    "start at rest (its motor constraints are derived around "
                                    "the rest); variants from a moving state: "
                                    f"{MOVING_VARIANTS}", sorted(moving))
    return moving


def _guess(start: Guess | Solution | None) -> Guess | None:
    """A start as a :class:`Guess` (a solution's multipliers belong to its own NLP)."""
    if isinstance(start, Solution):
        return Guess(durations=start.stage_durations, states=start.states, inputs=start.inputs)
    return start


class Crane3DFamily(Family[Crane3DSpec, Crane3DResult]):
    """One variant of the 3D transfer as a :class:`~crane_ocp.problems.pipeline.Family`: the
    minimum-time grid solve by RK4 multiple shooting from the named ``starts`` (IPOPT's own
    options, no close start), no structure refinement (the nonlinear crane's arcs are read
    per axis, :class:`~crane_ocp.problems.crane3d.results.AxisStructure`); :meth:`assemble`
    runs the minimum-effort second phase and the checks of
    :mod:`~crane_ocp.problems.crane3d.results`.

    Parameters
    ----------
    variant : str
        One of :data:`VARIANTS`.
    template : Crane3DSpec, optional
        A spec of the NLP structure of every spec solved (its axis directions for the
        consistent variant, its acceleration limits); default the ``crane3d`` command's move.
    braking_directions : 3 ints in {-1, 0, 1}, optional
        ``"lyapunov-braking"`` only: the braking stage in the linear form with these speed
        signs (:meth:`Crane3DSolver.minimum_time`).
    starts : mapping of str to (Guess, Solution or None), optional
        The named starts of the grid solve (default: IPOPT's default start).
    substeps : int
        RK4 steps per interval.
    owner : Crane3DSolver, optional
        Whose effort solve, options and dense points :meth:`assemble` uses (default: a
        :class:`Crane3DSolver` of the run's intervals).
    """

    close_starts = False
    refines = False

    def __init__(self, variant: str = "unconstrained", template: Crane3DSpec | None = None, *,
                 braking_directions: Sequence[int] | None = None, starts: Starts | None = None,
                 substeps: int = 2, owner: Crane3DSolver | None = None) -> None:
        self.variant = require_choice("variant", variant, VARIANTS)
        self.spec = template or crane3d_spec(start=(0.0, 0.0, 20.0), target=(20.0, 10.0, 12.0))
        self.directions: tuple[int, ...] | None = None
        if braking_directions is not None:
            if variant != "lyapunov-braking":
                raise InvalidParameterError("braking_directions", "applies to the "
                                            "'lyapunov-braking' variant only", variant)
            signs = tuple(braking_directions)
            if len(signs) != 3 or any(d not in (-1, 0, 1) for d in signs):
                raise InvalidParameterError("braking_directions", "must be 3 signs in "
                                            "{-1, 0, 1}", braking_directions)
            self.directions = tuple(int(d) for d in signs)
        self.named_starts = {"default": None} if starts is None else dict(starts)
        self.substeps = require_integer("substeps", substeps, minimum=1)
        self.owner = owner

    def key(self) -> tuple[Any, ...]:
        """What decides the grid NLP's structure besides the intervals (one build each)."""
        return ("time", *structure_signature(self.spec, self.variant, self.directions))

    def formulate(self, spec: Crane3DSpec, intervals: int) -> Problem:
        return rest_to_rest(spec, crane3d_stages(spec, self.variant, stage_intervals(intervals),
                                                 braking_directions=self.directions))

    def template(self, intervals: int) -> Problem:
        return self.formulate(self.spec, intervals)

    def grid_method(self) -> Method:
        return MultipleShooting(RK4(self.substeps))

    def parameters(self, spec: Crane3DSpec) -> dict[str, float]:
        return dict(spec.parameters)

    def starts(self, spec: Crane3DSpec, problem: Problem) -> Starts:
        return {name: _guess(start) for name, start in self.named_starts.items()}

    def assemble(self, run: Run[Crane3DSpec]) -> Crane3DResult:
        owner = self.owner or Crane3DSolver(intervals=run.intervals, substeps=self.substeps)
        return owner.finish(run.spec, self.variant, run.grid)


class Crane3DEffortFamily(Crane3DFamily):
    """The second, lexicographic phase of :class:`Crane3DFamily`: minimum
    ``integral sum u^2 dt`` (V^2 s) within ``(1 + EFFORT_TIME_SLACK)`` times the total time of
    the minimum-time solution ``first`` (pinned by a clock state, the stage boundary free;
    exactly ``T*`` leaves the time-deciding axis a single feasible control, a degenerate NLP),
    started from ``first`` stretched by that slack. The braking stage of
    ``"lyapunov-braking"`` is stated with the speed signs of ``first`` (linear form).

    Parameters
    ----------
    variant : str
        One of :data:`VARIANTS`, the one ``first`` solved.
    first : Solution
        The minimum-time solution; its total time (s) bounds this solve.
    template : Crane3DSpec, optional
        As for :class:`Crane3DFamily`.
    substeps : int
        RK4 steps per interval.
    """

    def __init__(self, variant: str, first: Solution, template: Crane3DSpec | None = None, *,
                 substeps: int = 2) -> None:
        super().__init__(variant, template, substeps=substeps)
        self.first, self.directions = first, braking_speed_signs(first, variant)

    def key(self) -> tuple[Any, ...]:
        return ("effort", *super().key()[1:])

    def formulate(self, spec: Crane3DSpec, intervals: int) -> Problem:
        first = self.first
        stages = crane3d_stages(spec, self.variant, stage_intervals(intervals),
                                durations=first.stage_durations,
                                braking_directions=self.directions)
        return rest_to_rest(spec, stages, cost=Lagrange(effort_expression()),
                            clock=first.final_time * (1 + EFFORT_TIME_SLACK))

    def starts(self, spec: Crane3DSpec, problem: Problem) -> Starts:
        first, scale = self.first, 1 + EFFORT_TIME_SLACK
        return {"minimum time": Guess(durations=np.multiply(first.stage_durations, scale),
                                      states=np.vstack([first.states, first.time * scale]),
                                      inputs=first.inputs)}

    def _plain(self, spec: Crane3DSpec, timed: Solution, pose: Pose | None = None
               ) -> Solution:
        """``timed`` (on the clocked model) as a solution on (16) of the effort problem with
        the stage durations found (fixed), from the measured start of ``pose``."""
        stages = crane3d_stages(spec, self.variant, timed.intervals,
                                braking_directions=self.directions)
        problem = rest_to_rest(spec, [s.with_(duration=max(d, 1e-12)) for s, d in zip(
            stages, timed.stage_durations, strict=True)], cost=Lagrange(effort_expression()))
        problem = posed(problem, pose or Pose(), ())
        nx = models.crane().nx
        return replace(timed, problem=problem, states=timed.states[:nx],
                       costates=timed.costates[:nx], input_points=None, collocation_points=None,
                       method="multiple-shooting", state_multipliers=None, nlp_point=None)


class Crane3DSolver:
    """The 3D transfer's families solved on grids built once per NLP structure
    (:attr:`grids`, one :class:`~crane_ocp.problems.pipeline.GridSolver` each); solves, checks
    and compares variants.

    Parameters
    ----------
    intervals : int
        Control intervals N over both stages, >= 4.
    substeps : int
        RK4 steps per interval.
    options : SolverOptions, optional
        IPOPT options of both solves. Default: :class:`SolverOptions` with IPOPT's own bound
        relaxation (``bound_relax_factor = 1e-8``): the sign bounds ``s_v x_v >= 0`` of the
        Lyapunov-consistent variant are active from the start (the drives start at rest) and
        IPOPT's restoration phase fails on some moves without the relaxation (e.g.
        (0, 0, 15) -> (30, 5, 15)). The results are re-simulated and checked either way.
    minimise_effort : bool
        Run the lexicographic second solve (minimum effort at the minimum time).
    points_per_interval : int
        Dense points per interval of the re-simulations.
    strategy : {"warm", "previous"}
        How :meth:`compare` starts the constrained variants (:data:`STRATEGIES`).

    Examples
    --------
    >>> solver = Crane3DSolver(intervals=60)
    >>> result = solver.solve(start=(0, 0, 20), target=(20, 10, 12))
    >>> result.success
    True
    """

    def __init__(self, *, intervals: int = 100, substeps: int = 2,
                 options: SolverOptions | None = None, minimise_effort: bool = True,
                 points_per_interval: int = 10, strategy: str = "warm") -> None:
        self.strategy = require_choice("strategy", strategy, STRATEGIES)
        self.counts = stage_intervals(intervals)
        self.intervals = sum(self.counts)
        self.substeps = require_integer("substeps", substeps, minimum=1)
        self.method = MultipleShooting(RK4(self.substeps))
        self.options = options or SolverOptions(bound_relax_factor=1e-8)
        self.minimise_effort = bool(minimise_effort)
        self.points = require_integer("points_per_interval", points_per_interval, minimum=2)
        self.grids: dict[tuple[Any, ...], GridSolver[Crane3DSpec]] = {}

    def _grid(self, family: Crane3DFamily, options: SolverOptions | None = None
              ) -> GridSolver[Crane3DSpec]:
        """The grid solver of ``family``'s NLP structure and ``options`` (built once), set to
        solve with ``family``'s starts."""
        options = options or self.options
        key = (*family.key(), repr(options))
        if key not in self.grids:
            self.grids[key] = GridSolver(family, self.intervals, options=options)
        self.grids[key].family = family
        return self.grids[key]

    def _attempts(self, spec: Crane3DSpec, variant: str, starts: Starts | None = None,
                  options: SolverOptions | None = None,
                  braking_directions: Sequence[int] | None = None,
                  initial_state: Mapping[str, float] | None = None) -> tuple[Attempt, ...]:
        pose = Pose(moving_start(spec, (variant,), initial_state))
        family = Crane3DFamily(variant, spec, braking_directions=braking_directions,
                               starts=starts, substeps=self.substeps, owner=self)
        return self._grid(family, options).attempts(spec, pose=pose)

    def minimum_time(self, spec: Crane3DSpec, variant: str, *,
                     initial_guess: Guess | Solution | None = None,
                     braking_directions: Sequence[int] | None = None,
                     options: SolverOptions | None = None,
                     initial_state: Mapping[str, float] | None = None) -> Solution:
        """Step 1: the minimum-time solve of one variant from one start (no checks).

        Parameters
        ----------
        spec, variant : Crane3DSpec, str
            The validated transfer and one of :data:`VARIANTS`.
        initial_guess : Guess or Solution, optional
            Start of IPOPT (a solution of another variant of the same transfer and intervals
            serves).
        braking_directions : sequence of 3 ints in {-1, 0, 1}, optional
            ``"lyapunov-braking"`` only: the braking stage in the linear form with these
            speed signs (0: the motor coasts at 0 V) instead of the products (30)-(32), a
            restriction of the products to one sign pattern.
        options : SolverOptions, optional
            IPOPT options of this solve (default: the solver's).
        initial_state : mapping of str to float, optional
            The measured state of (16) the move starts from (:func:`moving_start`).
        """
        return self._attempts(spec, variant, {"guess": initial_guess}, options,
                              braking_directions, initial_state)[0].grid

    def minimum_effort(self, spec: Crane3DSpec, variant: str, first: Solution) -> Solution:
        """Step 2: :class:`Crane3DEffortFamily`'s solve at the total time of ``first``, as a
        solution on (16) whose problem has the stage durations found (fixed).

        Parameters
        ----------
        spec, variant : Crane3DSpec, str
            The validated transfer and the variant ``first`` solved.
        first : Solution
            The minimum-time solution of step 1; its total time (s) bounds this solve, its
            initial state is this solve's.
        """
        family = Crane3DEffortFamily(variant, first, spec, substeps=self.substeps)
        pose = Pose(moving_start(spec, (), first.problem.initial_state))
        options = replace(self.options, max_iterations=min(self.options.max_iterations,
                                                           EFFORT_ITERATIONS))
        return family._plain(spec, self._grid(family, options).attempts(spec, pose=pose)[0].grid,
                             pose)

    def solve(self, *, start: Sequence[float], target: Sequence[float],
              variant: str = "unconstrained", initial_guess: Guess | Solution | None = None,
              initial_state: Mapping[str, float] | None = None, **limits: Any
              ) -> Crane3DResult:
        """Solve and check one variant: :meth:`solve_spec` of :func:`crane3d_spec`.

        Parameters
        ----------
        start, target, **limits
            Of :func:`crane3d_spec` (``start`` is the position a measured state is at).
        variant, initial_guess, initial_state
            Of :meth:`solve_spec`.
        """
        require_choice("variant", variant, VARIANTS)
        return self.solve_spec(crane3d_spec(start=start, target=target, **limits), variant,
                               initial_guess=initial_guess, initial_state=initial_state)

    def solve_spec(self, spec: Crane3DSpec, variant: str = "unconstrained", *,
                   initial_guess: Guess | Solution | None = None,
                   initial_state: Mapping[str, float] | None = None) -> Crane3DResult:
        """The pipeline's :meth:`~crane_ocp.problems.pipeline.GridSolver.run` of
        :class:`Crane3DFamily` for a validated ``spec``, without structure refinement (when
        ``initial_guess`` fails, IPOPT's default start is solved too).

        Parameters
        ----------
        spec, variant, initial_guess, initial_state
            Of :meth:`minimum_time`.
        """
        moving = moving_start(spec, (variant,), initial_state)
        family = Crane3DFamily(variant, spec, starts={"guess": initial_guess},
                               substeps=self.substeps, owner=self)
        return self._grid(family).run(spec, refine_structure=False, initial_state=moving or None)

    def finish(self, spec: Crane3DSpec, variant: str, first: Solution) -> Crane3DResult:
        """The checked result of ``variant`` from its minimum-time solution ``first``, with
        the minimum-effort phase when asked for and ``first`` succeeded.

        Parameters
        ----------
        spec, variant : Crane3DSpec, str
            The validated transfer and one of :data:`VARIANTS`.
        first : Solution
            Its minimum-time solution.
        """
        reported, refined, effort_status = first, False, None
        if self.minimise_effort and first.success:
            second = self.minimum_effort(spec, variant, first)
            effort_status = second.status.status
            # only a strict success: IPOPT's acceptable level lets the pinned total time
            # slip (by 6.7e-6 of T on one campaign move, against the 1e-6 slack)
            if second.success and effort_status == "Solve_Succeeded":
                reported, refined = second, True
        return analyse(spec, variant, first, reported, refined, effort_status, self.points)

    def compare(self, *, start: Sequence[float], target: Sequence[float],
                variants: Sequence[str] = VARIANTS,
                initial_state: Mapping[str, float] | None = None,
                **limits: Any) -> Crane3DComparison:
        """The unconstrained variant and the requested constrained ones, started from it as
        :attr:`strategy` says (:meth:`minimum_times`), checked and compared.

        Parameters
        ----------
        start, target, **limits
            Of :func:`crane3d_spec`, as for :meth:`solve`.
        variants, initial_state
            Of :meth:`minimum_times`.
        """
        return self.compare_spec(crane3d_spec(start=start, target=target, **limits), variants,
                                 initial_state)

    def compare_spec(self, spec: Crane3DSpec, variants: Sequence[str] = VARIANTS,
                     initial_state: Mapping[str, float] | None = None) -> Crane3DComparison:
        """:meth:`compare` for a validated ``spec``.

        Parameters
        ----------
        spec, variants, initial_state
            Of :meth:`minimum_times`.
        """
        firsts, resolved, _ = self.minimum_times(spec, variants, initial_state)
        return Crane3DComparison(tuple(self.finish(spec, v, firsts[v]) for v in VARIANTS
                                       if v in firsts), resolved)

    def minimum_times(self, spec: Crane3DSpec, variants: Sequence[str] = VARIANTS,
                      initial_state: Mapping[str, float] | None = None
                      ) -> tuple[dict[str, Solution], str | None, dict[str, list[Solution]]]:
        """Step 1 of :meth:`compare`: the minimum-time solves of the unconstrained variant and
        the requested constrained ones, started as :attr:`strategy` says (:data:`STRATEGIES`).

        Parameters
        ----------
        spec : Crane3DSpec
            The validated transfer.
        variants : sequence of str
            Variants of :data:`VARIANTS` (the unconstrained one always is solved).
        initial_state : mapping of str to float, optional
            See :meth:`minimum_time` (:data:`MOVING_VARIANTS` only).

        Returns
        -------
        firsts : dict of str to Solution
            The reported minimum-time solution of every variant.
        resolved : str or None
            The variant the unconstrained problem was re-solved from (it was faster).
        solves : dict of str to list of Solution
            Every solve run for each variant, in order (for timings; a variant not requested
            appears when the unconstrained re-solve went through it).
        """
        chosen = list(dict.fromkeys(["unconstrained", *variants]))
        for name in chosen:
            require_choice("variants", name, VARIANTS)
        moving = moving_start(spec, chosen, initial_state)
        solves: dict[str, list[Solution]] = {name: [] for name in chosen}
        warm = replace(self.options, extra={**WARM_IPOPT, **self.options.extra}) \
            if self.strategy == "warm" else None

        def first(name: str, starts: Starts, options: SolverOptions | None = None,
                  directions: Sequence[int] | None = None) -> list[Solution]:
            """Every named start's solution (never IPOPT's default after failed ones)."""
            tried = [a.grid for a in self._attempts(spec, name, starts, options, directions,
                                                    moving)][:len(starts)]
            solves.setdefault(name, []).extend(tried)
            return tried

        firsts = {"unconstrained": first("unconstrained", {"default": None})[0]}
        free = firsts["unconstrained"] if firsts["unconstrained"].success else None
        for name in chosen[1:]:
            if warm is not None and free is not None:
                if name == "lyapunov-braking":  # its own braking tail as the braking stage
                    total = free.final_time
                    tail = max(total - braking_start(free), float(free.interval_durations[-1]))
                    firsts[name] = first(name, {"regridded": regrid(
                        free, (total - tail, tail), self.counts)}, None,
                        final_speed_signs(free))[0]
                else:
                    firsts[name] = first(name, {"unconstrained": free}, warm)[0]
                if firsts[name].success:
                    continue
            if name == "lyapunov-braking":
                firsts[name] = first(name, {"unconstrained": free})[0]
            else:
                tries = first(name, {"default": None, **({} if free is None else {
                    f"stretched {s:g}": Guess(durations=np.asarray(free.stage_durations) * s,
                                              states=free.states, inputs=free.inputs)
                    for s in CONSISTENT_STRETCHES})})
                solved = [t for t in tries if t.success]
                firsts[name] = min(solved, key=lambda t: t.final_time) if solved else tries[0]
        resolved = None
        # A faster constrained optimum is feasible for the unconstrained problem, which IPOPT
        # then starts from without pushing it off its bounds (a barrier start slid back to the
        # worse local optimum: (0, 0, 16.17) -> (14.81, 7.19, 10.02), 6.757415 s against
        # the braking variant's 6.749056 s).
        close = replace(self.options, extra={**self.options.extra, **self.options.close_start,
                                             "warm_start_init_point": "yes"})
        for name in chosen[1:]:
            target = firsts[name].final_time * (1 + TIME_TOLERANCE)
            if not (firsts[name].success and target < firsts["unconstrained"].final_time):
                continue
            again = first("unconstrained", {name: firsts[name]}, close)[0]
            if not (again.success and again.final_time <= target) \
                    and name == "lyapunov-consistent":
                # from the consistent optimum IPOPT can still slide back; the braking
                # variant, whose feasible set lies between the two, leads it to the better
                # one (e.g. (0, 0, 19.36) -> (-5.38, -1.96, 6.31): 13.5041 s directly,
                # 13.4649 s through it)
                between = first("lyapunov-braking", {name: firsts[name]}, close)[0]
                if between.success:
                    again = first("unconstrained", {"lyapunov-braking": between}, close)[0]
            if again.success and again.final_time < firsts["unconstrained"].final_time:
                firsts["unconstrained"], resolved = again, name
        return firsts, resolved, solves


def solve_crane3d(*, start: Sequence[float], target: Sequence[float],
                  variant: str = "unconstrained", intervals: int = 100, substeps: int = 2,
                  minimise_effort: bool = True, options: SolverOptions | None = None,
                  initial_state: Mapping[str, float] | None = None,
                  **limits: Any) -> Crane3DResult:
    """Build, solve and check one variant: :meth:`Crane3DSolver.solve` of a new solver.

    Parameters
    ----------
    start, target, variant, initial_state, limits, intervals, substeps, minimise_effort, options
        Of :meth:`Crane3DSolver.solve` and :class:`Crane3DSolver`.
    """
    solver = Crane3DSolver(intervals=intervals, substeps=substeps, options=options,
                           minimise_effort=minimise_effort)
    return solver.solve(start=start, target=target, variant=variant,
                        initial_state=initial_state, **limits)


def compare_crane3d(*, start: Sequence[float], target: Sequence[float],
                    variants: Sequence[str] = VARIANTS, intervals: int = 100,
                    substeps: int = 2, minimise_effort: bool = True,
                    options: SolverOptions | None = None,
                    initial_state: Mapping[str, float] | None = None,
                    **limits: Any) -> Crane3DComparison:
    """Solve and compare variants of one transfer: :meth:`Crane3DSolver.compare` of a new
    solver (every input checked before any build).

    Parameters
    ----------
    start, target, variants, initial_state, limits
        Of :meth:`Crane3DSolver.compare`.
    intervals, substeps, minimise_effort, options
        Of :class:`Crane3DSolver`.
    """
    return Crane3DSolver(intervals=intervals, substeps=substeps, options=options,
                         minimise_effort=minimise_effort).compare(
        start=start, target=target, variants=variants, initial_state=initial_state, **limits)
