"""The sway estimator: an extended Kalman filter on ``(phi, phi', 1/l)``, vectorised over
lanes.

The filter runs on the nonlinear pendulum ``phi'' = -(1/l) (g sin(phi) + a cos(phi))`` driven
by the *known* trolley acceleration ``a`` (the cycle's mean, from the trolley encoder's speeds
``(v_{k+1} - v_k) / TS``). Its third state is the inverse rope length ``theta = 1 / l`` (a slow
random walk): the sway's frequency ``sqrt(g theta)`` is what the filter fits to the measured
sway, so a wrong rope length is learned during the move. The gust is not modelled; it is
the process noise on ``phi''``.

The sensor sees ``phi`` delayed by ``d`` cycles, with noise: the filter's state lives ``d``
cycles in the past, where the measurements belong, and the current estimate is its
prediction over the last ``d`` cycles with the accelerations already known (the standard
treatment of a known measurement delay).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from crane_ocp.errors import require_integer, require_nonnegative, require_positive

__all__ = ["SwayEstimator", "predict_sway"]

#: Smallest measurement standard deviation the filter assumes (rad): keeps it well posed on
#: noiseless runs.
NOISE_FLOOR = 1e-7


def predict_sway(state: np.ndarray, acceleration: np.ndarray, gravity: float,
                 sample_time: float) -> np.ndarray:
    """One cycle of the filter's model (two RK4 steps), ``state`` of shape ``(lanes, 3)``:
    ``(phi rad, phi' rad/s, theta = 1/l 1/m)``.

    Parameters
    ----------
    state : numpy.ndarray
        Shape (lanes, 3).
    acceleration : numpy.ndarray
        Trolley acceleration over the cycle (m/s^2), shape (lanes,).
    gravity, sample_time : float
        g (m/s^2), TS (s).

    Returns
    -------
    numpy.ndarray
        The state one cycle later.
    """
    phi, rate, theta = state[:, 0], state[:, 1], state[:, 2]
    h = 0.5 * sample_time

    def accel(angle: np.ndarray) -> np.ndarray:
        return -theta * (gravity * np.sin(angle) + acceleration * np.cos(angle))

    for _ in range(2):
        k1p, k1r = rate, accel(phi)
        k2p, k2r = rate + 0.5 * h * k1r, accel(phi + 0.5 * h * k1p)
        k3p, k3r = rate + 0.5 * h * k2r, accel(phi + 0.5 * h * k2p)
        k4p, k4r = rate + h * k3r, accel(phi + h * k3p)
        phi, rate = (phi + h / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p),
                     rate + h / 6.0 * (k1r + 2 * k2r + 2 * k3r + k4r))
    return np.stack([phi, rate, theta], axis=1)


class SwayEstimator:
    """Extended Kalman filter on ``(phi, phi', 1/l)`` with a measurement delay (see the
    module docstring), for ``lanes`` independent runs.

    Parameters
    ----------
    lanes : int
        Independent runs filtered at once.
    rope_length : float
        The design rope length (m): the filter's first guess.
    rope_error : float
        Relative uncertainty of that guess (sets the first covariance of ``1/l``).
    noise : float
        Standard deviation of the sway sensor (rad).
    delay : int
        Measurement delay (PLC cycles).
    sample_time : float
        TS (s).
    gravity : float
        g (m/s^2).
    disturbance : float
        Standard deviation of the unmodelled horizontal acceleration on the load (m/s^2),
        e.g. the gust's size: the process noise on ``phi''``.
    """

    def __init__(self, lanes: int, *, rope_length: float, rope_error: float, noise: float,
                 delay: int, sample_time: float, gravity: float,
                 disturbance: float = 0.0) -> None:
        lanes = require_integer("lanes", lanes, minimum=1)
        self.rope_length = require_positive("rope_length", rope_length)
        self.delay = require_integer("delay", delay, minimum=0)
        self.sample_time = require_positive("sample_time", sample_time)
        self.gravity = require_positive("gravity", gravity)
        noise = max(require_nonnegative("noise", noise), NOISE_FLOOR)
        disturbance = max(require_nonnegative("disturbance", disturbance), 2e-3)
        rope_error = max(require_nonnegative("rope_error", rope_error), 0.01)
        theta = 1.0 / self.rope_length
        self.state = np.zeros((lanes, 3))
        self.state[:, 2] = theta
        self.covariance = np.zeros((lanes, 3, 3))
        self.covariance[:, 0, 0] = noise**2
        self.covariance[:, 1, 1] = (noise * math.sqrt(gravity * theta)) ** 2
        self.covariance[:, 2, 2] = (rope_error * theta) ** 2
        self.measurement_variance = noise**2
        ts = self.sample_time
        rate = (disturbance * theta) ** 2 * ts  # white-noise phi'' of the disturbance's size
        self.process = np.diag([rate * ts**2 / 3.0, rate, (1e-5 * theta) ** 2])
        self.process[0, 1] = self.process[1, 0] = rate * ts / 2.0
        #: Accelerations of the cycles between the filter's time and now (m/s^2).
        self.recent: deque[np.ndarray] = deque()
        self.last_acceleration: np.ndarray | None = None

    def step(self, measurement: np.ndarray,
             acceleration: np.ndarray | None) -> np.ndarray:
        """One PLC cycle: take the acceleration of the cycle just ended and this cycle's
        (delayed) sway measurement; return the current estimate.

        Parameters
        ----------
        measurement : numpy.ndarray
            Measured sway (rad) of each lane, ``delay`` cycles old, shape (lanes,).
        acceleration : numpy.ndarray or None
            Mean trolley acceleration (m/s^2) of the cycle that just ended; ``None`` on the
            first cycle.

        Returns
        -------
        numpy.ndarray
            Shape (lanes, 3): ``phi`` (rad), ``phi'`` (rad/s), ``1/l`` (1/m) now.
        """
        if acceleration is not None:
            self.recent.append(np.asarray(acceleration, float))
        if len(self.recent) > self.delay:
            self._predict(self.recent.popleft())
        self._update(np.asarray(measurement, float))
        current = self.state
        for a in self.recent:
            current = predict_sway(current, a, self.gravity, self.sample_time)
        return current

    def rope_length_estimate(self, current: np.ndarray) -> np.ndarray:
        """``1 / theta`` (m), kept within a factor 2 of the design rope length.

        Parameters
        ----------
        current : numpy.ndarray
            An estimate from :meth:`step`.

        Returns
        -------
        numpy.ndarray
        """
        theta = np.clip(current[:, 2], 0.5 / self.rope_length, 2.0 / self.rope_length)
        return 1.0 / theta

    def _predict(self, acceleration: np.ndarray) -> None:
        g, ts = self.gravity, self.sample_time
        phi, theta = self.state[:, 0], self.state[:, 2]
        lanes = phi.size
        jacobian = np.zeros((lanes, 3, 3))
        jacobian[:, 0, 1] = 1.0
        jacobian[:, 1, 0] = -theta * (g * np.cos(phi) - acceleration * np.sin(phi))
        jacobian[:, 1, 2] = -(g * np.sin(phi) + acceleration * np.cos(phi))
        step = np.eye(3)[None] + jacobian * ts + jacobian @ jacobian * (ts**2 / 2.0)
        self.state = predict_sway(self.state, acceleration, g, ts)
        self.covariance = step @ self.covariance @ step.transpose(0, 2, 1) + self.process

    def _update(self, measurement: np.ndarray) -> None:
        p = self.covariance
        innovation_variance = p[:, 0, 0] + self.measurement_variance
        gain = p[:, :, 0] / innovation_variance[:, None]
        self.state = self.state + gain * (measurement - self.state[:, 0])[:, None]
        self.covariance = p - gain[:, :, None] * p[:, 0, None, :]
