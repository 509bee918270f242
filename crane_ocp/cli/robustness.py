"""``crane-ocp robustness``: Monte Carlo of the plans under rope-length error, drive-lag
mismatch, PLC sampling and a wind gust, on the nonlinear pendulum."""

from __future__ import annotations

import argparse
import csv
import dataclasses
from pathlib import Path
from typing import Any

from crane_ocp.cli.main import figure_path, outcome, output_file
from crane_ocp.errors import InvalidParameterError
from crane_ocp.export import to_json
from crane_ocp.studies.robustness import RobustnessResult, RobustnessSpec, robustness
from crane_ocp.sweep import default_workers

__all__ = ["register", "run", "report", "table_rows"]


def register(subparsers: Any) -> None:
    """Add ``crane-ocp robustness`` to the command's subparsers.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
    """
    parser = subparsers.add_parser(
        "robustness",
        help="Monte Carlo of the plans under rope error, drive lag, PLC sampling and wind",
        description="Build the time optimum, its robust variant, the jerk-limited optimum, "
        "Hong's recipe, ZV and ZVD for one transfer; send each as lag-compensated speed "
        "references per PLC cycle to a nonlinear pendulum behind a first-order drive with a "
        "mismatched time constant, a wrong rope length and a wind gust (seeded draws), and "
        "report the move time and the residual sway (median, 95th percentile, max).",
    )
    parser.add_argument("--rope-length", type=float, default=20.0, help="design rope length (m)")
    parser.add_argument("--distance", type=float, default=50.0, help="move length D (m)")
    parser.add_argument("--max-speed", type=float, default=3.0, help="speed limit (m/s)")
    parser.add_argument("--max-accel", type=float, default=1.0,
                        help="acceleration limit (m/s^2)")
    parser.add_argument("--max-jerk", type=float, default=1.0,
                        help="jerk limit of the jerk-limited plan (m/s^3)")
    parser.add_argument("--gravity", type=float, default=9.81, help="g (m/s^2)")
    parser.add_argument("--rope-error", type=float, default=0.1, metavar="FRACTION",
                        help="true rope length uniform within +-FRACTION of the design")
    parser.add_argument("--drive-time-constant", type=float, default=0.2, metavar="TAU",
                        help="nominal drive time constant (s) the references compensate")
    parser.add_argument("--tau-error", type=float, default=0.25, metavar="FRACTION",
                        help="true drive time constant uniform within +-FRACTION of TAU")
    parser.add_argument("--sample-time", type=float, default=0.01, metavar="TS",
                        help="PLC cycle (s): references held per cycle")
    parser.add_argument("--gust", type=float, default=0.05, metavar="ACCEL",
                        help="peak horizontal gust force per unit load mass (m/s^2 = N/kg), "
                        "random sign, raised-cosine profile")
    parser.add_argument("--gust-duration", type=float, default=3.0,
                        help="gust duration (s); its start is uniform within the move")
    parser.add_argument("--samples", type=int, default=200, help="Monte Carlo samples")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--workers", type=int, default=0,
                        help=f"parallel processes (0: all CPUs, here {default_workers()})")
    parser.add_argument("--table", metavar="FILE.csv", type=output_file,
                        help="write the table as CSV")
    parser.add_argument("--plot", metavar="FILE.png", type=figure_path,
                        help="write the box plots")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def table_rows(result: RobustnessResult) -> list[dict[str, Any]]:
    """One row per plan: move time (s) and residual sway statistics (deg).

    Parameters
    ----------
    result : RobustnessResult
    """
    return [{"plan": name, "time_s": plan.time,
             **{f"{key}_deg": value for key, value in plan.summary().items()}}
            for name, plan in result.plans.items()]


def report(result: RobustnessResult) -> str:
    """The table in text.

    Parameters
    ----------
    result : RobustnessResult
    """
    spec = result.spec
    lines = [
        f"Robustness: D = {spec.distance:g} m, l = {spec.rope_length:g} m +-"
        f"{100 * spec.rope_error:g} %, vmax = {spec.max_speed:g} m/s, a_max = "
        f"{spec.max_acceleration:g} m/s^2, J = {spec.max_jerk:g} m/s^3 (jerk-limited plan)",
        f"  drive tau = {spec.time_constant:g} s +-{100 * spec.tau_error:g} %, PLC cycle "
        f"{spec.sample_time:g} s, gust +-{spec.gust:g} m/s^2 for {spec.gust_duration:g} s; "
        f"{spec.samples} samples, seed {spec.seed}, {result.workers} worker(s), "
        f"{result.wall_time:.1f} s",
        f"  {'plan':<14} {'time [s]':>9} {'median':>9} {'p95':>9} {'max':>9}  (residual sway, "
        "deg)",
    ]
    for row in table_rows(result):
        lines.append(f"  {row['plan']:<14} {row['time_s']:>9.3f} {row['median_deg']:>9.3f} "
                     f"{row['p95_deg']:>9.3f} {row['max_deg']:>9.3f}")
    for name, reason in result.unavailable.items():
        lines.append(f"  {name:<14} unavailable: {reason}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Validate, run the Monte Carlo, print, write the table and the figure.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code: 0, 1 (a plan could not be built or checked) or 2 (invalid input).
    """
    workers = args.workers if args.workers else default_workers()
    if workers < 0:
        raise InvalidParameterError("--workers", "must be >= 0", args.workers)
    if args.table is not None and Path(args.table).suffix.lower() != ".csv":
        raise InvalidParameterError("--table", "must name a .csv file", args.table)
    # Every field of the spec is the option of its name, but for these two.
    names = {"max_acceleration": "max_accel", "time_constant": "drive_time_constant"}
    try:
        spec = RobustnessSpec(**{item.name: getattr(args, names.get(item.name, item.name))
                                 for item in dataclasses.fields(RobustnessSpec)})
    except InvalidParameterError as error:
        option = "--" + names.get(error.parameter, error.parameter).replace("_", "-")
        raise InvalidParameterError(option, error.rule, error.value) from None
    result = robustness(spec, workers=min(workers, spec.samples))
    print(to_json(result.as_dict()) if args.json else report(result))
    if args.table:
        target = Path(args.table)
        target.parent.mkdir(parents=True, exist_ok=True)
        rows = table_rows(result)
        with target.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]) if rows else ["plan"])
            writer.writeheader()
            writer.writerows(rows)
    if args.plot:
        from crane_ocp.plots.drive import plot_robustness

        plot_robustness({n: s.sway for n, s in result.plans.items()},
                        {n: s.time for n, s in result.plans.items()},
                        title=f"l = {spec.rope_length:g} m +-{100 * spec.rope_error:g} %, "
                        f"tau = {spec.time_constant:g} s +-{100 * spec.tau_error:g} %, "
                        f"TS = {spec.sample_time:g} s, gust {spec.gust:g} m/s$^2$",
                        path=args.plot)
    if not args.json and (args.table or args.plot):
        print("written: " + ", ".join(p for p in (args.table, args.plot) if p))
    return outcome("robustness", result.success, "plans unavailable or the CVODES check "
                   "failed" if not result.success else "ok")
