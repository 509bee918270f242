"""IPOPT backend: the NLP in scaled variables ``w = d * v``, rows ``r * g`` and objective
``s * f`` (:meth:`IpoptBackend.scaling`; ``d``, ``r``, ``s`` are NLP parameters after the
model's, so one solver serves every scaling), with the assembled derivatives. A failed scaled
solve is solved again unscaled; a second solver starts close to the optimum (built on first
use, :attr:`SolverOptions.close_start`)."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.problem import FreeTime, Problem
from crane_ocp.solution import Solution, SolverStatus
from crane_ocp.transcription.nlp import BACKENDS, Backend, TranscribedProblem

__all__ = ["IpoptBackend", "SCALE_LIMIT"]

#: Largest factor by which a constraint row or the objective is scaled up or down.
SCALE_LIMIT = 1e8


def _is_unit(scaling: tuple[np.ndarray, np.ndarray, float]) -> bool:
    """Whether ``(d, r, s)`` scales nothing."""
    d, r, sf = scaling
    return sf == 1.0 and bool(np.all(d == 1.0)) and bool(np.all(r == 1.0))


def _scaled_nonzeros(matrix: ca.MX, rows: ca.MX, cols: ca.MX) -> ca.MX:
    """``diag(rows) @ matrix @ diag(cols)`` on the nonzeros of ``matrix`` (its sparsity
    kept)."""
    sparsity = matrix.sparsity()
    if not matrix.nnz():
        return matrix
    i, j = sparsity.get_triplet()
    return ca.MX(sparsity, matrix.nz[:] * rows[i] * cols[j])


class IpoptBackend(Backend):
    """IPOPT on the scaled block-major NLP of the built problem ``transcribed``.

    Parameters
    ----------
    transcribed : TranscribedProblem
    solver, close_solver : casadi.Function, optional
        Loaded solvers (default and close-start; ``ValueError`` when they do not fit), else
        built on first use.
    build : bool
        Build ``solver`` now.
    """

    def __init__(self, transcribed: TranscribedProblem, solver: ca.Function | None = None,
                 close_solver: ca.Function | None = None, *, build: bool = True) -> None:
        self.transcribed = tp = transcribed
        self._scaled: tuple[dict[str, ca.MX], dict[str, ca.Function]] | None = None
        if solver is not None and (
                solver.nnz_in("x0") != tp.n_w or solver.nnz_in("lbg") != tp.n_g
                or solver.nnz_in("p") != tp.model.np + tp.n_w + tp.n_g + 1):
            raise ValueError("cached solver does not fit the problem")
        self._solver, self._close_solver = solver, close_solver
        if build:
            _ = self.solver

    @property
    def solver(self) -> ca.Function:
        if self._solver is None:
            self._solver = self._build()
        return self._solver

    def close_start_solver(self) -> ca.Function:
        """IPOPT with :attr:`SolverOptions.close_start` (built on first use, sharing the
        assembled derivatives; a problem loaded without one uses :attr:`solver`)."""
        if self._close_solver is None:
            if self.transcribed.nlp is None:
                return self.solver
            self._close_solver = self._build(close_start=True)
        return self._close_solver

    def _build(self, close_start: bool = False) -> ca.Function:
        if self._scaled is None:
            self._scaled = self._scaled_nlp()
        nlp, derivatives = self._scaled
        return ca.nlpsol("crane_ocp", "ipopt", nlp,
                         {**self.transcribed.options.ipopt(close_start), **derivatives})

    def _scaled_nlp(self) -> tuple[dict[str, ca.MX], dict[str, ca.Function]]:
        """The NLP in scaled variables and its assembled derivatives."""
        tp = self.transcribed
        nlp = tp.nlp
        if nlp is None:  # pragma: no cover - a loaded problem comes with its solvers
            raise RuntimeError("internal: no symbolic NLP to build IPOPT from")
        jac_g, hess_lag = tp.derivatives()
        n_w, n_g, n_p = tp.n_w, tp.n_g, tp.model.np
        v = ca.MX.sym("v", n_w)
        Q = ca.MX.sym("Q", n_p + n_w + n_g + 1)
        P, d = Q[:n_p], Q[n_p:n_p + n_w]
        r, sf = Q[n_p + n_w:n_p + n_w + n_g], Q[n_p + n_w + n_g]
        w = d * v
        # f and g as separate calls: IPOPT's f and grad_f would otherwise evaluate every
        # interval's integration along with the objective
        f = ca.Function("nlp_f_w", [nlp["x"], nlp["p"]], [nlp["f"]])(w, P)
        g = ca.Function("nlp_g_w", [nlp["x"], nlp["p"]], [nlp["g"]])(w, P)
        scaled = {"x": v, "p": Q, "f": sf * f, "g": r * g}
        g_w, jac = jac_g(w, P)
        derivatives = {"jac_g": ca.Function(
            "nlp_jac_g", [v, Q], [r * g_w, _scaled_nonzeros(jac, r, d)], ["x", "p"],
            ["g", "jac_g_x"])}
        if hess_lag is not None:
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
            hess = hess_lag(w, P, sf * lam_f, r * lam_g)
            derivatives["hess_lag"] = ca.Function(
                "nlp_hess_l", [v, Q, lam_f, lam_g], [_scaled_nonzeros(hess, d, d)],
                ["x", "p", "lam_f", "lam_g"], ["hess"])
        return scaled, derivatives

    def _nominal(self, problem: Problem) -> np.ndarray:
        """Variable scales ``d`` (n_w,): stage durations by their :attr:`FreeTime.scale`, else
        the total of the duration guesses (s), states and inputs by their nominal magnitudes,
        the method's variables by :meth:`Method.extra_scales`."""
        tp = self.transcribed
        guesses = np.array([s.duration_guess for s in problem.stages], dtype=float)
        total = float(np.sum(guesses[np.isfinite(guesses)])) or 1.0
        durations = np.array([s.duration.scale if isinstance(s.duration, FreeTime)
                              and s.duration.scale is not None else total
                              for s in problem.stages], dtype=float)
        states = np.array([problem.nominal(name) for name in tp.model.state_names])
        inputs = np.array([problem.nominal(name) for name in tp.model.input_names])
        extra = np.asarray(tp.method.extra_scales(problem, states), dtype=float)
        return tp.pack({"durations": durations, "states": states[:, None],
                        "inputs": inputs[:, None], "extra": extra[:, None]})

    def scaling(self, problem: Problem, p: np.ndarray,
                x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(d, r, s)`` of a solve: variable scales (nominal magnitudes), row scales that
        make the largest gradient of every row 1 at the start ``x0`` (in the scaled
        variables, by a factor within ``[1 / SCALE_LIMIT, SCALE_LIMIT]``) and an objective
        scale that brings its largest gradient up to 1 where it is smaller. Unit scales
        without :attr:`SolverOptions.scaling` or for a problem that declares no nominal
        magnitudes (no :attr:`Problem.scales`, no :attr:`FreeTime.scale`).

        Parameters
        ----------
        problem : Problem
        p, x0 : numpy.ndarray, shapes (np,), (n_w,)
            Model parameter values, and the start.
        """
        tp = self.transcribed
        if not tp.options.scaling or not (problem.scales or any(
                isinstance(s.duration, FreeTime) and s.duration.scale is not None
                for s in problem.stages)):
            return np.ones(tp.n_w), np.ones(tp.n_g), 1.0
        d = self._nominal(problem)
        v0 = x0 / d
        unit = tp.solver_parameters(p, (d, np.ones(tp.n_g), 1.0))
        jac = self.solver.get_function("nlp_jac_g")(v0, unit)[1]
        largest = np.zeros(tp.n_g)
        if jac.nnz():
            rows, _ = jac.sparsity().get_triplet()
            np.maximum.at(largest, np.asarray(rows, int),
                          np.abs(np.asarray(jac.nonzeros(), dtype=float)))
        r = np.where(largest > 0, 1.0 / np.where(largest > 0, largest, 1.0), 1.0)
        grad = np.abs(np.asarray(self.solver.get_function("nlp_grad_f")(v0, unit)[1], dtype=float))
        top = float(np.max(grad, initial=0.0))
        # The objective only up: down, IPOPT's tolerances would loosen with it (by the move
        # time for a minimum-time cost), and IPOPT takes gradients above 100 down itself.
        sf = 1.0 / top if 0 < top < 1 else 1.0
        return d, np.clip(r, 1.0 / SCALE_LIMIT, SCALE_LIMIT), float(
            np.clip(sf, 1.0 / SCALE_LIMIT, SCALE_LIMIT))

    def solve(self, problem: Problem, p: np.ndarray, args: dict[str, Any],
              close_start: bool = False) -> Solution:
        solver = self.close_start_solver() if close_start else self.solver
        start = time.perf_counter()
        scaling = self.scaling(problem, p, args["x0"])
        solution = self._solve_scaled(solver, problem, p, args, scaling, start)
        if solution.success or _is_unit(scaling):
            return solution
        # A scaled solve that fails is solved again unscaled from the same start (IPOPT's
        # path differs, and on a nonconvex NLP either may be the one that converges).
        unit = (np.ones(self.transcribed.n_w), np.ones(self.transcribed.n_g), 1.0)
        again = self._solve_scaled(solver, problem, p, args, unit, start)
        told = again.status
        return replace(again, status=SolverStatus(
            told.success, told.status, solution.status.iterations + told.iterations,
            f"scaled solve failed ({solution.status.status}); unscaled: {told.message}"))

    def _solve_scaled(self, solver: ca.Function, problem: Problem, p: np.ndarray,
                      args: dict[str, Any], scaling: tuple[np.ndarray, np.ndarray, float],
                      start: float) -> Solution:
        d, r, sf = scaling
        scaled = {"x0": args["x0"] / d,
                  "p": self.transcribed.solver_parameters(p, (d, r, sf)),
                  "lbx": args["lbx"] / d, "ubx": args["ubx"] / d,
                  "lbg": args["lbg"] * r, "ubg": args["ubg"] * r}
        if "lam_x0" in args:  # physical multipliers of a previous solve, scaled
            scaled["lam_x0"] = np.asarray(args["lam_x0"], dtype=float) * sf * d
            scaled["lam_g0"] = np.asarray(args["lam_g0"], dtype=float) * sf / r
        out = solver(**scaled)
        wall = time.perf_counter() - start
        w = np.asarray(out["x"], dtype=float).ravel() * d
        lam_g = np.asarray(out["lam_g"], dtype=float).ravel() * r / sf
        lam_x = np.asarray(out["lam_x"], dtype=float).ravel() / (sf * d)
        status = SolverStatus.from_ipopt(solver.stats())
        if not np.all(np.isfinite(w)):
            status = SolverStatus(False, "Nonfinite_Result", status.iterations,
                                  "IPOPT returned NaN or inf")
        return self.transcribed.read_solution(problem, p, w, lam_x, lam_g,
                                              float(out["f"]) / sf, status, wall)


BACKENDS["ipopt"] = IpoptBackend
