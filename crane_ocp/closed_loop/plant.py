"""The plant of the closed loop: the nonlinear pendulum behind a lagged drive, PLC sampling,
a wind gust, and a sway sensor with noise and a delay.

Everything is vectorised over *lanes* (one lane is one sample run by one controller). The
simulator advances in steps of ``h = TS / SUBSTEPS``; on each step

* the drive's speed loop ``v' = (v_ref - v) / tau`` (``v_ref`` held for the PLC cycle) is
  solved exactly for the speed at the step's end, and the trolley acceleration ``a`` the load
  feels is that step's mean, ``(v(t + h) - v(t)) / h``, held on the step (``tau = 0``: an
  ideal drive that ramps the speed linearly to ``v_ref`` over the cycle);
* the gust ``w`` (horizontal force per unit load mass, m/s^2,
  :func:`~crane_ocp.models.drive.gust_profile`) is taken at the step's midpoint and held;
* the load follows the nonlinear pendulum ``l phi'' = -g sin(phi) - a cos(phi) + w cos(phi)``
  (one classical RK4 step of ``h``; with ``a`` and ``w`` held, its error is ~1e-13 rad).

So the plant *is* piecewise constant in ``a`` and ``w`` on the steps, which is what the
exported file says (:data:`EQUATIONS`), and anyone can replay it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_ocp.models.drive import gust_profile

__all__ = ["SUBSTEPS", "EQUATIONS", "PlantLanes", "drive_step", "pendulum_step",
           "speed_reference_for"]

#: Simulator steps per PLC cycle (the robustness study's RK4 steps per cycle).
SUBSTEPS = 4

#: The plant in words, written beside an exported run.
EQUATIONS = (
    "Nonlinear pendulum on a trolley: l phi'' = -g sin(phi) - a cos(phi) + w cos(phi), with "
    "phi the rope angle from the vertical (rad; the load's horizontal position is "
    "x + l sin(phi)), "
    "a the trolley acceleration (m/s^2, column trolley_acceleration_m_s2) and w the horizontal "
    "gust force per unit load mass (m/s^2, column gust_m_s2). a and w are held constant from "
    "a row to the next; trolley position and speed follow x' = v, v' = a. The drive behind "
    "it is a first-order speed loop v' = (v_ref - v) / tau with the speed reference held per "
    "PLC cycle; a is the exact mean of that loop's acceleration over each row's step.")


@dataclass
class PlantLanes:
    """The true state and parameters of every lane (arrays of shape ``(lanes,)``).

    Attributes
    ----------
    position, speed, sway_angle, sway_rate : numpy.ndarray
        x (m), v (m/s), phi (rad), phi' (rad/s).
    rope_length, time_constant : numpy.ndarray
        True l (m) and drive tau (s, 0 for an ideal drive).
    gust, gust_start, gust_duration : numpy.ndarray
        Peak (m/s^2), start (s) and duration (s) of the raised-cosine gust.
    gravity : float
        g (m/s^2).
    """

    position: np.ndarray
    speed: np.ndarray
    sway_angle: np.ndarray
    sway_rate: np.ndarray
    rope_length: np.ndarray
    time_constant: np.ndarray
    gust: np.ndarray
    gust_start: np.ndarray
    gust_duration: np.ndarray
    gravity: float

    @classmethod
    def at_rest(cls, rope_length: np.ndarray, time_constant: np.ndarray, gust: np.ndarray,
                gust_start: np.ndarray, gust_duration: np.ndarray,
                gravity: float) -> PlantLanes:
        """Every lane at rest at position 0, sway 0.

        Parameters
        ----------
        rope_length, time_constant, gust, gust_start, gust_duration : numpy.ndarray
            Per lane, see the attributes.
        gravity : float
            g (m/s^2).

        Returns
        -------
        PlantLanes
        """
        zeros = np.zeros(np.shape(rope_length))
        return cls(zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy(),
                   np.asarray(rope_length, float), np.asarray(time_constant, float),
                   np.asarray(gust, float), np.asarray(gust_start, float),
                   np.broadcast_to(np.asarray(gust_duration, float), zeros.shape).copy(),
                   float(gravity))

    def gust_at(self, time: float) -> np.ndarray:
        """The gust (m/s^2) of every lane at ``time`` (s).

        Parameters
        ----------
        time : float

        Returns
        -------
        numpy.ndarray
        """
        return np.asarray(gust_profile(time, self.gust, self.gust_start, self.gust_duration))

    def load_position(self) -> np.ndarray:
        """The load's horizontal position ``x + l sin(phi)`` (m)."""
        return self.position + self.rope_length * np.sin(self.sway_angle)


def drive_step(speed: np.ndarray, reference: np.ndarray, cycle_start_speed: np.ndarray,
               time_constant: np.ndarray, step: float, sample_time: float) -> np.ndarray:
    """The speed (m/s) at the end of one simulator step of the drive.

    Parameters
    ----------
    speed : numpy.ndarray
        Speed at the step's start (m/s).
    reference : numpy.ndarray
        Held speed reference of the cycle (m/s).
    cycle_start_speed : numpy.ndarray
        Speed at the cycle's start (m/s), for the ideal drive's ramp.
    time_constant : numpy.ndarray
        True tau (s); 0: ideal drive (the speed ramps linearly to the reference over the
        cycle).
    step, sample_time : float
        h (s), TS (s).

    Returns
    -------
    numpy.ndarray
    """
    lagged = time_constant > 0.0
    decay = np.exp(-step / np.where(lagged, time_constant, 1.0))
    ramp = speed + (reference - cycle_start_speed) * (step / sample_time)
    return np.where(lagged, reference + (speed - reference) * decay, ramp)


def pendulum_step(sway_angle: np.ndarray, sway_rate: np.ndarray, acceleration: np.ndarray,
                  gust: np.ndarray, rope_length: np.ndarray, gravity: float,
                  step: float) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of ``l phi'' = -g sin(phi) - (a - w) cos(phi)`` with ``a`` and
    ``w`` held.

    Parameters
    ----------
    sway_angle, sway_rate : numpy.ndarray
        phi (rad), phi' (rad/s).
    acceleration, gust : numpy.ndarray
        a, w (m/s^2).
    rope_length : numpy.ndarray
        l (m).
    gravity, step : float
        g (m/s^2), h (s).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        phi and phi' after the step.
    """
    force = acceleration - gust

    def accel(phi: np.ndarray) -> np.ndarray:
        return (-gravity * np.sin(phi) - force * np.cos(phi)) / rope_length

    k1p, k1r = sway_rate, accel(sway_angle)
    k2p, k2r = sway_rate + 0.5 * step * k1r, accel(sway_angle + 0.5 * step * k1p)
    k3p, k3r = sway_rate + 0.5 * step * k2r, accel(sway_angle + 0.5 * step * k2p)
    k4p, k4r = sway_rate + step * k3r, accel(sway_angle + step * k3p)
    return (sway_angle + step / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p),
            sway_rate + step / 6.0 * (k1r + 2 * k2r + 2 * k3r + k4r))


def speed_reference_for(speed: np.ndarray, next_speed: np.ndarray, sample_time: float,
                        time_constant: float) -> np.ndarray:
    """The held reference (m/s) that takes the *nominal* drive from ``speed`` to
    ``next_speed`` in one cycle: ``(v_next - e v) / (1 - e)``, ``e = exp(-TS / tau)``
    (``v_next`` when ``tau = 0``), as :func:`crane_ocp.problems.sampling.speed_reference`.

    Parameters
    ----------
    speed, next_speed : numpy.ndarray
        Speeds (m/s) now and wanted at the cycle's end.
    sample_time, time_constant : float
        TS (s), nominal tau (s).

    Returns
    -------
    numpy.ndarray
    """
    if time_constant == 0.0:
        return np.asarray(next_speed, float).copy()
    e = math.exp(-sample_time / time_constant)
    return (next_speed - e * speed) / (1.0 - e)
