"""The controls a simulator flew beside the feedforward it was sent: a CSV file per UAV.

One row per odometry tick: ``t_s`` (ROS time, s), the flown ``thrust_n``, ``alpha_rad``
(from the zero-lift line), ``phi_rad`` (Eq. (1) sign), then the feedforward in force
``ff_thrust_n``, ``ff_alpha_rad``, ``ff_phi_rad`` (empty when none was fresh). Written by
``sim_jsbsim`` (parameter ``controls_log``), read by ``bcbs-demo --sim jsbsim`` for its
plot of the flown controls against the feedforward.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

COLUMNS = ("t_s", "thrust_n", "alpha_rad", "phi_rad", "ff_thrust_n", "ff_alpha_rad", "ff_phi_rad")


@dataclass(frozen=True)
class ControlsTrace:
    """t_s (k,) s; flown (k, 3) and feedforward (k, 3): thrust N, alpha rad, phi rad
    (feedforward NaN where none was in force)."""

    t_s: np.ndarray
    flown: np.ndarray
    feedforward: np.ndarray


class ControlsLogWriter:
    """Appends rows to a new CSV file (its header first); each row flushed, so that a
    process stopped by a signal leaves every row it wrote."""

    def __init__(self, path):
        self._file = open(Path(path), "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COLUMNS)

    def write(self, t_s: float, flown, feedforward=None) -> None:
        ff = ("", "", "") if feedforward is None else tuple(repr(float(x)) for x in feedforward)
        self._csv.writerow([repr(float(t_s)), *(repr(float(x)) for x in flown), *ff])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_controls_log(path) -> ControlsTrace:
    """The trace of a file :class:`ControlsLogWriter` wrote."""
    with open(Path(path), newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows or tuple(rows[0]) != COLUMNS:
        raise ValueError(f"{path}: not a controls log (header {rows[0] if rows else None})")
    data = np.array([[float(x) if x != "" else math.nan for x in r] for r in rows[1:]], dtype=float).reshape(-1, 7)
    return ControlsTrace(t_s=data[:, 0], flown=data[:, 1:4], feedforward=data[:, 4:7])
