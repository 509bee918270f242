"""Solver options and initial guesses, validated in one place."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from crane_ocp.errors import (
    InvalidParameterError,
    require_choice,
    require_finite,
    require_integer,
    require_positive,
)

__all__ = ["SolverOptions", "Guess", "SOLVERS", "CLOSE_START"]

#: IPOPT options of a start close to the optimum (:attr:`SolverOptions.close_start`).
CLOSE_START: dict[str, Any] = {"mu_init": 1e-5, "mu_strategy": "adaptive", "bound_push": 1e-8,
                               "bound_frac": 1e-8}

#: NLP solvers :class:`SolverOptions` accepts.
SOLVERS = ("ipopt", "fatrop")


@dataclass(frozen=True)
class SolverOptions:
    """NLP solver options (IPOPT, or Fatrop with an IPOPT fallback), validated in one place.

    Parameters
    ----------
    solver : {"ipopt", "fatrop"}
        ``"ipopt"`` (the default): IPOPT on the block-major NLP with the assembled exact
        derivatives. ``"fatrop"``: CasADi's structure-exploiting interior-point solver Fatrop
        on a stage-wise reordering of the same NLP (:mod:`crane_ocp.transcription.fatrop`);
        when Fatrop fails, the problem is solved again with IPOPT and the status says so.
        ``tolerance``, ``constraint_tolerance``, ``max_iterations`` and ``print_level``
        apply to both solvers (Fatrop needs ``hessian="exact"``); ``linear_solver``,
        ``bound_relax_factor`` and ``extra`` to IPOPT only. Fatrop has its own Riccati
        linear algebra and relaxes bounds by about 1e-8 with no option to turn that off: its
        point is projected onto the bounds and accepted only when the constraints then hold
        to ``max(constraint_tolerance, 1e-7)``, else IPOPT takes over.
    tolerance : float
        IPOPT ``tol`` (scaled NLP error).
    constraint_tolerance : float
        IPOPT ``constr_viol_tol`` (absolute constraint violation).
    max_iterations : int
        IPOPT ``max_iter``.
    print_level : int
        IPOPT ``print_level`` (0 silent ... 12).
    linear_solver : str
        IPOPT ``linear_solver`` (MUMPS ships with CasADi).
    hessian : {"exact", "limited-memory"}
        IPOPT ``hessian_approximation``.
    warm_start_multipliers : bool
        Pass the multipliers of a previous solution to IPOPT's warm start.
    bound_relax_factor : float
        IPOPT ``bound_relax_factor``. IPOPT's default (1e-8) relaxes every bound by that
        much, relative; a problem that is infeasible only because its input bounds leave no
        room (e.g. ``(0, 0)``) is then "solved" with inputs of 1e-8 and an enormous time.
        crane_ocp uses 0: the bounds are the user's, and infeasibility is reported as such.
    extra : mapping
        Further IPOPT options by name, passed unchanged.
    close_start : mapping
        IPOPT options over the others for a solve that starts close to the optimum
        (:meth:`~crane_ocp.transcription.TranscribedProblem.solve` with
        ``close_start=True``: a neighbouring solution, a closed form). The default starts the
        barrier at ``mu_init = 1e-5`` with the adaptive update and pushes the start only
        1e-8 into the bounds, instead of IPOPT's 0.1 and 1e-2, which move a good start away
        from the bounds where a bang-bang optimum lies: Hong's problem at N = 100 then takes
        5 iterations from its closed form or a neighbouring rope length, against 14 (bang-bang)
        and 41 (bang-off-bang) from a straight line.
    fatrop_extra : mapping
        Further Fatrop options by name (e.g. ``mu_init``), passed unchanged.
    scaling : bool
        For a problem that declares nominal magnitudes
        (:attr:`~crane_ocp.problem.Problem.scales` or a
        :attr:`~crane_ocp.problem.FreeTime.scale`; the ready-made acceleration and transfer
        problems do), IPOPT solves in scaled variables (the default): every stage duration
        divided by its ``FreeTime.scale``, else by the move time (the total of the duration
        guesses, s), every state and input by its nominal magnitude
        (:meth:`~crane_ocp.problem.Problem.nominal`), every constraint row divided by its
        largest gradient in those variables at the start, and the objective scaled up to a
        largest gradient of 1 where it is smaller. IPOPT's
        tolerances are then relative to the problem's own magnitudes: a micrometre move, a
        1e-7 s pulse beside a 0.45 s period or a 100 m/s target speed is solved as the
        paper's case is. The solution, multipliers and costates are returned in SI units
        either way. Fatrop solves the unscaled NLP.
    """

    tolerance: float = 1e-8
    constraint_tolerance: float = 1e-9
    max_iterations: int = 3000
    print_level: int = 0
    linear_solver: str = "mumps"
    hessian: str = "exact"
    warm_start_multipliers: bool = True
    bound_relax_factor: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict)
    solver: str = "ipopt"
    fatrop_extra: Mapping[str, Any] = field(default_factory=dict)
    close_start: Mapping[str, Any] = field(default_factory=lambda: dict(CLOSE_START))
    scaling: bool = True

    def __post_init__(self) -> None:
        require_choice("SolverOptions.solver", self.solver, SOLVERS)
        require_positive("SolverOptions.tolerance", self.tolerance)
        require_positive("SolverOptions.constraint_tolerance", self.constraint_tolerance)
        require_integer("SolverOptions.max_iterations", self.max_iterations, minimum=1)
        require_integer("SolverOptions.print_level", self.print_level, minimum=0)
        require_finite("SolverOptions.bound_relax_factor", self.bound_relax_factor)
        if self.bound_relax_factor < 0:
            raise InvalidParameterError("SolverOptions.bound_relax_factor", "must be >= 0",
                                        self.bound_relax_factor)
        if self.hessian not in ("exact", "limited-memory"):
            raise InvalidParameterError(
                "SolverOptions.hessian", "must be 'exact' or 'limited-memory'", self.hessian)
        if self.solver == "fatrop" and self.hessian != "exact":
            raise InvalidParameterError(
                "SolverOptions.hessian", "must be 'exact' with solver='fatrop' (CasADi's Fatrop "
                "interface has no quasi-Newton Hessian)", self.hessian)

    def ipopt(self, close_start: bool = False) -> dict[str, Any]:
        """The options dictionary for ``casadi.nlpsol``.

        Parameters
        ----------
        close_start : bool
            Add :attr:`close_start` over the other options.
        """
        ipopt = {**self._common(), "linear_solver": self.linear_solver,
                 "hessian_approximation": self.hessian,
                 "bound_relax_factor": self.bound_relax_factor, "sb": "yes", **self.extra}
        if close_start:
            ipopt.update(self.close_start)
        return {"ipopt": ipopt, "print_time": False, "error_on_fail": False}

    def fatrop(self) -> dict[str, Any]:
        """The options dictionary for ``casadi.nlpsol`` with the ``fatrop`` plugin (without
        the per-row ``equality`` flags, which the transcription adds)."""
        return {"fatrop": {**self._common(), **self.fatrop_extra},
                "structure_detection": "auto", "print_time": False, "error_on_fail": False}

    def _common(self) -> dict[str, Any]:
        return {"tol": self.tolerance, "constr_viol_tol": self.constraint_tolerance,
                "max_iter": self.max_iterations, "print_level": self.print_level}


@dataclass(frozen=True)
class Guess:
    """Initial guess: any field left ``None`` is filled by the default rule.

    Parameters
    ----------
    durations : array_like, shape (n_stages,)
        Stage durations (s).
    states : array_like, shape (nx, n_nodes)
        States at the nodes.
    inputs : array_like, shape (nu, n_intervals)
        Inputs on the intervals.
    """

    durations: Any = None
    states: Any = None
    inputs: Any = None
