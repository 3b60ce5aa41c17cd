"""Hostile plan and trigger messages against the codec (issue 5, item 5), in process.

Each generated message either decodes, and then meets every promise of the layout
(checked from the message itself by :mod:`hostile`), or is refused with the codec's
:class:`PlanFormatError` naming a field of the message; nothing else may escape. A
decoded plan must also survive what a follower does with it (its curve and loiter
circle), giving finite setpoints or a BcbsError the follower catches.

Random plans almost never pass the follower's flyability check, so the plan fuzz mixes
in plans built inside the vehicle's envelope (:func:`flyable_plans`): the follower must
accept every one, and its commands for every plan it accepts are checked against an
independent evaluation of the curve and of Eq. (1) (:mod:`reference`), on the curve and
on the loiter circle after T.

Hypothesis runs derandomized (fixed seed, no example database); even so, the examples of
one test run alone and inside the whole suite were seen to differ, so every field family
is also refused through an explicit example, and each test counts its examples and
insists that both outcomes occurred often enough for the test to mean something.
"""
import collections
import math

import numpy as np
from hostile import (PLAN_FIELD_ROOTS, TRIGGER_FIELD_ROOTS, build_plan, build_trigger, check_plan,
                     check_trigger, field_root_ok, hostile_plans, hostile_triggers)
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st
from reference import curve_at_times, envelope_curve, inversion

from bcbs_ros.core.dynamics import invert
from bcbs_ros.core.errors import BcbsError, PlanFormatError
from bcbs_ros.core.bernstein import MAX_DEGREE
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.ros import codec
from bcbs_ros.ros.follower import _Active

#: Examples per fuzz; the issue asks for >= 500 each (hostile ones: the plan fuzz draws
#: about as many flyable plans besides).
EXAMPLES = 600
PLAN_EXAMPLES = 1300
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))
#: Share of the plan fuzz's examples that must be flyable plans (one_of draws about half).
FLYABLE_SHARE = 0.25
VEHICLE = Vehicle()
#: Follower command vs independent reference, relative to the plan's coordinate scale
#: (max(1 m, max |P|)) and its time scale: float64 evaluations by two routes.
REL_TOL = 1e-9
#: Feedforward vs the independent inversion: thrust N, angles rad.
FF_TOL_N, FF_TOL_RAD = 1e-6, 1e-8
#: Horizontal speed below which the heading (and so the inversion) is not defined, m/s.
MIN_HORIZONTAL_SPEED_MPS = 1.0


@st.composite
def flyable_plans(draw, vehicle=VEHICLE):
    """A plan of 1-3 UAVs, degree 2-MAX_DEGREE: each row a curve from a random state at a
    speed inside the limits, bent by a random share of the largest bend that
    :func:`reference.envelope_curve` proves keeps speed and acceleration inside."""
    ids = [f"uav{k + 1}" for k in range(draw(st.integers(1, 3)))]
    n = draw(st.integers(2, 12) | st.integers(2, MAX_DEGREE))
    T = draw(st.floats(5.0, 600.0))
    bend = draw(st.floats(0.0, 0.95))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    rows = []
    for _ in ids:
        speed = rng.uniform(vehicle.v_min_mps + 0.5, vehicle.v_max_mps - 0.5)
        heading, gamma = rng.uniform(-math.pi, math.pi), math.radians(rng.uniform(-8.0, 8.0))
        velocity = speed * np.array([math.cos(gamma) * math.cos(heading), math.cos(gamma) * math.sin(heading),
                                     math.sin(gamma)])
        start = rng.uniform([-5e3, -5e3, 1e3], [5e3, 5e3, 4e3])
        rows.append(envelope_curve(start, velocity, T, rng.normal(size=(n + 1, 3)), vehicle, fraction=bend))
    return build_plan(draw(st.integers(0, 2**62)), ids, np.array(rows), T)


def _check_commands(plan, uid, active, vehicle) -> int:
    """The follower's setpoints and feedforward for an accepted plan, on the curve and
    on the loiter, against :mod:`reference`; returns the number of samples checked."""
    P, T = plan.control_points_of(uid), plan.duration_s
    n = P.shape[0] - 1
    scale = max(1.0, float(np.abs(P).max()))
    _, v_end, _ = curve_at_times(P, T, [T])
    checked = 0
    for t in (0.0, 0.37 * T, T, T + 1.0, T + 10.0):
        mode, p, v, a = active.command(plan.stamp_ns + round(t * 1e9))
        t_plan = plan.time_into_plan_s(plan.stamp_ns + round(t * 1e9))
        assert np.all(np.isfinite(np.r_[p, v, a])), (p, v, a)
        if t_plan <= T:
            assert mode == "plan", (t, mode)
            ref = curve_at_times(P, T, [t_plan])
            for got, want, k in zip((p, v, a), ref, range(3)):
                err = float(np.abs(got - want[0]).max())
                assert err <= REL_TOL * scale * (n / T) ** k, (("p", "v", "a")[k], t, err)
        else:  # the loiter: level, at the final speed and altitude, acceleration normal to velocity
            assert mode == "loiter", (t, mode)
            speed = float(np.linalg.norm(v_end))
            assert abs(np.linalg.norm(v) - speed) <= REL_TOL * speed and abs(v[2]) <= REL_TOL * speed, v
            assert abs(p[2] - P[-1, 2]) <= REL_TOL * scale and abs(float(v @ a)) <= REL_TOL * speed * 10.0, (p, a)
        fs = invert(v[None], a[None], vehicle)
        assert np.all(np.isfinite([fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]]))
        if math.hypot(v[0], v[1]) >= MIN_HORIZONTAL_SPEED_MPS:
            thrust, alpha, roll = inversion(v[None], a[None], vehicle)
            assert abs(fs.thrust_n[0] - thrust[0]) <= FF_TOL_N, (t, fs.thrust_n[0], thrust[0])
            assert max(abs(fs.alpha_rad[0] - alpha[0]), abs(fs.phi_rad[0] - roll[0])) <= FF_TOL_RAD, t
            checked += 1
    return checked


def _explicit_plan(family):
    """One hand-made hostile plan per field family, so that each is refused at least once
    whatever the generated examples are (in one CI run of the whole suite, 600 generated
    plans held no non-finite control point, though alone they hold 19)."""
    P = np.zeros((2, 4, 3)) + np.arange(4)[None, :, None] * 100.0
    msg = build_plan(10**9, ["uav1", "uav2"], P, 60.0)
    if family == "header":
        msg.header.frame_id = "odom"
    elif family == "joint_names":
        msg.joint_names = ["uav1", "uav1"]
    elif family == "points":
        msg.points[2].transforms.pop()
    elif family == "control_points":
        msg.points[1].transforms[0].translation.y = float("nan")
    return msg


def _explicit_trigger(family):
    """One hand-made hostile trigger per field family (see :func:`_explicit_plan`)."""
    msg = build_trigger(["uav1", "uav2"], np.array([[0.0, 0.0, 3000.0], [500.0, 0.0, 3000.0]]),
                        np.array([[25.0, 0.0, 0.0], [25.0, 0.0, 0.0]]))
    if family == "header":
        msg.header.frame_id = "base_link"
    elif family == "joint_names":
        msg.joint_names = []
    elif family == "points":
        msg.points[0].velocities.pop()
    return msg


def _tally(outcomes):
    return ", ".join(f"{k} {v}" for k, v in outcomes.most_common())


def test_hostile_plans_decode_to_valid_plans_or_are_refused_by_field():
    outcomes = collections.Counter()
    vehicle = VEHICLE
    hostile_or_flyable = st.one_of(hostile_plans().map(lambda m: ("hostile", m)),
                                   flyable_plans().map(lambda m: ("flyable", m)))

    @settings(FUZZ, max_examples=PLAN_EXAMPLES)
    @given(case=hostile_or_flyable)
    @example(case=("hostile", _explicit_plan("header")))
    @example(case=("hostile", _explicit_plan("joint_names")))
    @example(case=("hostile", _explicit_plan("points")))
    @example(case=("hostile", _explicit_plan("control_points")))
    def one(case):
        origin, msg = case
        outcomes[origin] += 1
        try:
            plan = codec.decode_plan(msg)
        except PlanFormatError as exc:
            assert origin == "hostile", f"a flyable plan refused by the codec: {exc}"
            assert field_root_ok(exc.field, PLAN_FIELD_ROOTS), exc.field
            assert exc.reason and exc.field in str(exc)
            outcomes[f"refused:{exc.field.split('[')[0].split('.')[0]}"] += 1
            return
        check_plan(msg, plan)
        again = codec.decode_plan(codec.plan_to_msg(plan))
        assert (again.stamp_ns, again.uav_ids) == (plan.stamp_ns, plan.uav_ids)
        assert np.array_equal(again.control_points, plan.control_points)
        assert abs(again.duration_s - plan.duration_s) <= 1e-9
        # What a follower does with it: its curve (finite wherever it is sampled), its own
        # checks (envelope, loiter circle), setpoints and feedforward.
        uid = plan.uav_ids[0]
        samples = plan.trajectory_of(uid).sample(np.linspace(0.0, plan.duration_s, 9))
        assert all(np.all(np.isfinite(x)) for x in samples)
        try:
            active = _Active(plan, uid, vehicle)
        except BcbsError as exc:
            assert origin == "hostile", f"the follower refused a plan inside its envelope: {exc}"
            outcomes["decoded, the follower refuses it (envelope or loiter)"] += 1
            return
        outcomes[f"decoded, accepted ({origin})"] += 1
        outcomes["commands checked"] += _check_commands(plan, uid, active, vehicle)

    one()
    print("hostile plans:", _tally(outcomes))
    hostile = outcomes["hostile"]
    refused = sum(v for k, v in outcomes.items() if k.startswith("refused"))
    assert hostile >= 500, outcomes
    assert refused >= 300 and hostile - refused >= 50, outcomes
    # Every family of field was hit at least once.
    for root in ("header", "joint_names", "points", "control_points"):
        assert outcomes[f"refused:{root}"] > 0, (root, outcomes)
    # Flyable plans made a known share, the follower took every one (asserted above), and
    # the commands of every accepted plan were checked on the curve and on the loiter.
    assert outcomes["decoded, accepted (flyable)"] == outcomes["flyable"] >= FLYABLE_SHARE * sum(
        outcomes[o] for o in ("hostile", "flyable")), outcomes
    accepted = outcomes["decoded, accepted (flyable)"] + outcomes["decoded, accepted (hostile)"]
    assert outcomes["commands checked"] >= 4 * accepted, outcomes


def test_hostile_triggers_decode_to_valid_requests_or_are_refused_by_field():
    outcomes = collections.Counter()

    @FUZZ
    @given(msg=hostile_triggers())
    @example(msg=_explicit_trigger("header"))
    @example(msg=_explicit_trigger("joint_names"))
    @example(msg=_explicit_trigger("points"))
    def one(msg):
        try:
            req = codec.decode_trigger(msg)
        except PlanFormatError as exc:
            assert field_root_ok(exc.field, TRIGGER_FIELD_ROOTS), exc.field
            assert exc.reason and exc.field in str(exc)
            outcomes[f"refused:{exc.field.split('[')[0].split('.')[0]}"] += 1
            return
        check_trigger(msg, req)
        outcomes["decoded"] += 1

    one()
    print("hostile triggers:", _tally(outcomes))
    total = sum(outcomes.values())
    assert total >= 500, outcomes
    assert outcomes["decoded"] >= 50 and total - outcomes["decoded"] >= 300, outcomes
    for root in ("header", "joint_names", "points"):
        assert outcomes[f"refused:{root}"] > 0, (root, outcomes)
