"""Figures of drive-ready motion: jerk-limited profiles, PLC setpoints, robustness box plots.

The functions only draw: they receive arrays (times, signals, samples) computed elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib.figure
import numpy as np

from crane_ocp.plots import save_figure

__all__ = ["plot_jerk_profiles", "plot_setpoints", "plot_robustness"]


def _motion_axes(acceleration_label: str) -> tuple[matplotlib.figure.Figure, np.ndarray]:
    """Acceleration, speed and sway-angle panels over a shared time axis, labelled."""
    figure = matplotlib.figure.Figure(figsize=(8.0, 7.0))
    axes = figure.subplots(3, 1, sharex=True)
    for ax, label in zip(axes, (acceleration_label, "speed (m/s)", "sway angle (deg)"),
                         strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[2].set_xlabel("time (s)")
    return figure, axes


def plot_jerk_profiles(
    profiles: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    title: str = "",
    path: str | Path | None = None,
) -> matplotlib.figure.Figure:
    """Trolley acceleration, speed and sway angle over time, one line per plan.

    Parameters
    ----------
    profiles : mapping of str to (numpy.ndarray, numpy.ndarray)
        By plan name (e.g. ``"J = 1 m/s^3"``, ``"jerk-free"``): times (s), shape (n,), and the
        signals ``(acceleration m/s^2, speed m/s, sway angle rad)``, shape (3, n).
    title : str
    path : str or Path, optional
    """
    figure, axes = _motion_axes("acceleration (m/s$^2$)")
    for i, (name, (t, signals)) in enumerate(profiles.items()):
        style = {"lw": 2.0 if i == 0 else 1.2, "ls": "-" if i == 0 else ("--", ":", "-.")[i % 3]}
        for ax, y in zip(axes, (signals[0], signals[1], np.degrees(signals[2])), strict=True):
            ax.plot(t, y, label=name, **style)  # the legend is on the first panel
    axes[0].legend(fontsize=8, loc="upper right")
    if title:
        axes[0].set_title(title)
    figure.tight_layout()
    return save_figure(figure, path)


def plot_setpoints(
    time: np.ndarray,
    acceleration: np.ndarray,
    speed: np.ndarray,
    speed_reference: np.ndarray,
    sway_angle: np.ndarray,
    *,
    sample_time: float,
    title: str = "",
    path: str | Path | None = None,
) -> matplotlib.figure.Figure:
    """The PLC setpoints: held acceleration and speed reference per cycle, the planned speed
    and the sway at the cycle boundaries.

    Parameters
    ----------
    time : numpy.ndarray
        Cycle boundaries (s), shape (n + 1,).
    acceleration, speed_reference : numpy.ndarray
        Per cycle (m/s^2, m/s), shape (n + 1,) (the last row is the rest after the move).
    speed, sway_angle : numpy.ndarray
        At the boundaries (m/s, rad).
    sample_time : float
        TS (s), for the title.
    title : str
    path : str or Path, optional
    """
    figure, axes = _motion_axes("acceleration setpoint (m/s$^2$)")
    axes[0].step(time, acceleration, where="post", lw=1.2, color="C0")
    axes[1].plot(time, speed, lw=1.5, color="k", label="planned speed")
    axes[1].step(time, speed_reference, where="post", lw=1.0, color="C3",
                 label="speed reference (lag compensated)")
    axes[1].legend(fontsize=8, loc="lower center")
    axes[2].plot(time, np.degrees(sway_angle), lw=1.2, color="C2")
    axes[0].set_title(title or f"PLC setpoints, TS = {sample_time * 1e3:g} ms, "
                      f"{time.size - 1} cycles")
    figure.tight_layout()
    return save_figure(figure, path)


def plot_robustness(
    samples: Mapping[str, np.ndarray],
    times: Mapping[str, float],
    *,
    title: str = "",
    path: str | Path | None = None,
) -> matplotlib.figure.Figure:
    """Box plots of the residual sway of every plan over the Monte Carlo samples.

    Parameters
    ----------
    samples : mapping of str to numpy.ndarray
        Residual sway (rad) per sample, by plan.
    times : mapping of str to float
        Move time (s) by plan, for the labels.
    title : str
    path : str or Path, optional
    """
    figure = matplotlib.figure.Figure(figsize=(8.5, 4.8))
    ax = figure.subplots()
    names = list(samples)
    data = [np.degrees(np.asarray(samples[n], dtype=float)) for n in names]
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(names) + 1))
    ax.set_xticklabels([f"{n}\n{times[n]:.2f} s" for n in names], fontsize=8)
    ax.set_ylabel("residual sway (deg)")
    positive = [d[d > 0] for d in data]
    if all(p.size for p in positive) and max(float(p.max()) for p in positive) > 30 * min(
            float(p.min()) for p in positive):
        ax.set_yscale("log")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title or "residual sway under disturbances (whiskers 5-95 %)")
    if not math.isfinite(sum(float(np.sum(d)) for d in data)):
        ax.text(0.5, 0.5, "non-finite samples", transform=ax.transAxes)
    figure.tight_layout()
    return save_figure(figure, path)
