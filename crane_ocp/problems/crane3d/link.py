"""The link to Hong et al.'s pendulum problem: the trolley of (16) alone, from rest to
full speed with zero swing, grid and refined (see the package docstring)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import (
    InfeasibleProblemError,
    ValidityError,
    require_choice,
    require_integer,
    require_positive,
)
from crane_ocp.models import GRAVITY
from crane_ocp.patterns import bang_bang_angles, bang_off_bang_angles
from crane_ocp.problem import FreeTime, Problem, Stage
from crane_ocp.problems import models
from crane_ocp.problems.crane3d.formulation import rate_constraint
from crane_ocp.problems.crane3d.spec import LINK_MODES, crane_state
from crane_ocp.results import Result
from crane_ocp.simulate import PiecewiseConstant, propagate_linear_pendulum
from crane_ocp.solution import Solution
from crane_ocp.structure import Structure, detect_structure
from crane_ocp.structure import refine as refine_structure
from crane_ocp.transcription import (
    CVODES,
    RK4,
    MultipleShooting,
    SolverOptions,
    TranscribedProblem,
    build,
)

__all__ = [
    "LinkArc",
    "PendulumLink",
    "LinkSolver",
    "pendulum_link",
    "link_study",
]


# ------------------------------------------------------------------ pendulum link
@functools.cache
def _swing_offset(model_name: str) -> ca.SX:
    """``X - x`` of (16) (cached: the same expression object keeps built problems reusable)."""
    model = models.crane()
    return model.x[6] - model.x[0]


@dataclass(frozen=True)
class LinkArc:
    """One arc of the pendulum link.

    Attributes
    ----------
    label : str
        ``"A+"``/``"A-"``: acceleration on its upper/lower bound; ``"A0"``: on the lower bound 0
        of bang-off-bang (coasting); ``"V+"``/``"V-"``: voltage on its bound; ``"~"``: neither
        (an interior arc).
    start, end : float
        Times (s).
    """

    label: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass(frozen=True, eq=False)
class PendulumLink(Result):
    """Hong's acceleration problem solved on the 3D crane (16), grid and refined.

    Attributes
    ----------
    mode : str
        ``"bang-bang"`` or ``"bang-off-bang"``.
    rope_length, max_speed, max_acceleration, voltage_limit, time_constant, gravity : float
        l (m), vmax (m/s), a_max (m/s^2), U (V), tau_x (s), g (m/s^2).
    drive_factor : float
        ``r_x K_x`` (m/(s V)).
    hong : tuple of float or None
        Hong's ``(xi, eta)`` (rad), ``None`` outside the closed form's validity.
    grid : Solution
        Grid solution on (16), piecewise-constant voltage.
    grid_arcs : tuple of LinkArc
    refined : Solution or None
        One stage per arc from :func:`~crane_ocp.structure.refine` (``None`` when the grid has
        an interior arc or the refinement was not asked for).
    refined_arcs : tuple of LinkArc
    refined_voltage_peak : float or None
        Largest ``|u|`` (V) of the refined voltage (at the arc ends, where it is extreme).
    refined_residual : float or None
        Largest of ``|x' - vmax|`` (m/s) and Hong's residual sway amplitude (rad) of the refined
        arcs by exact propagation of the linear pendulum (only with acceleration arcs).
    """

    mode: str
    rope_length: float
    max_speed: float
    max_acceleration: float
    voltage_limit: float
    time_constant: float
    gravity: float
    drive_factor: float
    hong: tuple[float, float] | None
    grid: Solution
    grid_arcs: tuple[LinkArc, ...]
    refined: Solution | None
    refined_arcs: tuple[LinkArc, ...]
    refined_voltage_peak: float | None
    refined_residual: float | None

    @property
    def omega(self) -> float:
        """``sqrt(g / l)`` (rad/s)."""
        return math.sqrt(self.gravity / self.rope_length)

    @property
    def voltage_binds(self) -> bool:
        """True when ``r K U < vmax + tau a_max``: at full speed the voltage cannot hold a_max."""
        return self.drive_factor * self.voltage_limit < (
            self.max_speed + self.time_constant * self.max_acceleration)

    @property
    def hong_final_time(self) -> float | None:
        """``(2 xi + eta) / w`` (s)."""
        if self.hong is None:
            return None
        return (2 * self.hong[0] + self.hong[1]) / self.omega

    @staticmethod
    def _sequence(arcs: Sequence[LinkArc]) -> str:
        return " ".join(a.label for a in arcs)

    @property
    def grid_sequence(self) -> str:
        return self._sequence(self.grid_arcs)

    @property
    def refined_sequence(self) -> str | None:
        return self._sequence(self.refined_arcs) if self.refined is not None else None

    def angles(self, which: str = "refined") -> tuple[float, float] | None:
        """``(xi, eta)`` (rad): ``w`` times the first two arc durations of a three-arc
        ``A+ * A+`` structure, else ``None``.

        Parameters
        ----------
        which : {"refined", "grid"}
            Read the refined solution or the grid solution.
        """
        arcs = self.refined_arcs if which == "refined" else self.grid_arcs
        if which == "refined" and self.refined is None:
            return None
        labels = [a.label for a in arcs]
        if len(arcs) != 3 or labels[0] != "A+" or labels[2] != "A+":
            return None
        return self.omega * arcs[0].duration, self.omega * arcs[1].duration

    def errors(self, which: str = "refined") -> dict[str, float] | None:
        """``|xi - xi_Hong|``, ``|eta - eta_Hong|`` (rad) and ``|T - T_Hong|`` (s), or None.

        Parameters
        ----------
        which : {"refined", "grid"}
            Compare the refined solution or the grid solution.
        """
        found, hong_time = self.angles(which), self.hong_final_time
        if found is None or self.hong is None or hong_time is None:
            return None
        solution = self.grid if which == "grid" or self.refined is None else self.refined
        return {"xi_rad": abs(found[0] - self.hong[0]), "eta_rad": abs(found[1] - self.hong[1]),
                "final_time_s": abs(solution.final_time - hong_time)}

    def _solves(self) -> tuple[Solution, ...]:
        return (self.grid,) if self.refined is None else (self.grid, self.refined)

    def _payload(self) -> dict[str, Any]:
        """Its entries in :meth:`as_dict` (beside success, status, certified)."""
        def arcs(items: Sequence[LinkArc]) -> list[dict[str, Any]]:
            return [{"label": a.label, "start_s": a.start, "end_s": a.end} for a in items]

        grid_angles, refined_angles = self.angles("grid"), self.angles("refined")
        return {
            "mode": self.mode, "rope_length_m": self.rope_length,
            "max_speed_m_s": self.max_speed, "max_acceleration_m_s2": self.max_acceleration,
            "voltage_limit_V": self.voltage_limit, "time_constant_s": self.time_constant,
            "voltage_binds": self.voltage_binds,
            "hong": None if self.hong is None else {
                "xi_rad": self.hong[0], "eta_rad": self.hong[1],
                "final_time_s": self.hong_final_time},
            "grid": {"intervals": sum(self.grid.intervals), "final_time_s": self.grid.final_time,
                     "sequence": self.grid_sequence, "arcs": arcs(self.grid_arcs),
                     "xi_rad": None if grid_angles is None else grid_angles[0],
                     "eta_rad": None if grid_angles is None else grid_angles[1],
                     "errors": self.errors("grid"), "status": self.grid.status.status},
            "refined": None if self.refined is None else {
                "final_time_s": self.refined.final_time, "sequence": self.refined_sequence,
                "arcs": arcs(self.refined_arcs),
                "xi_rad": None if refined_angles is None else refined_angles[0],
                "eta_rad": None if refined_angles is None else refined_angles[1],
                "errors": self.errors("refined"), "voltage_peak_V": self.refined_voltage_peak,
                "residual": self.refined_residual, "status": self.refined.status.status},
        }


def _link_arcs(structure: Structure, lower: float) -> tuple[LinkArc, ...]:
    """The trolley's arcs in the link's labels, read off the general structure: ``A+``/``A-``
    where the acceleration constraint holds the voltage on its upper/lower bound (``A0`` for
    the bound 0 of bang-off-bang), ``V+``/``V-`` on a voltage bound, ``~`` otherwise."""
    names = {"+": "V+", "-": "V-", ">": "A+", "<": "A0" if lower == 0.0 else "A-"}
    return tuple(LinkArc(label, start, end)
                 for label, start, end in structure.relabel("trolley_voltage", names, "~"))


class LinkSolver:
    """The pendulum link built once per acceleration mode, solved for many limits.

    Parameters
    ----------
    mode : {"bang-bang", "bang-off-bang"}
        Input constraint of Hong's problem: ``|u| <= a_max`` or ``0 <= u <= a_max``.
    intervals : int
        Grid intervals N.
    substeps : int
        RK4 steps per interval of the grid.
    intervals_per_arc : int
        Intervals of every arc of the refinement (CVODES at 1e-12, IPOPT at 1e-12 with a
        limited-memory Hessian).
    """

    def __init__(self, *, mode: str = "bang-bang", intervals: int = 100, substeps: int = 2,
                 intervals_per_arc: int = 4) -> None:
        self.mode = require_choice("mode", mode, LINK_MODES)
        self.intervals = require_integer("intervals", intervals, minimum=4)
        self.method = MultipleShooting(RK4(require_integer("substeps", substeps, minimum=1)))
        self.intervals_per_arc = require_integer("intervals_per_arc", intervals_per_arc,
                                                 minimum=1)
        self._grid: dict[float, TranscribedProblem] = {}
        # CVODES second-order sensitivities make exact Hessians slow; few variables here.
        self._refine_options = SolverOptions(tolerance=1e-12, constraint_tolerance=1e-12,
                                             hessian="limited-memory")

    def _lower(self, max_acceleration: float) -> float:
        """The lower acceleration bound (m/s^2) of the mode: ``-a_max`` or 0."""
        return -max_acceleration if self.mode == "bang-bang" else 0.0

    def grid_problem(self, *, rope_length: float, max_speed: float, max_acceleration: float,
                     voltage_limit: float, parameters: Mapping[str, float]) -> Problem:
        """The grid problem on (16): trolley only, rest to ``vmax`` with zero swing.

        Parameters
        ----------
        rope_length, max_speed, max_acceleration, voltage_limit, parameters
            As for :meth:`solve`, validated (``gravity`` in ``parameters`` sets the period).
        """
        omega = math.sqrt(parameters.get("gravity", GRAVITY) / rope_length)
        guess = max_speed / max_acceleration + math.pi / omega
        stage = Stage(
            duration=FreeTime(guess, upper=20 * (guess + 2 * math.pi / omega)),
            intervals=self.intervals,
            input_bounds={"trolley_voltage": (-voltage_limit, voltage_limit)},
            fixed_inputs={"girder_voltage": 0.0, "hoist_voltage": 0.0},
            state_bounds={"trolley_speed": (0.0, max_speed)},
            path_constraints=(rate_constraint(0, self._lower(max_acceleration), max_acceleration,
                                              "nodes"),),
            name="accelerate",
        )
        start = crane_state((0.0, 0.0, rope_length))
        return Problem(models.crane(), [stage], initial_state=start,
                       final_state={"trolley_speed": max_speed, "load_x_speed": max_speed},
                       final_constraints=[_swing_offset("crane")], parameters=dict(parameters))

    def solve(self, *, rope_length: float = 20.0, max_speed: float = 3.0,
              max_acceleration: float = 1.0, voltage_limit: float | None = None,
              time_constant: float | None = None, parameters: Mapping[str, float] | None = None,
              refine: bool = True) -> PendulumLink:
        """Solve the link for one set of limits (no rebuild for new limits or parameters).

        Parameters
        ----------
        rope_length : float
            l (m), > 0.
        max_speed, max_acceleration : float
            vmax (m/s) and a_max (m/s^2), > 0.
        voltage_limit : float, optional
            U (V); default twice ``(vmax + tau a_max)/(r K)``, which never binds.
        time_constant : float, optional
            tau_x (s), default the model's.
        parameters : mapping, optional
            Other :func:`~crane_ocp.models.overhead_crane` parameters.
        refine : bool
            Refine the grid's arc sequence (skipped when it has an interior arc).

        Returns
        -------
        PendulumLink

        Raises
        ------
        InfeasibleProblemError
            ``r K U <= vmax``: full speed is unreachable with that voltage (reached only
            asymptotically at ``r K U``).
        """
        length = require_positive("rope_length", rope_length)
        speed = require_positive("max_speed", max_speed)
        acceleration = require_positive("max_acceleration", max_acceleration)
        given = dict(parameters or {})
        if time_constant is not None:
            given["trolley_time_constant"] = require_positive("time_constant", time_constant)
        model = models.crane()
        vector = model.parameter_values(given)
        tau = float(vector[model.parameter_index("trolley_time_constant")])
        factor = float(vector[model.parameter_index("trolley_radius")]
                       * vector[model.parameter_index("trolley_gain")])
        gravity = float(vector[model.parameter_index("gravity")])
        if voltage_limit is None:
            limit = 2.0 * (speed + tau * acceleration) / factor
        else:
            limit = require_positive("voltage_limit", voltage_limit)
        if not factor * limit > speed:
            raise InfeasibleProblemError(
                "voltage_limit", f"r K U = {factor * limit:g} m/s must exceed max_speed = "
                f"{speed:g} m/s (the speed r K U is only reached asymptotically): unreachable",
                limit)
        try:
            angles = (bang_bang_angles if self.mode == "bang-bang" else bang_off_bang_angles)(
                rope_length=length, max_speed=speed, max_acceleration=acceleration,
                gravity=gravity)
            hong: tuple[float, float] | None = (float(angles[0]), float(angles[1]))
        except ValidityError:
            hong = None
        problem = self.grid_problem(rope_length=length, max_speed=speed,
                                    max_acceleration=acceleration, voltage_limit=limit,
                                    parameters=given)
        if acceleration not in self._grid:
            self._grid[acceleration] = build(problem, self.method)
        grid = self._grid[acceleration].solve(problem=problem)
        lower = self._lower(acceleration)
        arcs = _link_arcs(detect_structure(grid), lower)
        refined_arcs: tuple[LinkArc, ...]
        refined, refined_arcs, peak, residual = None, (), None, None
        refinable = grid.success and all(a.label != "~" for a in arcs)
        if refine and refinable:
            refinement = refine_structure(grid, intervals_per_arc=self.intervals_per_arc,
                                          method=MultipleShooting(CVODES()),
                                          options=self._refine_options)
            refined = refinement.solution
            refined_arcs = _link_arcs(refinement.structure, lower)
            _, voltage = refined.sample("trolley_voltage", grid="dense", points_per_interval=2)
            peak = float(np.max(np.abs(voltage)))
            residual = _closed_form_residual(refined_arcs, acceleration, lower, length,
                                             speed, gravity)
        return PendulumLink(self.mode, length, speed, acceleration, limit, tau, gravity, factor,
                            hong, grid, arcs, refined, refined_arcs, peak, residual)


def _closed_form_residual(arcs: Sequence[LinkArc], acceleration: float, lower: float,
                          length: float, speed: float, gravity: float) -> float | None:
    """Terminal residual of acceleration-only arcs by exact propagation of Hong's pendulum."""
    levels = {"A+": acceleration, "A-": lower, "A0": 0.0}
    if not all(a.label in levels for a in arcs):
        return None
    result = propagate_linear_pendulum(
        PiecewiseConstant([a.duration for a in arcs], [levels[a.label] for a in arcs]),
        length, gravity)
    return float(max(abs(result.speed - speed), result.residual_amplitude))


def pendulum_link(*, mode: str = "bang-bang", rope_length: float = 20.0, max_speed: float = 3.0,
                  max_acceleration: float = 1.0, voltage_limit: float | None = None,
                  time_constant: float | None = None, intervals: int = 100,
                  parameters: Mapping[str, float] | None = None,
                  refine: bool = True) -> PendulumLink:
    """Hong's acceleration problem on the 3D crane, grid and refined: :meth:`LinkSolver.solve`
    of a new :class:`LinkSolver` (module docstring).

    Parameters
    ----------
    mode, intervals
        Of :class:`LinkSolver`.
    rope_length, max_speed, max_acceleration, voltage_limit, time_constant, parameters, refine
        Of :meth:`LinkSolver.solve`.
    """
    return LinkSolver(mode=mode, intervals=intervals).solve(
        rope_length=rope_length, max_speed=max_speed, max_acceleration=max_acceleration,
        voltage_limit=voltage_limit, time_constant=time_constant, parameters=parameters,
        refine=refine)


def link_study(
    cases: Sequence[tuple[float, float | None]],
    *,
    mode: str = "bang-bang",
    rope_length: float = 20.0,
    max_speed: float = 3.0,
    max_acceleration: float = 1.0,
    intervals: int = 100,
    progress: Callable[[str], None] | None = None,
) -> tuple[PendulumLink, ...]:
    """The link for several ``(time_constant (s), voltage_limit (V or None))`` pairs, one
    grid NLP and one refinement NLP per arc count serving every case.

    Parameters
    ----------
    cases : sequence of (float, float or None)
        ``(time_constant (s), voltage_limit (V) or None)`` pairs.
    mode, intervals
        Of :class:`LinkSolver`.
    rope_length, max_speed, max_acceleration
        Of :meth:`LinkSolver.solve`.
    progress : callable, optional
        Called with a message before every case.

    Returns
    -------
    tuple of PendulumLink
        In the order of ``cases``; compare ``refined.final_time`` with ``hong_final_time`` and
        the sequences: a ``V+`` arc appears where :attr:`PendulumLink.voltage_binds`.
    """
    solver = LinkSolver(mode=mode, intervals=intervals)
    out = []
    for i, (tau, limit) in enumerate(cases):
        if progress is not None:
            progress(f"link [{i + 1}/{len(cases)}] tau = {tau:g} s, U = {limit} V")
        out.append(solver.solve(rope_length=rope_length, max_speed=max_speed,
                                max_acceleration=max_acceleration, voltage_limit=limit,
                                time_constant=tau))
    return tuple(out)
