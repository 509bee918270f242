"""Reliability campaign: every problem family on seeded random cases of its declared domain.

``python benchmarks/reliability.py [--cases N] [--quick] [--families a,b] [--workers K]
[--seed S] [--timeout S] [--out FILE.md] [--no-docs] [--no-bad-inputs]``

The declared domains are :data:`crane_ocp.domains.DOMAINS` (acceleration, transfer,
jerk-limited with PLC sampling, drive lag, hoisting, double pendulum, scene, and the 3D crane
in each of its variants). Each case is drawn from its own seeded stream
(``numpy.random.default_rng([seed, crc32(family), index])``: the same case whatever else is
run) and solved by the CLI in a subprocess, ``python -m crane_ocp ... --json`` (plus
``--export FILE`` where the family exports), with a timeout (120 s). Every answer is then
checked here, independently of crane_ocp's engine:

- **exact re-simulation** (numpy sin/cos, closed forms written below) of the reported arcs on
  the linear pendulum (acceleration, transfer, drive lag; jerk arcs of the jerk-limited move;
  the two modes of the linear double pendulum, by its modal decomposition);
- **the exported file integrated alone**: the PLC setpoints (held accelerations) propagated
  exactly, cycle by cycle, against the file's own states and the terminal conditions; the
  double pendulum's samples against the exact propagation; the scene's trajectory by an RK4 of
  the nonlinear hoisting pendulum ``l phi'' + 2 l' phi' + g sin(phi) = -x'' cos(phi)`` with the
  file's inputs;
- **clearance** recomputed from the scene's load path over the stacks;
- **the rigid-body lower bound**: no plan may be faster than the time-optimal move of the
  trolley (and hoist) alone: the trapezoid/triangle with the speed and acceleration limits, or
  for the 3D crane's first-order drives the bang-bang closed form
  ``D = V (t1 - tau ln(2 - exp(-t1/tau)))``;
- **the LP global check** where the model is linear (the JSON's ``global_check``: LP
  bisection and switching-time Newton, no IPOPT), and the closed forms (20)-(24) where valid.

Outcomes per case: certified (exit 0, certified or checked by the family), not certified
(exit 1: a solver failure or a check the command itself failed), refused (exit 2), crashed
(any other exit, or a traceback), timed out. The table (family, tried, certified, not
certified, refused, crashed, timed out, independent-check failures, wall time median / p95 /
max) and then every failing case's command line are printed, written to ``--out``
(``benchmarks/results/reliability.md``) and into ``docs/reliability.md`` (between its
campaign markers) unless ``--no-docs``; the bad-input classes follow. Exit code 1 when a case is
not certified or an independent check fails.

The in-process benchmark of issue 9 is kept (:func:`run`, :func:`table`): ``--accel N`` and
``--transfers N`` (with ``--log`` and ``--transfer-cases A:B``) run it as before, through the
API, against the closed forms and :mod:`crane_ocp.global_check`. ``tests/test_reliability.py``
runs a seeded smoke subset of the campaign.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crane_ocp.cli.main import main
from crane_ocp.domains import DOMAINS, SCENE_FILE, Domain, domain
from crane_ocp.errors import InvalidParameterError
from crane_ocp.problem import FreeTime, Stage
from crane_ocp.problems.acceleration import (
    AccelerationSolver,
    AccelerationSpec,
    solve_acceleration,
)
from crane_ocp.problems.transfer import TransferSpec, solve_transfer

ROOT = Path(__file__).resolve().parents[1]

#: Largest accepted |T - closed form| (s) inside the closed forms' validity.
CLOSED_FORM_TOLERANCE = 1e-8
#: Largest accepted |T - independent optimum| (s).
INDEPENDENT_TOLERANCE = 1e-6


@dataclass
class Tally:
    """Counts of one family of cases."""

    name: str
    cases: int = 0
    success: int = 0
    certified: int = 0
    within: int = 0
    largest_error: float = 0.0
    wall: float = 0.0
    failures: list[str] = field(default_factory=list)

    def add(self, *, success: bool, certified: bool, error: float | None, tolerance: float,
            wall: float, label: str) -> None:
        self.cases += 1
        self.success += bool(success)
        self.certified += bool(certified)
        self.wall += wall
        if error is not None and math.isfinite(error):
            self.largest_error = max(self.largest_error, error)
        ok = success and certified and error is not None and error <= tolerance
        self.within += ok
        if not ok:
            self.failures.append(f"{label}: success {success}, certified {certified}, error "
                                 f"{error}")

    def row(self) -> str:
        per_case = self.wall / self.cases if self.cases else math.nan
        return (f"| {self.name} | {self.cases} | {self.success} | {self.certified} | "
                f"{self.within} | {self.largest_error:.2e} | {per_case:.2f} |")


# ------------------------------------------------------------------------------- cases
def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def acceleration_cases(rng: np.random.Generator, n: int) -> list[AccelerationSpec]:
    """``n`` random acceleration problems (both modes)."""
    return [AccelerationSpec(_log_uniform(rng, 0.5, 40.0), _log_uniform(rng, 0.3, 5.0),
                             _log_uniform(rng, 0.1, 3.0),
                             ("bang-bang", "bang-off-bang")[int(rng.integers(2))])
            for _ in range(n)]


def transfer_cases(rng: np.random.Generator, n: int) -> list[TransferSpec]:
    """``n`` random transfers in the issue's ranges."""
    return [TransferSpec(float(rng.uniform(2.0, 120.0)), float(rng.uniform(3.0, 40.0)),
                         float(rng.uniform(0.5, 4.0)), float(rng.uniform(0.2, 2.0)))
            for _ in range(n)]


# ---------------------------------------------------------------------------- runners
def run_acceleration(cases: Sequence[AccelerationSpec]) -> tuple[Tally, Tally]:
    """Inside and outside the closed forms' validity: solve, refine, compare."""
    inside, outside = Tally("acceleration, closed form valid"), Tally(
        "acceleration, outside validity")
    solvers: dict[tuple[str, int], AccelerationSolver] = {}
    for spec in cases:
        start = time.perf_counter()
        n = spec.sized_intervals()
        key = (spec.mode, n)
        if key not in solvers:
            solvers[key] = AccelerationSolver(mode=spec.mode, intervals=n)
        result = solvers[key].solve_spec(spec)
        label = (f"{spec.mode} l={spec.rope_length!r} v={spec.max_speed!r} "
                 f"a={spec.max_acceleration!r}")
        if result.analytic is not None:
            time_found = result.refined.final_time if result.refined else math.nan
            error = abs(time_found - result.analytic.final_time)
            inside.add(success=result.success, certified=bool(result.certified), error=error,
                       tolerance=CLOSED_FORM_TOLERANCE, wall=time.perf_counter() - start,
                       label=label)
            continue
        # outside validity: as the CLI solves it (global check, retries on finer grids)
        result = solve_acceleration(rope_length=spec.rope_length, max_speed=spec.max_speed,
                                    max_acceleration=spec.max_acceleration, mode=spec.mode,
                                    intervals=n, global_check=True)
        figures = result.global_check or {}
        error = abs(figures["difference_s"]) if figures.get("converged") else None
        outside.add(success=result.success, certified=bool(result.certified), error=error,
                    tolerance=INDEPENDENT_TOLERANCE, wall=time.perf_counter() - start,
                    label=label)
    return inside, outside


def run_transfers(cases: Sequence[TransferSpec], log: Path | None = None,
                  first: int = 0) -> Tally:
    """Solve each transfer as the CLI does, compare with the independent solver; one line
    per case appended to ``log`` as it finishes (numbered from ``first``)."""
    tally = Tally("transfer")
    for index, spec in enumerate(cases, start=first):
        start = time.perf_counter()
        result = solve_transfer(distance=spec.distance, rope_length=spec.rope_length,
                                max_speed=spec.max_speed,
                                max_acceleration=spec.max_acceleration,
                                intervals=spec.sized_intervals(), baselines=False,
                                nonlinear=False, global_check=True)
        figures = result.global_check or {}
        error = abs(figures["difference_s"]) if figures.get("converged") else None
        tally.add(success=result.success, certified=bool(result.certified), error=error,
                  tolerance=INDEPENDENT_TOLERANCE, wall=time.perf_counter() - start,
                  label=f"D={spec.distance!r} l={spec.rope_length!r} v={spec.max_speed!r} "
                        f"a={spec.max_acceleration!r}")
        if log is not None:
            with log.open("a") as out:
                out.write(f"{index} D={spec.distance!r} l={spec.rope_length!r} "
                          f"v={spec.max_speed!r} a={spec.max_acceleration!r} success "
                          f"{result.success} certified {result.certified} error {error} "
                          f"wall {time.perf_counter() - start:.1f}\n")
    return tally


def _exit_code(argv: Sequence[str]) -> int:
    """``crane-ocp argv`` in this process, output swallowed; argparse errors give 2."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        try:
            return main(list(argv))
        except SystemExit as stop:
            return int(stop.code or 0)


def _api_exit(call: Callable[[], Any]) -> int:
    try:
        call()
    except InvalidParameterError:
        return 2
    return 0


#: The bad-input classes: (what, how, expected exit code). Exit 1 means the command
#: refused to call a result it could not confirm successful or certified.
BAD_INPUTS: tuple[tuple[str, Callable[[], int], int], ...] = (
    ("micrometre transfer, no refine", lambda: _exit_code(
        ["transfer", "--rope-length", "20", "--distance", "1e-6", "--max-speed", "3",
         "--max-accel", "1", "--no-refine", "--json"]), 0),
    ("0.1 mm transfer", lambda: _exit_code(["transfer", "--distance", "1e-4", "--json"]), 0),
    ("a_max 1e4 bang-off-bang", lambda: _exit_code(
        ["accel", "--max-accel", "1e4", "--mode", "bang-off-bang", "--json"]), 0),
    ("target speed 1e-6 m/s", lambda: _exit_code(["accel", "--max-speed", "1e-6", "--json"]),
     0),
    ("acceleration longer than the automatic grid", lambda: _exit_code(
        ["accel", "--rope-length", "0.05", "--max-speed", "100", "--max-accel", "1e-3"]), 2),
    ("rope 0.3 m transfer", lambda: _exit_code(["transfer", "--rope-length", "0.3",
                                                 "--json"]), 0),
    ("rope 1e300 m", lambda: _exit_code(["accel", "--rope-length", "1e300"]), 2),
    ("simulate3d 1e9 s", lambda: _exit_code(["simulate3d", "--duration", "1e9"]), 2),
    ("--hoist-speed without --hoist-to", lambda: _exit_code(
        ["transfer", "--hoist-speed", "2"]), 2),
    ("--plot into /proc", lambda: _exit_code(["accel", "--plot", "/proc/x.png"]), 2),
    ("explicit N too small", lambda: _exit_code(
        ["transfer", "--distance", "120", "--rope-length", "3", "--intervals", "20"]), 2),
    ("intervals=100.0 (API)", lambda: _api_exit(
        lambda: Stage(FreeTime(1.0), intervals=100.0)), 0),
    ("intervals=100.5 (API)", lambda: _api_exit(
        lambda: Stage(FreeTime(1.0), intervals=100.5)), 2),
)


def run_bad_inputs() -> list[tuple[str, int, int]]:
    """``(class, exit code, expected)`` for every bad-input class."""
    return [(name, run(), expected) for name, run, expected in BAD_INPUTS]


def table(tallies: Sequence[Tally], bad: Sequence[tuple[str, int, int]],
          command: str) -> str:
    """The Markdown report."""
    lines = [f"Reliability benchmark: `{command}`", "",
             "| family | cases | success | certified | certified and within tolerance | "
             "largest error (s) | wall time per case (s) |",
             "|---|---|---|---|---|---|---|"]
    lines += [t.row() for t in tallies]
    lines += ["", f"Tolerances: closed form {CLOSED_FORM_TOLERANCE:g} s, independent solver "
              f"{INDEPENDENT_TOLERANCE:g} s.", "",
              "| bad input | exit code | expected |", "|---|---|---|"]
    lines += [f"| {name} | {code} | {expected} |" for name, code, expected in bad]
    failures = [f for t in tallies for f in t.failures[:20]]
    if failures:
        lines += ["", "Cases not certified within tolerance:", ""]
        lines += [f"- {f}" for f in failures]
    return "\n".join(lines) + "\n"


def run(accel: int, transfers: int, seed: int, bad: bool = True,
        log: Path | None = None, cases: slice = slice(None)) -> tuple[list[Tally], list[Any]]:
    rng = np.random.default_rng(seed)
    a_cases = acceleration_cases(rng, accel)
    t_cases = transfer_cases(rng, transfers)
    inside, outside = run_acceleration(a_cases)
    tallies = [inside, outside, run_transfers(t_cases[cases], log,
                                              cases.indices(len(t_cases))[0])]
    return tallies, run_bad_inputs() if bad else []




# ====================================================================== the campaign
#: Scaled tolerance of the independent re-simulations (as crane_ocp.checks: 1e-6 of the
#: move's scales).
RESIMULATION_TOLERANCE = 1e-6
#: Largest accepted |T - closed form| (s) and |T - independent optimum| (s) in the campaign.
CAMPAIGN_CLOSED_FORM_TOLERANCE = 1e-8
CAMPAIGN_INDEPENDENT_TOLERANCE = 1e-6
#: Relative slack of the rigid-body lower bound (rounding of the reported times).
BOUND_SLACK = 1e-9
#: Largest residual sway amplitude (deg) of a scene (the scene family's rule, 1e-3 deg).
SCENE_SWAY_DEG = 1e-3
#: Largest difference (rad) between the exported sway and the RK4 re-simulation of the file.
SCENE_SWAY_MATCH = 1e-6
#: Clearance slack (m) of the scene's load path (the scene family's rule).
SCENE_CLEARANCE_SLACK = 1e-6
#: Timeout of one case (s).
TIMEOUT = 120.0
#: Default gravity (m/s^2) where the JSON has none.
GRAVITY = 9.81
#: The 3D crane's default drives: top speed r K U (m/s) at 10 V and time constant (s), per
#: axis (trolley, girder, hoist), as :func:`crane_ocp.models.overhead_crane` declares them.
CRANE3D_DRIVES = ((0.25 * 1.2 * 10.0, 0.5), (0.3 * (2.0 / 3.0) * 10.0, 0.8),
                  (0.4 * 0.25 * 10.0, 0.3))
#: Relative slack of the 3D effort solve's total time (crane3d.spec.EFFORT_TIME_SLACK).
CRANE3D_EFFORT_SLACK = 1e-6
#: The 3D result's terminal tolerance (m), crane_ocp.problems.crane3d.spec.TERMINAL_TOLERANCE.
CRANE3D_TERMINAL_M = 1e-3


# ----------------------------------------------------------- independent references
def rigid_body_time(distance: float, max_speed: float, max_acceleration: float) -> float:
    """Minimum time (s) of a rest-to-rest move of ``distance`` (m) by a point mass with
    ``|v| <= max_speed`` (m/s) and ``|a| <= max_acceleration`` (m/s^2): the trapezoid
    ``D/v + v/a`` when the speed limit is reached (``D a >= v^2``), else the triangle
    ``2 sqrt(D/a)``."""
    d = abs(distance)
    if d * max_acceleration >= max_speed ** 2:
        return d / max_speed + max_speed / max_acceleration
    return 2.0 * math.sqrt(d / max_acceleration)


def lag_drive_time(distance: float, top_speed: float, time_constant: float) -> float:
    """Minimum time (s) of a rest-to-rest move of ``distance`` (m) by a first-order drive
    ``v' = (V u - v)/tau``, ``|u| <= 1``: bang-bang, full drive for ``t1`` then full reverse
    for ``s = tau ln(2 - exp(-t1/tau))`` until rest, covering ``V (t1 - s)``; ``t1`` by
    bisection."""
    d = abs(distance)
    if d == 0.0:
        return 0.0
    tau = time_constant

    def stop(t1: float) -> float:
        return tau * math.log(2.0 - math.exp(-t1 / tau))

    low, high = 0.0, d / top_speed + 10.0 * tau
    for _ in range(200):
        middle = 0.5 * (low + high)
        if top_speed * (middle - stop(middle)) < d:
            low = middle
        else:
            high = middle
    return high + stop(high)


def pendulum_arc(state: np.ndarray, acceleration: float, jerk: float, duration: float,
                 rope_length: float, gravity: float) -> np.ndarray:
    """Exact end of an arc of the linear pendulum ``phi'' = -(g/l) phi - a/l`` under
    ``a(t) = acceleration + jerk t``: ``state = [x, v, phi, phi']`` (m, m/s, rad, rad/s).

    ``phi = -a(t)/g + C cos(w t) + S sin(w t)`` (the ramp's particular solution is exact)."""
    x, v, phi, rate = state
    h, w = duration, math.sqrt(gravity / rope_length)
    c = phi + acceleration / gravity
    s = (rate + jerk / gravity) / w
    cos, sin = math.cos(w * h), math.sin(w * h)
    end_acceleration = acceleration + jerk * h
    return np.array([x + v * h + acceleration * h * h / 2.0 + jerk * h ** 3 / 6.0,
                     v + acceleration * h + jerk * h * h / 2.0,
                     -end_acceleration / gravity + c * cos + s * sin,
                     -jerk / gravity - c * w * sin + s * w * cos])


def arcs_of(sequence: str, switches: Sequence[float], final_time: float
            ) -> list[tuple[str, float]] | None:
    """``[(symbol, duration)]`` of a JSON's arcs, ``None`` when they do not fit together."""
    symbols = sequence.split()
    times = [0.0, *switches, final_time]
    if len(symbols) != len(times) - 1:
        return None
    return [(symbol, b - a) for symbol, a, b in zip(symbols, times[:-1], times[1:], strict=True)]


def _level(symbol: str, plus: float, minus: float) -> float | None:
    if symbol == "+":
        return plus
    if symbol == "-":
        return minus
    if symbol in ("0", "0*"):
        return 0.0
    return None


@dataclass
class Findings:
    """The independent checks of one answer: what was checked, what failed."""

    checked: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def expect(self, name: str, ok: bool, detail: str = "") -> None:
        """Record check ``name``; a failure keeps ``detail``."""
        self.checked.append(name)
        if not ok:
            self.failures.append(f"{name}: {detail}" if detail else name)


def _scaled_terminal(findings: Findings, end: np.ndarray, target: Sequence[float],
                     scales: Sequence[float], names: Sequence[str]) -> float:
    errors = [0.0 if math.isnan(t) else abs(e - t) / s
              for e, t, s in zip(end, target, scales, strict=True)]  # NaN: free
    worst = max(errors)
    findings.expect("exact re-simulation: terminal state", worst <= RESIMULATION_TOLERANCE,
                    ", ".join(f"{n} off by {e:.1e}" for n, e in zip(names, errors, strict=True)
                              if e > RESIMULATION_TOLERANCE) + " (scaled)")
    return worst


def check_pendulum_arcs(findings: Findings, arcs: list[tuple[float, float, float]],
                        rope_length: float, gravity: float, max_speed: float,
                        max_acceleration: float, target: Sequence[float],
                        distance_scale: float) -> np.ndarray:
    """Propagate ``[(duration, start acceleration, jerk)]`` exactly from rest, check the speed
    bound on every arc (ends and the turning point) and the terminal ``target``
    (``[x, v, phi, phi']``); returns the end state."""
    state = np.zeros(4)
    fastest, negative = 0.0, 0.0
    for duration, acceleration, jerk in arcs:
        negative = min(negative, duration)
        if jerk and acceleration * (acceleration + jerk * duration) < 0.0:
            turn = -acceleration / jerk  # the speed's extremum inside the arc
            fastest = max(fastest, abs(pendulum_arc(state, acceleration, jerk, turn,
                                                    rope_length, gravity)[1]))
        state = pendulum_arc(state, acceleration, jerk, duration, rope_length, gravity)
        fastest = max(fastest, abs(state[1]))
    findings.expect("arcs of non-negative length", negative >= -1e-12, f"{negative:.1e} s")
    findings.expect("speed bound", fastest <= max_speed * (1.0 + RESIMULATION_TOLERANCE),
                    f"largest |v| {fastest:.9g} m/s > {max_speed:g}")
    w = math.sqrt(gravity / rope_length)
    angle = max_acceleration / gravity
    _scaled_terminal(findings, state, target, (distance_scale, max_speed, angle, angle * w),
                     ("position", "speed", "sway angle", "sway rate"))
    return state


def _global(findings: Findings, data: Mapping[str, Any], final_time: float) -> None:
    figures = data.get("global_check")
    if not figures or figures.get("applicable") is False:
        return
    findings.expect("LP global check passed", bool(figures.get("passed")),
                    f"difference {figures.get('difference_s')}")
    if figures.get("converged") and figures.get("independent_time_s") is not None:
        gap = abs(final_time - figures["independent_time_s"])
        findings.expect("independent optimum (LP + Newton)",
                        gap <= CAMPAIGN_INDEPENDENT_TOLERANCE, f"|T - T_ind| = {gap:.1e} s")


def _bound(findings: Findings, final_time: float, bound: float, what: str,
           slack: float = 0.0) -> None:
    findings.expect(f"rigid-body lower bound ({what})",
                    final_time >= bound * (1.0 - BOUND_SLACK) - slack,
                    f"T = {final_time:.9f} s < {bound:.9f} s")


# ----------------------------------------------------------------------- checkers
Checker = Callable[[Mapping[str, Any], Mapping[str, Any], Path | None], Findings]


def check_acceleration(case: Mapping[str, Any], data: Mapping[str, Any],
                       export: Path | None) -> Findings:
    """Hong's acceleration: the refined arcs propagated exactly, the closed form where
    valid, the global check, the bound ``vmax / a_max``."""
    f = Findings()
    l, v, a = (float(case[k]) for k in ("--rope-length", "--max-speed", "--max-accel"))
    g = float(data.get("gravity_m_s2") or GRAVITY)
    refined = data.get("refined") or {}
    time_found = refined.get("final_time_s")
    arcs = arcs_of(refined.get("sequence", ""), refined.get("switch_times_s", []),
                   time_found or 0.0) if time_found is not None else None
    f.expect("refined arcs reported", arcs is not None, "no refined sequence")
    if arcs is None or time_found is None:
        return f
    minus = -a if case["--mode"] == "bang-bang" else 0.0
    levels = [(d, _level(s, a, minus), 0.0) for s, d in arcs]
    f.expect("arc symbols known", all(x[1] is not None for x in levels), str(arcs))
    if any(x[1] is None for x in levels):
        return f
    check_pendulum_arcs(f, [(d, float(x or 0.0), 0.0) for d, x, _ in levels], l, g, v, a,
                        (math.nan, v, 0.0, 0.0), 1.0)  # the position is free
    analytic = data.get("analytic") or {}
    if analytic.get("available"):
        gap = abs(time_found - analytic["final_time_s"])
        f.expect("closed form (20)-(24)", gap <= CAMPAIGN_CLOSED_FORM_TOLERANCE,
                 f"|T - closed form| = {gap:.1e} s")
    _global(f, data, time_found)
    _bound(f, time_found, v / a, "vmax / a_max")
    return f


def check_transfer(case: Mapping[str, Any], data: Mapping[str, Any],
                   export: Path | None) -> Findings:
    """A constant-rope transfer: its arcs propagated exactly, the global check, the
    trapezoid; with a drive lag the largest speed reference too."""
    f = Findings()
    d, l, v, a = (float(case[k]) for k in ("--distance", "--rope-length", "--max-speed",
                                           "--max-accel"))
    g = float(data.get("gravity_m_s2") or GRAVITY)
    time_found = data.get("final_time_s")
    jerk = case.get("--max-jerk")
    arcs = arcs_of(data.get("sequence") or "", data.get("switch_times_s") or [],
                   time_found or 0.0) if time_found is not None else None
    f.expect("arcs reported", arcs is not None, "no sequence / switch times that fit")
    if arcs is None or time_found is None:
        return f
    if jerk is None:
        levels = [(dur, _level(s, a, -a), 0.0) for s, dur in arcs]
    else:
        levels = [(dur, None, _level(s, float(jerk), -float(jerk))) for s, dur in arcs]
    known = all((x[1] if jerk is None else x[2]) is not None for x in levels)
    f.expect("arc symbols known", known, data.get("sequence", ""))
    if not known:
        return f
    pieces: list[tuple[float, float, float]] = []
    acceleration = 0.0
    for dur, level, rate in levels:
        if jerk is None:
            pieces.append((dur, float(level or 0.0), 0.0))
        else:
            pieces.append((dur, acceleration, float(rate or 0.0)))
            acceleration += float(rate or 0.0) * dur
    if jerk is not None:
        largest = max([abs(p[1]) for p in pieces] + [abs(acceleration)])
        f.expect("acceleration bound (jerk arcs)", largest <= a * (1 + RESIMULATION_TOLERANCE),
                 f"largest |a| {largest:.9g}")
        f.expect("acceleration back to zero", abs(acceleration) <= a * RESIMULATION_TOLERANCE,
                 f"final a {acceleration:.2e}")
    check_pendulum_arcs(f, pieces, l, g, v, a, (d, 0.0, 0.0, 0.0), d)
    _global(f, data, time_found)
    _bound(f, time_found, rigid_body_time(d, v, a), "trapezoid")
    tau = case.get("--drive-time-constant")
    if tau is not None:
        peak = _peak_reference(pieces, float(tau))
        reported = data.get("peak_speed_reference_m_s")
        # exact here (arc ends and where a + tau j = 0); a sampled maximum may lie below it
        # by a sampling error, never above
        short = math.inf if reported is None else peak - float(reported)
        f.expect("largest speed reference v + tau a",
                 -1e-9 * peak <= short <= RESIMULATION_TOLERANCE * peak,
                 f"{peak!r} here, {reported!r} reported")
    if export is not None and case.get("--sample-time") is not None:
        check_setpoints(f, export, d, l, g, v, a, float(jerk) if jerk else None,
                        float(case["--sample-time"]), data)
    return f


def _peak_reference(pieces: Sequence[tuple[float, float, float]], tau: float) -> float:
    """``max |v + tau a|`` over arcs of ``(duration, start acceleration, jerk)``: at the arc
    ends and where ``a + tau j = 0`` inside one."""
    v, peak = 0.0, 0.0
    for duration, a0, j in pieces:
        candidates = [0.0, duration]
        if j and 0.0 < -(a0 + tau * j) / j < duration:
            candidates.append(-(a0 + tau * j) / j)
        for t in candidates:
            peak = max(peak, abs(v + a0 * t + j * t * t / 2.0 + tau * (a0 + j * t)))
        v += a0 * duration + j * duration * duration / 2.0
    return peak


def read_columns(path: Path) -> dict[str, np.ndarray]:
    """A CSV file with a header row as float columns."""
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], np.array([[float(x) for x in row] for row in rows[1:]])
    return {name: body[:, i] for i, name in enumerate(header)}


def check_setpoints(f: Findings, path: Path, distance: float, rope_length: float,
                    gravity: float, max_speed: float, max_acceleration: float,
                    max_jerk: float | None, sample_time: float, data: Mapping[str, Any]) -> None:
    """The exported PLC setpoints alone: the held accelerations propagated exactly cycle by
    cycle against the file's states, the terminal rest, the limits, the jerk steps."""
    try:
        table = read_columns(path)
    except (OSError, ValueError, IndexError) as error:
        f.expect("exported file readable", False, str(error))
        return
    t, a = table["time_s"], table["acceleration_m_s2"]
    steps = np.diff(t)
    f.expect("export: one row per cycle", bool(np.allclose(steps, sample_time, rtol=1e-9,
                                                           atol=1e-12)),
             f"steps {steps.min():.6g}-{steps.max():.6g} s")
    state = np.zeros(4)
    worst = 0.0
    w = math.sqrt(gravity / rope_length)
    angle = max_acceleration / gravity
    scales = (distance, max_speed, angle)
    for k, h in enumerate(steps):
        state = pendulum_arc(state, float(a[k]), 0.0, float(h), rope_length, gravity)
        found = (table["position_m"][k + 1], table["speed_m_s"][k + 1],
                 table["sway_angle_rad"][k + 1])
        worst = max(worst, *(abs(s - x) / c for s, x, c in zip(state[:3], found, scales,
                                                               strict=True)))
    f.expect("export: the file's states re-simulated", worst <= RESIMULATION_TOLERANCE,
             f"scaled {worst:.1e}")
    _scaled_terminal(f, state, (distance, 0.0, 0.0, 0.0),
                     (distance, max_speed, angle, angle * w),
                     ("position", "speed", "sway angle", "sway rate"))
    held = a[:-1]
    f.expect("export: acceleration bound",
             float(np.max(np.abs(held))) <= max_acceleration * (1 + 1e-9), "")
    f.expect("export: speed bound", float(np.max(np.abs(table["speed_m_s"])))
             <= max_speed * (1 + 1e-9), "")
    if max_jerk is not None:
        jumps = np.abs(np.diff(np.concatenate([[0.0], held, [0.0]])))
        f.expect("export: jerk limit per cycle", float(np.max(jumps))
                 <= max_jerk * sample_time * (1 + 1e-9),
                 f"largest step {np.max(jumps):.6g} > {max_jerk * sample_time:.6g} m/s^2")
    reported = data.get("sampled_final_time_s")
    f.expect("export: duration as reported", reported is not None
             and abs(float(t[-1]) - float(reported)) <= 1e-9 * max(1.0, float(t[-1])),
             f"{t[-1]!r} vs {reported!r}")
    if reported is not None:
        _bound(f, float(reported), rigid_body_time(distance, max_speed, max_acceleration),
               "trapezoid, sampled plan")


def double_pendulum_modes(rope_length: float, rigging_length: float, mass_ratio: float,
                          gravity: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The linear double pendulum (hook on ``rope_length``, payload on ``rigging_length``,
    ``mass_ratio = m2/m1``, absolute angles) from its Lagrangian::

        (1 + r) l1 q1'' + r l2 q2'' + (1 + r) g q1 = -(1 + r) a
        l1 q1'' + l2 q2'' + g q2 = -a

    Returns the natural frequencies ``w`` (rad/s), the mode shapes ``V`` (``q = V eta``) and
    the modal input gains ``c`` (``eta'' = -w^2 eta - c a``)."""
    r, l1, l2, g = mass_ratio, rope_length, rigging_length, gravity
    mass = np.array([[(1 + r) * l1, r * l2], [l1, l2]])
    stiffness = np.diag([(1 + r) * g, g])
    gain = np.array([1 + r, 1.0])
    system = np.linalg.solve(mass, stiffness)
    squares, shapes = np.linalg.eig(system)
    order = np.argsort(squares.real)
    squares, shapes = squares.real[order], shapes.real[:, order]
    modal = np.linalg.solve(shapes, np.linalg.solve(mass, gain))
    return np.sqrt(squares), shapes, modal


def double_pendulum_states(arcs: Sequence[tuple[float, float]], times: np.ndarray,
                           rope_length: float, rigging_length: float, mass_ratio: float,
                           gravity: float) -> np.ndarray:
    """Exact states ``[x, v, q1, q1', q2, q2']`` (rows) at ``times`` under piecewise-constant
    accelerations ``[(duration, a)]`` from rest, mode by mode with sin/cos."""
    w, shapes, modal = double_pendulum_modes(rope_length, rigging_length, mass_ratio, gravity)
    starts = np.concatenate([[0.0], np.cumsum([d for d, _ in arcs])])
    out = np.zeros((6, times.size))
    x = v = 0.0
    eta, rate = np.zeros(2), np.zeros(2)
    for index, (duration, a) in enumerate(arcs):
        t0 = starts[index]
        inside = (times >= t0) & ((times < starts[index + 1]) | (index == len(arcs) - 1))
        for j in np.nonzero(inside)[0]:
            h = times[j] - t0
            e, r = _modes(eta, rate, w, modal, a, h)
            out[:, j] = [x + v * h + a * h * h / 2, v + a * h, *(shapes @ e)[:1],
                         *(shapes @ r)[:1], *(shapes @ e)[1:], *(shapes @ r)[1:]]
        eta, rate = _modes(eta, rate, w, modal, a, duration)
        x, v = x + v * duration + a * duration * duration / 2, v + a * duration
    return out


def _modes(eta: np.ndarray, rate: np.ndarray, w: np.ndarray, modal: np.ndarray, a: float,
           h: float) -> tuple[np.ndarray, np.ndarray]:
    rest = -modal * a / w ** 2
    c, s = np.cos(w * h), np.sin(w * h)
    return rest + (eta - rest) * c + rate / w * s, -(eta - rest) * w * s + rate * c


def check_double_pendulum(case: Mapping[str, Any], data: Mapping[str, Any],
                          export: Path | None) -> Findings:
    """Both modes propagated exactly (the test's own modal solution), their frequencies
    against the JSON's, the exported samples against the propagation, the trapezoid."""
    f = Findings()
    d, l1, v, a = (float(case[k]) for k in ("--distance", "--rope-length", "--max-speed",
                                            "--max-accel"))
    l2 = float(case.get("--rigging-length") or 5.0)
    ratio = float(case.get("--mass-ratio") or 4.0)
    g = float(data.get("gravity_m_s2") or GRAVITY)
    time_found = data.get("final_time_s")
    arcs = arcs_of(data.get("sequence") or "", data.get("switch_times_s") or [],
                   time_found or 0.0) if time_found is not None else None
    f.expect("arcs reported", arcs is not None, "no sequence / switch times that fit")
    if arcs is None or time_found is None:
        return f
    levels = [(dur, _level(s, a, -a)) for s, dur in arcs]
    f.expect("arc symbols known", all(x is not None for _, x in levels), data["sequence"])
    if any(x is None for _, x in levels):
        return f
    pieces = [(dur, float(x or 0.0)) for dur, x in levels]
    w, _, _ = double_pendulum_modes(l1, l2, ratio, g)
    reported = data.get("natural_frequencies_rad_s") or []
    f.expect("natural frequencies (own Lagrangian)", len(reported) == 2 and bool(
        np.allclose(sorted(reported), w, rtol=1e-9)), f"{list(w)} vs {reported}")
    end = double_pendulum_states(pieces, np.array([time_found]), l1, l2, ratio, g)[:, 0]
    angle = a / g
    _scaled_terminal(f, end, (d, 0.0, 0.0, 0.0, 0.0, 0.0),
                     (d, v, angle, angle * w[1], angle, angle * w[1]),
                     ("position", "speed", "hook angle", "hook rate", "payload angle",
                      "payload rate"))
    ends = np.cumsum([p[0] for p in pieces])
    speeds = double_pendulum_states(pieces, np.concatenate([[0.0], ends]), l1, l2, ratio, g)[1]
    f.expect("speed bound", float(np.max(np.abs(speeds))) <= v * (1 + RESIMULATION_TOLERANCE),
             f"{np.max(np.abs(speeds)):.9g}")
    _bound(f, time_found, rigid_body_time(d, v, a), "trapezoid")
    if export is not None:
        try:
            table = read_columns(export)
        except (OSError, ValueError, IndexError) as error:
            f.expect("exported file readable", False, str(error))
            return f
        states = double_pendulum_states(pieces, table["time_s"], l1, l2, ratio, g)
        worst = max(float(np.max(np.abs(states[0] - table["position_m"]))) / d,
                    float(np.max(np.abs(states[1] - table["speed_m_s"]))) / v,
                    float(np.max(np.abs(states[2] - table["sway_angle_rad"]))) / angle,
                    float(np.max(np.abs(states[4] - table["payload_angle_rad"]))) / angle)
        f.expect("export: samples re-simulated", worst <= RESIMULATION_TOLERANCE,
                 f"scaled {worst:.1e}")
        f.expect("export: ends at the distance, at rest",
                 abs(table["position_m"][-1] - d) <= RESIMULATION_TOLERANCE * d
                 and abs(table["speed_m_s"][-1]) <= RESIMULATION_TOLERANCE * v, "")
    return f


def hoisting_rhs(state: np.ndarray, acceleration: float, rope_acceleration: float,
                 gravity: float) -> np.ndarray:
    """The nonlinear hoisting pendulum ``l phi'' + 2 l' phi' + g sin(phi) = -x'' cos(phi)``
    for ``state = [x, v, l, l', phi, phi']``."""
    _, v, length, rope_speed, phi, rate = state
    return np.array([v, acceleration, rope_speed, rope_acceleration, rate,
                     -(2.0 * rope_speed * rate + gravity * math.sin(phi)
                       + acceleration * math.cos(phi)) / length])


def rk4(state: np.ndarray, acceleration: float, rope_acceleration: float, duration: float,
        gravity: float, steps: int) -> np.ndarray:
    """``steps`` classical Runge-Kutta steps of :func:`hoisting_rhs` with held inputs."""
    h = duration / steps
    for _ in range(steps):
        k1 = hoisting_rhs(state, acceleration, rope_acceleration, gravity)
        k2 = hoisting_rhs(state + h / 2 * k1, acceleration, rope_acceleration, gravity)
        k3 = hoisting_rhs(state + h / 2 * k2, acceleration, rope_acceleration, gravity)
        k4 = hoisting_rhs(state + h * k3, acceleration, rope_acceleration, gravity)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def clearance_of(scene: Mapping[str, Any], load_x: np.ndarray, load_height: np.ndarray,
                 points: int = 10) -> float:
    """Smallest height (m) of the load above a stack it is over, along the load path
    (linearly interpolated, ``points`` per segment); ``inf`` when never over one."""
    fractions = np.linspace(0.0, 1.0, points + 1)[:-1]
    xs = np.concatenate([load_x[:-1, None] + np.diff(load_x)[:, None] * fractions,
                         ], axis=None)
    hs = np.concatenate([load_height[:-1, None] + np.diff(load_height)[:, None] * fractions],
                        axis=None)
    xs, hs = np.append(xs, load_x[-1]), np.append(hs, load_height[-1])
    lowest = math.inf
    for stack in scene.get("obstacles", []):
        over = (xs >= stack["from_m"]) & (xs <= stack["to_m"])
        if over.any():
            lowest = min(lowest, float(np.min(hs[over] - stack["height_m"])))
    return lowest


def check_scene(case: Mapping[str, Any], data: Mapping[str, Any],
                export: Path | None) -> Findings:
    """The exported trajectory alone: its inputs (the held trolley and rope accelerations,
    from the speed columns) integrated by RK4 on the nonlinear hoisting pendulum, the sway
    against the file's, the terminal state, the limits, the clearance of the load path
    (the file's and the re-simulated one), the rigid-body bounds."""
    f = Findings()
    scene = case[SCENE_FILE]
    trolley, hoist = scene["trolley"], scene["hoist"]
    g = GRAVITY
    time_found = data.get("final_time_s")
    f.expect("exported trajectory", export is not None and export.exists(), "none written")
    if export is None or not export.exists() or time_found is None:
        return f
    table = read_columns(export)
    keep = np.concatenate([[True], np.diff(table["time_s"]) > 0.0])  # stage ends appear twice
    table = {name: column[keep] for name, column in table.items()}
    t = table["time_s"]
    h = np.diff(t)
    f.expect("export: duration as reported", abs(t[-1] - time_found) <= 1e-9 * t[-1],
             f"{t[-1]!r} vs {time_found!r}")
    accelerations = np.diff(table["speed_m_s"]) / h
    rope_accelerations = np.diff(table["hoist_speed_m_s"]) / h
    state = np.array([table["position_m"][0], 0.0, hoist["start_rope_m"], 0.0, 0.0, 0.0])
    phis = [0.0]
    rope = [hoist["start_rope_m"]]
    xs = [state[0]]
    for k in range(h.size):
        state = rk4(state, float(accelerations[k]), float(rope_accelerations[k]), float(h[k]),
                    g, 4)
        phis.append(state[4])
        rope.append(state[2])
        xs.append(state[0])
    phi = np.array(phis)
    gap = float(np.max(np.abs(phi - table["sway_angle_rad"])))
    f.expect("export: sway re-simulated (RK4, nonlinear)", gap <= SCENE_SWAY_MATCH,
             f"largest difference {gap:.1e} rad")
    w = math.sqrt(g / hoist["end_rope_m"])
    amplitude = math.degrees(math.hypot(state[4], state[5] / w))
    f.expect("residual sway (RK4)", amplitude <= SCENE_SWAY_DEG, f"{amplitude:.2e} deg")
    move = abs(trolley["end_m"] - trolley["start_m"])
    f.expect("terminal position and rope (RK4)",
             abs(state[0] - trolley["end_m"]) <= 1e-6 * move
             and abs(state[2] - hoist["end_rope_m"]) <= 1e-6 * hoist["max_rope_m"]
             and abs(state[1]) <= 1e-6 * trolley["max_speed_m_s"]
             and abs(state[3]) <= 1e-6 * hoist["max_speed_m_s"],
             f"x {state[0]:.6f}, v {state[1]:.1e}, l {state[2]:.6f}, l' {state[3]:.1e}")
    for name, largest, limit in (
            ("trolley speed", np.max(np.abs(table["speed_m_s"])), trolley["max_speed_m_s"]),
            ("trolley acceleration", np.max(np.abs(accelerations)), trolley["max_accel_m_s2"]),
            ("hoist speed", np.max(np.abs(table["hoist_speed_m_s"])), hoist["max_speed_m_s"]),
            ("hoist acceleration", np.max(np.abs(rope_accelerations)),
             hoist["max_accel_m_s2"])):
        f.expect(f"{name} limit", float(largest) <= limit * (1 + RESIMULATION_TOLERANCE),
                 f"{float(largest)!r} > {limit!r}")
    shortest, longest = float(np.min(table["rope_length_m"])), float(
        np.max(table["rope_length_m"]))
    f.expect("rope limits", shortest >= hoist["min_rope_m"] - 1e-6
             and longest <= hoist["max_rope_m"] + 1e-6,
             f"rope {shortest!r}..{longest!r} m, limits {hoist['min_rope_m']!r}.."
             f"{hoist['max_rope_m']!r} m")
    rail = scene["rail_height_m"]
    required = scene.get("clearance_m", 0.0) - SCENE_CLEARANCE_SLACK
    x_file = table["position_m"] + table["rope_length_m"] * np.sin(table["sway_angle_rad"])
    y_file = rail - table["rope_length_m"] * np.cos(table["sway_angle_rad"])
    lowest = clearance_of(scene, x_file, y_file)
    f.expect("clearance of the exported load path", lowest >= required,
             f"{lowest:.6f} m < {scene.get('clearance_m', 0.0):g} m")
    lengths = np.array(rope)
    x_own = np.array(xs) + lengths * np.sin(phi)
    lowest_own = clearance_of(scene, x_own, rail - lengths * np.cos(phi))
    f.expect("clearance of the re-simulated load path", lowest_own >= required,
             f"{lowest_own:.6f} m")
    f.expect("ground clearance", float(np.min(rail - lengths * np.cos(phi))) > 0.0, "")
    _bound(f, time_found, rigid_body_time(move, trolley["max_speed_m_s"],
                                          trolley["max_accel_m_s2"]), "trolley trapezoid")
    _bound(f, time_found, rigid_body_time(abs(hoist["end_rope_m"] - hoist["start_rope_m"]),
                                          hoist["max_speed_m_s"], hoist["max_accel_m_s2"]),
           "hoist trapezoid")
    return f


def check_hoisting(case: Mapping[str, Any], data: Mapping[str, Any],
                   export: Path | None) -> Findings:
    """The trolley and hoist rigid-body bounds, and the result's own re-simulation figures
    (the CLI gives no input profile and no ``--export`` for a hoisting transfer: an
    independent re-simulation needs the API, see tests/test_reliability.py)."""
    f = Findings()
    time_found = data.get("final_time_s")
    f.expect("final time reported", time_found is not None, "")
    if time_found is None:
        return f
    d, v, a = (float(case[k]) for k in ("--distance", "--max-speed", "--max-accel"))
    change = abs(float(case["--hoist-to"]) - float(case["--rope-length"]))
    _bound(f, time_found, rigid_body_time(d, v, a), "trolley trapezoid")
    _bound(f, time_found, rigid_body_time(change, float(case.get("--hoist-speed") or 1.0),
                                          float(case.get("--hoist-accel") or 0.5)),
           "hoist trapezoid")
    # the hoisting pendulum's rules, as the scene's: residual sway within 1e-3 deg, the end
    # within 1e-6 of the move (the hoisting transfer itself checks neither: success is
    # IPOPT's)
    error, sway = data.get("terminal_error"), data.get("residual_sway_deg")
    size = max(d, float(case["--rope-length"]), float(case["--hoist-to"]))
    f.expect("re-simulated terminal error (the result's CVODES, model (25))",
             error is not None and float(error) <= RESIMULATION_TOLERANCE * size, f"{error}")
    f.expect("residual sway (the result's CVODES, model (25))",
             sway is not None and float(sway) <= SCENE_SWAY_DEG, f"{sway} deg")
    return f


def check_crane3d(case: Mapping[str, Any], data: Mapping[str, Any],
                  export: Path | None) -> Findings:
    """The first-order drives' bang-bang bound per axis, the stages adding up, the result's
    terminal error within its tolerance, a constrained variant not faster than the
    unconstrained one (the JSON gives the voltages only as arc levels: ``0`` arcs are the
    minimum-effort interior, so no re-simulation from the JSON)."""
    f = Findings()
    time_found = data.get("final_time_s")
    f.expect("final time reported", time_found is not None, "")
    if time_found is None:
        return f
    start, target = case["--start"], case["--target"]
    for axis, (speed, tau) in enumerate(CRANE3D_DRIVES):
        move = float(target[axis]) - float(start[axis])
        _bound(f, time_found, lag_drive_time(move, speed, tau),
               ("trolley", "girder", "hoist")[axis] + " drive", slack=CRANE3D_TERMINAL_M / speed)
    stages = data.get("stage_durations_s") or []
    # the minimum-effort solve may take CRANE3D_EFFORT_SLACK longer than the minimum time,
    # and its clock bound holds to IPOPT's bound relaxation (bound_relax_factor 1e-8 of
    # max(1, |bound|)): 5e-8 s over the slack was seen (seed 9, crane3d-consistent #151)
    f.expect("stages add up", abs(sum(stages) - time_found)
             <= CRANE3D_EFFORT_SLACK * time_found + 2e-8 * max(1.0, time_found),
             f"{sum(stages)!r} vs {time_found!r}")
    terminal = data.get("terminal_error") or {}
    f.expect("terminal error within the result's tolerance",
             float(terminal.get("position_m", math.inf)) <= CRANE3D_TERMINAL_M
             and float(terminal.get("speed_m_s", math.inf)) <= CRANE3D_TERMINAL_M, str(terminal))
    cost = data.get("time_cost_relative")
    if cost is not None:
        f.expect("not faster than the unconstrained optimum", float(cost) >= -1e-7,
                 f"relative time cost {cost}")
    return f


def _certified_flag(data: Mapping[str, Any]) -> bool:
    return bool(data.get("success")) and data.get("certified") is not False


def _scene_certified(data: Mapping[str, Any]) -> bool:
    return bool(data.get("success")) and bool(data.get("checks_passed"))


def _strict_certified(data: Mapping[str, Any]) -> bool:
    return bool(data.get("success")) and data.get("certified") is True


@dataclass(frozen=True)
class Family:
    """A campaign family: its declared domain, its checker, what counts as certified."""

    domain: Domain
    check: Checker
    certified: Callable[[Mapping[str, Any]], bool]


FAMILIES: dict[str, Family] = {
    "acceleration": Family(domain("acceleration"), check_acceleration, _strict_certified),
    "transfer": Family(domain("transfer"), check_transfer, _strict_certified),
    "jerk-limited": Family(domain("jerk-limited"), check_transfer, _strict_certified),
    "drive-lag": Family(domain("drive-lag"), check_transfer, _strict_certified),
    "hoisting": Family(domain("hoisting"), check_hoisting, _certified_flag),
    "double-pendulum": Family(domain("double-pendulum"), check_double_pendulum,
                              _strict_certified),
    "scene": Family(domain("scene"), check_scene, _scene_certified),
    "crane3d": Family(domain("crane3d"), check_crane3d, _certified_flag),
    "crane3d-braking": Family(domain("crane3d-braking"), check_crane3d, _certified_flag),
    "crane3d-consistent": Family(domain("crane3d-consistent"), check_crane3d,
                                 _certified_flag),
}
if [d.family for d in DOMAINS] != list(FAMILIES):
    raise RuntimeError("every declared domain needs a family of the campaign")


def draw_case(family: str, index: int, seed: int) -> dict[str, Any]:
    """Case ``index`` of ``family``: from its own stream, the same whatever else runs."""
    rng = np.random.default_rng([seed, zlib.crc32(family.encode()), index])
    return FAMILIES[family].domain.draw(rng)


@dataclass
class Outcome:
    """One case of the campaign."""

    family: str
    index: int
    command: str
    outcome: str  # certified, not certified, refused, crashed, timed out
    exit_code: int | None
    wall: float
    check_failures: list[str] = field(default_factory=list)
    checked: int = 0
    message: str = ""
    cpu: float | None = None  # CPU seconds of the subprocess (one worker only), else None


OUTCOMES = ("certified", "not certified", "refused", "crashed", "timed out")


def _command_line(argv: Sequence[str], scene: Mapping[str, Any] | None) -> str:
    words = ["crane-ocp", *argv]
    text = " ".join(words)
    if scene is not None:
        text += "   # FILE.json = " + json.dumps(scene, separators=(",", ":"))
    return text


def run_case(family: str, index: int, seed: int, timeout: float = TIMEOUT,
             python: str = sys.executable, in_process: bool = False) -> Outcome:
    """Draw case ``index`` of ``family``, run the CLI on it (a subprocess with ``timeout``, or
    ``crane_ocp.cli.main.main`` in this process when ``in_process``), check the answer."""
    with tempfile.TemporaryDirectory(prefix="reliability-") as folder:
        return solve_case(family, index, seed, Path(folder), timeout, python, in_process)[0]


def solve_case(family: str, index: int, seed: int, folder: Path, timeout: float = TIMEOUT,
               python: str = sys.executable, in_process: bool = False
               ) -> tuple[Outcome, dict[str, Any], Any, Path | None]:
    """As :func:`run_case`, in ``folder`` (kept): the outcome, the case, the JSON answer
    (``None`` without one) and the exported file (``None`` without one)."""
    spec = FAMILIES[family]
    case = draw_case(family, index, seed)
    argv = spec.domain.argv({k: v for k, v in case.items() if k != SCENE_FILE})
    scene = case.get(SCENE_FILE)
    scene_path = folder / "scene.json"
    if scene is not None:
        scene_path.write_text(json.dumps(scene))
        argv.insert(1, str(scene_path))
    export = folder / f"plan.{spec.domain.exports}" if spec.domain.exports else None
    words = [*argv, "--json"] + (["--export", str(export)] if export else [])
    shown = _command_line([*argv, "--json"] + (["--export", "FILE.csv"] if export else []),
                          scene).replace(str(scene_path), "FILE.json")
    begin, used = time.perf_counter(), _children_cpu()
    if in_process:
        code, stdout, stderr = _in_process(words)
    else:
        try:
            done = subprocess.run([python, "-m", "crane_ocp", *words], capture_output=True,
                                  text=True, timeout=timeout, cwd=folder,
                                  env={**os.environ, "MPLBACKEND": "Agg"})
        except subprocess.TimeoutExpired:
            return (Outcome(family, index, shown, "timed out", None,
                            time.perf_counter() - begin, message=f"over {timeout:g} s",
                            cpu=_children_cpu() - used),
                    case, None, None)
        code, stdout, stderr = done.returncode, done.stdout, done.stderr
    wall = time.perf_counter() - begin
    cpu = None if in_process else _children_cpu() - used
    written = export if export and export.exists() else None
    try:
        data = json.loads(stdout)
    except json.JSONDecodeError:
        data = None
    outcome = judge(family, index, case, shown, code, stdout, stderr, wall, written)
    outcome.cpu = cpu
    return outcome, case, data, written


def _children_cpu() -> float:
    """User and system CPU seconds of this process's finished children (exact per case
    with one worker; with several, cases overlap and :attr:`Outcome.cpu` is dropped)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _in_process(words: Sequence[str]) -> tuple[int, str, str]:
    """``crane-ocp words`` in this process: exit code, standard output and error (an
    exception that escapes is a crash, exit code -1, its traceback on standard error)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(words))
        except SystemExit as stop:
            code = int(stop.code or 0)
        except Exception:  # a crash is an outcome of the campaign, not of the benchmark
            import traceback

            traceback.print_exc()
            code = -1
    return code, out.getvalue(), err.getvalue()


def judge(family: str, index: int, case: Mapping[str, Any], shown: str, code: int,
          stdout: str, stderr: str, wall: float, export: Path | None) -> Outcome:
    """The outcome of one run: its exit code, output and (for exit 0) the checks."""
    spec = FAMILIES[family]
    message = next((line for line in stderr.splitlines()
                    if line.strip() and "note: outside" not in line), "")
    if code not in (0, 1, 2) or "Traceback (most recent call last)" in stderr:
        tail = stderr.strip().splitlines()[-1:] or [""]
        return Outcome(family, index, shown, "crashed", code, wall, message=tail[0])
    if code == 2:
        if "intervals" in message and "--intervals" not in shown:
            message = "names intervals, which the case does not give: " + message
        return Outcome(family, index, shown, "refused", 2, wall, message=message)
    if code == 1:
        return Outcome(family, index, shown, "not certified", 1, wall, message=message)
    try:
        data = json.loads(stdout)
    except json.JSONDecodeError:
        data = None
    if not isinstance(data, dict):
        return Outcome(family, index, shown, "crashed", 0, wall,
                       message="exit 0 without JSON on standard output")
    findings = Findings()
    if not spec.certified(data):
        findings.expect("exit 0 only when certified", False,
                        f"success {data.get('success')}, certified {data.get('certified')}")
    try:
        checked = spec.check(case, data, export)
    except (KeyError, TypeError, ValueError, IndexError, ZeroDivisionError) as error:
        checked = Findings(["the checker"], [f"the checker could not read the answer: "
                                             f"{type(error).__name__}: {error}"])
    findings.checked += checked.checked
    findings.failures += checked.failures
    return Outcome(family, index, shown, "certified", 0, wall, findings.failures,
                   len(findings.checked), message)


def campaign(families: Sequence[str], cases: int, seed: int, workers: int = 1,
             timeout: float = TIMEOUT, progress: bool = True,
             python: str = sys.executable, first: int = 0) -> list[Outcome]:
    """Cases ``first`` to ``first + cases - 1`` of each of ``families``, ``workers`` at a
    time (each case is drawn from its own stream: a run split by ``first`` is the same)."""
    jobs = [(family, index) for family in families for index in range(first, first + cases)]
    done: list[Outcome] = []

    def one(job: tuple[str, int]) -> Outcome:
        outcome = run_case(job[0], job[1], seed, timeout, python)
        if workers > 1:
            outcome.cpu = None
        if progress:
            flag = " CHECK FAILED" if outcome.check_failures else ""
            cpu = "" if outcome.cpu is None else f", {outcome.cpu:.1f} s CPU"
            print(f"[{len(done) + 1}/{len(jobs)}] {outcome.family} #{outcome.index}: "
                  f"{outcome.outcome}{flag} ({outcome.wall:.1f} s{cpu})", file=sys.stderr,
                  flush=True)
        done.append(outcome)
        return outcome

    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        results = list(pool.map(one, jobs))
    return results


def _percentile(values: Sequence[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def campaign_table(outcomes: Sequence[Outcome], command: str) -> str:
    """The Markdown table of the campaign and its failing cases, verbatim."""
    lines = [f"Campaign: `{command}`", "",
             "| family | tried | certified | not certified | refused | crashed | timed out | "
             "independent-check failures | wall median (s) | wall p95 (s) | wall max (s) | "
             "CPU median / max (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    families = list(dict.fromkeys(o.family for o in outcomes))
    for family in families:
        rows = [o for o in outcomes if o.family == family]
        counts = [sum(o.outcome == name for o in rows) for name in OUTCOMES]
        failures = sum(bool(o.check_failures) for o in rows)
        walls = [o.wall for o in rows]
        cpus = [o.cpu for o in rows if o.cpu is not None]
        cpu = f"{_percentile(cpus, 50):.1f} / {max(cpus):.1f}" if cpus else "-"
        lines.append(f"| {family} | {len(rows)} | " + " | ".join(str(c) for c in counts)
                     + f" | {failures} | {_percentile(walls, 50):.1f} | "
                     f"{_percentile(walls, 95):.1f} | {max(walls):.1f} | {cpu} |")
    bad = [o for o in outcomes if o.outcome != "certified" or o.check_failures]
    lines.append("")
    if not bad:
        lines.append("Every case certified, every independent check passed.")
    else:
        lines += ["Failing cases (command line, outcome, what failed):", ""]
        for o in bad:
            what = "; ".join(o.check_failures) if o.check_failures else o.message
            lines.append(f"- {o.family} #{o.index}, {o.outcome}"
                         + (f", exit {o.exit_code}" if o.exit_code is not None else "")
                         + f", {o.wall:.1f} s" + ("" if o.cpu is None else f" ({o.cpu:.1f} s CPU)")
                         + f": `{o.command}`" + (f" -- {what}" if what else ""))
    return "\n".join(lines) + "\n"


def bad_input_table(bad: Sequence[tuple[str, int, int]]) -> str:
    """The bad-input classes as a Markdown table."""
    lines = ["| bad input | exit code | expected |", "|---|---|---|"]
    lines += [f"| {name} | {code} | {expected} |" for name, code, expected in bad]
    return "\n".join(lines) + "\n"


#: The markers of the campaign table in docs/reliability.md.
BEGIN, END = "<!-- campaign table: begin -->", "<!-- campaign table: end -->"


def write_docs(text: str, path: Path = ROOT / "docs" / "reliability.md") -> bool:
    """Replace the campaign table between :data:`BEGIN` and :data:`END` in ``path``."""
    document = path.read_text()
    if BEGIN not in document or END not in document:
        return False
    head, rest = document.split(BEGIN, 1)
    path.write_text(head + BEGIN + "\n\n" + text + "\n" + END + rest.split(END, 1)[1])
    return True


def main_benchmark(argv: Sequence[str] | None = None) -> int:
    """``python benchmarks/reliability.py``: the campaign (or the legacy in-process run)."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--cases", type=int, help="cases per family (default 200; 10 with "
                        "--quick)")
    parser.add_argument("--first-case", type=int, default=0, help="index of the first case "
                        "of each family (split a campaign over runs: cases are drawn from "
                        "their own streams)")
    parser.add_argument("--quick", action="store_true", help="a small run: 10 cases per "
                        "family (legacy run: 100 accelerations, 20 transfers)")
    parser.add_argument("--families", help="comma-separated families (default all: "
                        + ",".join(FAMILIES) + ")")
    parser.add_argument("--workers", type=int, default=1, help="cases run at once (local "
                        "processes)")
    parser.add_argument("--timeout", type=float, default=TIMEOUT, help="seconds per case")
    parser.add_argument("--seed", type=int, default=9)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "reliability.md"))
    parser.add_argument("--no-docs", action="store_true",
                        help="do not write the table into docs/reliability.md")
    parser.add_argument("--no-bad-inputs", action="store_true",
                        help="skip the bad-input classes")
    parser.add_argument("--accel", type=int, help="legacy in-process run: acceleration cases")
    parser.add_argument("--transfers", type=int, help="legacy in-process run: transfer cases")
    parser.add_argument("--log", help="legacy run: append one line per transfer to this file")
    parser.add_argument("--transfer-cases", default=":", metavar="A:B",
                        help="legacy run: only the transfers A to B-1 of the drawn ones")
    args = parser.parse_args(argv)
    if args.accel is not None or args.transfers is not None or args.log \
            or args.transfer_cases != ":":
        return legacy_benchmark(args, parser)
    families = args.families.split(",") if args.families else list(FAMILIES)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown:
        parser.error(f"unknown families {unknown}; known: {', '.join(FAMILIES)}")
    cases = args.cases if args.cases is not None else (10 if args.quick else 200)
    command = ("python benchmarks/reliability.py" + f" --cases {cases}"
               + (f" --families {','.join(families)}" if args.families else "")
               + f" --workers {args.workers} --seed {args.seed}"
               + (f" --first-case {args.first_case}" if args.first_case else ""))
    begin, load = time.perf_counter(), os.getloadavg()[0]
    outcomes = campaign(families, cases, args.seed, args.workers, args.timeout,
                        first=args.first_case)
    text = campaign_table(outcomes, command) + "\nDeclared domains (crane_ocp.domains):\n\n"
    text += "".join(f"- {FAMILIES[f].domain.describe()}\n" for f in families)
    text += (f"\n{len(outcomes)} cases in {time.perf_counter() - begin:.0f} s wall "
             f"({args.workers} worker(s), {os.cpu_count()} cores; load average {load:.1f} at "
             f"the start, {os.getloadavg()[0]:.1f} at the end).\n")
    bad = [] if args.no_bad_inputs else run_bad_inputs()
    if bad:
        text += "\nBad-input classes (in this process):\n\n" + bad_input_table(bad)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    if not args.no_docs and not write_docs(text):
        print("docs/reliability.md has no campaign markers: not written", file=sys.stderr)
    print(text)
    failed = any(o.outcome != "certified" or o.check_failures for o in outcomes)
    return 1 if failed or any(code != expected for _, code, expected in bad) else 0


def legacy_benchmark(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """The in-process run of issue 9 (``--accel``/``--transfers``), as before."""
    try:
        a, b = (int(x) if x else None for x in args.transfer_cases.split(":"))
    except ValueError:
        parser.error("--transfer-cases must be A:B")
    accel = args.accel if args.accel is not None else (100 if args.quick else 1000)
    transfers = args.transfers if args.transfers is not None else (20 if args.quick else 200)
    command = ("python benchmarks/reliability.py"
               + (" --quick" if args.quick else "") + f" --seed {args.seed}"
               + (f" --accel {args.accel}" if args.accel is not None else "")
               + (f" --transfers {args.transfers}" if args.transfers is not None else "")
               + (" --no-bad-inputs" if args.no_bad_inputs else "")
               + (f" --transfer-cases {args.transfer_cases}"
                  if args.transfer_cases != ":" else ""))
    tallies, bad = run(accel, transfers, args.seed, bad=not args.no_bad_inputs,
                       log=Path(args.log) if args.log else None, cases=slice(a, b))
    text = table(tallies, bad, command)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return 0 if all(code == expected for _, code, expected in bad) else 1


if __name__ == "__main__":
    raise SystemExit(main_benchmark())
