"""The minimum-principle certificate on the whole horizon (issue 9, item 2).

References are independent of the NLP: the dense costates are integrated backward from every
interval's end by two propagators written apart (matrix exponential and CVODES), and the
optimum of the 50 m transfer, 20.252228910 s, is the one the LP bisection of
``crane_ocp.global_check`` confirms (tests/test_transfer.py, tests/test_trust.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crane_ocp.adjoint import dense_costates, expm, propagate_exact
from crane_ocp.problems.acceleration import AccelerationSolver
from crane_ocp.problems.transfer import solve_transfer
from crane_ocp.structure import Structure, certify, refine

#: The certified optimum of l = 20 m, D = 50 m, 3 m/s, 1 m/s^2 (s).
TRANSFER_TIME = 20.252228910


@pytest.fixture(scope="module")
def transfer():
    return solve_transfer(rope_length=20.0, distance=50.0, max_speed=3.0, max_acceleration=1.0)


@pytest.fixture(scope="module", params=["bang-bang", "bang-off-bang"])
def acceleration(request):
    return AccelerationSolver(mode=request.param, intervals=100).solve(
        rope_length=20.0, max_speed=3.0, max_acceleration=1.0)


def test_expm_against_rotation():
    # exp([[0, w], [-w, 0]] t) is a rotation by w t: cos and sin, to rounding.
    w, t = 0.7, 37.0
    e = expm(np.array([[0.0, w], [-w, 0.0]]) * t)
    c, s = np.cos(w * t), np.sin(w * t)
    assert np.max(np.abs(e - np.array([[c, s], [-s, c]]))) < 1e-13


def test_exact_propagation_reaches_the_nodes(transfer):
    solution = transfer.refinement.solution
    nodes = propagate_exact(solution)
    assert nodes is not None
    # The NLP's nodes (exact propagation in SX) and the numpy exponential agree.
    assert np.max(np.abs(nodes - solution.states)) < 1e-10


def test_two_adjoint_propagators_agree(transfer):
    solution = transfer.refinement.solution
    exact = dense_costates(solution, 4, propagator="exact")
    xs, ls = exact.states, exact.costates
    cvodes = dense_costates(solution, 4, propagator="cvodes")
    xc, lc = cvodes.states, cvodes.costates
    scale = np.max(np.abs(solution.costates))
    assert np.max(np.abs(xs - xc)) < 1e-8
    assert np.max(np.abs(ls - lc)) / scale < 1e-9


def test_certified_optima_pass_every_dense_check(acceleration, transfer):
    for refinement in (acceleration.refinement, transfer.refinement):
        c = refinement.certificate
        assert refinement.certified and c.dense_points == 8
        # Exact propagation on both sides: rounding level, far below the 1e-6 tolerance.
        assert c.adjoint_residual < 1e-10
        assert c.sign_violation < 1e-10 and c.hamiltonian_spread < 1e-10
        assert c.multiplier_sign_violation == 0.0
    # The cruise arcs of the transfer are held by positive multipliers (an upper bound).
    solution, structure = transfer.refinement.solution, transfer.refinement.structure
    first = np.concatenate([[0], np.cumsum(solution.intervals)])
    speed = solution.model.state_index("speed")
    held = [solution.state_multipliers[speed, first[s]:first[s + 1] + 1]
            for s, arc in enumerate(structure.arcs) if arc.held_states and arc.duration > 0]
    assert len(held) == 3 and all(np.all(m > 0) for m in held)


def test_costates_that_do_not_solve_the_adjoint_equation_fail(transfer):
    solution, structure = transfer.refinement.solution, transfer.refinement.structure
    parent = transfer.refinement.grid.problem
    costates = np.array(solution.costates)
    costates[:, 5] *= 1.01
    broken = dataclasses.replace(solution, costates=costates)
    c = certify(broken, structure, parent=parent)
    assert c.adjoint_residual > 1e-4 and not c.passed()
    # Scaled costates still solve the (linear) adjoint equation, but H = 1 + lambda^T f != 0.
    scaled = dataclasses.replace(solution, costates=1.0001 * solution.costates)
    c = certify(scaled, structure, parent=parent)
    assert c.hamiltonian_spread == pytest.approx(1e-4, rel=1e-6)
    assert "hamiltonian_spread" in " ".join(c.failures())


@pytest.mark.parametrize("dropped", [(3, 4, 5), (1,)])
def test_a_structure_with_missing_arcs_is_caught_and_repaired(transfer, dropped):
    detected = transfer.refinement.detected
    grid = transfer.refinement.grid
    arcs = tuple(a for i, a in enumerate(detected.arcs) if i not in dropped)
    missing = Structure(arcs, detected.input_names)
    # Without repair: a feasible, slower move whose node-wise checks all pass; only the
    # multipliers of the held speed bound give it away.
    plain = refine(grid, missing, boundary_arcs=False, repairs=0)
    assert plain.success and plain.solution.final_time > TRANSFER_TIME + 0.01
    assert not plain.certified
    assert plain.certificate.multiplier_sign_violation > 1e-4
    assert plain.certificate.sign_violation < 1e-6 and plain.certificate.terminal_error < 1e-10
    # With repair (the default): the dip is inserted where the multiplier says, and the
    # optimum is found and certified.
    repaired = refine(grid, missing, boundary_arcs=False)
    assert repaired.certified
    assert repaired.solution.final_time == pytest.approx(TRANSFER_TIME, abs=1e-8)
    assert repaired.structure.nonempty().sequence == "+ 0 - + 0 - + 0 -"


def test_dense_costates_shapes_and_ends(transfer):
    solution = transfer.refinement.solution
    dense = dense_costates(solution, 3)
    K = solution.inputs.shape[1]
    assert dense.states.shape == (solution.model.nx, K, 4)
    assert np.array_equal(dense.costates[:, :, -1], solution.costates)
    assert np.allclose(dense.times[:, 0], solution.time[:-1])
    assert np.allclose(dense.times[:, -1], solution.time[1:])


def test_a_reused_refinement_solver_stays_exact_for_much_longer_arcs():
    # The refinement solver of a structure is reused across solves; exact propagation chose
    # its squarings for the intervals it was built for. A rope 250 times longer and a weaker
    # drive (arcs about 10 times longer, both inside the closed form's validity) must still
    # give the closed form to rounding (the solver is rebuilt for them).
    from crane_ocp.problems.acceleration import analytic_switching

    solver = AccelerationSolver(mode="bang-bang", intervals=100)
    for rope, accel in ((20.0, 1.0), (5000.0, 0.1)):
        result = solver.solve(rope_length=rope, max_speed=3.0, max_acceleration=accel)
        exact = analytic_switching(rope_length=rope, max_speed=3.0, max_acceleration=accel,
                                   mode="bang-bang").final_time
        assert result.certified
        assert abs(result.refined.final_time - exact) < 1e-9 * exact
