"""Time on target in a trigger: the field in the message, the request, the answer."""
from dataclasses import replace

import numpy as np
import pytest
from builtin_interfaces.msg import Duration

from bcbs_ros.core.errors import PlanFormatError
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.trigger import ReplanRequest
from bcbs_ros.fleet.acceptance import stamp_ns_of
from bcbs_ros.ros.codec import decode_trigger, encode_trigger
from test_fleet_planning import NOW, S, case1_request, plan

T0 = NOW + 2 * S


@pytest.fixture(scope="module")
def case1():
    return load_scenario("case1")


def _request(problem, arrival_ns):
    """Case 1 named whole, each UAV at its start at T0 (test_fleet_planning's request), with ``arrival_ns``."""
    req = case1_request(problem, T0)
    return replace(req, trigger=replace(req.trigger, arrival_ns=arrival_ns))


def _plan(problem, req):
    return plan(problem, req, lambda: NOW + S)


def test_trigger_arrival_round_trips_through_time_from_start_to_the_nanosecond():
    ids, goals, vel = ("uav1", "uav2"), [[0.0, 0.0, 3000.0], [900.0, 0.0, 3000.0]], [[25.0, 0.0, 0.0]] * 2
    arrival = NOW + 222 * S + 500_000_001
    msg = encode_trigger(ids, goals, vel, NOW, arrival=arrival)
    assert (msg.points[0].time_from_start.sec, msg.points[0].time_from_start.nanosec) == (222, 500_000_001)
    assert decode_trigger(msg).arrival_ns == arrival
    # Zero, the default of every trigger before the field had a meaning: no time on target.
    plain = encode_trigger(ids, goals, vel, NOW)
    assert plain.points[0].time_from_start == Duration() and decode_trigger(plain).arrival_ns is None


def test_trigger_with_an_arrival_meets_the_schema():
    from test_codec import load_schema, msg_to_dict, schema_errors
    msg = encode_trigger(("uav1",), [[0.0, 0.0, 3000.0]], [[25.0, 0.0, 0.0]], NOW, arrival=NOW + 90 * S)
    d = msg_to_dict(msg)
    assert schema_errors(d, load_schema("fleet_replan.schema.json")) == []
    assert d["points"][0]["time_from_start"] == {"sec": 90, "nanosec": 0}


def test_a_time_from_start_below_zero_is_refused_naming_the_field():
    msg = encode_trigger(("uav1",), [[0.0, 0.0, 3000.0]], [[25.0, 0.0, 0.0]], NOW)
    msg.points[0].time_from_start = Duration(sec=-1, nanosec=0)
    with pytest.raises(PlanFormatError) as err:
        decode_trigger(msg)
    assert err.value.field == "points[0].time_from_start" and "-1" in str(err.value)


def test_arrival_gives_a_plan_that_ends_at_that_time(case1):
    arrival = T0 + 220 * S
    out = _plan(case1, _request(case1, arrival))
    assert out.answer is None and out.result.success, out.answer
    assert abs(out.plan.duration_s - 220.0) <= 1e-9
    assert out.plan.stamp_ns == T0 and out.plan.end_ns == arrival
    assert out.stats["arrival_time_s"] == "220.000"
    for u in case1.uavs:
        np.testing.assert_allclose(out.plan.final_state(u.id).position_m, u.goal.position, atol=1e-6)


def test_arrival_before_the_minimum_is_refused_with_the_feasible_range(case1):
    out = _plan(case1, _request(case1, T0 + 180 * S))
    assert out.plan is None and out.answer.event == "trigger_refused"
    kv = out.answer.values
    assert kv["cause"] == "arrival_time_infeasible" and kv["field"] == "points[0].time_from_start"
    assert kv["arrival_time_s"] == "180.000"
    lo, hi = (float(v) for v in kv["feasible_range_s"].split(","))
    assert lo == pytest.approx(197.8, abs=0.1) and hi > 250.0
    # The earliest arrival is the epoch plus the minimum T, as a ROS time.
    assert abs(stamp_ns_of(kv["earliest_arrival"]) - (T0 + out.result.feasible_range_s[0] * S)) <= 1
    assert "points[0].time_from_start = 182 s" in out.answer.message
    assert "below the minimum T = 197.8" in out.answer.message and out.answer.message.endswith("plan in force kept")


def test_arrival_at_or_before_the_epoch_is_refused_with_when_the_fleet_could_arrive(case1):
    out = _plan(case1, _request(case1, NOW + S))
    assert out.plan is None and out.result is None and out.answer.event == "trigger_refused"
    assert "points[0].time_from_start = 1.0: " in out.answer.message and "has passed" in out.answer.message
    kv = out.answer.values
    assert kv["cause"] == "arrival_time_passed" and kv["field"] == "points[0].time_from_start"
    lo, hi = (float(v) for v in kv["feasible_range_s"].split(","))
    assert lo == pytest.approx(197.8, abs=0.1) and hi > 250.0
    assert kv["earliest_arrival"] in out.answer.message and out.answer.message.endswith("plan in force kept")


@pytest.mark.parametrize("arrival", [NOW, NOW - 1, NOW + 2**31 * S])
def test_request_refuses_an_arrival_not_after_its_stamp_or_beyond_a_duration(arrival):
    with pytest.raises(PlanFormatError) as err:
        ReplanRequest(NOW, ("uav1",), [[0.0, 0.0, 3000.0]], [[25.0, 0.0, 0.0]], arrival)
    assert err.value.field == "points[0].time_from_start"
