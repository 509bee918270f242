"""Results of the 3D transfer: the voltage arcs per axis, one checked variant
(:class:`Crane3DResult`) and the comparison of variants (:class:`Crane3DComparison`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_ocp.errors import require_choice
from crane_ocp.lyapunov import shortest_time_constant
from crane_ocp.problems.ban_simulation import swing_angle
from crane_ocp.problems.crane3d.spec import (
    AXIS_NAMES,
    SPEED_STATES,
    STAGE_NAMES,
    TERMINAL_TOLERANCE,
    TIME_TOLERANCE,
    Crane3DSpec,
)
from crane_ocp.results import Result, ResultStatus, Status
from crane_ocp.simulate import PiecewiseConstant, Trajectory
from crane_ocp.solution import Solution
from crane_ocp.structure import detect_structure

__all__ = [
    "AxisStructure",
    "axis_structure",
    "Crane3DResult",
    "Crane3DComparison",
]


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
            "minimum_time_solve": {
                "status": first.status.status, "iterations": first.iterations,
                "solve_time_s": first.solve_time, "build_time_s": first.build_time,
            },
            "effort_solve": None if self.effort_status is None else {
                "status": self.effort_status, "used": self.effort_refined,
                "iterations": self.solution.iterations if self.effort_refined else None,
                "solve_time_s": self.solution.solve_time if self.effort_refined else None,
                "effort_V2s": self.solution.objective if self.effort_refined else None,
            },
            "intervals": sum(first.intervals),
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


