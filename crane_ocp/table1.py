"""Table 1 of Hong, Sohn & Lee (1997), recomputed, with the residual sway of every pattern.

The paper's Table 1 compares acceleration times (time from rest to ``vmax = 3 m/s`` with
``a_max = 1 m/s^2``) of its velocity patterns for rope lengths 20 m and 7 m, and of the
double-stage pattern while hoisting 20 m -> 7 m at 1 m/s. :data:`PAPER_TABLE1` holds the
published values -- the only results typed into this package; everything else is computed
from the closed forms of :mod:`crane_ocp.patterns` and measured on the pendulum models.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from crane_ocp.errors import InvalidParameterError, require_integer, require_positive
from crane_ocp.models import GRAVITY, hoisting_pendulum
from crane_ocp.patterns import (
    DOUBLE_STAGE_READINGS,
    BangBang,
    BangOffBang,
    ConstantRopePattern,
    DoubleStage,
    SteppedFirst,
    SteppedSecond,
    Trapezoidal,
    VelocityPattern,
)
from crane_ocp.simulate import PiecewiseConstant, linear_sway_response, simulate

__all__ = ["PAPER_SOURCE", "PAPER_TABLE1", "TABLE1_MAX_SPEED", "TABLE1_MAX_ACCELERATION",
           "TABLE1_ROPE_LENGTHS", "TABLE1_HOIST", "AGREEMENT_TOLERANCE", "SWAY_FREE_TOLERANCE",
           "Table1Row", "table1_patterns", "table1_rows", "table1_json", "format_table1",
           "sway_history", "phase_arcs"]

#: Where the published numbers come from.
PAPER_SOURCE = (
    "K.-S. Hong, S.-C. Sohn, M. H. Lee, 'Sway Control of a Container Crane (Part II): "
    "Regulation of the Pendulum Sway through Patternizing Trolley Moving Velocity', J. Control, "
    "Automation and Systems Engineering (ICASE) 3(2), 1997, Table 1")

#: Published data: Table 1 of Hong, Sohn & Lee (1997), acceleration times (s), keyed by
#: (pattern, rope length at the start (m)). Cited as printed; not used in any computation.
PAPER_TABLE1: Mapping[tuple[str, float], float] = {("trapezoidal", 20.0): 8.971,
                                                   ("trapezoidal", 7.0): 5.307,
                                                   ("stepped-1", 20.0): 5.986,
                                                   ("stepped-1", 7.0): 4.154,
                                                   ("stepped-2", 20.0): 4.493,
                                                   ("stepped-2", 7.0): 3.577,
                                                   ("bang-bang", 20.0): 5.701,
                                                   ("bang-bang", 7.0): 4.116,
                                                   ("bang-off-bang", 20.0): 5.986,
                                                   ("bang-off-bang", 7.0): 4.154,
                                                   ("double-stage", 20.0): 7.418}

#: The drive limits and rope lengths of Table 1 (problem data stated in the paper's text).
TABLE1_MAX_SPEED = 3.0  # m/s
TABLE1_MAX_ACCELERATION = 1.0  # m/s^2
TABLE1_ROPE_LENGTHS: tuple[float, ...] = (20.0, 7.0)  # m
#: Hoisting case: (initial rope length (m), final rope length (m), hoist speed (m/s)).
TABLE1_HOIST: tuple[float, float, float] = (20.0, 7.0, 1.0)

#: A computed time agrees with the paper when within one unit of its last printed digit (s).
AGREEMENT_TOLERANCE = 1e-3
#: A pattern is called sway-free when its residual amplitude is below this (rad).
SWAY_FREE_TOLERANCE = 1e-9

_CONSTANT_ROPE: tuple[type[ConstantRopePattern], ...] = (Trapezoidal, SteppedFirst, SteppedSecond,
                                                         BangBang, BangOffBang)


@dataclass(frozen=True)
class Table1Row:
    """One row of the recomputed Table 1 (units in the key names; sway in degrees).

    Attributes
    ----------
    pattern : str
        ``trapezoidal``, ``stepped-1``, ``stepped-2``, ``bang-bang``, ``bang-off-bang`` or
        ``double-stage``.
    rope_length_m, rope_length_end_m : float
        Rope length at the start and at the end of the acceleration (m); for double-stage the
        end value is the hoist's target length.
    reading : str or None
        For double-stage, which T_d enters eqs. (27)-(29) (see
        :class:`~crane_ocp.patterns.DoubleStage`); None otherwise.
    paper_time_s, time_s, difference_s : float
        Published and computed acceleration times and their difference (s).
    agrees_with_paper : bool
        ``|difference_s| <= AGREEMENT_TOLERANCE``.
    final_speed_m_s, distance_m : float
        Speed at the end of the acceleration (m/s) and distance travelled meanwhile (m).
    residual_sway_deg, residual_sway_nonlinear_deg : float
        Residual amplitude ``sqrt(phi^2 + (phi'/w)^2)`` (deg) at the end of the acceleration
        on the linear model -- eq. (1) exactly, or eq. (25) for double-stage -- and on its
        nonlinear form (``sin``/``cos``), both by CVODES except eq. (1).
    residual_sway_model, residual_sway_nonlinear_model : str
        The models used for those two numbers.
    residual_sway_approximate_deg : float or None
        Double-stage: on the damped time-invariant model (30) it was designed on.
    residual_sway_after_hoist_deg, residual_sway_nonlinear_after_hoist_deg : float or None
        Double-stage: when the hoist stops at ``rope_length_end_m`` (the amplitude then stays).
    sway_free : bool
        ``residual_sway_deg`` below :data:`SWAY_FREE_TOLERANCE` (in rad).
    remark : str
        In words, where the computed time disagrees with the paper or the pattern is not
        sway-free; empty otherwise.
    """

    pattern: str
    rope_length_m: float
    rope_length_end_m: float
    reading: str | None
    paper_time_s: float
    time_s: float
    difference_s: float
    agrees_with_paper: bool
    final_speed_m_s: float
    distance_m: float
    residual_sway_deg: float
    residual_sway_nonlinear_deg: float
    residual_sway_model: str
    residual_sway_nonlinear_model: str
    residual_sway_approximate_deg: float | None
    residual_sway_after_hoist_deg: float | None
    residual_sway_nonlinear_after_hoist_deg: float | None
    sway_free: bool
    remark: str

    def to_dict(self) -> dict[str, Any]:
        """The row as a JSON-ready dictionary."""
        return asdict(self)


def table1_patterns(gravity: float = GRAVITY) -> list[VelocityPattern]:
    """The pattern objects behind Table 1, in the table's order.

    Constant rope length: each constant-rope pattern for 20 m, then for 7 m; then the
    double-stage pattern for hoisting 20 m -> 7 m in both readings (``"table1"`` first).

    Parameters
    ----------
    gravity : float
        g (m/s^2).
    """
    g = require_positive("gravity", gravity)
    common = {"max_speed": TABLE1_MAX_SPEED, "max_acceleration": TABLE1_MAX_ACCELERATION}
    patterns: list[VelocityPattern] = [
        cls(rope_length=length, gravity=g, **common)
        for length in TABLE1_ROPE_LENGTHS
        for cls in _CONSTANT_ROPE]
    start, end, hoist_speed = TABLE1_HOIST
    patterns += [
        DoubleStage(initial_rope_length=start, final_rope_length=end, hoist_speed=hoist_speed,
                    reading=reading, gravity=g, **common)
        for reading in DOUBLE_STAGE_READINGS]
    return patterns


def _stepped_second_prediction(pattern: SteppedSecond) -> float:
    """Residual amplitude (rad) predicted by the paper's own eq. (5) for stepped #2."""
    w = pattern.angular_frequency
    return (4.0 * pattern.max_acceleration / pattern.gravity
            * abs(math.sin(w * pattern.first_pulse_duration / 2.0))
            * abs(math.cos(w * pattern.second_pulse_start / 2.0)))


def _row(pattern: VelocityPattern, fastest_sway_free: Mapping[float, float]) -> Table1Row:
    remarks: list[str] = []
    reading: str | None
    approximate: float | None
    after: float | None
    after_nonlinear: float | None
    if isinstance(pattern, DoubleStage):
        start, end, reading = (pattern.initial_rope_length, pattern.final_rope_length,
                               pattern.reading)
        linear = pattern.residual_sway("linear")
        nonlinear = pattern.residual_sway("nonlinear")
        approximate = pattern.residual_sway("approximate").residual_amplitude_deg
        after = pattern.residual_sway("linear", after_hoist=True).residual_amplitude_deg
        after_nonlinear = pattern.residual_sway("nonlinear",
                                                after_hoist=True).residual_amplitude_deg
        models = ("eq. (25), l = a + b t (CVODES)", "eq. (25) with sin/cos (CVODES)")
    elif isinstance(pattern, ConstantRopePattern):
        start = end = pattern.rope_length
        reading = None
        linear = pattern.residual_sway("linear")
        nonlinear = pattern.residual_sway("nonlinear")
        approximate = after = after_nonlinear = None
        models = ("eq. (1), exact", "l phi'' + g sin phi = -x'' cos phi (CVODES)")
    else:
        raise InvalidParameterError("pattern", "is not a pattern of Table 1", type(pattern))

    paper = PAPER_TABLE1[(pattern.name, start)]
    time = pattern.acceleration_time
    difference = time - paper
    agrees = abs(difference) <= AGREEMENT_TOLERANCE
    sway_free = linear.residual_amplitude < SWAY_FREE_TOLERANCE

    if not agrees:
        remarks.append(
            f"computed {time:.4f} s disagrees with the paper's {paper:.3f} s ({difference:+.3f} s)")
    elif abs(difference) > 0.5 * AGREEMENT_TOLERANCE:
        remarks.append(
            f"computed {time:.5f} s rounds to {time:.3f} s, not the paper's {paper:.3f} s "
            f"(off by {difference:+.5f} s, less than one unit of its last digit)")
    if isinstance(pattern, DoubleStage):
        if reading == "table1":
            remarks.append(
                f"reproduces Table 1 only with T_d = {pattern.averaging_time:.4g} s (the hoisting "
                f"duration) inside eqs. (27)-(29), not the {time:.4f} s period it produces")
        else:
            remarks.append(
                f"T_d = 2 pi / w_d(T_d) = {time:.4f} s is the fixed point of eqs. (27)-(30)")
        remarks.append(
            f"sway-free on the approximate model (30) ({approximate:.1e} deg) but not on the "
            f"exact model (25): {linear.residual_amplitude_deg:.3f} deg at the end of the "
            f"acceleration, {after:.3f} deg once the hoist stops at {end:g} m")
    elif not sway_free:
        if isinstance(pattern, SteppedSecond):
            predicted = math.degrees(_stepped_second_prediction(pattern))
            remarks.append(
                f"not sway-free: leaves {linear.residual_amplitude_deg:.3f} deg "
                f"(eq. (5) gives {predicted:.3f} deg); T2' = pi/(2w) + T1/2 is where the sway "
                f"rate, not the angle, vanishes (section 2.2 sets phi' to zero)")
        else:
            remarks.append(f"not sway-free: leaves {linear.residual_amplitude_deg:.3g} deg")
        fastest = fastest_sway_free.get(start)
        if fastest is not None and time < fastest:
            remarks.append(
                f"it beats the time-optimal sway-free {fastest:.4f} s only by leaving the load "
                f"swinging")
    return Table1Row(pattern=pattern.name, rope_length_m=start, rope_length_end_m=end,
                     reading=reading, paper_time_s=paper, time_s=time, difference_s=difference,
                     agrees_with_paper=agrees, final_speed_m_s=pattern.final_speed,
                     distance_m=pattern.distance, residual_sway_deg=linear.residual_amplitude_deg,
                     residual_sway_nonlinear_deg=nonlinear.residual_amplitude_deg,
                     residual_sway_model=models[0], residual_sway_nonlinear_model=models[1],
                     residual_sway_approximate_deg=approximate, residual_sway_after_hoist_deg=after,
                     residual_sway_nonlinear_after_hoist_deg=after_nonlinear, sway_free=sway_free,
                     remark="; ".join(remarks))


def table1_rows(gravity: float = GRAVITY) -> list[Table1Row]:
    """Recompute every row of Table 1 and measure the residual sway of each pattern.

    Parameters
    ----------
    gravity : float
        g (m/s^2).

    Returns
    -------
    list of Table1Row
        In the order of :func:`table1_patterns`.
    """
    patterns = table1_patterns(gravity)
    fastest = {p.rope_length: p.acceleration_time for p in patterns if isinstance(p, BangBang)}
    return [_row(p, fastest) for p in patterns]


def table1_json(rows: list[Table1Row] | None = None) -> dict[str, Any]:
    """``{"rows": [...], "source": ..., "units": ...}`` ready for ``json.dumps``.

    Parameters
    ----------
    rows : list of Table1Row, optional
        Default: :func:`table1_rows`.
    """
    rows = table1_rows() if rows is None else rows
    return {"rows": [row.to_dict() for row in rows], "source": PAPER_SOURCE,
            "max_speed_m_s": TABLE1_MAX_SPEED, "max_acceleration_m_s2": TABLE1_MAX_ACCELERATION,
            "hoist_speed_m_s": TABLE1_HOIST[2], "sway_free_tolerance_rad": SWAY_FREE_TOLERANCE}


def format_table1(rows: list[Table1Row] | None = None) -> str:
    """Table 1 as text for people: published and computed times, residual sway in degrees,
    and numbered notes in words below the table.

    Parameters
    ----------
    rows : list of Table1Row, optional
        Default: :func:`table1_rows`.
    """
    rows = table1_rows() if rows is None else rows
    header = (
        f"{'pattern':<15} {'rope (m)':<9} {'reading':<16} {'paper (s)':>9} "
        f"{'computed (s)':>12} {'sway lin (deg)':>14} {'sway nonlin (deg)':>17}  note")
    lines = [
        "Table 1 of Hong, Sohn & Lee (1997): acceleration time from rest to "
        f"{TABLE1_MAX_SPEED:g} m/s, a_max = {TABLE1_MAX_ACCELERATION:g} m/s^2",
        "(paper values are published data; sway is the residual amplitude "
        "sqrt(phi^2 + (phi'/w)^2) at the end of the acceleration)",
        "",
        header,
        "-" * len(header)]
    notes: list[str] = []
    for row in rows:
        rope = (
            f"{row.rope_length_m:g}"
            if row.rope_length_end_m == row.rope_length_m
            else f"{row.rope_length_m:g}->{row.rope_length_end_m:g}")
        mark = ""
        if row.remark:
            notes.append(row.remark)
            mark = f"[{len(notes)}]"
        lines.append(
            f"{row.pattern:<15} {rope:<9} {row.reading or '':<16} {row.paper_time_s:>9.3f} "
            f"{row.time_s:>12.4f} {row.residual_sway_deg:>14.4f} "
            f"{row.residual_sway_nonlinear_deg:>17.4f}  {mark}")
    lines += [
        "",
        "Linear sway: eq. (1) by exact propagation (double-stage: eq. (25) with l = a + b t, "
        "CVODES); nonlinear: the same with sin/cos (CVODES)."]
    free = [row for row in rows if row.sway_free]
    if free:
        worst = max(free, key=lambda row: row.residual_sway_nonlinear_deg)
        lines.append(
            f"Patterns sway-free on eq. (1) (residual < {SWAY_FREE_TOLERANCE:g} rad) still "
            f"leave up to {worst.residual_sway_nonlinear_deg:.3f} deg on the nonlinear "
            f"pendulum ({worst.pattern}, {worst.rope_length_m:g} m).")
    if notes:
        lines += ["", "Notes:"] + [f"[{i}] {note}" for i, note in enumerate(notes, start=1)]
    return "\n".join(lines)


# ------------------------------------------------------- the patterns' sway, for the figures
def _with_cruise(profile: PiecewiseConstant, end: float) -> PiecewiseConstant:
    extra = end - profile.total_duration
    if extra <= 0.0:
        return profile
    return profile.then(PiecewiseConstant([extra], [0.0]))


def sway_history(pattern: VelocityPattern, end_time: float,
                 samples: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """Sway angle (rad) of ``pattern`` from rest until ``end_time`` (s), cruising afterwards.

    Constant rope: eq. (1), exact. :class:`~crane_ocp.patterns.DoubleStage`: the time-varying
    model (25) with ``l = a + b t`` by CVODES (``end_time`` is capped at the hoist's end).

    Parameters
    ----------
    pattern : VelocityPattern
        A pattern of :mod:`crane_ocp.patterns`.
    end_time : float
        Time (s) of the last sample, > 0.
    samples : int
        Number of samples from 0 to ``end_time``.

    Returns
    -------
    time : numpy.ndarray
        (s)
    sway_angle : numpy.ndarray
        (rad)
    """
    end = require_positive("end_time", end_time)
    if isinstance(pattern, ConstantRopePattern):
        time = np.linspace(0.0, max(end, pattern.acceleration_time), int(samples))
        profile = _with_cruise(pattern.profile, time[-1])
        states = linear_sway_response(profile, time, pattern.rope_length, pattern.gravity)
        return time, states[2]
    if isinstance(pattern, DoubleStage):
        end = min(max(end, pattern.acceleration_time), pattern.hoisting_duration)
        profile = _with_cruise(pattern.profile, end)
        levels = np.vstack([profile.values, np.zeros_like(profile.values)])
        two = PiecewiseConstant(profile.durations, levels)
        model = hoisting_pendulum()
        per_arc = max(int(samples) // max(profile.durations.size, 1), 2)
        trajectory = simulate(model, two,
                              [0.0, 0.0, pattern.initial_rope_length, pattern.hoist_rate, 0.0, 0.0],
                              model.parameter_values(gravity=pattern.gravity),
                              points_per_arc=per_arc)
        return trajectory.time, trajectory.state("sway_angle")
    raise InvalidParameterError("pattern", "must be a VelocityPattern", type(pattern))


def phase_arcs(profile: PiecewiseConstant, rope_length: float, gravity: float = GRAVITY,
               samples_per_arc: int = 200) -> list[tuple[int, float, np.ndarray, np.ndarray]]:
    """The linear pendulum's response (eq. (1), exact) on every arc of an acceleration profile,
    from rest: the circles of the phase plane (Hong et al. Fig. 6 and Fig. 7).

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2), one row.
    rope_length : float
        l (m), > 0.
    gravity : float
        g (m/s^2), > 0.
    samples_per_arc : int
        Time points per arc, >= 2.

    Returns
    -------
    list of (int, float, numpy.ndarray, numpy.ndarray)
        Per arc of positive duration: its index in ``profile``, its acceleration (m/s^2), the
        times (s) and the states ``(position, speed, sway_angle, sway_rate)`` there,
        shape (4, samples_per_arc).
    """
    length = require_positive("rope_length", rope_length)
    g = require_positive("gravity", gravity)
    samples = require_integer("samples_per_arc", max(int(samples_per_arc), 2), minimum=2)
    boundaries = profile.boundaries
    levels = profile.values[0]
    out = []
    for arc, (start, end) in enumerate(zip(boundaries[:-1], boundaries[1:], strict=True)):
        if end <= start:
            continue
        time = np.linspace(start, end, samples)
        out.append((arc, float(levels[arc]), time, linear_sway_response(profile, time, length, g)))
    return out

