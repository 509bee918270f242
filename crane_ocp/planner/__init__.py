"""Closed-loop re-planning: the certified time-optimal plan from a measured state, fast.

A planner is built once for a problem family; ``plan(state, target)`` returns a :class:`Plan`
(accelerations per arc, switch times, the path that made it, whether it is certified and why):

>>> from crane_ocp.planner import TransferPlanner
>>> planner = TransferPlanner(rope_length=20.0, max_speed=3.0, max_acceleration=1.0)
>>> first = planner.plan((0.0, 0.0, 0.0, 0.0), 50.0)               # the pipeline (seconds)
>>> again = planner.plan(first.state(6.0), 50.0, elapsed=6.0)      # the warm path (sub-ms)
>>> again.path, round(first.final_time - 6.0 - again.final_time, 9)
('warm', 0.0)

Design note
-----------
Three paths, tried in this order, written once in :class:`Planner`:

1. **warm**: the last certified plan's structure (its arc sequence: bang arcs ``+``/``-``,
   cruises ``0*`` on a speed bound), minus the finished arcs and with the current one shortened
   by the elapsed time, is the switching-time problem ``min sum(h)`` subject to the terminal
   conditions and the cruise entries. Its KKT system is solved by Newton with a fixed step cap,
   on one CasADi SX expression graph per arc sequence (built once and cached: exact sin/cos
   propagation of the linear pendulum, the Hessian of the Lagrangian by CasADi, no grid and no
   Python loop over arcs at run time). A state in a cruise below its bound gets a bang arc back
   to the bound first. The certificate (terminal conditions by exact propagation to 1e-9
   scaled, no vanishing arc, the speed bounds at every arc end, the minimum principle's sign of
   the switching function, built from the KKT multipliers, at 24 points of every arc, and the
   sign of every cruise entry's multiplier) decides; a failure is a structure change.
2. **full**: the shared pipeline (:mod:`crane_ocp.problems.pipeline`) from the measured state;
   its certified refined structure becomes the next warm start (polished by the same Newton).
3. **fallback**: when neither gives a certified plan (or the full path is not allowed in the
   cycle): the last valid plan replayed from the new state if it still reaches the target
   within :data:`~crane_ocp.planner.planners.FALLBACK_TOLERANCE` (scaled), else a ZV-shaped
   speed change (to rest for the transfer, to the target speed for the acceleration). Never
   certified; the status says why.

The same expressions are what the code generator of the C and Structured Text planner emits
(:func:`crane_ocp.planner.switching.switching_functions`: ``kkt`` and ``check``).

Another family is one subclass of :class:`Planner` with its hooks: ``start`` (the measured
state to the model's state), ``goal``, ``parameters`` (the switching functions' parameter
vector), ``solve_full`` (its pipeline family) and ``shaped_stop``; and, where its model is not
the linear pendulum on a trolley, its own arc propagation in
:mod:`~crane_ocp.planner.switching` (``_chain``, the one place that knows the model):

- a jerk limit makes the acceleration a state and the arcs polynomial in time (one more
  state, the same affine composition and Newton);
- hoisting makes the rope length a state, so exact propagation is lost: an RK4 or CVODES
  integrator inside the same expression graph, the same Newton;
- the double pendulum has two rotations instead of one (a 6-state affine map);
- the 3D crane is two planar pendulums on independent axes with a shared final time (one
  sequence per axis, one Newton on both).

:class:`Plan`, :class:`Planner`, :class:`TransferPlanner`, :class:`AccelerationPlanner`.
"""

from __future__ import annotations

from crane_ocp.planner.planners import AccelerationPlanner, Plan, Planner, TransferPlanner

__all__ = ["Plan", "Planner", "TransferPlanner", "AccelerationPlanner"]
