"""Pendulum helpers shared by the ready-made problems (SI units).

The period of the load, the unshaped move's time (a lower bound of every sway-free transfer), a
duration guess for the grid, a solution's input as merged constant arcs, and the end of a move
on a model with a varying rope. One public place, so that no problem module reaches into
another's private names.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from crane_ocp.baselines import merge_arcs
from crane_ocp.errors import require_integer
from crane_ocp.models import Model
from crane_ocp.problem import require_resolution, sized_intervals
from crane_ocp.simulate import PiecewiseConstant, simulate
from crane_ocp.solution import Solution

__all__ = ["GridSizing", "pendulum_period", "unshaped_time", "time_guess", "input_profile",
           "hoisting_end", "hoist_profile", "propagate_arcs"]


class GridSizing:
    """Grid sizing, written once for every spec whose grid must resolve a pendulum.

    A spec provides :meth:`resolution_span`, the shortest possible duration of its move and
    the shortest period to resolve (s); :meth:`sized_intervals` and :meth:`require_resolution`
    apply the one rule of :func:`crane_ocp.problem.require_resolution` to it.
    """

    #: N of the family when the resolution rule asks for fewer.
    default_intervals = 150

    def resolution_span(self) -> tuple[float, float]:
        """``(shortest duration of the move, shortest period to resolve)`` (s)."""
        raise NotImplementedError

    def sized_intervals(self, default: int | None = None) -> int:
        """N for this move when none is given (:func:`~crane_ocp.problem.sized_intervals`).

        Parameters
        ----------
        default : int, optional
            N when the resolution rule asks for fewer (default :attr:`default_intervals`).
        """
        return sized_intervals(*self.resolution_span(),
                               self.default_intervals if default is None else default)

    def require_resolution(self, intervals: int) -> int:
        """Check that ``intervals`` resolve the pendulum over the shortest move; returns
        ``intervals``.

        Parameters
        ----------
        intervals : int
            Control intervals N of the grid.
        """
        require_integer("intervals", intervals, minimum=2)
        return require_resolution(intervals, *self.resolution_span())


def pendulum_period(rope_length: float, gravity: float) -> float:
    """Period ``2 pi sqrt(l / g)`` (s) of the linear pendulum.

    Parameters
    ----------
    rope_length : float
        l (m).
    gravity : float
        g (m/s^2).
    """
    return 2.0 * math.pi * math.sqrt(rope_length / gravity)


def unshaped_time(distance: float, max_speed: float, max_acceleration: float) -> float:
    """Rest-to-rest minimum time (s) of the trolley alone, sway ignored: a lower bound of the
    duration of every transfer with these limits.

    Parameters
    ----------
    distance : float
        D (m).
    max_speed : float
        vmax (m/s).
    max_acceleration : float
        a_max (m/s^2).
    """
    if distance * max_acceleration >= max_speed**2:
        return distance / max_speed + max_speed / max_acceleration
    return 2.0 * math.sqrt(distance / max_acceleration)


def time_guess(distance: float, rope_length: float, max_speed: float,
               max_acceleration: float, gravity: float) -> float:
    """A feasible-looking duration (s): the unshaped move plus half a period.

    Parameters
    ----------
    distance, rope_length, max_speed, max_acceleration, gravity : float
        D (m), l (m), vmax (m/s), a_max (m/s^2), g (m/s^2).
    """
    return (unshaped_time(distance, max_speed, max_acceleration)
            + 0.5 * pendulum_period(rope_length, gravity))


def input_profile(solution: Solution, rows: int = 1) -> PiecewiseConstant:
    """The first ``rows`` inputs of a solution as merged constant arcs (durations clipped at 0).

    Parameters
    ----------
    solution : Solution
        A grid or refined solution with piecewise-constant inputs.
    rows : int
        How many inputs, from the first.
    """
    profile = PiecewiseConstant(np.maximum(solution.interval_durations, 0.0),
                                solution.inputs[:rows])
    return merge_arcs(profile, tolerance=1e-9)


def hoisting_end(model: Model, profile: PiecewiseConstant, x0: np.ndarray,
                 gravity: float) -> tuple[np.ndarray, float]:
    """Final state of ``profile`` from ``x0`` on a hoisting pendulum model (CVODES) and its
    residual amplitude ``sqrt(phi^2 + (phi'/w)^2)`` (rad), ``w = sqrt(g / l)`` at the end.

    Parameters
    ----------
    model : Model
        A model with the states ``rope_length``, ``sway_angle`` and ``sway_rate``.
    profile : PiecewiseConstant
        Its inputs.
    x0 : numpy.ndarray
        Initial state.
    gravity : float
        g (m/s^2).
    """
    p = model.parameter_values(gravity=gravity)
    final = simulate(model, profile, x0, p, points_per_arc=2).final_state
    omega = math.sqrt(gravity / final[model.state_index("rope_length")])
    sway = float(np.hypot(final[model.state_index("sway_angle")],
                          final[model.state_index("sway_rate")] / omega))
    return final, sway


def hoist_profile(change: float, speed: float, acceleration: float) -> PiecewiseConstant:
    """The time-optimal (trapezoidal, or triangular when the speed limit is not reached) rope
    acceleration (m/s^2) for a signed rope change (m), from rest to rest.

    Parameters
    ----------
    change : float
        Final minus initial rope length (m); 0 gives a single empty arc.
    speed, acceleration : float
        Hoist speed (m/s) and acceleration (m/s^2) limits, > 0.
    """
    if change == 0.0:
        return PiecewiseConstant([0.0], [0.0])
    sign = math.copysign(1.0, change)
    peak = min(speed, math.sqrt(abs(change) * acceleration))
    ramp = peak / acceleration
    cruise = max(abs(change) - peak * ramp, 0.0) / peak
    return merge_arcs(PiecewiseConstant([ramp, cruise, ramp],
                                        [sign * acceleration, 0.0, -sign * acceleration]))


def propagate_arcs(advance: Callable[[np.ndarray, float, float], np.ndarray],
                   profile: PiecewiseConstant, initial_state: np.ndarray,
                   times: Any = None) -> np.ndarray:
    """A closed-form propagation along ``profile``'s arcs (one input row, 0 after its end).

    Parameters
    ----------
    advance : callable
        ``advance(state, level, h)``: the state ``h`` s after ``state`` under the constant
        input ``level``, exact on one arc.
    profile : PiecewiseConstant
        The input.
    initial_state : numpy.ndarray
        The state at time 0.
    times : array_like, optional
        Times (s) of the returned states; default only the end.

    Returns
    -------
    numpy.ndarray
        The state at the end, or one column per time.
    """
    edges, levels = profile.boundaries, profile.values[0]
    starts = [initial_state]
    for h, level in zip(profile.durations, levels, strict=True):
        starts.append(advance(starts[-1], float(level), float(h)))
    if times is None:
        return starts[-1]
    samples = np.asarray(times, dtype=float).ravel()
    out = np.empty((initial_state.size, samples.size))
    for i, t in enumerate(samples):
        if t >= edges[-1]:
            out[:, i] = advance(starts[-1], 0.0, float(t - edges[-1]))
        else:
            k = int(np.clip(np.searchsorted(edges, t, side="right") - 1, 0, levels.size - 1))
            out[:, i] = advance(starts[k], float(levels[k]), float(t - edges[k]))
    return out
