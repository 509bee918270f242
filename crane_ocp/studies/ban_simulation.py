"""Fig. 3 and Fig. 4 of Ban et al. (2005): the 3D crane with raw and with limited voltages.

Section 4 of the paper integrates (16) by Runge-Kutta once with raw motor voltages (Fig. 3:
trolley and girder travel, the rope lengthens, the swing amplitude falls as the rope gets
longer) and once with the voltages limited by (33)-(35) (Fig. 4: trolley, girder and rope
length converge, the swing keeps a constant amplitude). The paper gives neither the voltages
nor the parameters; :func:`simulate_ban` uses the scenario below, chosen to show both
behaviours, and measures the paper's claims instead of reading them off a plot.

Scenario (defaults)
-------------------
*Initial state*: the crane is cruising when the simulation starts, trolley at 0.6 m/s, girder
at 0.4 m/s, rope paying out at 0.2 m/s from 10 m (the steady state of 2 V on each drive with
the default parameters of :func:`~crane_ocp.models.overhead_crane`), the load hanging plumb and
moving with the trolley. It cannot start from rest: the limiter never starts a crane at rest
(:mod:`crane_ocp.lyapunov`).

*Raw voltages* (the same in both runs, :func:`default_raw_voltages`), on every drive:
3 V for 4 s (speed up), -1 V for 1.5 s (an operator's brake pulse), then 3 V again for the rest
of the run (resume). Without the limiter the crane speeds up, slows, resumes and ends
travelling at 0.9, 0.6 and 0.3 m/s: nothing converges. With it the speed-up is refused
(``u = x_v/(rK)`` holds the speed, ``V' = 0``), the brake pulse is passed until each motor
reaches zero speed, and from then on every motor gets 0 V: positions and rope length stop.

The limiter's voltage is held over each RK4 step ``h``; ``limiter="interval"`` (default) and
``"pointwise"`` are the two limiters of :mod:`crane_ocp.lyapunov` (``sample_time=h`` or
``None``). The pointwise one lets the crane creep at a speed of order ``rK|u| h / tau``
instead of stopping.

Both runs are repeated on :func:`~crane_ocp.models.spherical_crane` (no small-angle
assumption) with the same voltages (the limited voltage is a function of the motor speeds
only, and the drives are identical in both models).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_ocp.errors import InvalidParameterError, require_choice, require_finite, require_positive
from crane_ocp.lyapunov import (
    LyapunovSamples,
    evaluate_lyapunov,
    lyapunov_limiter,
    shortest_time_constant,
    swing_angle,
)
from crane_ocp.models import Model, overhead_crane, spherical_crane
from crane_ocp.simulate import PiecewiseConstant, Trajectory, simulate

__all__ = ["BanRun", "BanSimulation", "default_raw_voltages", "simulate_ban", "swing_angle",
           "DEFAULT_INITIAL_SPEEDS"]

#: Trolley, girder and rope speed (m/s) at the start of the default scenario.
DEFAULT_INITIAL_SPEEDS: tuple[float, float, float] = (0.6, 0.4, 0.2)

_SPEED_STATES = ("trolley_speed", "girder_speed", "rope_speed")
_POSITION_STATES = ("trolley_position", "girder_position", "rope_length")


def default_raw_voltages() -> PiecewiseConstant:
    """Raw voltages of the default scenario (V): 3 V for 4 s, -1 V for 1.5 s, then 3 V.

    Rows trolley, girder, hoist; the last level is held for the rest of a longer run.
    """
    level = [3.0, -1.0, 3.0]
    return PiecewiseConstant([4.0, 1.5, 1.0], [level, level, level])


@dataclass(frozen=True, eq=False)
class BanRun:
    """One simulated run (raw or limited voltages, one model) and its check figures.

    Attributes
    ----------
    label : str
        For people, e.g. ``"constrained (Fig. 4), overhead_crane"``.
    constrained : bool
        True when the voltages were limited by (33)-(35).
    trajectory : Trajectory
        RK4 samples; ``trajectory.inputs`` are the voltages actually applied (V).
    lyapunov : LyapunovSamples
        ``V`` (28), ``V'`` (29) and ``x_v x_v'`` (30)-(32) at the samples.
    swing : numpy.ndarray, shape (nt,)
        Total swing angle (rad), :func:`swing_angle`.
    """

    label: str
    constrained: bool
    trajectory: Trajectory
    lyapunov: LyapunovSamples
    swing: np.ndarray

    @property
    def time(self) -> np.ndarray:
        """Sample times (s)."""
        return self.trajectory.time

    def _at(self, index: int, names: tuple[str, ...]) -> np.ndarray:
        return np.array([self.trajectory.state(n)[index] for n in names])

    @property
    def final_speeds(self) -> np.ndarray:
        """Trolley, girder and rope speed at the end (m/s), shape (3,)."""
        return self._at(-1, _SPEED_STATES)

    @property
    def final_positions(self) -> np.ndarray:
        """Trolley position, girder position and rope length at the end (m), shape (3,)."""
        return self._at(-1, _POSITION_STATES)

    @property
    def max_final_speed(self) -> float:
        """``max |final speed|`` over the three drives (m/s)."""
        return float(np.max(np.abs(self.final_speeds)))

    @property
    def _tail(self) -> int:
        """Index of the first sample of the last quarter of the run."""
        time = self.time
        return int(np.searchsorted(time, time[-1] - 0.25 * (time[-1] - time[0])))

    @property
    def tail_travel(self) -> float:
        """Largest distance (m) a drive covers in the last quarter of the run."""
        return float(np.max(np.abs(self.final_positions - self._at(self._tail, _POSITION_STATES))))

    @property
    def max_lyapunov_increase(self) -> float:
        """Largest increase of ``V`` between consecutive samples (m^2/s^2)."""
        return self.lyapunov.max_increase

    @property
    def relative_lyapunov_increase(self) -> float:
        """:attr:`max_lyapunov_increase` over ``max V``."""
        return self.lyapunov.relative_max_increase

    @property
    def max_motor_constraint(self) -> float:
        """Largest sampled ``x_v x_v'`` (m^2/s^3) over the three drives."""
        return self.lyapunov.max_motor_constraint

    @property
    def max_swing(self) -> float:
        """Largest total swing angle (rad)."""
        return float(np.max(self.swing))

    @property
    def final_swing_amplitude(self) -> float:
        """Largest total swing angle (rad) in the last quarter of the run."""
        return float(np.max(self.swing[self._tail:]))

    def converged(self, speed_tolerance: float = 1e-6) -> bool:
        """True when every final drive speed is at most ``speed_tolerance`` (m/s).

        Parameters
        ----------
        speed_tolerance : float
            Largest admissible final drive speed (m/s).
        """
        return self.max_final_speed <= require_positive("speed_tolerance", speed_tolerance)

    def checks(self) -> dict[str, Any]:
        """The check figures as plain numbers (SI units, angles also in degrees)."""
        return {
            "label": self.label,
            "model": self.trajectory.model.name,
            "final_speeds_m_per_s": dict(zip(("trolley", "girder", "rope"),
                                             map(float, self.final_speeds), strict=True)),
            "final_positions_m": dict(zip(("trolley", "girder", "rope_length"),
                                          map(float, self.final_positions), strict=True)),
            "max_final_speed_m_per_s": self.max_final_speed,
            "tail_travel_m": self.tail_travel,
            "max_lyapunov_increase_m2_per_s2": self.max_lyapunov_increase,
            "relative_lyapunov_increase": self.relative_lyapunov_increase,
            "max_motor_constraint_m2_per_s3": self.max_motor_constraint,
            "max_swing_rad": self.max_swing,
            "max_swing_deg": math.degrees(self.max_swing),
            "final_swing_amplitude_deg": math.degrees(self.final_swing_amplitude),
        }


@dataclass(frozen=True, eq=False)
class BanSimulation:
    """Fig. 3 (raw voltages) and Fig. 4 (limited voltages), on both crane models.

    Attributes
    ----------
    raw_voltages : PiecewiseConstant
        Raw trolley, girder and hoist voltages (V).
    initial_state : numpy.ndarray, shape (10,)
        Initial state of :func:`~crane_ocp.models.overhead_crane`.
    parameters : numpy.ndarray, shape (10,)
        Parameter vector (shared by both models).
    duration, time_step : float
        Length of the run and RK4 step = hold period of the limiter (s).
    limiter : str
        ``"interval"`` or ``"pointwise"`` (see the module docstring).
    unconstrained, constrained : BanRun
        Runs of (16), :func:`~crane_ocp.models.overhead_crane`.
    spherical_unconstrained, spherical_constrained : BanRun
        The same voltages on :func:`~crane_ocp.models.spherical_crane`.
    speed_tolerance : float
        Final speed (m/s) below which a run counts as converged.
    lyapunov_tolerance : float
        Relative increase of ``V`` between samples tolerated as round-off.
    """

    raw_voltages: PiecewiseConstant
    initial_state: np.ndarray
    parameters: np.ndarray
    duration: float
    time_step: float
    limiter: str
    unconstrained: BanRun
    constrained: BanRun
    spherical_unconstrained: BanRun
    spherical_constrained: BanRun
    speed_tolerance: float = 1e-6
    lyapunov_tolerance: float = 1e-9

    def run(self, constrained: bool, spherical: bool = False) -> BanRun:
        """The run with (``constrained=True``) or without the limiter, on either model.

        Parameters
        ----------
        constrained : bool
            The run with the Lyapunov limiter (Fig. 4) or with the raw voltages (Fig. 3).
        spherical : bool
            The re-simulation on :func:`~crane_ocp.models.spherical_crane` instead of (16).
        """
        if spherical:
            return self.spherical_constrained if constrained else self.spherical_unconstrained
        return self.constrained if constrained else self.unconstrained

    @property
    def claims(self) -> dict[str, bool]:
        """The paper's claims, checked: each entry True when the simulation bears it out.

        ``constrained_converges``: final speeds <= ``speed_tolerance``;
        ``constrained_lyapunov_non_increasing``: ``V`` never rises by more than
        ``lyapunov_tolerance`` times ``max V`` between samples;
        ``unconstrained_does_not_converge``: some final speed > ``speed_tolerance``.
        """
        return {
            "constrained_converges": self.constrained.converged(self.speed_tolerance),
            "constrained_lyapunov_non_increasing": (
                self.constrained.relative_lyapunov_increase <= self.lyapunov_tolerance
            ),
            "unconstrained_does_not_converge": not self.unconstrained.converged(
                self.speed_tolerance
            ),
        }

    def model_difference(self, constrained: bool) -> dict[str, float]:
        """Small-angle model (16) against the spherical model, same voltages.

        Parameters
        ----------
        constrained : bool
            Compare the limited runs (Fig. 4) or the raw ones (Fig. 3).

        Returns
        -------
        dict
            ``load_position_m``: largest horizontal distance between the two load positions;
            ``swing_rad``: largest difference of the total swing angles;
            ``voltage_V``: largest difference of the applied voltages (0: same drives).
        """
        small, exact = self.run(constrained), self.run(constrained, spherical=True)
        dx = small.trajectory.state("load_x") - exact.trajectory.expression("load_x")
        dy = small.trajectory.state("load_y") - exact.trajectory.expression("load_y")
        return {
            "load_position_m": float(np.max(np.hypot(dx, dy))),
            "swing_rad": float(np.max(np.abs(small.swing - exact.swing))),
            "voltage_V": float(np.max(np.abs(small.trajectory.inputs
                                             - exact.trajectory.inputs))),
        }

    def summary(self, constrained: bool) -> dict[str, Any]:
        """JSON-ready report of one run, its spherical re-simulation and the claims.

        Parameters
        ----------
        constrained : bool
            Report the limited run (Fig. 4) or the raw one (Fig. 3).
        """
        chosen = self.run(constrained)
        exact = self.run(constrained, spherical=True)
        difference = self.model_difference(constrained)
        return {
            "run": "constrained" if constrained else "unconstrained",
            "figure": "Fig. 4" if constrained else "Fig. 3",
            "limiter": self.limiter if constrained else None,
            "duration_s": self.duration,
            "time_step_s": self.time_step,
            **chosen.checks(),
            "converged": chosen.converged(self.speed_tolerance),
            "speed_tolerance_m_per_s": self.speed_tolerance,
            "spherical_max_swing_deg": math.degrees(exact.max_swing),
            "spherical_final_speeds_m_per_s": list(map(float, exact.final_speeds)),
            "model_difference_load_position_m": difference["load_position_m"],
            "model_difference_swing_deg": math.degrees(difference["swing_rad"]),
            "claims": self.claims,
        }


def _initial_states(initial_rope_length: float, initial_speeds: Sequence[float]
                    ) -> tuple[np.ndarray, np.ndarray]:
    length = require_positive("initial_rope_length", initial_rope_length)
    if len(speeds := list(initial_speeds)) != 3:
        raise InvalidParameterError(
            "initial_speeds", "must be 3 speeds (trolley, girder, rope) in m/s", initial_speeds)
    vx, vy, vl = (require_finite(f"initial_speeds[{i}]", v) for i, v in enumerate(speeds))
    small = np.array([0.0, vx, 0.0, vy, length, vl, 0.0, vx, 0.0, vy])
    exact = np.array([0.0, vx, 0.0, vy, length, vl, 0.0, 0.0, 0.0, 0.0])
    return small, exact


def _run(model: Model, control: Any, x0: np.ndarray, p: np.ndarray, duration: float,
         step: float, label: str, constrained: bool, weights: tuple[float, ...]) -> BanRun:
    trajectory = simulate(model, control, x0, p, duration=duration, method="rk4", time_step=step)
    length = trajectory.state("rope_length")
    if not np.all(np.isfinite(trajectory.states)) or np.any(length <= 0):
        bad = int(np.argmax(~np.isfinite(length) | (length <= 0)))
        raise InvalidParameterError(
            "raw_voltages",
            f"shorten the rope to <= 0 m (at t = {trajectory.time[bad]:.3g} s on {model.name}); "
            "use a smaller hoist voltage, a longer initial_rope_length or a shorter duration",
            "hoist voltage")
    swing = swing_angle(trajectory)
    for array in (trajectory.time, trajectory.states, trajectory.inputs, trajectory.parameters,
                  swing):
        array.setflags(write=False)
    return BanRun(f"{label}, {model.name}", constrained, trajectory,
                  evaluate_lyapunov(trajectory, *weights), swing)


def simulate_ban(
    *,
    duration: float = 30.0,
    time_step: float = 0.01,
    initial_rope_length: float = 10.0,
    initial_speeds: Sequence[float] = DEFAULT_INITIAL_SPEEDS,
    raw_voltages: PiecewiseConstant | None = None,
    parameters: Mapping[str, float] | None = None,
    limiter: str = "interval",
    weights: Sequence[float] = (1.0, 1.0, 1.0),
    speed_tolerance: float = 1e-6,
    lyapunov_tolerance: float = 1e-9,
) -> BanSimulation:
    """Simulate Fig. 3 and Fig. 4 of Ban et al. (2005) and measure the paper's claims.

    Parameters
    ----------
    duration : float
        Length of each run (s).
    time_step : float
        RK4 step and hold period of the limited voltage (s); rounded down so that a whole
        number of steps fills ``duration``.
    initial_rope_length : float
        Rope length at t = 0 (m), > 0.
    initial_speeds : sequence of 3 floats
        Trolley, girder and rope speed at t = 0 (m/s); the load hangs plumb, moving with the
        trolley and girder.
    raw_voltages : PiecewiseConstant, optional
        Raw trolley, girder and hoist voltages (V), 3 rows; default
        :func:`default_raw_voltages`. The last level is held to the end of the run.
    parameters : mapping, optional
        Overrides of the :func:`~crane_ocp.models.overhead_crane` parameters by name
        (radius in m, gain in rad/(s V), time constant in s, gravity in m/s^2; each > 0).
    limiter : {"interval", "pointwise"}
        How (33)-(35) are applied to the held voltage (module docstring).
    weights : sequence of 3 floats
        ``a, b, c`` of ``V`` (28), > 0.
    speed_tolerance : float
        Final speed (m/s) below which a run counts as converged.
    lyapunov_tolerance : float
        Relative rise of ``V`` between samples accepted as round-off.
    """
    total = require_positive("duration", duration)
    requested = require_positive("time_step", time_step)
    if requested > total:
        raise InvalidParameterError("time_step", f"must be <= duration = {total:g} s", time_step)
    steps = math.ceil(total / requested - 1e-9)
    step = total / steps
    require_choice("limiter", limiter, ("interval", "pointwise"))
    if len(tuple(weights)) != 3:
        raise InvalidParameterError("weights", "must be 3 numbers (a, b, c of eq. (28))", weights)
    checked = tuple(require_positive(name, w) for name, w in
                    zip(("trolley_weight", "girder_weight", "hoist_weight"), weights, strict=True))
    tolerance = require_positive("speed_tolerance", speed_tolerance)
    v_tolerance = require_positive("lyapunov_tolerance", lyapunov_tolerance)
    raw = default_raw_voltages() if raw_voltages is None else raw_voltages
    if not isinstance(raw, PiecewiseConstant) or raw.n_inputs != 3:
        raise InvalidParameterError(
            "raw_voltages", "must be a PiecewiseConstant with 3 rows (trolley, girder, hoist; V)",
            type(raw).__name__)
    small_model, exact_model = overhead_crane(), spherical_crane()
    p = small_model.parameter_values(dict(parameters or {}))
    tau = shortest_time_constant(small_model, p)
    if step > tau:
        raise InvalidParameterError(
            "time_step", f"must be <= {tau:g} s, the shortest motor time constant: RK4 with "
            f"longer steps misses the drives' dynamics (and is unstable beyond 2.8 tau)",
            time_step)
    x_small, x_exact = _initial_states(initial_rope_length, initial_speeds)
    sample_time = step if limiter == "interval" else None
    runs = {}
    for key, model, x0 in (("", small_model, x_small), ("spherical_", exact_model, x_exact)):
        law = lyapunov_limiter(model, raw, p, sample_time=sample_time)
        runs[key + "unconstrained"] = _run(model, raw, x0, p, total, step,
                                           "unconstrained (Fig. 3)", False, checked)
        runs[key + "constrained"] = _run(model, law, x0, p, total, step,
                                         f"constrained (Fig. 4, {limiter} limiter)", True, checked)
    for array in (x_small, p):
        array.setflags(write=False)
    return BanSimulation(
        raw_voltages=raw, initial_state=x_small, parameters=p, duration=total, time_step=step,
        limiter=limiter, speed_tolerance=tolerance, lyapunov_tolerance=v_tolerance, **runs)
