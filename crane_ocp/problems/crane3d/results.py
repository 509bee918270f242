"""Results of the 3D transfer and their checks: the voltage arcs per axis, one checked
variant (:class:`Crane3DResult`: the voltages projected onto the motor constraints along the
exact drive motion, dense CVODES re-simulation on (16) and on the spherical crane, the
Lyapunov inequalities, bounds and terminal errors) and the comparison of variants
(:class:`Crane3DComparison`)."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import require_choice
from crane_ocp.lyapunov import (
    limit_voltage,
    motor_constraints,
    motor_speed_after,
    shortest_time_constant,
    swing_angle,
)
from crane_ocp.models import Model
from crane_ocp.problems import models
from crane_ocp.problems.crane3d.spec import (
    AXIS_NAMES,
    CHECK_TOLERANCE,
    REQUIREMENTS,
    SPEED_STATES,
    STAGE_NAMES,
    TERMINAL_TOLERANCE,
    TIME_TOLERANCE,
    Crane3DSpec,
    crane_state,
    drive_constants,
    spherical_state,
)
from crane_ocp.results import Result, ResultStatus, Status, solve_dict, state_entries
from crane_ocp.simulate import PiecewiseConstant, Trajectory, simulate
from crane_ocp.solution import Solution
from crane_ocp.structure import detect_structure

__all__ = ["AxisStructure", "axis_structure", "Crane3DResult", "Crane3DComparison"]


# ------------------------------------------------------------------------ structure
@dataclass(frozen=True)
class AxisStructure:
    """The arcs of one motor voltage: on its upper bound (``+``), lower bound (``-``) or inside
    (``0``).

    Attributes
    ----------
    axis : str
        ``"trolley"``, ``"girder"`` or ``"hoist"``.
    arcs : tuple of (str, float, float)
        ``(level, start, end)`` with times in s; a switch inside an interval between the two
        bounds is placed from the voltage's area on that interval.
    """

    axis: str
    arcs: tuple[tuple[str, float, float], ...]

    @property
    def sequence(self) -> str:
        """Levels joined by spaces, e.g. ``"- +"``."""
        return " ".join(level for level, _, _ in self.arcs)

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s) at which the level changes."""
        return tuple(start for _, start, _ in self.arcs[1:])

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: sequence, switch times (s) and arcs.

        Returns
        -------
        dict
            ``sequence``, ``switch_times_s`` and ``arcs`` (``level``, ``start_s``, ``end_s``).
        """
        return {"sequence": self.sequence, "switch_times_s": list(self.switch_times),
                "arcs": [{"level": lv, "start_s": a, "end_s": b} for lv, a, b in self.arcs]}


def axis_structure(solution: Solution) -> tuple[AxisStructure, ...]:
    """Arcs of every motor voltage of a solution, from the general detector
    :func:`~crane_ocp.structure.detect_structure` (bounds from the solution's stages; a switch
    inside an interval between the two bounds is placed from the voltage's area on it).

    Parameters
    ----------
    solution : Solution
        A solution on :func:`~crane_ocp.models.overhead_crane` with voltage bounds.

    Returns
    -------
    tuple of AxisStructure
        Trolley, girder and hoist.
    """
    structure = detect_structure(solution)
    return tuple(AxisStructure(axis, structure.input_arcs(name))
                 for axis, name in zip(AXIS_NAMES, solution.model.input_names, strict=True))


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Crane3DResult(Result):
    """One solved variant of a 3D transfer, re-simulated and checked.

    Attributes
    ----------
    variant : str
    spec : Crane3DSpec
    minimum_time : Solution
        The minimum-time solve (step 1).
    solution : Solution
        The reported solution: the minimum-effort solve at the minimum time (step 2) when it
        was asked for and succeeded, else ``minimum_time``. On
        :func:`~crane_ocp.models.overhead_crane`; its stage durations are those found.
    effort_refined : bool
        True when ``solution`` comes from step 2.
    effort_status : str or None
        IPOPT status of step 2 (``None`` when not run).
    voltages : PiecewiseConstant
        The reported voltages (V), rows trolley, girder, hoist, projected onto the motor
        constraints of their stage (module docstring).
    voltage_correction : float
        Largest change made by that projection (V).
    trajectory : Trajectory
        CVODES re-simulation of ``voltages`` on (16), followed by ``free_duration`` at 0 V.
    spherical_trajectory : Trajectory
        The same on :func:`~crane_ocp.models.spherical_crane` from the mapped initial state.
    free_duration : float
        One pendulum period at the target rope length (s).
    structure : tuple of AxisStructure
        Voltage arcs of ``solution`` per axis.
    lyapunov_violation : float or None
        Largest violation (m^2/s^3) of the motor inequalities of each stage (``x_v x_v' <= 0``
        in braking stages, ``>= 0`` in accelerating stages) at the dense points of
        ``trajectory``; ``None`` for the unconstrained variant.
    lyapunov_violation_unprojected : float or None
        The same for the optimiser's voltages before the projection.
    lyapunov_increase : float or None
        Largest increase of ``V = (x2^2 + x4^2 + x6^2)/2`` (28) between dense points of the
        braking stage (m^2/s^2); <= 0 when V never increases there.
    violations : dict of str to float
        Largest violation on the dense trajectory of the speed bounds (m/s), acceleration
        bounds (m/s^2) and rope-length bounds (m) (0 when none is set or none is violated).
    terminal_error : dict of str to float
        Largest ``|x(T) - target|`` after re-simulation on (16): positions (m) and speeds (m/s).
    swing : dict of str to float
        ``max_small``, ``max_nonlinear``: largest total swing angle during the transfer (rad);
        ``residual_small``, ``residual_nonlinear``: largest total swing angle in the free
        period after it (rad).
    """

    variant: str
    spec: Crane3DSpec
    minimum_time: Solution
    solution: Solution
    effort_refined: bool
    effort_status: str | None
    voltages: PiecewiseConstant
    voltage_correction: float
    trajectory: Trajectory
    spherical_trajectory: Trajectory
    free_duration: float
    structure: tuple[AxisStructure, ...]
    lyapunov_violation: float | None
    lyapunov_violation_unprojected: float | None
    lyapunov_increase: float | None
    violations: Mapping[str, float]
    terminal_error: Mapping[str, float]
    swing: Mapping[str, float]

    @property
    def accurate(self) -> bool:
        """True when the re-simulation on (16) reaches the target within
        :data:`TERMINAL_TOLERANCE`: the grid's propagation is faithful to the model."""
        return all(self.terminal_error[k] <= tol for k, tol in TERMINAL_TOLERANCE.items())

    def _solves(self) -> tuple[Solution, ...]:
        """Only the minimum-time solve decides success (the effort solve is reported beside
        it: when it fails, the minimum-time solution is the one reported)."""
        return (self.minimum_time,)

    def _check(self) -> tuple[Status, str] | None:
        """Why an optimal grid solution is still not a result: the move re-simulated on (16)
        misses its target (:attr:`accurate`)."""
        if self.accurate:
            return None
        status = self.minimum_time.status.status
        error = self.terminal_error
        solution = self.minimum_time
        longest = max(d / n for d, n in zip(solution.stage_durations, solution.intervals,
                                            strict=True))
        tau = shortest_time_constant(solution.model, solution.parameters)
        return Status.INACCURATE, (
            f"Inaccurate_Discretisation (IPOPT: {status}; re-simulated on (16) the move "
            f"misses the target by {error['position_m']:.1e} m and "
            f"{error['speed_m_s']:.1e} m/s, tolerance {TERMINAL_TOLERANCE['position_m']:g}:"
            f" intervals up to {longest:.3g} s long against a motor time constant of "
            f"{tau:g} s; use more intervals)")

    def swing_histories(self) -> dict[str, np.ndarray]:
        """Total swing angle (rad) at the points of :attr:`trajectory` (``"small"``, on (16))
        and of :attr:`spherical_trajectory` (``"nonlinear"``), transfer and free period.

        Returns
        -------
        dict of str to numpy.ndarray
        """
        return {"small": swing_angle(self.trajectory),
                "nonlinear": swing_angle(self.spherical_trajectory)}

    def lyapunov_history(self) -> np.ndarray:
        """``V = (x2^2 + x4^2 + x6^2) / 2`` (28) (m^2/s^2), the motor speeds' energy, at the
        points of :attr:`trajectory`."""
        speeds = np.vstack([self.trajectory.state(name) for name in SPEED_STATES])
        return 0.5 * np.sum(speeds**2, axis=0)

    @property
    def final_time(self) -> float:
        """Minimum transfer time (s)."""
        return self.minimum_time.final_time

    @property
    def stage_durations(self) -> tuple[float, ...]:
        """Stage durations of the reported solution (s)."""
        return self.solution.stage_durations

    @property
    def stage_names(self) -> tuple[str, str]:
        first, second = STAGE_NAMES[self.variant]
        return first, second

    def as_dict(self, reference: Crane3DResult | None = None) -> dict[str, Any]:
        """JSON-ready dictionary (the ``crane-ocp crane3d --json`` output of one variant).

        Parameters
        ----------
        reference : Crane3DResult, optional
            The unconstrained result; adds ``time_cost_s`` and ``time_cost_relative``.

        Returns
        -------
        dict
            ``success``, ``status``, ``certified`` (:meth:`Result.as_dict
            <crane_ocp.results.Result.as_dict>`) and the variant's entries.
        """
        return {**self._status_dict(), **self._payload(reference)}

    def _payload(self, reference: Crane3DResult | None = None) -> dict[str, Any]:
        t = self.final_time
        cost = None if reference is None else t - reference.final_time
        first = self.minimum_time
        start = {**crane_state(self.spec.start), **first.problem.initial_state}
        out: dict[str, Any] = {
            "variant": self.variant,
            "start": list(self.spec.start),
            "target": list(self.spec.target),
            "final_time_s": t,
            "time_cost_s": cost,
            "time_cost_relative": (None if cost is None or reference is None
                                   else cost / reference.final_time),
            "stage_names": list(self.stage_names),
            "stage_durations_s": list(self.stage_durations),
            "lyapunov_max_violation": self.lyapunov_violation,
            "lyapunov_max_violation_unprojected": self.lyapunov_violation_unprojected,
            "lyapunov_max_increase_m2_s2": self.lyapunov_increase,
            "voltage_correction_max_V": self.voltage_correction,
            "residual_swing_deg": math.degrees(self.swing["residual_small"]),
            "residual_swing_nonlinear_deg": math.degrees(self.swing["residual_nonlinear"]),
            "max_swing_deg": math.degrees(self.swing["max_small"]),
            "max_swing_nonlinear_deg": math.degrees(self.swing["max_nonlinear"]),
            "constraint_violations": dict(self.violations),
            "terminal_error": dict(self.terminal_error),
            "structure": {s.axis: s.as_dict() for s in self.structure},
            "minimum_time_solve": solve_dict(first),
            "effort_solve": None if self.effort_status is None else {
                "status": self.effort_status, "used": self.effort_refined,
                "iterations": self.solution.iterations if self.effort_refined else None,
                "solve_time_s": self.solution.solve_time if self.effort_refined else None,
                "effort_V2s": self.solution.objective if self.effort_refined else None,
            },
            "intervals": sum(first.intervals),
            "initial_state": state_entries(models.crane(), start),
        }
        return out


@dataclass(frozen=True, eq=False)
class Crane3DComparison(Result):
    """Every requested variant of one transfer, with time costs against the unconstrained one.

    Attributes
    ----------
    results : tuple of Crane3DResult
        In the order of :data:`VARIANTS` (the unconstrained one always included).
    unconstrained_resolved_from : str or None
        When a constrained variant came out faster than the unconstrained solve (a worse local
        optimum of the latter), the unconstrained problem was re-solved from that variant's
        solution, which is feasible for it; its name, else ``None``.
    """

    results: tuple[Crane3DResult, ...]
    unconstrained_resolved_from: str | None = None

    def result(self, variant: str) -> Crane3DResult:
        """The result of ``variant``.

        Parameters
        ----------
        variant : str
            One of the compared variants (:data:`VARIANTS`).
        """
        require_choice("variant", variant, [r.variant for r in self.results])
        return next(r for r in self.results if r.variant == variant)

    @property
    def reference(self) -> Crane3DResult:
        """The unconstrained result."""
        return self.result("unconstrained")

    def _solves(self) -> tuple[Solution, ...]:
        return tuple(r.minimum_time for r in self.results)

    @property
    def status(self) -> ResultStatus:
        """``"Solve_Succeeded"`` when every variant succeeded, else ``"<variant>: <status>"``
        of every failed one joined by ``"; "`` (code :attr:`Status.PART_FAILED
        <crane_ocp.results.Status.PART_FAILED>`)."""
        failed = [f"{r.variant}: {r.status}" for r in self.results if not r.success]
        if failed:
            return ResultStatus("; ".join(failed), Status.PART_FAILED)
        return ResultStatus("Solve_Succeeded", Status.SUCCESS)

    def time_costs(self) -> dict[str, float]:
        """``T(variant) - T(unconstrained)`` (s) per variant."""
        reference = self.reference.final_time
        return {r.variant: r.final_time - reference for r in self.results}

    def _payload(self) -> dict[str, Any]:
        """The ``crane-ocp crane3d --variant all --json`` output, beside the status entries."""
        reference = self.reference
        return {
            "start": list(reference.spec.start),
            "target": list(reference.spec.target),
            "unconstrained_resolved_from": self.unconstrained_resolved_from,
            "time_tolerance_relative": TIME_TOLERANCE,
            "variants": [r.as_dict(reference) for r in self.results],
        }


#: Largest ``-x_v x_v'`` (m^2/s^3) the accelerating stage's projection lets a voltage cause
#: when it reverses a drive whose speed is at the optimiser's noise level (about 1e-9 m/s for
#: an axis held idle): such a drive passes through zero, it does not decelerate a motion.
REVERSAL_TOLERANCE = 1e-8


@functools.cache
def _motor_product_function() -> ca.Function:
    model = models.crane()
    products = ca.vertcat(*(c.expression for c in motor_constraints(model)))
    return ca.Function("motor_products", [model.x, model.u, model.p], [products])


def _project(durations: np.ndarray, voltages: np.ndarray, stage_of: np.ndarray,
             requirements: tuple[str | None, str | None],
             parameters: np.ndarray) -> tuple[np.ndarray, float]:
    """Project the voltages onto the motor constraints of each stage along the exact drive
    motion (module docstring); returns the voltages (3, K) and the largest change (V)."""
    radius, gain, tau = drive_constants(parameters)
    factor = radius * gain
    out = np.array(voltages, dtype=float)
    speed = np.zeros(3)
    for k, h in enumerate(durations):
        requirement = requirements[stage_of[k]]
        for j in range(3):
            u, x = out[j, k], speed[j]
            if requirement == "brake" and h > 0:
                u = float(limit_voltage(x, u, radius[j], gain[j], tau[j], sample_time=float(h)))
            elif (requirement == "accelerate" and x * (factor[j] * u - x) < 0
                  and abs(x) * abs(factor[j] * u - x) / tau[j] > REVERSAL_TOLERANCE):
                # u reverses the drive: x x' < 0 until the speed crosses zero, worst at the
                # start. A speed at IPOPT's noise level (the drive idle so far) reverses
                # harmlessly; holding it instead would lock the drive's sign for the stage.
                u = x / factor[j]
            out[j, k] = u
        if h > 0:
            speed = np.asarray(motor_speed_after(speed, out[:, k], radius, gain, tau, float(h)))
    return out, float(np.max(np.abs(out - voltages), initial=0.0))


def _check_simulation(model: Model, profile: PiecewiseConstant, x0: np.ndarray,
                      parameters: np.ndarray, rest: float | None, points: int) -> Trajectory:
    """``profile`` simulated at :data:`CHECK_TOLERANCE`, followed by ``rest`` s at 0 V."""
    if rest is not None:
        profile = profile.then(PiecewiseConstant([rest], np.zeros((3, 1))))
    return simulate(model, profile, x0, parameters, points_per_arc=points,
                    abstol=CHECK_TOLERANCE, reltol=CHECK_TOLERANCE)


def _lyapunov_check(trajectory: Trajectory, arc_stage: np.ndarray, points: int,
                    requirements: tuple[str | None, str | None]) -> tuple[float, float | None]:
    """Largest violation of each stage's motor inequality and the largest increase of V in
    the braking stage, at the dense points of the transfer (arcs before the rest arc)."""
    n = arc_stage.size * points
    states, inputs = trajectory.states[:, :n], trajectory.inputs[:, :n]
    p = np.repeat(np.asarray(trajectory.parameters, float)[:, None], n, axis=1)
    products = np.asarray(_motor_product_function()(states, inputs, p), dtype=float)
    stage = np.repeat(arc_stage, points)
    worst = 0.0
    increase: float | None = None
    for s, requirement in enumerate(requirements):
        mask = stage == s
        if requirement is None or not np.any(mask):
            continue
        values = products[:, mask]
        worst = max(worst, float(np.max(values if requirement == "brake" else -values)))
        if requirement == "brake":
            model = trajectory.model
            speeds = states[[model.state_index(n) for n in SPEED_STATES]][:, mask]
            v = 0.5 * np.sum(speeds**2, axis=0)
            increase = float(np.max(np.diff(v), initial=-math.inf)) if v.size > 1 else 0.0
    return max(worst, 0.0), increase


def _bound_violations(spec: Crane3DSpec, trajectory: Trajectory, n: int) -> dict[str, float]:
    states = trajectory.states[:, :n]
    inputs = trajectory.inputs[:, :n]
    model = trajectory.model
    p = np.repeat(np.asarray(trajectory.parameters, float)[:, None], n, axis=1)
    rates = np.asarray(model.function(model.rhs)(states, inputs, p), dtype=float)
    speed, accel = 0.0, 0.0
    for j, name in enumerate(SPEED_STATES):
        index = model.state_index(name)
        if spec.speed_limits[j] is not None:
            speed = max(speed, float(np.max(np.abs(states[index]) - spec.speed_limits[j])))
        if spec.acceleration_limits[j] is not None:
            accel = max(accel, float(np.max(np.abs(rates[index])
                                            - spec.acceleration_limits[j])))
    lower, upper = spec.rope_length_bounds
    length = states[model.state_index("rope_length")]
    rope = max(float(np.max(lower - length)), float(np.max(length - upper)))
    return {"speed_m_s": max(speed, 0.0), "acceleration_m_s2": max(accel, 0.0),
            "rope_length_m": max(rope, 0.0)}


def analyse(spec: Crane3DSpec, variant: str, first: Solution, reported: Solution,
            refined: bool, effort_status: str | None, points: int) -> Crane3DResult:
    """Check the solve of ``variant`` of ``spec`` and make its result: ``first`` is the
    minimum-time solution, ``reported`` the one reported (the effort solve's when ``refined``;
    ``effort_status`` is that solve's IPOPT status), re-simulated with ``points`` dense points
    per interval."""
    model = models.crane()
    p = reported.parameters
    durations = np.asarray(reported.interval_durations)
    stage_of = reported.interval_stage
    requirements = REQUIREMENTS[variant]
    raw = np.asarray(reported.inputs)
    keep = durations > 0
    corrected, change = _project(durations, raw, stage_of, requirements, p)
    gravity = float(p[model.parameter_index("gravity")])
    period = 2 * math.pi * math.sqrt(spec.target[2] / gravity)
    start = {**crane_state(spec.start), **first.problem.initial_state}  # the measured start
    x0 = np.array([start[n] for n in model.state_names])
    profile = PiecewiseConstant(durations[keep], corrected[:, keep])
    trajectory = _check_simulation(model, profile, x0, p, period, points)
    exact = _check_simulation(models.spherical(), profile, spherical_state(x0), p, period,
                              points)
    arc_stage = stage_of[keep]
    n = arc_stage.size * points
    if requirements == (None, None):
        violation = unprojected = increase = None
    else:
        violation, increase = _lyapunov_check(trajectory, arc_stage, points, requirements)
        raw_traj = _check_simulation(model, PiecewiseConstant(durations[keep], raw[:, keep]),
                                     x0, p, None, points)
        unprojected, _ = _lyapunov_check(raw_traj, arc_stage, points, requirements)
    final = trajectory.states[:, n - 1]
    target = crane_state(spec.target)
    position_error = max(abs(final[model.state_index(k)] - target[k]) for k in
                         ("trolley_position", "girder_position", "rope_length", "load_x",
                          "load_y"))
    speed_error = max(abs(final[model.state_index(k)]) for k in
                      ("trolley_speed", "girder_speed", "rope_speed", "load_x_speed",
                       "load_y_speed"))
    small, nonlinear = swing_angle(trajectory), swing_angle(exact)
    swing = {"max_small": float(np.max(small[:n])), "max_nonlinear": float(np.max(nonlinear[:n])),
             "residual_small": float(np.max(small[n:])),
             "residual_nonlinear": float(np.max(nonlinear[n:]))}
    structure = axis_structure(reported)
    for array in (trajectory.states, exact.states, small, nonlinear):
        array.setflags(write=False)
    return Crane3DResult(
        variant=variant, spec=spec, minimum_time=first, solution=reported,
        effort_refined=refined, effort_status=effort_status, voltages=profile,
        voltage_correction=change, trajectory=trajectory, spherical_trajectory=exact,
        free_duration=period, structure=structure, lyapunov_violation=violation,
        lyapunov_violation_unprojected=unprojected, lyapunov_increase=increase,
        violations=_bound_violations(spec, trajectory, n),
        terminal_error={"position_m": float(position_error), "speed_m_s": float(speed_error)},
        swing=swing,
    )


