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
from typing import Any

import casadi as ca
import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_positive
from crane_ocp.models import Model

__all__ = ["PiecewiseConstant", "Trajectory", "simulate"]

FeedbackLaw = Callable[[float, np.ndarray], Sequence[float] | np.ndarray]


@dataclass(frozen=True)
class PiecewiseConstant:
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

    def __post_init__(self) -> None:
        durations = np.atleast_1d(np.asarray(self.durations, dtype=float))
        values = np.asarray(self.values, dtype=float)
        if values.ndim == 1:
            values = values[None, :]
        if durations.ndim != 1 or values.ndim != 2 or values.shape[1] != durations.size:
            raise InvalidParameterError(
                "values", "must have shape (n_inputs, n_arcs) matching durations", values.shape
            )
        if not (np.all(np.isfinite(durations)) and np.all(np.isfinite(values))):
            raise InvalidParameterError("durations/values", "must be finite", "NaN or inf")
        if np.any(durations < 0):
            raise InvalidParameterError("durations", "must be >= 0 s", durations.tolist())
        durations.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "values", values)

    @property
    def n_inputs(self) -> int:
        return int(self.values.shape[0])

    @property
    def total_duration(self) -> float:
        """Sum of the arc durations (s)."""
        return float(np.sum(self.durations))

    @property
    def boundaries(self) -> np.ndarray:
        """Arc start times and the final time, shape (k + 1,) (s)."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    def __call__(self, time: Any) -> np.ndarray:
        """Input at ``time`` (s), shape ``(nu, len(time))``; right-continuous at switches."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        index = np.searchsorted(self.boundaries[1:], t, side="right")
        index = np.clip(index, 0, self.durations.size - 1)
        return self.values[:, index]

    def then(self, other: PiecewiseConstant) -> PiecewiseConstant:
        """This profile followed by ``other``."""
        return PiecewiseConstant(
            np.concatenate([self.durations, other.durations]),
            np.concatenate([self.values, other.values], axis=1),
        )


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
        """Samples of the state called ``name``, shape (nt,)."""
        return self.states[self.model.state_index(name)]

    def input(self, name: str) -> np.ndarray:
        """Samples of the input called ``name``, shape (nt,)."""
        return self.inputs[self.model.input_index(name)]

    def expression(self, name: str) -> np.ndarray:
        """Samples of a model expression or symbol called ``name``, shape (nt,)."""
        f = self.model.function(self.model.symbol(name))
        p = np.repeat(self.parameters[:, None], self.time.size, axis=1)
        return np.asarray(f(self.states, self.inputs, p), dtype=float).ravel()


@functools.lru_cache(maxsize=64)
def _arc_integrator(model: Model, points: int, abstol: float, reltol: float) -> ca.Function:
    """CVODES over one arc of duration ``h`` in normalised time, outputs on ``points`` nodes."""
    h = ca.SX.sym("h")
    ode = {"x": model.x, "p": ca.vertcat(model.u, model.p, h), "ode": h * model.rhs}
    grid = np.linspace(0.0, 1.0, points)
    opts = {"abstol": abstol, "reltol": reltol, "max_num_steps": 200000}
    return ca.integrator(f"{model.name}_arc", "cvodes", ode, 0.0, grid[1:].tolist(), opts)


@functools.lru_cache(maxsize=64)
def _rk4_step(model: Model) -> ca.Function:
    h = ca.SX.sym("h")
    x, u, p, f = model.x, model.u, model.p, model.dynamics
    k1 = f(x, u, p)
    k2 = f(x + h / 2 * k1, u, p)
    k3 = f(x + h / 2 * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return ca.Function("rk4", [x, u, p, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def simulate(
    model: Model,
    control: PiecewiseConstant | FeedbackLaw,
    initial_state: Sequence[float] | np.ndarray,
    parameters: Sequence[float] | np.ndarray | None = None,
    *,
    duration: float | None = None,
    method: str = "cvodes",
    points_per_arc: int = 50,
    time_step: float = 1e-3,
    abstol: float = 1e-12,
    reltol: float = 1e-12,
) -> Trajectory:
    """Integrate ``model`` from ``initial_state`` under ``control``.

    Parameters
    ----------
    model : Model
    control : PiecewiseConstant or callable
        A profile of constant arcs, or a feedback law ``law(t, x) -> u`` (RK4 only).
    initial_state : array_like, shape (nx,)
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

    Returns
    -------
    Trajectory
    """
    require_choice("method", method, ("cvodes", "rk4"))
    x0 = np.asarray(initial_state, dtype=float).ravel()
    if x0.size != model.nx or not np.all(np.isfinite(x0)):
        raise InvalidParameterError(
            "initial_state", f"must be {model.nx} finite numbers", x0.tolist()
        )
    p = model.parameter_values() if parameters is None else np.asarray(parameters, float).ravel()
    if p.size != model.np:
        raise InvalidParameterError("parameters", f"must have {model.np} entries", p.size)

    if isinstance(control, PiecewiseConstant):
        if control.n_inputs != model.nu:
            raise InvalidParameterError(
                "control", f"must have {model.nu} input rows for {model.name}", control.n_inputs
            )
        profile = control
        if duration is not None:
            extra = require_positive("duration", duration) - profile.total_duration
            if extra > 0:
                profile = profile.then(PiecewiseConstant([extra], profile.values[:, -1:]))
        if method == "cvodes":
            return _simulate_profile_cvodes(model, profile, x0, p, points_per_arc, abstol, reltol)
        law: FeedbackLaw = lambda t, x: profile(t)[:, 0]  # noqa: E731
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
    return _simulate_rk4(model, law, x0, p, total, require_positive("time_step", time_step), breaks)


def _simulate_profile_cvodes(
    model: Model, profile: PiecewiseConstant, x0: np.ndarray, p: np.ndarray,
    points: int, abstol: float, reltol: float,
) -> Trajectory:
    points = max(int(points), 2)
    integrator = _arc_integrator(model, points, float(abstol), float(reltol))
    times, states, inputs = [], [], []
    x, t0 = x0, 0.0
    for duration, level in zip(profile.durations, profile.values.T, strict=True):
        if duration == 0.0:
            continue
        out = integrator(x0=x, p=np.concatenate([level, p, [duration]]))
        xs = np.hstack([x[:, None], np.asarray(out["xf"], dtype=float)])
        times.append(t0 + duration * np.linspace(0.0, 1.0, points))
        states.append(xs)
        inputs.append(np.repeat(level[:, None], points, axis=1))
        x, t0 = xs[:, -1], t0 + duration
    if not times:
        times, states = [np.array([0.0])], [x0[:, None]]
        inputs = [profile.values[:, :1]]
    return Trajectory(model, np.concatenate(times), np.hstack(states), np.hstack(inputs), p)


def _simulate_rk4(
    model: Model, law: FeedbackLaw, x0: np.ndarray, p: np.ndarray, total: float,
    time_step: float, breaks: np.ndarray,
) -> Trajectory:
    step = _rk4_step(model)
    # Steps never straddle an arc boundary of a profile.
    grid = [0.0]
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        if b > a:
            n = max(int(np.ceil((b - a) / time_step - 1e-9)), 1)
            grid.extend(np.linspace(a, b, n + 1)[1:])
    time = np.asarray(grid)
    states = np.empty((model.nx, time.size))
    inputs = np.empty((model.nu, time.size))
    states[:, 0] = x0
    x = x0
    for k in range(time.size - 1):
        h = time[k + 1] - time[k]
        u = np.asarray(law(time[k], x), dtype=float).ravel()
        inputs[:, k] = u
        x = np.asarray(step(x, u, p, h), dtype=float).ravel()
        states[:, k + 1] = x
    inputs[:, -1] = np.asarray(law(time[-1], x), dtype=float).ravel()
    return Trajectory(model, time, states, inputs, p)
