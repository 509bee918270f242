"""The result base of the ready-made problems: success, status, certificate and ``as_dict``.

Every ready-made result (:class:`~crane_ocp.problems.acceleration.AccelerationResult`, the
transfers, the 3D crane, the pendulum link) derives from :class:`Result`, which decides
success and status once, from two hooks of the subclass:

``_solves()``
    The solver runs of the result that did run, in order (the grid solve first, then, e.g.,
    the refinement).
``_check()``
    A check of the result beyond the solver's word (e.g. a re-simulation that misses the
    target): ``None`` when it passes, else ``(Status, text)``.

``_refinement()`` gives the refinement whose certificate decides :attr:`Result.certified`
(``None``: not refined), and ``_payload()`` the problem-specific part of :meth:`Result.as_dict`.

The status is a :class:`ResultStatus`: the text that was always reported (IPOPT's return
status such as ``"Solve_Succeeded"``, or ``"Inaccurate_Discretisation (...)"``), so it prints,
compares and serialises to JSON as before, carrying a :class:`Status` member (``.code``) that
says in words what happened (``.message``).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from typing import Any

from crane_ocp.checks import MoveCheck, model_validity
from crane_ocp.models import Model
from crane_ocp.solution import Solution
from crane_ocp.structure import Refinement, Structure

__all__ = ["Status", "ResultStatus", "Result", "PosedResult", "RefinedResult", "certificate_dict",
           "solve_dict", "refined_dict", "spec_entries", "state_entries", "unit_suffix",
           "UNIT_SUFFIXES"]

#: JSON key suffix of every spec field with a unit (SI): ``rope_length`` -> ``rope_length_m``.
UNIT_SUFFIXES = {
    "distance": "m", "rope_length": "m", "rigging_length": "m", "initial_rope_length": "m",
    "final_rope_length": "m", "rope_limits": "m", "max_speed": "m_s", "hoist_speed": "m_s",
    "max_hoist_speed": "m_s", "max_acceleration": "m_s2", "max_hoist_acceleration": "m_s2",
    "gravity": "m_s2", "max_jerk": "m_s3", "mass_ratio": "", "mode": "",
}


class Status(enum.Enum):
    """What happened to a ready-made problem; every member explains itself (``.message``).

    ``.value`` is a stable code (for scripts); the members are, in the order a result is
    judged:
    """

    #: IPOPT solved every step and every check of the result passed.
    SUCCESS = ("success", "solved: IPOPT reached an optimal (or acceptable) point at every "
               "step and every check of the result passed")
    #: IPOPT did not solve the first (grid) problem.
    SOLVER_FAILED = ("solver_failed", "IPOPT did not reach an optimal point of the grid "
                     "problem (see its return status)")
    #: The grid problem was solved, a later step (refinement, second solve) was not.
    REFINEMENT_FAILED = ("refinement_failed", "the grid problem was solved, but IPOPT did not "
                         "solve the refined problem (one stage per arc)")
    #: IPOPT solved the grid problem but the re-simulated move misses its target.
    INACCURATE = ("Inaccurate_Discretisation", "IPOPT solved the grid problem, but the move "
                  "re-simulated on the model misses its target: the grid is too coarse for "
                  "the model; use more intervals")
    #: IPOPT reported a solution, but its independent re-simulation rejects it.
    CHECK_FAILED = ("check_failed", "the solver reported a solution, but its input, "
                    "re-simulated independently, misses a terminal condition or violates a "
                    "bound by more than the scaled tolerance")
    #: Solved, but the refined solution does not pass its minimum-principle certificate.
    NOT_CERTIFIED = ("not_certified", "solved, but the refined solution does not pass its "
                     "certificate (minimum principle and terminal conditions): it may be a "
                     "local optimum, or the grid too coarse to show the structure")
    #: One or more parts of a combined result failed (e.g. a variant of a comparison).
    PART_FAILED = ("part_failed", "one or more parts of the result failed; see each part's "
                   "status")

    message: str

    def __new__(cls, code: str, message: str) -> Status:
        member = object.__new__(cls)
        member._value_ = code
        member.message = message
        return member

    def __str__(self) -> str:
        return str(self.value)


class ResultStatus(str):
    """The status text of a result (a ``str``) with its :class:`Status` member.

    Attributes
    ----------
    code : Status
    message : str
        ``code.message``: the status in words.
    """

    code: Status

    def __new__(cls, text: str, code: Status) -> ResultStatus:
        self = super().__new__(cls, text)
        self.code = code
        return self

    @property
    def message(self) -> str:
        return self.code.message

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across processes
        return (ResultStatus, (str(self), self.code))


def solve_dict(solution: Solution) -> dict[str, Any]:
    """Final time, intervals, iterations, times, IPOPT status and method of one solve.

    Parameters
    ----------
    solution : Solution

    Returns
    -------
    dict
        ``final_time_s``, ``intervals``, ``iterations``, ``solve_time_s``,
        ``build_time_s``, ``status`` and ``method``.
    """
    return {"final_time_s": solution.final_time, "intervals": solution.inputs.shape[1],
            "iterations": solution.iterations, "solve_time_s": solution.solve_time,
            "build_time_s": solution.build_time, "status": solution.status.status,
            "method": solution.method}


def certificate_dict(refinement: Refinement | None) -> dict[str, Any] | None:
    """The numbers of a refinement's certificate, JSON-ready, or ``None`` without one.

    Parameters
    ----------
    refinement : Refinement or None
        A refinement, or ``None``.

    Returns
    -------
    dict or None
        ``terminal_error``, ``switching_residual``, ``sign_violation``,
        ``hamiltonian_spread`` (None where it does not apply), ``singular_residual``,
        ``adjoint_residual``, ``multiplier_sign_violation``, ``dense_points``, ``passed``
        and ``failures`` (the failing checks in words).
    """
    if refinement is None:
        return None
    cert = refinement.certificate
    return {"terminal_error": cert.terminal_error,
            "switching_residual": cert.switching_residual,
            "sign_violation": cert.sign_violation,
            "hamiltonian_spread": (None if math.isnan(cert.hamiltonian_spread)
                                   else cert.hamiltonian_spread),
            "singular_residual": cert.singular_residual,
            "adjoint_residual": cert.adjoint_residual,
            "multiplier_sign_violation": cert.multiplier_sign_violation,
            "dense_points": cert.dense_points,
            "passed": cert.passed(),
            "failures": cert.failures()}


def spec_entries(spec: Any) -> dict[str, Any]:
    """The JSON entries of a spec's inputs, derived from its dataclass fields: each field of
    :data:`UNIT_SUFFIXES` under its name with the unit suffix (``"rope_length_m"``), tuples as
    lists; other fields are left to the result.

    Parameters
    ----------
    spec : dataclass instance
        A ready-made problem's validated spec.
    """
    out: dict[str, Any] = {}
    for item in dataclasses.fields(spec):
        if item.name in UNIT_SUFFIXES:
            suffix = UNIT_SUFFIXES[item.name]
            value = getattr(spec, item.name)
            out[f"{item.name}_{suffix}" if suffix else item.name] = (
                list(value) if isinstance(value, tuple) else value)
    return out


def refined_dict(refinement: Refinement | None) -> dict[str, Any] | None:
    """A refinement's solve (:func:`solve_dict`) with its certificate (:func:`certificate_dict`),
    JSON-ready, or ``None`` without one.

    Parameters
    ----------
    refinement : Refinement or None
        A refinement, or ``None``.
    """
    if refinement is None:
        return None
    return {**solve_dict(refinement.solution), "final_time_s": refinement.final_time,
            "certificate": certificate_dict(refinement)}


class Result:
    """Base of the ready-made results: owns :attr:`success`, :attr:`status`,
    :attr:`certified`, :attr:`outcome` and :meth:`as_dict` (see the module docstring for the
    hooks a subclass provides)."""

    # ------------------------------------------------------------------ hooks
    def _solves(self) -> Sequence[Solution]:
        """The solver runs that ran, in order (the grid solve first)."""
        raise NotImplementedError

    def _check(self) -> tuple[Status, str] | None:
        """A failed check beyond the solver's status, or ``None``."""
        return None

    def _refinement(self) -> Refinement | None:
        """The refinement that decides :attr:`certified` (``None``: not refined)."""
        return None

    def independent_check(self) -> MoveCheck | None:
        """The independent re-simulation check of the reported move (``None``: the result
        has none; see :mod:`crane_ocp.checks`)."""
        return None

    def _nonlinear_residual(self) -> float | None:
        """Residual sway (rad) of the move on the nonlinear pendulum, when measured."""
        return None

    def _global_check(self) -> dict[str, Any] | None:
        """The independent global check (:func:`crane_ocp.global_check.global_check`) of
        the result, when it ran."""
        return getattr(self, "global_check", None)

    def _payload(self) -> dict[str, Any]:
        """The problem-specific entries of :meth:`as_dict`."""
        return {}

    # ------------------------------------------------------------- judgement
    @property
    def status(self) -> ResultStatus:
        """IPOPT's return status of the last step that ran (``"Solve_Succeeded"``, ...), or
        the failed check's text; ``status.code`` is the :class:`Status`."""
        solves = list(self._solves())
        for i, solution in enumerate(solves):
            if not solution.success:
                code = Status.SOLVER_FAILED if i == 0 else Status.REFINEMENT_FAILED
                return ResultStatus(solution.status.status, code)
        check = self._check()
        if check is not None:
            code, text = check
            return ResultStatus(text, code)
        resimulated = self.independent_check()
        if resimulated is not None and not resimulated.passed:
            return ResultStatus(f"Check_Failed ({resimulated.failure})", Status.CHECK_FAILED)
        return ResultStatus(solves[-1].status.status, Status.SUCCESS)

    @property
    def success(self) -> bool:
        """True when every step that ran was solved and every check passed."""
        return self.status.code is Status.SUCCESS

    @property
    def certified(self) -> bool | None:
        """:attr:`Refinement.certified <crane_ocp.structure.Refinement.certified>` and, when
        it ran, the independent global check; ``None`` when no refinement ran."""
        refinement = self._refinement()
        if refinement is None:
            return None
        check = self._global_check()
        return refinement.certified and (check is None or bool(check["passed"]))

    @property
    def outcome(self) -> Status:
        """:attr:`status`'s code, :attr:`Status.NOT_CERTIFIED` for a successful result whose
        refinement fails its certificate."""
        code = self.status.code
        if code is Status.SUCCESS and self.certified is False:
            return Status.NOT_CERTIFIED
        return code

    def _status_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"success": self.success, "status": str(self.status),
                               "certified": self.certified}
        check = self.independent_check()
        if check is not None:
            out["check"] = check.as_dict()
            out["max_sway_deg"] = math.degrees(check.max_sway_rad)
            out["model_validity"] = model_validity(check.max_sway_rad,
                                                   self._nonlinear_residual())
        if self._global_check() is not None:
            out["global_check"] = self._global_check()
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: ``success``, ``status`` (a string), ``certified`` and the
        problem's own entries."""
        return {**self._status_dict(), **self._payload()}


class PosedResult(Result):
    """A :class:`Result` of a move the pipeline posed (``crane_ocp.problems.pipeline.Pose``:
    a measured start, a sway limit), read off the problem of its grid solution, which the
    subclass gives by ``_grid_solution()``."""

    def _grid_solution(self) -> Solution:
        """The grid solution, whose problem is the posed move."""
        raise NotImplementedError

    @property
    def initial_state(self) -> dict[str, float]:
        """The state the move starts from, by model state name (SI units; 0 where the
        problem leaves a state free at the start)."""
        problem = self._grid_solution().problem
        return {name: float(problem.initial_state.get(name, 0.0))
                for name in problem.model.state_names}

    @property
    def at_rest(self) -> bool:
        """The move starts at rest: every speed, angle and rate of :attr:`initial_state` is 0
        (a position is where the move starts, not a motion)."""
        return all(value == 0.0 for name, value in self.initial_state.items()
                   if not _is_position(name))

    @property
    def sway_limit(self) -> float | None:
        """The sway limit (rad) the move was posed with: the bound ``|angle| <= b`` on the
        model's angle states (``crane_ocp.problems.pipeline.Pose``), ``None`` without one."""
        problem = self._grid_solution().problem
        limits = [hi for name, (lo, hi) in problem.stages[0].state_bounds.items()
                  if name.endswith("_angle") and math.isfinite(hi) and lo == -hi]
        return min(limits) if limits else None

    def pose_entries(self) -> dict[str, Any]:
        """``initial_state`` (each state under its name with its unit's suffix,
        ``"speed_m_s"``) and ``sway_limit_deg`` (``None`` without a limit), JSON-ready."""
        model = self._grid_solution().problem.model
        limit = self.sway_limit
        return {"initial_state": state_entries(model, self.initial_state),
                "sway_limit_deg": None if limit is None else math.degrees(limit)}


class RefinedResult(PosedResult):
    """A :class:`Result` of a grid solve and an optional refinement.

    The subclass (a dataclass) has the fields ``grid`` (:class:`~crane_ocp.solution.Solution`)
    and ``refinement`` (:class:`~crane_ocp.structure.Refinement` or ``None``; run only after
    a successful grid solve).
    """

    grid: Solution
    refinement: Refinement | None

    def _grid_solution(self) -> Solution:
        return self.grid

    def _solves(self) -> Sequence[Solution]:
        if self.refinement is None:
            return (self.grid,)
        return (self.grid, self.refinement.solution)

    def _refinement(self) -> Refinement | None:
        return self.refinement

    @property
    def refined(self) -> bool:
        """True when the refinement ran and IPOPT solved it."""
        return self.refinement is not None and self.refinement.success

    @property
    def solution(self) -> Solution:
        """The refined solution when available, else the grid solution."""
        return self.refinement.solution if self.refined else self.grid  # type: ignore[union-attr]

    @property
    def structure(self) -> Structure | None:
        """Refined arcs without empty ones, or ``None`` when not refined."""
        return self.refinement.structure.nonempty() if self.refined else None  # type: ignore

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times (s) at which the refined input changes arc (:attr:`structure`'s
        boundaries), else ``()``."""
        structure = self.structure
        return () if structure is None else structure.boundaries

    @property
    def sequence(self) -> str:
        """Arc labels of :attr:`structure`, ``*`` after a state-constrained arc (``0*``: a
        cruise on the speed limit), else ``""``."""
        structure = self.structure
        return "" if structure is None else structure.marked_sequence()

    @property
    def final_time(self) -> float:
        """Duration (s) of :attr:`solution`."""
        return self.solution.final_time

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: ``success``, ``status``, ``certified``, the problem's own
        entries and :meth:`~PosedResult.pose_entries`."""
        return {**super().as_dict(), **self.pose_entries()}


def _is_position(name: str) -> bool:
    return name == "position" or name.endswith("_position") or name == "rope_length"


def state_entries(model: Model, state: Mapping[str, float]) -> dict[str, float]:
    """The JSON entries of a state: every state of ``model`` under its name with its unit's
    suffix (``"speed_m_s"``), 0 where ``state`` leaves it out.

    Parameters
    ----------
    model : Model
        The model whose states are named.
    state : mapping of str to float
        Values by state name (SI units).
    """
    return {f"{name}_{unit_suffix(model.unit(name))}": float(state.get(name, 0.0))
            for name in model.state_names}


def unit_suffix(unit: str) -> str:
    """The JSON key suffix of an SI unit: ``"m/s"`` -> ``"m_s"``, ``"m/s^2"`` -> ``"m_s2"``.

    Parameters
    ----------
    unit : str
        An SI unit as the models write it.
    """
    return unit.replace("/", "_").replace("^", "").replace(" ", "")
