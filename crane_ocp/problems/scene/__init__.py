"""Container-terminal scenes: time-optimal simultaneous travel and hoisting over stacks.

A :class:`Scene` (from a JSON file or built directly, all fields SI) is a trolley move from
``trolley.start_m`` to ``trolley.end_m`` with the rope going from ``hoist.start_rope_m`` to
``hoist.end_rope_m``, under speed and acceleration limits of both drives and rope limits,
starting and ending at rest without sway. The load hangs at
``(x + l sin(theta), rail_height_m - l cos(theta))``; an obstacle (a container stack)
occupies ``from_m <= x_load <= to_m`` up to ``height_m``, and the load must stay
``clearance_m`` above it.

Formulation
-----------
The clearance is a disjunction (over the stack *or* beside it). The time-optimal move is
solved in the homotopy class "over every stack in turn" as a multi-stage problem on the
nonlinear hoisting pendulum (RK4 multiple shooting): a stage *before* stack j keeps the load
beside it (``x_load <= from_m``, in the travel direction), a stage *over* stack j keeps the
load ``clearance_m`` above it, and the stage durations are free, so the optimiser places the
moments where the load crosses the stack edges. The constraints hold at the nodes; between
nodes the dense re-simulation (CVODES from the initial state, every interval sampled, edge
crossings interpolated) measures the smallest clearance, and where it falls short by more than
:data:`CLEARANCE_TOLERANCE` the constraints are backed off by the shortfall and the problem
re-solved from the previous solution. Obstacles outside the travel span keep the load beside
them for the whole move.

From a measured state and with a sway limit: see :meth:`SceneSolver.solve` (the sway limit
is a node bound backed off like the clearance, :meth:`SceneSolver.tighten`).

Local optima are real (lift early or late, lower early or late, stay high between stacks or
dip): several starts from distinct classes of initial guesses are solved on one built NLP and
the best is reported with the others listed (:attr:`SceneResult.starts`).

Structure: the grid optimum is reported, verified by the dense re-simulation, not refined
(:attr:`SceneResult.structure_note` says why: e.g. the clearance is a second-order state
constraint, which the refinement of :mod:`crane_ocp.structure` cannot turn into input laws).

Grid: without a given ``intervals`` the grid is sized for the move (:func:`scene_intervals`:
150, or 8 intervals per pendulum period at the shortest rope over the move's shortest
duration); a given one below that rule is refused, naming ``intervals``. A dense check that
misses the residual sway through the grid's RK4 error is solved again from the move itself with
RK4 steps of half the length (up to 16 per interval), and the fastest start that passes every
check is reported. Seeded random scenes of the declared domain:
:func:`crane_ocp.domains.random_scene`.

Baselines (:func:`scene_baselines`): ``sequential`` (hoist to a travel height that clears
every stack, travel by the constant-rope time-optimal sway-free transfer, lower; each phase
time-optimal for its own limits) and ``overlapped`` (the same phases overlapped in time as an
operator does by hand: the trolley starts early enough that it reaches the first stack, less a
fixed safety margin, when the lift ends, and lowering starts once the trolley is past the last
stack by the margin). Both are re-simulated on the nonlinear model like the optimum.
"""

from __future__ import annotations

from crane_ocp.problems.scene.baselines import SceneBaseline, scene_baselines
from crane_ocp.problems.scene.checks import clearance_along
from crane_ocp.problems.scene.report import scene_report_section
from crane_ocp.problems.scene.results import SceneResult, SceneStart
from crane_ocp.problems.scene.solver import (
    SceneSolver,
    scene_intervals,
    scene_resolution,
    solve_scene,
)
from crane_ocp.problems.scene.spec import (
    CLEARANCE_TOLERANCE,
    START_NAMES,
    HoistLimits,
    Obstacle,
    Scene,
    TrolleyLimits,
    load_scene,
    scene_from_dict,
)

__all__ = ["CLEARANCE_TOLERANCE", "START_NAMES", "TrolleyLimits", "HoistLimits", "Obstacle",
           "Scene", "scene_from_dict", "load_scene", "SceneBaseline", "SceneStart",
           "SceneResult", "SceneSolver", "solve_scene", "scene_baselines", "clearance_along",
           "scene_report_section", "scene_intervals", "scene_resolution"]
