"""Fatrop backend: the transcribed NLP reordered stage by stage for a Riccati-based solver.

Fatrop (CasADi's ``fatrop`` nlpsol plugin, ``structure_detection="auto"``) exploits the
block structure of an optimal control problem, but only when the NLP is written the way it
expects:

* the variables stage by stage, ``z_0, v_0, z_1, v_1, ..., z_K`` with the node state
  ``z_k = (x_k, T_k)`` and the interval's own variables ``v_k = (u_k, e_k)`` (inputs, then
  the method's variables, e.g. collocation states);
* per interval first the gap constraints ``z_{k+1} - F(z_k, v_k) = 0`` (identity in
  ``z_{k+1}``), then the interval's other constraints, which may depend on ``z_k, v_k`` only;
* per row an ``equality`` flag.

The stage durations ``T`` (all of them, for problems with several stages) are global
variables, which Fatrop does not allow; they are carried along as extra states with
``T_{k+1} = T_k`` (the usual trick, as rockit does). The copies of a free duration carry its
bounds (so that no interval gets a negative length while the gaps are still open); a fixed
duration is fixed at node 0 only (fixed copies would make the copies' gaps redundant).

Constraints and costs of interval ``k`` that the block-major NLP writes at the interval's end
node ``x_{k+1}`` (path constraints at both ends of the interval, collocation's end point) are
written at ``F(z_k, v_k)`` instead, which is the same point on the feasible set. The optimum is
the same; the continuity multipliers (the costates) differ by the end-node constraints' share,
which is added back exactly (:meth:`FatropNLP.to_block`). A
:class:`~crane_ocp.solution.Solution` from Fatrop therefore has the layout, variables,
multipliers and costates of one from IPOPT (the block-major layout of
:class:`~crane_ocp.transcription.nlp.TranscribedProblem`), and they satisfy the KKT
conditions of the block-major NLP. (At a degenerate optimum, e.g. with duplicate active
constraints, the multipliers are a set, and the two solvers may return different members.)

CasADi forms Fatrop's derivatives itself (expanded to SX when every interval function is SX),
so the assembled Jacobian and Hessian of the IPOPT path are not used here. Stage data (the
transition matrices of exact propagation) is computed per interval from that interval's copy
of the durations, at the interval length rounded to 2^-40 s: its derivative is then zero, so
the data is treated as given in the derivatives, as on the IPOPT path (the method's interval
is exact in ``h`` for data computed at a nearby length).

Fatrop relaxes bounds by about 1e-8 and cannot be told not to; its point is projected onto
the bounds and accepted only when the constraints still hold (:data:`ACCEPTED_VIOLATION`).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.problem import Problem
from crane_ocp.solution import Solution, SolverStatus
from crane_ocp.transcription.ipopt import IpoptBackend
from crane_ocp.transcription.nlp import BACKENDS, TranscribedProblem

__all__ = ["FatropNLP", "FatropBackend"]


def _is_sx(function: ca.Function) -> bool:
    return bool(function.is_a("SXFunction"))


#: Fatrop relaxes every inequality bound by about this much (relative, at least absolute), as
#: IPOPT does by default, and offers no option to turn it off (CasADi 3.8, Fatrop 1.1). Its
#: points are projected onto the bounds, and accepted when the constraints then hold to
#: ``max(constraint_tolerance, ACCEPTED_VIOLATION)``. (Moving the bounds inwards by the
#: relaxation instead makes some problems infeasible: a state fixed at the final node and
#: bounded at a collocation point that coincides with it.)
RELAXATION = 1e-8
ACCEPTED_VIOLATION = 10 * RELAXATION
#: Interval lengths are rounded to 1 / FROZEN_SCALE s for the stage data (see FatropNLP).
FROZEN_SCALE = 2.0**40


class FatropNLP:
    """The stage-wise NLP of a transcribed problem and its Fatrop solver.

    Parameters
    ----------
    transcribed : TranscribedProblem
        The block-major transcription whose interval blocks are reordered.

    Attributes
    ----------
    solver : casadi.Function
        The Fatrop ``nlpsol``.
    equality : list of bool
        The ``equality`` flag of every row the solver was built with.
    """

    def __init__(self, transcribed: TranscribedProblem) -> None:
        tp = transcribed
        problem, method, lay, model = tp.problem, tp.method, tp.layout, tp.model
        K, S, nx = lay.n_intervals, lay.n_stages, model.nx
        nu_m = model.nu * method.input_columns()
        ne = tp.spans["extra"][2][0]
        nz, nv = nx + S, nu_m + ne
        self._tp = tp
        self._nz, self._nv = nz, nv
        n_w = K * (nz + nv) + nz
        w = ca.MX.sym("w", n_w)
        P = ca.MX.sym("P", model.np)
        W = ca.reshape(w[:K * (nz + nv)], nz + nv, K)
        Z = ca.horzcat(W[:nz, :], w[K * (nz + nv):])
        V = W[nz:, :]
        X, T = Z[:nx, :], Z[nx:, :]

        g_parts: list[ca.MX] = []
        q_parts: list[ca.MX] = []
        equality: list[bool] = []
        self._row_start: list[int] = []
        correction_calls = []
        all_sx = True
        g_count = 0
        for s, block in enumerate(tp.stage_blocks):
            k0, k1 = lay.span(s)
            n = k1 - k0
            sym = ca.SX if _is_sx(block.function) else ca.MX
            all_sx = all_sx and sym is ca.SX
            n_data = int(block.function.numel_in(7))
            Ts, x0, x1 = sym.sym("T", S), sym.sym("x0", nx), sym.sym("x1", nx)
            v, T1, k = sym.sym("v", nv), sym.sym("T1", S), sym.sym("k")
            p, data = sym.sym("p", model.np), sym.sym("data", n_data)
            u, e = v[:nu_m], v[nu_m:]
            # The method's end point: continuity is end_state - x1, so x1 = 0 gives it.
            r0, _ = block.function(Ts, x0, sym.zeros(nx), u, e, k, p, data)
            end = r0[:nx]
            r, q = block.function(Ts, x0, end, u, e, k, p, data)
            rows = ca.vertcat(x1 - end, T1 - Ts, r[nx:])
            stage_fun = ca.Function(f"fatrop_stage{s}", [Ts, x0, v, x1, T1, k, p, data], [rows, q])
            # Costate correction: d(other rows)/d(x1) at the block-major point, transposed.
            mu = sym.sym("mu", block.rows - nx)
            r_b, _ = block.function(Ts, x0, x1, u, e, k, p, data)
            share = ca.jtimes(r_b[nx:], x1, mu, True) if block.rows > nx else sym.zeros(nx)
            share_fun = ca.Function(f"fatrop_share{s}", [Ts, x0, v, x1, k, p, data, mu], [share])
            h = T[s, k0:k1] / problem.stages[s].intervals
            if n_data:
                # The stage data (e.g. transition matrices) must be per interval here, from
                # the interval's own copy of the durations. Like the IPOPT path, which treats
                # the data as given in its derivatives (the method's contract: its interval
                # is exact in h for data computed at a nearby h, e.g. by a Taylor expansion),
                # the data is computed at h rounded to 2^-40 s, whose derivative is 0: CasADi
                # then does not differentiate through the matrix exponential.
                hs, ps = ca.MX.sym("h"), ca.MX.sym("p", model.np)
                frozen = ca.floor(hs * FROZEN_SCALE) / FROZEN_SCALE
                dfun = ca.Function("data", [hs, ps], [method.stage_data(problem, s, frozen, ps)])
                D = dfun.map(n, "serial")(h, P)
            else:
                D = ca.MX(0, n)
            args = [T[:, k0:k1], X[:, k0:k1], V[:, k0:k1], X[:, k0 + 1:k1 + 1],
                    T[:, k0 + 1:k1 + 1], ca.DM(np.arange(n)).T, P, D]
            mapped = stage_fun.map(f"fatrop_stage{s}_map", "serial", n, [6], [])
            G, Q = mapped(*args)
            g_parts.append(ca.vec(G))
            q_parts.append(Q)
            self._row_start.append(g_count)
            other = [kind[0] == "equalities" for kind in block.row_kinds[1:]
                     for _ in range(kind[1])]
            equality += ([True] * nz + other) * n
            correction_calls.append((share_fun, args, n, g_count, block.rows - nx))
            g_count += (nz + block.rows - nx) * n
        self._final_start = g_count
        final, sums, J = tp.terminal(X[:, K], T[:, K], P)
        g_parts += [final, sums]
        equality += [True] * final.numel() + [bool(d.lower == d.upper)
                                               for d in problem.duration_sums]
        self._n_g = g_count = g_count + final.numel() + sums.numel()
        self.equality = equality
        if q_parts:
            J = J + ca.sum2(ca.horzcat(*q_parts))
        nlp = {"x": w, "p": P, "f": J, "g": ca.vertcat(*g_parts)}
        self._nlp, self._expand = nlp, all_sx
        self.solver = self._nlpsol(equality)

        # Costates of the block-major NLP from Fatrop's multipliers.
        lam_sym = ca.MX.sym("lam", g_count)
        shares = []
        for share_fun, args, n, start, n_other in correction_calls:
            rows = nz + n_other
            L = ca.reshape(lam_sym[start:start + rows * n], rows, n)
            mapped = share_fun.map("share_map", "serial", n, [5], [])
            shares.append(mapped(*args[:4], args[5], args[6], args[7], L[nz:, :]))
        self._share = ca.Function("fatrop_costate_share", [w, P, lam_sym], [ca.horzcat(*shares)])
        self._g: ca.Function | None = None
        self._index_maps()

    def _nlpsol(self, equality: list[bool]) -> ca.Function:
        options = self._tp.options.fatrop()
        options["equality"] = equality
        options["expand"] = self._expand
        self.equality = equality
        return ca.nlpsol("crane_ocp_fatrop", "fatrop", self._nlp, options)

    def require_equality(self, equality: list[bool]) -> None:
        """Rebuild the solver when a solve's bounds change which rows are equalities (the
        duration sums of a problem passed to :meth:`TranscribedProblem.solve`).

        Parameters
        ----------
        equality : list of bool
            The flags the solve's bounds imply (:meth:`equality_of`).
        """
        if equality != self.equality:
            self.solver = self._nlpsol(equality)

    # ------------------------------------------------------------------ index maps
    def _index_maps(self) -> None:
        """Where every stage-wise variable and row sits in the block-major NLP."""
        tp = self._tp
        lay, nx = tp.layout, tp.model.nx
        K, S = lay.n_intervals, lay.n_stages
        nz, nv = self._nz, self._nv
        ne = tp.spans["extra"][2][0]
        nu_m = nv - ne
        x_off, t_off, u_off, e_off = (tp.spans[name][0]
                                      for name in ("states", "durations", "inputs", "extra"))
        source, primary = [], []
        for k in range(K + 1):
            source += list(x_off + k * nx + np.arange(nx))
            source += list(t_off + np.arange(S))
            primary += [True] * nx + [k == 0] * S
            if k < K:
                source += list(u_off + k * nu_m + np.arange(nu_m))
                source += list(e_off + k * ne + np.arange(ne))
                primary += [True] * nv
        self._source = np.asarray(source, dtype=int)
        self._primary = np.asarray(primary, dtype=bool)
        # Rows: for each block-major row of the interval blocks, its stage-wise row.
        rows_of = np.empty(tp.n_g, dtype=int)
        for s, block in enumerate(tp.stage_blocks):
            k0, k1 = lay.span(s)
            n = k1 - k0
            local = np.r_[np.arange(nx), nz + np.arange(block.rows - nx)]
            f_rows = self._row_start[s] + (nz + block.rows - nx) * np.arange(n)[None, :] \
                + local[:, None]
            rows_of[block.g_start:block.g_start + block.rows * n] = f_rows.ravel(order="F")
        rows_of[tp.final_start:] = self._final_start + np.arange(tp.n_g - tp.final_start)
        self._rows_of = rows_of

    # ------------------------------------------------------------------ conversions
    def from_block(self, x0: np.ndarray, bounds: dict[str, np.ndarray]) -> dict[str, Any]:
        """The Fatrop solver's ``x0``, ``lbx``, ``ubx``, ``lbg``, ``ubg`` (stage-wise) from the
        block-major start ``x0`` and ``bounds`` (:meth:`TranscribedProblem.bounds`).

        Parameters
        ----------
        x0, bounds : numpy.ndarray, dict of str to numpy.ndarray
        """
        src = self._source
        lbx, ubx = bounds["lbx"][src], bounds["ubx"][src]
        # A fixed duration is fixed at node 0 only: fixing every copy as well would make the
        # copies' gaps redundant (no unique multipliers), which Fatrop does not survive.
        fixed = ~self._primary & (lbx == ubx)
        lbx[fixed], ubx[fixed] = -np.inf, np.inf
        lbg, ubg = np.zeros(self._n_g), np.zeros(self._n_g)
        lbg[self._rows_of], ubg[self._rows_of] = bounds["lbg"], bounds["ubg"]
        # The continuity rows of the block-major NLP are gap rows here: zero either way.
        return {"x0": x0[src], "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}

    def violation(self, x: np.ndarray, p: np.ndarray, bounds: dict[str, np.ndarray]) -> float:
        """Largest violation of the block-major rows at the block-major point ``x`` for the
        model parameters ``p`` and block-major ``bounds``.

        Parameters
        ----------
        x, p, bounds : numpy.ndarray, numpy.ndarray, dict of str to numpy.ndarray
        """
        if self._g is None:
            nlp = self._tp.nlp
            if nlp is None:  # pragma: no cover - Fatrop is never loaded from the cache
                raise RuntimeError("internal: no symbolic NLP")
            self._g = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])
        g = np.asarray(self._g(x, p), dtype=float).ravel()
        return float(max(np.max(bounds["lbg"] - g, initial=0.0),
                         np.max(g - bounds["ubg"], initial=0.0)))

    def equality_of(self, bounds: dict[str, np.ndarray]) -> list[bool]:
        """The ``equality`` flags the block-major ``bounds`` imply (for checking that a solve's
        bounds keep the built flags).

        Parameters
        ----------
        bounds : dict of str to numpy.ndarray
        """
        flags = np.array(self.equality)
        tp = self._tp
        tail = slice(tp.final_start, tp.n_g)
        flags[self._final_start:] = bounds["lbg"][tail] == bounds["ubg"][tail]
        return [bool(f) for f in flags]

    def to_block(self, w: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray,
                 p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The primal point and multipliers of the block-major NLP from Fatrop's.

        Parameters
        ----------
        w, lam_x, lam_g, p : numpy.ndarray
            Fatrop's primal solution and multipliers (stage-wise), and the model parameters.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray, numpy.ndarray)
            Block-major ``x``, ``lam_x`` and ``lam_g``. The continuity multipliers are
            ``-mu_gap + (d r_end / d x_{k+1})^T mu_end``: the gap rows have the opposite sign
            of the block-major continuity rows, and the end-node constraints written at
            ``F(z_k, v_k)`` take their share of the costate with them.
        """
        tp = self._tp
        keep = self._primary
        x, lx = np.empty(tp.n_w), np.zeros(tp.n_w)
        x[self._source[keep]] = w[keep]
        # Every copy of a duration carries its bounds: their multipliers add up to the
        # duration's (sum the stationarity conditions of the copies).
        np.add.at(lx, self._source, lam_x)
        lg = lam_g[self._rows_of].copy()
        share = np.asarray(self._share(w, p, lam_g), dtype=float)
        lay = tp.layout
        for s, block in enumerate(tp.stage_blocks):
            k0, k1 = lay.span(s)
            n = k1 - k0
            values = lg[block.g_start:block.g_start + block.rows * n].reshape(
                block.rows, n, order="F")
            values[:tp.model.nx] = -values[:tp.model.nx] + share[:, k0:k1]
            lg[block.g_start:block.g_start + block.rows * n] = values.ravel(order="F")
        return x, lx, lg


class FatropBackend(IpoptBackend):
    """Fatrop on the stage-wise NLP of the built problem ``transcribed`` (:class:`FatropNLP`);
    IPOPT on the block-major one (the base class, built on first use) when Fatrop fails or
    refuses the structure, and the status says so.

    Parameters
    ----------
    transcribed : TranscribedProblem
    """

    def __init__(self, transcribed: TranscribedProblem) -> None:
        super().__init__(transcribed, build=False)
        self.fatrop: FatropNLP | None = None
        #: Why Fatrop could not be built (its structure detection refused the NLP), or None.
        self.error: str | None = None
        try:
            self.fatrop = FatropNLP(transcribed)
        except RuntimeError as error:
            self.error = str(error).strip().splitlines()[-1]
            _ = self.solver

    def solve(self, problem: Problem, p: np.ndarray, args: dict[str, Any],
              close_start: bool = False) -> Solution:  # close_start: IPOPT only
        fatrop = self.fatrop
        if fatrop is None:
            solution = super().solve(problem, p, args, close_start)
            told = solution.status
            return replace(solution, status=SolverStatus(
                told.success, told.status, told.iterations,
                f"Fatrop could not be built ({self.error}); IPOPT fallback: {told.message}"))
        bounds = {k: args[k] for k in ("lbx", "ubx", "lbg", "ubg")}
        fatrop.require_equality(fatrop.equality_of(bounds))
        start = time.perf_counter()
        out = fatrop.solver(**fatrop.from_block(args["x0"], bounds), p=p)
        wall = time.perf_counter() - start
        status = SolverStatus.from_fatrop(fatrop.solver.stats())
        w = np.asarray(out["x"], dtype=float).ravel()
        lam_g = np.asarray(out["lam_g"], dtype=float).ravel()
        lam_x = np.asarray(out["lam_x"], dtype=float).ravel()
        finite = all(np.all(np.isfinite(a)) for a in (w, lam_g, lam_x))
        if status.success and finite and math.isfinite(float(out["f"])):
            x, lx, lg = fatrop.to_block(w, lam_x, lam_g, p)
            # Fatrop relaxes the bounds (by ~1e-8) and cannot be told not to: project.
            x = np.clip(x, bounds["lbx"], bounds["ubx"])
            violation = fatrop.violation(x, p, bounds)
            if violation <= max(self.transcribed.options.constraint_tolerance, ACCEPTED_VIOLATION):
                return self.transcribed.read_solution(problem, p, x, lx, lg, float(out["f"]),
                                                      status, wall)
            status = SolverStatus(False, "Fatrop_Infeasible_Point", status.iterations,
                                  f"Fatrop's point, projected onto the bounds, violates the "
                                  f"constraints by {violation:.2g}")
        elif not finite:
            status = SolverStatus(False, "Nonfinite_Result", status.iterations,
                                  "Fatrop returned NaN or inf")
        fallback = super().solve(problem, p, args)
        told = fallback.status
        combined = SolverStatus(
            told.success, told.status, told.iterations,
            f"Fatrop failed ({status.status}, {status.iterations} iterations); "
            f"IPOPT fallback: {told.message}")
        return replace(fallback, status=combined, solve_time=wall + fallback.solve_time)


BACKENDS["fatrop"] = FatropBackend
