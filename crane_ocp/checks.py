"""Independent checks of the ready-made results: success is re-simulated, not believed.

A result of :mod:`crane_ocp.problems` is successful only when its input, re-simulated here by
hand-written exact propagation of the linear pendulum (numpy sin/cos, :func:`pendulum_states`,
not the engine's integrators), meets the terminal conditions and the input and speed bounds
within tolerances scaled to the problem (:func:`move_scales`): :func:`check_linear_move`
gives a :class:`MoveCheck`, whose :attr:`~MoveCheck.failure` names the failed condition and
by how much. :func:`require_magnitude` refuses inputs beyond physical ranges (a rope of
1e300 m) before any work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crane_ocp.errors import InvalidParameterError, require_positive
from crane_ocp.models import nonlinear_pendulum
from crane_ocp.simulate import PiecewiseConstant, simulate

__all__ = ["MAGNITUDES", "SMALL_ANGLE_LIMIT_DEG", "TOLERANCE", "require_magnitude",
           "move_scales", "pendulum_scales",
           "pendulum_states", "MoveCheck", "check_linear_move", "check_nonlinear_move",
           "model_validity"]

#: Inputs accepted as physical (SI): beyond these a crane problem is meaningless and
#: floating point would only run to divergence. ``name: (lowest, highest, unit)``.
MAGNITUDES: dict[str, tuple[float, float, str]] = {"rope_length": (1e-3, 1e4, "m"),
                                                   "distance": (1e-9, 1e7, "m"),
                                                   "max_speed": (1e-9, 1e3, "m/s"),
                                                   "max_acceleration": (1e-6, 1e6, "m/s^2"),
                                                   "gravity": (1e-3, 1e3, "m/s^2")}

#: Largest sway angle (deg) up to which the small-angle (linear) pendulum is trusted.
SMALL_ANGLE_LIMIT_DEG = 10.0

#: Scaled tolerance of every check (terminal conditions and bounds, relative to the scales of
#: :func:`check_linear_move`).
TOLERANCE = 1e-6


def require_magnitude(name: str, value: Any) -> float:
    """``value`` as a float, or :class:`InvalidParameterError` unless it is > 0 and within
    the physical range :data:`MAGNITUDES` of ``name``.

    Parameters
    ----------
    name : str
        The parameter's name, a key of :data:`MAGNITUDES` (named in the error).
    value : float
        Its value in the unit of :data:`MAGNITUDES`.
    """
    number = require_positive(name, value)
    lower, upper, unit = MAGNITUDES[name]
    if not lower <= number <= upper:
        raise InvalidParameterError(
            name, f"must lie in [{lower:g}, {upper:g}] {unit} (a physically meaningful crane "
            "magnitude)", value)
    return number


def _arc(x: np.ndarray, u: float, h: float, w: float, g: float) -> np.ndarray:
    """Exact end state of [position, speed, phi, phi'] after ``h`` s at constant ``u`` of
    ``x'' = u, phi'' = -w^2 phi - u / l`` (``l = g / w^2``)."""
    c, s = math.cos(w * h), math.sin(w * h)
    steady = -u / g  # the sway angle at which the pendulum rides along at constant u
    p0, r0 = x[2] - steady, x[3]
    return np.array([x[0] + x[1] * h + 0.5 * u * h * h, x[1] + u * h,
                     steady + p0 * c + r0 * s / w, -p0 * w * s + r0 * c])


def pendulum_states(durations: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray,
                    rope_length: float, gravity: float,
                    initial: Sequence[float] | np.ndarray | None = None,
                    points_per_arc: int = 0) -> np.ndarray:
    """States ``[position, speed, sway_angle, sway_rate]`` of the linear pendulum (1).

    Parameters
    ----------
    durations : sequence of float
        Arc durations (s).
    values : sequence of float
        Trolley acceleration (m/s^2) on each arc.
    rope_length, gravity : float
        l (m), g (m/s^2).
    initial : sequence of float, optional
        Initial state (default rest at 0).
    points_per_arc : int
        Extra evenly spaced points inside every arc (0: arc ends only).

    Returns
    -------
    numpy.ndarray
        Shape (4, n): the initial state, then per arc its inner points and its end.
    """
    w = math.sqrt(gravity / rope_length)
    x = np.zeros(4) if initial is None else np.asarray(initial, dtype=float)
    out = [x]
    for h, u in zip(durations, values, strict=True):
        h = max(float(h), 0.0)
        for k in range(1, points_per_arc + 1):
            out.append(_arc(x, float(u), h * k / (points_per_arc + 1), w, gravity))
        x = _arc(x, float(u), h, w, gravity)
        out.append(x)
    return np.array(out).T


@dataclass(frozen=True)
class MoveCheck:
    """The independent re-simulation check of one move (all errors scaled, see
    :func:`check_linear_move`).

    Attributes
    ----------
    errors : dict of str to float
        Scaled violation of each condition (``terminal_position``, ``terminal_speed``,
        ``terminal_sway_angle``, ``terminal_sway_rate``, ``input_bound``, ``speed_bound``,
        ``negative_duration``); 0 when met exactly.
    scales : dict of str to float
        The scales used (m, m/s, rad, rad/s, m/s^2, s).
    tolerance : float
        Largest accepted scaled error.
    max_sway_rad : float
        Largest ``|sway angle|`` over the move (rad), dense.
    notes : tuple of str
        Remarks on the check for people.
    method : str
        How the move was re-simulated (exact linear propagation, or CVODES on the nonlinear
        pendulum).
    """

    errors: dict[str, float]
    scales: dict[str, float]
    tolerance: float
    max_sway_rad: float
    notes: tuple[str, ...] = field(default=())
    method: str = "exact linear-pendulum propagation (numpy, independent of the engine)"

    @property
    def worst(self) -> tuple[str, float]:
        """The largest scaled error and its condition."""
        name = max(self.errors, key=lambda k: self.errors[k])
        return name, self.errors[name]

    @property
    def passed(self) -> bool:
        """Every scaled error within :attr:`tolerance` (NaN fails)."""
        return all(e <= self.tolerance for e in self.errors.values())

    @property
    def failure(self) -> str | None:
        """``None`` when passed, else e.g. ``"terminal_position off by 3.2e-03 (scaled by
        the move length 1 m; tolerance 1e-06)"``."""
        if self.passed:
            return None
        name, value = self.worst
        return (f"{name} off by {value:.2e} (scaled; tolerance {self.tolerance:g}) on "
                "independent re-simulation")

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: ``passed``, ``worst``, ``errors``, ``scales``, ``tolerance``."""
        return {"passed": self.passed, "worst_condition": self.worst[0],
                "worst_scaled_error": self.worst[1], "errors": dict(self.errors),
                "scales": dict(self.scales), "tolerance": self.tolerance,
                "method": self.method}


def move_scales(*, rope_length: float, gravity: float, max_speed: float,
                max_acceleration: float, distance: float | None = None,
                length_scale: float | None = None) -> dict[str, float]:
    """The natural magnitudes of a pendulum move, by which its errors are judged and in
    which it is solved (:attr:`~crane_ocp.problem.Problem.scales`).

    - speed: the fastest the move can reach, ``vmax``, or ``sqrt(D a_max)`` when the
      distance ``D`` is too short to reach it;
    - sway angle: the largest the drive can cause, ``min(a_max, v w) / g`` (a quasi-static
      acceleration tilts the load by ``a / g``; a speed change ``v`` far faster than a
      period swings it by ``v w / g``), and the sway rate that times ``w``;
    - position: ``length_scale``, else the distance, else ``vmax`` times a period;
    - time: the pendulum period.

    Parameters
    ----------
    rope_length, gravity : float
        l (m), g (m/s^2).
    max_speed, max_acceleration : float
        vmax (m/s), a_max (m/s^2).
    distance : float, optional
        Move length D (m) of a transfer.
    length_scale : float, optional
        Scale of positions (m), over the distance.

    Returns
    -------
    dict
        ``position_m``, ``speed_m_s``, ``sway_angle_rad``, ``sway_rate_rad_s``,
        ``acceleration_m_s2``, ``time_s``.
    """
    w = math.sqrt(gravity / rope_length)
    period = 2.0 * math.pi / w
    speed = max_speed
    if distance:
        speed = min(speed, math.sqrt(abs(distance) * max_acceleration))
    angle = min(max_acceleration, speed * w) / gravity
    position = length_scale or (abs(distance) if distance else max_speed * period)
    return {"position_m": position, "speed_m_s": speed, "sway_angle_rad": angle,
            "sway_rate_rad_s": angle * w, "acceleration_m_s2": max_acceleration,
            "time_s": period}


#: The pendulum's state and input names and the :func:`move_scales` key of each.
_PENDULUM_SCALES = {"position": "position_m", "speed": "speed_m_s", "sway_angle": "sway_angle_rad",
                    "sway_rate": "sway_rate_rad_s", "acceleration": "acceleration_m_s2"}


def pendulum_scales(names: Sequence[str], **move: Any) -> dict[str, float]:
    """:func:`move_scales` as :attr:`~crane_ocp.problem.Problem.scales` of a pendulum
    model: the nominal magnitudes of those of ``names`` (its states and inputs) that are the
    pendulum's (``position``, ``speed``, ``sway_angle``, ``sway_rate``, ``acceleration``).

    Parameters
    ----------
    names : sequence of str
        The model's state and input names.
    **move
        The keyword arguments of :func:`move_scales`.
    """
    scales = move_scales(**move)
    return {name: scales[key] for name, key in _PENDULUM_SCALES.items() if name in names}


def _move_check(final: np.ndarray, arc_speeds: np.ndarray, sway: np.ndarray,
                d: np.ndarray, u: np.ndarray, *, rope_length: float, gravity: float,
                max_acceleration: float, input_bounds: tuple[float, float],
                target: Sequence[float | None], max_speed: float | None,
                length_scale: float | None, tolerance: float, method: str) -> MoveCheck:
    """The scaled errors of a re-simulated move (``final`` state, speeds at the arc ends,
    dense sway angles) against its target and bounds."""
    period = 2.0 * math.pi * math.sqrt(rope_length / gravity)
    vscale = max_speed if max_speed is not None else float(np.max(np.abs(arc_speeds)) or 1.0)
    if length_scale is None and not target[0]:
        length_scale = 1e-300
    scales = move_scales(rope_length=rope_length, gravity=gravity, max_speed=vscale,
                         max_acceleration=max_acceleration, distance=target[0],
                         length_scale=length_scale)
    names = ("terminal_position", "terminal_speed", "terminal_sway_angle", "terminal_sway_rate")
    keys = ("position_m", "speed_m_s", "sway_angle_rad", "sway_rate_rad_s")
    errors: dict[str, float] = {}
    for i, (name, key) in enumerate(zip(names, keys, strict=True)):
        if target[i] is not None:
            errors[name] = abs(float(final[i]) - float(target[i])) / scales[key]  # type: ignore
    lo, hi = input_bounds
    errors["input_bound"] = float(max(0.0, np.max(u - hi, initial=0.0),
                                      np.max(lo - u, initial=0.0))) / max_acceleration
    if max_speed is not None:
        errors["speed_bound"] = float(max(0.0, np.max(np.abs(arc_speeds)) - max_speed)) / max_speed
    errors["negative_duration"] = float(max(0.0, -np.min(d, initial=0.0))) / period
    errors = {k: (math.inf if not math.isfinite(v) else v) for k, v in errors.items()}
    return MoveCheck(errors, scales, tolerance, float(np.max(np.abs(sway))), method=method)


def check_nonlinear_move(durations: Sequence[float] | np.ndarray,
                         values: Sequence[float] | np.ndarray, *, rope_length: float,
                         gravity: float, max_acceleration: float, input_bounds: tuple[float, float],
                         target: Sequence[float | None], max_speed: float | None = None,
                         length_scale: float | None = None, tolerance: float = TOLERANCE,
                         initial_state: Sequence[float] | None = None) -> MoveCheck:
    """:func:`check_linear_move` on the nonlinear pendulum
    (``l phi'' + g sin(phi) = -x'' cos(phi)``), integrated by CVODES at 1e-12 from
    ``initial_state``.

    The trolley's position and speed do not depend on the load (the drive sets ``x''``), so
    the speed bound is checked at the arc ends as on the linear model; the sway is the
    CVODES solution (50 points per arc for the largest angle).
    """
    d = np.asarray(durations, dtype=float)
    u = np.asarray(values, dtype=float)
    keep = d > 0.0
    model = nonlinear_pendulum()
    start = np.zeros(4) if initial_state is None else np.asarray(initial_state, dtype=float)
    trajectory = simulate(model, PiecewiseConstant(d[keep], u[keep]), start,
                          model.parameter_values(rope_length=rope_length, gravity=gravity),
                          abstol=1e-12, reltol=1e-12)
    speeds = pendulum_states(d, u, rope_length, gravity, start)[1]
    return _move_check(trajectory.final_state, speeds, trajectory.states[2], d, u,
                       rope_length=rope_length, gravity=gravity,
                       max_acceleration=max_acceleration, input_bounds=input_bounds,
                       target=target, max_speed=max_speed, length_scale=length_scale,
                       tolerance=tolerance,
                       method="nonlinear pendulum by CVODES (abstol = reltol = 1e-12)")


def check_linear_move(durations: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray,
                      *, rope_length: float, gravity: float, max_acceleration: float,
                      input_bounds: tuple[float, float], target: Sequence[float | None],
                      max_speed: float | None = None, length_scale: float | None = None,
                      tolerance: float = TOLERANCE,
                      initial_state: Sequence[float] | None = None) -> MoveCheck:
    """Re-simulate a piecewise-constant trolley acceleration on the linear pendulum and check it.
    """
    d = np.asarray(durations, dtype=float)
    u = np.asarray(values, dtype=float)
    states = pendulum_states(d, u, rope_length, gravity, initial_state)
    dense = pendulum_states(d, u, rope_length, gravity, initial_state, points_per_arc=16)
    return _move_check(states[:, -1], states[1], dense[2], d, u, rope_length=rope_length,
                       gravity=gravity, max_acceleration=max_acceleration,
                       input_bounds=input_bounds, target=target, max_speed=max_speed,
                       length_scale=length_scale, tolerance=tolerance,
                       method="exact linear-pendulum propagation (numpy, independent of "
                              "the engine)")


#: The parameters of both move checks.
_MOVE_CHECK_PARAMETERS = """
    Parameters
    ----------
    durations, values : sequence of float
        Arcs (s) and their accelerations (m/s^2).
    rope_length, gravity, max_acceleration : float
        l (m), g (m/s^2), a_max (m/s^2) (scales: :func:`move_scales`).
    input_bounds : (float, float)
        Admissible accelerations (m/s^2).
    target : sequence of float or None
        Final ``[position, speed, sway_angle, sway_rate]``; ``None`` leaves one free.
    max_speed : float, optional
        ``|speed| <= max_speed`` (m/s), checked at the arc ends (speed is piecewise linear).
    length_scale : float, optional
        Scale of positions (m): default the move length, at least ``vmax`` times a period.
    tolerance : float
        Largest accepted scaled error.
    initial_state : sequence of 4 float, optional
        ``[position, speed, sway_angle, sway_rate]`` the move starts from (m, m/s, rad,
        rad/s; default rest at 0).
"""
check_linear_move.__doc__ = (check_linear_move.__doc__ or "") + _MOVE_CHECK_PARAMETERS
check_nonlinear_move.__doc__ = (check_nonlinear_move.__doc__ or "") + _MOVE_CHECK_PARAMETERS


def model_validity(max_sway_rad: float, nonlinear_residual_rad: float | None = None,
                   limit_deg: float = SMALL_ANGLE_LIMIT_DEG) -> dict[str, Any]:
    """The small-angle model's validity for a move: JSON-ready.

    Parameters
    ----------
    max_sway_rad : float
        Largest sway angle of the move (rad).
    nonlinear_residual_rad : float, optional
        Residual sway of the same input on the nonlinear pendulum (rad).
    limit_deg : float
        Largest sway (deg) the small-angle model is trusted at.

    Returns
    -------
    dict
        ``valid``, ``limit_deg``, ``max_sway_deg``, ``nonlinear_residual_deg`` and a
        ``warning`` (``None`` when valid).
    """
    sway = math.degrees(max_sway_rad)
    valid = sway <= limit_deg
    residual = None if nonlinear_residual_rad is None or not math.isfinite(
        nonlinear_residual_rad) else math.degrees(nonlinear_residual_rad)
    warning = None
    if not valid:
        warning = (f"the load sways up to {sway:.3g} deg, beyond the {limit_deg:g} deg of the "
                   "small-angle model")
        if residual is not None:
            warning += f"; on the nonlinear pendulum it ends with {residual:.3g} deg of sway"
    return {"valid": valid, "limit_deg": limit_deg, "max_sway_deg": sway,
            "nonlinear_residual_deg": residual, "warning": warning}
