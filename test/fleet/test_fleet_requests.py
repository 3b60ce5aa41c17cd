"""The request queue: one waiting at most, the latest wins, the solve in progress stays."""
from fleet_cases import request

from bcbs_ros.fleet.requests import EPOCH_STEP_NS, RequestQueue


def test_latest_request_replaces_the_waiting_one_and_is_returned_to_answer_superseded():
    q = RequestQueue()
    first, second = request(1), request(2)
    assert q.put(first) is None
    assert q.put(second) is first
    assert q.take() is second and q.take() is None


def test_solve_in_progress_is_never_abandoned_by_a_later_trigger():
    q = RequestQueue()
    q.put(request(1))
    solving = q.take()
    assert q.put(request(2)) is None  # nothing waited: nothing superseded
    assert q.solving is solving and q.busy
    q.done()
    assert q.solving is None and q.busy  # the second still waits
    assert q.take().seq == 2
    q.done()
    assert not q.busy


def test_rejoin_does_not_replace_a_waiting_trigger():
    q = RequestQueue()
    q.put(request(1))
    assert not q.put_if_none_waits(request(1, rejoin_target=object()))
    assert q.take().seq == 1
    assert q.put_if_none_waits(request(1, rejoin_target=object()))


def test_epochs_strictly_increase_by_the_step_when_the_clock_stalls():
    q = RequestQueue()
    now = 5 * 10**9
    t0 = q.next_epoch(now, 2.0, None)
    assert t0 == now + 2 * 10**9
    q.put(request(1, t0_ns=t0))
    q.take()  # being solved
    t1 = q.next_epoch(now, 2.0, None)  # same ROS time: a stalled /clock
    assert t1 == t0 + EPOCH_STEP_NS
    q.done()
    t2 = q.next_epoch(now, 2.0, t1)  # t1's plan is now the newest published
    assert t2 == t1 + EPOCH_STEP_NS
    assert q.next_epoch(now + 10 * 10**9, 2.0, t2) == now + 12 * 10**9  # the clock moved on


def test_request_answers_name_the_trigger_or_the_rejoin():
    assert request(4).answers == {"seq": 4, "rejoin_of": ""} and request(4).label == "trigger 4"
    rejoin = request(4, rejoin_target=object())
    assert rejoin.answers == {"seq": None, "rejoin_of": 4} and rejoin.label == "rejoin after trigger 4"
