"""crane_ocp benchmark: one command, every figure measured in the same run.

Usage::

    python benchmarks/benchmark.py [--quick] [--sections accel,...] [--out benchmarks/results]

Writes ``OUT/benchmark.md`` (tables) and ``OUT/*.png`` (plots) and prints the ratios against
the baselines. Times are wall-clock medians of repeated runs on this machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

# Sections: module name in this folder -> title. Each module has
# ``run(quick, progress) -> dict`` with a "rows" list of dataclass rows.
SECTIONS = {
    "bench_engine": "Engine: build cost against N, every method; a smooth literature problem",
    "bench_accel": "Minimum-time acceleration (Hong et al.)",
    "bench_crane3d": "Time-optimal 3D transfer (Ban et al. crane, three variants)",
    "bench_transfer": "Rest-to-rest transfer: optimum, recipes, hoisting, sweeps",
    "bench_solvers": "IPOPT against Fatrop on every NLP crane_ocp solves",
    "bench_certified": "The certified answer in milliseconds (grid, refinement, certificate)",
    "bench_sweep": "Sweep throughput: serial, local processes, Dask and Ray (problems/s)",
}


def progress(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def machine() -> str:
    return (f"{platform.platform()}, Python {platform.python_version()}, "
            f"{os.cpu_count()} cores, CasADi {ca.__version__}, numpy {np.__version__}")


def markdown_table(rows: list[Any]) -> str:
    if not rows:
        return "(no rows)\n"
    fields = [f.name for f in dataclasses.fields(rows[0])]
    lines = ["| " + " | ".join(fields) + " |", "|" + "---|" * len(fields)]
    for row in rows:
        cells = []
        for name in fields:
            value = getattr(row, name)
            if isinstance(value, float):
                cells.append(f"{value:.3e}" if (abs(value) < 1e-2 or abs(value) >= 1e4)
                             and value != 0 else f"{value:.4f}")
            else:
                cells.append(str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer sizes and repeats")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of {', '.join(SECTIONS)}")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = [f"# crane_ocp benchmark{' (quick)' if args.quick else ''}\n",
              f"Machine: {machine()}  \nDate: {time.strftime('%Y-%m-%d %H:%M')}\n"]
    summary: dict[str, Any] = {}
    headlines: dict[str, str] = {}
    for name in args.sections.split(","):
        if name not in SECTIONS:
            parser.error(f"unknown section {name!r}")
        module = importlib.import_module(name)
        start = time.perf_counter()
        result = module.run(args.quick, progress)
        progress(f"{name} done in {time.perf_counter() - start:.1f} s")
        report.append(f"\n## {SECTIONS[name]}\n")
        report.append(markdown_table(result["rows"]))
        extra = {k: v for k, v in result.items() if k != "rows"}
        if hasattr(module, "ratios"):
            extra["ratios"] = module.ratios(result["rows"])
        for key, value in extra.items():
            report.append(f"\n**{key}**: `{json.dumps(value, default=float)}`\n")
        summary[name] = extra
        if hasattr(module, "headline"):
            headlines[name] = module.headline(result)
        if hasattr(module, "plot"):
            module.plot(result, out / f"{name}.png")
            report.append(f"\n![{name}]({name}.png)\n")
    (out / "benchmark.md").write_text("".join(report))
    print(headline(summary, headlines))
    print(json.dumps(summary, indent=2, default=float))
    print(f"wrote {out / 'benchmark.md'}")
    return 0


def headline(summary: dict[str, Any], tables: dict[str, str]) -> str:
    """What the benchmark prints first: every ratio against a baseline measured in the same
    run (the strong baselines: the expert's nlpsol on expanded SX, rockit with expand=True),
    then the tables of the sections that have one (IPOPT against Fatrop, the 3D table)."""
    lines = ["", "=" * 78, "Ratios against the baselines measured in this run "
             "(< 1: crane_ocp faster)", "=" * 78]
    for name, extra in summary.items():
        for key, value in (extra.get("ratios") or {}).items():
            lines.append(f"  [{name}] {key}: {value:.3f}")
    for name, text in tables.items():
        lines += ["", f"--- {SECTIONS[name]} ---", text]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
