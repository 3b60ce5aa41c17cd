"""Hostile plan and trigger messages against the codec (issue 5, item 5), in process.

Each generated message either decodes, and then meets every promise of the layout
(checked from the message itself by :mod:`hostile`), or is refused with the codec's
:class:`PlanFormatError` naming a field of the message; nothing else may escape. A
decoded plan must also survive what a follower does with it (its curve and loiter
circle), giving finite setpoints or a BcbsError the follower catches.

Hypothesis runs derandomized (fixed seed, no example database); even so, the examples of
one test run alone and inside the whole suite were seen to differ, so every field family
is also refused through an explicit example, and each test counts its examples and
insists that both outcomes occurred often enough for the test to mean something.
"""
import collections

import numpy as np
from hostile import (PLAN_FIELD_ROOTS, TRIGGER_FIELD_ROOTS, build_plan, build_trigger, check_plan,
                     check_trigger, field_root_ok, hostile_plans, hostile_triggers)
from hypothesis import HealthCheck, Phase, example, given, settings

from bcbs_ros.core.dynamics import invert
from bcbs_ros.core.errors import BcbsError, PlanFormatError
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.ros import codec
from bcbs_ros.ros.follower import _Active

#: Examples per fuzz; the issue asks for >= 500 each.
EXAMPLES = 600
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))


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
    vehicle = Vehicle()

    @FUZZ
    @given(msg=hostile_plans())
    @example(msg=_explicit_plan("header"))
    @example(msg=_explicit_plan("joint_names"))
    @example(msg=_explicit_plan("points"))
    @example(msg=_explicit_plan("control_points"))
    def one(msg):
        try:
            plan = codec.decode_plan(msg)
        except PlanFormatError as exc:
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
        except BcbsError:
            outcomes["decoded, the follower refuses it (envelope or loiter)"] += 1
            return
        for t in (0.0, 0.5 * plan.duration_s, plan.duration_s, plan.duration_s + 10.0):
            _, p, v, a = active.command(plan.stamp_ns + int(t * 1e9))
            fs = invert(v[None], a[None], vehicle)
            assert np.all(np.isfinite(np.r_[p, v, a])), (p, v, a)
            assert np.all(np.isfinite([fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]]))
        outcomes["decoded"] += 1

    one()
    print("hostile plans:", _tally(outcomes))
    total = sum(outcomes.values())
    refused = sum(v for k, v in outcomes.items() if k.startswith("refused"))
    assert total >= 500, outcomes
    assert refused >= 300 and total - refused >= 50, outcomes
    # Every family of field was hit at least once.
    for root in ("header", "joint_names", "points", "control_points"):
        assert outcomes[f"refused:{root}"] > 0, (root, outcomes)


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
