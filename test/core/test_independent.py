"""The tests' independent reference (independent.py) checked on its own: closed forms, and
Eq. (1) integrated forward with its controls reproduces the curve it inverted."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bcbs_ros.core import Vehicle

from independent import bezier, flight

VEH = Vehicle()


def _line_flown_at(v, heading, T=10.0):
    p0 = np.array([0.0, 0.0, 1000.0])
    return np.array([p0, p0 + v * T * np.array([math.cos(heading), math.sin(heading), 0.0])]), T


def test_steady_level_flight_balances_weight_and_drag():
    P, T = _line_flown_at(25.0, 0.7)
    f = flight(P, T, np.array([0.0, 0.5, 1.0]), VEH)
    qS = 0.5 * VEH.air_density * 25.0**2 * VEH.wing_area_m2
    a, F = f.alpha, f.thrust
    np.testing.assert_allclose(qS * VEH.cl_alpha * a + F * np.sin(a), VEH.mass_kg * VEH.gravity_mps2, rtol=1e-12)
    np.testing.assert_allclose(F * np.cos(a), qS * (VEH.cd0 + VEH.k_induced * (VEH.cl_alpha * a) ** 2), rtol=1e-12)
    np.testing.assert_allclose(f.speed, 25.0, rtol=1e-12)
    assert np.all(f.phi == 0.0) and np.all(f.gamma == 0.0) and np.all(f.accel == 0.0)


def test_level_turn_entry_rolls_atan_of_the_lateral_acceleration():
    # p = (v t, a t^2 / 2, h): at t = 0 all of a is normal to the track.
    v, a, T = 25.0, 4.0, 1.0
    P = np.array([[0, 0, 1000.0], [v * T / 2, 0, 1000.0], [v * T, a * T**2 / 2, 1000.0]])
    f = flight(P, T, np.array([0.0]), VEH)
    assert f.phi[0] == pytest.approx(math.atan(a / VEH.gravity_mps2), rel=1e-12)
    assert f.accel[0] == pytest.approx(a, rel=1e-12)


def _eq1_rhs(vh, controls):
    def rhs(t, s):
        x, y, z, v, gam, psi = s
        F, alpha, phi = controls(t)
        qS = 0.5 * vh.air_density * v**2 * vh.wing_area_m2
        lift = qS * vh.cl_alpha * alpha
        drag = qS * (vh.cd0 + vh.k_induced * (vh.cl_alpha * alpha) ** 2)
        M, g = vh.mass_kg, vh.gravity_mps2
        return [v * math.cos(gam) * math.cos(psi), v * math.cos(gam) * math.sin(psi), v * math.sin(gam),
                (F * math.cos(alpha) - drag) / M - g * math.sin(gam),
                ((lift + F * math.sin(alpha)) * math.cos(phi) - M * g * math.cos(gam)) / (M * v),
                (lift + F * math.sin(alpha)) * math.sin(phi) / (M * v * math.cos(gam))]
    return rhs


def test_integrating_eq1_with_the_inverted_controls_reproduces_the_curve():
    # A climbing, turning, speeding-up degree-6 curve inside the envelope.
    rng = np.random.default_rng(12345)
    s = np.linspace(0.0, 1.0, 7)[:, None]
    P = np.array([0.0, 0.0, 1000.0]) + s * np.array([3000.0, 1500.0, 300.0]) + rng.normal(size=(7, 3)) * 60.0
    P[1:-1] += np.array([0.0, 300.0, 0.0]) * np.sin(np.pi * s[1:-1])
    T = 140.0

    def controls(t):
        f = flight(P, T, np.array([t / T]), VEH)
        return f.thrust[0], f.alpha[0], f.phi[0]

    tau = np.array([0.0])
    u = bezier(P, tau, 1)[0] / T
    v = np.linalg.norm(u)
    start = [*P[0], v, math.asin(u[2] / v), math.atan2(u[1], u[0])]
    sol = solve_ivp(_eq1_rhs(VEH, controls), (0.0, T), start, rtol=1e-10, atol=1e-8,
                    t_eval=np.linspace(0.0, T, 11))
    assert sol.success
    np.testing.assert_allclose(sol.y[:3].T, bezier(P, sol.t / T), atol=0.05)  # m, over ~3.4 km
    np.testing.assert_allclose(sol.y[3], flight(P, T, sol.t / T, VEH).speed, atol=1e-4)
