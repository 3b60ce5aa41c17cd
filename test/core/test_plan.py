"""The plan as data: its end state, its restart at a new epoch, and its state in time.

References are independent of :mod:`bcbs_ros.core.bernstein`: each curve is rebuilt as a
power-basis polynomial from the hand-expanded Bernstein sum
p(tau) = sum_j C(n, j) tau^j (1 - tau)^(n - j) P_j (numpy.polynomial), whose derivatives
numpy computes on its own. The power basis loses digits fast with the degree, so the
references stay at degree 12 and below.
"""
import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from bcbs_ros.core.errors import InvalidInputError, PlanFormatError
from bcbs_ros.core.loiter import loiter_circle
from bcbs_ros.core.plan import FleetPlan, make_plan
from bcbs_ros.core.vehicle import Vehicle

T0_NS = 1_700_000_000_123_456_789  # a wall-clock epoch: ns digits a float would lose


def power_basis(P):
    """Per axis, the Polynomial in tau of the Bezier curve with control points P (n+1, 3)."""
    n = len(P) - 1
    tau, one_minus = Polynomial([0.0, 1.0]), Polynomial([1.0, -1.0])
    terms = [math.comb(n, j) * tau**j * one_minus**(n - j) for j in range(n + 1)]
    return [sum((terms[j] * P[j, a] for j in range(n + 1)), Polynomial([0.0])) for a in range(3)]


def at(polys, tau, order=0):
    return np.array([p.deriv(order)(tau) if order else p(tau) for p in polys])


def random_plan(rng, n_uavs=3, degree=7, T=120.0):
    P = rng.uniform(-2000.0, 2000.0, size=(n_uavs, degree + 1, 3))
    return FleetPlan(T0_NS, tuple(f"uav{k + 1}" for k in range(n_uavs)), P, T)


def test_final_state_is_the_end_point_and_the_derivative_of_the_curve_at_T():
    rng = np.random.default_rng(1)
    for degree in (1, 2, 6, 9, 12):
        plan = random_plan(rng, degree=degree, T=float(rng.uniform(5.0, 600.0)))
        for uid in plan.uav_ids:
            polys = power_basis(plan.control_points_of(uid))
            p, v = plan.final_state(uid)
            np.testing.assert_allclose(p, at(polys, 1.0), rtol=1e-9, atol=1e-6)
            # p'(T) = (dp/dtau)(1) / T
            np.testing.assert_allclose(v, at(polys, 1.0, 1) / plan.duration_s, rtol=1e-7, atol=1e-6)


def test_restart_at_is_the_parent_curve_on_its_remainder_at_seeded_random_times():
    rng = np.random.default_rng(2)
    for _ in range(20):
        plan = random_plan(rng, degree=int(rng.integers(2, 12)), T=float(rng.uniform(10.0, 300.0)))
        t_ns = plan.stamp_ns + int(rng.uniform(0.01, 0.99) * plan.duration_s * 1e9)
        rest = plan.restart_at(t_ns)
        assert rest.stamp_ns == t_ns and rest.uav_ids == plan.uav_ids and rest.degree == plan.degree
        assert rest.duration_s == pytest.approx(plan.duration_s - (t_ns - plan.stamp_ns) * 1e-9, rel=1e-12)
        s = rng.uniform(0.0, rest.duration_s, size=7)
        for uid in plan.uav_ids:
            parent = power_basis(plan.control_points_of(uid))
            tau_parent = ((t_ns - plan.stamp_ns) * 1e-9 + s) / plan.duration_s
            p, v, a = rest.trajectory_of(uid).sample(s)
            for k in range(len(s)):
                np.testing.assert_allclose(p[k], at(parent, tau_parent[k]), atol=1e-6)
                np.testing.assert_allclose(v[k], at(parent, tau_parent[k], 1) / plan.duration_s, atol=1e-6)
                np.testing.assert_allclose(a[k], at(parent, tau_parent[k], 2) / plan.duration_s**2, atol=1e-6)


@pytest.mark.parametrize("offset_s", [0.0, -1.0, 120.0, 500.0])
def test_restart_outside_the_open_plan_interval_is_refused(offset_s):
    plan = random_plan(np.random.default_rng(3), T=120.0)
    with pytest.raises(InvalidInputError):
        plan.restart_at(plan.stamp_ns + int(offset_s * 1e9))


def test_restart_leaving_less_than_the_shortest_plan_is_refused():
    plan = random_plan(np.random.default_rng(4), T=1.0)
    with pytest.raises(PlanFormatError):
        plan.restart_at(plan.end_ns - 100_000)  # 0.1 ms left


def level_plan(T=60.0, speed=25.0):
    """One UAV flying a straight level line east at ``speed``: P_j = (j speed T / n, 0, 3000)."""
    n = 5
    P = np.array([[j * speed * T / n, 0.0, 3000.0] for j in range(n + 1)])
    return make_plan(T0_NS, ("uav1",), [P], T)


def test_state_at_follows_the_curve_then_enters_the_loiter_continuously_at_T():
    vehicle = Vehicle()
    plan = level_plan()
    before = plan.state_at("uav1", plan.end_ns - 1_000, vehicle)  # 1 us either side of T
    after = plan.state_at("uav1", plan.end_ns + 1_000, vehicle)
    assert (before.mode, after.mode) == ("plan", "loiter")
    np.testing.assert_allclose(before.position_m, [25.0 * 60.0, 0.0, 3000.0], atol=25.0 * 2e-6)
    np.testing.assert_allclose(before.velocity_mps, [25.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(after.position_m, before.position_m, atol=25.0 * 3e-6)
    np.testing.assert_allclose(after.velocity_mps, before.velocity_mps, atol=1e-3)


def test_state_at_on_the_loiter_is_the_level_circle_at_the_final_speed():
    vehicle = Vehicle()
    plan = level_plan()
    circle = loiter_circle([1500.0, 0.0, 3000.0], [25.0, 0.0, 0.0], vehicle)
    for s in (1.0, 17.3, 250.0):
        state = plan.state_at("uav1", plan.end_ns + int(s * 1e9), vehicle)
        assert state.mode == "loiter"
        assert np.linalg.norm(state.position_m - circle.center_m) == pytest.approx(circle.radius_m, rel=1e-9)
        assert np.linalg.norm(state.velocity_mps) == pytest.approx(25.0, rel=1e-9)
        assert state.position_m[2] == pytest.approx(3000.0) and state.velocity_mps[2] == 0.0
        # Centripetal: a = -V^2 / R toward the centre.
        toward = (circle.center_m - state.position_m) / circle.radius_m
        np.testing.assert_allclose(state.acceleration_mps2, 25.0**2 / circle.radius_m * toward, atol=1e-9)


def test_state_before_the_epoch_is_the_start_of_the_curve():
    plan = level_plan()
    state = plan.state_at("uav1", plan.stamp_ns - 5 * 10**9, Vehicle())
    assert state.mode == "plan"
    np.testing.assert_allclose(state.position_m, [0.0, 0.0, 3000.0], atol=1e-12)


def test_flight_keeps_its_loiter_circle_across_calls():
    flight = level_plan().flight_of("uav1", Vehicle())
    assert flight.loiter is flight.loiter


def test_make_plan_elevates_lower_degrees_without_changing_the_curve():
    rng = np.random.default_rng(5)
    rows = [rng.uniform(-100.0, 100.0, size=(d + 1, 3)) for d in (3, 6)]
    plan = make_plan(T0_NS, ("a", "b"), rows, 30.0)
    assert plan.degree == 6
    tau = rng.uniform(0.0, 1.0, size=5)
    for k, uid in enumerate(("a", "b")):
        ref = power_basis(rows[k])
        p, _, _ = plan.trajectory_of(uid).sample(tau * 30.0)
        np.testing.assert_allclose(p, np.array([at(ref, x) for x in tau]), atol=1e-9)
