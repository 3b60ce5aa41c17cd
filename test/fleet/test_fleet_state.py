"""The planner's shared state: what the worker waits for, and the requests it is given."""
import threading

from fleet_cases import T0_NS, line_plan, trigger

from bcbs_ros.fleet.repeats import Repeat
from bcbs_ros.fleet.state import PlannerState

VALUES = {"start_delay_s": 2.0}


def test_worker_gets_the_waiting_request_before_a_due_repeat():
    state = PlannerState(("uav1",))
    state.start_repeat("msg", 1, 0.1, 5.0, now_s=0.0)
    seq = state.new_trigger()
    assert state.enqueue(seq, "", trigger(("uav1",)), T0_NS, {}, VALUES) is None
    job = state.wait_for_work(lambda: 1.0)
    assert job.seq == 1 and job.t0_ns == T0_NS + 2 * 10**9 and state.queue.solving is job
    assert isinstance(state.wait_for_work(lambda: 1.0), Repeat)  # due since 0.1 s
    state.finished()
    assert not state.queue.busy


def test_a_trigger_during_a_solve_gets_a_later_epoch_and_supersedes_only_a_waiting_one():
    state = PlannerState(("uav1",))
    state.enqueue(state.new_trigger(), "", trigger(("uav1",)), T0_NS, {}, VALUES)
    first = state.wait_for_work(lambda: 0.0)
    second_seq = state.new_trigger()
    assert state.enqueue(second_seq, "", trigger(("uav1",)), T0_NS, {}, VALUES) is None
    replaced = state.enqueue(state.new_trigger(), "", trigger(("uav1",)), T0_NS, {}, VALUES)
    assert replaced.seq == second_seq and replaced.t0_ns > first.t0_ns


def test_wait_for_work_returns_none_once_closed():
    state = PlannerState(("uav1",))
    got = []
    worker = threading.Thread(target=lambda: got.append(state.wait_for_work(lambda: 0.0)))
    worker.start()
    state.close()
    worker.join(timeout=10.0)
    assert not worker.is_alive() and got == [None]


def test_a_rejoin_keeps_the_time_on_target_of_the_plan_it_rejoins_and_none_without_one():
    # The rejoin re-issues the operator's trigger: a plan made to arrive at a given time
    # is rejoined toward that same arrival (its end), not replanned to arrive earliest.
    plan = line_plan(("uav1",))
    for arrival in (plan.end_ns, None):
        state = PlannerState(("uav1",))
        assert state.enqueue_rejoin(plan, 0, T0_NS + 10**9, VALUES, arrival)
        job = state.wait_for_work(lambda: 0.0)
        assert job.rejoin_target is plan and job.trigger.arrival_ns == arrival
