"""Repeating the newest plan until every reader acknowledged it, or giving up."""
from bcbs_ros.fleet.repeats import PlanRepeats, Step, expired_text


def test_repeat_is_sent_each_period_until_acknowledged():
    r = PlanRepeats()
    r.start("msg", 5 * 10**9, 0.1, 5.0, now_s=10.0)
    rep = r.current
    assert abs(r.due_in(10.0) - 0.1) < 1e-12 and r.due_in(10.2) < 0
    assert r.step(rep, 10.1, all_acknowledged=False) is Step.AGAIN
    r.sent(rep, 10.1)
    assert r.count_of_newest == 1 and abs(r.due_in(10.1) - 0.1) < 1e-12
    assert r.step(rep, 10.2, all_acknowledged=True) is Step.ACKNOWLEDGED
    assert r.current is None and r.due_in(10.3) is None and r.count_of_newest == 1


def test_repeat_gives_up_after_its_time_and_says_so():
    r = PlanRepeats()
    r.start("msg", 5 * 10**9, 0.5, 2.0, now_s=0.0)
    rep = r.current
    assert r.step(rep, 2.0, all_acknowledged=False) is Step.EXPIRED and r.current is None
    assert expired_text(rep, 2.04) == ("plan with epoch 5.000 s still not acknowledged by every reader 2.0 s after "
                                       "it was published (0 re-publications): left to DDS's own retransmission")


def test_a_newer_plan_replaces_the_repeat_and_period_zero_repeats_nothing():
    r = PlanRepeats()
    r.start("old", 1, 0.1, 5.0, 0.0)
    old = r.current
    r.sent(old, 0.1)
    r.start("new", 2, 0.1, 5.0, 0.2)
    assert r.current is not old and r.count_of_newest == 0
    r.sent(old, 0.3)  # the worker finishing a step of the old one
    assert r.count_of_newest == 0
    r.start("none", 3, 0.0, 5.0, 0.4)
    assert r.current is None
