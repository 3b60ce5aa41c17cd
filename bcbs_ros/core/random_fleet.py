"""Seeded random fleet problems: crossings with no symmetry for a start to lean on.

Starts are drawn on a square, each at least ``spacing_m`` from the others; each goal lies
a trip of ``trip_m`` away in a direction within ``spread_rad`` of the square's centre, so
the lines cross at scattered places and tau; goals are also ``spacing_m`` apart. The trips
are of similar length on purpose: a minimum-time T is set by the longest, and a trip far
shorter than it cannot be flown above v_min by a low-degree curve.
"""
from __future__ import annotations

import math

import numpy as np

from .boundary import BoundaryState
from .errors import InvalidInputError
from .problem import Problem, UavSpec

#: Draws of one start or goal before the spacing is declared unreachable.
MAX_DRAWS = 10_000


def random_fleet_problem(n_uavs: int, *, seed: int, square_m: float = 10_000.0, trip_m=(5_000.0, 6_000.0),
                         spread_rad: float = math.radians(60.0), spacing_m: float = 300.0,
                         altitude_m=(2_500.0, 3_500.0), speed_mps: float = 25.0) -> Problem:
    """``n_uavs`` UAVs (ids ``uav1`` ..), level at ``speed_mps`` along the start-to-goal line.

    Parameters
    ----------
    seed : numpy ``default_rng`` seed. square_m : side of the starts' square, m.
    trip_m : (low, high) straight horizontal trip length, m. spread_rad : largest angle
    between a trip and the direction to the square's centre, rad. spacing_m : least
    distance between two starts and between two goals, m. altitude_m : (low, high) start
    and goal altitudes, m.
    """
    if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)) or n_uavs < 1:
        raise InvalidInputError("n_uavs", n_uavs, "must be an integer >= 1")
    _check_ranges(square_m=square_m, trip_m=trip_m, spread_rad=spread_rad, spacing_m=spacing_m,
                  altitude_m=altitude_m)
    rng = np.random.default_rng(seed)
    centre = np.full(2, 0.5 * square_m)
    starts, goals = [], []
    for k in range(int(n_uavs)):
        for _ in range(MAX_DRAWS):
            s = rng.uniform(0.0, square_m, 2)
            to_centre = math.atan2(*(centre - s)[::-1])
            heading = to_centre + rng.uniform(-spread_rad, spread_rad)
            g = s + rng.uniform(*trip_m) * np.array([math.cos(heading), math.sin(heading)])
            if all(np.hypot(*(s - q)) >= spacing_m for q in starts) and \
                    all(np.hypot(*(g - q)) >= spacing_m for q in goals):
                break
        else:
            raise InvalidInputError("spacing_m", spacing_m, f"no room for UAV {k + 1} on a {square_m:g} m square")
        starts.append(s)
        goals.append(g)
    uavs = []
    for k, (s, g) in enumerate(zip(starts, goals)):
        z0, z1 = rng.uniform(*altitude_m, 2)
        heading = math.atan2(g[1] - s[1], g[0] - s[0])
        uavs.append(UavSpec(id=f"uav{k + 1}", start=BoundaryState((*s, z0), speed_mps, 0.0, heading),
                            goal=BoundaryState((*g, z1), speed_mps, 0.0, heading)))
    return Problem(uavs=tuple(uavs))


def _check_ranges(*, square_m, trip_m, spread_rad, spacing_m, altitude_m) -> None:
    """Refuse, naming field and value, what numpy's draws would take silently (a reversed
    range, a negative square) or what no fleet can meet."""
    if not (math.isfinite(square_m) and square_m > 0.0):
        raise InvalidInputError("square_m", square_m, "must be finite and > 0")
    if not (math.isfinite(spacing_m) and spacing_m >= 0.0):
        raise InvalidInputError("spacing_m", spacing_m, "must be finite and >= 0")
    if not 0.0 <= spread_rad <= math.pi:
        raise InvalidInputError("spread_rad", spread_rad, "must be in [0, pi]")
    for name, (low, high) in (("trip_m", trip_m), ("altitude_m", altitude_m)):
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise InvalidInputError(name, (low, high), "must be finite (low, high) with low <= high")
    if trip_m[0] <= 0.0:
        raise InvalidInputError("trip_m", trip_m, "low must be > 0")
