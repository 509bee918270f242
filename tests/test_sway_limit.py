"""A sway limit during the move: a state bound of order 2 in the structure refinement.

The 35 m transfer on a 12 m rope (2.5 m/s, 0.8 m/s^2) swings 9.2 degrees mid-move at its
optimum. The linear pendulum's ``sway_angle`` has rate ``sway_rate``, whose rate
``-(g/l) phi - u/l`` holds the input: a bound ``|phi| <= b`` is of order 2. On a boundary arc
``u = -g phi``, which exceeds 0.8 m/s^2 above atan(0.8 / g) = 4.66 degrees: at 5 degrees the
optimum touches the limit at isolated instants (touch points), at 3 degrees it rides it on
boundary arcs. Each answer is checked against a switching-time optimum written here (numpy
sin/cos propagation of the arcs, Newton's method on the boundary and touch conditions, the
remaining switching times minimised by Newton's method on finite differences), which uses
neither IPOPT nor the package.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from crane_ocp.problem import Problem
from crane_ocp.problems import pipeline
from crane_ocp.problems.transfer import TransferSpec
from crane_ocp.problems.transfer.constant_rope import TransferFamily
from crane_ocp.structure import detect_structure
from crane_ocp.structure.detection import dense_states, held_on_bound, rate_state

G = 9.81
SPEC = TransferSpec(35.0, 12.0, 2.5, 0.8)
INTERVALS = 150


class SwayLimited(TransferFamily):
    """The constant-rope transfer with ``|sway_angle| <= limit`` (rad) on its stage."""

    def __init__(self, limit: float | None) -> None:
        super().__init__(baselines=False, nonlinear=False)
        self.limit = limit

    def formulate(self, spec: TransferSpec, intervals: int) -> Problem:
        problem = super().formulate(spec, intervals)
        if self.limit is None:
            return problem
        stage = problem.stages[0]
        bounds = {**stage.state_bounds, "sway_angle": (-self.limit, self.limit)}
        return problem.with_(stages=[stage.with_(state_bounds=bounds)])


def _solve(spec: TransferSpec, degrees: float | None):
    limit = None if degrees is None else math.radians(degrees)
    return pipeline.solve(SwayLimited(limit), spec, intervals=INTERVALS, global_check=False)


def _largest_sway_deg(result) -> float:
    """Largest |sway| (deg) of the exact re-simulation, 64 points per interval."""
    _, states = dense_states(result.solution, 64)
    return math.degrees(float(np.max(np.abs(states[2]))))


@pytest.fixture(scope="module")
def results() -> dict:
    return {degrees: _solve(SPEC, degrees) for degrees in (None, 12.0, 5.0, 3.0)}


# ------------------------------------------------------------ independent switching times
def _arc(x: np.ndarray, u: float, h: float, rope: float) -> np.ndarray:
    """[position, speed, phi, phi'] after ``h`` s at acceleration ``u`` (sin/cos)."""
    w = math.sqrt(G / rope)
    p, v, phi, rate = x
    c, s = math.cos(w * h), math.sin(w * h)
    rest = -u / G
    return np.array([p + v * h + u * h * h / 2, v + u * h, rest + (phi - rest) * c + rate / w * s,
                     -(phi - rest) * w * s + rate * c])


def _newton(residual: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> np.ndarray:
    for _ in range(60):
        r = residual(x)
        if np.max(np.abs(r)) < 1e-15:
            break
        jac = np.empty((r.size, x.size))
        for j in range(x.size):
            e = np.zeros(x.size)
            e[j] = 1e-6
            jac[:, j] = (residual(x + e) - residual(x - e)) / 2e-6
        x = x - np.linalg.solve(jac, r)
    assert np.max(np.abs(residual(x))) < 1e-12
    return x


def _minimised(time: Callable[[np.ndarray], float], free: Sequence[float]) -> float:
    """min ``time`` over ``free`` by Newton's method on central differences."""
    x, e = np.array(free, float), 1e-4
    n = x.size
    for _ in range(30):
        grad, hess = np.empty(n), np.empty((n, n))
        for i in range(n):
            di = np.eye(n)[i] * e
            grad[i] = (time(x + di) - time(x - di)) / (2 * e)
            for j in range(n):
                dj = np.eye(n)[j] * e
                hess[i, j] = (time(x + di + dj) - time(x + di - dj) - time(x - di + dj)
                              + time(x - di - dj)) / (4 * e * e)
        step = np.linalg.solve(hess, grad)
        x = x - step
        if np.max(np.abs(step)) < 1e-9:
            break
    return time(x)


def _half(spec: TransferSpec, arcs: Sequence[tuple[str, float]], held: int, b: float
          ) -> tuple[np.ndarray, np.ndarray, float]:
    """The first half of a symmetric transfer (``phi(T - t) = -phi(t)``): residuals of the
    conditions ``phi = -b, phi' = 0`` at the end of arc ``held`` (a touch point or the entry of
    a boundary arc), the speed limit at the start of every cruise (label ``"c"``) but after
    a pair ``- =`` (the ``=`` arc accelerates as long as the ``-`` arc before it braked),
    ``phi = 0`` and half the distance at the end; the states and the half's duration."""
    a, v = spec.max_acceleration, spec.max_speed
    level = {"+": a, "=": a, "-": -a, "c": 0.0, "B": G * b}
    x, residuals, total = np.zeros(4), [], 0.0
    for k, (label, h) in enumerate(arcs):
        if label == "c" and (k == 0 or arcs[k - 1][0] != "="):  # (after "- =": implied)
            residuals.append(x[1] / v - 1)
        x = _arc(x, level[label], h, spec.rope_length)
        total += h
        if k == held:
            residuals += [x[2] / b + 1, x[3] / b]
    residuals += [x[2] / b, x[0] / (spec.distance / 2) - 1]
    return np.array(residuals), x, total


def independent_time(spec: TransferSpec, labels: str, guess: Sequence[float], held: int,
                     free: Sequence[int], b: float) -> float:
    """The optimum (s) of the symmetric transfer whose first half has the arcs ``labels``
    (``+ - c B``; ``B`` at the input that holds ``phi = -b``, ``c`` a cruise; a pair ``-+``
    written ``-`` and ``+`` with equal durations is imposed where ``labels`` has ``=``),
    durations ``guess`` (s): the durations at the indices ``free`` minimised, the others
    solved from the conditions of :func:`_half`."""
    pairs = [k for k, c in enumerate(labels) if c == "="]
    names = labels
    solved = [k for k in range(len(names)) if k not in free and k not in pairs]
    state = {"x": np.array([guess[k] for k in solved], float)}

    def durations(fixed: np.ndarray, unknown: np.ndarray) -> list[tuple[str, float]]:
        d = np.zeros(len(names))
        d[list(free)], d[solved] = fixed, unknown
        for k in pairs:
            d[k] = d[k - 1]
        return list(zip(names, d, strict=True))

    def time(fixed: np.ndarray) -> float:
        state["x"] = _newton(lambda y: _half(spec, durations(fixed, y), held, b)[0],
                             state["x"])
        return 2 * _half(spec, durations(fixed, state["x"]), held, b)[2]

    return _minimised(time, [guess[k] for k in free])


# ------------------------------------------------------------------------------ the tests
def test_sway_is_a_bound_of_order_two() -> None:
    model = SwayLimited(None).formulate(SPEC, INTERVALS).model
    assert rate_state(model, "sway_angle") == "sway_rate"
    assert rate_state(model, "speed") is None  # speed' = u: order 1
    assert held_on_bound(model, "sway_angle", 0.1) == (("sway_angle", 0.1), ("sway_rate", 0.0))
    assert held_on_bound(model, "speed", 2.5) == (("speed", 2.5),)


def test_limit_above_the_free_sway_leaves_the_answer(results: dict) -> None:
    free, limited = results[None], results[12.0]
    assert free.certified and limited.certified
    assert 9.2 < _largest_sway_deg(free) < 9.3
    assert abs(limited.solution.final_time - free.solution.final_time) <= 1e-9
    assert limited.refinement.structure.sequence == free.refinement.structure.sequence


@pytest.mark.parametrize("degrees", [5.0, 3.0])
def test_limited_answer_is_certified_within_the_limit(results: dict, degrees: float) -> None:
    result = results[degrees]
    assert result.certified, result.refinement.certificate.failures()
    certificate = result.refinement.certificate
    assert certificate.state_violation <= 1e-10
    assert certificate.multiplier_sign_violation <= 1e-6
    largest = _largest_sway_deg(result)
    assert largest <= degrees + 1e-6
    assert largest >= degrees - 1e-6  # the limit binds


def test_time_grows_as_the_limit_tightens(results: dict) -> None:
    times = [results[d].solution.final_time for d in (None, 5.0, 3.0)]
    assert times[0] < times[1] - 0.5 < times[2] - 1.0


def test_touch_points_at_five_degrees(results: dict) -> None:
    result = results[5.0]
    b = math.radians(5.0)
    touches = [a for a in result.refinement.structure.arcs if a.duration <= 1e-9
               and a.held_states and a.held_states[0][0] == "sway_angle"]
    assert [a.held_states[0][1] for a in touches] == [-b, b]
    # Touch points lie inside bang arcs of the grid's structure; the limit is not held.
    assert all(a.duration <= 1e-9 or not a.held_states or a.held_states[0][0] != "sway_angle"
               for a in result.refinement.structure.arcs)
    # The costate jumps at the touch points hold the sway back (the certificate's sign check
    # sums the multipliers of the instant): a lower bound's jump is negative.
    solution = result.refinement.solution
    first = np.concatenate([[0], np.cumsum(solution.intervals)])
    index = [i for i, a in enumerate(result.refinement.structure.arcs) if a in touches]
    jumps = [float(np.sum(solution.state_multipliers[2, first[i]:first[i + 1] + 1]))
             for i in index]
    assert jumps[0] < 0 < jumps[1]


def test_five_degrees_matches_the_independent_optimum(results: dict) -> None:
    # + - + (touch at -b) + cruise - + cruise to the middle: free the first switch and the
    # first cruise.
    reference = independent_time(SPEC, "+-++c-=c", [1.5, 0.52, 0.95, 1.19, 1.25, 0.33, 0.33,
                                                    3.1], held=2, free=[0, 4],
                                 b=math.radians(5.0))
    assert abs(results[5.0].solution.final_time - reference) <= 1e-8


def test_three_degrees_matches_the_independent_optimum(results: dict) -> None:
    # + - (entry at -b) boundary arc, cruise from the speed limit, - + cruise to the middle.
    reference = independent_time(SPEC, "+-Bc-=c", [1.06, 0.58, 4.1, 0.28, 0.71, 0.71, 2.76],
                                 held=1, free=[3], b=math.radians(3.0))
    assert abs(results[3.0].solution.final_time - reference) <= 1e-8
    arcs = results[3.0].refinement.structure.nonempty().arcs
    assert any(a.held_states and a.held_states[0][0] == "sway_angle" for a in arcs)


def test_detection_finds_touch_points_on_the_grid(results: dict) -> None:
    grid = results[5.0].grid
    structure = detect_structure(grid)
    touches = [a for a in structure.arcs if a.duration == 0.0 and a.held_states]
    assert len(touches) == 2
    assert detect_structure(grid, touches=False).arcs != structure.arcs


@pytest.mark.parametrize("seed", [2, 3])
def test_random_touching_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    spec = TransferSpec(float(rng.uniform(25.0, 45.0)), float(rng.uniform(8.0, 16.0)),
                        float(rng.uniform(2.0, 3.0)), float(rng.uniform(0.6, 0.9)))
    free = _solve(spec, None)
    largest = _largest_sway_deg(free)
    degrees = float(rng.uniform(0.55, 0.9)) * largest
    limited = _solve(spec, degrees)
    assert free.certified
    assert limited.certified, limited.refinement.certificate.failures()
    assert degrees - 1e-6 <= _largest_sway_deg(limited) <= degrees + 1e-6
    assert limited.solution.final_time > free.solution.final_time
