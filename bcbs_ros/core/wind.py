r"""A constant wind: the velocity of the air mass over the ground, ENU, m/s.

Plans are ground-relative curves p(t) (so separation is unchanged by wind); the vehicle
flies through the air, so the dynamics and every flight limit use the air-relative
velocity

.. math:: v_a = \dot p - w, \qquad \dot v_a = \ddot p \quad (w \text{ constant}).

A wind at or above the slowest airspeed v_min leaves some ground track unflyable (no
heading holds against it), so :func:`check_wind` refuses it. numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import bernstein
from .errors import InvalidInputError
from .vehicle import Vehicle

#: Still air, read-only, shape (3,), m/s.
ZERO_WIND = np.zeros(3)
ZERO_WIND.setflags(write=False)
#: Largest |w| any message or file may carry, m/s: far past the v_min of the airframes
#: this package plans for, so a larger value is a corrupt input, not a forecast.
MAX_WIND_MPS = 100.0


def wind_vector(wind_mps, *, field: str = "wind_mps") -> np.ndarray:
    """``wind_mps`` as a read-only float ndarray (3,); None means :data:`ZERO_WIND`.

    Checks shape and finiteness only (no vehicle): InvalidInputError(field, value, reason).
    """
    if wind_mps is None or wind_mps is ZERO_WIND:
        return ZERO_WIND
    try:
        w = np.array(wind_mps, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(field, wind_mps, "must be 3 numbers (wx, wy, wz) in m/s") from None
    if w.shape != (3,):
        raise InvalidInputError(field, wind_mps, f"must be 3 numbers (wx, wy, wz) in m/s, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise InvalidInputError(field, wind_mps, "every component must be finite")
    w.setflags(write=False)
    return w


def check_wind(wind_mps, vehicle: Vehicle, *, field: str = "wind_mps") -> np.ndarray:
    """A validated wind vector for ``vehicle``, read-only ndarray (3,), m/s.

    Raises InvalidInputError(field, value, reason) for a wrong shape, a NaN or infinite
    component, or ``|w| >= vehicle.v_min_mps`` (no heading can be held against it).
    """
    w = wind_vector(wind_mps, field=field)
    speed = float(np.linalg.norm(w))
    if speed >= vehicle.v_min_mps:
        raise InvalidInputError(field, wind_mps,
                                f"|w| = {speed:g} m/s must be below the vehicle's v_min = "
                                f"{vehicle.v_min_mps:g} m/s (no heading can be held against it)")
    return w


def is_still(wind_mps) -> bool:
    """Whether ``wind_mps`` (None or (3,)) is exactly zero: the still-air formulas apply."""
    return wind_mps is None or not np.any(np.asarray(wind_mps, dtype=float))


def air_velocity(ground_velocity, wind_mps) -> np.ndarray:
    """v_a = p' - w; ``ground_velocity`` (..., 3) m/s, ``wind_mps`` (3,) m/s; shape (..., 3)."""
    return np.asarray(ground_velocity, dtype=float) - wind_vector(wind_mps)


def ground_velocity(air_velocity, wind_mps) -> np.ndarray:
    """p' = v_a + w; ``air_velocity`` (..., 3) m/s, ``wind_mps`` (3,) m/s; shape (..., 3)."""
    return np.asarray(air_velocity, dtype=float) + wind_vector(wind_mps)


def ground_speed_along(direction, airspeed_mps, wind_mps) -> np.ndarray:
    r"""Ground speed along a unit ``direction`` at a given airspeed in a wind.

    The positive root of :math:`|V_g \hat d - w| = V_a`:
    :math:`V_g = \hat d\cdot w + \sqrt{(\hat d\cdot w)^2 - |w|^2 + V_a^2}`, real and
    positive for |w| < V_a.

    Parameters
    ----------
    direction : array_like (..., 3), unit vectors.
    airspeed_mps : V_a, m/s, scalar or (...,).
    wind_mps : (3,) m/s.

    Returns
    -------
    ndarray (...,), m/s.
    """
    w = wind_vector(wind_mps)
    along = np.asarray(direction, dtype=float) @ w
    return along + np.sqrt(along * along - float(w @ w) + np.asarray(airspeed_mps, dtype=float) ** 2)


@dataclass(frozen=True)
class SpeedRanges:
    """Airspeed and ground speed extremes over a fleet's curves, m/s.

    Attributes
    ----------
    air_min_mps, air_max_mps : smallest and largest |p' - w|.
    ground_min_mps, ground_max_mps : smallest and largest |p'|.
    """

    air_min_mps: float
    air_max_mps: float
    ground_min_mps: float
    ground_max_mps: float


#: Uniform samples per curve of :func:`speed_ranges` (the dense check's grid size).
SPEED_SAMPLES = 2001


def speed_ranges(control_points, duration_s: float, wind_mps, *, samples: int = SPEED_SAMPLES) -> SpeedRanges:
    """Air and ground speed ranges of curves ``control_points`` (each (n+1, 3), m) flown
    in ``duration_s`` s in the wind ``wind_mps`` (3,) m/s, on ``samples`` uniform tau."""
    w = wind_vector(wind_mps)
    air, ground = [], []
    for P in control_points:
        P = np.asarray(P, dtype=float)
        vel = bernstein.uniform_basis_matrices(P.shape[0] - 1, samples).B1 @ P / duration_s
        ground.append(np.linalg.norm(vel, axis=1))
        air.append(np.linalg.norm(vel - w, axis=1))
    air, ground = np.concatenate(air), np.concatenate(ground)
    return SpeedRanges(float(air.min()), float(air.max()), float(ground.min()), float(ground.max()))
