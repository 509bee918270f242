"""The report section of a scene."""

from __future__ import annotations

import math

from crane_ocp.problems.scene.results import SceneResult


def scene_report_section(result: SceneResult, figure: str | None = None) -> str:
    """A markdown section: the optimum, every start and the baselines.

    Parameters
    ----------
    result : SceneResult
        E.g. :func:`solve_scene`.
    figure : str, optional
        File name of the figure to reference.

    Returns
    -------
    str
    """
    scene = result.scene
    lines = [
        "## Container-terminal scene: hoisting over the stacks\n",
        f"Trolley {scene.trolley.start_m:g} m -> {scene.trolley.end_m:g} m, rope "
        f"{scene.hoist.start_rope_m:g} m -> {scene.hoist.end_rope_m:g} m (limits "
        f"{scene.hoist.min_rope_m:g}..{scene.hoist.max_rope_m:g} m), "
        f"{len(scene.obstacles)} stack(s), clearance {scene.clearance_m:g} m, rail at "
        f"{scene.rail_height_m:g} m. Nonlinear hoisting pendulum, RK4 multiple shooting, one "
        "stage per passage beside/over a stack; clearance and sway from the dense CVODES "
        "re-simulation. " + result.note + ".\n",
        "| move | time (s) | saved by the optimum (%) | min clearance (m) | residual sway (deg) "
        "|",
        "|---|---|---|---|---|",
        f"| optimum (start {result.best.name}, {result.status}) | {result.final_time:.4f} | 0 |"
        f" {_fmt(result.min_clearance)} | {math.degrees(result.residual_sway):.2e} |",
    ]
    for name, b in result.baselines.items():
        lines.append(f"| {name} | {b.time:.4f} | {_fmt(result.saved_percent(name))} | "
                     f"{_fmt(b.min_clearance)} | {math.degrees(b.residual_sway):.3g} |")
    lines += ["", "Starts of the multi-start (distinct homotopy classes of the guess):", "",
              "| start | status | time (s) | min clearance (m) | back-off (m) |",
              "|---|---|---|---|---|"]
    for s in result.starts:
        lines.append(f"| {s.name} | {s.solution.status.status} | {s.solution.final_time:.4f} |"
                     f" {_fmt(s.check.min_clearance)} | {s.backoff:.2e} |")
    lines += ["", f"Structure: {result.structure_note}", ""]
    if figure:
        lines.append(f"![scene]({figure})\n")
    return "\n".join(lines) + "\n"


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.6g}"
