"""Results of a scene: each start, the best move with its checks and the baselines."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.problems.scene.baselines import SceneBaseline
from crane_ocp.problems.scene.checks import SceneCheck, grid_profile
from crane_ocp.problems.scene.spec import CLEARANCE_TOLERANCE, Scene
from crane_ocp.results import Result, solve_dict, state_entries
from crane_ocp.simulate import PiecewiseConstant, Trajectory
from crane_ocp.solution import Solution


@dataclass(frozen=True)
class SceneStart:
    """One start of the multi-start.

    Attributes
    ----------
    name : str
        One of :data:`START_NAMES`.
    solution : Solution
        The grid solution (after the back-off rounds).
    check : SceneCheck
        Its dense re-simulation (trajectory, load path, clearance, residual sway).
    backoff : float
        The tightening (m) of the last round, so that the dense clearance holds between nodes:
        each round adds the larger of its clearance step (over a stack) and its side step
        (beside a stack), each kind backed off by its own steps only.
    rounds : int
        Back-off re-solves.
    required_clearance : float
        The scene's ``clearance_m`` (m).
    rope_limits : (float, float)
        The scene's ``hoist.min_rope_m`` and ``hoist.max_rope_m`` (m).
    """

    name: str
    solution: Solution = field(repr=False)
    check: SceneCheck = field(repr=False)
    backoff: float
    rounds: int
    required_clearance: float
    rope_limits: tuple[float, float] = (0.0, math.inf)

    @property
    def clearance_ok(self) -> bool:
        """Dense clearance at least ``clearance_m - CLEARANCE_TOLERANCE`` (or no stack)."""
        clearance = self.check.min_clearance
        return clearance is None or clearance >= self.required_clearance - CLEARANCE_TOLERANCE

    @property
    def rope_excess(self) -> float:
        """How far (m) the dense re-simulation's rope length leaves :attr:`rope_limits` (0
        inside them): the bounds hold at the grid's nodes, the rope between them may dip."""
        rope = self.check.trajectory.state("rope_length")
        low, high = self.rope_limits
        return max(0.0, low - float(np.min(rope)), float(np.max(rope)) - high)

    def failed_checks(self, sway_limit: float | None = None) -> tuple[str, ...]:
        """The checks this start misses, by name: ``"solve"`` (the grid solve failed),
        ``"clearance"`` (:attr:`clearance_ok`), ``"terminal state"`` (the dense
        re-simulation ends farther than :data:`TERMINAL_TOLERANCE` from the target trolley
        position, speed, rope length or rope speed), ``"rope limits"`` (:attr:`rope_excess`
        above :data:`ROPE_TOLERANCE`), ``"residual sway"`` (above
        :data:`SWAY_LIMIT` at the end of the dense re-simulation), ``"sway limit"`` (the dense
        re-simulation's largest sway beyond ``sway_limit`` by more than
        :data:`SWAY_LIMIT_TOLERANCE`); empty when it passes them all.

        Parameters
        ----------
        sway_limit : float, optional
            Largest ``|sway angle|`` (rad) allowed during the move (``None``: no limit).
        """
        failed = {"solve": not self.solution.success, "clearance": not self.clearance_ok,
                  "terminal state": self.check.terminal_error > TERMINAL_TOLERANCE,
                  "rope limits": self.rope_excess > ROPE_TOLERANCE,
                  "residual sway": self.check.residual_sway > SWAY_LIMIT,
                  "sway limit": sway_limit is not None
                  and self.check.max_sway > sway_limit + SWAY_LIMIT_TOLERANCE}
        return tuple(name for name, missed in failed.items() if missed)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary: the grid solve (:func:`~crane_ocp.results.solve_dict`) and its
        dense check."""
        return {"name": self.name, "success": self.solution.success,
                **solve_dict(self.solution), "min_clearance_m": self.check.min_clearance,
                "clearance_ok": self.clearance_ok,
                "residual_sway_deg": math.degrees(self.check.residual_sway),
                "terminal_error": self.check.terminal_error,
                "backoff_m": self.backoff, "backoff_rounds": self.rounds}


#: Largest residual sway (rad) on the dense re-simulation of a move that passes its checks.
SWAY_LIMIT = math.radians(1e-3)
#: Largest error (m, m/s) of the trolley position and speed and of the rope length and speed
#: at the end of the dense re-simulation of a move that passes its checks (these states are
#: integrated exactly by RK4: what remains is the solver's tolerance, and an IPOPT point
#: solved only to its "acceptable" level can miss by 1e-4).
TERMINAL_TOLERANCE = 1e-6
#: How far (m) the dense re-simulation's rope length may leave the rope limits for the move to
#: pass (a piecewise-constant rope acceleration w dips up to |w| h^2 / 8 between two nodes).
ROPE_TOLERANCE = 1e-6
#: How far (rad) the dense re-simulation's sway may exceed a sway limit for the move to pass.
SWAY_LIMIT_TOLERANCE = math.radians(1e-6)


@dataclass(frozen=True)
class SceneResult(Result):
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
    initial_state : mapping of str to float
        The measured speeds, sway and sway rate the move starts with, by state name (SI
        units; empty: at rest).
    sway_limit : float or None
        Largest ``|sway angle|`` (rad) allowed during the move (``None``: no limit).
    """

    scene: Scene
    best: SceneStart = field(repr=False)
    starts: tuple[SceneStart, ...] = field(repr=False)
    baselines: Mapping[str, SceneBaseline] = field(default_factory=dict, repr=False)
    structure_note: str = ""
    initial_state: Mapping[str, float] = field(default_factory=dict)
    sway_limit: float | None = None

    @property
    def solution(self) -> Solution:
        """The best grid solution."""
        return self.best.solution

    def _solves(self) -> tuple[Solution]:
        """The best start's grid solve (success and status are IPOPT's)."""
        return (self.solution,)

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
    def max_sway(self) -> float:
        """Largest ``|sway angle|`` (rad) on the dense re-simulation."""
        return self.best.check.max_sway

    @property
    def sway_limit_ok(self) -> bool:
        """No sway limit, or the dense re-simulation keeps within it to
        :data:`SWAY_LIMIT_TOLERANCE`."""
        return self.sway_limit is None or self.max_sway <= self.sway_limit + SWAY_LIMIT_TOLERANCE

    @property
    def check_failure(self) -> str:
        """The checks the dense re-simulation misses, each with its figures and its rule
        (empty when it passes them all)."""
        check, parts = self.best.check, []
        for name in self.failed_checks:
            if name == "clearance":
                parts.append(f"clearance {check.min_clearance:.6f} m < clearance_m "
                             f"{self.scene.clearance_m:g} m - {CLEARANCE_TOLERANCE:g} m")
            elif name == "terminal state":
                parts.append(f"terminal error {check.terminal_error:.2e} (m, m/s) > "
                             f"{TERMINAL_TOLERANCE:g}")
            elif name == "residual sway":
                parts.append(f"residual sway {math.degrees(check.residual_sway):.3g} deg > "
                             f"{math.degrees(SWAY_LIMIT):g} deg")
            elif name == "sway limit" and self.sway_limit is not None:
                parts.append(f"largest sway {math.degrees(check.max_sway):.6g} deg > the "
                             f"limit {math.degrees(self.sway_limit):g} deg + "
                             f"{math.degrees(SWAY_LIMIT_TOLERANCE):g} deg")
        return "; ".join(parts)

    @property
    def failed_checks(self) -> tuple[str, ...]:
        """The checks the best move misses, by name (:meth:`SceneStart.failed_checks`);
        empty when it passes them all."""
        return self.best.failed_checks(self.sway_limit)

    @property
    def checks_passed(self) -> bool:
        """Solved, clearance kept on the dense re-simulation, the target reached to
        :data:`TERMINAL_TOLERANCE`, residual sway below :data:`SWAY_LIMIT`, the sway limit kept
        (:attr:`sway_limit_ok`)."""
        return not self.failed_checks

    @property
    def profile(self) -> PiecewiseConstant:
        """Trolley and rope accelerations (m/s^2, two rows) of the optimum."""
        return grid_profile(self.solution)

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
        return f"optimum {self.final_time:.3f} s" + (": " + ", ".join(parts) if parts else "")

    def _payload(self) -> dict[str, Any]:
        """The ``crane-ocp scene --json`` entries beside the status ones."""
        sol, check = self.solution, self.best.check
        optimum = self.final_time if self.success else None
        return {
            "problem": "scene", "checks_passed": self.checks_passed,
            "failed_checks": list(self.failed_checks),
            "final_time_s": self.final_time,
            "min_clearance_m": self.min_clearance, "required_clearance_m": self.scene.clearance_m,
            "residual_sway_deg": math.degrees(self.residual_sway),
            "max_sway_angle_deg": math.degrees(self.max_sway),
            "terminal_error": check.terminal_error, "best_start": self.best.name,
            "starts": [s.as_dict() for s in self.starts],
            "stages": [stage.name for stage in sol.problem.stages],
            "stage_durations_s": list(sol.stage_durations),
            "grid": solve_dict(sol),
            "structure": self.structure_note,
            "baselines": {n: b.as_dict(optimum) for n, b in self.baselines.items()},
            "time_saved_percent": {n: self.saved_percent(n) for n in self.baselines},
            "note": self.note,
            "initial_state": state_entries(sol.problem.model, sol.problem.initial_state),
            "sway_limit_deg": None if self.sway_limit is None else math.degrees(self.sway_limit),
            "sway_limit_ok": self.sway_limit_ok}
