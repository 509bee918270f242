"""The closed-loop simulator: the PLC cycle loop over lanes of plant, sensor, estimator and
controller (see :mod:`crane_ocp.closed_loop.plant` and
:mod:`crane_ocp.closed_loop.controllers`).

Per PLC cycle ``k`` (time ``t_k = k TS``), for every lane at once:

1. the PLC reads the trolley encoder (position, speed: exact) and the sway sensor (the angle
   of ``d`` cycles ago plus noise);
2. tracking lanes update the estimator with the previous cycle's mean acceleration and that
   measurement; the closed-loop lanes re-plan where due (:class:`Replanner`);
3. tracking lanes send the reference trajectory's own lag-compensated speed reference (as
   an open-loop plan's) plus the LQR's correction ``-K dx`` of the estimated deviation (the
   LQR is designed on the pendulum behind the nominal drive, with the speed reference as
   its input, :func:`~crane_ocp.closed_loop.controllers.lqr_gain`), limited so that the
   nominal drive's acceleration over the cycle stays within ``+-a_max``; open-loop lanes
   send their precomputed references;
4. the plant advances :data:`~crane_ocp.closed_loop.plant.SUBSTEPS` steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crane_ocp.closed_loop.controllers import Replanner
from crane_ocp.closed_loop.estimator import SwayEstimator
from crane_ocp.closed_loop.plant import (
    SUBSTEPS,
    PlantLanes,
    drive_step,
    pendulum_step,
    speed_reference_for,
)

__all__ = ["SETTLED_POSITION", "SETTLED_SWAY", "LaneSetup", "LaneOutcome", "run_lanes",
           "EXPORT_COLUMNS"]

#: "Time" is until the load stays within this distance of the target (m) ...
SETTLED_POSITION = 0.05
#: ... and this angle of the vertical (rad).
SETTLED_SWAY = math.radians(0.05)

#: The columns of an exported run, in order.
EXPORT_COLUMNS = ("time_s", "acceleration_command_m_s2", "trolley_acceleration_m_s2",
                  "trolley_position_m", "trolley_speed_m_s", "sway_angle_rad",
                  "sway_rate_rad_s", "gust_m_s2", "measured_sway_rad",
                  "estimated_rope_length_m", "replanned")


@dataclass
class LaneSetup:
    """What every lane runs.

    Attributes
    ----------
    plant : PlantLanes
        The true plants (lanes).
    target : numpy.ndarray
        Each lane's target (m) at the start.
    open_loop : numpy.ndarray
        Held speed references (lanes, cycles) of the open-loop lanes (m/s); rows of
        tracking lanes are ignored.
    tracking : numpy.ndarray
        Indices of the tracking lanes.
    table : numpy.ndarray
        Reference states (tracking lanes, cycles + 1, 4).
    feedback : numpy.ndarray
        Bool per tracking lane: LQR feedback on.
    gain : numpy.ndarray
        LQR gain (4,).
    estimator : SwayEstimator or None
        For the tracking lanes.
    noise : numpy.ndarray
        Sensor noise (tracking lanes, cycles + 1) (rad).
    delay : int
        Sensor delay (cycles).
    sample_time, time_constant : float
        TS (s), nominal tau (s) the references compensate.
    max_speed, max_acceleration : float
        Drive limits (m/s, m/s^2) the tracking lanes' commands are clipped to.
    replanner : Replanner or None
        Re-plans the tracking lanes listed in ``replanned``.
    replanned : numpy.ndarray
        Positions (in ``tracking``) of the closed-loop lanes.
    target_change : (float, float) or None
        ``(new target m, at s)`` for the closed-loop lanes.
    record : dict of str to int
        Lanes whose every step is recorded (:data:`EXPORT_COLUMNS`), by a name.
    """

    plant: PlantLanes
    target: np.ndarray
    open_loop: np.ndarray
    tracking: np.ndarray
    table: np.ndarray
    feedback: np.ndarray
    gain: np.ndarray
    estimator: SwayEstimator | None
    noise: np.ndarray
    delay: int
    sample_time: float
    time_constant: float
    max_speed: float
    max_acceleration: float
    replanner: Replanner | None = None
    replanned: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    target_change: tuple[float, float] | None = None
    record: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class LaneOutcome:
    """What every lane did.

    Attributes
    ----------
    time : numpy.ndarray
        Time (s) from which the load stays within :data:`SETTLED_POSITION` of the target and
        :data:`SETTLED_SWAY` of the vertical; ``inf`` when it does not by the end.
    residual_sway : numpy.ndarray
        Amplitude (rad) of the free swing through the final state (energy, true rope).
    load_position_error : numpy.ndarray
        Largest ``|x + l sin(phi) - target|`` (m) over the last ``window`` s.
    final_state : numpy.ndarray
        (lanes, 4).
    recorded : dict of str to dict of str to numpy.ndarray
        The recorded lanes' columns, by the names of :attr:`LaneSetup.record`.
    """

    time: np.ndarray
    residual_sway: np.ndarray
    load_position_error: np.ndarray
    final_state: np.ndarray
    recorded: dict[str, dict[str, np.ndarray]]


def run_lanes(setup: LaneSetup, cycles: int, window: float,
              progress: Callable[[int, int], None] | None = None) -> LaneOutcome:
    """Simulate ``cycles`` PLC cycles of every lane (see the module docstring).

    Parameters
    ----------
    setup : LaneSetup
    cycles : int
        PLC cycles to simulate.
    window : float
        The final window (s) of the load position error.
    progress : callable, optional
        ``progress(cycle, cycles)``, called every 100 cycles.

    Returns
    -------
    LaneOutcome
    """
    plant, ts = setup.plant, setup.sample_time
    h = ts / SUBSTEPS
    g = plant.gravity
    lanes = plant.position.size
    track = setup.tracking
    target = np.asarray(setup.target, float).copy()
    history = np.zeros((setup.delay + 1, track.size))  # sway at the last d + 1 boundaries
    last_bad = np.zeros(lanes)
    worst = np.zeros(lanes)
    window_start = cycles * ts - window
    previous_speed = plant.speed[track].copy()
    acceleration: np.ndarray | None = None
    rope_estimate = np.full(track.size, np.nan)
    rows: dict[str, dict[str, list[float]]] = {
        name: {column: [] for column in EXPORT_COLUMNS} for name in setup.record}
    positions = {name: int(np.flatnonzero(track == lane)[0]) if lane in track else None
                 for name, lane in setup.record.items()}
    e_nominal = 0.0 if setup.time_constant == 0.0 else math.exp(-ts / setup.time_constant)
    for k in range(cycles):
        now = k * ts
        if setup.target_change is not None and now >= setup.target_change[1] - 1e-12:
            target[track[setup.replanned]] = setup.target_change[0]
        reference = setup.open_loop[:, k].copy() if k < setup.open_loop.shape[1] \
            else np.zeros(lanes)
        command = np.zeros(lanes)
        replanned = np.zeros(track.size, dtype=bool)
        measured = np.full(track.size, np.nan)
        if track.size:
            history = np.roll(history, 1, axis=0)
            history[0] = plant.sway_angle[track]
            measured = history[setup.delay] + setup.noise[:, k]
            speed = plant.speed[track]
            if k:
                acceleration = (speed - previous_speed) / ts
            previous_speed = speed.copy()
            if setup.estimator is not None:
                estimate = setup.estimator.step(measured, acceleration)
                rope_estimate = setup.estimator.rope_length_estimate(estimate)
                sway = estimate[:, :2]
            else:
                sway = np.stack([plant.sway_angle[track], plant.sway_rate[track]], axis=1)
            state = np.column_stack([plant.position[track], speed, sway])
            if setup.replanner is not None and setup.replanned.size:
                chosen = setup.replanned
                replanned[chosen] = setup.replanner.update(
                    k, state[chosen], rope_estimate[chosen], setup.table, chosen)
            rows_now = setup.table[:, min(k, setup.table.shape[1] - 1)]
            rows_next = setup.table[:, min(k + 1, setup.table.shape[1] - 1)]
            planned = speed_reference_for(rows_now[:, 1], rows_next[:, 1], ts,
                                          setup.time_constant)
            correction = -np.where(setup.feedback, (state - rows_now) @ setup.gain, 0.0)
            # the acceleration the nominal drive makes of it, clipped to the limit
            gain = (1.0 - e_nominal) / ts
            wanted = np.clip((planned + correction - speed) * gain, -setup.max_acceleration,
                             setup.max_acceleration)
            command[track] = wanted
            reference[track] = speed + wanted / gain
        open_lanes = np.ones(lanes, dtype=bool)
        open_lanes[track] = False
        if k < setup.open_loop.shape[1]:
            # the open-loop plans' commanded acceleration: what the nominal drive would do
            start = plant.speed[open_lanes]
            nominal_end = reference[open_lanes] + (start - reference[open_lanes]) * e_nominal
            command[open_lanes] = (nominal_end - start) / ts
        cycle_speed = plant.speed.copy()
        for substep in range(SUBSTEPS):
            t = now + substep * h
            gust = plant.gust_at(t + 0.5 * h)
            new_speed = drive_step(plant.speed, reference, cycle_speed, plant.time_constant, h, ts)
            accel = (new_speed - plant.speed) / h
            for name, lane in setup.record.items():
                place = positions[name]
                values = (t, command[lane], accel[lane], plant.position[lane],
                          plant.speed[lane], plant.sway_angle[lane], plant.sway_rate[lane],
                          gust[lane], math.nan if place is None else measured[place],
                          math.nan if place is None else rope_estimate[place],
                          float(substep == 0 and place is not None and bool(replanned[place])))
                for column, value in zip(EXPORT_COLUMNS, values, strict=True):
                    rows[name][column].append(float(value))
            plant.position = plant.position + plant.speed * h + 0.5 * accel * h * h
            plant.speed = new_speed
            plant.sway_angle, plant.sway_rate = pendulum_step(
                plant.sway_angle, plant.sway_rate, accel, gust, plant.rope_length, g, h)
            error = np.abs(plant.load_position() - target)
            bad = (error > SETTLED_POSITION) | (np.abs(plant.sway_angle) > SETTLED_SWAY)
            last_bad = np.where(bad, t + h, last_bad)
            if t + h >= window_start:
                worst = np.maximum(worst, error)
        if progress is not None and k % 100 == 0:
            progress(k, cycles)
    omega = np.sqrt(g / plant.rope_length)
    energy = 0.5 * plant.sway_rate**2 + omega**2 * (1.0 - np.cos(plant.sway_angle))
    residual = np.arccos(np.clip(1.0 - energy / omega**2, -1.0, 1.0))
    end = cycles * ts
    # settled only if the end state's free swing keeps within the bounds, too
    swing = np.abs(plant.position - target) + plant.rope_length * np.sin(residual)
    unsettled = (last_bad >= end - 1e-9) | (residual > SETTLED_SWAY) | (
        swing > SETTLED_POSITION)
    settle_time = np.where(unsettled, np.inf, last_bad)
    final = np.column_stack([plant.position, plant.speed, plant.sway_angle, plant.sway_rate])
    recorded = {name: {column: np.asarray(values) for column, values in table.items()}
                for name, table in rows.items()}
    return LaneOutcome(settle_time, residual, worst, final, recorded)
