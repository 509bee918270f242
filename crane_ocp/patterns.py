"""Closed-form trolley velocity patterns of Hong, Sohn & Lee (1997).

Every pattern is an immutable object built from keyword arguments in SI units (m, s, m/s,
m/s^2; angles in rad): its acceleration *arcs* (duration, constant acceleration), switch
times, peak speed and distance, and acceleration, speed and position at any time (vectorised).
Constant rope length (section II, eq. (1), ``w = sqrt(g/l)``, ``T = 2 pi/w``):
:class:`Trapezoidal`, :class:`SteppedFirst`, :class:`SteppedSecond`, :class:`BangBang`,
:class:`BangOffBang`; hoisting with ``l(t) = a + b t`` (section III): :class:`DoubleStage`.
Each class states its closed form. Constructors check their inputs (finite, > 0) and then the
domain of their closed form (:class:`~crane_ocp.errors.InvalidParameterError`,
:class:`~crane_ocp.errors.ValidityError`). No pattern is assumed sway-free:
:meth:`VelocityPattern.residual_sway` measures it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

import numpy as np

from crane_ocp.errors import (
    InvalidParameterError,
    ValidityError,
    require_choice,
    require_positive,
)
from crane_ocp.models import GRAVITY
from crane_ocp.simulate import (
    PiecewiseConstant,
    SwayResult,
    propagate_damped_pendulum,
    residual_sway,
    residual_sway_hoisting,
)

__all__ = ["VelocityPattern", "ConstantRopePattern", "Trapezoidal", "Stepped", "SteppedFirst",
           "SteppedSecond", "BangBang", "BangOffBang", "DoubleStage", "DOUBLE_STAGE_READINGS",
           "bang_bang_eta", "bang_bang_angles", "bang_off_bang_angles", "solve_bang_bang_xi",
           "PeriodicNotches", "periodic_notches"]

#: The two readings of T_d in eqs. (27)-(29) offered by :class:`DoubleStage`.
DOUBLE_STAGE_READINGS: tuple[str, ...] = ("table1", "self-consistent")
_Method = TypeVar("_Method", bound=Callable[..., Any])


def _times(time: Any) -> np.ndarray:
    t = np.asarray(time, dtype=float)
    if not np.all(np.isfinite(t)):
        raise InvalidParameterError("time", "must be finite (not NaN or infinite)", "non-finite")
    return t


def _scalar_or_array(values: np.ndarray, time: Any) -> float | np.ndarray:
    return float(values) if np.ndim(time) == 0 else values


def _of_time(method: _Method) -> _Method:
    """``method`` with the ``time`` parameter of the pattern evaluations documented."""
    method.__doc__ = (method.__doc__ or "") + """

        Parameters
        ----------
        time : float or array_like
            Time (s) from the start of the acceleration.
        """
    return method


@dataclass(frozen=True, kw_only=True)
class VelocityPattern:
    """Base of the acceleration patterns: arcs of constant trolley acceleration from rest.

    Parameters
    ----------
    max_speed : float
        Trolley speed ``vmax`` to reach (m/s), > 0.
    max_acceleration : float
        Largest acceleration the trolley drive gives, ``a_max`` (m/s^2), > 0.
    gravity : float
        g (m/s^2), > 0.

    Notes
    -----
    Before time 0 the trolley is at rest; after :attr:`acceleration_time` it cruises at
    :attr:`final_speed` (zero acceleration). Position is 0 at time 0.
    """

    max_speed: float
    max_acceleration: float
    gravity: float = GRAVITY
    _arcs: tuple[tuple[float, float], ...] = field(
        init=False, repr=False, compare=False, default=())

    #: Short name used in tables and JSON (``"bang-bang"``).
    name: ClassVar[str] = "pattern"
    #: Names of the constructor fields that must be finite and > 0.
    _positive_fields: ClassVar[tuple[str, ...]] = ("max_speed", "max_acceleration", "gravity")

    def __post_init__(self) -> None:
        for name in self._positive_fields:
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        arcs = tuple((float(d), float(a)) for d, a in self._build())
        object.__setattr__(self, "_arcs", arcs)

    def _build(self) -> Sequence[tuple[float, float]]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _set(self, **values: float) -> None:
        for key, value in values.items():
            object.__setattr__(self, key, value)

    # ------------------------------------------------------------------ arcs
    @property
    def arcs(self) -> tuple[tuple[float, float], ...]:
        """Arcs ``(duration (s), acceleration (m/s^2))`` of the acceleration phase."""
        return self._arcs

    @property
    def durations(self) -> np.ndarray:
        """Arc durations (s), shape (k,)."""
        return np.array([d for d, _ in self._arcs])

    @property
    def levels(self) -> np.ndarray:
        """Arc accelerations (m/s^2), shape (k,)."""
        return np.array([a for _, a in self._arcs])

    @property
    def boundaries(self) -> np.ndarray:
        """0, the switch times and the acceleration time (s), shape (k + 1,)."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Every instant (s) at which the acceleration changes, ending with the switch to
        cruising at :attr:`acceleration_time` (for the stepped forms: ``T1, T2, T3``)."""
        return tuple(float(t) for t in self.boundaries[1:])

    @property
    def acceleration_time(self) -> float:
        """Time (s) to reach :attr:`final_speed` from rest."""
        return float(np.sum(self.durations))

    @property
    def _boundary_speeds(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.durations * self.levels)])

    @property
    def final_speed(self) -> float:
        """Speed (m/s) at the end of the acceleration (equals :attr:`max_speed`)."""
        return float(self._boundary_speeds[-1])

    @property
    def peak_speed(self) -> float:
        """Largest speed (m/s) during the acceleration (speed is linear on each arc)."""
        return float(np.max(self._boundary_speeds))

    @property
    def distance(self) -> float:
        """Distance (m) travelled while accelerating."""
        return float(self.position(self.acceleration_time))

    @property
    def profile(self) -> PiecewiseConstant:
        """The acceleration phase as a :class:`~crane_ocp.simulate.PiecewiseConstant`."""
        return PiecewiseConstant(self.durations, self.levels)

    @property
    def deceleration_arcs(self) -> tuple[tuple[float, float], ...]:
        """Arcs of the deceleration from cruising to rest: the time mirror of the acceleration,
        ``u_dec(t) = -u_acc(T_acc - t)`` (the paper: deceleration is acceleration in reverse
        order). For the symmetric constant-rope patterns this is also the acceleration negated
        arc by arc; see :class:`DoubleStage` for the hoisting case."""
        return tuple((d, -a) for d, a in reversed(self._arcs))

    @property
    def deceleration_profile(self) -> PiecewiseConstant:
        """:attr:`deceleration_arcs` as a :class:`~crane_ocp.simulate.PiecewiseConstant`."""
        return PiecewiseConstant(self.durations[::-1], -self.levels[::-1])

    # ----------------------------------------------------------- evaluation
    def _locate(self, time: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = _times(time)
        boundaries = self.boundaries
        index = np.clip(np.searchsorted(boundaries, t, side="right") - 1, 0, len(self._arcs) - 1)
        inside = (t >= 0.0) & (t < boundaries[-1])
        return t, index, inside, t - boundaries[index]

    @_of_time
    def acceleration(self, time: Any) -> float | np.ndarray:
        """Trolley acceleration (m/s^2) at ``time`` (s); right-continuous at switches."""
        _, index, inside, _ = self._locate(time)
        return _scalar_or_array(np.where(inside, self.levels[index], 0.0), time)

    @_of_time
    def speed(self, time: Any) -> float | np.ndarray:
        """Trolley speed (m/s) at ``time`` (s)."""
        t, index, inside, tau = self._locate(time)
        v = self._boundary_speeds[index] + self.levels[index] * tau
        out = np.where(inside, v, np.where(t < 0.0, 0.0, self.final_speed))
        return _scalar_or_array(out, time)

    @_of_time
    def position(self, time: Any) -> float | np.ndarray:
        """Trolley position (m) at ``time`` (s), 0 at time 0."""
        durations, levels, speeds = self.durations, self.levels, self._boundary_speeds
        starts = np.concatenate(
            [[0.0], np.cumsum(speeds[:-1] * durations + 0.5 * levels * durations**2)])
        t, index, inside, tau = self._locate(time)
        p = starts[index] + speeds[index] * tau + 0.5 * levels[index] * tau**2
        end = self.acceleration_time
        cruise = starts[-1] + self.final_speed * (t - end)
        out = np.where(inside, p, np.where(t < 0.0, 0.0, cruise))
        return _scalar_or_array(out, time)

    def residual_sway(self, model: str = "linear") -> SwayResult:  # pragma: no cover - abstract
        """Sway state at the end of the acceleration; see the subclasses.

        Parameters
        ----------
        model : str
            Pendulum model the sway is computed on; the accepted names depend on the subclass
            (``"linear"``, ``"nonlinear"``, and ``"approximate"`` for :class:`DoubleStage`).
        """
        raise NotImplementedError


@dataclass(frozen=True, kw_only=True)
class ConstantRopePattern(VelocityPattern):
    """A pattern for a constant rope length (section II of the paper).

    Parameters
    ----------
    rope_length : float
        l (m), > 0.
    max_speed, max_acceleration, gravity : float
        See :class:`VelocityPattern`.
    """

    rope_length: float

    _positive_fields: ClassVar[tuple[str, ...]] = ("rope_length", "max_speed",
                                                   "max_acceleration", "gravity")

    @property
    def angular_frequency(self) -> float:
        """w = sqrt(g / l) (rad/s)."""
        return math.sqrt(self.gravity / self.rope_length)

    @property
    def period(self) -> float:
        """T = 2 pi / w (s), the pendulum period."""
        return 2.0 * math.pi / self.angular_frequency

    @property
    def rope_parameter(self) -> float:
        """K_l = vmax w / a_max (rad), eq. (21)."""
        return self.max_speed * self.angular_frequency / self.max_acceleration

    def residual_sway(self, model: str = "linear") -> SwayResult:
        """Sway at the end of the acceleration, starting from rest.

        Parameters
        ----------
        model : {"linear", "nonlinear"}
            Eq. (1) by exact propagation, or ``l phi'' + g sin phi = -x'' cos phi`` by CVODES.

        Returns
        -------
        SwayResult
            ``residual_amplitude`` (rad) is ``sqrt(phi^2 + (phi'/w)^2)``.
        """
        return residual_sway(self.profile, self.rope_length, self.gravity, model=model)


@dataclass(frozen=True, kw_only=True)
class Trapezoidal(ConstantRopePattern):
    """Constant acceleration ``vmax / T`` during one period ``T = 2 pi / w`` (Fig. 1, eq. (2)).

    Valid when the drive can give it: ``vmax / T <= a_max``.
    """

    name: ClassVar[str] = "trapezoidal"

    def _build(self) -> Sequence[tuple[float, float]]:
        level = self.max_speed / self.period
        if level > self.max_acceleration:
            raise ValidityError(
                "max_acceleration",
                f"the trapezoidal pattern accelerates at max_speed / T = {level:.6g} m/s^2 for "
                f"one period T = {self.period:.6g} s, which needs max_acceleration >= that",
                self.max_acceleration)
        return ((self.period, level),)


@dataclass(frozen=True, kw_only=True)
class Stepped(ConstantRopePattern):
    """Two equal pulses of ``a = a_max`` lasting ``T1 = vmax / (2 a)`` (eq. (3), Fig. 2).

    Use :class:`SteppedFirst` (second pulse at ``T2 = pi / w``) or :class:`SteppedSecond`
    (at ``T2' = pi / (2 w) + T1 / 2``). Valid when the first pulse ends before the second one
    starts, ``T1 <= T2`` -- for both variants this is assumption (iii), ``a_max >= vmax / T``.
    """

    variant: ClassVar[int] = 0

    @property
    def first_pulse_duration(self) -> float:
        """T1 = vmax / (2 a) (s), the length of each pulse."""
        return self.max_speed / (2.0 * self.max_acceleration)

    @property
    def second_pulse_start(self) -> float:  # pragma: no cover - abstract
        """Start of the second pulse (s)."""
        raise NotImplementedError

    def _build(self) -> Sequence[tuple[float, float]]:
        t1, t2, a = self.first_pulse_duration, self.second_pulse_start, self.max_acceleration
        if t1 > t2:
            raise ValidityError(
                "max_acceleration",
                f"stepped #{self.variant} needs the first pulse T1 = max_speed / "
                f"(2 max_acceleration) = {t1:.6g} s to end no later than the second pulse "
                f"starts at T2 = {t2:.6g} s; this is assumption (iii) max_acceleration >= "
                f"max_speed / T = {self.max_speed / self.period:.6g} m/s^2",
                self.max_acceleration)
        return ((t1, a), (t2 - t1, 0.0), (t1, a))


@dataclass(frozen=True, kw_only=True)
class SteppedFirst(Stepped):
    """Stepped pattern #1 (section 2.1): the second pulse starts at ``T2 = pi / w``.

    By eq. (5) the sway after ``T3`` is ``-4 a/g sin(w T1/2) cos(w T2/2) sin(w (t - T3/2))``,
    which vanishes because ``cos(w T2 / 2) = cos(pi / 2) = 0``.
    """

    name: ClassVar[str] = "stepped-1"
    variant: ClassVar[int] = 1

    @property
    def second_pulse_start(self) -> float:
        """T2 = pi / w (s): half a pendulum period."""
        return math.pi / self.angular_frequency


@dataclass(frozen=True, kw_only=True)
class SteppedSecond(Stepped):
    """Stepped pattern #2 exactly as section 2.2 defines it: second pulse at
    ``T2' = pi / (2 w) + T1 / 2``.

    ``T2'`` is the first zero after ``T1`` of the expression the paper sets to zero, which is
    the sway *rate* ``phi'`` on ``T1 <= t <= T2`` (the angle itself is
    ``-2 a/g sin(w (t - T1/2)) sin(w T1/2)``). Eq. (5) then leaves the residual amplitude
    ``4 a/g |sin(w T1/2) cos(w T2'/2)|``, not zero: the pattern is not sway-free.
    """

    name: ClassVar[str] = "stepped-2"
    variant: ClassVar[int] = 2

    @property
    def second_pulse_start(self) -> float:
        """T2' = pi / (2 w) + T1 / 2 (s)."""
        return 0.5 * math.pi / self.angular_frequency + 0.5 * self.first_pulse_duration


# ------------------------------------------------------------------------- two-switch forms
def bang_bang_eta(xi: Any) -> float | np.ndarray:
    """Eq. (20): ``eta = 2 atan(sin xi / (2 - cos xi))`` (rad), vectorised over ``xi`` (rad).

    Parameters
    ----------
    xi : float or array_like
        Switching angle xi (rad).
    """
    x = np.asarray(xi, dtype=float)
    eta = 2.0 * np.arctan(np.sin(x) / (2.0 - np.cos(x)))
    return float(eta) if np.ndim(xi) == 0 else eta


def solve_bang_bang_xi(rope_parameter: float) -> float:
    """The root ``xi`` (rad) of eq. (21), ``2 xi - eta(xi) = K_l`` with eta of eq. (20).

    The left side ``f(xi) = 2 xi - eta(xi)`` has ``f'(xi) = 12 (1 - cos xi) / (5 - 4 cos xi)``,
    which is > 0 on ``(0, 2 pi)``, and ``f(0) = 0``, ``f(pi) = 2 pi``: for every
    ``0 < K_l <= 2 pi`` there is exactly one root in ``(0, pi]``. It is found by bisection on
    that bracket (no initial guess) down to adjacent floating-point numbers.

    Parameters
    ----------
    rope_parameter : float
        K_l = vmax w / a_max (rad), in ``(0, 2 pi]``.

    Returns
    -------
    float
        xi (rad).
    """
    k = require_positive("rope_parameter", rope_parameter)
    if k > 2.0 * math.pi:
        raise ValidityError(
            "rope_parameter",
            "eq. (21) has a root xi in (0, pi] only for K_l = vmax w / a_max <= 2 pi "
            "(assumption (iii))",
            k)

    return _bisect(lambda x: 2.0 * x - 2.0 * math.atan(math.sin(x) / (2.0 - math.cos(x))) - k,
                   0.0, math.pi)


def _bisect(f: Callable[[float], float], lower: float, upper: float) -> float:
    """The root (to adjacent floating-point numbers) of ``f`` increasing through zero on
    ``[lower, upper]``: the end of the last bracket with the smaller ``|f|``."""
    for _ in range(200):
        middle = 0.5 * (lower + upper)
        if middle in (lower, upper):
            break
        if f(middle) > 0.0:
            upper = middle
        else:
            lower = middle
    return lower if abs(f(lower)) <= abs(f(upper)) else upper


def _rope_parameter(rope_length: float, max_speed: float, max_acceleration: float,
                    gravity: float) -> tuple[float, float, float, float]:
    length = require_positive("rope_length", rope_length)
    speed = require_positive("max_speed", max_speed)
    acceleration = require_positive("max_acceleration", max_acceleration)
    g = require_positive("gravity", gravity)
    omega = math.sqrt(g / length)
    least = speed * omega / (2.0 * math.pi)
    return omega, speed * omega / acceleration, least, acceleration


def bang_bang_angles(rope_length: float, max_speed: float, max_acceleration: float,
                     gravity: float = GRAVITY, *,
                     enforce_assumption_ii: bool = True) -> tuple[float, float]:
    """Switching angles ``(xi, eta)`` (rad) of the time-optimal bang-bang pattern.

    Solves eqs. (20)-(21): ``eta = 2 atan(sin xi / (2 - cos xi))`` and
    ``2 xi - eta = K_l = vmax w / a_max``; arcs ``+a_max`` for ``xi/w``, ``-a_max`` for
    ``eta/w``, ``+a_max`` for ``xi/w``.

    Parameters
    ----------
    rope_length, max_speed, max_acceleration, gravity : float
        l (m), vmax (m/s), a_max (m/s^2), g (m/s^2).
    enforce_assumption_ii : bool
        Reject ``K_l < pi/3`` (see below). Pass False to get the root of (20)-(21) anyway,
        e.g. for a problem without the speed limits of assumption (ii).

    Raises
    ------
    ValidityError
        ``max_acceleration`` outside ``vmax/T <= a_max <= 3 vmax w / pi``: below, assumption
        (iii) fails (no root with ``eta >= 0``); above, ``K_l < pi/3`` gives ``eta > xi`` and
        the speed leaves ``[0, vmax]`` during the notch, against assumption (ii).
    """
    omega, k, least, acceleration = _rope_parameter(
        rope_length, max_speed, max_acceleration, gravity)
    if acceleration < least:
        raise ValidityError(
            "max_acceleration",
            f"bang-bang needs assumption (iii) max_acceleration >= max_speed / T = {least:.6g} "
            f"m/s^2 (K_l = vmax w / a_max = {k:.6g} must be <= 2 pi)",
            acceleration)
    if enforce_assumption_ii and k < math.pi / 3.0:
        most = 3.0 * max_speed * omega / math.pi
        raise ValidityError(
            "max_acceleration",
            f"bang-bang needs assumption (ii) 0 <= speed <= max_speed, which holds only for "
            f"K_l = vmax w / a_max >= pi/3, i.e. max_acceleration <= 3 vmax w / pi = "
            f"{most:.6g} m/s^2 (K_l = {k:.6g}: eta > xi, the notch reverses the trolley)",
            acceleration)
    xi = solve_bang_bang_xi(k)
    return xi, float(bang_bang_eta(xi))


def bang_off_bang_angles(rope_length: float, max_speed: float, max_acceleration: float,
                         gravity: float = GRAVITY) -> tuple[float, float]:
    """Angles ``(xi, eta)`` (rad) of the bang-off-bang pattern, eqs. (22)-(24).

    ``xi / w = vmax / (2 a_max)`` (eq. (23)) and ``tan(eta/2) = sin xi / (1 - cos xi)``
    (eq. (22)), taken as ``eta = 2 atan2(sin xi, 2 sin^2(xi / 2))``; this is ``pi - xi``. The
    coasting time is ``eta / w`` (eq. (24)).

    Parameters
    ----------
    rope_length, max_speed, max_acceleration, gravity : float
        l (m), vmax (m/s), a_max (m/s^2), g (m/s^2).

    Raises
    ------
    ValidityError
        When the coasting time ``eta / w`` would be negative, i.e. ``xi > pi``: assumption
        (iii), ``a_max >= vmax / T``, fails.
    """
    omega, _, least, acceleration = _rope_parameter(
        rope_length, max_speed, max_acceleration, gravity)
    xi = omega * max_speed / (2.0 * acceleration)
    if acceleration < least:
        raise ValidityError(
            "max_acceleration",
            f"bang-off-bang needs a coasting time eta/w = (pi - xi)/w >= 0, i.e. assumption "
            f"(iii) max_acceleration >= max_speed / T = {least:.6g} m/s^2 (xi = {xi:.6g} rad)",
            acceleration)
    # 1 - cos(xi) written 2 sin^2(xi / 2): the same (22) without cancellation for a pulse
    # far shorter than a period (xi = 5e-9 rad would give eta = pi instead of pi - xi)
    eta = 2.0 * math.atan2(math.sin(xi), 2.0 * math.sin(0.5 * xi) ** 2)
    return xi, eta


@dataclass(frozen=True)
class PeriodicNotches:
    """The time-optimal acceleration with one notch in every sway period (see
    :func:`periodic_notches`).

    Attributes
    ----------
    final_time : float
        Acceleration time T (s).
    notches : int
        Notches n, one per sway period that T spans (``n = floor(T w / (2 pi)) + 1``).
    notch_duration : float
        Duration of each notch (s), at the low level.
    switch_times : tuple of float
        The 2 n switch times (s), notch starts and ends in order.
    levels : tuple of float
        The accelerations (m/s^2) of the 2 n + 1 arcs: high, low, high, ..., high.
    """

    final_time: float
    notches: int
    notch_duration: float
    switch_times: tuple[float, ...]
    levels: tuple[float, ...]

    @property
    def durations(self) -> tuple[float, ...]:
        """The 2 n + 1 arc durations (s)."""
        edges = (0.0, *self.switch_times, self.final_time)
        return tuple(b - a for a, b in zip(edges[:-1], edges[1:], strict=True))


def periodic_notches(*, rope_length: float, max_speed: float, max_acceleration: float,
                     mode: str = "bang-bang", gravity: float = GRAVITY) -> PeriodicNotches:
    """Hong et al.'s notched acceleration (20)-(24) for any number of sway periods.

    The acceleration from rest to ``max_speed`` with ``|x''| <= a_max`` (bang-bang; ``0 <= x''
    <= a_max`` for bang-off-bang) that ends sway-free. By the minimum principle its switching
    function is ``c + cos(w (t - t0))``, periodic: the acceleration drops from ``a_max`` to the
    low level ``-a_max`` (or 0) on one notch of the same duration ``delta`` in every period,
    and by symmetry the notches are centred on ``T/2`` (n odd) or on ``T/2 +- P/2`` (n even),
    ``P = 2 pi / w`` apart. With ``d = a_max - low``, the speed and the sway give

        ``a_max T - n d delta = vmax``,  ``a_max sin(w T / 2) = (-1)^(n-1) n d sin(w delta / 2)``,

    one equation in ``delta`` (the smallest root, by bisection), ``n = floor(T / P) + 1``. For
    ``n = 1`` (``vmax / a_max`` within a period, assumption (iii)) these are (20)-(21) and
    (22)-(24). The minimum principle is sufficient for a linear time-optimal problem, so the
    pattern is the optimum wherever it exists.

    Parameters
    ----------
    rope_length, max_speed, max_acceleration, gravity : float
        l (m), vmax (m/s), a_max (m/s^2), g (m/s^2), each > 0.
    mode : {"bang-bang", "bang-off-bang"}
        The low level: ``-a_max`` or 0.

    Returns
    -------
    PeriodicNotches

    Raises
    ------
    ValidityError
        Where the pattern does not exist: an end of the move inside a notch (the optimum then
        starts or ends on the low level), or a notch that stops or reverses the trolley
        (assumption (ii): ``0 <= speed <= vmax``).
    """
    omega, _, _, top = _rope_parameter(rope_length, max_speed, max_acceleration, gravity)
    low = -top if require_choice("mode", mode, ("bang-bang", "bang-off-bang")) \
        == "bang-bang" else 0.0
    drop, period = top - low, 2.0 * math.pi / omega
    bare = max_speed / top  # T without notches

    def total(count: int, delta: Any) -> Any:
        return (max_speed + count * drop * delta) / top

    def residual(count: int, delta: Any) -> Any:  # increasing through the root
        return (count * drop * np.sin(0.5 * omega * delta) - (-1.0) ** (count - 1) * top
                * np.sin(0.5 * omega * total(count, delta)))

    count = math.floor(bare / period) + 1
    for _ in range(4):
        # the smallest root: a scan of half a period of delta, then bisection
        grid = np.linspace(0.0, 0.5 * period, 2001)
        values = residual(count, grid)
        rising = np.flatnonzero((values[:-1] <= 0.0) & (values[1:] > 0.0))
        crossing = int(rising[0]) + 1 if rising.size else None
        if crossing is None:
            break
        def of_delta(d: float, n: int = count) -> float:
            return float(residual(n, d))

        delta = _bisect(of_delta, float(grid[crossing - 1]), float(grid[crossing]))
        final = total(count, delta)
        if math.floor(final / period) + 1 == count:
            break
        count = math.floor(final / period) + 1
    else:
        crossing = None
    if crossing is None:
        raise ValidityError("max_acceleration", "no periodic notch pattern: the notch "
                            "equation has no root for the periods the move spans", top)
    first = 0.5 * final - 0.5 * (count - 1) * period  # centre of the first notch
    if first - 0.5 * delta < 0.0 or first + 0.5 * delta - period > 0.0 or delta >= period:
        raise ValidityError("max_acceleration", f"the notches of the optimum reach an end of "
                            f"the move (T = {final:.6g} s, {count} notches of {delta:.3g} s):"
                            f" it starts or ends on the low level", top)
    switches: list[float] = []
    for k in range(count):
        centre = first + k * period
        switches += [centre - 0.5 * delta, centre + 0.5 * delta]
    levels = (top, *([low, top] * count))
    speed, lowest = 0.0, 0.0
    for level, duration in zip(levels, np.diff([0.0, *switches, final]), strict=True):
        speed += level * float(duration)
        lowest = min(lowest, speed)
    if lowest < 0.0:
        raise ValidityError("max_acceleration", f"assumption (ii): a notch reverses the "
                            f"trolley (speed {lowest:.3g} m/s)", top)
    return PeriodicNotches(final, count, delta, tuple(switches), levels)


@dataclass(frozen=True, kw_only=True)
class _Notched(ConstantRopePattern):
    """Arcs ``+a_max`` for ``xi/w``, ``_middle * a_max`` for ``eta/w``, ``+a_max`` for ``xi/w``,
    with ``(xi, eta)`` from the class's ``_angles`` function."""

    _angles: ClassVar[Callable[[float, float, float, float], tuple[float, float]]]
    _middle: ClassVar[float]
    xi: float = field(init=False, compare=False, default=math.nan)
    eta: float = field(init=False, compare=False, default=math.nan)

    def _build(self) -> Sequence[tuple[float, float]]:
        xi, eta = type(self)._angles(
            self.rope_length, self.max_speed, self.max_acceleration, self.gravity)
        self._set(xi=xi, eta=eta)
        w, a = self.angular_frequency, self.max_acceleration
        return ((xi / w, a), (eta / w, self._middle * a), (xi / w, a))


@dataclass(frozen=True, kw_only=True)
class BangBang(_Notched):
    """Time-optimal (notched) pattern, eqs. (17)-(21), Fig. 4 and Fig. 6.

    Arcs ``+a_max`` for ``xi/w``, ``-a_max`` for ``eta/w``, ``+a_max`` for ``xi/w``, with
    ``(xi, eta)`` from :func:`bang_bang_angles`. Valid for
    ``vmax / T <= a_max <= 3 vmax w / pi`` (assumptions (iii) and (ii)).

    Attributes
    ----------
    xi, eta : float
        Switching angles (rad).
    """

    name: ClassVar[str] = "bang-bang"
    _angles = staticmethod(bang_bang_angles)
    _middle = -1.0


@dataclass(frozen=True, kw_only=True)
class BangOffBang(_Notched):
    """Bang-off-bang pattern with ``0 <= u <= a_max``, eqs. (22)-(24), Fig. 7.

    Arcs ``+a_max`` for ``xi/w``, 0 for ``eta/w``, ``+a_max`` for ``xi/w`` with
    ``(xi, eta)`` from :func:`bang_off_bang_angles`.

    Attributes
    ----------
    xi, eta : float
        Angles (rad) of the pulses and of the coast.
    """

    name: ClassVar[str] = "bang-off-bang"
    _angles = staticmethod(bang_off_bang_angles)
    _middle = 0.0


# ------------------------------------------------------------------------------ hoisting
@dataclass(frozen=True, kw_only=True)
class DoubleStage(VelocityPattern):
    """Double acceleration pattern for hoisting, eqs. (25)-(35), Fig. 8 and Fig. 9.

    The rope length changes at constant speed, ``l(t) = a + b t`` (eq. (26)) from
    ``initial_rope_length`` a towards ``final_rope_length`` (``b = -hoist_speed`` when
    shortening). The time-varying model (25) is replaced by the damped time-invariant model
    (30) with the nominal values (27)-(29) averaged between ``t = 0`` and ``t = T_avg``::

        zeta  = (b / a + b / (a + b T_avg)) / 2                          (27)
        w0^2  = 2 g / (2 a + b T_avg)                                    (28)
        l_ave = (2 a + b T_avg) / 2                                      (29)
        w_d^2 = w0^2 - zeta^2,   T_d = 2 pi / w_d

    and the trolley accelerates at ``alpha`` until ``T_d / 2``, then at
    ``beta = alpha exp(-zeta pi / w_d)`` (eq. (35)) until ``T_d``, with ``alpha`` chosen so
    that the speed at ``T_d`` is ``max_speed``: ``alpha = 2 vmax / (T_d (1 + exp(-zeta pi /
    w_d)))``. On model (30) this leaves no sway at ``T_d`` (eqs. (33)-(35)).

    The paper calls ``T_d`` in (27)-(29) "the period of (30)", which makes it a fixed point.
    Two readings are offered:

    ``reading="table1"``
        ``T_avg`` is the hoisting duration ``|l1 - l0| / hoist_speed`` (13 s for 20 m -> 7 m at
        1 m/s); the acceleration then lasts ``T_d = 2 pi / w_d = 7.418 s``. This reproduces
        Table 1, but the averages are taken over a window other than the acceleration.
    ``reading="self-consistent"``
        ``T_avg = T_d``: the fixed point ``T_d = 2 pi / w_d(T_d)`` of (27)-(30), found by
        scanning ``(0, hoisting duration]`` for the first sign change of
        ``T - 2 pi / w_d(T)`` and bisecting. For 20 m -> 7 m this gives about 8.05 s, which
        does not match Table 1.

    Validity: the lengths differ, ``w_d^2 > 0``, the acceleration ends before the hoist does
    (so that (26) holds throughout), and ``alpha, beta <= max_acceleration``.

    Parameters
    ----------
    initial_rope_length : float
        a (m), > 0.
    final_rope_length : float
        Rope length at the end of the hoist (m), > 0 and different from a.
    hoist_speed : float
        ``|b|`` (m/s), > 0.
    reading : {"table1", "self-consistent"}
        Which T_avg to use in (27)-(29), see above.
    max_speed, max_acceleration, gravity : float
        See :class:`VelocityPattern`.

    Notes
    -----
    :attr:`deceleration_arcs` is the time mirror like every pattern; on model (30) with the
    same ``zeta`` that mirror is *not* sway-free unless ``zeta = 0``. As the paper says for
    lowering ("the calculation is the same"), design the deceleration as a new
    :class:`DoubleStage` for the rope motion during the deceleration, negating its arcs.
    """

    initial_rope_length: float
    final_rope_length: float
    hoist_speed: float
    reading: str = "table1"

    name: ClassVar[str] = "double-stage"
    _positive_fields: ClassVar[tuple[str, ...]] = (
        "initial_rope_length", "final_rope_length", "hoist_speed", "max_speed",
        "max_acceleration", "gravity")

    averaging_time: float = field(init=False, compare=False, default=math.nan)
    damping: float = field(init=False, compare=False, default=math.nan)
    natural_frequency: float = field(init=False, compare=False, default=math.nan)
    average_rope_length: float = field(init=False, compare=False, default=math.nan)
    damped_frequency: float = field(init=False, compare=False, default=math.nan)
    alpha: float = field(init=False, compare=False, default=math.nan)
    beta: float = field(init=False, compare=False, default=math.nan)

    def __post_init__(self) -> None:
        require_choice("reading", self.reading, DOUBLE_STAGE_READINGS)
        super().__post_init__()

    # ------------------------------------------------------------ hoist kinematics
    @property
    def hoist_rate(self) -> float:
        """b (m/s): signed rate of change of the rope length, negative when hoisting up."""
        return math.copysign(self.hoist_speed, self.final_rope_length - self.initial_rope_length)

    @property
    def hoisting_duration(self) -> float:
        """``|l1 - l0| / hoist_speed`` (s)."""
        return abs(self.final_rope_length - self.initial_rope_length) / self.hoist_speed

    @_of_time
    def rope_length_at(self, time: Any) -> float | np.ndarray:
        """Rope length (m) at ``time`` (s): a + b t during the hoist, constant outside."""
        t = np.clip(_times(time), 0.0, self.hoisting_duration)
        return _scalar_or_array(self.initial_rope_length + self.hoist_rate * t, time)

    def nominal_values(self, averaging_time: float) -> tuple[float, float, float, float]:
        """Eqs. (27)-(30) for a window ``T_avg`` (s).

        Parameters
        ----------
        averaging_time : float
            Averaging window ``T_avg`` (s), > 0.

        Returns
        -------
        tuple of float
            ``(zeta (1/s), w0 (rad/s), l_ave (m), w_d^2 (rad^2/s^2))``.
        """
        a, b = self.initial_rope_length, self.hoist_rate
        end = a + b * averaging_time
        zeta = 0.5 * (b / a + b / end)
        average = 0.5 * (2.0 * a + b * averaging_time)
        w0_squared = 2.0 * self.gravity / (2.0 * a + b * averaging_time)
        return zeta, math.sqrt(w0_squared), average, w0_squared - zeta**2

    @property
    def period(self) -> float:
        """T_d = 2 pi / w_d (s), the acceleration time."""
        return 2.0 * math.pi / self.damped_frequency

    def _require_damped(self, averaging_time: float) -> tuple[float, float, float, float]:
        zeta, w0, average, wd_squared = self.nominal_values(averaging_time)
        if not wd_squared > 0.0:
            raise ValidityError(
                "hoist_speed",
                f"the damped model (30) needs w_d^2 = w0^2 - zeta^2 > 0; with T_avg = "
                f"{averaging_time:.6g} s, w0^2 = {w0**2:.6g} and zeta^2 = {zeta**2:.6g} 1/s^2",
                self.hoist_speed)
        return zeta, w0, average, wd_squared

    def _fixed_point(self) -> float:
        duration = self.hoisting_duration
        grid = np.linspace(0.0, duration, 2049)

        def gap(t: float) -> float:
            wd_squared = self._require_damped(t)[3]
            return t - 2.0 * math.pi / math.sqrt(wd_squared)

        previous = gap(0.0)
        for index in range(1, grid.size):
            current = gap(float(grid[index]))
            if current >= 0.0 > previous:
                break
            previous = current
        else:
            raise ValidityError(
                "final_rope_length",
                f"self-consistent reading: no fixed point T_d = 2 pi / w_d(T_d) within the "
                f"hoisting duration {duration:.6g} s (the acceleration would outlast the hoist)",
                self.final_rope_length)
        return _bisect(gap, float(grid[index - 1]), float(grid[index]))

    def _build(self) -> Sequence[tuple[float, float]]:
        if self.final_rope_length == self.initial_rope_length:
            raise ValidityError(
                "final_rope_length",
                "the double-stage pattern is for hoisting: it must differ from "
                "initial_rope_length (use a constant-rope pattern otherwise)",
                self.final_rope_length)
        duration = self.hoisting_duration
        averaging = duration if self.reading == "table1" else self._fixed_point()
        zeta, w0, average, wd_squared = self._require_damped(averaging)
        wd = math.sqrt(wd_squared)
        period = 2.0 * math.pi / wd
        if period > duration:
            raise ValidityError(
                "final_rope_length",
                f"the acceleration time T_d = 2 pi / w_d = {period:.6g} s must not exceed the "
                f"hoisting duration |l1 - l0| / hoist_speed = {duration:.6g} s, so that "
                f"l = a + b t (eq. (26)) holds throughout",
                self.final_rope_length)
        ratio = math.exp(-zeta * math.pi / wd)
        alpha = 2.0 * self.max_speed / (period * (1.0 + ratio))
        beta = alpha * ratio
        if max(alpha, beta) > self.max_acceleration:
            raise ValidityError(
                "max_acceleration",
                f"the double-stage levels alpha = {alpha:.6g} and beta = alpha exp(-zeta pi / "
                f"w_d) = {beta:.6g} m/s^2 must not exceed max_acceleration",
                self.max_acceleration)
        self._set(averaging_time=averaging, damping=zeta, natural_frequency=w0,
                  average_rope_length=average, damped_frequency=wd, alpha=alpha, beta=beta)
        return ((0.5 * period, alpha), (0.5 * period, beta))

    def residual_sway(self, model: str = "linear", *, after_hoist: bool = False) -> SwayResult:
        """Sway at the end of the acceleration (or of the hoist), starting from rest.

        Parameters
        ----------
        model : {"approximate", "linear", "nonlinear"}
            ``"approximate"``: the damped time-invariant model (30) the pattern is designed on,
            by exact propagation (amplitude with w0). ``"linear"``: the exact time-varying
            model (25) with ``l = a + b t``, by CVODES. ``"nonlinear"``: (25) with
            ``g sin(phi)`` and ``u cos(phi)``, by CVODES.
        after_hoist : bool
            With ``"linear"``/``"nonlinear"``: the state when the hoist stops at
            ``final_rope_length`` (the trolley cruising after ``T_d``); the amplitude then
            stays constant at that rope length on the linear model.
        """
        require_choice("model", model, ("approximate", "linear", "nonlinear"))
        if model == "approximate":
            if after_hoist:
                raise InvalidParameterError(
                    "after_hoist", "applies to the time-varying models only", after_hoist)
            return propagate_damped_pendulum(self.profile, damping=self.damping,
                                             natural_frequency=self.natural_frequency,
                                             average_rope_length=self.average_rope_length)
        return residual_sway_hoisting(self.profile, initial_rope_length=self.initial_rope_length,
                                      rope_speed=self.hoist_rate, gravity=self.gravity,
                                      nonlinear=model == "nonlinear",
                                      duration=self.hoisting_duration if after_hoist else None)
