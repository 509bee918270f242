"""Benchmark: the closed-loop planner's re-plan time (issue 21, item 1).

Two families, each over 1,000 re-plans along perturbed runs, beside the cold full solve (the
pipeline from a measured state, the planner's full path) measured in the same run:

- the acceleration problem (Hong, bang-bang, l = 20 m, a_max = 1 m/s^2, to 3 m/s), target
  0.5 ms median;
- the 50 m transfer (l = 20 m, 3 m/s, 1 m/s^2), targets 1 ms median and 3 ms p99.

A run starts from the certified plan from rest and re-plans every ``step`` seconds (0.25 s for
the acceleration, 0.5 s for the transfer) from the nominal plan's state then, perturbed by
seeded noise (position 10 mm, speed 5 mm/s, sway 0.05 deg, sway rate 0.05 deg/s, one sigma;
the speed kept within its bounds, as the drive's limiter does), each re-plan warm-started from
the planner's last plan; ``Planner.prepare`` runs between re-plans (idle time, not timed),
building the functions a warm plan on a new structure may need next. The full path is not allowed
inside the timed re-plans (a PLC cycle cannot wait for it): a re-plan the warm path cannot
certify is a fallback, counted with the time into the plan where it happened. For a sample of
those, the cold full solve from the same state is run afterwards: its time, and the move time
the fallback loses against it, are what the fallbacks cost.

Times are wall-clock (``time.perf_counter``) per call, and the CPU time of the whole loop
(``time.process_time``) beside them, with the machine's load average: the machine is shared.

Run: ``PYTHONPATH=. python benchmarks/bench_planner.py`` (writes benchmarks/results/planner.md).
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crane_ocp.planner import AccelerationPlanner, Plan, Planner, TransferPlanner

REPLANS = 1000
SIGMA = np.array([0.01, 0.005, math.radians(0.05), math.radians(0.05)])
RESULTS = Path(__file__).resolve().parent / "results" / "planner.md"


@dataclass
class Measured:
    family: str
    replan_ms: list[float] = field(default_factory=list)
    replan_cpu_ms: list[float] = field(default_factory=list)
    by_path: dict[str, list[float]] = field(default_factory=dict)
    cpu_s: float = 0.0
    paths: dict[str, int] = field(default_factory=dict)
    iterations: list[int] = field(default_factory=list)
    fallback_times: list[float] = field(default_factory=list)
    fallback_states: list[tuple[float, np.ndarray, Plan]] = field(default_factory=list)
    cold_ms: list[float] = field(default_factory=list)
    extra_s: list[float] = field(default_factory=list)
    missed: list[float] = field(default_factory=list)
    nominal_time: float = math.nan
    prepared: int = 0


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else math.nan


def run(family: str, planner: Planner, target: float, rest: np.ndarray, step: float,
        noise: Callable[[np.random.Generator, np.ndarray], np.ndarray],
        clip: Callable[[np.ndarray], np.ndarray], seed: int = 0) -> Measured:
    """``REPLANS`` re-plans along perturbed runs from ``rest`` (see the module docstring)."""
    out = Measured(family)
    nominal = planner.plan(rest, target)
    assert nominal.certified, nominal.status
    out.nominal_time = nominal.final_time
    rng = np.random.default_rng(seed)
    times = np.arange(step, nominal.final_time, step)
    start_cpu = time.process_time()
    while len(out.replan_ms) < REPLANS:
        # a new run: the planner's last plan is the nominal one again
        planner.plan(rest, target, previous=nominal, elapsed=0.0, allow_full=False)
        for clock in times[:REPLANS - len(out.replan_ms)]:
            state = clip(nominal.state(clock) + noise(rng, nominal.state(clock)))
            begin, begin_cpu = time.perf_counter(), time.thread_time()
            plan = planner.plan(state, target, elapsed=step, allow_full=False)
            out.replan_ms.append(1e3 * (time.perf_counter() - begin))
            out.replan_cpu_ms.append(1e3 * (time.thread_time() - begin_cpu))
            out.prepared += planner.prepare()  # idle time between re-plans, not timed
            out.paths[plan.path] = out.paths.get(plan.path, 0) + 1
            out.by_path.setdefault(plan.path, []).append(out.replan_cpu_ms[-1])
            if plan.path == "warm":
                out.iterations.append(plan.iterations)
            else:
                out.fallback_times.append(float(clock))
                out.fallback_states.append((float(clock), state, plan))
    out.cpu_s = time.process_time() - start_cpu
    return out


def cost_of_fallbacks(out: Measured, planner_factory: Callable[[], Planner], target: float,
                      samples: int = 6) -> None:
    """Cold full solves from a sample of the fallback states: their time, and how much longer
    the certified optimum from there takes than the nominal plan's remainder (the price of
    the structure change); and, for every fallback that replays the last plan, how far it
    misses the target (scaled)."""
    for _, _, fallback in out.fallback_states:
        if "last valid plan" in fallback.status:
            out.missed.append(float(fallback.status.split("terminal error ")[1].split(";")[0]))
    if not out.fallback_states:
        return
    picks = np.linspace(0, len(out.fallback_states) - 1, min(samples, len(out.fallback_states)))
    for index in sorted({int(round(i)) for i in picks}):
        clock, state, _ = out.fallback_states[index]
        planner = planner_factory()
        begin = time.perf_counter()
        cold = planner.plan(state, target)
        out.cold_ms.append(1e3 * (time.perf_counter() - begin))
        if cold.certified:
            out.extra_s.append(cold.final_time - (out.nominal_time - clock))


def cold_full(planner_factory: Callable[[], Planner], states: list[np.ndarray],
              target: float) -> list[float]:
    """The cold full path (one planner built per family, then the pipeline per state)."""
    planner = planner_factory()
    times = []
    for state in states:
        planner.reset()
        begin = time.perf_counter()
        planner.plan(state, target)
        times.append(1e3 * (time.perf_counter() - begin))
    return times


def main() -> int:
    load_before = os.getloadavg()
    transfer = lambda: TransferPlanner(rope_length=20.0, max_speed=3.0,  # noqa: E731
                                       max_acceleration=1.0)
    acceleration = lambda: AccelerationPlanner(rope_length=20.0,  # noqa: E731
                                               max_acceleration=1.0)

    def clip_transfer(x: np.ndarray) -> np.ndarray:
        x[1] = min(max(x[1], -3.0), 3.0)
        return x

    def clip_acceleration(x: np.ndarray) -> np.ndarray:
        x[0] = min(max(x[0], 0.0), 3.0)
        return x

    rows = []
    for name, factory, target, rest, step, noise, clip, full_states in (
        ("acceleration (l = 20 m, to 3 m/s)", acceleration, 3.0, np.zeros(3), 0.25,
         lambda rng, x: rng.normal(size=3) * SIGMA[1:], clip_acceleration,
         [np.array([0.5, 0.01, -0.005]), np.array([1.0, -0.01, 0.0]),
          np.array([2.0, 0.0, 0.01])]),
        ("transfer 50 m (l = 20 m, 3 m/s, 1 m/s^2)", transfer, 50.0, np.zeros(4), 0.5,
         lambda rng, x: rng.normal(size=4) * SIGMA, clip_transfer,
         [np.array([5.0, 2.0, 0.01, -0.005]), np.array([20.0, 3.0, -0.01, 0.0]),
          np.array([1.0, 0.5, 0.0, 0.01])]),
    ):
        planner = factory()
        measured = run(name, planner, target, rest, step, noise, clip)
        cost_of_fallbacks(measured, factory, target)
        cold = cold_full(factory, full_states, target)
        rows.append((measured, cold))

    load_after = os.getloadavg()
    lines = [
        "# Planner re-plan times (issue 21, item 1)",
        "",
        f"{REPLANS} re-plans per family along perturbed runs (see benchmarks/bench_planner.py); "
        "wall time per call, the loop's CPU time per call beside it. Load average before / "
        f"after: {load_before[0]:.1f} / {load_after[0]:.1f} on {os.cpu_count()} cores "
        "(shared machine).",
        "",
        "| family | re-plan median (ms) | p99 (ms) | max (ms) | CPU median / p99 (ms) "
        "| warm | fallback | Newton iterations median / max | cold full solve median (ms) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for measured, cold in rows:
        iterations = measured.iterations or [0]
        lines.append(
            f"| {measured.family} | {statistics.median(measured.replan_ms):.3f} "
            f"| {_percentile(measured.replan_ms, 99):.3f} | {max(measured.replan_ms):.3f} "
            f"| {statistics.median(measured.replan_cpu_ms):.3f} / "
            f"{_percentile(measured.replan_cpu_ms, 99):.3f} "
            f"| {measured.paths.get('warm', 0)} | {measured.paths.get('fallback', 0)} "
            f"| {statistics.median(iterations):.0f} / {max(iterations)} "
            f"| {statistics.median(cold):.0f} |")
    lines.append("")
    for measured, _ in rows:
        split = ", ".join(f"{path} {statistics.median(values):.3f} ms ({len(values)})"
                          for path, values in sorted(measured.by_path.items()))
        lines.append(f"- {measured.family}: CPU median by path: {split}; "
                     f"{measured.prepared} switching functions built in idle time "
                     "(Planner.prepare) for warm plans on new structures.")
    lines.append("")
    for measured, _ in rows:
        if not measured.fallback_times:
            lines.append(f"- {measured.family}: no fallback.")
            continue
        when = np.asarray(measured.fallback_times)
        late = float(np.mean(when > 0.5 * measured.nominal_time))
        lines.append(
            f"- {measured.family}: {len(when)} fallbacks at t = {when.min():.2f} to "
            f"{when.max():.2f} s (median {np.median(when):.2f} s of a "
            f"{measured.nominal_time:.2f} s move; {100 * late:.0f} % in its second half). "
            + (f"{len(measured.missed)} replay the last valid plan, missing the target by "
               f"a scaled {statistics.median(measured.missed):.1e} median, "
               f"{max(measured.missed):.1e} max; the others are shaped stops. "
               if measured.missed else "All are shaped stops. ")
            + f"Cold full solve from {len(measured.cold_ms)} of those states: median "
            f"{statistics.median(measured.cold_ms):.0f} ms"
            + (f"; the certified optimum from there takes {statistics.median(measured.extra_s):.3f}"
               f" s median ({min(measured.extra_s):.3f} to {max(measured.extra_s):.3f} s) "
               "longer than the nominal plan's remainder." if measured.extra_s else "."))
    text = "\n".join(lines) + "\n"
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
