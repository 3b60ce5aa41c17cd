"""``/<id>/command/feedforward`` against an independent inversion of Eq. (1).

A follower on wall time holds from one odometry, then flies a curved, climbing plan the
probe publishes, then loiters. Every feedforward sample (thrust N, angle of attack rad,
roll rad) is compared with :func:`reference.inversion` of the velocity and acceleration
of the probe's own Bernstein evaluation of the curve at the sample's stamp; in hold and
loiter, of the straight line and of the commanded circle. The setpoint published with the
same stamp is checked against the same evaluation.
"""
import numpy as np
from reference import curve_at_times, envelope_curve, inversion
from ros_fleet import follower_io

from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.core.plan import make_plan
from bcbs_ros.ros import codec, qos

UID = "uav1"
RATE_HZ = 20.0
#: The plan: degree, flight time s, start, straight-line velocity, seed of its bend.
DEGREE, T_S = 6, 12.0
START_M, VELOCITY_MPS = np.array([0.0, 0.0, 3000.0]), np.array([24.0, 0.0, 1.0])
SEED = 19
#: Wall seconds of loiter recorded after T.
LOITER_S = 4.0
#: |follower - reference|: positions m, velocities m/s, accelerations m/s^2, thrust N,
#: angles rad. Both sides are float64 evaluations of the same formulas by other routes.
TOL = {"p": 1e-6, "v": 1e-8, "a": 1e-8, "thrust": 1e-6, "angle": 1e-8}


def _check_controls(ffs, velocities, accelerations, vehicle, what):
    thrust, alpha, roll = inversion(velocities, accelerations, vehicle)
    got = np.array([[f.thrust_n, f.alpha_rad, f.phi_rad] for f in ffs])
    err = np.abs(got - np.stack([thrust, alpha, roll], axis=1)).max(axis=0)
    assert err[0] < TOL["thrust"] and max(err[1:]) < TOL["angle"], (what, err)
    return thrust, alpha, roll


def test_feedforward_is_the_inversion_of_eq1_along_the_plan_and_the_loiter(launch, wall_probe):
    probe = wall_probe
    vehicle = Vehicle()  # the follower's parameters are left at their defaults, Table 2
    setpoints, ffs, odom_pub, plan_pub = follower_io(probe, UID)
    P = envelope_curve(START_M, VELOCITY_MPS, T_S, np.random.default_rng(SEED).normal(size=(DEGREE + 1, 3)) * 100.0,
                       vehicle)
    hold_v = np.array([25.0, 5.0, 0.0])
    with launch("follower", {"uav_id": UID, "rate_hz": RATE_HZ}):
        def holding():
            if not ffs:  # the follower holds from the first odometry it reads
                odom_pub.publish(codec.encode_odometry(probe.now_ns(), UID, [
                    -500.0, 0.0, 3000.0, float(np.linalg.norm(hold_v)), 0.0, float(np.arctan2(hold_v[1], hold_v[0]))]))
            return len(ffs) >= 5
        probe.wait_for(holding, 60.0, "the follower's feedforward in hold")
        plan = make_plan(probe.now_ns() + 2_000_000_000, (UID,), [P], T_S)
        plan_pub.publish(codec.plan_to_msg(plan))
        end_ns = plan.stamp_ns + int((T_S + LOITER_S) * 1e9)
        probe.wait_for(lambda: ffs and ffs[-1].stamp_ns >= end_ns, 60.0 + T_S + LOITER_S, "the loiter after T")

    paired = [(f, setpoints[f.stamp_ns]) for f in ffs if f.stamp_ns in setpoints]
    assert len(paired) >= 0.9 * len(ffs), (len(paired), len(ffs))
    hold = [(f, s) for f, s in paired if f.stamp_ns < plan.stamp_ns]
    on_plan = [(f, s) for f, s in paired if plan.stamp_ns <= f.stamp_ns <= plan.stamp_ns + int(T_S * 1e9)]
    loiter = [(f, s) for f, s in paired if f.stamp_ns > plan.stamp_ns + int(T_S * 1e9)]
    # Wall-time rate: a starved follower ticks late, so only a share of the nominal count.
    assert len(hold) >= 5 and len(on_plan) >= 0.25 * RATE_HZ * T_S and len(loiter) >= 0.25 * RATE_HZ * LOITER_S, \
        (len(hold), len(on_plan), len(loiter))

    # Hold: straight level flight at the odometry's velocity, no acceleration.
    _check_controls([f for f, _ in hold], np.tile(hold_v, (len(hold), 1)), np.zeros((len(hold), 3)), vehicle,
                    "hold")

    # The plan: the setpoint and the controls from the curve itself at each stamp.
    t = np.array([plan.time_into_plan_s(f.stamp_ns) for f, _ in on_plan])
    p, v, a = curve_at_times(P, T_S, t)
    for key, ref in (("p", p), ("v", v), ("a", a)):
        got = np.array([getattr(s, {"p": "position_m", "v": "velocity_mps", "a": "acceleration_mps2"}[key])
                        for _, s in on_plan])
        assert np.abs(got - ref).max() < TOL[key], (key, np.abs(got - ref).max())
    thrust, alpha, roll = _check_controls([f for f, _ in on_plan], v, a, vehicle, "plan")
    # The curve turns both ways and climbs: roll, angle of attack and thrust all vary.
    assert roll.max() > 0.05 and roll.min() < -0.05, (roll.min(), roll.max())
    assert np.ptp(alpha) > 0.01 and np.ptp(thrust) > 0.5, (np.ptp(alpha), np.ptp(thrust))

    # The loiter: a level circle at the final speed through the final altitude; the
    # controls those of the commanded velocity and acceleration.
    _, v_end, _ = curve_at_times(P, T_S, [T_S])
    sp_v = np.array([s.velocity_mps for _, s in loiter])
    sp_a = np.array([s.acceleration_mps2 for _, s in loiter])
    assert np.abs(np.linalg.norm(sp_v, axis=1) - np.linalg.norm(v_end)).max() < 1e-9
    assert np.abs(sp_v[:, 2]).max() < 1e-12 and np.abs(sp_a[:, 2]).max() < 1e-12
    assert np.abs(np.array([s.position_m[2] for _, s in loiter]) - P[-1, 2]).max() < 1e-6
    assert np.abs(np.einsum("ij,ij->i", sp_v, sp_a)).max() < 1e-9  # acceleration normal to the velocity
    _, _, loiter_roll = _check_controls([f for f, _ in loiter], sp_v, sp_a, vehicle, "loiter")
    assert np.all(loiter_roll < -0.05)  # clockwise: banked to the right, the sign of Eq. (1)
