"""Benchmark section: Hong's minimum-time acceleration problem.

Measured in one run, for both modes, l = 20 m and 7 m and N = 25 ... 400:

(a) crane_ocp grid solve on the built SX problem, RK4 like the baselines, and with exact
    propagation of the linear model (its default for this problem);
(b) crane_ocp grid solve + structure refinement;
(c) a straightforward ``casadi.Opti`` multiple-shooting formulation (the baseline, written
    here, same RK4 substeps);
(d) the expert's script: ``nlpsol`` on expanded SX, written by hand here, with crane_ocp's
    IPOPT options and crane_ocp's initial guess (the strong baseline);
(e) rockit (``rockit-meco``) on the same problem, when installed, plain and with
    ``expand=True``.

Times are medians of repeated runs; errors are against the closed forms (20)-(24).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import matplotlib.figure
import numpy as np
from timing import median_time

from crane_ocp.integrators import rk4_steps
from crane_ocp.problems.acceleration import (
    AccelerationSolver,
    acceleration_problem,
    analytic_switching,
)
from crane_ocp.structure import detect_structure, refine
from crane_ocp.transcription import RK4, Exact, MultipleShooting, SolverOptions, build

SUBSTEPS = 1  # RK4 steps per interval, the same for every method (h = T/N ~ 0.06 s at N = 100)


@dataclass
class Row:
    method: str
    mode: str
    rope_length: float
    intervals: int
    build_s: float
    solve_s: float
    total_s: float
    iterations: int
    final_time_error_s: float
    switch_time_error_s: float
    success: bool


def naive_switches(t: np.ndarray, u: np.ndarray, upper: float, lower: float) -> list[float]:
    """Switch times read off a grid the plain way: nodes where the input crosses mid-range."""
    mid = 0.5 * (upper + lower)
    above = u > mid
    return [float(t[k + 1]) for k in range(len(u) - 1) if above[k] != above[k + 1]]


def switch_error(found: list[float] | tuple[float, ...], exact: tuple[float, ...]) -> float:
    if len(found) != len(exact):
        return math.inf
    return float(np.max(np.abs(np.subtract(found, exact))))


def crane_ocp_rows(mode: str, rope: float, n: int, repeats: int, exact_propagation: bool = False
                   ) -> list[Row]:
    exact = analytic_switching(rope_length=rope, max_speed=3.0, max_acceleration=1.0, mode=mode)
    method = MultipleShooting(Exact() if exact_propagation else RK4(SUBSTEPS))
    label = "crane_ocp exact" if exact_propagation else "crane_ocp"
    start = time.perf_counter()
    solver = AccelerationSolver(mode=mode, intervals=n, method=method)
    build = time.perf_counter() - start

    def grid_solve() -> Any:
        return solver.solve(rope_length=rope, max_speed=3.0, max_acceleration=1.0,
                            refine_structure=False).grid_solution

    solve, grid = median_time(grid_solve, repeats)
    structure = detect_structure(grid)
    rows = [Row(f"{label} grid", mode, rope, n, build, solve, build + solve, grid.iterations,
                abs(grid.final_time - exact.final_time),
                switch_error(structure.switch_times, exact.switch_times), grid.success)]
    refine_time, refinement = median_time(lambda: refine(grid, structure), repeats)
    sol = refinement.solution
    rows.append(Row(f"{label} grid+refine", mode, rope, n, build, solve + refine_time,
                    build + solve + refine_time, grid.iterations + sol.iterations,
                    abs(sol.final_time - exact.final_time),
                    switch_error(refinement.switch_times, exact.switch_times),
                    grid.success and sol.success))
    return rows


def opti_row(mode: str, rope: float, n: int, repeats: int) -> Row:
    """Baseline: the textbook Opti formulation (MX graph, bounds as general constraints)."""
    exact = analytic_switching(rope_length=rope, max_speed=3.0, max_acceleration=1.0, mode=mode)
    lower = -1.0 if mode == "bang-bang" else 0.0
    g = 9.81
    start = time.perf_counter()
    opti = ca.Opti()
    X = opti.variable(4, n + 1)
    U = opti.variable(1, n)
    T = opti.variable()
    length = opti.parameter()

    def f(x: Any, u: Any) -> Any:
        return ca.vertcat(x[1], u, x[3], -(g / length) * x[2] - u / length)

    for k in range(n):
        step = rk4_steps(lambda s, u=U[k]: f(s, u), X[:, k], T / n, SUBSTEPS)
        opti.subject_to(X[:, k + 1] == step)
    opti.subject_to(opti.bounded(lower, U, 1.0))
    opti.subject_to(opti.bounded(0.0, X[1, :], 3.0))
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(X[1:, n] == ca.vertcat(3.0, 0.0, 0.0))
    opti.subject_to(T >= 0)
    opti.minimize(T)
    opti.set_value(length, rope)
    opti.set_initial(T, 3.0 + math.pi / math.sqrt(g / rope))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    first = opti.solve()  # creates the solver: part of building
    build = time.perf_counter() - start
    solve, sol = median_time(opti.solve, repeats)
    t = np.linspace(0.0, float(sol.value(T)), n + 1)
    u = np.atleast_1d(sol.value(U))
    del first
    return Row("casadi.Opti baseline", mode, rope, n, build, solve, build + solve,
               int(sol.stats()["iter_count"]), abs(float(sol.value(T)) - exact.final_time),
               switch_error(naive_switches(t, u, 1.0, lower), exact.switch_times),
               bool(sol.stats()["success"]))


def expert_row(mode: str, rope: float, n: int, repeats: int) -> Row:
    """Strong baseline: an expert's hand-written multiple shooting on expanded SX (``nlpsol``
    directly, variable bounds as bounds), with crane_ocp's IPOPT options and initial guess."""
    exact = analytic_switching(rope_length=rope, max_speed=3.0, max_acceleration=1.0, mode=mode)
    lower = -1.0 if mode == "bang-bang" else 0.0
    g = 9.81
    start = time.perf_counter()
    x, u, h, length = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("h"), ca.SX.sym("l")

    def f(x: Any, u: Any) -> Any:
        return ca.vertcat(x[1], u, x[3], -(g / length) * x[2] - u / length)

    step = ca.Function("F", [x, u, h, length], [rk4_steps(lambda s: f(s, u), x, h, SUBSTEPS)])
    T = ca.SX.sym("T")
    X = ca.SX.sym("X", 4, n + 1)
    U = ca.SX.sym("U", 1, n)
    gaps = step.map(n)(X[:, :-1], U, T / n, length) - X[:, 1:]
    w = ca.vertcat(T, ca.vec(X), ca.vec(U))
    solver = ca.nlpsol("expert", "ipopt", {"x": w, "p": length, "f": T, "g": ca.vec(gaps)},
                       SolverOptions().ipopt())
    build_s = time.perf_counter() - start
    inf = np.inf
    x_lo = np.full((4, n + 1), -inf)
    x_hi = np.full((4, n + 1), inf)
    x_lo[1], x_hi[1] = 0.0, 3.0
    x_lo[:, 0] = x_hi[:, 0] = 0.0
    x_lo[1:, n] = x_hi[1:, n] = [3.0, 0.0, 0.0]
    lbx = np.concatenate([[0.0], x_lo.ravel(order="F"), np.full(n, lower)])
    ubx = np.concatenate([[inf], x_hi.ravel(order="F"), np.full(n, 1.0)])
    guess = build(acceleration_problem(rope_length=rope, max_speed=3.0, max_acceleration=1.0,
                                       mode=mode, intervals=n),
                  MultipleShooting(RK4(SUBSTEPS))).default_guess()
    x0 = np.clip(np.concatenate([guess.durations, np.asarray(guess.states).ravel(order="F"),
                                 np.asarray(guess.inputs).ravel(order="F")]), lbx, ubx)
    solve, out = median_time(lambda: solver(x0=x0, p=rope, lbx=lbx, ubx=ubx, lbg=0, ubg=0),
                             repeats)
    stats = solver.stats()
    wsol = np.asarray(out["x"]).ravel()
    final = float(wsol[0])
    t = np.linspace(0.0, final, n + 1)
    us = wsol[1 + 4 * (n + 1):]
    return Row("expert nlpsol (SX)", mode, rope, n, build_s, solve, build_s + solve,
               int(stats["iter_count"]), abs(final - exact.final_time),
               switch_error(naive_switches(t, us, 1.0, lower), exact.switch_times),
               bool(stats["success"]))


def rockit_row(mode: str, rope: float, n: int, repeats: int,
               expand: bool = False) -> Row | None:
    """rockit on the same problem (optional dependency group ``bench``), plain or with
    ``expand=True`` (its NLP on SX)."""
    try:
        import rockit
    except ImportError:
        return None
    exact = analytic_switching(rope_length=rope, max_speed=3.0, max_acceleration=1.0, mode=mode)
    lower = -1.0 if mode == "bang-bang" else 0.0
    g = 9.81

    def run() -> tuple[float, float, Any, Any, Any]:
        start = time.perf_counter()
        ocp = rockit.Ocp(T=rockit.FreeTime(3.0 + math.pi / math.sqrt(g / rope)))
        pos, v, phi, dphi = (ocp.state() for _ in range(4))
        u = ocp.control()
        ocp.set_der(pos, v)
        ocp.set_der(v, u)
        ocp.set_der(phi, dphi)
        ocp.set_der(dphi, -(g / rope) * phi - u / rope)
        for s in (pos, v, phi, dphi):
            ocp.subject_to(ocp.at_t0(s) == 0)
        ocp.subject_to(ocp.at_tf(v) == 3.0)
        ocp.subject_to(ocp.at_tf(phi) == 0)
        ocp.subject_to(ocp.at_tf(dphi) == 0)
        ocp.subject_to(lower <= (u <= 1.0))
        ocp.subject_to(0 <= (v <= 3.0))  # noqa: SIM300 (rockit double inequality)
        ocp.add_objective(ocp.T)
        ocp.solver("ipopt", {"print_time": False, "expand": expand,
                             "ipopt": {"print_level": 0, "sb": "yes"}})
        ocp.method(rockit.MultipleShooting(N=n, M=SUBSTEPS, intg="rk"))
        built = time.perf_counter()
        sol = ocp.solve()
        return built - start, time.perf_counter() - built, sol, ocp, u

    results = [run() for _ in range(max(1, repeats // 2))]
    build = statistics.median(r[0] for r in results)
    solve = statistics.median(r[1] for r in results)
    _, _, sol, ocp, u = results[-1]
    t, us = sol.sample(u, grid="control")
    final = float(sol.value(ocp.T))
    return Row("rockit expand" if expand else "rockit", mode, rope, n, build, solve,
               build + solve,
               int(sol.stats["iter_count"]), abs(final - exact.final_time),
               switch_error(naive_switches(np.asarray(t), np.asarray(us)[:-1], 1.0, lower),
                            exact.switch_times), bool(sol.stats["success"]))


def resolve_rows(repeats: int) -> dict[str, float]:
    """Fresh build against a re-solve with a new rope length on the built problem."""
    start = time.perf_counter()
    solver = AccelerationSolver(mode="bang-bang", intervals=100,
                                method=MultipleShooting(RK4(SUBSTEPS)))
    build = time.perf_counter() - start
    lengths = iter(np.linspace(5.0, 30.0, 10 * repeats))
    resolve, _ = median_time(lambda: solver.solve(rope_length=next(lengths), max_speed=3.0,
                                                  max_acceleration=1.0,
                                                  refine_structure=False), repeats)
    return {"fresh_build_s": build, "resolve_new_rope_length_s": resolve}


def run(quick: bool, progress: Callable[[str], None]) -> dict[str, Any]:
    """Run the section; returns rows and summary figures."""
    intervals = (25, 100) if quick else (25, 50, 100, 200, 400)
    repeats = 3 if quick else 7
    rows: list[Row] = []
    cases = [(m, l, n) for m in ("bang-bang", "bang-off-bang") for l in (20.0, 7.0)
             for n in intervals]
    for i, (mode, rope, n) in enumerate(cases, 1):
        progress(f"accel [{i}/{len(cases)}] {mode} l={rope:g} m N={n}")
        rows += crane_ocp_rows(mode, rope, n, repeats)
        rows += crane_ocp_rows(mode, rope, n, repeats, exact_propagation=True)
        rows.append(opti_row(mode, rope, n, repeats))
        rows.append(expert_row(mode, rope, n, repeats))
        for expand in (False, True):
            rk = rockit_row(mode, rope, n, repeats, expand=expand)
            if rk is not None:
                rows.append(rk)
    progress("accel: re-solve against fresh build")
    return {"rows": rows, "resolve": resolve_rows(repeats)}


def ratios(rows: list[Row], n: int = 100) -> dict[str, float]:
    """Median ratios at N = n over modes and rope lengths."""
    def pick(method: str) -> dict[tuple[str, float], Row]:
        return {(r.mode, r.rope_length): r for r in rows
                if r.method == method and r.intervals == n}

    grid, refined = pick("crane_ocp grid"), pick("crane_ocp grid+refine")
    exact_grid = pick("crane_ocp exact grid")
    opti, rk = pick("casadi.Opti baseline"), pick("rockit")
    expert, rk_expand = pick("expert nlpsol (SX)"), pick("rockit expand")
    out = {
        "grid solve crane_ocp / expert nlpsol (SX)": statistics.median(
            grid[k].solve_s / expert[k].solve_s for k in grid),
        "grid build+solve crane_ocp / expert nlpsol (SX)": statistics.median(
            grid[k].total_s / expert[k].total_s for k in grid),
        "exact-propagation grid solve crane_ocp / expert nlpsol (SX)": statistics.median(
            exact_grid[k].solve_s / expert[k].solve_s for k in exact_grid),
        "solve crane_ocp / Opti": statistics.median(
            grid[k].solve_s / opti[k].solve_s for k in grid),
    }
    if rk_expand:
        out["end-to-end crane_ocp (build+solve+refine) / rockit expand (build+solve)"] = \
            statistics.median(refined[k].total_s / rk_expand[k].total_s for k in refined)
    if rk:
        out["end-to-end crane_ocp (build+solve+refine) / rockit (build+solve)"] = \
            statistics.median(refined[k].total_s / rk[k].total_s for k in refined)
    return out


def plot(result: dict[str, Any], path: Path) -> None:
    """Final-time error and solve time against N (l = 20 m)."""
    rows = result["rows"]
    fig = matplotlib.figure.Figure(figsize=(11, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    methods = sorted({r.method for r in rows})
    for m_i, method in enumerate(methods):
        for mode, marker in (("bang-bang", "o"), ("bang-off-bang", "s")):
            sel = [r for r in rows if r.method == method and r.mode == mode
                   and r.rope_length == 20.0]
            if not sel:
                continue
            n = [r.intervals for r in sel]
            ax1.loglog(n, [max(r.final_time_error_s, 1e-16) for r in sel], marker=marker,
                       color=f"C{m_i}", label=f"{method} ({mode})")
            ax2.loglog(n, [r.solve_s for r in sel], marker=marker, color=f"C{m_i}")
    ax1.set_xlabel("intervals N")
    ax1.set_ylabel("final-time error vs closed form [s]")
    ax2.set_xlabel("intervals N")
    ax2.set_ylabel("solve time (median) [s]")
    ax1.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Acceleration problem, l = 20 m")
    fig.savefig(path, dpi=130)
