"""Time-optimal 3D transfers of the overhead crane of Ban et al. (2005), with and without the
Lyapunov motor constraints (30)-(32), and the link to Hong et al.'s pendulum problem.

Transfers
---------
:func:`crane3d_problem` states the move of :func:`~crane_ocp.models.overhead_crane` (16)
from ``(x0, y0, l0)`` at rest to ``(x1, y1, l1)`` at rest with the load hanging still (zero
swing and swing rate in both directions), all three drives moving at once, in minimum time,
with motor voltage bounds and optional speed, acceleration and rope-length bounds. Every
variant has the same two free-duration stages of ``intervals / 2`` control intervals each,
so the variants are discretised alike and differ only by their constraints:

``"unconstrained"``
    No motor constraint in either stage (the stage boundary is only a grid node).
``"lyapunov-braking"``
    A drive stage without constraints, then a braking stage in which (30)-(32),
    ``x_v x_v' <= 0`` for every motor, hold (:func:`crane_ocp.lyapunov.motor_path_constraints`,
    imposed at both ends of every interval).
``"lyapunov-consistent"``
    An accelerating stage in which every motor's speed and acceleration share their sign
    (``x_v x_v' >= 0``), then a braking stage with (30)-(32): the speed of each motor rises in
    magnitude, then falls, without notches (the 3D analogue of bang-off-bang).

Why the consistent variant is stated with linear constraints. From rest, ``|x_v|``
non-decreasing and then non-increasing lets a speed never change sign (it would have to pass
through zero, and ``|x_v|`` cannot return to zero in the first stage nor leave it in the
second), so it keeps the sign ``s_v = sign(target - start)`` of its axis, and an axis that
does not move never moves. The product inequalities are therefore equivalent to the linear
ones ``s_v x_v >= 0`` (node bounds) and ``s_v x_v' >= 0`` (first stage), ``s_v x_v' <= 0``
(second stage) at the left end of every interval, with ``x_v' = (r K u - x_v)/tau``; under a
constant voltage ``x_v`` moves monotonically and ``x_v'`` keeps its sign on the interval, so
these hold on whole intervals. IPOPT solves this form in about a hundred iterations from the
default guess; in the product form it took several hundred to over a thousand and ended in
different local optima.

Starting the constrained variants (:data:`~crane_ocp.problems.crane3d.solver.STRATEGIES`).
Both start from the unconstrained optimum, which :meth:`Crane3DSolver.compare` computes first.
Every transfer ends braking, so the braking variant's minimum time is stated in the linear
form too, with the speed signs in which the unconstrained optimum ends (a restriction of
(30)-(32) to one sign pattern: its optimum is feasible for the products, and started there the
product form stays at it), and started from the unconstrained optimum re-gridded so that the
braking stage is that optimum's own braking tail (the last nodes after which every motor
satisfies (30)-(32)). The consistent variant starts from the unconstrained optimum as it is,
with IPOPT's adaptive barrier update, which also halves the iterations of the unconstrained
re-solve from a faster variant. For (0, 0, 15) -> (30, 5, 15) at N = 100 this takes the braking
variant from 153 to 22 iterations (its time 4e-7 s shorter), the unconstrained re-solve from
23 to 12, and the consistent variant from three starts and 176 iterations to one start and 31,
at a faster local optimum (14.0865 s instead of 14.1132 s). The grid problem still has many
local optima (from different starts and barrier settings the consistent variant of that move
reached 14.0830 ... 15.9 s), so the start is a good one, not a certificate: on other moves the
single start was as fast as the multi-start (to 1e-6 s) or faster by up to 1e-4 s, but slower
by 0.015 s on the same move at N = 60 and by 0.002 s on (0, 0, 20) -> (20, 10, 12) at N = 40.
``strategy="previous"`` restores the product form and the multi-start (and either variant
falls back to it when its warm solve fails).

Bounds on whole intervals. Under a constant voltage a drive's speed moves monotonically and
its acceleration decays in magnitude, so speed bounds at the nodes and acceleration bounds at
the left end of every interval hold on the whole interval. Rope-length bounds are imposed at
the nodes only: where the rope speed changes sign inside an interval the rope can pass a bound
between nodes (the dense violation is reported).

Why a second, lexicographic solve. The time is usually decided by one axis (for the default
move the hoist: its voltage is bang-bang, one switch); the other axes have slack and their
minimum-time voltages are not unique, so their "structure" would be an accident of the
solver. :class:`Crane3DSolver` therefore solves (1) minimum time ``T*``, then (2) minimum
control effort ``integral of (u_x^2 + u_y^2 + u_z^2) dt`` (V^2 s) subject to the same
constraints and the total time ``T* (1 + EFFORT_TIME_SLACK)`` (relative slack 1e-6: at exactly
``T*`` the deciding axis has a single feasible control and the NLP is degenerate). The stage
boundary stays free and the total is pinned by a clock state; the braking stage of
``"lyapunov-braking"`` is stated in (2) by the linear constraints with the speed signs found in
(1). The reported structure per axis is that of (2), the reported minimum time that of (1).

Local optima. The grid problem has local optima: with free stage durations IPOPT may or may
not put a node on the switch of the deciding axis (a few ms apart at N = 200), and a
constrained variant can then come out faster than the unconstrained one.
:meth:`Crane3DSolver.compare` re-solves the unconstrained problem from such a variant (whose
solution is feasible for it), so no variant is reported faster than the unconstrained one
beyond IPOPT's accuracy (:data:`TIME_TOLERANCE`).

Exactness of the motor constraints. The NLP propagates (16) by RK4, which differs from the
exact drive solution ``x_v(t) = rKu + (x_v(0) - rKu) e^{-t/tau}`` by the RK4 error (about
``1e-7 m/s`` per interval at N = 100). Where a speed is braked to exactly zero at a node, the
exact motion overshoots zero by that much, and ``x_v x_v'`` is positive by ``~1e-6 m^2/s^3``.
The reported voltages are therefore the optimised ones *projected* interval by interval, along
the exact drive solution, onto the voltages for which the constraints of each stage hold on
the whole interval (:func:`crane_ocp.lyapunov.limit_voltage` with ``sample_time`` in braking
stages; no deceleration below the holding voltage in accelerating stages). The projection
moves the voltages by the RK4 error only (reported as ``voltage_correction_max_V``, below
1e-3 V at N = 100); after it the constraints hold under dense CVODES re-simulation
(:data:`CHECK_TOLERANCE`) to about 1e-11 m^2/s^3, and the violation of the unprojected voltages
is reported beside it.

Reports. :class:`Crane3DResult` re-simulates the projected voltages by CVODES on (16) and,
from the mapped initial state (:func:`spherical_state`), on the fully nonlinear
:func:`~crane_ocp.models.spherical_crane`, followed by one free pendulum period at 0 V; the
residual swing is the largest total swing angle in that free period. :class:`Crane3DComparison`
holds the variants and their time costs against the unconstrained optimum. On (16) the residual
is the grid error (about 1e-5 deg at N = 100). On the spherical crane it is larger (0.4 deg for
the default move): the time-optimal move swings by about 15 deg, and (16) drops the term
``l'' (X - x)/l`` (assumption 3 of Ban et al.), which the hoist's bang-bang makes large; the
optimum even moves the hoist when the rope length is the same at both ends, because in (16)
the rope length tunes the pendulum. With the hoist held and swings of a few degrees the two
models agree to about 1e-3 of the swing.

Modules
-------
:mod:`~crane_ocp.problems.crane3d.spec`
    Variants, tolerances, rest states, :class:`Crane3DSpec` and :func:`crane3d_spec`.
:mod:`~crane_ocp.problems.crane3d.formulation`
    :func:`crane3d_problem`: the stages and motor constraints of every variant.
:mod:`~crane_ocp.problems.crane3d.results`
    :class:`Crane3DResult`, :class:`Crane3DComparison`, :class:`AxisStructure`.
:mod:`~crane_ocp.problems.crane3d.checks`
    Projection of the voltages, re-simulation and the checks of a result.
:mod:`~crane_ocp.problems.crane3d.solver`
    :class:`Crane3DSolver`, :func:`solve_crane3d`, :func:`compare_crane3d`.
:mod:`~crane_ocp.problems.crane3d.link`
    :func:`pendulum_link`, :class:`LinkSolver`, :func:`link_study`.

Link to the pendulum
--------------------
:func:`pendulum_link` solves, on (16), the trolley alone (girder and hoist voltages 0, fixed
rope) from rest to the full speed ``vmax`` with zero swing (``X - x = 0``, ``X' = x'``), with
the acceleration bound ``|x''| <= a_max`` (or ``0 <= x'' <= a_max``) as a path constraint and a
voltage limit that does not bind (``r K V >= vmax + tau a_max``): it is Hong et al.'s problem
(7)-(9), because (16) gives ``phi'' + (g/l) phi = -x''/l`` for ``phi = (X - x)/l`` and the
voltage ``u = (tau x'' + x')/(r K)`` realises any admissible acceleration.

The grid solution has piecewise-constant *voltage*, so on an arc where the acceleration bound
is active the acceleration is ``a_max`` only at the left end of each interval and relaxes as
``e^{-t/tau}`` inside it: the grid optimum is slower by ``O(h/tau)``, and its accuracy is
first order. At l = 20 m, vmax = 3 m/s, a_max = 1 m/s^2, tau = 0.5 s and N = 100 the grid's
final time is 0.12 s (bang-bang) / 0.09 s (bang-off-bang) too long, halving with every
doubling of N, and its angles (switches read to half an interval) are within 0.1 rad
(bang-bang: xi 0.046, eta 0.008 rad).
:func:`pendulum_link` then *refines* with the general
:func:`~crane_ocp.structure.refine`: the arc detector finds where the acceleration constraint
holds the voltage (``A+``/``A-``/``A0``) and where the voltage is on its bound (``V+``/``V-``),
and the refinement solves one stage per arc with free durations, the voltage on an
acceleration arc following the law that keeps the acceleration exactly on its bound
(``u = (tau a + x')/(rK)``, affine in time), propagated by CVODES at 1e-12. The refined angles match
Hong's closed forms to about 1e-10 rad (tested to 1e-6), independently confirmed by exact
propagation of Hong's pendulum over the refined arcs, and the refined voltage (extreme at the
arc ends) is checked against its limit. Without binding the time constant changes nothing but
the grid error. When the voltage limit or the time constant make the voltage bind
(``r K V < vmax + tau a_max``), a ``V+`` arc (acceleration decaying) appears at the end, the
notch and middle arc shift, and the optimum is slower than Hong's; :func:`link_study`
tabulates this.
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
from crane_ocp.problems.crane3d.solver import Crane3DSolver, compare_crane3d, solve_crane3d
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

__all__ = [
    "VARIANTS",
    "LINK_MODES",
    "TIME_TOLERANCE",
    "EFFORT_TIME_SLACK",
    "CHECK_TOLERANCE",
    "TERMINAL_TOLERANCE",
    "Crane3DSpec",
    "AxisStructure",
    "Crane3DResult",
    "Crane3DComparison",
    "Crane3DSolver",
    "crane3d_spec",
    "crane3d_problem",
    "solve_crane3d",
    "compare_crane3d",
    "crane_state",
    "spherical_state",
    "axis_structure",
    "LinkArc",
    "PendulumLink",
    "LinkSolver",
    "pendulum_link",
    "link_study",
]
