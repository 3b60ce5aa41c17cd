"""The one boundary limit check: each side of each interval, and NaN."""
import math

import pytest

from bcbs_ros.core.limits import boundary_limit_violation
from bcbs_ros.core.vehicle import Vehicle

V = Vehicle()


def test_a_state_inside_every_limit_passes():
    mid_speed = 0.5 * (V.v_min_mps + V.v_max_mps)
    assert boundary_limit_violation(mid_speed, 0.0, V) is None
    assert boundary_limit_violation(V.v_min_mps, V.gamma_min_rad, V) is None  # limits are inclusive
    assert boundary_limit_violation(V.v_max_mps, V.gamma_max_rad, V) is None


@pytest.mark.parametrize("speed, gamma, quantity", [
    (V.v_min_mps - 0.01, 0.0, "speed"),
    (V.v_max_mps + 0.01, 0.0, "speed"),
    (25.0, V.gamma_min_rad - 1e-3, "flight_path_angle"),
    (25.0, V.gamma_max_rad + 1e-3, "flight_path_angle"),
    (math.nan, 0.0, "speed"),
    (25.0, math.nan, "flight_path_angle"),
])
def test_each_side_of_each_limit_is_reported_with_its_value(speed, gamma, quantity):
    v = boundary_limit_violation(speed, gamma, V)
    assert v is not None and v.quantity == quantity
    value = speed if quantity == "speed" else gamma
    assert v.value == value or (math.isnan(v.value) and math.isnan(value))
    assert v.unit == ("m/s" if quantity == "speed" else "rad")
    assert "outside" in v.describe()
