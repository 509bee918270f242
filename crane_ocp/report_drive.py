"""The report's section on drive-ready motion (issue 11): jerk-limited optima against the
jerk-free one, PLC-sampled setpoints with the drive lag compensated, and the robustness Monte
Carlo. :func:`drive_example` computes it and :func:`drive_text` formats it for
:func:`crane_ocp.report.write_report`; :func:`drive_section` does both."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from crane_ocp.plots.drive import plot_jerk_profiles, plot_robustness, plot_setpoints
from crane_ocp.problems.drive import JerkFamily, JerkSpec, acceleration_from_jerk, jerk_free_arcs
from crane_ocp.problems.pipeline import GridSolver
from crane_ocp.problems.sampling import sample_plan
from crane_ocp.problems.transfer import solve_transfer
from crane_ocp.simulate import linear_sway_response
from crane_ocp.studies.robustness import RobustnessSpec, robustness
from crane_ocp.sweep import default_workers

__all__ = ["DRIVE_EXAMPLE", "DRIVE_TITLE", "drive_example", "drive_section", "drive_text"]

#: The move of the section: l = 20 m, D = 50 m, vmax = 3 m/s, a_max = 1 m/s^2.
DRIVE_EXAMPLE: dict[str, Any] = {"distance": 50.0, "rope_length": 20.0, "max_speed": 3.0,
                                   "max_acceleration": 1.0}
#: The heading of the section.
DRIVE_TITLE = "Drive-ready motion: jerk limits, drive lag, PLC setpoints, disturbances"


def drive_section(out: Path, *, quick: bool = False,
                  progress: Callable[[str], None] | None = None
                  ) -> tuple[str, dict[str, Any], list[Path]]:
    """Markdown text (headed by :data:`DRIVE_TITLE`), data and figure paths of the section.

    Parameters
    ----------
    out, quick, progress
        As for :func:`drive_example`.
    """
    data, figures, facts = drive_example(out, quick=quick, progress=progress)
    return f"\n## {DRIVE_TITLE}\n" + drive_text(facts), data, figures


def drive_example(out: Path, *, quick: bool = False,
                  progress: Callable[[str], None] | None = None
                  ) -> tuple[dict[str, Any], list[Path], dict[str, Any]]:
    """Solve the examples and write the three figures into ``out``.

    Parameters
    ----------
    out : Path
        Folder of the report.
    quick : bool
        Fewer jerk limits, a 50 ms PLC cycle and 24 Monte Carlo samples.
    progress : callable, optional
        Called with a line of text at each step.

    Returns
    -------
    tuple
        The data (JSON-ready), the figure paths and the results for :func:`drive_text`.
    """
    say = progress or (lambda message: None)
    out = Path(out)
    move = DRIVE_EXAMPLE
    jerks = (1.0,) if quick else (1.0, 2.0, 5.0, 10.0, 100.0)
    say("drive-ready motion: jerk-limited optima")
    free = solve_transfer(**move, baselines=False, nonlinear=False)  # solved once
    reference, arcs = jerk_free_arcs(free)
    solver = GridSolver(JerkFamily("transfer"), 150)  # built once for every J
    results = {jerk: solver.run(JerkSpec("transfer", **move, max_jerk=jerk),
                                family=JerkFamily("transfer", jerk == 1.0, reference, arcs))
               for jerk in jerks}
    optimum = results[1.0]  # its baselines measured
    profiles = {}
    for jerk in jerks[:3]:
        result = results[jerk]
        t = np.linspace(0.0, result.final_time, 1500)
        profiles[f"J = {jerk:g} m/s$^3$"] = (t, result.states(t)[[2, 1, 3]])
    t = np.linspace(0.0, free.final_time, 1500)
    states = linear_sway_response(free.profile, t, move["rope_length"])
    acc = free.profile(np.minimum(t, np.nextafter(free.final_time, 0.0)))[0]
    profiles["jerk-free"] = (t, np.vstack([acc, states[1], states[2]]))
    jerk_png = out / "drive_jerk_limited.png"
    plot_jerk_profiles(profiles, title="jerk-limited against jerk-free optimum, l = 20 m, "
                       "D = 50 m", path=jerk_png)
    say("drive-ready motion: PLC-sampled setpoints")
    ts, tau = (0.05 if quick else 0.01), 0.2
    plan = sample_plan(lambda t: acceleration_from_jerk(optimum.jerk, t), optimum.final_time,
                       sample_time=ts, distance=move["distance"],
                       rope_length=move["rope_length"], max_speed=move["max_speed"],
                       max_acceleration=move["max_acceleration"], max_jerk=1.0,
                       time_constant=tau)
    table = plan.table()
    plan_png = out / "drive_setpoints.png"
    plot_setpoints(table["time_s"], table["acceleration_m_s2"], table["speed_m_s"],
                   table["speed_reference_m_s"], table["sway_angle_rad"], sample_time=ts,
                   path=plan_png)
    say("drive-ready motion: robustness Monte Carlo")
    study = robustness(RobustnessSpec(**move, max_jerk=1.0, rope_error=0.1,
                                      sample_time=0.02 if quick else 0.01,
                                      samples=24 if quick else 200),
                       workers=default_workers(), jerk_limited=optimum)
    box_png = out / "drive_robustness.png"
    plot_robustness({n: s.sway for n, s in study.plans.items()},
                    {n: s.time for n, s in study.plans.items()},
                    title="residual sway, l = 20 m +-10 %, D = 50 m", path=box_png)
    baselines, best = optimum.baselines, optimum.final_time
    data = {"jerk_free_time_s": reference,
            "jerk_limited": {f"{j:g}": {"final_time_s": r.final_time, "gap_s": r.gap,
                                        "certified": r.certified, "sequence": r.sequence}
                             for j, r in results.items()},
            "baselines": {n: b.as_dict(best) for n, b in baselines.items()},
            "sampled": plan.as_dict(), "robustness": study.as_dict()}
    facts = {"reference": reference, "results": results, "baselines": baselines, "best": best,
             "plan": plan, "study": study, "ts": ts, "tau": tau,
             "figures": (jerk_png.name, plan_png.name, box_png.name)}
    return data, [jerk_png, plan_png, box_png], facts


def drive_text(facts: dict[str, Any]) -> str:
    """The section's markdown below its heading.

    Parameters
    ----------
    facts : dict
        The third item of :func:`drive_example`.
    """
    move, reference, results, baselines, best, plan, study, ts, tau = (
        DRIVE_EXAMPLE, *(facts[k] for k in ("reference", "results", "baselines", "best", "plan",
                                            "study", "ts", "tau")))
    jerk_png, plan_png, box_png = facts["figures"]
    rows = ["| J (m/s^3) | T (s) | gap to jerk-free (s) | a_max/J (s) | arcs | certified |",
            "|---|---|---|---|---|---|"]
    for jerk, result in results.items():
        rows.append(f"| {jerk:g} | {result.final_time:.6f} | {result.gap:.6f} | "
                    f"{move['max_acceleration'] / jerk:.4f} | `{result.sequence}` | "
                    f"{result.certified} |")
    base_rows = ["| recipe under J = 1 m/s^3 | time (s) | vs optimum (%) | residual sway (deg) |",
                 "|---|---|---|---|"]
    for name, item in baselines.items():
        base_rows.append(f"| {name} | {item.total_time:.4f} | "
                         f"{100 * (item.total_time / best - 1):+.2f} | "
                         f"{math.degrees(item.residual_sway):.3g} |")
    spec = study.spec
    mc_rows = ["| plan | time (s) | median (deg) | p95 (deg) | max (deg) |",
               "|---|---|---|---|---|"]
    for name, plan_stats in study.plans.items():
        s = plan_stats.summary()
        mc_rows.append(f"| {name} | {plan_stats.time:.3f} | {s['median']:.3f} | "
                       f"{s['p95']:.3f} | {s['max']:.3f} |")
    return "\n".join([
        "",
        "The trolley acceleration becomes a state bounded on whole intervals and the jerk "
        "the input; the optimum is refined into one stage per arc and certified from the "
        "minimum principle (switching function: the acceleration's costate). As J grows it "
        f"tends to the jerk-free optimum ({reference:.6f} s), the gap behaving as a_max/J.\n",
        *rows, "",
        *base_rows, "",
        f"![jerk-limited profiles]({jerk_png})\n",
        f"PLC plan of the J = 1 m/s^3 optimum, TS = {ts:g} s (zero-order hold, exact): "
        f"{plan.cycles} cycles = {plan.final_time:.4f} s, {plan.extra_time * 1e3:.3f} ms "
        f"({plan.extra_time / ts:.2f} cycles) longer than the continuous optimum; exact ZOH "
        f"propagation ends {plan.terminal_error:.1e} off target with "
        f"{math.degrees(plan.residual_sway):.1e} deg of sway. With a drive lag tau = "
        f"{tau:g} s the largest speed reference is {plan.peak_speed_reference:.4f} m/s.\n",
        f"![PLC setpoints]({plan_png})\n",
        f"Monte Carlo ({spec.samples} samples, seed {spec.seed}): rope length "
        f"+-{100 * spec.rope_error:g} %, drive tau {spec.time_constant:g} s "
        f"+-{100 * spec.tau_error:g} %, references held per {spec.sample_time:g} s cycle, a "
        f"gust of +-{spec.gust:g} m/s^2 for {spec.gust_duration:g} s; nonlinear pendulum "
        f"({study.wall_time:.1f} s).\n",
        *mc_rows, "",
        f"![robustness]({box_png})\n",
    ])
