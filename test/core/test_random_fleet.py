"""Seeded random fleets (``core/random_fleet.py``): the spacing, trips, headings and
altitudes its docstring promises, the same fleet for the same seed, and a refusal naming
field and value for ranges numpy's draws would otherwise take silently."""
import math

import numpy as np
import pytest

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.random_fleet import random_fleet_problem


def _ends(problem):
    starts = np.array([u.start.position for u in problem.uavs])
    goals = np.array([u.goal.position for u in problem.uavs])
    return starts, goals


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_fleet_keeps_the_spacing_trips_and_spread_it_promises(seed):
    square, spacing, spread = 10_000.0, 300.0, math.radians(60.0)
    problem = random_fleet_problem(40, seed=seed)
    starts, goals = _ends(problem)
    for ends in (starts[:, :2], goals[:, :2]):
        gaps = np.linalg.norm(ends[:, None] - ends[None, :], axis=2)
        assert np.min(gaps[np.triu_indices(len(ends), 1)]) >= spacing
    assert np.all((starts[:, :2] >= 0.0) & (starts[:, :2] <= square))
    trip = goals[:, :2] - starts[:, :2]
    assert np.all((np.linalg.norm(trip, axis=1) >= 5_000.0) & (np.linalg.norm(trip, axis=1) <= 6_000.0))
    to_centre = 0.5 * square - starts[:, :2]
    cos = np.sum(trip * to_centre, axis=1) / (np.linalg.norm(trip, axis=1) * np.linalg.norm(to_centre, axis=1))
    assert np.all(cos >= math.cos(spread) - 1e-12)
    altitudes = np.concatenate((starts[:, 2], goals[:, 2]))
    assert np.all((altitudes >= 2_500.0) & (altitudes <= 3_500.0))
    for u, d in zip(problem.uavs, trip):  # level, heading along the horizontal trip
        assert u.start.flight_path_angle_rad == 0.0 and u.goal.flight_path_angle_rad == 0.0
        assert u.start.heading_rad == pytest.approx(math.atan2(d[1], d[0]), abs=1e-12)


def test_same_seed_gives_the_same_fleet_and_another_seed_another():
    a, b, c = (random_fleet_problem(12, seed=s) for s in (5, 5, 6))
    assert np.array_equal(np.concatenate(_ends(a)), np.concatenate(_ends(b)))
    assert not np.array_equal(np.concatenate(_ends(a)), np.concatenate(_ends(c)))


@pytest.mark.parametrize("field, value", [
    ("n_uavs", 0), ("square_m", -10_000.0), ("square_m", math.nan), ("trip_m", (6_000.0, 5_000.0)),
    ("trip_m", (0.0, 5_000.0)), ("spread_rad", 4.0), ("spacing_m", -1.0), ("altitude_m", (3_500.0, 2_500.0)),
])
def test_bad_ranges_are_refused_naming_field_and_value(field, value):
    kwargs = {"n_uavs": 3, "seed": 0, field: value}
    with pytest.raises(InvalidInputError, match=field) as info:
        random_fleet_problem(**kwargs)
    assert info.value.field == field


def test_spacing_no_square_can_hold_is_refused_naming_spacing():
    with pytest.raises(InvalidInputError, match="spacing_m"):
        random_fleet_problem(5, seed=0, square_m=100.0, spacing_m=300.0)
