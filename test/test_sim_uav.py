"""The simulator's control law and integrator, without ROS processes."""
import math
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("rclpy")

from bcbs_ros.core.dynamics import invert, point_mass_rhs  # noqa: E402
from bcbs_ros.core.scenario import load_scenario  # noqa: E402
from bcbs_ros.core.solver import solve  # noqa: E402
from bcbs_ros.core.trajectory import BezierTrajectory  # noqa: E402
from bcbs_ros.core.vehicle import Vehicle  # noqa: E402
from bcbs_ros.ros import codec  # noqa: E402
from bcbs_ros.ros.sim_uav import SetpointAgeRecord, control_law, rk4_step, velocity_of  # noqa: E402

V = Vehicle()


def test_rk4_matches_a_steady_level_turn_in_closed_form():
    # Level coordinated turn at bank phi: psi_dot = g tan(phi) / v, constant speed.
    v, phi = 25.0, math.radians(15.0)
    fs = invert([v, 0, 0], [0, v * V.gravity_mps2 * math.tan(phi) / v, 0], V)
    u = (fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0])
    s = np.array([0.0, 0.0, 3000.0, v, 0.0, 0.0])
    for _ in range(500):
        s = rk4_step(s, u, 0.02, V)
    r = V.gravity_mps2 * math.tan(phi) / v
    expected = [v / r * math.sin(r * 10.0), v / r * (1 - math.cos(r * 10.0)), 3000.0]
    np.testing.assert_allclose(s[:3], expected, atol=1e-6)
    np.testing.assert_allclose(s[3:5], [v, 0.0], atol=1e-9)


def test_on_the_trajectory_the_law_returns_the_feedforward_exactly():
    state = np.array([10.0, 20.0, 3000.0, 25.0, 0.05, 1.0])
    vel = velocity_of(state)
    acc = np.array([0.3, -0.4, 0.1])
    fs = invert(vel, acc, V)
    sp = codec.Setpoint(0, state[:3].copy(), vel, acc, 1.0, 0.05)
    ff = codec.Feedforward(0, fs.thrust_n[0] + 0.01, fs.alpha_rad[0], fs.phi_rad[0])
    u = control_law(state, sp, ff, 0, V, 0.16, 0.8)
    np.testing.assert_allclose(u, [ff.thrust_n, ff.alpha_rad, ff.phi_rad], atol=1e-12)


def test_controls_saturate_at_the_vehicle_limits():
    state = np.array([0.0, 0.0, 3000.0, 25.0, 0.0, 0.0])
    sp = codec.Setpoint(0, np.array([0.0, 5000.0, 3000.0]), velocity_of(state), np.zeros(3), 0.0, 0.0)
    u = control_law(state, sp, None, 0, V, 0.16, 0.8)
    assert abs(u[2]) == pytest.approx(V.phi_max_rad) and abs(u[1]) <= V.alpha_max_rad
    assert V.thrust_min_n <= u[0] <= V.thrust_max_n


def test_no_command_means_straight_flight_on_the_current_velocity():
    state = np.array([0.0, 0.0, 3000.0, 25.0, 0.1, 0.7])
    u = control_law(state, None, None, 0, V, 0.16, 0.8)
    np.testing.assert_allclose(point_mass_rhs(state, *u, V)[3:], 0.0, atol=1e-9)


def test_closed_loop_tracks_the_case1_plan_with_held_commands():
    """Commands at 5 Hz (held, extrapolated), RK4 at 10 Hz: the test fleet's rates."""
    problem = load_scenario("case1")
    for uid, worst in held_command_flight(problem):
        assert worst < 0.5, (uid, worst)


def held_command_flight(problem):
    """Each UAV of ``problem``'s plan flown from its start by the law, commands at 5 Hz
    (held), RK4 at 10 Hz, in the problem's wind: [(id, worst |planned - flown| m)]."""
    wind = np.array(problem.wind_mps)
    result = solve(problem)
    assert result.success
    out = []
    for k, uav in enumerate(problem.uavs):
        traj = BezierTrajectory(result.control_points[k], result.T_s)
        b = uav.start
        s = np.array([*b.position, b.speed_mps, b.flight_path_angle_rad, b.heading_rad])
        worst, sp, ff = 0.0, None, None
        for step in range(int(result.T_s / 0.1)):
            t = step * 0.1
            if step % 2 == 0:
                p, v, a = traj.sample(t)
                fs = invert(v, a, uav.vehicle, wind_mps=wind)
                ns = int(round(t * 1e9))
                sp = codec.Setpoint(ns, p[0], v[0], a[0], 0.0, 0.0)
                ff = codec.Feedforward(ns, fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0])
            u = control_law(s, sp, ff, int(round(t * 1e9)), uav.vehicle, 0.16, 0.8, wind)
            s = rk4_step(s, u, 0.1, uav.vehicle, wind)
            worst = max(worst, float(np.linalg.norm(traj.sample(t + 0.1)[0][0] - s[:3])))
        out.append((uav.id, worst))
    return out


def test_the_setpoint_age_record_reports_each_window_worth_logging_once():
    rec = SetpointAgeRecord(window_s=1.0, log_s=0.05)
    ms = 1_000_000
    # One window at 20 ms ages and 20 ms ticks: nothing to log.
    assert [rec.step(t * 20 * ms, 20 * ms, 20 * ms) for t in range(50)] == [None] * 50
    # The step at 1.0 s closes it (quiet) and opens the next, where one setpoint is 250 ms
    # old and one tick came 300 ms late; the step that closes that window has age 10 ms,
    # so a closing step counted in the old window would not change its maximum.
    assert rec.step(1000 * ms, 10 * ms, 20 * ms) is None
    assert rec.step(1300 * ms, 250 * ms, 20 * ms) is None
    assert rec.step(1320 * ms, -30 * ms, 300 * ms) is None  # a late tick: the setpoint is newer
    assert rec.step(2000 * ms, 10 * ms, 20 * ms) == (
        "setpoint age up to 250 ms at t = 1.30 s, tick gap up to 300 ms at t = 1.32 s, "
        "0 steps without a setpoint (ROS time, window from 1.00 s)")
    # Steps without a setpoint are logged even when nothing is late.
    assert rec.step(2100 * ms, None, 20 * ms) is None
    # ROS time reset: the open window is closed with what it had, a new one starts.
    assert rec.step(5 * ms, 20 * ms, 20 * ms) == (
        "setpoint age up to 10 ms at t = 2.00 s, tick gap up to 20 ms at t = 2.00 s, "
        "1 steps without a setpoint (ROS time, window from 2.00 s)")
    # At exit the open window is flushed once.
    assert rec.step(25 * ms, 400 * ms, 20 * ms) is None
    assert rec.flush() == ("setpoint age up to 400 ms at t = 0.03 s, tick gap up to 20 ms at "
                           "t = 0.01 s, 0 steps without a setpoint (ROS time, window from 0.01 s)")
    assert rec.flush() is None
    only_missing = SetpointAgeRecord(window_s=1.0)
    only_missing.step(0, None, 20 * ms)
    assert only_missing.flush().startswith("no setpoint, tick gap up to 20 ms")


WIND = np.array([8.0, -3.0, 0.0])


def test_rk4_in_wind_is_the_air_relative_turn_drifted_by_the_wind():
    # The same steady turn through the air mass; over the ground the air mass moves by w t.
    v, phi = 25.0, math.radians(15.0)
    fs = invert([v, 0, 0], [0, v * V.gravity_mps2 * math.tan(phi) / v, 0], V)  # still air: v is air-relative
    u = (fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0])
    s = np.array([0.0, 0.0, 3000.0, v, 0.0, 0.0])
    for _ in range(500):
        s = rk4_step(s, u, 0.02, V, WIND)
    r = V.gravity_mps2 * math.tan(phi) / v
    expected = np.array([v / r * math.sin(r * 10.0), v / r * (1 - math.cos(r * 10.0)), 3000.0]) + WIND * 10.0
    np.testing.assert_allclose(s[:3], expected, atol=1e-6)
    np.testing.assert_allclose(s[3:5], [v, 0.0], atol=1e-9)
    np.testing.assert_allclose(velocity_of(s, WIND) - velocity_of(s), WIND, atol=1e-12)


def test_in_wind_on_the_trajectory_the_law_returns_the_feedforward_exactly():
    state = np.array([10.0, 20.0, 3000.0, 25.0, 0.05, 1.0])
    ground = velocity_of(state, WIND)
    acc = np.array([0.3, -0.4, 0.1])
    fs = invert(ground, acc, V, wind_mps=WIND)
    sp = codec.Setpoint(0, state[:3].copy(), ground, acc, 1.0, 0.05)
    ff = codec.Feedforward(0, fs.thrust_n[0] + 0.01, fs.alpha_rad[0], fs.phi_rad[0])
    u = control_law(state, sp, ff, 0, V, 0.16, 0.8, WIND)
    np.testing.assert_allclose(u, [ff.thrust_n, ff.alpha_rad, ff.phi_rad], atol=1e-12)
    # Straight flight without commands holds the air velocity: no air-relative acceleration.
    u0 = control_law(state, None, None, 0, V, 0.16, 0.8, WIND)
    np.testing.assert_allclose(point_mass_rhs(state, *u0, V, wind_mps=WIND)[3:], 0.0, atol=1e-9)


def test_closed_loop_in_wind_tracks_the_case1_plan_made_for_that_wind():
    """Case 1 planned in an 8 m/s wind and flown in it, the feedforward inverted with the
    plan's wind, commands at 5 Hz and RK4 at 10 Hz as above; the sim starts from the
    problem's air-relative start states."""
    problem = replace(load_scenario("case1"), wind_mps=(0.0, -8.0, 0.0))
    for uid, worst in held_command_flight(problem):
        assert worst < 0.5, (uid, worst)
