"""The 3D transfer solver: builds the NLPs once per structure, solves (minimum time,
then minimum effort at that time), checks and compares variants."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_integer
from crane_ocp.problem import Lagrange, Problem
from crane_ocp.problems import models
from crane_ocp.problems.crane3d.checks import analyse
from crane_ocp.problems.crane3d.formulation import (
    braking_speed_signs,
    braking_start,
    crane3d_problem,
    crane3d_stages,
    effort_expression,
    final_speed_signs,
    regrid,
    rest_to_rest,
    stage_intervals,
    structure_signature,
)
from crane_ocp.problems.crane3d.results import Crane3DComparison, Crane3DResult
from crane_ocp.problems.crane3d.spec import EFFORT_TIME_SLACK, VARIANTS, Crane3DSpec, crane3d_spec
from crane_ocp.solution import Solution
from crane_ocp.transcription import (
    RK4,
    Guess,
    MultipleShooting,
    SolverOptions,
    TranscribedProblem,
    build,
)

__all__ = [
    "Crane3DSolver",
    "solve_crane3d",
    "compare_crane3d",
]


# ----------------------------------------------------------------------------- solver
#: How :meth:`Crane3DSolver.compare` starts the constrained variants.
#:
#: ``"warm"`` (default): the braking variant's minimum-time NLP is stated in the linear form
#: (the speed signs of its braking stage taken from the unconstrained optimum, where every
#: transfer ends braking) and started from the unconstrained optimum re-gridded so that its
#: braking stage is the optimum's own braking tail; the consistent variant starts from the
#: unconstrained optimum; that solve and the re-solve of the unconstrained variant from a
#: faster one use :data:`WARM_IPOPT`. Either variant falls back to ``"previous"`` when its
#: solve fails.
#: ``"previous"``: the braking variant in the product form from the unconstrained optimum;
#: the consistent one from the default guess and from the unconstrained optimum stretched in
#: time by :data:`CONSISTENT_STRETCHES`, the fastest success kept.
STRATEGIES: tuple[str, ...] = ("warm", "previous")

#: Time stretches of the unconstrained optimum tried as starts of the Lyapunov-consistent
#: variant beside the default guess by the ``"previous"`` strategy (that variant brakes every
#: axis against its speed, so it is slower than the unconstrained move, and IPOPT finds
#: different local optima from different starts).
CONSISTENT_STRETCHES = (1.1, 1.2)

#: IPOPT options of two warm-started solves of ``"warm"``: the consistent variant from the
#: unconstrained optimum (the adaptive barrier update led it to faster local optima than the
#: monotone one) and the unconstrained variant from a faster constrained one (about half the
#: iterations). The cold start of the unconstrained variant and the braking variant's start
#: from the re-gridded unconstrained optimum keep the monotone update, which took fewer
#: iterations there (module docstring of :mod:`crane_ocp.problems.crane3d`).
WARM_IPOPT = {"mu_strategy": "adaptive"}


class Crane3DSolver:
    """Builds the transfer NLPs once per structure and solves, checks and compares variants.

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
        self.method = MultipleShooting(RK4(require_integer("substeps", substeps, minimum=1)))
        self.options = options or SolverOptions(bound_relax_factor=1e-8)
        self.minimise_effort = bool(minimise_effort)
        self.points = require_integer("points_per_interval", points_per_interval, minimum=2)
        self._built: dict[tuple[Any, ...], TranscribedProblem] = {}

    # -------------------------------------------------------------- building
    def _transcribed(self, key: tuple[Any, ...], problem: Problem,
                     options: SolverOptions | None = None) -> TranscribedProblem:
        options = options or self.options
        key = (*key, tuple(sorted((k, repr(v)) for k, v in options.extra.items())))
        if key not in self._built:
            self._built[key] = build(problem, self.method, options=options)
        return self._built[key]

    def _warm_options(self) -> SolverOptions | None:
        """The options of a warm-started solve: the solver's with :data:`WARM_IPOPT` under
        ``"warm"`` (the caller's own extras win), the solver's under ``"previous"``."""
        if self.strategy != "warm":
            return None
        return replace(self.options, extra={**WARM_IPOPT, **self.options.extra})

    def minimum_time(self, spec: Crane3DSpec, variant: str, *,
                     initial_guess: Guess | Solution | None = None,
                     braking_directions: Sequence[int] | None = None,
                     options: SolverOptions | None = None) -> Solution:
        """Step 1: the minimum-time solve of one variant (no checks).

        Parameters
        ----------
        spec : Crane3DSpec
            The validated transfer.
        variant : str
            One of :data:`VARIANTS`.
        initial_guess : Guess or Solution, optional
            Start of IPOPT (a solution of another variant of the same transfer and intervals
            serves).
        braking_directions : sequence of 3 ints in {-1, 0, 1}, optional
            ``"lyapunov-braking"`` only: state the braking stage in the linear form with these
            speed signs (0: the motor coasts at 0 V) instead of the products (30)-(32); a
            restriction of the product form to one sign pattern, so its optimum is feasible
            for it.
        options : SolverOptions, optional
            IPOPT options of this solve (default: the solver's).
        """
        if braking_directions is not None:
            if variant != "lyapunov-braking":
                raise InvalidParameterError("braking_directions", "applies to the "
                                            "'lyapunov-braking' variant only", variant)
            signs = tuple(braking_directions)
            if len(signs) != 3 or any(d not in (-1, 0, 1) for d in signs):
                raise InvalidParameterError("braking_directions", "must be 3 signs in "
                                            "{-1, 0, 1}", braking_directions)
            directions: tuple[int, ...] | None = tuple(int(d) for d in signs)
            problem = rest_to_rest(spec, crane3d_stages(spec, variant, self.counts,
                                                        braking_directions=directions))
        else:
            directions = None
            problem = crane3d_problem(spec, variant=variant, intervals=self.intervals)
        transcribed = self._transcribed(("time", *structure_signature(spec, variant, directions)),
                                        problem, options)
        guess = initial_guess
        if isinstance(guess, Solution):
            guess = Guess(durations=guess.stage_durations, states=guess.states,
                          inputs=guess.inputs)
        return transcribed.solve(problem=problem, initial_guess=guess)

    def minimum_effort(self, spec: Crane3DSpec, variant: str, first: Solution) -> Solution:
        """Step 2: minimum ``integral sum u^2 dt`` (V^2 s) within the total time of ``first``.

        The total time is pinned by a clock state to ``(1 + EFFORT_TIME_SLACK)`` times that of
        ``first`` (exactly ``T*`` leaves the time-deciding axis a single feasible control, a
        degenerate NLP); the stage boundary is free. The braking stage of
        ``"lyapunov-braking"`` is stated with the speed signs of ``first`` (linear form).

        Parameters
        ----------
        spec : Crane3DSpec
            The validated transfer.
        variant : str
            One of :data:`VARIANTS`, the one ``first`` solved.
        first : Solution
            The minimum-time solution of step 1; its total time (s) bounds this solve.

        Returns
        -------
        Solution
            On (16); its problem has the stage durations found (fixed) and the effort cost.
        """
        directions = braking_speed_signs(first, variant)
        stages = crane3d_stages(spec, variant, self.counts, durations=first.stage_durations,
                                braking_directions=directions)
        effort = Lagrange(effort_expression())
        problem = rest_to_rest(spec, stages, cost=effort,
                               clock=first.final_time * (1 + EFFORT_TIME_SLACK))
        key = ("effort", *structure_signature(spec, variant, directions))
        transcribed = self._transcribed(key, problem)
        scale = 1 + EFFORT_TIME_SLACK
        guess = Guess(durations=np.multiply(first.stage_durations, scale),
                      states=np.vstack([first.states, first.time * scale]), inputs=first.inputs)
        timed_solution = transcribed.solve(problem=problem, initial_guess=guess)
        plain = rest_to_rest(spec, [s.with_(duration=max(d, 1e-12)) for s, d in zip(
            crane3d_stages(spec, variant, self.counts, braking_directions=directions),
            timed_solution.stage_durations, strict=True)], cost=effort)
        nx = models.crane().nx
        return Solution(
            problem=plain, parameters=timed_solution.parameters,
            stage_durations=timed_solution.stage_durations,
            intervals=timed_solution.intervals, states=timed_solution.states[:nx],
            inputs=timed_solution.inputs, costates=timed_solution.costates[:nx],
            input_multipliers=timed_solution.input_multipliers,
            objective=timed_solution.objective, status=timed_solution.status,
            solve_time=timed_solution.solve_time, build_time=timed_solution.build_time,
        )

    # --------------------------------------------------------------- solving
    def solve(self, *, start: Sequence[float], target: Sequence[float],
              variant: str = "unconstrained", initial_guess: Guess | Solution | None = None,
              **limits: Any) -> Crane3DResult:
        """Solve, refine and check one variant.

        Parameters
        ----------
        start, target : sequence of 3 floats
            ``(x, y, l)`` (m).
        variant : str
            One of :data:`VARIANTS`.
        initial_guess : Guess or Solution, optional
            For the minimum-time solve (a solution of another variant of the same transfer
            and intervals serves).
        **limits
            ``voltage_limits``, ``speed_limits``, ``acceleration_limits``,
            ``rope_length_bounds``, ``parameters`` of :func:`crane3d_spec`.

        Returns
        -------
        Crane3DResult
        """
        require_choice("variant", variant, VARIANTS)
        spec = crane3d_spec(start=start, target=target, **limits)
        return self.solve_spec(spec, variant, initial_guess=initial_guess)

    def solve_spec(self, spec: Crane3DSpec, variant: str = "unconstrained", *,
                   initial_guess: Guess | Solution | None = None) -> Crane3DResult:
        """:meth:`solve` for a validated :class:`Crane3DSpec`.

        Parameters
        ----------
        spec : Crane3DSpec
            The validated transfer.
        variant : str
            One of :data:`VARIANTS`.
        initial_guess : Guess or Solution, optional
            For the minimum-time solve.
        """
        require_choice("variant", variant, VARIANTS)
        first = self.minimum_time(spec, variant, initial_guess=initial_guess)
        return self._finish(spec, variant, first)

    def _finish(self, spec: Crane3DSpec, variant: str, first: Solution) -> Crane3DResult:
        reported, refined, effort_status = first, False, None
        if self.minimise_effort and first.success:
            second = self.minimum_effort(spec, variant, first)
            effort_status = second.status.status
            if second.success:
                reported, refined = second, True
        return analyse(spec, variant, first, reported, refined, effort_status, self.points)

    def compare(self, *, start: Sequence[float], target: Sequence[float],
                variants: Sequence[str] = VARIANTS, **limits: Any) -> Crane3DComparison:
        """Solve the unconstrained variant and the requested constrained ones, and compare.

        The constrained variants start from the unconstrained solution as :attr:`strategy`
        says (:data:`STRATEGIES`; :meth:`minimum_times`). A constrained variant faster than
        the unconstrained one by more than :data:`TIME_TOLERANCE` (relative) triggers a
        re-solve of the unconstrained problem from it
        (:attr:`Crane3DComparison.unconstrained_resolved_from`).

        Parameters
        ----------
        start, target : sequence of 3 floats
            ``(x, y, l)`` at rest (m).
        variants : sequence of str
            Variants of :data:`VARIANTS` to solve (the unconstrained one always is).
        **limits
            ``voltage_limits``, ``speed_limits``, ``acceleration_limits``,
            ``rope_length_bounds``, ``parameters`` of :func:`crane3d_spec`.
        """
        return self.compare_spec(crane3d_spec(start=start, target=target, **limits), variants)

    def compare_spec(self, spec: Crane3DSpec,
                     variants: Sequence[str] = VARIANTS) -> Crane3DComparison:
        """:meth:`compare` for a validated :class:`Crane3DSpec`.

        Parameters
        ----------
        spec : Crane3DSpec
            The validated transfer.
        variants : sequence of str
            Variants of :data:`VARIANTS` to solve (the unconstrained one always is).
        """
        firsts, resolved, _ = self.minimum_times(spec, variants)
        ordered = [v for v in VARIANTS if v in firsts]
        results = tuple(self._finish(spec, v, firsts[v]) for v in ordered)
        return Crane3DComparison(results, resolved)

    def minimum_times(self, spec: Crane3DSpec, variants: Sequence[str] = VARIANTS,
                      ) -> tuple[dict[str, Solution], str | None, dict[str, list[Solution]]]:
        """Step 1 of :meth:`compare`: the minimum-time solves of the unconstrained variant and
        the requested constrained ones, started as :attr:`strategy` says (:data:`STRATEGIES`).

        Parameters
        ----------
        spec : Crane3DSpec
            The validated transfer.
        variants : sequence of str
            Variants of :data:`VARIANTS` (the unconstrained one always is solved).

        Returns
        -------
        firsts : dict of str to Solution
            The reported minimum-time solution of every variant.
        resolved : str or None
            The variant the unconstrained problem was re-solved from (it was faster).
        solves : dict of str to list of Solution
            Every solve run for each variant, in order (for timings).
        """
        chosen = list(dict.fromkeys(["unconstrained", *variants]))
        for name in chosen:
            require_choice("variants", name, VARIANTS)
        solves: dict[str, list[Solution]] = {name: [] for name in chosen}

        def run(name: str, solution: Solution) -> Solution:
            solves[name].append(solution)
            return solution

        firsts = {"unconstrained": run("unconstrained", self.minimum_time(spec, "unconstrained"))}
        free = firsts["unconstrained"] if firsts["unconstrained"].success else None
        for name in chosen[1:]:
            warm = None
            if self.strategy == "warm" and free is not None:
                warm = run(name, self._braking_from(spec, free) if name == "lyapunov-braking"
                           else self.minimum_time(spec, name, initial_guess=free,
                                                  options=self._warm_options()))
            if warm is not None and warm.success:
                firsts[name] = warm
            elif name == "lyapunov-braking":
                firsts[name] = run(name, self.minimum_time(spec, name, initial_guess=free))
            else:
                tries = self._consistent_multistart(spec, free)
                solves[name] += tries
                solved = [t for t in tries if t.success]
                firsts[name] = min(solved, key=lambda t: t.final_time) if solved else tries[0]
        resolved = None
        for name in chosen[1:]:
            faster = firsts[name].final_time < firsts["unconstrained"].final_time
            if firsts[name].success and faster:
                again = run("unconstrained", self.minimum_time(
                    spec, "unconstrained", initial_guess=firsts[name],
                    options=self._warm_options()))
                if again.success and again.final_time < firsts["unconstrained"].final_time:
                    firsts["unconstrained"], resolved = again, name
        return firsts, resolved, solves

    def _braking_from(self, spec: Crane3DSpec, free: Solution) -> Solution:
        """The braking variant's minimum time in the linear form, from the unconstrained
        optimum ``free``: the speed signs are those in which ``free`` ends, and the start is
        ``free`` re-gridded with its own braking tail as the braking stage (at least one
        interval of ``free`` long)."""
        total = free.final_time
        tail = max(total - braking_start(free), float(free.interval_durations[-1]))
        durations = (total - tail, tail)
        return self.minimum_time(spec, "lyapunov-braking",
                                 initial_guess=regrid(free, durations, self.counts),
                                 braking_directions=final_speed_signs(free))

    def _consistent_multistart(self, spec: Crane3DSpec,
                               free: Solution | None) -> list[Solution]:
        """The ``"previous"`` starts of the consistent variant: the default guess and ``free``
        stretched in time by :data:`CONSISTENT_STRETCHES`; every solve."""
        starts: list[Guess | None] = [None]
        if free is not None:
            starts += [Guess(durations=np.asarray(free.stage_durations) * stretch,
                             states=free.states, inputs=free.inputs)
                       for stretch in CONSISTENT_STRETCHES]
        return [self.minimum_time(spec, "lyapunov-consistent", initial_guess=g)
                for g in starts]


def solve_crane3d(*, start: Sequence[float], target: Sequence[float],
                   variant: str = "unconstrained", intervals: int = 100, substeps: int = 2,
                   minimise_effort: bool = True, options: SolverOptions | None = None,
                   **limits: Any) -> Crane3DResult:
    """Build, solve and check one variant; see :class:`Crane3DSolver` and
    :func:`crane3d_spec` for the arguments.

    Parameters
    ----------
    start, target : sequence of 3 floats
        ``(x, y, l)`` at rest: trolley position (m), girder position (m), rope length (m).
    variant : str
        One of :data:`VARIANTS`.
    intervals : int
        Control intervals N over both stages, >= 4.
    substeps : int
        RK4 steps per interval.
    minimise_effort : bool
        Run the lexicographic second solve (minimum effort at the minimum time).
    options : SolverOptions, optional
        IPOPT options (default: those of :class:`Crane3DSolver`).
    **limits
        ``voltage_limits``, ``speed_limits``, ``acceleration_limits``,
        ``rope_length_bounds``, ``parameters`` of :func:`crane3d_spec`.
    """
    require_choice("variant", variant, VARIANTS)
    spec = crane3d_spec(start=start, target=target, **limits)
    solver = Crane3DSolver(intervals=intervals, substeps=substeps, options=options,
                            minimise_effort=minimise_effort)
    return solver.solve_spec(spec, variant)


def compare_crane3d(*, start: Sequence[float], target: Sequence[float],
                      variants: Sequence[str] = VARIANTS, intervals: int = 100,
                      substeps: int = 2, minimise_effort: bool = True,
                      options: SolverOptions | None = None,
                      **limits: Any) -> Crane3DComparison:
    """Solve and compare variants of one transfer; see :meth:`Crane3DSolver.compare`.

    Parameters
    ----------
    start, target : sequence of 3 floats
        ``(x, y, l)`` at rest: trolley position (m), girder position (m), rope length (m).
    variants : sequence of str
        Variants of :data:`VARIANTS` to solve (the unconstrained one always is).
    intervals : int
        Control intervals N over both stages, >= 4.
    substeps : int
        RK4 steps per interval.
    minimise_effort : bool
        Run the lexicographic second solve (minimum effort at the minimum time).
    options : SolverOptions, optional
        IPOPT options (default: those of :class:`Crane3DSolver`).
    **limits
        ``voltage_limits``, ``speed_limits``, ``acceleration_limits``,
        ``rope_length_bounds``, ``parameters`` of :func:`crane3d_spec`.
    """
    spec = crane3d_spec(start=start, target=target, **limits)  # every check before any build
    for name in variants:
        require_choice("variants", name, VARIANTS)
    solver = Crane3DSolver(intervals=intervals, substeps=substeps, options=options,
                            minimise_effort=minimise_effort)
    return solver.compare_spec(spec, variants)


