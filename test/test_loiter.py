"""The after-T hold circle: closed forms and the forward model of Eq. (1)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bcbs_ros.core.dynamics import invert, point_mass_rhs
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.loiter import BANK_FRACTION, CLOCKWISE, COUNTER_CLOCKWISE, loiter_circle
from bcbs_ros.core.vehicle import Vehicle

TABLE2 = Vehicle()


@pytest.mark.parametrize("direction", [CLOCKWISE, COUNTER_CLOCKWISE])
def test_circle_is_entered_tangentially_at_the_final_point(direction):
    p_f = np.array([2600.0, 1500.0, 4000.0])
    v_f = 25.0 * np.array([math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0])
    c = loiter_circle(p_f, v_f, TABLE2, direction=direction)
    pos, vel, acc = c.sample(0.0)
    np.testing.assert_allclose(pos[0], p_f, atol=1e-9)
    np.testing.assert_allclose(vel[0], v_f, atol=1e-12)
    # Turning toward the centre; counter-clockwise means a positive heading rate.
    assert np.sign(np.cross(vel[0], acc[0])[2]) == direction
    assert c.rate_radps * direction > 0


def test_radius_is_the_bank_limited_one_for_table2():
    V = 25.0
    c = loiter_circle([0, 0, 3000], [0, V, 0], TABLE2)
    R_bank = V * V / (TABLE2.gravity_mps2 * math.tan(BANK_FRACTION * TABLE2.phi_max_rad))
    # At Table 2 and 25 m/s alpha and thrust are within limits at that bank.
    assert c.radius_m == pytest.approx(R_bank, rel=1e-12)
    s = np.linspace(0.0, c.period_s, 50)
    pos, vel, acc = c.sample(s)
    np.testing.assert_allclose(np.linalg.norm(vel, axis=1), V, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pos - c.center_m, axis=1), c.radius_m, rtol=1e-12)
    np.testing.assert_allclose(pos[-1], pos[0], atol=1e-6)
    fs = invert(vel, acc, TABLE2)
    np.testing.assert_allclose(np.abs(fs.phi_rad), BANK_FRACTION * TABLE2.phi_max_rad, rtol=1e-9)
    np.testing.assert_allclose(fs.flight_path_angle_rad, 0.0, atol=1e-12)


def test_radius_grows_when_the_bank_limit_would_exceed_the_acceleration_limit():
    vehicle = TABLE2.with_changes(a_max_mps2=2.0)
    c = loiter_circle([0, 0, 3000], [25, 0, 0], vehicle)
    assert 25.0**2 / c.radius_m <= 2.0 + 1e-12
    assert c.radius_m == pytest.approx(25.0**2 / 2.0)


def test_radius_grows_until_thrust_is_within_limits():
    # Table 2 at 25 m/s: straight level flight takes 1.914 N, the bank-limited turn 1.950 N.
    vehicle = TABLE2.with_changes(thrust_max_n=1.93)
    c = loiter_circle([0, 0, 3000], [25, 0, 0], vehicle)
    _, vel, acc = c.sample(np.linspace(0, 10, 5))
    fs = invert(vel, acc, vehicle)
    assert np.all(fs.thrust_n <= 1.93)
    assert c.radius_m > 25.0**2 / (9.81 * math.tan(BANK_FRACTION * vehicle.phi_max_rad))


def test_eq1_with_the_inverted_controls_flies_the_circle():
    c = loiter_circle([100.0, -200.0, 3500.0], [-20.0, 15.0, 0.0], TABLE2)
    _, vel, acc = c.sample(0.0)
    fs = invert(vel, acc, TABLE2)
    u = (fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0])  # constant on the circle
    x0 = [100.0, -200.0, 3500.0, 25.0, 0.0, math.atan2(15.0, -20.0)]
    sol = solve_ivp(lambda t, x: point_mass_rhs(x, *u, TABLE2), (0.0, c.period_s), x0,
                    rtol=1e-10, atol=1e-8, dense_output=True)
    t = np.linspace(0.0, c.period_s, 40)
    pos, _, _ = c.sample(t)
    np.testing.assert_allclose(sol.sol(t)[:3].T, pos, atol=1e-3)


def test_bad_inputs_name_the_field():
    with pytest.raises(InvalidInputError, match="final_velocity"):
        loiter_circle([0, 0, 0], [0, 0, 25], TABLE2)
    with pytest.raises(InvalidInputError, match="final_position"):
        loiter_circle([0, np.nan, 0], [25, 0, 0], TABLE2)
    with pytest.raises(InvalidInputError, match="direction"):
        loiter_circle([0, 0, 0], [25, 0, 0], TABLE2, direction=0)
