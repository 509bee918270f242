"""The report's section on container-terminal moves: a scene over a stack and the double
pendulum of a heavy hook (issue 12): :func:`scene_example` and :func:`double_pendulum_example`
solve and draw them for :func:`crane_ocp.report.write_report`; :func:`terminal_section` makes
the markdown of both."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from crane_ocp.plots.double_pendulum import plot_double_pendulum
from crane_ocp.plots.scene import plot_scene
from crane_ocp.problems.double_pendulum import (
    DoublePendulumResult,
    DoublePendulumSpec,
    double_pendulum_report_section,
    solve_double_pendulum,
)
from crane_ocp.problems.scene import (
    SceneResult,
    scene_from_dict,
    scene_report_section,
    solve_scene,
)

__all__ = ["EXAMPLE_SCENE", "EXAMPLE_DOUBLE_PENDULUM", "double_pendulum_example",
           "scene_example", "terminal_section"]

#: The example scene of issue 12 (SI units).
EXAMPLE_SCENE: dict[str, Any] = {
    "rail_height_m": 30.0,
    "trolley": {"start_m": 0.0, "end_m": 40.0, "max_speed_m_s": 3.0, "max_accel_m_s2": 1.0},
    "hoist": {"start_rope_m": 25.0, "end_rope_m": 25.0, "min_rope_m": 3.0, "max_rope_m": 28.0,
              "max_speed_m_s": 1.5, "max_accel_m_s2": 0.5},
    "obstacles": [{"from_m": 10.0, "to_m": 30.0, "height_m": 15.0}],
    "clearance_m": 1.0,
}
#: The double-pendulum example of issue 12: l1 = 10 m, l2 = 5 m, m2/m1 = 4, D = 30 m.
EXAMPLE_DOUBLE_PENDULUM: dict[str, Any] = {
    "distance": 30.0, "rope_length": 10.0, "rigging_length": 5.0, "mass_ratio": 4.0,
    "max_speed": 2.0, "max_acceleration": 1.0}


def scene_example(out: Path, *, quick: bool = False,
                  progress: Callable[[str], None] | None = None) -> tuple[SceneResult, Path]:
    """Solve :data:`EXAMPLE_SCENE`, draw it into ``out/scene.png``; the result and the
    figure's path.

    Parameters
    ----------
    out : Path
        Folder of the report.
    quick : bool
        Only the ``sequential`` start of the multi-start.
    progress : callable, optional
        Called with a line of text at each step.
    """
    if progress is not None:
        progress("container-terminal scene over a stack (multi-start)")
    starts = ("sequential",) if quick else ("straight", "sequential", "high", "just-clear")
    scene = solve_scene(scene_from_dict(EXAMPLE_SCENE), starts=starts)
    plot_scene(scene, path=Path(out) / "scene.png")
    return scene, Path(out) / "scene.png"


def double_pendulum_example(out: Path, *, progress: Callable[[str], None] | None = None
                            ) -> tuple[DoublePendulumResult, Path]:
    """Solve :data:`EXAMPLE_DOUBLE_PENDULUM`, draw it into ``out/double_pendulum.png``;
    the result and the figure's path.

    Parameters
    ----------
    out, progress
        As for :func:`scene_example`.
    """
    if progress is not None:
        progress("double pendulum of a heavy hook")
    dp = solve_double_pendulum(DoublePendulumSpec(**EXAMPLE_DOUBLE_PENDULUM))
    plot_double_pendulum(dp, path=Path(out) / "double_pendulum.png")
    return dp, Path(out) / "double_pendulum.png"


def terminal_section(out: Path, *, quick: bool = False,
                     progress: Callable[[str], None] | None = None
                     ) -> tuple[str, dict[str, Any], list[Path]]:
    """Both examples: markdown text, data (``{"scene": ..., "double_pendulum": ...}``) and
    figure paths.

    Parameters
    ----------
    out, quick, progress
        As for :func:`scene_example`.
    """
    scene, scene_png = scene_example(out, quick=quick, progress=progress)
    dp, dp_png = double_pendulum_example(out, progress=progress)
    text = ("\n" + scene_report_section(scene, figure=scene_png.name) + "\n"
            + double_pendulum_report_section(dp) + f"\n![double pendulum]({dp_png.name})\n")
    return text, {"scene": scene.as_dict(), "double_pendulum": dp.as_dict()}, [scene_png,
                                                                                dp_png]
