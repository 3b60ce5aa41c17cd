"""Everything the planner's executor thread and its worker thread share, under one lock.

The executor records odometry and follower statuses and queues requests; the worker
waits for a request (or for the next repetition of the newest plan), solves it, and
commits the plan it publishes. Every method takes the lock itself (a
``threading.Condition``), so the node never touches the parts directly; the parts
(:mod:`.requests`, :mod:`.history`, :mod:`.acceptance`, :mod:`.rejoin`, :mod:`.repeats`)
hold no lock of their own.
"""
from __future__ import annotations

import threading

from ..core.plan import FleetPlan
from . import answers
from .acceptance import FleetAcceptance, follower_time_ns_of, match_stamp, stamp_ns_of
from .freshness import odometry_report
from .history import PlanHistory
from .rejoin import RejoinPolicy, Retry, rejoin_trigger, retry_after
from .repeats import PlanRepeats, Repeat, Step
from .requests import Request, RequestQueue


class PlannerState:
    """The planner's shared state for the UAVs ``uav_ids``.

    Attributes (read them through the methods, which lock): ``odometry`` {id: latest
    sample}, ``history`` (:class:`.history.PlanHistory`), ``queue``
    (:class:`.requests.RequestQueue`), ``acceptance``
    (:class:`.acceptance.FleetAcceptance`), ``rejoin`` (:class:`.rejoin.RejoinPolicy`),
    ``repeats`` (:class:`.repeats.PlanRepeats`), ``seq`` (triggers received),
    ``solver_ready`` and ``closing``.
    """

    def __init__(self, uav_ids):
        self.uav_ids = tuple(uav_ids)
        self.lock = threading.Condition()
        self.odometry: dict = {}
        self.history = PlanHistory()
        self.queue = RequestQueue()
        self.acceptance = FleetAcceptance()
        self.rejoin = RejoinPolicy()
        self.repeats = PlanRepeats()
        self.seq = 0
        self.solver_ready = False
        self.closing = False

    # ------------------------------------------------------------------ executor side

    def set_odometry(self, uid: str, sample) -> None:
        with self.lock:
            self.odometry[uid] = sample

    def odometry_snapshot(self) -> dict:
        """{id: latest sample or None} for every id of ``uav_ids``."""
        with self.lock:
            return {u: self.odometry.get(u) for u in self.uav_ids}

    def new_trigger(self) -> int:
        """Count a trigger (from 1); it earns a rejoin of its own."""
        with self.lock:
            self.seq += 1
            self.rejoin.on_trigger()
            return self.seq

    def enqueue(self, seq: int, tag: str, trigger, now_ns: int, odometry: dict, values: dict) -> Request | None:
        """Queue a trigger (the latest wins); returns the request it replaced, or None."""
        with self.lock:
            t0 = self.queue.next_epoch(now_ns, values["start_delay_s"], self.history.newest_stamp_ns)
            replaced = self.queue.put(Request(seq, tag, trigger, now_ns, t0, odometry, values))
            self.lock.notify_all()
        return replaced

    def enqueue_rejoin(self, plan: FleetPlan, attempt: int, now_ns: int, values: dict,
                       arrival_ns: int | None = None) -> bool:
        """Queue a rejoin toward ``plan``'s goals unless a request waits; ``values`` carry its
        start delay, ``arrival_ns`` the time on target ``plan`` was made for (None: none).
        Raises a BcbsError when no trigger can be made of ``plan``."""
        trigger = rejoin_trigger(plan, now_ns, arrival_ns)
        with self.lock:
            odometry = {u: self.odometry.get(u) for u in self.uav_ids}
            t0 = self.queue.next_epoch(now_ns, values["start_delay_s"], self.history.newest_stamp_ns)
            queued = self.queue.put_if_none_waits(Request(self.seq, "", trigger, now_ns, t0, odometry, values,
                                                          rejoin_target=plan, attempt=attempt))
            self.lock.notify_all()
        return queued

    def observe_followers(self, statuses) -> list:
        """Record follower statuses (``codec.follower_statuses``: (id, level, message, kv));
        returns [(Refusal, the refused plan, the newest plan)] for new refusals of our plans."""
        with self.lock:
            plans, newest = self.history.plans_by_stamp(), self.history.newest_plan
            out = []
            for uid, _level, message, kv in statuses:
                if uid not in self.uav_ids:
                    continue
                stamps = [match_stamp(stamp_ns_of(kv.get(key, "")), plans) for key in ("plan_stamp", "pending_plan_stamp")]
                refusal = self.acceptance.observe(
                    uid, kv.get("event", ""), *stamps, message=message,
                    follower_time_ns=follower_time_ns_of(stamps[0], kv.get("time_into_plan_s", "")))
                if refusal is not None and refusal.stamp_ns in plans:  # not a plan of ours: not our business
                    out.append((refusal, plans[refusal.stamp_ns], newest))
            return out

    def refusal_answer(self, refusal, plan: FleetPlan, newest, rejoin_enabled: bool, now_s: float) -> answers.Answer:
        """The answer to a follower's refusal of ``plan``; a rejoin is scheduled when it is
        the newest plan and this trigger's rejoin is not spent."""
        with self.lock:
            held = self.history.plan_at(refusal.uav_id, plan.stamp_ns, self.acceptance)
            then = "" if plan is not newest else self.rejoin.on_refusal(plan, rejoin_enabled, now_s)
        stays = f"the plan with epoch {held.epoch_s:.3f} s" if held is not None else "straight flight (no plan)"
        return answers.refused_by_follower(refusal.uav_id, plan, refusal.reason, newest, stays, then)

    def rejoin_waiting(self) -> bool:
        with self.lock:
            return self.rejoin.due_plan is not None

    def take_due_rejoin(self, now_s: float) -> FleetPlan | None:
        """The refused plan to rejoin from, once its followers answered or the wait is over."""
        with self.lock:
            return self.rejoin.take_due(self.acceptance, now_s)

    def heartbeat(self, now_ns: int, max_age_s: float, state_file: bool, state_problem: str, *,
                  wind_mps=None, wind_warn_mps: float = float("inf")) -> answers.Answer:
        """The heartbeat (:func:`.answers.heartbeat`); ``wind_mps`` the estimate in force."""
        with self.lock:
            newest = self.history.newest
            return answers.heartbeat(
                seq=self.seq, loading=not self.solver_ready, busy=self.queue.busy or not self.solver_ready,
                odometry=odometry_report(self.uav_ids, self.odometry, now_ns, max_age_s), max_age_s=max_age_s,
                newest=newest, source=self.history.source,
                refused_by=sorted(self.acceptance.refusals(newest.plan.stamp_ns)) if newest is not None else [],
                repeats=self.repeats.count_of_newest, state_file=state_file, state_problem=state_problem,
                wind_mps=wind_mps, wind_warn_mps=wind_warn_mps)

    # ------------------------------------------------------------------ worker side

    def wait_for_work(self, clock_s):
        """Block until a request waits (returned, now the one being solved) or the newest
        plan's repetition is due (its :class:`.repeats.Repeat` returned); None once closing.
        ``clock_s()``: monotonic seconds."""
        with self.lock:
            while not self.closing:
                request, repeat = self.queue.take(), self.repeats.current
                if request is not None:
                    return request
                wait_s = self.repeats.due_in(clock_s())
                if wait_s is not None and wait_s <= 0.0:
                    return repeat
                self.lock.wait(wait_s)
            return None

    def finished(self) -> None:
        """The request being solved is done (published or not)."""
        with self.lock:
            self.queue.done()

    def retry_after(self, req: Request) -> Retry:
        with self.lock:
            return retry_after(req.rejoin_target, req.attempt, self.history.newest_plan, self.acceptance)

    def newest_plan(self) -> FleetPlan | None:
        with self.lock:
            return self.history.newest_plan

    def in_force_plans(self) -> list:
        """Each UAV's plan in force (:func:`.history.in_force`), oldest first."""
        with self.lock:
            return self.history.in_force()

    def newest_stamp_ns(self) -> int | None:
        with self.lock:
            return self.history.newest_stamp_ns

    def plan_at(self, uid: str, t_ns: int) -> FleetPlan | None:
        """The plan ``uid`` flies at ``t_ns`` (:meth:`.history.PlanHistory.plan_at`)."""
        with self.lock:
            return self.history.plan_at(uid, t_ns, self.acceptance)

    def items_with(self, stored) -> list | None:
        """The history once ``stored`` is added (not yet current), or None when closing."""
        with self.lock:
            return None if self.closing else self.history.with_new(stored)

    def commit(self, items, source: str) -> None:
        """Make ``items`` the history, before the plan goes out: a follower's answer can come
        back within milliseconds, and a refusal of a plan not yet known would be taken for
        someone else's."""
        with self.lock:
            self.history.replace(items, source)

    def start_repeat(self, msg, stamp_ns: int, period_s: float, for_s: float, now_s: float) -> None:
        with self.lock:
            self.repeats.start(msg, stamp_ns, period_s, for_s, now_s)
            self.lock.notify_all()

    def repeat_step(self, repeat: Repeat, now_s: float, all_acknowledged: bool) -> Step:
        with self.lock:
            return self.repeats.step(repeat, now_s, all_acknowledged)

    def repeat_sent(self, repeat: Repeat, now_s: float) -> None:
        with self.lock:
            self.repeats.sent(repeat, now_s)

    def stop_repeat(self, repeat: Repeat) -> None:
        with self.lock:
            self.repeats.stop(repeat)

    def set_solver_ready(self) -> None:
        with self.lock:
            self.solver_ready = True

    def close(self) -> None:
        with self.lock:
            self.closing = True
            self.lock.notify_all()
