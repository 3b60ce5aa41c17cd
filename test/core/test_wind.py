"""Wind: air-relative dynamics under ground-relative plans (issue 13, the core)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from bcbs_ros.core.dynamics import invert, point_mass_rhs
from bcbs_ros.core.errors import InvalidInputError, PlanFormatError
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.plan import FleetPlan, make_plan
from bcbs_ros.core.solver import solve
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.core.verify import dense_margins
from bcbs_ros.core.wind import (ZERO_WIND, air_velocity, check_wind, ground_speed_along, ground_velocity,
                                speed_ranges)
from core_cases import make_case1
from reference import curve_at_times, inversion

VEH = Vehicle()
#: 10 m/s from each of the 8 compass directions (the wind blows toward its angle).
WINDS_10 = [(10.0 * math.cos(math.radians(a)), 10.0 * math.sin(math.radians(a)), 0.0) for a in range(0, 360, 45)]


@pytest.fixture(scope="module")
def case1_in_wind():
    """Case 1 solved in each of the 8 winds of 10 m/s: {wind: (problem, result)}."""
    out = {}
    for w in WINDS_10:
        problem = make_case1().with_changes(wind_mps=w)
        out[w] = (problem, solve(problem))
    return out


# ------------------------------------------------------------------ refusals

@pytest.mark.parametrize("bad, words", [
    ((math.nan, 0.0, 0.0), "finite"), ((0.0, math.inf, 0.0), "finite"), ((1.0, 2.0), "3 numbers"),
    ([[1.0, 2.0, 3.0]], "3 numbers"), ("east", "3 numbers"), ((18.0, 0.0, 0.0), "v_min"),
    ((0.0, 15.0, 12.0), "v_min"),
])
def test_check_wind_refuses_bad_vectors_naming_field_and_value(bad, words):
    with pytest.raises(InvalidInputError) as exc:
        check_wind(bad, VEH, field="wind_mps")
    assert exc.value.field == "wind_mps" and words in exc.value.reason
    assert "wind_mps = " in str(exc.value)


def test_check_wind_accepts_a_wind_just_below_v_min_as_read_only_vector():
    w = check_wind([0.0, 17.99, 0.0], VEH)
    assert w.shape == (3,) and not w.flags.writeable
    assert ZERO_WIND.shape == (3,) and not ZERO_WIND.flags.writeable and not ZERO_WIND.any()


def test_problem_refuses_a_wind_at_the_slowest_v_min_and_keeps_a_good_one():
    slow = make_case1()
    with pytest.raises(InvalidInputError, match="v_min") as exc:
        slow.with_changes(wind_mps=(0.0, -18.0, 0.0))
    assert exc.value.field == "wind_mps"
    p = slow.with_changes(wind_mps=[3, 4, 0])
    assert p.wind_mps == (3.0, 4.0, 0.0) and np.array_equal(p.wind, [3.0, 4.0, 0.0])
    assert p.with_changes(nodes=50).wind_mps == (3.0, 4.0, 0.0)  # other changes keep it


def test_plan_refuses_non_finite_or_huge_wind_with_plan_format_error():
    P = np.zeros((1, 4, 3))
    P[0, :, 0] = [0.0, 100.0, 200.0, 300.0]
    for bad, field in (((math.nan, 0, 0), "wind_mps[0]"), ((0, 1e3, 0), "wind_mps[1]"), ((1, 2), "wind_mps")):
        with pytest.raises(PlanFormatError) as exc:
            FleetPlan(0, ("a",), P, 10.0, bad)
        assert exc.value.field == field


# ------------------------------------------------------------------ closed forms

def test_air_and_ground_velocity_are_inverse_shifts():
    rng = np.random.default_rng(7)
    v = rng.normal(size=(5, 3)) * 20
    w = np.array([3.0, -4.0, 0.5])
    np.testing.assert_array_equal(air_velocity(v, w), v - w)
    np.testing.assert_allclose(ground_velocity(air_velocity(v, w), w), v, atol=1e-12)


def test_ground_speed_along_solves_the_wind_triangle():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(20, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    w = np.array([6.0, -7.0, 1.0])
    vg = ground_speed_along(d, 25.0, w)
    np.testing.assert_allclose(np.linalg.norm(vg[:, None] * d - w, axis=1), 25.0, rtol=1e-12)
    assert np.all(vg > 0)
    assert ground_speed_along(np.array([1.0, 0, 0]), 25.0, (10.0, 0, 0)) == pytest.approx(35.0)
    assert ground_speed_along(np.array([-1.0, 0, 0]), 25.0, (10.0, 0, 0)) == pytest.approx(15.0)


def test_straight_flight_in_wind_is_still_air_flight_at_the_air_velocity():
    """A constant ground velocity v_a + w needs the controls of still-air flight at v_a."""
    va = np.array([[20.0, 15.0, 0.0]])
    w = np.array([-6.0, 4.0, 0.0])
    in_wind = invert(va + w, np.zeros((1, 3)), VEH, wind_mps=w)
    still = invert(va, np.zeros((1, 3)), VEH)
    assert in_wind.speed_mps[0] == pytest.approx(25.0, rel=1e-12)
    assert in_wind.heading_rad[0] == pytest.approx(math.atan2(15.0, 20.0), rel=1e-12)
    for name in ("thrust_n", "alpha_rad", "phi_rad", "flight_path_angle_rad"):
        np.testing.assert_allclose(getattr(in_wind, name), getattr(still, name), rtol=1e-12, atol=1e-15)


def test_forward_model_adds_the_wind_to_the_position_rate_only():
    s = np.array([0.0, 0.0, 1000.0, 25.0, 0.1, 0.7])
    w = np.array([5.0, -3.0, 0.5])
    still = point_mass_rhs(s, 3.0, 0.05, 0.2, VEH)
    windy = point_mass_rhs(s, 3.0, 0.05, 0.2, VEH, wind_mps=w)
    np.testing.assert_allclose(windy[:3], still[:3] + w, rtol=1e-15)
    np.testing.assert_array_equal(windy[3:], still[3:])
    many = point_mass_rhs(np.stack([s, s], axis=1), 3.0, 0.05, 0.2, VEH, wind_mps=w)
    np.testing.assert_allclose(many[:, 1], windy, rtol=1e-15)


def test_zero_wind_is_bit_identical_to_still_air():
    rng = np.random.default_rng(11)
    u = rng.normal(size=(50, 3)) * 3 + [25.0, 0.0, 0.0]
    a = rng.normal(size=(50, 3))
    for zero in (ZERO_WIND, (0.0, 0.0, 0.0), [0, 0, 0]):
        a0, a1 = invert(u, a, VEH), invert(u, a, VEH, wind_mps=zero)
        for name in a0.__dataclass_fields__:
            assert np.array_equal(getattr(a0, name), getattr(a1, name)), name
        s = np.array([0.0, 0.0, 1000.0, 25.0, 0.1, 0.7])
        assert np.array_equal(point_mass_rhs(s, 3.0, 0.05, 0.2, VEH), point_mass_rhs(s, 3.0, 0.05, 0.2, VEH, wind_mps=zero))
    still = make_case1()
    zero = still.with_changes(wind_mps=(0.0, 0.0, 0.0))
    assert zero == still
    r0, r1 = solve(still), solve(zero)
    assert r0.T_s == r1.T_s
    for P0, P1 in zip(r0.control_points, r1.control_points):
        assert np.array_equal(P0, P1)


# ------------------------------------------------------------------ the plan in wind

def test_fixed_control_points_take_the_ground_velocity_at_both_ends(case1_in_wind):
    for w, (problem, result) in case1_in_wind.items():
        for u, P in zip(problem.uavs, result.control_points):
            n, T = P.shape[0] - 1, result.T_s
            np.testing.assert_allclose(n * (P[1] - P[0]) / T, u.start.velocity + w, atol=1e-9)
            np.testing.assert_allclose(n * (P[-1] - P[-2]) / T, u.goal.velocity + w, atol=1e-9)


def test_case1_is_certified_in_10_mps_from_8_directions_with_airspeed_in_limits(case1_in_wind):
    still_T = solve(make_case1()).T_s
    for w, (problem, result) in case1_in_wind.items():
        assert result.success and result.safe, (w, result.message)
        assert result.T_s > still_T  # any wind lengthens a minimum-time case-1 plan
        speeds = speed_ranges(result.control_points, result.T_s, w)
        tol = 1e-6 * VEH.v_max_mps
        assert VEH.v_min_mps - tol <= speeds.air_min_mps and speeds.air_max_mps <= VEH.v_max_mps + tol
        # The ground speed leaves the airspeed band: the limits were applied to the air.
        assert speeds.ground_max_mps > VEH.v_max_mps + 1.0 or speeds.ground_min_mps < VEH.v_min_mps - 1.0


def test_dense_margins_are_those_of_the_air_relative_state(case1_in_wind):
    problem, result = case1_in_wind[WINDS_10[1]]
    tau, margins, _, _ = dense_margins(problem, result.T_s, result.control_points, samples=301)
    w = np.array(problem.wind_mps)
    for k, P in enumerate(result.control_points):
        ref = curve_at_times(P, result.T_s, tau * result.T_s)
        airspeed = np.linalg.norm(ref.v - w, axis=1)
        np.testing.assert_allclose(margins[k, :, 0], airspeed - VEH.v_min_mps, atol=1e-9)
        np.testing.assert_allclose(margins[k, :, 1], VEH.v_max_mps - airspeed, atol=1e-9)


def test_the_start_in_wind_is_flown_above_v_min_for_a_downwind_uav():
    problem = make_case1().with_changes(wind_mps=(10.0, 0.0, 0.0))
    T0, cps = initial_guess(problem)
    for axes in cps:
        P = np.stack([np.asarray(a) for a in axes], axis=1)
        v = curve_at_times(P, T0, np.linspace(0.0, T0, 401)).v
        assert np.linalg.norm(v - problem.wind, axis=1).min() > VEH.v_min_mps - 1.0


@pytest.mark.parametrize("wind", WINDS_10, ids=[f"{a}deg" for a in range(0, 360, 45)])
def test_integrating_eq1_in_wind_with_the_inverted_controls_follows_the_plan(case1_in_wind, wind):
    """Issue 13 target: within 1 m over the whole case-1 flight, 10 m/s from 8 directions.
    Controls from test/reference.py's inversion of the air-relative velocity; the forward
    model integrates the air-relative state and adds the wind to the position rate. The
    controls are inverted once on a fine grid and interpolated by cubic splines (smooth
    controls, 0.03 s steps: interpolation errors far below the 1 m bound)."""
    problem, result = case1_in_wind[wind]
    w = np.array(wind)
    T = result.T_s
    for uav, P in zip(problem.uavs, result.control_points):
        grid = np.linspace(0.0, T, 8001)
        ref = curve_at_times(P, T, grid)
        controls = CubicSpline(grid, np.stack(inversion(ref.v - w, ref.a, uav.vehicle), axis=1))

        def rhs(t, s, controls=controls, vehicle=uav.vehicle):
            thrust, alpha, phi = controls(t)
            return point_mass_rhs(s, thrust, alpha, phi, vehicle, wind_mps=w)

        b = uav.start  # air-relative speed and angles, ground position
        s0 = [*b.position_m, b.speed_mps, b.flight_path_angle_rad, b.heading_rad]
        t_eval = np.linspace(0.0, T, 300)
        sol = solve_ivp(rhs, (0.0, T), s0, t_eval=t_eval, rtol=1e-9, atol=1e-8, method="DOP853")
        assert sol.success
        pos = BezierTrajectory(P, T).sample(t_eval)[0]
        err = np.linalg.norm(sol.y[:3].T - pos, axis=1)
        assert err.max() < 1.0, f"{uav.id} in {wind}: integrated path leaves the curve by {err.max():.3f} m"


# ------------------------------------------------------------------ plan data

def test_plan_carries_its_wind_through_same_as_restart_and_make_plan():
    P = np.array([[[0.0, 0.0, 1000.0], [800.0, 0.0, 1000.0], [1600.0, 0.0, 1000.0], [2400.0, 0.0, 1000.0]]])
    calm = make_plan(10**9, ["a"], list(P), 100.0)
    windy = make_plan(10**9, ["a"], list(P), 100.0, wind_mps=(4.0, 0.0, 0.0))
    assert np.array_equal(calm.wind_mps, ZERO_WIND) and not windy.wind_mps.flags.writeable
    assert not calm.same_as(windy) and windy.same_as(make_plan(10**9, ["a"], list(P), 100.0, wind_mps=[4, 0, 0]))
    later = windy.restart_at(10**9 + 40 * 10**9)
    assert np.array_equal(later.wind_mps, [4.0, 0.0, 0.0])


def test_the_loiter_of_a_plan_in_wind_is_flown_at_the_final_airspeed():
    T = 100.0
    P = np.array([[[0.0, 0.0, 1000.0], [800.0, 0.0, 1000.0], [1600.0, 0.0, 1000.0], [2400.0, 0.0, 1000.0]]])
    w = np.array([0.0, 6.0, 0.0])
    plan = make_plan(0, ["a"], list(P), T, wind_mps=w)
    flight = plan.flight_of("a", VEH)
    v_end = 3 * (P[0, -1] - P[0, -2]) / T
    assert flight.loiter.speed_mps == pytest.approx(np.linalg.norm(v_end - w), rel=1e-12)
    for s in (1.0, 37.0, 250.0):
        state = flight.state_at(int((T + s) * 1e9))
        assert state.mode == "loiter"
        assert np.linalg.norm(state.velocity_mps - w) == pytest.approx(flight.loiter.speed_mps, rel=1e-9)
