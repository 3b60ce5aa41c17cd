"""Hostile plan and trigger messages against the codec (issue 5, item 5), in process.

Each generated message either decodes, and then meets every promise of the layout
(checked from the message itself by :mod:`hostile`), or is refused with the codec's
:class:`PlanFormatError` naming a field of the message; nothing else may escape. A
decoded plan must also survive what a follower does with it (its curve and loiter
circle), giving finite setpoints or a BcbsError the follower catches.

Hypothesis runs derandomized (fixed seed, no example database) so CI sees the same
messages every run; each test counts its examples and insists that both outcomes
occurred often enough for the test to mean something.
"""
import collections

import numpy as np
from hostile import (PLAN_FIELD_ROOTS, TRIGGER_FIELD_ROOTS, check_plan, check_trigger, field_root_ok,
                     hostile_plans, hostile_triggers)
from hypothesis import HealthCheck, Phase, given, settings

from bcbs_ros.core.dynamics import invert
from bcbs_ros.core.errors import BcbsError, PlanFormatError
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.ros import codec
from bcbs_ros.ros.follower import _Active

#: Examples per fuzz; the issue asks for >= 500 each.
EXAMPLES = 600
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                phases=[Phase.generate], suppress_health_check=list(HealthCheck))


def _tally(outcomes):
    return ", ".join(f"{k} {v}" for k, v in outcomes.most_common())


def test_hostile_plans_decode_to_valid_plans_or_are_refused_by_field():
    outcomes = collections.Counter()
    vehicle = Vehicle()

    @FUZZ
    @given(msg=hostile_plans())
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
        # What a follower does with it: curve and loiter circle, setpoints and feedforward.
        uid = plan.uav_ids[0]
        try:
            active = _Active(plan, uid, vehicle)
        except BcbsError:
            outcomes["decoded, follower refuses its loiter"] += 1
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
