"""The result base, the problem specs, the Structure readers and the public names."""

from __future__ import annotations

import importlib
import json
import math
import pickle
import warnings
from dataclasses import dataclass
from types import SimpleNamespace

import pytest

import crane_ocp
from crane_ocp import errors
from crane_ocp.patterns import bang_bang_angles
from crane_ocp.problems.acceleration import AccelerationSpec
from crane_ocp.problems.hoisting import HoistingTransferSpec
from crane_ocp.problems.hoisting_acceleration import HoistingAccelerationSpec
from crane_ocp.problems.transfer import TransferSpec
from crane_ocp.results import RefinedResult, Result, ResultStatus, Status
from crane_ocp.structure import Arc, Structure

G = 9.81


# ------------------------------------------------------------------------------ Status
def test_every_status_explains_itself_and_has_a_unique_code():
    codes = [s.value for s in Status]
    assert len(set(codes)) == len(codes)
    for status in Status:
        assert len(status.message) > 30 and not status.message.endswith(".")
        assert Status(status.value) is status and str(status) == status.value
    assert Status("Inaccurate_Discretisation") is Status.INACCURATE


def test_result_status_is_the_old_string():
    status = ResultStatus("Inaccurate_Discretisation (IPOPT: Solve_Succeeded; ...)",
                          Status.INACCURATE)
    assert isinstance(status, str)
    assert status.startswith("Inaccurate_Discretisation") and "IPOPT" in status
    assert status.code is Status.INACCURATE and status.message == Status.INACCURATE.message
    assert json.loads(json.dumps({"status": status})) == {"status": str(status)}
    again = pickle.loads(pickle.dumps(status))
    assert again == status and again.code is Status.INACCURATE
    assert ResultStatus("Solve_Succeeded", Status.SUCCESS) == "Solve_Succeeded"


# ------------------------------------------------------------------------ Result base
def _solve(success: bool, status: str) -> SimpleNamespace:
    # a trolley model's problem from x = 2 m at 0.5 m/s (the JSON's initial state)
    model = SimpleNamespace(state_names=("position", "speed"),
                            unit={"position": "m", "speed": "m/s"}.__getitem__)
    problem = SimpleNamespace(model=model, initial_state={"position": 2.0, "speed": 0.5},
                              stages=(SimpleNamespace(state_bounds={"speed": (-1.0, 1.0)}),))
    return SimpleNamespace(success=success, status=SimpleNamespace(status=status),
                           problem=problem)


def _refinement(success: bool, status: str, passed: bool) -> SimpleNamespace:
    return SimpleNamespace(solution=_solve(success, status), success=success,
                           certified=success and passed)


@dataclass(frozen=True)
class _Refined(RefinedResult):
    grid: object
    refinement: object | None


@dataclass(frozen=True)
class _Checked(Result):
    solve: object
    miss: bool

    def _solves(self):
        return (self.solve,)

    def _check(self):
        return (Status.INACCURATE, "Inaccurate_Discretisation (missed)") if self.miss else None

    def _payload(self):
        return {"answer": 42}


@pytest.mark.parametrize(("grid", "refinement", "code", "text", "certified", "outcome"), [
    (_solve(True, "Solve_Succeeded"), None, Status.SUCCESS, "Solve_Succeeded", None,
     Status.SUCCESS),
    (_solve(False, "Infeasible_Problem_Detected"), None, Status.SOLVER_FAILED,
     "Infeasible_Problem_Detected", None, Status.SOLVER_FAILED),
    (_solve(True, "Solve_Succeeded"), _refinement(True, "Solved_To_Acceptable_Level", True),
     Status.SUCCESS, "Solved_To_Acceptable_Level", True, Status.SUCCESS),
    (_solve(True, "Solve_Succeeded"), _refinement(True, "Solve_Succeeded", False),
     Status.SUCCESS, "Solve_Succeeded", False, Status.NOT_CERTIFIED),
    (_solve(True, "Solve_Succeeded"), _refinement(False, "Maximum_Iterations_Exceeded", True),
     Status.REFINEMENT_FAILED, "Maximum_Iterations_Exceeded", False,
     Status.REFINEMENT_FAILED)])
def test_success_status_and_certificate_come_from_the_steps(grid, refinement, code, text,
                                                            certified, outcome):
    result = _Refined(grid, refinement)
    assert result.status == text and result.status.code is code
    assert result.success is (code is Status.SUCCESS)
    assert result.certified is certified
    assert result.outcome is outcome
    assert result.as_dict() == {"success": result.success, "status": text, "certified": certified,
                                "initial_state": {"position_m": 2.0, "speed_m_s": 0.5},
                                "sway_limit_deg": None}
    assert result.initial_state == {"position": 2.0, "speed": 0.5} and not result.at_rest
    assert result.solution is (refinement.solution if refinement and refinement.success else grid)


def test_a_failed_check_fails_a_solved_result():
    good, bad = _Checked(_solve(True, "Solve_Succeeded"), False), _Checked(
        _solve(True, "Solve_Succeeded"), True)
    assert good.success and good.as_dict() == {"success": True, "status": "Solve_Succeeded",
                                               "certified": None, "answer": 42}
    assert not bad.success and bad.status.code is Status.INACCURATE
    assert bad.as_dict()["status"] == "Inaccurate_Discretisation (missed)"
    # the solver's failure comes first
    failed = _Checked(_solve(False, "Restoration_Failed"), True)
    assert failed.status == "Restoration_Failed"
    assert failed.status.code is Status.SOLVER_FAILED


# ------------------------------------------------------------------------------ specs
@pytest.mark.parametrize(("build", "parameter"), [
    (lambda: AccelerationSpec(0.0, 3.0, 1.0), "rope_length"),
    (lambda: AccelerationSpec(20.0, 3.0, math.nan), "max_acceleration"),
    (lambda: AccelerationSpec(20.0, 3.0, 1.0, mode="bang"), "mode"),
    (lambda: TransferSpec(-50.0, 20.0, 3.0, 1.0), "distance"),
    (lambda: TransferSpec(50.0, 20.0, 3.0, 1.0, gravity=0.0), "gravity"),
    (lambda: HoistingTransferSpec(50.0, 20.0, 20.0, 3.0, 1.0, 1.0, 0.5), "final_rope_length"),
    (lambda: HoistingTransferSpec(50.0, 20.0, 7.0, 3.0, 1.0, 1.0, 0.5, rope_limits=(8, 30)),
     "final_rope_length"),
    (lambda: HoistingTransferSpec(50.0, 20.0, 7.0, 3.0, 1.0, 0.0, 0.5), "max_hoist_speed"),
    (lambda: HoistingAccelerationSpec(hoist_speed=-1.0), "hoist_speed"),
    (lambda: HoistingAccelerationSpec(max_acceleration=0.2), "max_speed")])
def test_specs_reject_bad_input_naming_the_parameter(build, parameter):
    with pytest.raises(errors.CraneOCPError) as caught:
        build()
    assert caught.value.parameter == parameter


def test_specs_hold_validated_numbers():
    spec = TransferSpec(50, 20, 3, 1)
    assert isinstance(spec.distance, float) and spec.gravity == G
    # the unshaped move: D / vmax + vmax / a_max, and the period 2 pi sqrt(l / g)
    assert spec.shortest_time == pytest.approx(50 / 3 + 3)
    assert spec.period == pytest.approx(2 * math.pi * math.sqrt(20 / G))
    with pytest.raises(errors.InvalidParameterError, match="intervals"):
        TransferSpec(3000, 2, 3, 1).require_resolution(2828)
    assert TransferSpec(3000, 2, 3, 1).require_resolution(2829) == 2829
    hoist = HoistingTransferSpec(50, 20, 7, 3, 1, 1, 0.5)
    assert hoist.rope_limits == (7.0, 20.0)
    # trapezoid: 13 m at 1 m/s, 0.5 m/s^2 -> 13 / 1 + 1 / 0.5 = 15 s
    assert hoist.hoist_time == pytest.approx(15.0)
    accel = HoistingAccelerationSpec()
    assert accel.hoist_time == pytest.approx(13.0) and accel.rope_rate == -1.0
    assert AccelerationSpec(20, 3, 1).omega == pytest.approx(math.sqrt(G / 20))


# -------------------------------------------------------------------- Structure readers
def _bang_bang() -> tuple[Structure, float, float, float]:
    """Hong's bang-bang optimum at l = 20 m, vmax = 3 m/s, a_max = 1 m/s^2 as arcs."""
    xi, eta = bang_bang_angles(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
    omega = math.sqrt(G / 20.0)
    t1, t2, t3 = xi / omega, (xi + eta) / omega, (2 * xi + eta) / omega
    arcs = (Arc(0, 0.0, t1, ("upper",), (1.0,)), Arc(0, t1, t2, ("lower",), (-1.0,)),
            Arc(0, t2, t2, ("lower",), (-1.0,)),  # an empty arc, as refinement leaves them
            Arc(0, t2, t3, ("upper",), (1.0,), (("speed", 3.0),)))
    return Structure(arcs, ("acceleration",)), omega, xi, eta


def test_structure_angles_and_switches_against_the_closed_form():
    structure, omega, xi, eta = _bang_bang()
    kept = structure.without_empty()
    assert len(kept.arcs) == 3 and len(structure.arcs) == 4
    angles = kept.angles(omega)
    assert angles[0] == pytest.approx(xi, abs=1e-14)
    assert angles[1] == pytest.approx(eta, abs=1e-14)
    assert angles[2] == pytest.approx(xi, abs=1e-14)
    assert kept.switching_angles(omega) == pytest.approx((xi, eta), abs=1e-14)
    assert kept.switching_angles(omega, outer="-") is None
    assert structure.switching_angles(omega) is None  # four arcs
    assert kept.boundaries == pytest.approx((xi / omega, (xi + eta) / omega), abs=1e-14)
    assert kept.sequence == "+ - +" and kept.marked_sequence() == "+ - +*"


def test_structure_relabel():
    structure, *_ = _bang_bang()
    relabelled = structure.relabel("acceleration", {"+": "A+"}, default="~")
    assert [label for label, _, _ in relabelled] == ["A+", "~", "A+"]
    assert structure.relabel("acceleration", {"-": "down"}) == tuple(
        ("down" if sign == "-" else sign, a, b)
        for sign, a, b in structure.input_arcs("acceleration"))


# ---------------------------------------------------------------------- public names
def test_every_public_name_resolves():
    for name in crane_ocp.__all__:
        assert getattr(crane_ocp, name) is not None, name


@pytest.mark.parametrize(("name", "home"), [
    ("hoisting_acceleration", "crane_ocp.problems.hoisting_acceleration"),
    ("HoistingAccelerationResult", "crane_ocp.problems.hoisting_acceleration"),
    ("solve_hoisting_transfer", "crane_ocp.problems.hoisting"),
    ("hoisting_transfer_problem", "crane_ocp.problems.hoisting"),
    ("HoistingTransferResult", "crane_ocp.problems.hoisting"),
    ("HoistingTransferSolver", "crane_ocp.problems.hoisting")])
def test_moved_names_stay_as_deprecated_aliases(name, home):
    from crane_ocp.problems import transfer

    with pytest.warns(DeprecationWarning, match=home):
        alias = getattr(transfer, name)
    assert alias is getattr(importlib.import_module(home), name)
    with pytest.raises(AttributeError):
        transfer.no_such_name  # noqa: B018


def test_old_names_stay_where_they_were_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from crane_ocp.problems.crane3d import TERMINAL_TOLERANCE, Crane3DSpec, LinkSolver
        from crane_ocp.problems.transfer import (
            ROBUST_STATES,
            robust_pendulum,
            sensitivity_model,
            structure_sequence,
        )
    assert TERMINAL_TOLERANCE["position_m"] > 0 and Crane3DSpec and LinkSolver
    assert ROBUST_STATES and robust_pendulum().nx == 8 and callable(sensitivity_model)
    structure, *_ = _bang_bang()
    assert structure_sequence(structure.without_empty()) == "+ - +*"
