"""The memos of the structure package and the adjoint: no answer depends on what the process
solved before (issue 18).

A built refinement solver is reused only for a problem it would build identically
(:meth:`~crane_ocp.transcription.TranscribedProblem.reusable_for`): a reused solver and a new
one run the same floating-point operations from the same start, so the figures agree exactly.
Before, a solver built for a much longer move (more squarings of exact propagation) was reused
for a shorter one, and its switching times and certificate moved by a few 1e-16.
"""

from __future__ import annotations

import numpy as np

from crane_ocp.adjoint import dense_costates
from crane_ocp.memo import clear_memos, memo_sizes
from crane_ocp.problems.acceleration import AccelerationSolver
from crane_ocp.structure import Refinement, detect_structure, refine

BUILDS = "structure.refinement_builds"


def _figures(refinement: Refinement) -> tuple[float, ...]:
    c = refinement.certificate
    return (c.terminal_error, c.switching_residual, c.sign_violation, c.hamiltonian_spread,
            c.adjoint_residual, c.multiplier_sign_violation, c.singular_residual)


def _same(first: Refinement, second: Refinement) -> None:
    assert first.certified and second.certified
    assert abs(first.final_time - second.final_time) <= 1e-12
    assert np.max(np.abs(np.subtract(first.switch_times, second.switch_times))) <= 1e-12
    assert _figures(first) == _figures(second)  # the same operations: bit for bit


def test_a_refinement_does_not_depend_on_the_ones_before():
    solver = AccelerationSolver(mode="bang-bang", intervals=60)
    grids = {(rope, accel): solver.solve(rope_length=rope, max_speed=3.0, max_acceleration=accel,
                                         refine_structure=False).grid_solution
             for rope, accel in ((20.0, 1.0), (20.5, 1.0), (80.0, 0.5), (300.0, 0.3),
                                 (2000.0, 0.2))}

    def refined(key: tuple[float, float]) -> Refinement:
        grid = grids[key]
        return refine(grid, detect_structure(grid))

    clear_memos()
    alone = refined((20.0, 1.0))
    assert memo_sizes()[BUILDS] == 1
    near = refined((20.5, 1.0))  # the same structure and squarings: the solver is reused
    assert memo_sizes()[BUILDS] == 1
    for key in ((80.0, 0.5), (300.0, 0.3), (2000.0, 0.2)):  # longer arcs, more squarings
        refined(key)
    assert memo_sizes()[BUILDS] == 4
    _same(alone, refined((20.0, 1.0)))
    clear_memos()
    _same(near, refined((20.5, 1.0)))  # a reused solver gives what a new one gives


def test_dense_costates_do_not_depend_on_the_memos():
    solver = AccelerationSolver(mode="bang-bang", intervals=40)
    solution = solver.solve(rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
                            refine_structure=False).grid_solution
    clear_memos()
    cold = [dense_costates(solution, 4, propagator=p) for p in ("exact", "cvodes")]
    assert memo_sizes()["adjoint.matrices"] == 1 and memo_sizes()["adjoint.integrators"] == 1
    warm = [dense_costates(solution, 4, propagator=p) for p in ("exact", "cvodes")]
    for a, b in zip(cold, warm, strict=True):
        assert np.array_equal(a.states, b.states) and np.array_equal(a.costates, b.costates)
    # The two propagators, written apart, agree (tests/test_certificate.py for a refined one).
    scale = np.max(np.abs(solution.costates))
    assert np.max(np.abs(cold[0].costates - cold[1].costates)) / scale < 1e-9
