"""Speed and reliability of the generated planner (``crane-ocp codegen``), measured in C.

``python benchmarks/bench_codegen.py [--calls 10000] [--seed 0] [--out DIR]``

Generates the acceleration planner for its default declared domain, compiles it with ``cc``
and a small C driver that times every call of ``crane_plan_accel`` with
``clock_gettime(CLOCK_MONOTONIC)`` on ``--calls`` seeded random in-domain inputs (rope length
log-uniform, limits uniform). Prints the median / p99 / max time per call (us), the share of
status 0, and, for every certified plan, the largest difference to Hong et al.'s closed form
(20)-(24) where it is valid, and to the Python planner's certified plan on a sample (each
cold, through the full pipeline).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from crane_ocp.codegen import COMPILE_FLAGS, DEFAULT_RANGES, generate
from crane_ocp.errors import ValidityError
from crane_ocp.planner import AccelerationPlanner
from crane_ocp.problems.acceleration import analytic_switching

DRIVER = r"""
#include <stdio.h>
#include <time.h>
#include "crane_planner.h"
int main(void)
{
    double l, v, a;
    while (scanf("%lf %lf %lf", &l, &v, &a) == 3) {
        struct timespec t0, t1;
        crane_plan plan;
        int status;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        status = crane_plan_accel(l, v, a, &plan);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        printf("%d %.17g %.3f\n", status, plan.final_time,
               (t1.tv_sec - t0.tv_sec) * 1e6 + (t1.tv_nsec - t0.tv_nsec) * 1e-3);
    }
    return 0;
}
"""


def main() -> None:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--python-sample", type=int, default=20,
                        help="cases also planned cold by the Python planner")
    parser.add_argument("--out", type=Path, default=None, help="folder for the generated files")
    args = parser.parse_args()
    folder = args.out or Path(tempfile.mkdtemp(prefix="crane_codegen_"))
    ranges = DEFAULT_RANGES["accel"]
    started = time.perf_counter()
    generated = generate("accel", folder)
    generation = time.perf_counter() - started
    driver = folder / "bench_driver.c"
    driver.write_text(DRIVER)
    executable = folder / "bench_driver"
    subprocess.run(["cc", *COMPILE_FLAGS, "-D_POSIX_C_SOURCE=199309L", "-o", str(executable),
                    str(driver), str(folder / "crane_planner.c"), "-lm"], check=True)
    rng = np.random.default_rng(args.seed)
    cases = np.column_stack([
        np.exp(rng.uniform(*np.log(ranges["rope_length"]), args.calls)),
        rng.uniform(*ranges["max_speed"], args.calls),
        rng.uniform(*ranges["max_accel"], args.calls)])
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in cases)
    done = subprocess.run([str(executable)], input=text, capture_output=True, text=True,
                          check=True)
    rows = [line.split() for line in done.stdout.splitlines()]
    statuses = np.array([int(r[0]) for r in rows])
    times = np.array([float(r[1]) for r in rows])
    micro = np.array([float(r[2]) for r in rows])
    closed_error, closed_cases = 0.0, 0
    for (rope, speed, amax), status, final in zip(cases, statuses, times, strict=True):
        if status != 0:
            continue
        try:
            closed = analytic_switching(rope_length=rope, max_speed=speed,
                                        max_acceleration=amax, mode="bang-bang")
        except ValidityError:
            continue
        closed_cases += 1
        closed_error = max(closed_error, abs(final - closed.final_time))
    python_error = 0.0
    for index in range(min(args.python_sample, args.calls)):
        rope, speed, amax = cases[index]
        plan = AccelerationPlanner(rope_length=rope, max_acceleration=amax).plan(
            (0.0, 0.0, 0.0), speed)
        if plan.certified and statuses[index] == 0:
            python_error = max(python_error, abs(plan.final_time - times[index]))
    structure = generated.maps["accel"]
    print(f"generated planner (accel, default domain {ranges}): "
          f"{len(structure.node_sequence)} map nodes, "
          f"{len(structure.sequences)} arc sequences, {generation:.1f} s to generate")
    print(f"crane_plan_accel over {args.calls} random in-domain calls (C, clock_gettime):")
    print(f"  median {np.median(micro):.2f} us, p99 {np.percentile(micro, 99):.2f} us, "
          f"max {micro.max():.2f} us")
    print(f"  status 0: {np.mean(statuses == 0):.4%} "
          f"({np.sum(statuses == 0)}/{args.calls}); other statuses "
          f"{dict(zip(*np.unique(statuses[statuses != 0], return_counts=True), strict=True))}")
    print(f"  vs Hong's closed form ({closed_cases} valid cases): max |dT| = {closed_error:.2e} s")
    print(f"  vs the Python planner ({min(args.python_sample, args.calls)} cold cases): "
          f"max |dT| = {python_error:.2e} s")
    if not math.isfinite(closed_error):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
