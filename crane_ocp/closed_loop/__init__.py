"""Closed-loop anti-sway: the plant, the estimator, the controllers and the Monte Carlo.

:mod:`~crane_ocp.closed_loop.plant`
    The nonlinear pendulum behind a lagged drive, sampled at the PLC cycle, with a gust.
:mod:`~crane_ocp.closed_loop.estimator`
    An extended Kalman filter on the sway that learns the rope length from the sway's
    frequency.
:mod:`~crane_ocp.closed_loop.controllers`
    The LQR sway feedback, reference trajectories and the re-planning controller.
:mod:`~crane_ocp.closed_loop.simulator`
    The PLC cycle loop.
:mod:`~crane_ocp.closed_loop.campaign`
    The Monte Carlo of every plan and controller, its statistics, rows, JSON and export.
"""

from __future__ import annotations

from crane_ocp.closed_loop.campaign import (
    OPEN_LOOP,
    PLAN_NAMES,
    ClosedLoopPlans,
    ClosedLoopResult,
    ClosedLoopSpec,
    closed_loop,
    closed_loop_plans,
    run_samples,
    write_export,
)
from crane_ocp.closed_loop.controllers import Replanner, lqr_gain
from crane_ocp.closed_loop.estimator import SwayEstimator
from crane_ocp.closed_loop.plant import EQUATIONS, SUBSTEPS
from crane_ocp.closed_loop.simulator import EXPORT_COLUMNS, SETTLED_POSITION, SETTLED_SWAY

__all__ = ["OPEN_LOOP", "PLAN_NAMES", "ClosedLoopPlans", "ClosedLoopResult", "ClosedLoopSpec",
           "closed_loop", "closed_loop_plans", "run_samples", "write_export", "Replanner",
           "lqr_gain", "SwayEstimator", "EQUATIONS", "SUBSTEPS", "EXPORT_COLUMNS",
           "SETTLED_POSITION", "SETTLED_SWAY"]
