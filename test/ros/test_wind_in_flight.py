"""Wind end to end (issue 13), every node its own process: a short case-1-like mission
planned and flown in an 8 m/s wind; each bad wind input refused with the wind and the plan
in force kept; the heartbeat's wind warning; the follower's feedforward in the plan's wind."""
import math
from dataclasses import replace

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from reference import curve_at_times, envelope_curve, inversion
from ros_fleet import Recorder, case1, fleet, follower_io, goals_of, set_parameter

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.ros import codec, qos
from bcbs_ros.ros.follower import _Active

ERROR, WARN, OK = 2, 1, 0
#: The wind of the tests, ENU m/s: 8 m/s from the north (a tailwind for uav1, which flies south).
WIND = (0.0, -8.0, 0.0)
#: Tracking allowance on the separation from odometry, m (as test_closed_loop.py).
TRACKING_ALLOWANCE_M = 10.0
#: Wall seconds allowed per sim second beyond the nominal speed-up (a loaded 2-core CI).
SLACK = 4.0
#: Sim seconds per wall second of the closed-loop flight: the followers run at their
#: default 50 Hz here, ten times the other closed-loop tests' rate, so a lower speed-up
#: than theirs keeps a loaded machine from starving them (late setpoints are tracking
#: error that the flight does not have).
SPEEDUP = 2.0


def short_mission(scale=0.4):
    """Case 1 shrunk horizontally and in climb by ``scale`` (a 1.2 km circle, 400 m of
    climb): the same crossing at the centre, a plan of about 95 s in WIND."""
    problem = case1()
    uavs = []
    for u in problem.uavs:
        start = replace(u.start, position_m=tuple(np.multiply(u.start.position_m, [scale, scale, 1.0])))
        g = np.asarray(u.goal.position_m)
        goal = replace(u.goal, position_m=(g[0] * scale, g[1] * scale, 3000.0 + (g[2] - 3000.0) * scale))
        uavs.append(replace(u, start=start, goal=goal))
    return replace(problem, uavs=tuple(uavs), wind_mps=WIND)


def wind_text(w):
    return ",".join(f"{x:.3f}" for x in w)


def test_a_plan_in_an_8_mps_wind_planned_with_it_arrives_together_separated_and_tracked(launch, probe):
    problem = short_mission()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids)
    # The followers at their default rate (50 Hz), as the tracking target says.
    with fleet(launch, problem, speedup=1.0, recorder=rec, sim_extra={"wind_mps": list(WIND)},
               follower_params={u: {"rate_hz": 50.0, "wind_mps": list(WIND)} for u in ids},
               planner_params={"start_delay_s": 4.0, "wind_mps": list(WIND)}) as procs:
        rec.wait_odometry()
        # The simulators start at their air-relative start states: odometry is ground velocity.
        for u in problem.uavs:
            np.testing.assert_allclose(rec.odom[u.id][0].velocity_mps, u.start.velocity + WIND, atol=1e-6)
        positions, velocities = goals_of(problem)  # air-relative goal velocities
        rec.trigger(ids, positions, velocities)
        level, message, kv = rec.wait_answer(1)
        assert level == OK, message
        assert kv["wind_mps"] == wind_text(WIND)
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the plan")[-1]
        np.testing.assert_array_equal(plan.wind_mps, WIND)
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        t0, T = plan.stamp_ns, plan.duration_s
        rec.wait_sim_time(t0 + int((T + 5.0) * 1e9), 60.0 + SLACK * (T + 20.0) / SPEEDUP)
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"
        beat = rec.heartbeats[-1]
        assert beat[0] == OK and beat[2]["wind_change_mps"] == "0.000", beat
    arrivals = [rec.arrival(u.id, u.goal.position, t0, t0 + int((T + 5.0) * 1e9)) for u in problem.uavs]
    times, misses = [a[0] for a in arrivals], [a[1] for a in arrivals]
    sep = rec.min_separation(t0, t0 + int(T * 1e9))
    errors = [rec.tracking_error(u, t0, t0 + int(T * 1e9)) for u in ids]
    print(f"wind {WIND} m/s: T = {T:.3f} s, arrival spread {max(times) - min(times):.3f} s, miss {max(misses):.2f} m, "
          f"min separation {sep:.1f} m, tracking error {max(errors):.3f} m")
    assert max(times) - min(times) <= 1.0, arrivals
    assert abs(np.mean(times) - (t0 * 1e-9 + T)) < 1.0, arrivals
    assert max(misses) <= 10.0, arrivals
    assert sep >= problem.separation_m - TRACKING_ALLOWANCE_M, sep
    assert max(errors) <= 2.0, errors


def test_each_bad_wind_input_is_refused_and_the_wind_and_plan_in_force_stay(launch, probe):
    problem = short_mission()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    wind_pub = probe.publisher("/fleet/wind", Vector3Stamped, qos.WIND)
    with fleet(launch, problem, followers=False, speedup=1.0, sim_extra={"wind_mps": list(WIND)},
               planner_params={"start_delay_s": 10.0, "wind_mps": list(WIND)}):
        rec.wait_odometry()
        positions, velocities = goals_of(problem)
        rec.trigger(ids, positions, velocities)
        assert rec.wait_answer(1)[0] == OK
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the first plan")[-1]
        stamp = f"{plan.stamp_ns * 1e-9:.9f}"
        probe.wait_for(lambda: wind_pub.get_subscription_count() >= 1, 30.0, "the planner's /fleet/wind reader")

        def refusals():
            return [d for d in rec.diags if d[2].get("event") == "wind_refused"]

        def beat_after(n_beats):
            return probe.wait_for(lambda: len(rec.heartbeats) > n_beats and rec.heartbeats, 10.0, "a heartbeat")[-1]

        bad_frame = codec.encode_wind(probe.now_ns(), (1.0, 0.0, 0.0), frame="odom")
        nan = codec.encode_wind(probe.now_ns(), (1.0, 0.0, 0.0))
        nan.vector.y = math.nan
        too_strong = codec.encode_wind(probe.now_ns(), (0.0, 18.0, 0.0))  # |w| = v_min
        cases = [("another frame", bad_frame, ["header.frame_id = 'odom': must be 'map'"]),
                 ("NaN", nan, ["vector", "finite"]),
                 ("|w| at v_min", too_strong, ["/fleet/wind vector", "must be below the vehicle's v_min = 18"])]
        for k, (label, msg, words) in enumerate(cases):
            wind_pub.publish(msg)
            level, message, kv = probe.wait_for(lambda: len(refusals()) > k and refusals(), 10.0, label)[-1]
            assert level == ERROR, (label, message)
            for w in words:
                assert w in message, (label, w, message)
            assert "the wind in force (0.000,-8.000,0.000) m/s and the plan in force kept" in message, message
            assert kv["plan_stamp"] == stamp and kv["wind_mps"] == wind_text(WIND), (label, kv)
        # The parameter refuses the same, with the reason; the old value stays.
        for label, value, words in (("NaN", [0.0, math.nan, 0.0], ["finite"]),
                                    ("|w| above v_min", [20.0, 0.0, 0.0], ["wind_mps", "v_min = 18"])):
            result = set_parameter(probe, "planner", "wind_mps", value)
            assert not result.successful, label
            for w in words:
                assert w in result.reason, (label, w, result.reason)
        # A goal whose airspeed is outside the limits: refused, naming the trigger's field.
        fast = velocities.copy()
        fast[0] = fast[0] / np.linalg.norm(fast[0]) * 33.0
        rec.trigger(ids, positions, fast)
        level, message, kv = rec.wait_answer(2)
        assert level == ERROR and "points[0].velocities[0].linear = '33.00 m/s'" in message, message
        n = len(rec.heartbeats)
        beat = beat_after(n)
        assert beat[0] == OK and beat[2]["wind_mps"] == wind_text(WIND) and beat[2]["plan_stamp"] == stamp, beat
        # A valid estimate 5 m/s off the plan's wind: taken, no replan, and the heartbeat warns.
        wind_pub.publish(codec.encode_wind(probe.now_ns(), (3.0, -4.0, 0.0)))
        beat = probe.wait_for(lambda: rec.heartbeats and rec.heartbeats[-1][2]["wind_mps"] == "3.000,-4.000,0.000"
                              and rec.heartbeats[-1], 10.0, "the new estimate in the heartbeat")
        level, message, kv = beat
        assert level == WARN and kv["wind_change_mps"] == "5.000" and kv["plan_wind_mps"] == wind_text(WIND), beat
        assert "differs from the plan in force's wind (0.000,-8.000,0.000) m/s by 5.00 m/s" in message, message
        assert len(rec.plans) == 1 and kv["plan_stamp"] == stamp
        # The next trigger is planned with the estimate in force and says so.
        rec.trigger(ids, positions, velocities)
        level, message, kv = rec.wait_answer(3)
        assert level == OK and kv["wind_mps"] == "3.000,-4.000,0.000", message
        second = probe.wait_for(lambda: len(rec.plans) >= 2 and rec.plans, 30.0, "the second plan")[-1]
        np.testing.assert_array_equal(second.wind_mps, (3.0, -4.0, 0.0))
        assert not rec.bad_plans, rec.bad_plans


UID = "uav1"
RATE_HZ = 20.0
#: A plan of 12 s in a 6 m/s wind from the south-west, the follower's airframe Table 2.
FF_WIND = np.array([4.0, 4.0, 0.5])
DEGREE, T_S = 6, 12.0
START_M, AIR_VELOCITY_MPS = np.array([0.0, 0.0, 3000.0]), np.array([24.0, 0.0, 1.0])
SEED = 19
LOITER_S = 4.0
#: |follower - reference| of thrust (N) and angles (rad): float64 by other routes.
TOL_THRUST, TOL_ANGLE = 1e-6, 1e-8


def test_feedforward_in_wind_is_the_inversion_of_the_air_relative_velocity(launch, wall_probe):
    """Every feedforward sample against :func:`reference.inversion` of the air velocity
    v - w and acceleration of the probe's own evaluation of the setpoint at its stamp, on
    the curve and on the ground-fixed loiter after T."""
    probe, vehicle = wall_probe, Vehicle()
    setpoints, ffs, odom_pub, plan_pub = follower_io(probe, UID)
    # A curve through the air within the envelope, carried over the ground by the wind:
    # p(t) = p_air(t) + w t, i.e. P_j + w T j / n (Bezier curves are affine in their points).
    air = envelope_curve(START_M, AIR_VELOCITY_MPS, T_S,
                         np.random.default_rng(SEED).normal(size=(DEGREE + 1, 3)) * 100.0, vehicle)
    P = air + np.outer(np.arange(DEGREE + 1) / DEGREE, FF_WIND * T_S)
    with launch("follower", {"uav_id": UID, "rate_hz": RATE_HZ}):
        def holding():
            if not ffs:
                odom_pub.publish(codec.encode_odometry(probe.now_ns(), UID, [-500.0, 0.0, 3000.0, 25.0, 0.0, 0.0]))
            return len(ffs) >= 3
        probe.wait_for(holding, 60.0, "the follower's feedforward in hold")
        plan = make_plan(probe.now_ns() + 2_000_000_000, (UID,), [P], T_S, wind_mps=FF_WIND)
        plan_pub.publish(codec.plan_to_msg(plan))
        end_ns = plan.stamp_ns + int((T_S + LOITER_S) * 1e9)
        probe.wait_for(lambda: ffs and ffs[-1].stamp_ns >= end_ns, 60.0 + T_S + LOITER_S, "the loiter after T")

    paired = [(f, setpoints[f.stamp_ns]) for f in ffs if f.stamp_ns in setpoints]
    on_plan = [(f, s) for f, s in paired if plan.stamp_ns <= f.stamp_ns <= plan.stamp_ns + int(T_S * 1e9)]
    loiter = [(f, s) for f, s in paired if f.stamp_ns > plan.stamp_ns + int(T_S * 1e9)]
    assert len(on_plan) >= 0.25 * RATE_HZ * T_S and len(loiter) >= 0.25 * RATE_HZ * LOITER_S, \
        (len(on_plan), len(loiter))

    def check(pairs, v, a, what):
        thrust, alpha, roll = inversion(v - FF_WIND, a, vehicle)
        got = np.array([[f.thrust_n, f.alpha_rad, f.phi_rad] for f, _ in pairs])
        err = np.abs(got - np.stack([thrust, alpha, roll], axis=1)).max(axis=0)
        assert err[0] < TOL_THRUST and max(err[1:]) < TOL_ANGLE, (what, err)
        return thrust, alpha, roll

    t = np.array([plan.time_into_plan_s(f.stamp_ns) for f, _ in on_plan])
    _, v, a = curve_at_times(P, T_S, t)
    np.testing.assert_allclose([s.velocity_mps for _, s in on_plan], v, atol=1e-8)  # setpoints: ground velocity
    thrust, _, roll = check(on_plan, v, a, "plan")
    # In still air the same curve asks for other controls: the wind is really used.
    still_thrust, _, still_roll = inversion(v, a, vehicle)
    assert np.abs(still_thrust - thrust).max() > 0.1 and np.abs(still_roll - roll).max() > 0.005, \
        (np.abs(still_thrust - thrust).max(), np.abs(still_roll - roll).max())
    sp_v = np.array([s.velocity_mps for _, s in loiter])
    sp_a = np.array([s.acceleration_mps2 for _, s in loiter])
    check(loiter, sp_v, sp_a, "loiter")
    # The loiter is ground-fixed and flown at a constant airspeed: the horizontal air
    # velocity keeps its length while the ground speed varies round the circle.
    air_h = np.linalg.norm(sp_v[:, :2] - FF_WIND[:2], axis=1)
    assert np.ptp(air_h) < 1e-6 and np.ptp(np.linalg.norm(sp_v[:, :2], axis=1)) > 0.05, \
        (np.ptp(air_h), np.ptp(np.linalg.norm(sp_v[:, :2], axis=1)))


def test_a_follower_refuses_a_plan_whose_wind_or_airspeed_its_airframe_cannot_fly():
    """The envelope check of an accepted plan is on the airspeed |p' - w| in the plan's
    wind; a wind at or above v_min is refused outright (no rclpy graph needed)."""
    vehicle = Vehicle()
    # Straight and level east at 30 m/s over the ground for 10 s.
    P = START_M + np.outer(np.arange(DEGREE + 1) / DEGREE, [300.0, 0.0, 0.0])
    _Active(make_plan(10**9, (UID,), [P], 10.0), UID, vehicle)  # still air: 30 m/s airspeed, inside [18, 32]
    _Active(make_plan(10**9, (UID,), [P], 10.0, wind_mps=(5.0, 0.0, 0.0)), UID, vehicle)  # tailwind: 25 m/s
    with pytest.raises(InvalidInputError) as info:  # headwind: 35 m/s through the air
        _Active(make_plan(10**9, (UID,), [P], 10.0, wind_mps=(-5.0, 0.0, 0.0)), UID, vehicle)
    assert str(info.value).startswith(f"plan row {UID} speed = 35.0: this vehicle cannot fly it"), info.value
    with pytest.raises(InvalidInputError, match=r"^plan wind \(points\[0\]\.velocities\) = .*v_min = 18"):
        _Active(make_plan(10**9, (UID,), [P], 10.0, wind_mps=(0.0, 18.0, 0.0)), UID, vehicle)
