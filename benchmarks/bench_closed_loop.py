"""Benchmark: the closed loop's cost, measured along closed-loop runs.

On the issue's move (D = 50 m, l = 20 m +-10 %, 3 m/s, 1 m/s^2, lag 0.2 s +-25 %, 10 ms PLC
cycle, gust, 0.05 deg sensor noise, one cycle of delay), ``samples`` closed-loop runs
re-plan every 10 cycles; printed:

* ``replan_ms``: every re-plan's time inside the loop (``time.perf_counter`` around
  ``planner.plan``), median / p99 / max, split by the planner's path (``warm`` and
  ``fallback``), beside the cold full solve (the pipeline from rest, the planner's first
  plan) measured in the same run;
* the fallbacks (re-plans that could not certify a plan) by their count;
* ``cycle_us``: the simulator's wall time per PLC cycle and lane without the planner (the
  open-loop and feedback lanes of the same samples).

Run with ``python benchmarks/bench_closed_loop.py [--quick]`` (``--quick``: 2 samples).
Speed is measured here, never asserted in a test.
"""

from __future__ import annotations

import copy
import sys
import time
from typing import Any

import numpy as np

from crane_ocp.closed_loop import ClosedLoopSpec, closed_loop_plans, run_samples
from crane_ocp.planner import TransferPlanner


class _Timed:
    """A planner whose calls are timed by path."""

    def __init__(self, inner: Any, log: list[tuple[str, float]]) -> None:
        self.inner, self.log = inner, log

    def plan(self, state: Any, target: float, rope_length: float | None = None,
             **options: Any) -> Any:
        begin = time.perf_counter()
        plan = self.inner.plan(state, target, rope_length=rope_length, **options)
        self.log.append((plan.path, 1e3 * (time.perf_counter() - begin)))
        return plan


def main(quick: bool = False) -> dict[str, Any]:
    """Run and print the benchmark; return its figures.

    Parameters
    ----------
    quick : bool
        Two samples instead of ten.

    Returns
    -------
    dict
    """
    samples = 2 if quick else 10
    spec = ClosedLoopSpec(samples=samples)
    begin = time.perf_counter()
    cold = TransferPlanner(rope_length=spec.rope_length, max_speed=spec.max_speed,
                           max_acceleration=spec.max_acceleration * (1 - spec.planning_margin),
                           gravity=spec.gravity)
    cold.plan(np.zeros(4), spec.distance)
    cold_ms = 1e3 * (time.perf_counter() - begin)
    plans = closed_loop_plans(spec)
    rng = np.random.default_rng(spec.seed)
    draws = {"rope_length": spec.rope_length * (1 + rng.uniform(-0.1, 0.1, samples)),
             "time_constant": spec.time_constant * (1 + rng.uniform(-0.25, 0.25, samples)),
             "gust": spec.gust * rng.choice([-1.0, 1.0], samples),
             "gust_fraction": rng.uniform(0.0, 1.0, samples)}
    log: list[tuple[str, float]] = []

    def factory(spec: ClosedLoopSpec) -> Any:
        return _Timed(copy.deepcopy(cold), log)

    run_samples(spec, plans, range(samples), draws, names=("closed-loop",),
                planner_factory=factory)
    begin = time.perf_counter()
    open_names = ("optimum", "robust", "zv", "zvd", "feedback", "optimum+feedback")
    run_samples(spec, plans, range(samples), draws, names=open_names)
    lanes = samples * len(open_names)
    cycle_us = 1e6 * (time.perf_counter() - begin) / (plans.cycles * lanes)
    figures: dict[str, Any] = {"samples": samples, "cold_full_ms": cold_ms,
                               "cycle_us_per_lane": cycle_us}
    print(f"closed loop, {samples} samples, re-plan every {spec.replan_every} cycles")
    print(f"  cold full solve (pipeline from rest): {cold_ms:.1f} ms")
    for path in ("all", "warm", "fallback"):
        ms = np.array([m for p, m in log if path in ("all", p)])
        if ms.size:
            row = {"count": int(ms.size), "median": float(np.median(ms)),
                   "p99": float(np.percentile(ms, 99)), "max": float(np.max(ms))}
            figures[path] = row
            print(f"  re-plans {path:<8} n = {row['count']:>6}: median {row['median']:.3f} ms,"
                  f" p99 {row['p99']:.3f} ms, max {row['max']:.3f} ms")
    print(f"  simulator: {cycle_us:.2f} us per PLC cycle and lane (no planner)")
    return figures


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
