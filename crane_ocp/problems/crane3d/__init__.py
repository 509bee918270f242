"""Time-optimal 3D transfers of the overhead crane of Ban et al. (2005), with and without the
Lyapunov motor constraints (30)-(32), and the link to Hong et al.'s pendulum problem. The
figures measured for the choices below are in ``docs/crane3d.md``.

Transfers
---------
:func:`crane3d_problem` moves :func:`~crane_ocp.models.overhead_crane` (16) from
``(x0, y0, l0)`` at rest to ``(x1, y1, l1)`` at rest with the load hanging still, all three
drives at once, in minimum time, with motor voltage bounds and optional speed, acceleration
and rope-length bounds. Every variant has the same two free-duration stages of
``intervals / 2`` control intervals, so the variants differ only by their constraints:
``"unconstrained"`` (none; the stage boundary is only a grid node), ``"lyapunov-braking"`` (a
free drive stage, then a braking stage with (30)-(32), ``x_v x_v' <= 0`` for every motor at
both ends of every interval, :func:`crane_ocp.lyapunov.motor_path_constraints`) and
``"lyapunov-consistent"`` (an accelerating stage with ``x_v x_v' >= 0``, then the braking
stage: each speed rises in magnitude, then falls, without notches; the 3D bang-off-bang).

Linear form. From rest, ``|x_v|`` non-decreasing then non-increasing lets a speed never
change sign, so it keeps ``s_v = sign(target - start)`` and an axis that does not move never
moves: the products are equivalent to ``s_v x_v >= 0`` (node bounds), ``s_v x_v' >= 0``
(first stage) and ``s_v x_v' <= 0`` (second stage) at the left end of every interval, with
``x_v' = (r K u - x_v)/tau``; under a constant voltage these hold on whole intervals, and
IPOPT solves this form far faster than the products. Every transfer ends braking, so the
braking variant is solved in the linear form too, with the speed signs in which the
unconstrained optimum ends (a restriction of (30)-(32) to one sign pattern: its optimum is
feasible for the products, and started there the product form stays at it).

Starts: the unconstrained optimum comes first and starts the constrained variants
(:data:`~crane_ocp.problems.crane3d.solver.STRATEGIES`). The grid problem has many local
optima, so a start is a good one, not a certificate. A constrained variant that comes out
faster than the unconstrained one triggers a re-solve of the unconstrained problem from it, so
none is reported faster beyond IPOPT's accuracy (:data:`TIME_TOLERANCE`).

From a measured state, ``initial_state`` (states of (16), e.g. :func:`crane_state` with the
drives' speeds and the load's swing) is posed by the pipeline over the rest at ``start``; the
results re-simulate from it
(:data:`~crane_ocp.problems.crane3d.solver.MOVING_VARIANTS` take one).

Bounds hold on whole intervals: under a constant voltage a speed is monotone and its
acceleration decays, so node speed bounds and left-end acceleration bounds suffice. Rope
length bounds hold at the nodes only (the dense violation is reported).

Minimum effort. The time is usually decided by one axis; the others have slack and their
minimum-time voltages are not unique. So (1) minimum time ``T*`` is followed by (2) minimum
``integral sum u_v^2 dt`` (V^2 s) at total time ``T* (1 + EFFORT_TIME_SLACK)``
(:class:`Crane3DEffortFamily`). The reported structure per axis is that of (2), the minimum
time that of (1).

Exactness. The NLP propagates (16) by RK4, off the exact
``x_v(t) = rKu + (x_v(0) - rKu) e^{-t/tau}`` by its truncation error, so a speed braked to zero
at a node overshoots and ``x_v x_v'`` is slightly positive. The reported voltages are the
optimised ones projected interval by interval, along the exact drive solution, onto those for
which each stage's constraints hold on the whole interval
(:func:`crane_ocp.lyapunov.limit_voltage` with ``sample_time`` when braking; no deceleration
below the holding voltage when accelerating); after it the constraints hold under dense
CVODES re-simulation (:data:`CHECK_TOLERANCE`).

Reports. :class:`Crane3DResult` re-simulates the projected voltages by CVODES on (16) and,
from the mapped state (:func:`spherical_state`), on the nonlinear
:func:`~crane_ocp.models.spherical_crane`, followed by one free pendulum period at 0 V (the
residual swing is the largest swing angle in it). (16) drops ``l'' (X - x)/l`` (assumption 3
of Ban et al.), so the two differ most where the hoist moves fast. :class:`Crane3DComparison`
holds the variants and their time costs.

Link to the pendulum
--------------------
:func:`pendulum_link` solves on (16) the trolley alone (girder and hoist at 0 V, fixed rope)
from rest to ``vmax`` with zero swing, ``|x''| <= a_max`` (or ``0 <= x'' <= a_max``) as a path
constraint and a voltage limit that does not bind (``r K V >= vmax + tau a_max``): Hong et
al.'s problem (7)-(9), since (16) gives ``phi'' + (g/l) phi = -x''/l`` for
``phi = (X - x)/l``. The grid's voltage is piecewise constant, so on an acceleration arc the
acceleration relaxes as ``e^{-t/tau}`` inside each interval and the grid is slower by
``O(h/tau)``. :func:`~crane_ocp.structure.refine` then solves one stage per detected arc
(``A+``/``A-``/``A0``: the acceleration on its bound, ``u = (tau a + x')/(rK)``; ``V+``/``V-``:
the voltage on its bound) by CVODES at 1e-12, confirmed by exact propagation of Hong's
pendulum over the refined arcs. When the voltage binds (``r K V < vmax + tau a_max``) a ``V+``
arc appears at the end and the optimum is slower than Hong's; :func:`link_study` tabulates
this.

Modules: :mod:`~crane_ocp.problems.crane3d.spec` (variants, tolerances, :func:`crane3d_spec`),
:mod:`~crane_ocp.problems.crane3d.formulation` (stages and motor constraints),
:mod:`~crane_ocp.problems.crane3d.solver` (the families, :class:`Crane3DSolver`),
:mod:`~crane_ocp.problems.crane3d.results` (results, projection and checks),
:mod:`~crane_ocp.problems.crane3d.link` (the pendulum link).
"""

from crane_ocp.problems.crane3d.formulation import crane3d_problem
from crane_ocp.problems.crane3d.link import (
    LinkArc,
    LinkSolver,
    PendulumLink,
    link_study,
    pendulum_link,
)
from crane_ocp.problems.crane3d.results import (
    AxisStructure,
    Crane3DComparison,
    Crane3DResult,
    axis_structure,
)
from crane_ocp.problems.crane3d.solver import (
    Crane3DEffortFamily,
    Crane3DFamily,
    Crane3DSolver,
    compare_crane3d,
    solve_crane3d,
)
from crane_ocp.problems.crane3d.spec import (
    CHECK_TOLERANCE,
    EFFORT_TIME_SLACK,
    LINK_MODES,
    TERMINAL_TOLERANCE,
    TIME_TOLERANCE,
    VARIANTS,
    Crane3DSpec,
    crane3d_spec,
    crane_state,
    spherical_state,
)

__all__ = ["VARIANTS", "LINK_MODES", "TIME_TOLERANCE", "EFFORT_TIME_SLACK", "CHECK_TOLERANCE",
           "TERMINAL_TOLERANCE", "Crane3DSpec", "AxisStructure", "Crane3DResult",
           "Crane3DComparison", "Crane3DFamily", "Crane3DEffortFamily", "Crane3DSolver",
           "crane3d_spec", "crane3d_problem", "solve_crane3d", "compare_crane3d", "crane_state",
           "spherical_state", "axis_structure", "LinkArc", "PendulumLink", "LinkSolver",
           "pendulum_link", "link_study"]
