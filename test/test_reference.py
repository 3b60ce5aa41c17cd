"""The tests' independent reference (reference.py) checked on its own: closed forms, Eq. (1)
integrated forward with its controls reproduces the curve it inverted, and its Newton
inversion agrees with scipy's fsolve on the same equations."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from bcbs_ros.core import Vehicle

from reference import bezier, curve_at_times, envelope_curve, flight, inversion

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


def _fsolve_controls(u, a, vh):
    """(thrust, alpha) of one sample solved by fsolve from the drag-free estimate."""
    v = np.linalg.norm(u)
    vh_speed = math.hypot(u[0], u[1])
    gamma = math.atan2(u[2], vh_speed)
    vdot = float(u @ a) / v
    gammadot = (a[2] * vh_speed - u[2] * (u[0] * a[0] + u[1] * a[1]) / vh_speed) / v**2
    psidot = (u[0] * a[1] - u[1] * a[0]) / vh_speed**2
    M, g = vh.mass_kg, vh.gravity_mps2
    Q = M * math.hypot(v * gammadot + g * math.cos(gamma), v * math.cos(gamma) * psidot)
    tangential = M * vdot + M * g * math.sin(gamma)
    qS = 0.5 * vh.air_density * v**2 * vh.wing_area_m2

    def residual(x):
        F, al = x
        CL = vh.cl_alpha * al
        return [F * math.cos(al) - tangential - qS * (vh.cd0 + vh.k_induced * CL * CL), qS * CL + F * math.sin(al) - Q]

    x, _, ok, msg = fsolve(residual, [tangential + qS * vh.cd0, Q / (qS * vh.cl_alpha)], xtol=1e-12, full_output=True)
    assert max(abs(r) for r in residual(x)) < 1e-8, msg
    return x


def test_newton_inversion_agrees_with_fsolve_along_a_bent_curve():
    P = envelope_curve([0.0, 0.0, 3000.0], [24.0, 3.0, 1.0], 15.0,
                       np.random.default_rng(7).normal(size=(7, 3)) * 100.0, VEH, fraction=0.95)
    _, u, a = curve_at_times(P, 15.0, np.linspace(0.0, 15.0, 41))
    thrust, alpha, _ = inversion(u, a, VEH)
    want = np.array([_fsolve_controls(u[k], a[k], VEH) for k in range(len(u))])
    assert np.ptp(thrust) > 1.0 and np.ptp(alpha) > 0.01  # the samples differ: the check means something
    np.testing.assert_allclose(thrust, want[:, 0], rtol=0.0, atol=1e-7)
    np.testing.assert_allclose(alpha, want[:, 1], rtol=0.0, atol=1e-10)


def test_curve_at_times_is_the_tau_curve_with_chain_rule_factors():
    P = np.random.default_rng(8).normal(size=(6, 3)) * 500.0
    T, t = 40.0, np.array([0.0, 7.5, 40.0])
    p, v, a = curve_at_times(P, T, t)
    np.testing.assert_array_equal(p[[0, -1]], P[[0, -1]])
    np.testing.assert_allclose(v[0], 5 * (P[1] - P[0]) / T, rtol=1e-12)      # p'(0) = n (P1 - P0) / T
    np.testing.assert_allclose(a[-1], 20 * (P[5] - 2 * P[4] + P[3]) / T**2, rtol=1e-12)
