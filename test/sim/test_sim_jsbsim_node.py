"""``sim_jsbsim`` as a process over real DDS: it follows /clock, publishes odometry as
sim_uav does, flies a setpoint stream from its namespace's command topics, and refuses a
bad wind at start-up. (The multi-process harness of test/ros.)"""
import math

import numpy as np
import pytest

pytest.importorskip("jsbsim", reason="JSBSim tests need the jsbsim extra: pip install 'bcbs_ros[jsbsim]'")
pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from bcbs_ros.core.dynamics import invert  # noqa: E402
from bcbs_ros.ros import codec, qos  # noqa: E402
from bcbs_ros.sim.identify import Identification  # noqa: E402
from ros.conftest import launch, probe, ros_env  # noqa: E402,F401  (the multi-process harness's fixtures)

START = [0.0, 3000.0, 500.0]
SPEED, HEADING_DEG = 26.0, -90.0
#: Sim seconds flown, and the sim speed-up of the clock.
FLIGHT_S, SPEEDUP = 30.0, 3.0


def sim_params(**extra):
    return {"use_sim_time": True, "uav_id": "uav1", "initial_position_m": START, "initial_speed_mps": SPEED,
            "initial_flight_path_angle_deg": 0.0, "initial_heading_deg": HEADING_DEG, "rate_hz": 20.0,
            "command_timeout_s": 2.0, **Identification.load().vehicle.to_public_dict(), **extra}


def test_bad_wind_is_refused_at_start_up_naming_it(launch):
    with launch("sim_jsbsim", sim_params(wind_mps=[40.0, 0.0, 0.0]), name="sim_uav1", expect_exit=2) as proc:
        proc.popen.wait(timeout=60)
    assert proc.popen.returncode == 2, proc.output()
    assert "wind_mps" in proc.output() and "40.0" in proc.output(), proc.output()


def test_follows_the_clock_and_flies_a_climbing_setpoint_stream(launch, probe):
    """Setpoints of a straight climb at 1 m/s from the start state, with feedforward,
    published by the probe at 10 Hz of sim time: the odometry tracks them within 5 m."""
    vehicle = Identification.load().vehicle
    psi = math.radians(HEADING_DEG)
    vel = np.array([SPEED * math.cos(psi), SPEED * math.sin(psi), 1.0])
    fs = invert(vel, np.zeros(3), vehicle)
    odom = probe.record("/uav1/odom", Odometry, qos.ODOMETRY)
    sp_pub = probe.publisher("/uav1/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND)
    ff_pub = probe.publisher("/uav1/command/feedforward", JointState, qos.COMMAND)

    def line(t_ns):  # from the start state at the simulator's first tick (its first odometry)
        return np.array(START) + vel * (t_ns - codec.time_to_ns(odom[0].header.stamp)) * 1e-9

    def publish():
        now = probe.now_ns()
        if not odom:
            return
        sp_pub.publish(codec.encode_setpoint(now, "uav1", line(now), vel, np.zeros(3)))
        ff_pub.publish(codec.encode_feedforward(now, fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]))

    probe.node.create_timer(0.1, publish)
    with launch("sim_jsbsim", sim_params(), name="sim_uav1") as sim:
        # The clock starts only once the probe sees the odometry publisher: otherwise the
        # first ticks can fly before the link is matched and the start state is never seen.
        probe.wait_for(lambda: probe.node.count_publishers("/uav1/odom") >= 1, 120.0, "sim_jsbsim's odometry")
        with launch("sim_clock", {"speedup": SPEEDUP, "rate_hz": 50.0, "wait_for_subscribers": 2}):
            probe.wait_for(lambda: len(odom) > 0 and codec.time_to_ns(odom[-1].header.stamp) > FLIGHT_S * 1e9,
                           120.0 + 3.0 * FLIGHT_S / SPEEDUP, f"{FLIGHT_S:g} s of sim time of odometry")
        assert sim.alive(), sim.output()
    samples = [codec.decode_odometry(m) for m in odom]
    stamps = np.array([s.stamp_ns for s in samples])
    assert np.all(np.diff(stamps) > 0)  # sim time, increasing
    # The first odometry the probe received: the start state at the first tick, or (a
    # best-effort message or two lost while the link was being matched) a point a few
    # ticks down the start line.
    along = (samples[0].position_m - np.array(START)) @ vel / np.linalg.norm(vel)
    assert -1e-6 <= along < np.linalg.norm(vel), along
    np.testing.assert_allclose(samples[0].position_m, np.array(START) + along * vel / np.linalg.norm(vel), atol=0.05)
    errors = [np.linalg.norm(s.position_m - line(s.stamp_ns)) for s in samples]
    assert max(errors) < 5.0, max(errors)
    last = samples[-1]
    climb_s = (last.stamp_ns - samples[0].stamp_ns) * 1e-9
    assert last.position_m[2] - START[2] == pytest.approx(climb_s, abs=3.0)  # climbed at 1 m/s
    assert np.linalg.norm(last.velocity_mps - vel) < 1.0
