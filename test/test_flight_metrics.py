"""flight_metrics against closed forms: straight lines, known offsets."""
import math
from dataclasses import dataclass

import numpy as np
import pytest

from bcbs_ros import flight_metrics
from bcbs_ros.ros.codec import Setpoint


@dataclass
class Sample:
    stamp_ns: int
    position_m: np.ndarray


def line(p0, v, t_s):
    return [Sample(int(round(t * 1e9)), np.asarray(p0, float) + np.asarray(v, float) * t) for t in t_s]


def test_parallel_lines_are_as_far_apart_as_their_offset_and_crossing_lines_meet():
    t = np.arange(0.0, 100.0, 0.5)
    a, b = line([0, 0, 100], [20, 0, 0], t), line([0, 350, 100], [20, 0, 0], t)
    assert flight_metrics.min_separation({"a": a, "b": b}, 0, 99_000_000_000) == pytest.approx(350.0)
    # Head-on along x from 2 km apart at 20 m/s each, 30 m offset in z: closest at t = 50 s.
    c, d = line([0, 0, 0], [20, 0, 0], t), line([2000, 0, 30], [-20, 0, 0], t)
    assert flight_metrics.min_separation({"c": c, "d": d}, 0, 99_000_000_000, step_ns=100_000_000) \
        == pytest.approx(30.0)
    assert flight_metrics.min_separation({"c": c}, 0, 10) == math.inf
    assert flight_metrics.min_separation({"c": c, "d": d}, 5, 5) == math.inf


def test_closest_approach_of_a_line_to_a_goal_off_it_is_the_perpendicular():
    samples = line([0, 0, 0], [25, 0, 0], np.arange(0.0, 40.0, 1.0))
    t, dist = flight_metrics.closest_approach(samples, [512.5, 40.0, 0.0], 0, 40_000_000_000)
    assert t == pytest.approx(20.5) and dist == pytest.approx(40.0)
    # Outside the window the approach is to the window's end.
    t, dist = flight_metrics.closest_approach(samples, [512.5, 40.0, 0.0], 0, 10_000_000_000)
    assert t == pytest.approx(10.0) and dist == pytest.approx(math.hypot(262.5, 40.0))
    assert flight_metrics.closest_approach(samples[:1], [0, 0, 0], 0, 10) == (math.inf, math.inf)


def test_tracking_error_extrapolates_the_setpoint_to_each_odometry_stamp():
    rng = np.random.default_rng(12345)
    v, a = np.array([20.0, 5.0, 0.0]), np.array([0.0, 0.5, 0.1])
    offset = np.array([0.0, 0.0, 3.0])
    setpoints = [Setpoint(int(t * 1e9), v * t + 0.5 * a * t * t, v + a * t, a, 0.0, 0.0)
                 for t in np.arange(0.0, 60.0, 0.2)]
    stamps = np.sort(rng.uniform(0.0, 60.0, 300))
    flown = [Sample(int(t * 1e9), v * t + 0.5 * a * t * t + offset) for t in stamps]
    assert flight_metrics.tracking_error(setpoints, flown, 0, 60_000_000_000) == pytest.approx(3.0, abs=1e-6)
    assert flight_metrics.tracking_error(setpoints, flown, 61_000_000_000, 70_000_000_000) == 0.0
