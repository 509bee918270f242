"""The usual rest-to-rest recipes, to measure against the time-optimal transfer.

Every baseline moves the trolley from rest at 0 to rest at ``distance`` (m) with the trolley
acceleration bounded by ``max_acceleration`` (m/s^2) and the speed by ``max_speed`` (m/s),
for a rope of constant length. It is a :class:`~crane_ocp.simulate.PiecewiseConstant`
acceleration profile; its residual sway is *measured* (exact propagation of the linear
pendulum (1), CVODES on the nonlinear pendulum), never assumed.

``hong-bang-bang``, ``hong-bang-off-bang``, ``hong-trapezoidal``
    Hong et al.'s recipe: a sway-free acceleration pattern of :mod:`crane_ocp.patterns`
    (eqs. (20)-(21), (22)-(24), or one period of constant acceleration), a cruise, and the
    mirrored deceleration ``u_dec(t) = -u_acc(T_acc - t)``.
``unshaped``
    Maximum acceleration, cruise at ``max_speed``, maximum deceleration.
``zv``, ``zvd``
    The unshaped move convolved with Singer and Seering's zero-vibration (ZV) or
    zero-vibration-and-derivative (ZVD) impulses tuned to ``w = sqrt(g / l)``
    (:func:`input_shaper`): positive amplitudes summing to 1, so the shaped move keeps the
    acceleration and speed limits and travels the same distance.

Short moves that never reach ``max_speed`` cruise at a lower speed: the unshaped move is then
triangular (cruise speed ``sqrt(distance * max_acceleration)``), and Hong's recipe uses the
largest cruise speed whose acceleration and deceleration fit into the distance (found by
bisection). The same lower speed is used when the pattern's closed form is not valid at
``max_speed`` (assumption (iii), ``a_max >= v w / (2 pi)``), and the bang-bang pattern
accelerates at ``min(a_max, 3 v w / pi)`` so that its notch never reverses the trolley
(assumption (ii)); :attr:`Baseline.notes` says when either happened.

:func:`sensitivity_curve` gives the residual sway of any profile when the true rope length
differs from the design length (the shapers' classic sensitivity plot).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from crane_ocp.errors import (
    InvalidParameterError,
    ValidityError,
    require_choice,
    require_finite,
    require_positive,
)
from crane_ocp.models import GRAVITY
from crane_ocp.patterns import BangBang, BangOffBang, ConstantRopePattern, Trapezoidal
from crane_ocp.simulate import PiecewiseConstant, propagate_linear_pendulum, residual_sway

__all__ = ["BASELINES", "HONG_PATTERNS", "SHAPERS", "Baseline", "Shaper", "SensitivityCurve",
           "hong_transfer", "unshaped_transfer", "shaped_transfer", "input_shaper", "convolve",
           "transfer_baselines", "sensitivity_curve", "merge_arcs"]

#: Hong's recipe names and the acceleration pattern each uses.
HONG_PATTERNS: dict[str, type[ConstantRopePattern]] = {"hong-bang-bang": BangBang,
                                                       "hong-bang-off-bang": BangOffBang,
                                                       "hong-trapezoidal": Trapezoidal}
#: Input shapers by name.
SHAPERS: tuple[str, ...] = ("zv", "zvd")
#: Every baseline, in report order.
BASELINES: tuple[str, ...] = (*HONG_PATTERNS, "unshaped", *SHAPERS)
_Function = TypeVar("_Function", bound=Callable[..., Any])


#: The parameters of a move that every baseline function documents (at ``<move>``).
_MOVE_PARAMETERS = """distance : float
        Move length D (m), > 0.
    rope_length : float
        True rope length l (m) at which the sway is measured.
    max_speed, max_acceleration : float
        vmax (m/s) and a_max (m/s^2), > 0.
    gravity : float
        g (m/s^2).
    nonlinear : bool
        Also measure the residual sway on the nonlinear pendulum.
"""


def _move_parameters(function: _Function) -> _Function:
    function.__doc__ = (function.__doc__ or "").replace("<move>\n", _MOVE_PARAMETERS)
    return function


def _check_move(distance: float, rope_length: float, max_speed: float, max_acceleration: float,
                gravity: float) -> tuple[float, float, float, float, float]:
    return (require_positive("distance", distance), require_positive("rope_length", rope_length),
            require_positive("max_speed", max_speed),
            require_positive("max_acceleration", max_acceleration),
            require_positive("gravity", gravity))


def merge_arcs(profile: PiecewiseConstant, *, tolerance: float = 0.0) -> PiecewiseConstant:
    """The same input with zero-length arcs dropped and equal neighbours merged.

    Parameters
    ----------
    profile : PiecewiseConstant
        The input to simplify.
    tolerance : float
        Neighbouring arcs whose levels differ by at most this are merged (input unit);
        arcs no longer than ``1e-15`` s are dropped.
    """
    durations: list[float] = []
    values: list[np.ndarray] = []
    for duration, level in zip(profile.durations, profile.values.T, strict=True):
        if duration <= 1e-15:
            continue
        if values and np.all(np.abs(values[-1] - level) <= tolerance):
            durations[-1] += duration
        else:
            durations.append(float(duration))
            values.append(np.array(level, dtype=float))
    if not durations:
        return profile
    return PiecewiseConstant(np.array(durations), np.array(values).T)


@dataclass(frozen=True)
class Baseline:
    """A rest-to-rest move by a standard recipe, with its measured residual sway.

    Attributes
    ----------
    name : str
        One of :data:`BASELINES`.
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2) on consecutive arcs (s).
    distance : float
        Distance the move is designed for (m).
    rope_length : float
        Rope length the residual sway is measured at (m).
    design_rope_length : float
        Rope length the recipe is tuned to (m).
    cruise_speed : float
        Highest speed of the move (m/s).
    final_position : float
        Trolley position at the end, by exact propagation (m).
    residual_sway : float
        ``sqrt(phi^2 + (phi'/w)^2)`` at the end on the linear pendulum (1), exact (rad).
    residual_sway_nonlinear : float or None
        The same on the nonlinear pendulum (CVODES, 1e-12), ``None`` when not computed (rad).
    notes : tuple of str
        Why the recipe deviates from its textbook form (short move, validity limits).
    """

    name: str
    profile: PiecewiseConstant = field(repr=False)
    distance: float
    rope_length: float
    design_rope_length: float
    cruise_speed: float
    final_position: float
    residual_sway: float
    residual_sway_nonlinear: float | None
    notes: tuple[str, ...] = ()

    @property
    def total_time(self) -> float:
        """Duration of the move (s)."""
        return self.profile.total_duration

    def penalty_percent(self, optimum_time: float) -> float:
        """Time penalty against ``optimum_time`` (s), in percent (negative if faster).

        Parameters
        ----------
        optimum_time : float
            Time of the time-optimal move (s), > 0.
        """
        return 100.0 * (self.total_time / require_positive("optimum_time", optimum_time) - 1.0)

    def as_dict(self, optimum_time: float | None = None) -> dict[str, Any]:
        """JSON-ready dictionary; angles in degrees as the ``_deg`` keys say.

        Parameters
        ----------
        optimum_time : float, optional
            Time of the optimum (s); with it, ``penalty_percent`` is filled in.
        """
        nonlinear = self.residual_sway_nonlinear
        return {
            "time_s": self.total_time,
            "residual_sway_deg": math.degrees(self.residual_sway),
            "residual_sway_nonlinear_deg": None if nonlinear is None else math.degrees(nonlinear),
            "penalty_percent": None if optimum_time is None else self.penalty_percent(optimum_time),
            "cruise_speed_m_s": self.cruise_speed,
            "final_position_m": self.final_position,
            "design_rope_length_m": self.design_rope_length,
            "notes": list(self.notes)}


def _measure(name: str, profile: PiecewiseConstant, *, distance: float, rope_length: float,
             design_rope_length: float, gravity: float, nonlinear: bool,
             notes: Sequence[str] = ()) -> Baseline:
    profile = merge_arcs(profile)
    linear = propagate_linear_pendulum(profile, rope_length, gravity)
    speeds = np.concatenate([[0.0], np.cumsum(profile.durations * profile.values[0])])
    swing = (residual_sway(profile, rope_length, gravity, model="nonlinear").residual_amplitude
             if nonlinear else None)
    return Baseline(name, profile, distance, rope_length, design_rope_length,
                    float(np.max(np.abs(speeds))), linear.position, linear.residual_amplitude,
                    swing, tuple(notes))


def _largest(feasible: Callable[[float], bool], upper: float) -> float:
    """Largest ``v`` in ``(0, upper]`` with ``feasible(v)``, for a monotone predicate."""
    if feasible(upper):
        return upper
    lower = 0.0
    for _ in range(200):
        middle = 0.5 * (lower + upper)
        if middle in (lower, upper):
            break
        if feasible(middle):
            lower = middle
        else:
            upper = middle
    return lower


def _hong_pattern(kind: type[ConstantRopePattern], speed: float, max_acceleration: float,
                  rope_length: float, gravity: float) -> ConstantRopePattern:
    acceleration = max_acceleration
    if kind is BangBang:
        omega = math.sqrt(gravity / rope_length)
        acceleration = min(max_acceleration, 3.0 * speed * omega / math.pi * (1.0 - 1e-12))
    return kind(rope_length=rope_length, max_speed=speed, max_acceleration=acceleration,
                gravity=gravity)


@_move_parameters
def hong_transfer(pattern: str, *, distance: float, rope_length: float, max_speed: float,
                  max_acceleration: float, gravity: float = GRAVITY,
                  design_rope_length: float | None = None, nonlinear: bool = True) -> Baseline:
    """Hong's recipe: sway-free acceleration pattern, cruise, mirrored deceleration.

    Parameters
    ----------
    pattern : {"hong-bang-bang", "hong-bang-off-bang", "hong-trapezoidal"}
        The acceleration pattern (:class:`~crane_ocp.patterns.BangBang`,
        :class:`~crane_ocp.patterns.BangOffBang`, :class:`~crane_ocp.patterns.Trapezoidal`).
    <move>
    design_rope_length : float, optional
        Rope length the pattern is designed for (m); default ``rope_length``.

    Returns
    -------
    Baseline
        Total time ``2 T_acc + (D - 2 d_acc) / v`` with ``d_acc`` the distance covered while
        accelerating to the cruise speed ``v``.
    """
    require_choice("pattern", pattern, tuple(HONG_PATTERNS))
    d, true_length, v_max, a_max, g = _check_move(distance, rope_length, max_speed,
                                                  max_acceleration, gravity)
    design = require_positive("design_rope_length",
                              true_length if design_rope_length is None else design_rope_length)
    kind = HONG_PATTERNS[pattern]
    omega = math.sqrt(g / design)
    notes = []
    # Assumption (iii) at the cruise speed: v <= 2 pi a_max / w for all three patterns.
    valid_speed = 2.0 * math.pi * a_max / omega
    speed = v_max
    if valid_speed < v_max:
        speed = valid_speed * (1.0 - 1e-12)
        notes.append(f"cruise speed lowered to {speed:.6g} m/s: the pattern needs assumption "
                     f"(iii) a_max >= v w / (2 pi)")

    def fits(v: float) -> bool:
        return 2.0 * _hong_pattern(kind, v, a_max, design, g).distance <= d

    fitted = _largest(fits, speed)
    if fitted < speed:
        notes.append(f"short move: cruise speed lowered to {fitted:.6g} m/s so that the "
                     f"acceleration and the deceleration fit into {d:g} m")
    speed = fitted
    shape = _hong_pattern(kind, speed, a_max, design, g)
    if shape.max_acceleration < a_max:
        notes.append(f"bang-bang at {shape.max_acceleration:.6g} m/s^2 < a_max so that the "
                     f"notch does not reverse the trolley (assumption (ii))")
    cruise = max(d - 2.0 * shape.distance, 0.0) / speed
    profile = shape.profile.then(PiecewiseConstant([cruise], [0.0])).then(
        shape.deceleration_profile)
    return _measure(pattern, profile, distance=d, rope_length=true_length,
                    design_rope_length=design, gravity=g, nonlinear=nonlinear, notes=notes)


def _unshaped_profile(distance: float, max_speed: float,
                      max_acceleration: float) -> tuple[PiecewiseConstant, list[str]]:
    speed = min(max_speed, math.sqrt(distance * max_acceleration))
    notes = [] if speed == max_speed else [
        f"short move: triangular, peak speed {speed:.6g} m/s < max_speed"]
    ramp = speed / max_acceleration
    cruise = max(distance - speed * ramp, 0.0) / speed
    profile = PiecewiseConstant([ramp, cruise, ramp], [max_acceleration, 0.0, -max_acceleration])
    return merge_arcs(profile), notes


@_move_parameters
def unshaped_transfer(*, distance: float, rope_length: float, max_speed: float,
                      max_acceleration: float, gravity: float = GRAVITY,
                      nonlinear: bool = True) -> Baseline:
    """Maximum acceleration, cruise at ``max_speed``, maximum deceleration (or triangular):
    total time ``D / vmax + vmax / a_max``, or ``2 sqrt(D / a_max)`` for a short move.

    Parameters
    ----------
    <move>
    """
    d, length, v_max, a_max, g = _check_move(distance, rope_length, max_speed, max_acceleration,
                                             gravity)
    profile, notes = _unshaped_profile(d, v_max, a_max)
    return _measure("unshaped", profile, distance=d, rope_length=length,
                    design_rope_length=length, gravity=g, nonlinear=nonlinear, notes=notes)


@dataclass(frozen=True)
class Shaper:
    """An input shaper: impulses of ``amplitudes`` at ``times`` (s).

    Attributes
    ----------
    name : str
    amplitudes : tuple of float
        Positive, summing to 1.
    times : tuple of float
        Impulse times (s), the first 0.
    design_rope_length : float
        Rope length the shaper is tuned to (m).
    """

    name: str
    amplitudes: tuple[float, ...]
    times: tuple[float, ...]
    design_rope_length: float

    @property
    def duration(self) -> float:
        """Time the shaper adds to a move (s): the last impulse time."""
        return self.times[-1]


def input_shaper(name: str, *, rope_length: float, gravity: float = GRAVITY) -> Shaper:
    """Singer and Seering's undamped ZV or ZVD shaper for the pendulum frequency.

    With ``w = sqrt(g / l)`` and half period ``T/2 = pi / w``: ZV is ``1/2, 1/2`` at
    ``0, T/2``; ZVD is ``1/4, 1/2, 1/4`` at ``0, T/2, T``. ZV cancels the residual vibration
    of the linear pendulum at the design frequency; ZVD also zeroes its derivative with respect
    to the frequency, hence its flatter sensitivity curve.

    Parameters
    ----------
    name : {"zv", "zvd"}
        Zero-vibration (two impulses) or zero-vibration-derivative (three impulses).
    rope_length : float
        Design rope length l (m).
    gravity : float
        g (m/s^2).
    """
    require_choice("name", name, SHAPERS)
    length = require_positive("rope_length", rope_length)
    half = math.pi / math.sqrt(require_positive("gravity", gravity) / length)
    if name == "zv":
        return Shaper(name, (0.5, 0.5), (0.0, half), length)
    return Shaper(name, (0.25, 0.5, 0.25), (0.0, half, 2.0 * half), length)


def convolve(profile: PiecewiseConstant, shaper: Shaper) -> PiecewiseConstant:
    """``sum_i A_i u(t - t_i)``: a piecewise-constant input convolved with impulses.

    Parameters
    ----------
    profile : PiecewiseConstant
        One input row, zero outside ``[0, profile.total_duration]``.
    shaper : Shaper
        Impulse amplitudes ``A_i`` (summing to 1) and times ``t_i`` (s).

    Returns
    -------
    PiecewiseConstant
        Lasting ``profile.total_duration + shaper.duration`` (s).
    """
    if profile.n_inputs != 1:
        raise InvalidParameterError("profile", "must have one input row", profile.n_inputs)
    edges = profile.boundaries
    breaks = np.unique(np.concatenate([edges + t for t in shaper.times]))
    mids = 0.5 * (breaks[:-1] + breaks[1:])
    total = profile.total_duration
    values = np.zeros(mids.size)
    for amplitude, shift in zip(shaper.amplitudes, shaper.times, strict=True):
        local = mids - shift
        inside = (local >= 0.0) & (local < total)
        values[inside] += amplitude * profile(local[inside])[0]
    return merge_arcs(PiecewiseConstant(np.diff(breaks), values), tolerance=1e-14)


@_move_parameters
def shaped_transfer(shaper: str, *, distance: float, rope_length: float, max_speed: float,
                    max_acceleration: float, gravity: float = GRAVITY,
                    design_rope_length: float | None = None, nonlinear: bool = True) -> Baseline:
    """The unshaped move through a ZV or ZVD shaper tuned to ``design_rope_length``: the
    unshaped time plus ``pi / w`` (ZV) or ``2 pi / w`` (ZVD).

    Parameters
    ----------
    shaper : {"zv", "zvd"}
        Zero-vibration or zero-vibration-derivative shaper.
    <move>
    design_rope_length : float, optional
        Rope length the shaper is tuned to (m); default ``rope_length``.
    """
    require_choice("shaper", shaper, SHAPERS)
    d, length, v_max, a_max, g = _check_move(distance, rope_length, max_speed, max_acceleration,
                                             gravity)
    design = require_positive("design_rope_length",
                              length if design_rope_length is None else design_rope_length)
    unshaped, notes = _unshaped_profile(d, v_max, a_max)
    profile = convolve(unshaped, input_shaper(shaper, rope_length=design, gravity=g))
    return _measure(shaper, profile, distance=d, rope_length=length, design_rope_length=design,
                    gravity=g, nonlinear=nonlinear, notes=notes)


@_move_parameters
def transfer_baselines(*, distance: float, rope_length: float, max_speed: float,
                       max_acceleration: float, gravity: float = GRAVITY,
                       names: Sequence[str] = BASELINES,
                       nonlinear: bool = True) -> dict[str, Baseline | ValidityError]:
    """Every baseline of :data:`BASELINES` (or ``names``) for one move.

    Parameters
    ----------
    <move>
    names : sequence of str
        Recipes to build, from :data:`BASELINES`.

    Returns
    -------
    dict of str to Baseline or ValidityError
        A recipe whose closed form cannot be built for these numbers maps to the
        :class:`~crane_ocp.errors.ValidityError` that says why.
    """
    _check_move(distance, rope_length, max_speed, max_acceleration, gravity)
    out: dict[str, Baseline | ValidityError] = {}
    common: dict[str, Any] = {
        "distance": distance, "rope_length": rope_length, "max_speed": max_speed,
        "max_acceleration": max_acceleration, "gravity": gravity, "nonlinear": nonlinear}
    for name in names:
        require_choice("names", name, BASELINES)
        try:
            if name in HONG_PATTERNS:
                out[name] = hong_transfer(name, **common)
            elif name == "unshaped":
                out[name] = unshaped_transfer(**common)
            else:
                out[name] = shaped_transfer(name, **common)
        except ValidityError as error:
            out[name] = error
    return out


@dataclass(frozen=True)
class SensitivityCurve:
    """Residual sway of one profile against the true rope length.

    Attributes
    ----------
    name : str
    design_rope_length : float
        l the profile is designed for (m).
    rope_lengths : numpy.ndarray
        True rope lengths (m).
    residual_sway : numpy.ndarray
        ``sqrt(phi^2 + (phi'/w)^2)`` at the end of the profile on the linear pendulum with the
        true length (rad), exact propagation.
    """

    name: str
    design_rope_length: float
    rope_lengths: np.ndarray
    residual_sway: np.ndarray

    @property
    def relative_errors(self) -> np.ndarray:
        """``l_true / l_design - 1``."""
        return self.rope_lengths / self.design_rope_length - 1.0

    def worst(self, relative_error: float) -> float:
        """Largest residual sway (rad) for true lengths within ``+-relative_error`` (sampled).

        Parameters
        ----------
        relative_error : float
            Half-width of the band of relative rope-length errors ``l_true / l_design - 1``.
        """
        bound = require_finite("relative_error", relative_error)
        inside = np.abs(self.relative_errors) <= bound + 1e-12
        return float(np.max(self.residual_sway[inside], initial=0.0))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary: rope lengths in m, residual sway in degrees.

        Returns
        -------
        dict
            ``name``, ``design_rope_length_m``, ``rope_lengths_m``, ``residual_sway_deg``.
        """
        return {"name": self.name, "design_rope_length_m": self.design_rope_length,
                "rope_lengths_m": self.rope_lengths.tolist(),
                "residual_sway_deg": np.degrees(self.residual_sway).tolist()}


def sensitivity_curve(name: str, profile: PiecewiseConstant, *, design_rope_length: float,
                      relative_errors: Sequence[float] | np.ndarray | None = None,
                      gravity: float = GRAVITY) -> SensitivityCurve:
    """Residual sway of ``profile`` when the rope is ``design * (1 + e)`` long.

    Parameters
    ----------
    name : str
        Label of the curve.
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2) designed for ``design_rope_length``.
    design_rope_length : float
        l (m).
    relative_errors : array_like, optional
        Values of ``e`` (each > -1); default 61 points on ``[-0.3, 0.3]``.
    gravity : float
        g (m/s^2).
    """
    design = require_positive("design_rope_length", design_rope_length)
    errors = (np.linspace(-0.3, 0.3, 61) if relative_errors is None
              else np.asarray(relative_errors, dtype=float).ravel())
    if errors.size == 0 or not np.all(np.isfinite(errors)) or np.any(errors <= -1.0):
        raise InvalidParameterError("relative_errors", "must be finite numbers > -1",
                                    "out of range")
    lengths = design * (1.0 + errors)
    sway = np.array([propagate_linear_pendulum(profile, float(length), gravity)
                     .residual_amplitude for length in lengths])
    return SensitivityCurve(name, design, lengths, sway)


def baseline_table(baselines: Mapping[str, Baseline | ValidityError],
                   optimum_time: float | None = None) -> dict[str, dict[str, Any]]:
    """``{name: as_dict}`` for JSON, unavailable recipes as ``{"available": False, ...}``.

    Parameters
    ----------
    baselines : mapping of str to Baseline or ValidityError
        E.g. :func:`transfer_baselines`.
    optimum_time : float, optional
        Time of the optimum (s), for the ``penalty_percent`` entries.
    """
    table: dict[str, dict[str, Any]] = {}
    for name, item in baselines.items():
        if isinstance(item, Baseline):
            table[name] = {"available": True, **item.as_dict(optimum_time)}
        else:
            table[name] = {"available": False, "reason": str(item), "time_s": None,
                           "residual_sway_deg": None, "residual_sway_nonlinear_deg": None,
                           "penalty_percent": None}
    return table


__all__ += ["baseline_table"]
