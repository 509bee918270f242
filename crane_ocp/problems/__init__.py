"""Ready-made problems, one module per problem, each with a spec validated once and a result
on :class:`crane_ocp.results.Result`.

:mod:`~crane_ocp.problems.acceleration`
    Hong's acceleration problem (:class:`~crane_ocp.problems.acceleration.AccelerationSpec`).
:mod:`~crane_ocp.problems.transfer`
    Rest-to-rest transfers with a constant rope, and robust to the rope length.
:mod:`~crane_ocp.problems.hoisting`
    Transfers while hoisting.
:mod:`~crane_ocp.problems.hoisting_acceleration`
    Hong's hoisting case beside the double-stage pattern.
:mod:`~crane_ocp.problems.crane3d`
    Time-optimal 3D transfers and the link to the pendulum problem (a package).

The models of all of them are built once per process (:mod:`crane_ocp.problems.models`).
``ban_simulation``, ``robustness`` (now in :mod:`crane_ocp.studies`) and ``sensitivity`` (now
:mod:`crane_ocp.models.sensitivity`) are deprecated aliases here.
"""
