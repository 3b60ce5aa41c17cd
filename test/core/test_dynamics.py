"""Dynamics inversion (ERRATA item 1) against the forward model of Eq. (1)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bcbs_ros.core.dynamics import (FlightState, VehicleArrays, invert, path_rows, point_mass_rhs,
                                    ROW_NAMES)
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.core.vehicle import Vehicle

RNG_SEED = 12345
VEH = Vehicle()


def _random_flight(k, rng):
    speed = rng.uniform(18, 32, k)
    gam = rng.uniform(-0.3, 0.45, k)
    psi = rng.uniform(-math.pi, math.pi, k)
    u = speed[:, None] * np.stack([np.cos(gam) * np.cos(psi), np.cos(gam) * np.sin(psi), np.sin(gam)], axis=1)
    w = rng.normal(size=(k, 3)) * 3.0
    return u, w


def test_straight_level_steady_flight_closed_form():
    v = 25.0
    fs = invert([v, 0, 0], [0, 0, 0], VEH)
    qS = 0.5 * VEH.air_density * v**2 * VEH.wing_area_m2
    alpha, F = fs.alpha_rad[0], fs.thrust_n[0]
    # Exact balance: L + F sin(a) = M g and F cos(a) = D.
    L = qS * VEH.cl_alpha * alpha
    D = qS * (VEH.cd0 + VEH.k_induced * (VEH.cl_alpha * alpha) ** 2)
    assert L + F * math.sin(alpha) == pytest.approx(VEH.mass_kg * VEH.gravity_mps2, rel=1e-12)
    assert F * math.cos(alpha) == pytest.approx(D, rel=1e-12)
    assert fs.phi_rad[0] == 0.0 and fs.flight_path_angle_rad[0] == 0.0
    # And close to the drag-free small-angle value alpha = M g / (qS C_La).
    assert alpha == pytest.approx(VEH.mass_kg * VEH.gravity_mps2 / (qS * VEH.cl_alpha), rel=0.05)


def test_coordinated_level_turn_closed_form():
    v, r = 25.0, 400.0
    # Counter-clockwise circle (psi increasing): centripetal acceleration toward +y at psi = 0.
    fs = invert([v, 0, 0], [0, v**2 / r, 0], VEH)
    assert fs.phi_rad[0] == pytest.approx(math.atan(v**2 / (r * VEH.gravity_mps2)), rel=1e-12)
    assert fs.heading_rate_radps[0] == pytest.approx(v / r, rel=1e-12)


def test_inverted_controls_reproduce_the_rates_of_eq1():
    rng = np.random.default_rng(RNG_SEED)
    u, w = _random_flight(200, rng)
    fs = invert(u, w, VEH)
    state = np.stack([np.zeros(200)] * 3 + [fs.speed_mps, fs.flight_path_angle_rad, fs.heading_rad])
    rhs = point_mass_rhs(state, fs.thrust_n, fs.alpha_rad, fs.phi_rad, VEH)
    np.testing.assert_allclose(rhs[:3].T, u, atol=1e-12)
    np.testing.assert_allclose(rhs[3], fs.speed_rate_mps2, atol=1e-12)
    np.testing.assert_allclose(rhs[4], fs.flight_path_rate_radps, atol=1e-12)
    np.testing.assert_allclose(rhs[5], fs.heading_rate_radps, atol=1e-12)
    # The flight-state rates agree with Eq. (4) and ERRATA items 2-3.
    v = np.linalg.norm(u, axis=1)
    np.testing.assert_allclose(fs.speed_rate_mps2, np.einsum("ij,ij->i", u, w) / v)


def test_small_angle_option_differs_little_at_small_alpha():
    rng = np.random.default_rng(RNG_SEED)
    u, w = _random_flight(100, rng)
    w *= 0.3
    exact = invert(u, w, VEH)
    approx = invert(u, w, VEH, small_angle=True)
    np.testing.assert_allclose(approx.alpha_rad, exact.alpha_rad, atol=2e-3)
    np.testing.assert_allclose(approx.thrust_n, exact.thrust_n, rtol=1e-2, atol=0.05)


def test_path_row_gradients_match_finite_differences():
    rng = np.random.default_rng(RNG_SEED)
    u, w = _random_flight(60, rng)
    va = VehicleArrays.stack([VEH], [60])
    G, Gu, Gw = path_rows(u, w, va)
    assert G.shape == (60, len(ROW_NAMES))
    h = 1e-6
    for a in range(3):
        d = np.zeros(3)
        d[a] = h
        fd_u = (path_rows(u + d, w, va, with_gradient=False) - path_rows(u - d, w, va, with_gradient=False)) / (2 * h)
        fd_w = (path_rows(u, w + d, va, with_gradient=False) - path_rows(u, w - d, va, with_gradient=False)) / (2 * h)
        np.testing.assert_allclose(Gu[:, :, a], fd_u, atol=1e-7)
        np.testing.assert_allclose(Gw[:, :, a], fd_w, atol=1e-7)


def test_flight_state_indexing():
    fs = invert(np.array([[25.0, 0, 0], [0, 25.0, 0]]), np.zeros((2, 3)), VEH)
    assert isinstance(fs[1], FlightState)
    assert fs[1].heading_rad == pytest.approx(math.pi / 2)


def test_integrating_eq1_with_inverted_controls_follows_the_case1_plan(case1_result, case1_problem):
    """Issue 2 item 4: within 1 m of the curve over the whole case-1 flight, every UAV."""
    T = case1_result.T_s
    for uav, P in zip(case1_problem.uavs, case1_result.control_points):
        traj = BezierTrajectory(P, T)

        def rhs(t, s):
            fs = traj.flight_state([t], uav.vehicle)
            return point_mass_rhs(s, fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0], uav.vehicle)

        b = uav.start
        s0 = [*b.position_m, b.speed_mps, b.flight_path_angle_rad, b.heading_rad]
        t_eval = np.linspace(0.0, T, 400)
        sol = solve_ivp(rhs, (0.0, T), s0, t_eval=t_eval, rtol=1e-10, atol=1e-8, method="DOP853")
        assert sol.success
        pos, _, _ = traj.sample(t_eval)
        err = np.linalg.norm(sol.y[:3].T - pos, axis=1)
        assert err.max() < 1.0, f"{uav.id}: integrated path leaves the curve by {err.max():.3f} m"
