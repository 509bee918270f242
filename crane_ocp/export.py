"""CSV export of optimal trajectories (one row per time sample, SI units).

Columns: ``time_s, position_m, speed_m_s, acceleration_m_s2, sway_angle_rad, rope_length_m,
hoist_speed_m_s``; scenes add ``load_x_m, load_height_m``, the double pendulum
``payload_angle_rad`` (its ``sway_angle_rad`` is the hook angle, ``rope_length_m`` the
constant rope l1).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from crane_ocp.errors import InvalidParameterError

if TYPE_CHECKING:  # pragma: no cover
    from crane_ocp.problems.double_pendulum import DoublePendulumResult
    from crane_ocp.problems.scene import SceneResult

__all__ = ["COLUMNS", "SCENE_COLUMNS", "check_export_path", "write_columns",
           "export_double_pendulum", "export_scene"]

#: Columns every export has, in order.
COLUMNS = ("time_s", "position_m", "speed_m_s", "acceleration_m_s2", "sway_angle_rad",
           "rope_length_m", "hoist_speed_m_s")
#: Columns of a scene export.
SCENE_COLUMNS = (*COLUMNS, "load_x_m", "load_height_m")


def check_export_path(path: str | os.PathLike[str]) -> Path:
    """Reject an export target before any solve: a ``.csv`` file in a writable place.

    Parameters
    ----------
    path : str or path-like
        The ``--export`` target.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InvalidParameterError
        Naming ``--export`` and the rule.
    """
    target = Path(path)
    if target.suffix.lower() != ".csv" or target.is_dir():
        raise InvalidParameterError("--export", "must name a .csv file", str(path))
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        raise InvalidParameterError("--export", "its folder cannot be created or written",
                                    str(path))
    return target


def write_columns(path: str | os.PathLike[str], columns: Mapping[str, np.ndarray]) -> Path:
    """Write equally long columns to a CSV file with a header row.

    Parameters
    ----------
    path : str or path-like
        The ``.csv`` file to write (checked by :func:`check_export_path`).
    columns : mapping of str to numpy.ndarray
        Column name to values, all of one length.

    Returns
    -------
    pathlib.Path
    """
    arrays = {name: np.asarray(values, dtype=float).ravel() for name, values in columns.items()}
    lengths = {a.size for a in arrays.values()}
    if len(lengths) != 1:
        raise InvalidParameterError("columns", "must all have the same length", sorted(lengths))
    target = check_export_path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    with target.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(arrays))
        for row in zip(*arrays.values(), strict=True):
            writer.writerow([repr(float(v)) for v in row])
    return target


def export_double_pendulum(result: DoublePendulumResult, path: str | os.PathLike[str], *,
                           time_step: float = 0.01) -> Path:
    """The optimal double-pendulum move sampled every ``time_step`` s (exact propagation).

    Parameters
    ----------
    result : DoublePendulumResult
        A solved double-pendulum transfer.
    path : str or path-like
        The ``.csv`` file to write (checked by :func:`check_export_path`).
    time_step : float
        Sampling step (s).

    Returns
    -------
    pathlib.Path
    """
    from crane_ocp.problems.double_pendulum import propagate_double_pendulum

    profile = result.profile
    total = profile.total_duration
    times = np.unique(np.concatenate([np.arange(0.0, total, time_step), [total]]))
    states = propagate_double_pendulum(profile, result.spec, times=times)
    acceleration = profile(np.minimum(times, np.nextafter(total, 0.0)))[0]
    return write_columns(path, {
        "time_s": times, "position_m": states[0], "speed_m_s": states[1],
        "acceleration_m_s2": acceleration, "sway_angle_rad": states[2],
        "rope_length_m": np.full(times.size, result.spec.rope_length),
        "hoist_speed_m_s": np.zeros(times.size), "payload_angle_rad": states[4]})


def export_scene(result: SceneResult, path: str | os.PathLike[str]) -> Path:
    """The optimal scene move on its dense re-simulation (nonlinear hoisting model).

    Parameters
    ----------
    result : SceneResult
        A solved scene.
    path : str or path-like
        The ``.csv`` file to write (checked by :func:`check_export_path`).

    Returns
    -------
    pathlib.Path
    """
    dense = result.dense
    return write_columns(path, {
        "time_s": dense.time, "position_m": dense.state("position"),
        "speed_m_s": dense.state("speed"), "acceleration_m_s2": dense.input("acceleration"),
        "sway_angle_rad": dense.state("sway_angle"), "rope_length_m": dense.state("rope_length"),
        "hoist_speed_m_s": dense.state("rope_speed"), "load_x_m": result.load_x,
        "load_height_m": result.load_height})
