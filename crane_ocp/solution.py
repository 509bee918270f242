"""The immutable result of a solve, with a status that explains itself.

Arrays follow python-control: states ``(nx, n_nodes)``, inputs ``(nu, n_intervals)``.
Use :meth:`Solution.sample` rather than slicing arrays by hand.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, SolverFailedError, require_choice
from crane_ocp.problem import Problem
from crane_ocp.simulate import PiecewiseConstant, PiecewisePolynomial, Trajectory, simulate

__all__ = ["SolverStatus", "Solution"]

_EXPLANATIONS = {
    "Solve_Succeeded": "optimal: the KKT conditions hold to the requested tolerance",
    "Solved_To_Acceptable_Level": "only acceptable: KKT conditions hold to the looser "
    "acceptable tolerance",
    "Infeasible_Problem_Detected": "infeasible: IPOPT converged to a point of locally "
    "minimal constraint violation; the constraints cannot all be met",
    "Maximum_Iterations_Exceeded": "not converged: the iteration limit was reached",
    "Restoration_Failed": "failed: the feasibility restoration phase failed",
    "Search_Direction_Becomes_Too_Small": "failed: the search direction became too small",
    "Error_In_Step_Computation": "failed: the linear solver could not compute a step",
    "Invalid_Number_Detected": "failed: a function returned NaN or inf",
    "Nonfinite_Result": "failed: the result contains NaN or inf",
    "Maximum_CpuTime_Exceeded": "not converged: the CPU time limit was reached"}


@dataclass(frozen=True)
class SolverStatus:
    """What the solver said.

    Attributes
    ----------
    success : bool
        True only for an optimal (or acceptable) solution.
    status : str
        IPOPT's return status, e.g. ``"Solve_Succeeded"``.
    iterations : int
    message : str
        The status in words.
    """

    success: bool
    status: str
    iterations: int
    message: str

    @classmethod
    def from_ipopt(cls, stats: Mapping[str, Any]) -> SolverStatus:
        """The status of an IPOPT solve from the solver's statistics.

        Parameters
        ----------
        stats : mapping
            ``casadi.Function.stats()`` of the IPOPT solver (``return_status``, ``success``,
            ``iter_count``).

        Returns
        -------
        SolverStatus
            Successful only for ``Solve_Succeeded`` and ``Solved_To_Acceptable_Level``.
        """
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) and status in (
            "Solve_Succeeded", "Solved_To_Acceptable_Level")
        message = _EXPLANATIONS.get(status, f"IPOPT returned {status}")
        return cls(success, status, int(stats.get("iter_count", -1)), message)

    @classmethod
    def from_fatrop(cls, stats: Mapping[str, Any]) -> SolverStatus:
        """The status of a Fatrop solve from the solver's statistics.

        Parameters
        ----------
        stats : mapping
            ``casadi.Function.stats()`` of the Fatrop solver (``success``, the integer
            ``return_status``, 0 on convergence, and ``iter_count``).

        Returns
        -------
        SolverStatus
            On convergence ``"Solve_Succeeded"`` (the KKT conditions hold to the requested
            tolerance, as for IPOPT; the message names Fatrop), else ``"Fatrop_Failed"``
            with Fatrop's return flag in the message.
        """
        flag = stats.get("return_status", "unknown")
        iterations = int(stats.get("iter_count", -1))
        if bool(stats.get("success", False)) and flag == 0:
            return cls(True, "Solve_Succeeded", iterations,
                       "optimal (Fatrop): the KKT conditions hold to the requested tolerance")
        return cls(False, "Fatrop_Failed", iterations,
                   f"failed: Fatrop returned flag {flag} ({stats.get('unified_return_status')})")

    def __str__(self) -> str:
        return f"{self.status} ({self.message}; {self.iterations} iterations)"


@dataclass(frozen=True, eq=False)
class Solution:
    """A solved (or failed) transcribed problem, whatever the method.

    Attributes
    ----------
    problem : Problem
    parameters : numpy.ndarray, shape (np,)
        Model parameter values used.
    stage_durations : tuple of float
        Duration of each stage (s).
    intervals : tuple of int
        Control intervals of each stage.
    states : numpy.ndarray, shape (nx, n_nodes)
    inputs : numpy.ndarray, shape (nu, n_intervals)
    costates : numpy.ndarray, shape (nx, n_intervals)
        Multipliers of the continuity constraints: the costate (adjoint) at the end of each
        interval, in the convention ``H = 1 + lambda^T f`` for minimum time.
    input_multipliers : numpy.ndarray, shape (nu, n_intervals)
        Multipliers of the input bounds (> 0 on the upper bound, < 0 on the lower bound).
    objective : float
    status : SolverStatus
    solve_time : float
        Wall time of the IPOPT call (s).
    build_time : float
        Wall time spent building the NLP and solver (s).
    input_points : numpy.ndarray or None, shape (nu, n_intervals, d)
        Input values at the interpolation points of piecewise-polynomial inputs (collocation
        with ``inputs="polynomial"``); then ``inputs`` holds each interval's mean input.
    collocation_points : tuple of float or None
        Those interpolation points (normalised time in each interval).
    method : str
        Name of the transcription method that produced the solution.
    state_multipliers : numpy.ndarray or None, shape (nx, n_nodes)
        Multipliers of the state bounds at the nodes (> 0 on an upper bound, < 0 on a lower
        bound; on a state held at a value, the sign says which side holds it): the costate
        jumps by them across a node, ``lambda_(k-1) = Phi_k^T lambda_k + mu_k``.
    nlp_point : mapping or None
        The NLP point the solution was read from (``x``, ``lam_x``, ``lam_g``) and the
        structure key of its build, for warm starts on the same build; ``None`` when made
        otherwise.
    """

    problem: Problem
    parameters: np.ndarray
    stage_durations: tuple[float, ...]
    intervals: tuple[int, ...]
    states: np.ndarray
    inputs: np.ndarray
    costates: np.ndarray
    input_multipliers: np.ndarray
    objective: float
    status: SolverStatus
    solve_time: float
    build_time: float
    input_points: np.ndarray | None = None
    collocation_points: tuple[float, ...] | None = None
    method: str = "multiple-shooting"
    state_multipliers: np.ndarray | None = None
    nlp_point: Mapping[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("states", "inputs", "costates", "input_multipliers", "parameters",
                     "input_points", "state_multipliers"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.array(value, dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    # ---------------------------------------------------------------- status
    @property
    def success(self) -> bool:
        """True when IPOPT reports an optimal solution."""
        return self.status.success

    @property
    def iterations(self) -> int:
        return self.status.iterations

    def require_success(self) -> Solution:
        """Return self, or raise :class:`SolverFailedError` when the solve failed."""
        if not self.success:
            raise SolverFailedError(self.status.status, self.status.message)
        return self

    # ------------------------------------------------------------------ time
    @property
    def model(self) -> Any:
        return self.problem.model

    @property
    def final_time(self) -> float:
        """Total duration (s)."""
        return float(sum(self.stage_durations))

    @property
    def interval_durations(self) -> np.ndarray:
        """Length of each control interval (s), shape (n_intervals,)."""
        return np.repeat(np.asarray(self.stage_durations) / np.asarray(self.intervals),
                         self.intervals)

    @property
    def time(self) -> np.ndarray:
        """Node times (s), shape (n_nodes,)."""
        return np.concatenate([[0.0], np.cumsum(self.interval_durations)])

    @property
    def stage_boundaries(self) -> np.ndarray:
        """Start of each stage and the final time (s), shape (n_stages + 1,)."""
        return np.concatenate([[0.0], np.cumsum(self.stage_durations)])

    @property
    def interval_stage(self) -> np.ndarray:
        """Stage index of every interval, shape (n_intervals,)."""
        return np.repeat(np.arange(len(self.intervals)), self.intervals)

    def input_profile(self) -> PiecewiseConstant | PiecewisePolynomial:
        """The optimised input as a piecewise-constant (or piecewise-polynomial) profile (on a
        stage where an input follows a law, its value at each interval start; use
        :meth:`resimulate`). Durations IPOPT left a round-off below zero (a collapsed arc,
        within its bound tolerance) count as 0."""
        durations = np.maximum(self.interval_durations, 0.0)
        if self.input_points is not None and self.collocation_points is not None:
            return PiecewisePolynomial(durations, self.collocation_points, self.input_points)
        return PiecewiseConstant(durations, self.inputs)

    def _interval_profile(self, k: int) -> PiecewiseConstant | PiecewisePolynomial:
        h = [self.interval_durations[k]]
        if self.input_points is not None and self.collocation_points is not None:
            return PiecewisePolynomial(h, self.collocation_points, self.input_points[:, k:k + 1])
        return PiecewiseConstant(h, self.inputs[:, k:k + 1])

    # ---------------------------------------------------------------- sample
    def _evaluator(self, expression: str | ca.SX) -> ca.Function:
        model = self.model
        expr = model.symbol(expression) if isinstance(expression, str) else ca.SX(expression)
        return model.time_function(expr)

    def sample(self, expression: str | ca.SX, grid: str = "node", *,
               points_per_interval: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """Values of a state, input, model expression or SX expression on a time grid.

        Parameters
        ----------
        expression : str or casadi.SX
            A name known to the model, or an SX expression of its ``x``, ``u``, ``p``.
        grid : {"node", "control", "dense"}
            ``"node"``: every node (the input is that of the interval starting there, the last
            node repeats the last input). ``"control"``: the start of every interval.
            ``"dense"``: ``points_per_interval`` points per interval, re-integrated from each
            node with CVODES (tolerance 1e-12) under that interval's input.
        points_per_interval : int
            Points per interval of the ``"dense"`` grid.

        Returns
        -------
        time : numpy.ndarray, shape (nt,)
            Seconds.
        values : numpy.ndarray, shape (nt,) for a scalar expression
        """
        require_choice("grid", grid, ("node", "control", "dense"))
        f = self._evaluator(expression)
        if grid == "dense":
            t, x, u = self.dense(points_per_interval)
        elif grid == "node":
            t = self.time
            x = np.asarray(self.states)
            u = np.hstack([self.inputs, self.inputs[:, -1:]])
        else:
            t = self.time[:-1]
            x = np.asarray(self.states[:, :-1])
            u = np.asarray(self.inputs)
        p = np.repeat(self.parameters[:, None], t.size, axis=1)
        values = np.asarray(f(t[None, :], x, u, p), dtype=float)
        return t, (values.ravel() if values.shape[0] == 1 else values)

    def _interval_trajectories(self, points: int) -> Any:
        """Yield ``(interval index, start time, Trajectory)`` re-integrated from each node
        (on the stage's model, so inputs that follow a law on a stage are applied as laws)."""
        t0 = 0.0
        stage_of = self.interval_stage
        for k, h in enumerate(self.interval_durations):
            if h > 0:
                s = int(stage_of[k])
                traj = simulate(
                    self.problem.stage_model(s), self._interval_profile(k),
                    self.states[:, k], self.parameters, points_per_arc=points, start_time=t0)
                yield k, t0, self._with_applied_inputs(traj, s)
            t0 += h

    def _with_applied_inputs(self, traj: Trajectory, stage: int) -> Trajectory:
        """``traj`` on the solution's model, with the inputs a stage's laws apply."""
        inputs = traj.inputs
        if self.problem.stages[stage].input_laws:
            law = self.model.function(self.problem.applied_inputs(stage))
            p = np.repeat(self.parameters[:, None], traj.time.size, axis=1)
            inputs = np.asarray(law(traj.states, traj.inputs, p), dtype=float)
        return Trajectory(self.model, traj.time, traj.states, inputs, traj.parameters)

    def dense(self, points_per_interval: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dense trajectory: each interval re-integrated from its node (CVODES, 1e-12).

        Returns ``(time (nt,), states (nx, nt), inputs (nu, nt))``; interval boundaries
        appear twice.

        Parameters
        ----------
        points_per_interval : int
            Points per interval, both ends included.
        """
        parts = list(self._interval_trajectories(points_per_interval))
        return (np.concatenate([tr.time for _, _, tr in parts]),
                np.hstack([tr.states for _, _, tr in parts]),
                np.hstack([tr.inputs for _, _, tr in parts]))

    def resimulate(self, model: Any = None, *, parameters: Mapping[str, float] | None = None,
                   points_per_interval: int = 20, abstol: float = 1e-12,
                   reltol: float = 1e-12) -> Trajectory:
        """Simulate the optimised input from the initial state on ``model`` (default: own),
        by CVODES with the given tolerances.

        A model other than the solution's must have the same state and input order (e.g. the
        nonlinear pendulum for a solution on the linear one). Inputs that follow a law on a
        stage are applied as that law (written in the solution model's symbols, mapped to
        ``model``'s).

        Parameters
        ----------
        model : Model, optional
            Model to simulate on; default: the solution's own.
        parameters : mapping of str to float, optional
            Parameter values by name, over ``model``'s defaults; default: the values the
            solution was computed with (``model``'s defaults for another model).
        points_per_interval : int
            Output points per control interval.
        abstol, reltol : float
            CVODES tolerances.
        """
        model = model or self.model
        if model.nx != self.model.nx or model.nu != self.model.nu:
            raise InvalidParameterError("model", "must have the same states and inputs", model.name)
        p = (model.parameter_values(parameters) if parameters is not None or model is not
             self.model else self.parameters)
        options: dict[str, Any] = {"points_per_arc": points_per_interval, "abstol": abstol,
                                   "reltol": reltol}
        durations = np.maximum(self.interval_durations, 0.0)
        if not any(stage.input_laws for stage in self.problem.stages):
            profile = self.input_profile()
            if isinstance(profile, PiecewisePolynomial):
                profile = PiecewisePolynomial(durations, profile.points, profile.values)
            else:
                profile = PiecewiseConstant(durations, self.inputs)
            return simulate(model, profile, self.states[:, 0], p, **options)
        own = self.model
        parts: list[Trajectory] = []
        x, t0 = self.states[:, 0], 0.0
        for s, stage in enumerate(self.problem.stages):
            ints = self.interval_stage == s
            applied = ca.substitute(self.problem.applied_inputs(s), ca.vertcat(own.x, own.u, own.p),
                                    ca.vertcat(model.x, model.u, model.p))
            stage_model = model.with_inputs(applied) if stage.input_laws else model
            traj = simulate(stage_model, PiecewiseConstant(durations[ints], self.inputs[:, ints]),
                            x, p, start_time=t0, **options)
            inputs = traj.inputs
            if stage.input_laws:
                pp = np.repeat(p[:, None], traj.time.size, axis=1)
                inputs = np.asarray(model.function(applied)(traj.states, traj.inputs, pp))
            parts.append(Trajectory(model, traj.time, traj.states, inputs, p))
            x, t0 = traj.final_state, t0 + float(np.sum(durations[ints]))
        return Trajectory(model, np.concatenate([tr.time for tr in parts]),
                          np.hstack([tr.states for tr in parts]),
                          np.hstack([tr.inputs for tr in parts]), p)

    # ------------------------------------------------------------ constraints
    def max_path_violation(self, points_per_interval: int = 20) -> float:
        """Largest violation of any path constraint on the dense trajectory (0 if none).

        Every interval is re-integrated from its node (CVODES, 1e-12) and each constraint of
        its stage evaluated at ``points_per_interval`` points with the interval's input.

        Parameters
        ----------
        points_per_interval : int
            Points per interval at which the constraints are evaluated.
        """
        stage_of = self.interval_stage
        stages = self.problem.stages
        if not any(s.path_constraints for s in stages):
            return 0.0
        functions = [[(self.model.time_function(pc.expression), pc)
                      for pc in s.path_constraints] for s in stages]
        worst = 0.0
        for k, _, traj in self._interval_trajectories(points_per_interval):
            p = np.repeat(self.parameters[:, None], traj.time.size, axis=1)
            for f, pc in functions[stage_of[k]]:
                values = np.asarray(f(traj.time[None, :], traj.states, traj.inputs, p),
                                    dtype=float).ravel()
                worst = max(worst, float(np.max(values - pc.upper)),
                            float(np.max(pc.lower - values)))
        return max(worst, 0.0)

    def summary(self) -> str:
        """Status, final time and stage durations in words."""
        durations = ", ".join(f"{d:.6f}" for d in self.stage_durations)
        return (f"{self.status}\nfinal time {self.final_time:.9f} s; stage durations [{durations}]"
                f" s; solve {self.solve_time * 1e3:.1f} ms, build {self.build_time * 1e3:.1f} ms")
