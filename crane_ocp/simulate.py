"""Propagation of a model under a given input: numerical (CVODES, RK4) and exact.

The numerical routines take any :class:`~crane_ocp.models.Model` (the same object the
optimiser uses), so an optimised input can be re-simulated densely on the model it was
optimised for, or on a more accurate one.

Inputs are either a :class:`PiecewiseConstant` profile (arcs of constant input) or a
feedback law ``u = law(t, x)``, which is integrated by classical fixed-step RK4 (as Ban et al.
do for their Fig. 3 and Fig. 4).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from crane_ocp.errors import (
    InvalidParameterError,
    require_choice,
    require_finite,
    require_positive,
)
from crane_ocp.integrators import CVODES, RK4
from crane_ocp.models import GRAVITY, Model, hoisting_pendulum, linear_pendulum, nonlinear_pendulum

__all__ = ["PiecewiseConstant", "PiecewisePolynomial", "Trajectory", "simulate", "SwayResult",
           "linear_sway_response", "propagate_linear_pendulum", "propagate_damped_pendulum",
           "residual_sway", "residual_sway_hoisting"]

FeedbackLaw = Callable[[float, np.ndarray], Sequence[float] | np.ndarray]


def _checked_arcs(durations: Any, values: np.ndarray, shape_rule: str,
                  shape_ok: bool) -> np.ndarray:
    """Arc durations (s) as a read-only 1D array, validated with the values they carry."""
    array = np.atleast_1d(np.asarray(durations, dtype=float))
    if array.ndim != 1 or not shape_ok:
        raise InvalidParameterError("values", shape_rule, values.shape)
    if not (np.all(np.isfinite(array)) and np.all(np.isfinite(values))):
        raise InvalidParameterError("durations/values", "must be finite", "NaN or inf")
    if np.any(array < 0):
        raise InvalidParameterError("durations", "must be >= 0 s", array.tolist())
    array.setflags(write=False)
    values.setflags(write=False)
    return array


class _Arcs:
    """What every input profile made of consecutive arcs has."""

    durations: np.ndarray
    values: np.ndarray

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return int(self.values.shape[0])

    @property
    def total_duration(self) -> float:
        """Sum of the arc durations (s)."""
        return float(np.sum(self.durations))

    @property
    def boundaries(self) -> np.ndarray:
        """Arc start times and the final time, shape (k + 1,) (s)."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    def _arc_index(self, t: np.ndarray) -> np.ndarray:
        index = np.searchsorted(self.boundaries[1:], t, side="right")
        return np.clip(index, 0, self.durations.size - 1)


@dataclass(frozen=True)
class PiecewiseConstant(_Arcs):
    """An input that is constant on consecutive arcs.

    Parameters
    ----------
    durations : array_like, shape (k,)
        Arc durations (s), each >= 0.
    values : array_like, shape (nu, k) or (k,)
        Input level on each arc (a 1D array is one input).
    """

    durations: np.ndarray
    values: np.ndarray

    if TYPE_CHECKING:  # the generated __init__ accepts array_like; fields hold arrays
        def __init__(self, durations: ArrayLike, values: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=float)
        if values.ndim == 1:
            values = values[None, :]
        count = np.atleast_1d(np.asarray(self.durations)).size
        durations = _checked_arcs(self.durations, values, "must have shape (n_inputs, n_arcs) "
                                  "matching durations",
                                  values.ndim == 2 and values.shape[1] == count)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "values", values)

    def __call__(self, time: Any) -> np.ndarray:
        """Input at ``time`` (s), shape ``(nu, len(time))``; right-continuous at switches."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        return self.values[:, self._arc_index(t)]

    def then(self, other: PiecewiseConstant) -> PiecewiseConstant:
        """This profile followed by ``other``.

        Parameters
        ----------
        other : PiecewiseConstant
            Profile with the same number of inputs, appended after this one's last arc.
        """
        return PiecewiseConstant(np.concatenate([self.durations, other.durations]),
                                 np.concatenate([self.values, other.values], axis=1))


def lagrange_basis(points: Sequence[float], tau: Any) -> Any:
    """Lagrange polynomials of the interpolation ``points`` evaluated at ``tau``.

    Parameters
    ----------
    points : sequence of float
        Distinct interpolation points in [0, 1].
    tau : float, numpy.ndarray or casadi.SX
        Normalised time(s) in the interval.

    Returns
    -------
    list
        ``ell_j(tau)`` for every point ``j`` (same type and shape as ``tau``, also for one
        point, whose polynomial is the constant 1).
    """
    out = []
    for j, pj in enumerate(points):
        term: Any = np.ones_like(tau) if isinstance(tau, np.ndarray) else 1.0
        for m, pm in enumerate(points):
            if m != j:
                term = term * (tau - pm) / (pj - pm)
        out.append(term)
    return out


@dataclass(frozen=True)
class PiecewisePolynomial(_Arcs):
    """An input that is a polynomial on each arc, given by its values at interpolation points.

    On arc ``k`` of duration ``h_k`` starting at ``t_k`` the input is
    ``u(t) = sum_j values[:, k, j] ell_j((t - t_k) / h_k)`` with the Lagrange polynomials
    ``ell_j`` of ``points`` (the collocation points of a
    :class:`~crane_ocp.transcription.DirectCollocation` solution).

    Parameters
    ----------
    durations : array_like, shape (k,)
        Arc durations (s), each >= 0.
    points : sequence of float, length d
        Distinct interpolation points in [0, 1] (normalised time).
    values : array_like, shape (nu, k, d)
        Input values at the points of every arc.
    """

    durations: np.ndarray
    points: tuple[float, ...]
    values: np.ndarray

    if TYPE_CHECKING:  # the generated __init__ accepts array_like; fields hold arrays
        def __init__(self, durations: ArrayLike, points: Sequence[float],
                     values: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        points = tuple(float(t) for t in self.points)
        values = np.asarray(self.values, dtype=float)
        count = np.atleast_1d(np.asarray(self.durations)).size
        if len(set(points)) != len(points) or not all(0.0 <= t <= 1.0 for t in points):
            raise InvalidParameterError("points", "must be distinct and in [0, 1]", points)
        durations = _checked_arcs(self.durations, values, "must have shape (n_inputs, n_arcs, "
                                  "n_points)",
                                  values.ndim == 3 and values.shape[1:] == (count, len(points)))
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "values", values)

    def __call__(self, time: Any) -> np.ndarray:
        """Input at ``time`` (s), shape ``(nu, len(time))``."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        bounds = self.boundaries
        index = self._arc_index(t)
        h = np.where(self.durations[index] > 0, self.durations[index], 1.0)
        basis = np.array(lagrange_basis(self.points, (t - bounds[index]) / h))  # (d, nt)
        return np.einsum("ijk,kj->ij", self.values[:, index, :], basis)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """States and inputs of a simulation, arrays shaped ``(n, ntimepts)``.

    Attributes
    ----------
    model : Model
    time : numpy.ndarray, shape (nt,)
        Time points (s). Arc boundaries appear twice (end of one arc, start of the next).
    states : numpy.ndarray, shape (nx, nt)
    inputs : numpy.ndarray, shape (nu, nt)
    parameters : numpy.ndarray, shape (np,)
    """

    model: Model
    time: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    parameters: np.ndarray

    @property
    def final_state(self) -> np.ndarray:
        """State at the last time point, shape (nx,)."""
        return self.states[:, -1].copy()

    def state(self, name: str) -> np.ndarray:
        """Samples of the state called ``name``, shape (nt,).

        Parameters
        ----------
        name : str
            Name of a state of the model.
        """
        return self.states[self.model.state_index(name)]

    def input(self, name: str) -> np.ndarray:
        """Samples of the input called ``name``, shape (nt,).

        Parameters
        ----------
        name : str
            Name of an input of the model.
        """
        return self.inputs[self.model.input_index(name)]

    def expression(self, name: str) -> np.ndarray:
        """Samples of a model expression or symbol called ``name``, shape (nt,).

        Parameters
        ----------
        name : str
            Name of a model expression, state, input or parameter.
        """
        f = self.model.time_function(self.model.symbol(name))
        p = np.repeat(self.parameters[:, None], self.time.size, axis=1)
        return np.asarray(f(self.time[None, :], self.states, self.inputs, p), dtype=float).ravel()


@functools.lru_cache(maxsize=64)
def _rk4_step(model: Model) -> ca.Function:
    return RK4(substeps=1).interval(model)


@functools.lru_cache(maxsize=64)
def _polynomial_arc(model: Model, points: tuple[float, ...], outputs: int, abstol: float,
                    reltol: float) -> ca.Function:
    """CVODES over one arc with a polynomial input given at ``points`` (normalised time),
    called as ``F(x0=x, p=vertcat(vec(values (nu, d)), p, h, t0))``."""
    tau, h, t0 = ca.SX.sym("tau"), ca.SX.sym("h"), ca.SX.sym("t0")
    coefficients = ca.SX.sym("c", model.nu, len(points))
    u = ca.mtimes(coefficients, ca.vertcat(*lagrange_basis(points, tau)))
    rhs = ca.substitute(model.rhs, ca.vertcat(model.t, model.u), ca.vertcat(t0 + tau * h, u))
    dae = {"t": tau, "x": model.x, "p": ca.vertcat(ca.vec(coefficients), model.p, h, t0),
           "ode": h * rhs}
    grid = np.linspace(0.0, 1.0, max(outputs, 2))
    return ca.integrator(f"{model.name}_poly_arc", "cvodes", dae, 0.0, grid[1:].tolist(),
                         {"abstol": abstol, "reltol": reltol, "max_num_steps": 200000,
                          "quad_err_con": True})


def simulate(model: Model, control: PiecewiseConstant | PiecewisePolynomial | FeedbackLaw,
             initial_state: Sequence[float] | np.ndarray,
             parameters: Sequence[float] | np.ndarray | None = None, *,
             duration: float | None = None, method: str = "cvodes", points_per_arc: int = 50,
             time_step: float = 1e-3, abstol: float = 1e-12, reltol: float = 1e-12,
             start_time: float = 0.0) -> Trajectory:
    """Integrate ``model`` from ``initial_state`` under ``control``.

    Parameters
    ----------
    model : Model
        The dynamics to integrate.
    control : PiecewiseConstant, PiecewisePolynomial or callable
        A profile of constant (or polynomial) arcs, or a feedback law ``law(t, x) -> u``
        (RK4 only).
    initial_state : array_like, shape (nx,)
        State at ``start_time``, in the units of ``model.states``.
    parameters : array_like, shape (np,), optional
        Defaults to ``model.parameter_values()``.
    duration : float, optional
        Length of the simulation (s); for a profile, defaults to its total duration, and a
        longer duration holds the last input level.
    method : {"cvodes", "rk4"}
        CVODES (BDF/Adams with error control, ``abstol``/``reltol``) or classical RK4 with a
        fixed ``time_step`` (s).
    points_per_arc : int
        Output points on each arc of a profile (CVODES).
    abstol, reltol : float
        CVODES tolerances.
    start_time : float
        Time (s) at the start, for time-dependent models; the trajectory's time starts there.
    time_step : float
        RK4 step (s) of ``method="rk4"``.
    """
    require_choice("method", method, ("cvodes", "rk4"))
    x0 = np.asarray(initial_state, dtype=float).ravel()
    if x0.size != model.nx or not np.all(np.isfinite(x0)):
        raise InvalidParameterError(
            "initial_state", f"must be {model.nx} finite numbers", x0.tolist())
    p = model.parameter_values() if parameters is None else np.asarray(parameters, float).ravel()
    if p.size != model.np:
        raise InvalidParameterError("parameters", f"must have {model.np} entries", p.size)

    t_start = float(start_time)
    if isinstance(control, _Arcs) and control.n_inputs != model.nu:
        raise InvalidParameterError("control", f"must have {model.nu} input rows for {model.name}",
                                    control.n_inputs)
    if isinstance(control, PiecewisePolynomial):
        if method != "cvodes" or duration is not None:
            raise InvalidParameterError("control", "a polynomial profile is simulated by "
                                        "'cvodes' over its own duration", method)
        return _simulate_cvodes(model, control, x0, p, points_per_arc, abstol, reltol, t_start)
    if isinstance(control, PiecewiseConstant):
        profile = control
        if duration is not None:
            extra = require_positive("duration", duration) - profile.total_duration
            if extra > 0:
                profile = profile.then(PiecewiseConstant([extra], profile.values[:, -1:]))
        if method == "cvodes":
            return _simulate_cvodes(model, profile, x0, p, points_per_arc, abstol, reltol, t_start)
        law: FeedbackLaw = lambda t, x: profile(t - t_start)[:, 0]  # noqa: E731
        total = profile.total_duration
        breaks = profile.boundaries
    else:
        if method != "rk4":
            raise InvalidParameterError("method", "a feedback law is integrated by 'rk4'", method)
        if duration is None:
            raise InvalidParameterError("duration", "is required with a feedback law", None)
        law = control
        total = require_positive("duration", duration)
        breaks = np.array([0.0, total])
    return _simulate_rk4(model, law, x0, p, total, require_positive("time_step", time_step),
                         breaks, t_start)


def _simulate_cvodes(model: Model, profile: PiecewiseConstant | PiecewisePolynomial,
                     x0: np.ndarray, p: np.ndarray, points: int, abstol: float, reltol: float,
                     t_start: float) -> Trajectory:
    """CVODES over every arc of positive duration of a constant or polynomial profile, with
    ``points`` output times per arc (both ends included)."""
    points = max(int(points), 2)
    if isinstance(profile, PiecewisePolynomial):
        integrator = _polynomial_arc(model, profile.points, points, float(abstol), float(reltol))
        basis = np.array(lagrange_basis(profile.points, np.linspace(0.0, 1.0, points)))
    else:
        cvodes = CVODES(float(abstol), float(reltol))
        integrator = cvodes.arc(model, points)
    times, states, inputs = [], [], []
    x, t0 = x0, t_start
    for k, duration in enumerate(profile.durations):
        if duration == 0.0:
            continue
        if isinstance(profile, PiecewisePolynomial):
            values = profile.values[:, k, :]
            out = integrator(x0=x, p=np.concatenate([values.ravel(order="F"), p, [duration, t0]]))
            inputs.append(values @ basis)
        else:
            level = profile.values[:, k]
            out = integrator(x0=x, p=cvodes.parameters(model, level, p, duration, t0))
            inputs.append(np.repeat(level[:, None], points, axis=1))
        xs = np.hstack([x[:, None], np.asarray(out["xf"], dtype=float)])
        times.append(t0 + duration * np.linspace(0.0, 1.0, points))
        states.append(xs)
        x, t0 = xs[:, -1], t0 + duration
    if not times:
        times, states = [np.array([t_start])], [x0[:, None]]
        inputs = [profile(0.0) if isinstance(profile, PiecewisePolynomial)
                  else profile.values[:, :1]]
    return Trajectory(model, np.concatenate(times), np.hstack(states), np.hstack(inputs), p)


def _simulate_rk4(model: Model, law: FeedbackLaw, x0: np.ndarray, p: np.ndarray, total: float,
                  time_step: float, breaks: np.ndarray, t_start: float = 0.0) -> Trajectory:
    step = _rk4_step(model)
    # Steps never straddle an arc boundary of a profile.
    grid = [0.0]
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        if b > a:
            n = max(int(np.ceil((b - a) / time_step - 1e-9)), 1)
            grid.extend(np.linspace(a, b, n + 1)[1:])
    time = t_start + np.asarray(grid)
    states = np.empty((model.nx, time.size))
    inputs = np.empty((model.nu, time.size))
    states[:, 0] = x0
    x = x0
    for k in range(time.size - 1):
        h = time[k + 1] - time[k]
        u = np.asarray(law(time[k], x), dtype=float).ravel()
        inputs[:, k] = u
        x = np.asarray(step(x, u, time[k], h, p)[0], dtype=float).ravel()
        states[:, k + 1] = x
    inputs[:, -1] = np.asarray(law(time[-1], x), dtype=float).ravel()
    return Trajectory(model, time, states, inputs, p)


# ---------------------------------------------------------------------------------------------
# Residual sway of piecewise-constant trolley acceleration profiles
# ---------------------------------------------------------------------------------------------
# Angles are in rad and rates in rad/s throughout the API; convert to degrees only for people.


@dataclass(frozen=True)
class SwayResult:
    """Trolley and sway state at the end of an acceleration profile.

    Attributes
    ----------
    time : float
        Time at which the state is given (s).
    position : float
        Trolley position (m), from 0 at time 0.
    speed : float
        Trolley speed (m/s).
    sway_angle : float
        Rope angle phi from the vertical (rad).
    sway_rate : float
        phi' (rad/s).
    angular_frequency : float
        Frequency w (rad/s) of the free oscillation that follows, used for the amplitude:
        ``sqrt(g / l)`` at the final rope length (``w0`` of eq. (30) for the damped model).
    rope_length : float
        Rope length at ``time`` (m).
    model : str
        Name of the model the state was computed on.
    """

    time: float
    position: float
    speed: float
    sway_angle: float
    sway_rate: float
    angular_frequency: float
    rope_length: float
    model: str

    @property
    def residual_amplitude(self) -> float:
        """``sqrt(phi^2 + (phi'/w)^2)`` (rad): the sway amplitude left while cruising."""
        return float(np.hypot(self.sway_angle, self.sway_rate / self.angular_frequency))

    @property
    def residual_amplitude_deg(self) -> float:
        """:attr:`residual_amplitude` in degrees, for people."""
        return float(np.degrees(self.residual_amplitude))


def _single_input_profile(profile: PiecewiseConstant) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(profile, PiecewiseConstant):
        raise InvalidParameterError("profile", "must be a PiecewiseConstant", type(profile))
    if profile.n_inputs != 1:
        raise InvalidParameterError(
            "profile", "must have one input row (the trolley acceleration)", profile.n_inputs)
    return profile.durations, profile.values[0]


def _pendulum_initial_state(initial_state: Sequence[float] | np.ndarray | None) -> np.ndarray:
    if initial_state is None:
        return np.zeros(4)
    x0 = np.asarray(initial_state, dtype=float).ravel()
    if x0.size != 4 or not np.all(np.isfinite(x0)):
        raise InvalidParameterError(
            "initial_state",
            "must be 4 finite numbers [position (m), speed (m/s), sway_angle (rad), "
            "sway_rate (rad/s)]",
            x0.tolist())
    return x0


def _advance_linear(state: np.ndarray, acceleration: float, duration: np.ndarray | float,
                    omega: float, gravity: float) -> np.ndarray:
    """Exact solution of eq. (1) after ``duration`` (s) of constant ``acceleration``.

    About the arc centre ``phi_c = -u/g`` the point ``(phi - phi_c, phi'/w)`` turns clockwise
    by the angle ``w * duration`` (eq. (19)); position and speed are those of a constant
    acceleration. ``duration`` may be an array; the result then has shape ``(4, n)``.
    """
    position, speed, angle, rate = state
    h = np.asarray(duration, dtype=float)
    centre = -acceleration / gravity
    offset, scaled_rate = angle - centre, rate / omega
    cos, sin = np.cos(omega * h), np.sin(omega * h)
    new_offset = offset * cos + scaled_rate * sin
    new_scaled_rate = scaled_rate * cos - offset * sin
    return np.array(
        [position + speed * h + 0.5 * acceleration * h**2, speed + acceleration * h + 0.0 * h,
         centre + new_offset, omega * new_scaled_rate])


def _arc_starts(profile: PiecewiseConstant, omega: float, gravity: float,
                initial_state: Sequence[float] | np.ndarray | None) -> list[np.ndarray]:
    """The linear pendulum's state at the start of every arc of ``profile`` and at its end."""
    starts = [_pendulum_initial_state(initial_state)]
    for duration, level in zip(profile.durations, profile.values[0], strict=True):
        starts.append(_advance_linear(starts[-1], float(level), float(duration), omega, gravity))
    return starts


def _check_pendulum_parameters(rope_length: float, gravity: float) -> tuple[float, float, float]:
    length = require_positive("rope_length", rope_length)
    g = require_positive("gravity", gravity)
    return length, g, float(np.sqrt(g / length))


def linear_sway_response(profile: PiecewiseConstant, time: Any, rope_length: float,
                         gravity: float = GRAVITY,
                         initial_state: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
    """Exact states of the linear pendulum (1) under a piecewise-constant acceleration.

    No ODE solver: each constant arc is a rotation in the ``(phi, phi'/w)`` plane about the
    arc centre ``(-u/g, 0)`` (eq. (19)).

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2), one input row.
    time : array_like
        Times (s) within ``[0, profile.total_duration]``; append a zero-acceleration arc with
        :meth:`PiecewiseConstant.then` to look at the cruise that follows.
    rope_length : float
        Rope length l (m).
    gravity : float
        g (m/s^2).
    initial_state : array_like, shape (4,), optional
        ``[position (m), speed (m/s), sway_angle (rad), sway_rate (rad/s)]``, default rest.

    Returns
    -------
    numpy.ndarray, shape (4, n)
        Position (m), speed (m/s), sway angle (rad) and sway rate (rad/s) at ``time``.
    """
    durations, levels = _single_input_profile(profile)
    _, g, omega = _check_pendulum_parameters(rope_length, gravity)
    starts = _arc_starts(profile, omega, g, initial_state)
    t = np.atleast_1d(np.asarray(time, dtype=float)).ravel()
    total = float(np.sum(durations))
    if not np.all(np.isfinite(t)) or np.any(t < 0.0) or np.any(t > total * (1 + 1e-12)):
        raise InvalidParameterError(
            "time", f"must be finite and within [0, {total:g}] s (the profile)", "out of range")
    boundaries = np.concatenate([[0.0], np.cumsum(durations)])
    index = np.clip(np.searchsorted(boundaries, t, side="right") - 1, 0, durations.size - 1)
    out = np.empty((4, t.size))
    for arc in np.unique(index):
        mask = index == arc
        out[:, mask] = _advance_linear(
            starts[arc], float(levels[arc]), t[mask] - boundaries[arc], omega, g)
    return out


def propagate_linear_pendulum(
    profile: PiecewiseConstant,
    rope_length: float,
    gravity: float = GRAVITY,
    initial_state: Sequence[float] | np.ndarray | None = None,
) -> SwayResult:
    """State of the linear pendulum (1) at the end of ``profile``, by exact propagation.

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2) on consecutive arcs (s).
    rope_length : float
        l (m).
    gravity : float
        g (m/s^2).
    initial_state : array_like, shape (4,), optional
        ``[position, speed, sway_angle, sway_rate]`` (m, m/s, rad, rad/s), default rest.

    Returns
    -------
    SwayResult
        Final speed (m/s), phi (rad), phi' (rad/s) and the residual amplitude
        ``sqrt(phi^2 + (phi'/w)^2)`` (rad), ``w = sqrt(g/l)``.
    """
    durations, _ = _single_input_profile(profile)
    length, g, omega = _check_pendulum_parameters(rope_length, gravity)
    position, speed, angle, rate = map(float, _arc_starts(profile, omega, g, initial_state)[-1])
    return SwayResult(
        float(np.sum(durations)), position, speed, angle, rate, omega, length,
        "linear_pendulum (exact)")


def propagate_damped_pendulum(profile: PiecewiseConstant, *, damping: float,
                              natural_frequency: float, average_rope_length: float) -> SwayResult:
    """Exact propagation of the time-invariant damped approximation (30) of Hong et al.

    ``phi'' + 2 zeta phi' + w0^2 phi = -u / l_ave`` from rest; on an arc of constant ``u``
    the offset ``y = phi - phi_c`` with ``phi_c = -u / (l_ave w0^2)`` obeys
    ``y(t) = exp(-zeta t) (y0 cos(w_d t) + (y0' + zeta y0) / w_d sin(w_d t))``,
    ``w_d^2 = w0^2 - zeta^2``.

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration u (m/s^2).
    damping : float
        Nominal damping zeta of eq. (27) (1/s); negative while hoisting up.
    natural_frequency : float
        w0 of eq. (28) (rad/s), > ``|zeta|``.
    average_rope_length : float
        l_ave of eq. (29) (m).

    Returns
    -------
    SwayResult
        With the residual amplitude ``sqrt(phi^2 + (phi'/w0)^2)`` (rad).
    """
    durations, levels = _single_input_profile(profile)
    zeta = require_finite("damping", damping)
    w0 = require_positive("natural_frequency", natural_frequency)
    length = require_positive("average_rope_length", average_rope_length)
    if not w0**2 - zeta**2 > 0.0:
        raise InvalidParameterError(
            "damping", f"needs w_d^2 = w0^2 - zeta^2 > 0 (w0 = {w0:g} rad/s)", zeta)
    wd = float(np.sqrt(w0**2 - zeta**2))
    position = speed = angle = rate = 0.0
    for duration, level in zip(durations, levels, strict=True):
        h, u = float(duration), float(level)
        centre = -u / (length * w0**2)
        y0 = angle - centre
        decay, cos, sin = np.exp(-zeta * h), np.cos(wd * h), np.sin(wd * h)
        angle = centre + decay * (y0 * cos + (rate + zeta * y0) / wd * sin)
        rate = decay * (rate * cos - (w0**2 * y0 + zeta * rate) / wd * sin)
        position += speed * h + 0.5 * u * h**2
        speed += u * h
    return SwayResult(
        float(np.sum(durations)), position, speed, float(angle), float(rate), w0, length,
        "damped approximation (30) (exact)")


@functools.lru_cache(maxsize=4)
def _pendulum_model(kind: str) -> Model:
    return {
        "linear": linear_pendulum,
        "nonlinear": nonlinear_pendulum,
        "hoisting": lambda: hoisting_pendulum(nonlinear=False),
        "hoisting-nonlinear": lambda: hoisting_pendulum(nonlinear=True),
    }[kind]()


def residual_sway(profile: PiecewiseConstant, rope_length: float, gravity: float = GRAVITY, *,
                  model: str = "linear", abstol: float = 1e-12, reltol: float = 1e-12,
                  initial_state: Sequence[float] | np.ndarray | None = None) -> SwayResult:
    """Sway left at the end of a trolley acceleration profile, for a constant rope length.

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2), from rest with the load hanging still unless
        ``initial_state`` says otherwise.
    rope_length : float
        l (m).
    gravity : float
        g (m/s^2).
    model : {"linear", "nonlinear"}
        ``"linear"``: eq. (1), exact propagation (no ODE solver). ``"nonlinear"``:
        ``l phi'' + g sin(phi) = -x'' cos(phi)`` integrated by CVODES at ``abstol``/``reltol``.
    abstol, reltol : float
        CVODES tolerances of the ``"nonlinear"`` model.
    initial_state : sequence of 4 float, optional
        ``[position, speed, sway_angle, sway_rate]`` at the start (default rest at 0).

    Returns
    -------
    SwayResult
        Its ``residual_amplitude`` is ``sqrt(phi^2 + (phi'/w)^2)`` (rad), ``w = sqrt(g/l)``.
    """
    require_choice("model", model, ("linear", "nonlinear"))
    if model == "linear":
        return propagate_linear_pendulum(profile, rope_length, gravity, initial_state)
    _single_input_profile(profile)
    length, g, omega = _check_pendulum_parameters(rope_length, gravity)
    pendulum = _pendulum_model("nonlinear")
    trajectory = simulate(
        pendulum, profile, np.zeros(4) if initial_state is None else np.asarray(initial_state),
        pendulum.parameter_values(rope_length=length, gravity=g),
        method="cvodes", points_per_arc=2, abstol=abstol, reltol=reltol)
    position, speed, angle, rate = map(float, trajectory.final_state)
    return SwayResult(
        profile.total_duration, position, speed, angle, rate, omega, length,
        "nonlinear_pendulum (CVODES)")


def residual_sway_hoisting(profile: PiecewiseConstant, *, initial_rope_length: float,
                           rope_speed: float, gravity: float = GRAVITY, nonlinear: bool = False,
                           duration: float | None = None, abstol: float = 1e-12,
                           reltol: float = 1e-12) -> SwayResult:
    """Sway under a trolley profile while the rope length changes as ``l(t) = a + b t``.

    Integrates the time-varying model (25), ``l phi'' + 2 l' phi' + g phi = -u`` (or its
    nonlinear form with ``sin``/``cos``), :func:`~crane_ocp.models.hoisting_pendulum`, by CVODES
    with the hoist speed held constant (rope speed ``b`` from the start, hoist acceleration 0).

    Parameters
    ----------
    profile : PiecewiseConstant
        Trolley acceleration (m/s^2), one input row.
    initial_rope_length : float
        a (m).
    rope_speed : float
        b (m/s), negative while hoisting up (shortening the rope).
    gravity : float
        g (m/s^2).
    nonlinear : bool
        Use ``g sin(phi)`` and ``u cos(phi)`` instead of the linear terms.
    duration : float, optional
        Report the state at this time (s) instead of the end of the profile; the trolley
        cruises (zero acceleration) after the profile. The rope must stay longer than 0.
    abstol, reltol : float
        CVODES tolerances.

    Returns
    -------
    SwayResult
        Amplitude ``sqrt(phi^2 + (phi'/w)^2)`` (rad) with ``w = sqrt(g / l(time))``.
    """
    _single_input_profile(profile)
    a = require_positive("initial_rope_length", initial_rope_length)
    b = require_finite("rope_speed", rope_speed)
    g = require_positive("gravity", gravity)
    end = profile.total_duration if duration is None else require_positive("duration", duration)
    if not a + b * end > 0.0:
        raise InvalidParameterError(
            "rope_speed", f"the rope length a + b t must stay > 0 m until t = {end:g} s", b)
    levels = profile.values[0]
    durations = profile.durations
    if end > profile.total_duration:
        durations = np.append(durations, end - profile.total_duration)
        levels = np.append(levels, 0.0)
    elif end < profile.total_duration:
        raise InvalidParameterError(
            "duration", f"must be >= the profile's {profile.total_duration:g} s", end)
    two_inputs = PiecewiseConstant(durations, np.vstack([levels, np.zeros_like(levels)]))
    model = _pendulum_model("hoisting-nonlinear" if nonlinear else "hoisting")
    trajectory = simulate(
        model, two_inputs, [0.0, 0.0, a, b, 0.0, 0.0], model.parameter_values(gravity=g),
        method="cvodes", points_per_arc=2, abstol=abstol, reltol=reltol)
    position, speed, length, _, angle, rate = map(float, trajectory.final_state)
    return SwayResult(
        end, position, speed, angle, rate, float(np.sqrt(g / length)), length,
        f"{model.name} (CVODES)")
