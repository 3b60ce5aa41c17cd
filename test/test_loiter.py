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


# ------------------------------------------------------------------ in wind

#: 8 m/s from each of 8 directions, and a wind with an updraft.
WINDS = [(8.0 * math.cos(math.radians(a)), 8.0 * math.sin(math.radians(a)), 0.0) for a in range(0, 360, 45)]


def _entry(wind, airspeed=25.0, heading_deg=30.0):
    """A level final ground velocity whose air-relative part has ``airspeed``."""
    d = np.array([math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg)), 0.0])
    w = np.asarray(wind, dtype=float)
    along = d @ w
    vg = along + math.sqrt(along * along - w @ w + airspeed**2)  # |vg d - w| = airspeed
    return vg * d


def _ground_speeds(circle, theta):
    """Ground speed at phases theta, from the wind triangle solved as a quadratic here."""
    w = circle.wind_mps
    out = []
    for th in np.atleast_1d(theta):
        t = circle.direction * np.array([-math.sin(th), math.cos(th), 0.0])
        roots = np.roots([1.0, -2.0 * (t @ w), w @ w - circle.speed_mps**2])
        out.append(max(r.real for r in roots))
    return np.array(out)


@pytest.mark.parametrize("direction", [CLOCKWISE, COUNTER_CLOCKWISE])
@pytest.mark.parametrize("wind", WINDS + [(5.0, -3.0, 1.5)])
def test_wind_circle_closes_on_the_ground_at_constant_airspeed_within_limits(wind, direction):
    p_f = np.array([2600.0, 1500.0, 4000.0])
    v_f = _entry(wind)
    c = loiter_circle(p_f, v_f, TABLE2, wind_mps=wind, direction=direction)
    V_a = float(np.linalg.norm(v_f - np.asarray(wind)))
    assert c.speed_mps == pytest.approx(V_a, rel=1e-12)
    # Sized for the highest ground speed V_a + |w| at the loiter bank.
    Vg = V_a + float(np.linalg.norm(wind))
    assert c.radius_m >= Vg**2 / (9.81 * math.tan(BANK_FRACTION * TABLE2.phi_max_rad)) * (1 - 1e-12)
    s = np.linspace(0.0, c.period_s, 721)
    pos, vel, acc = c.sample(s)
    np.testing.assert_allclose(pos[0], p_f, atol=1e-9)
    np.testing.assert_allclose(vel[0], v_f, atol=1e-9)  # continuous at entry
    np.testing.assert_allclose(pos[-1], pos[0], atol=1e-6)  # one period closes on the ground
    np.testing.assert_allclose(np.linalg.norm(pos - c.center_m, axis=1), c.radius_m, rtol=1e-12)
    np.testing.assert_allclose(pos[:, 2], p_f[2], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(vel - np.asarray(wind), axis=1), V_a, rtol=1e-12)
    fs = invert(vel, acc, TABLE2, wind_mps=wind)
    assert np.all(np.abs(fs.phi_rad) <= TABLE2.phi_max_rad)
    assert np.all(np.abs(fs.alpha_rad) <= TABLE2.alpha_max_rad)
    assert np.all((fs.thrust_n >= TABLE2.thrust_min_n) & (fs.thrust_n <= TABLE2.thrust_max_n))
    assert np.all(np.linalg.norm(acc, axis=1) <= TABLE2.a_max_mps2)
    # The bank varies round a ground circle in wind, largest where the ground speed is.
    assert np.ptp(np.abs(fs.phi_rad)) > math.radians(3.0)
    speed = np.linalg.norm(vel, axis=1)
    assert abs(np.argmax(np.abs(fs.phi_rad)) - np.argmax(speed)) <= 36  # within 18 deg of phase


@pytest.mark.parametrize("wind", [WINDS[0], WINDS[3], (5.0, -3.0, 1.5)])
def test_wind_circle_velocity_and_acceleration_are_the_derivatives_of_the_position(wind):
    c = loiter_circle([0.0, 0.0, 1000.0], _entry(wind, heading_deg=-70.0), TABLE2, wind_mps=wind)
    s = np.linspace(3.0, 3.0 + c.period_s, 400)
    h = 1e-3
    p_plus, v_plus, _ = c.sample(s + h)
    p_minus, v_minus, _ = c.sample(s - h)
    _, vel, acc = c.sample(s)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), vel, atol=1e-5)
    np.testing.assert_allclose((v_plus - v_minus) / (2 * h), acc, atol=1e-5)


def test_wind_circle_period_and_phase_match_the_integrated_phase_equation():
    """Period: the quadrature of R / V_g round the circle; phase: d theta/ds = d V_g / R
    integrated, V_g from the wind triangle solved here."""
    from scipy.integrate import quad
    wind = (6.0, 5.0, 0.0)
    c = loiter_circle([0.0, 0.0, 1000.0], _entry(wind, heading_deg=100.0), TABLE2, wind_mps=wind)
    period = quad(lambda th: c.radius_m / _ground_speeds(c, th)[0], 0.0, 2 * math.pi, epsabs=1e-10, limit=200)[0]
    assert c.period_s == pytest.approx(period, rel=1e-9)
    sol = solve_ivp(lambda s, th: c.direction * _ground_speeds(c, th[0]) / c.radius_m, (0.0, 2.5 * period),
                    [c.phase0_rad], rtol=1e-11, atol=1e-12, dense_output=True)
    s = np.linspace(0.0, 2.5 * period, 37)
    np.testing.assert_allclose(c.phase_at(s), sol.sol(s)[0], atol=1e-7)
    assert c.rate_radps == pytest.approx(c.direction * 2 * math.pi / period, rel=1e-9)


def test_eq1_in_wind_with_the_inverted_controls_flies_the_ground_circle():
    wind = np.array([-7.0, 3.0, 0.0])
    v_f = _entry(wind, heading_deg=200.0)
    c = loiter_circle([100.0, -200.0, 3500.0], v_f, TABLE2, wind_mps=wind)

    def rhs(t, x):
        _, vel, acc = c.sample(t)
        fs = invert(vel, acc, TABLE2, wind_mps=wind)
        return point_mass_rhs(x, fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0], TABLE2, wind_mps=wind)

    va = v_f - wind
    x0 = [100.0, -200.0, 3500.0, float(np.linalg.norm(va)), 0.0, math.atan2(va[1], va[0])]
    sol = solve_ivp(rhs, (0.0, c.period_s), x0, rtol=1e-10, atol=1e-8, dense_output=True)
    t = np.linspace(0.0, c.period_s, 40)
    np.testing.assert_allclose(sol.sol(t)[:3].T, c.sample(t)[0], atol=1e-2)


def test_zero_wind_gives_todays_circle_exactly():
    for v_f in ([25.0, 0.0, 0.0], [-20.0, 15.0, 1.0]):
        a = loiter_circle([1.0, 2.0, 3.0], v_f, TABLE2)
        b = loiter_circle([1.0, 2.0, 3.0], v_f, TABLE2, wind_mps=(0.0, 0.0, 0.0))
        assert (a.radius_m, a.speed_mps, a.phase0_rad, a.period_s) == (b.radius_m, b.speed_mps, b.phase0_rad, b.period_s)
        s = np.linspace(0.0, 100.0, 11)
        for x, y in zip(a.sample(s), b.sample(s)):
            assert np.array_equal(x, y)


def test_wind_at_or_above_the_final_airspeed_is_refused():
    # A 30 m/s ground speed with a 20 m/s tailwind is a 10 m/s airspeed: no heading holds.
    with pytest.raises(InvalidInputError, match="wind_mps"):
        loiter_circle([0, 0, 0], [30.0, 0.0, 0.0], TABLE2, wind_mps=(20.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError, match="wind_mps"):
        loiter_circle([0, 0, 0], [30.0, 0.0, 0.0], TABLE2, wind_mps=(np.nan, 0.0, 0.0))
