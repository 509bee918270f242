"""Benchmark section: IPOPT against Fatrop on every NLP crane_ocp solves.

Every workflow (the acceleration problem in both modes, the transfer, the hoisting transfer,
the 3D crane variants, the double pendulum, each with its structure refinement where it has
one, and the container crane of ``bench_engine`` by both methods) runs once with the default
options, and every NLP it solves is recorded with its method, options and initial guess
(a probe around :meth:`TranscribedProblem.solve`). Each recorded NLP is then built twice,
``SolverOptions(solver="ipopt")`` and ``SolverOptions(solver="fatrop")`` with everything else
unchanged, and solved repeatedly from the same start: median solve time, iterations, success,
whether Fatrop needed the IPOPT fallback, and the difference of the optima.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

from bench_engine import container_crane_problem

from crane_ocp.problems.acceleration import AccelerationSolver
from crane_ocp.problems.crane3d import VARIANTS, Crane3DSolver, crane3d_spec
from crane_ocp.problems.double_pendulum import DoublePendulumSpec, solve_double_pendulum
from crane_ocp.problems.hoisting import solve_hoisting_transfer
from crane_ocp.problems.transfer import solve_transfer
from crane_ocp.solution import Solution
from crane_ocp.transcription import (
    RK4,
    DirectCollocation,
    MultipleShooting,
    SolverOptions,
    TranscribedProblem,
    build,
)

#: Most NLPs recorded per workflow (the first ones solved: grid, then refinement).
PER_WORKFLOW = 4


@dataclass
class Row:
    workflow: str
    nlp: str
    method: str
    ipopt_iterations: int
    fatrop_iterations: int
    ipopt_solve_ms: float
    fatrop_solve_ms: float
    ratio_fatrop_over_ipopt: float
    objective_rel_diff: float
    ipopt_success: bool
    fatrop_success: bool
    fatrop_fell_back: bool
    ipopt_build_s: float
    fatrop_build_s: float


@dataclass
class Recorded:
    workflow: str
    label: str
    transcribed: TranscribedProblem
    kwargs: dict[str, Any]


@contextmanager
def recording(workflow: str, calls: list[Recorded]) -> Iterator[None]:
    """Record every :meth:`TranscribedProblem.solve` call made inside the block."""
    original = TranscribedProblem.solve
    count = [0]

    def probe(self: TranscribedProblem, **kwargs: Any) -> Solution:
        solution = original(self, **kwargs)
        count[0] += 1
        if sum(c.workflow == workflow for c in calls) < PER_WORKFLOW:
            stages = len(self.problem.stages)
            label = f"#{count[0]} S={stages} K={self.layout.n_intervals}"
            calls.append(Recorded(workflow, label, self, dict(kwargs)))
        return solution

    TranscribedProblem.solve = probe  # type: ignore[method-assign]
    try:
        yield
    finally:
        TranscribedProblem.solve = original  # type: ignore[method-assign]


def workflows(quick: bool) -> list[tuple[str, Callable[[], Any]]]:
    out: list[tuple[str, Callable[[], Any]]] = []
    for mode in ("bang-bang", "bang-off-bang"):
        out.append((f"acceleration {mode} N=100",
                    lambda m=mode: AccelerationSolver(mode=m, intervals=100).solve(
                        rope_length=20.0, max_speed=3.0, max_acceleration=1.0)))
    out.append(("transfer 50 m, l=20 m", lambda: solve_transfer(
        distance=50.0, rope_length=20.0, max_speed=3.0, max_acceleration=1.0,
        baselines=False)))
    out.append(("hoisting transfer", lambda: solve_hoisting_transfer(
        distance=50.0, initial_rope_length=20.0, final_rope_length=7.0, max_speed=3.0,
        max_acceleration=1.0, max_hoist_speed=1.0, max_hoist_acceleration=0.5,
        baselines=False)))
    spec3d = crane3d_spec(start=(0.0, 0.0, 20.0), target=(20.0, 10.0, 12.0), voltage_limits=10.0)
    for variant in VARIANTS:
        out.append((f"crane3d {variant}",
                    lambda v=variant: Crane3DSolver(intervals=100).minimum_time(spec3d, v)))
    out.append(("double pendulum", lambda: solve_double_pendulum(DoublePendulumSpec(
        distance=30.0, rope_length=10.0, rigging_length=5.0, mass_ratio=4.0, max_speed=2.0,
        max_acceleration=1.0))))
    for label, method in (("shooting-rk4", MultipleShooting(RK4())),
                          ("radau-3-poly", DirectCollocation(3, inputs="polynomial"))):
        out.append((f"container crane {label}",
                    lambda m=method: build(container_crane_problem(100), m).solve()))
    return out


def _options(options: SolverOptions, solver: str) -> SolverOptions:
    """The same options for ``solver`` (IPOPT's ``mu_init`` carried over to Fatrop)."""
    fatrop_extra = dict(options.fatrop_extra)
    if solver == "fatrop" and "mu_init" in options.extra:
        fatrop_extra.setdefault("mu_init", options.extra["mu_init"])
    return replace(options, solver=solver, fatrop_extra=fatrop_extra)


def compare(call: Recorded, repeats: int) -> Row:
    """Both solvers on one recorded NLP; their solves alternate, so that both see the same
    load of the (shared) machine."""
    tp = call.transcribed
    built, build_s = {}, {}
    for solver in ("ipopt", "fatrop"):
        start = time.perf_counter()
        built[solver] = build(tp.problem, tp.method, options=_options(tp.options, solver))
        build_s[solver] = time.perf_counter() - start
    times: dict[str, list[float]] = {"ipopt": [], "fatrop": []}
    last: dict[str, Solution] = {}
    for _ in range(repeats):
        for solver in ("ipopt", "fatrop"):
            last[solver] = built[solver].solve(**call.kwargs)
            times[solver].append(last[solver].solve_time)
    t_i, t_f = statistics.median(times["ipopt"]), statistics.median(times["fatrop"])
    s_i, s_f = last["ipopt"], last["fatrop"]
    b_i, b_f = build_s["ipopt"], build_s["fatrop"]
    scale = max(abs(s_i.objective), 1e-300)
    fell_back = "IPOPT fallback" in s_f.status.message
    return Row(call.workflow, call.label, tp.method.name, s_i.iterations, s_f.iterations,
               round(1e3 * t_i, 2), round(1e3 * t_f, 2), round(t_f / t_i, 3),
               float(f"{abs(s_f.objective - s_i.objective) / scale:.2e}"),
               s_i.success, s_f.success and not fell_back, fell_back, round(b_i, 2),
               round(b_f, 2))


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    """Run the section; returns rows and summary figures."""
    repeats = 3 if quick else 7
    calls: list[Recorded] = []
    for name, workflow in workflows(quick):
        progress(f"solvers: recording {name}")
        with recording(name, calls):
            workflow()
    rows = []
    for call in calls:
        progress(f"solvers: {call.workflow} {call.label}")
        try:
            rows.append(compare(call, repeats))
        except RuntimeError as error:  # Fatrop's structure detection refused the NLP
            progress(f"solvers: {call.workflow} {call.label}: {str(error).splitlines()[-1]}")
            rows.append(Row(call.workflow, call.label, call.transcribed.method.name, -1, -1,
                            math.nan, math.nan, math.nan, math.nan, False, False, False,
                            math.nan, math.nan))
    both = [r for r in rows if r.ipopt_success and r.fatrop_success]
    ratios = [r.ratio_fatrop_over_ipopt for r in both]
    summary = {
        "nlps": len(rows),
        "both_succeeded": len(both),
        "fatrop_fell_back": sum(r.fatrop_fell_back for r in rows),
        "same_optimum_1e-8": sum(r.objective_rel_diff <= 1e-8 for r in both),
        "median_ratio_fatrop_over_ipopt": round(statistics.median(ratios), 3) if ratios
        else None,
        "fatrop_faster": sum(r < 1.0 for r in ratios),
    }
    print(table(rows))
    return {"rows": rows, "summary": summary}


def table(rows: list[Row]) -> str:
    """The IPOPT-against-Fatrop table as plain text (printed by :func:`run`)."""
    head = (f"{'workflow':32} {'NLP':16} {'it IP':>5} {'it FA':>5} {'IPOPT ms':>9} "
            f"{'Fatrop ms':>9} {'FA/IP':>6} {'rel dJ':>8}  ok IP/FA  fallback  build s IP/FA")
    lines = ["IPOPT against Fatrop (median solve times, same start, same options)", head]
    for r in rows:
        lines.append(f"{r.workflow:32} {r.nlp:16} {r.ipopt_iterations:5d} "
                     f"{r.fatrop_iterations:5d} {r.ipopt_solve_ms:9.1f} {r.fatrop_solve_ms:9.1f} "
                     f"{r.ratio_fatrop_over_ipopt:6.2f} {r.objective_rel_diff:8.1e}  "
                     f"{str(r.ipopt_success):5}/{str(r.fatrop_success):5} "
                     f"{str(r.fatrop_fell_back):9} {r.ipopt_build_s:.2f}/{r.fatrop_build_s:.2f}")
    return "\n".join(lines)


def headline(result: dict[str, Any]) -> str:
    """The IPOPT-against-Fatrop table and its summary, for the benchmark's headline."""
    return table(result["rows"]) + "\nsummary: " + ", ".join(
        f"{k} {v}" for k, v in result["summary"].items())
