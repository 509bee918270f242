"""Engine: build cost against N for every method, and a smooth literature problem.

1. Build scaling: the grid NLP of the acceleration problem (Hong et al.), the 50 m transfer
   and the three 3D crane variants (Ban et al.), built at N = 50 ... 400 by multiple shooting
   and by collocation; medians of repeated builds, and the ratio N = 400 / N = 50.
2. The container crane of Sakawa and Shindo (1982) in the form of Teo, Goh and Wong: 6
   states, 2 inputs, a fixed (scaled) horizon and a quadratic cost, J* = 0.0375195. Build and
   solve times and the relative cost error of RK4 multiple shooting (piecewise-constant
   inputs, O(h^2)) and Radau collocation of degree 3 with polynomial inputs, against the
   finest collocation solution of the same run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import casadi as ca
from timing import median_time

import crane_ocp as co
from crane_ocp.problems.acceleration import acceleration_problem
from crane_ocp.problems.crane3d import crane3d_problem, crane3d_spec
from crane_ocp.problems.transfer import transfer_problem
from crane_ocp.transcription import (
    RK4,
    DirectCollocation,
    Exact,
    Method,
    MultipleShooting,
    SolverOptions,
    build,
)

#: Reference optimum of the container crane (Teo, Goh and Wong 1991).
SAKAWA_REFERENCE = 0.0375195


@dataclasses.dataclass
class BuildRow:
    problem: str
    method: str
    N: int
    build_s: float
    ratio_to_N50: float


@dataclasses.dataclass
class SmoothRow:
    method: str
    N: int
    build_s: float
    solve_s: float
    iterations: int
    cost: float
    error_vs_finest: float
    error_vs_literature: float


def container_crane_problem(intervals: int) -> co.Problem:
    """Sakawa and Shindo's container crane, time scaled to [0, 1] (9 s), as in Teo et al."""

    def f(x: Any, u: Any, p: Any) -> list[Any]:
        return [9 * x[3], 9 * x[4], 9 * x[5], 9 * (u[0] + 17.2656 * x[2]), 9 * u[1],
                -(9 / x[1]) * (u[0] + 27.0756 * x[2] + 2 * x[4] * x[5])]

    model = co.custom_model(
        "container_crane",
        [("x1", "m", "trolley position"), ("x2", "m", "rope length"),
         ("x3", "rad", "sway angle"), ("x4", "m/s", "trolley speed / 9"),
         ("x5", "m/s", "rope speed / 9"), ("x6", "rad/s", "sway rate / 9")],
        [("u1", "-", "trolley drive"), ("u2", "-", "hoist drive")], f)
    x, u = model.x, model.u
    cost = co.Lagrange(4.5 * (x[2] ** 2 + x[5] ** 2 + 0.01 * (u[0] ** 2 + u[1] ** 2)))
    names = model.state_names
    return co.Problem(
        model,
        [co.Stage(1.0, intervals, input_bounds={"u1": (-2.83374, 2.83374),
                                                "u2": (-0.80865, 0.71265)},
                  state_bounds={"x4": (-2.5, 2.5), "x5": (-1.0, 1.0)})],
        initial_state=dict(zip(names, [0.0, 22.0, 0.0, 0.0, -1.0, 0.0], strict=True)),
        final_state=dict(zip(names, [10.0, 14.0, 0.0, 2.5, 0.0, 0.0], strict=True)),
        cost=cost)


def _builders(quick: bool) -> list[tuple[str, str, Callable[[int], co.Problem], Method]]:
    spec = crane3d_spec(start=(0, 0, 20), target=(20, 10, 12))
    out: list[tuple[str, str, Callable[[int], co.Problem], Method]] = [
        ("acceleration", "shooting-exact",
         lambda n: acceleration_problem(rope_length=20, max_speed=3, max_acceleration=1,
                                        intervals=n), MultipleShooting(Exact())),
        ("acceleration", "radau-3",
         lambda n: acceleration_problem(rope_length=20, max_speed=3, max_acceleration=1,
                                        intervals=n), DirectCollocation(3)),
        ("transfer-50m", "shooting-exact",
         lambda n: transfer_problem(distance=50, rope_length=20, max_speed=3,
                                    max_acceleration=1, intervals=n),
         MultipleShooting(Exact())),
    ]
    variants = ("unconstrained",) if quick else ("unconstrained", "lyapunov-braking",
                                                 "lyapunov-consistent")
    for variant in variants:
        out.append((f"crane3d-{variant}", "shooting-rk4",
                    lambda n, v=variant: crane3d_problem(spec, variant=v, intervals=n),
                    MultipleShooting(RK4())))
    out.append(("container-crane", "shooting-rk4", container_crane_problem,
                MultipleShooting(RK4())))
    out.append(("container-crane", "radau-3-poly", container_crane_problem,
                DirectCollocation(3, inputs="polynomial")))
    return out


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    sizes = (50, 400) if quick else (50, 100, 200, 400)
    repeats = 3 if quick else 5
    rows: list[Any] = []
    for name, label, make, method in _builders(quick):
        base = None
        for n in sizes:
            problem = make(n)
            seconds, _ = median_time(lambda p=problem, m=method: build(p, m), repeats)
            base = seconds if base is None else base
            rows.append(BuildRow(name, label, n, seconds, seconds / base))
        progress(f"build scaling {name} ({label}): {rows[-1].ratio_to_N50:.2f}x at N = "
                 f"{sizes[-1]}")
    smooth = run_smooth(quick, progress)
    by_key = {(r.problem, r.method, r.N): r for r in rows}
    targets = {
        "build_ratio_400_over_50": {f"{p}/{m}": round(by_key[(p, m, 400)].ratio_to_N50, 2)
                                    for p, m, _, _ in _builders(quick)},
        "container_crane_N400_build_s": {m: round(by_key[("container-crane", m, 400)].build_s,
                                                  3)
                                         for m in ("shooting-rk4", "radau-3-poly")},
    }
    if (("crane3d-unconstrained", "shooting-rk4", 100)) in by_key:
        targets["crane3d_N100_build_s"] = {
            p: round(by_key[(p, "shooting-rk4", 100)].build_s, 3)
            for p, _, _, _ in _builders(quick) if p.startswith("crane3d")}
    return {"rows": rows, "smooth": [dataclasses.asdict(r) for r in smooth],
            "targets": targets, "casadi": ca.__version__}


def run_smooth(quick: bool, progress: Callable[[str], None]) -> list[SmoothRow]:
    """The container crane by both methods; errors against the finest collocation run."""
    options = SolverOptions(tolerance=1e-12, constraint_tolerance=1e-12)
    sizes = (25, 50, 100) if quick else (25, 50, 100, 200, 400)
    methods = [("shooting-rk4", MultipleShooting(RK4())),
               ("radau-3-poly", DirectCollocation(3, inputs="polynomial"))]
    results = []
    for label, method in methods:
        for n in sizes:
            build_s, transcribed = median_time(
                lambda n=n, m=method: build(container_crane_problem(n), m, options=options), 1)
            solution = transcribed.solve()
            if not solution.success:
                progress(f"container crane {label} N = {n}: {solution.status}")
            results.append((label, n, build_s, solution))
    finest = results[-1][3].objective
    rows = [SmoothRow(label, n, build_s, s.solve_time, s.iterations, s.objective,
                      abs(s.objective - finest) / finest,
                      abs(s.objective - SAKAWA_REFERENCE) / SAKAWA_REFERENCE)
            for label, n, build_s, s in results]
    for row in rows:
        progress(f"container crane {row.method} N = {row.N}: J = {row.cost:.9f}, error "
                 f"{row.error_vs_finest:.1e}, build {row.build_s:.3f} s")
    return rows
