"""``planner``: the central vehicle's replanner.

Subscribes ``/<uav_id>/odom`` for every id in ``uav_ids`` (sensor-data QoS) and
``/fleet/replan`` (layout in ``msg_schemas/``). On a trigger it

1. validates it in the executor (:func:`bcbs_ros.ros.codec.decode_trigger`; ids known;
   odometry of every UAV it names present and younger than ``max_odom_age_s``),
2. fixes the plan epoch ``t0 = now + start_delay_s`` (ROS time), and at least
   ``EPOCH_STEP_NS`` (1 ms) after the newest plan's epoch and that of the request being
   solved, so that every plan published is newer than every earlier one: under
   ``use_sim_time`` two triggers within one ``/clock`` tick (or while the clock stalls)
   would otherwise get one epoch, and the followers refuse a second plan with the
   stamp of the one they hold ("same stamp, other content") while the planner takes it
   for the plan in force (seen in the latency bench at load 7),
3. hands the request to a worker thread, so that the executor never blocks on a solve
   and ``/diagnostics`` keeps coming while it runs. **At most one request waits, and the
   latest wins**: a trigger that arrives while another waits replaces it, and the
   replaced one is answered WARN ``superseded``. A trigger that arrives during a solve
   waits for it; the solve in progress is never abandoned (its plan may already be the
   one the operator wants, and a storm of triggers must not starve every solve),
4. in the worker, builds the request for the **whole fleet**: every UAV the trigger
   names gets the goal it gives; every other UAV of ``uav_ids`` that flies the newest
   plan keeps that plan's final state as its goal (position and velocity at T). The
   plan published therefore always covers every UAV flying a plan of this planner, and
   its separation certificate is pairwise over all of them. A UAV neither named nor in
   that plan is refused (ERROR) if its odometry is fresh - it flies, and no plan could
   be certified against it without a goal - and left out (key ``left_out``) if the planner
   has no fresh odometry of it (not flying as far as it knows). Every UAV in the request
   needs fresh odometry.
5. predicts every UAV's state at t0 - from the plan it flies (its curve, or its loiter
   circle after t0 + T) when its odometry agrees with that plan within
   ``max_plan_deviation_m``, otherwise from odometry by straight-line flight - builds a
   :class:`bcbs_ros.core.problem.Problem` and calls :func:`bcbs_ros.core.solver.solve`
   (budget ``solve_budget_s``); every UAV predicted from the plan in force that keeps its
   goal starts the solver from the rest of that plan (key ``warm_start``: those ids),
6. publishes ``/fleet/plan`` (reliable, transient-local) and ``/fleet/plan_markers`` only
   if the result is a certified-safe success *and* it is ready before t0; with a
   ``state_file`` it first writes the plan there (:mod:`bcbs_ros.ros.plan_store`).
   Until every matched ``/fleet/plan`` reader has acknowledged the plan, it publishes the
   same message again (same stamp and content) every ``plan_repeat_period_s`` wall
   seconds, for at most ``plan_repeat_for_s`` (below: "Repeats").

It always answers on ``/diagnostics`` (status ``bcbs_planner``): OK with what was
published, or ERROR with a message naming the problem (no ROS time yet under
``use_sim_time``, bad trigger field, unknown id, missing or stale odometry, or odometry
stamped ahead of the planner's clock by more than ``max_odom_age_s``, an invalid start or
goal - message ``invalid start or goal: ...``: a goal speed or flight-path angle outside
the vehicle's limits, or two predicted starts or two goals closer than ``separation_m``,
an unnamed UAV it cannot cover, a failed solve - key ``cause``: ``infeasible``,
``budget_exceeded`` or ``invalid_input`` - or a late solve); the plan in force then stays.
A solve whose ``solve_budget_s`` ran out after a lower degree of the solver's warm-start
chain was verified publishes that plan (elevated to ``degree``: the same curve) and says
so: ``plan_published`` at WARN, key ``anytime_degree``.
Key-values: ``event``, ``trigger`` (the planner's count of triggers received, from 1),
``trigger_stamp`` (the trigger's header stamp, s, to match answers to triggers),
``solve_time_ms``, ``T_s``, ``certified_min_separation_m``, ``iterations``, ``plan_stamp``
(epoch of the newest plan, s), ``uav_ids`` (the UAVs of the request), ``named`` (those the
trigger named), ``kept_goals``, ``left_out``, ``start_states``, and for a published plan
``handling_ms`` (wall time from the trigger's arrival to the plan's publication).

A heartbeat status (``event`` = ``heartbeat``) goes out 0.3 s after start, then once a wall
second (also while a solve runs), and at once to every new ``/diagnostics`` reader:
``fresh_odometry`` (ids whose odometry is younger than ``max_odom_age_s``),
``stale_odometry`` (the others, each with its age or ``none``), ``plan_stamp``, ``T_s`` and
``certified_min_separation_m`` of the newest plan, ``plan_source`` (``published``,
``recovered`` or empty), ``busy`` (true while a request is solved or waits, and while the
worker still imports the solver in the first seconds: a trigger then waits for it) and
``state_file`` (empty when off, ``ok``, or what went wrong). It is WARN while any UAV's
odometry is stale or missing, naming them, or while the state file was refused at start
or its last write failed; OK otherwise.

Followers (``/diagnostics``, statuses ``bcbs_follower/<uav_id>``, :mod:`.acceptance`): the
planner reads which plan each follower accepted, flies or refused. A follower may refuse a
plan the planner published (it arrived after its epoch and taking it over would jump more
than that follower's ``late_plan_max_jump_m``, or its airframe cannot fly it), and that
rule is each follower's own, so the fleet can end up on two plans never certified
against each other. On a refusal of the newest plan the planner answers ERROR (event
``plan_refused_by_follower``: who, why, what it flies instead; keys ``refused_by``,
``refused_plan_stamp``), its heartbeat is WARN with ``refused_by`` until a newer plan,
and it predicts that UAV from the plan it really flies (or from odometry). So it does for a
follower that has not answered but whose heartbeat, sent after a plan's epoch (its
``plan_stamp`` + ``time_into_plan_s``), names neither that plan nor a newer one: that
follower does not fly it, whether its refusal is still on the way or the plan never came
(:meth:`.acceptance.FleetAcceptance.passed_over`). The rejoin still waits for answers (up
to ``REJOIN_WAIT_S``): a follower's heartbeats from a link cut can pass over a late plan
it takes over a moment later. With
``rejoin_on_refusal`` (on by default) it then replans the whole fleet once per trigger, toward
the refused plan's goals, from the plan each UAV flies, with a new epoch now +
``start_delay_s``: the answers of that rejoin carry ``rejoin_of`` (the trigger it follows)
and an empty ``trigger``. A rejoin whose solve fails or ends after its epoch is tried again
with twice the delay, up to ``MAX_REJOIN_ATTEMPTS`` in all (then ERROR
``rejoin_abandoned``); a refusal of a published rejoin plan ends it. A trigger replaces a
waiting rejoin. Why it is on by default: in the fault report's late-plan missions
(2026-12-15, ``bench/fault_report.py --scenarios cut12_late``) one follower of seed 0
took the late plan over (a jump of 0.54 m) and two refused it; with the rejoin off the
fleet flew the two plans to the end and came within 285.5 m (E_d = 300 m). With it on,
5 of 5 seeds ended with every UAV on the rejoin plan, 300.2-329.1 m apart. (It had been
off since the late-plan cut test at sim x5 saw refusals reach the planner up to 2.3 s
apart and rejoin solves of 1.5-3 s under load, beyond that test's 8 s epoch at x5.)

Repeats: a reliable sample lost on a lossy link waits for the writer's next heartbeat
before it is sent again (1-3 s steps measured at 20 % UDP loss). A new sample of the same
plan goes out at once, and with history depth 1 it replaces the lost one in every reader
that missed it; the followers ignore a plan they already hold (same stamp, same
content). The worker checks ``wait_for_all_acked`` (no wait) every period and stops as
soon as every reader acknowledged, so on a sound link (three readers acknowledged a plan
in 7 ms, median of 5, measured) no message is repeated; a newer plan replaces the one
being repeated. Heartbeat key ``plan_repeats``: how many times the newest plan has been
sent again. What it bought at 20 % loss: ``msg_schemas/README.md``.

Restart (``state_file``): every plan published is written to the file first (temporary
file, fsync, rename). A planner that starts with an existing file loads its plans without
solving, re-publishes the newest one unchanged (same stamp, so late joiners get it and
followers already flying it ignore it), reports it (event ``plan_recovered``, then in
every heartbeat), and predicts the next trigger's start states from it. A file it cannot
read, or whose plans name UAVs outside ``uav_ids``, is reported ERROR and ignored (it is
overwritten by the next plan). Why a file and not the followers: :mod:`.plan_store`.
"""
from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from ..core import bernstein
from ..core.boundary import BoundaryState
from ..core.errors import BcbsError, InvalidInputError
from ..core.loiter import loiter_circle
from ..core.problem import DEFAULT_DEGREE, DEFAULT_NODES, DEFAULT_SEPARATION_M, Problem, UavSpec
from . import codec, fast_log, plan_store, qos, run_node
from .acceptance import FleetAcceptance, follower_time_ns_of, match_stamp, stamp_ns_of
from .params import (DEGREE_PARAM_RANGE, Param, ParameterBlock, check_uav_id, validate_vehicle,
                     vehicle_from_values, vehicle_params)

OK, WARN, ERROR = DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0]
#: Rejoin solves per trigger that may publish nothing (failed, or late: each next one with
#: twice the start delay) before the planner gives up and asks for a trigger.
MAX_REJOIN_ATTEMPTS = 3
#: Wall seconds a rejoin waits, after the first refusal, for every follower of the refused
#: plan to answer it (accepted or refused), so that each UAV is planned from what it flies.
REJOIN_WAIT_S = 3.0
#: Plans remembered (the newest few; a trigger's t0 or an odometry stamp may fall before
#: the newest epoch, and the prediction needs the plan flown then). Also what the state
#: file holds.
PLAN_HISTORY = 4
#: Smallest gap between the epochs of two requests, ns (1 ms: distinct in every
#: ``plan_stamp`` text, whose 9 decimals of a float keep 0.2 us at ROS wall time).
EPOCH_STEP_NS = 1_000_000
#: Values of the ``optimizer`` parameter: ``bcbs_ros.core.solver.OPTIMIZERS``, repeated here
#: because the solver module (SciPy's optimizers) is imported only by the worker.
OPTIMIZERS = ("slsqp", "interior")


def planner_params():
    return [
        Param("uav_ids", ["uav1", "uav2", "uav3"], "Ids of the UAVs this planner commands (ROS names).",
              read_only=True),
        Param("separation_m", DEFAULT_SEPARATION_M, "Minimum separation E_d between every pair, m.", 1.0, 1.0e5),
        Param("degree", DEFAULT_DEGREE, "Bezier degree n of every axis (-).", *DEGREE_PARAM_RANGE),
        Param("nodes", DEFAULT_NODES, "LGL nodes m at which the NLP imposes the path constraints (-).", 10, 2000),
        Param("optimizer", "slsqp",
              "What solves the requested degree: 'slsqp' (default) or 'interior' (quality mode: a "
              "primal-dual interior-point method from the verified degree-6 plan, or on a replan from the "
              "rest of the plan in force; case 1 at degree 16 in about 0.15 s CPU, 0.5 % above the "
              "collocation optimum, where SLSQP needs about 0.9 s at m = 100; SLSQP takes over where it "
              "gives no verified plan).",
              read_only=False),
        Param("max_odom_age_s", 0.5, "Odometry older than this (ROS time) at a trigger is stale, s.", 0.001, 3600.0),
        Param("solve_budget_s", 0.0, "Wall-time budget of one solve, s (0: none). When it runs out after a "
              "lower degree of the solver's warm-start chain was verified, that plan is published (WARN, "
              "anytime_degree); otherwise no plan and the plan in force stays.", 0.0, 600.0),
        Param("start_delay_s", 2.0,
              "Plan epoch t0 = trigger time + this, s of ROS time: long enough to solve and deliver.",
              0.01, 600.0),
        Param("max_plan_deviation_m", 50.0,
              "A UAV whose odometry is further than this from the plan it flies is predicted from "
              "odometry instead, m.", 0.1, 1.0e5),
        Param("rejoin_on_refusal", True,
              "When a follower refuses the newest plan (it came after its epoch, or its airframe cannot fly "
              "it), replan the whole fleet once, from the plan each UAV really flies, toward the newest "
              "plan's goals (-). Off: the fleet may fly plans never certified against each other.",
              read_only=False),
        Param("plan_repeat_period_s", 0.1,
              "Until every /fleet/plan reader acknowledged the newest plan, publish it again (same stamp) "
              "every this many wall seconds, s (0: never; a lost reliable sample otherwise waits for the "
              "DDS heartbeat).", 0.0, 60.0),
        Param("plan_repeat_for_s", 5.0,
              "Stop repeating a plan that is still not acknowledged this many wall seconds after it was "
              "published, s.", 0.0, 600.0),
        Param("state_file", "",
              "Path of the file that keeps the plans in force across a restart (written atomically on "
              "every publish, loaded at start); empty: off. One file per mission.", read_only=True),
        *vehicle_params(),
    ]


def _validate(values):
    ids = values["uav_ids"]
    for k, uid in enumerate(ids):
        check_uav_id(uid, f"uav_ids[{k}]")
    if len(set(ids)) != len(ids):
        raise InvalidInputError("uav_ids", ids, "ids must be unique")
    if values["optimizer"] not in OPTIMIZERS:
        raise InvalidInputError("optimizer", values["optimizer"], f"must be one of {', '.join(map(repr, OPTIMIZERS))}")
    if "\0" in values["state_file"]:
        raise InvalidInputError("state_file", values["state_file"], "must not contain NUL")
    validate_vehicle(values)


def _seconds(ns):
    return "" if ns is None else f"{ns * 1e-9:.9f}"


def final_state(plan: codec.FleetPlan, uav_id: str):
    """(position (3,) m, velocity (3,) m/s) of ``uav_id`` at the end of ``plan`` (tau = 1).

    Closed form of a Bezier curve's end: p(T) = P_n, p'(T) = n (P_n - P_{n-1}) / T.
    """
    P = plan.control_points_of(uav_id)
    n = P.shape[0] - 1
    return P[-1].copy(), n * (P[-1] - P[-2]) / plan.duration_s


class _Repeat:
    """The newest plan message, sent again until every reader acknowledged it."""

    def __init__(self, msg, period_s, for_s):
        now = time.monotonic()
        self.msg = msg
        self.period_s = period_s
        self.published = now
        self.until = now + for_s
        self.due = now + period_s
        self.count = 0  # re-publications so far


class _Request:
    """A validated trigger waiting for the worker (``rejoin``: made by the planner itself
    after a follower refused the newest plan; ``seq`` is then the trigger it answers)."""

    def __init__(self, seq, tag, trigger, now_ns, t0_ns, odometry, values, rejoin_target=None, attempt=0):
        self.received = time.monotonic()
        self.seq = seq
        self.tag = tag  # the trigger's header stamp, s, echoed as trigger_stamp
        self.trigger = trigger
        self.now_ns = now_ns
        self.t0_ns = t0_ns
        self.odometry = odometry  # {id: OdometrySample or None} for every id of uav_ids
        self.values = values  # parameter snapshot
        self.rejoin_target = rejoin_target  # the refused plan whose goals a rejoin flies to
        self.attempt = attempt  # rejoin attempts before this one

    @property
    def rejoin(self) -> bool:
        return self.rejoin_target is not None

    @property
    def label(self) -> str:
        return f"rejoin after trigger {self.seq}" if self.rejoin else f"trigger {self.seq}"

    @property
    def answers(self) -> dict:
        """The ``trigger`` key-value its answers carry (empty for a rejoin, which answers
        no trigger of the operator's) and ``rejoin_of``."""
        return {"seq": None if self.rejoin else self.seq, "rejoin_of": self.seq if self.rejoin else ""}


class Planner(Node):
    def __init__(self):
        super().__init__("planner")
        self.params = ParameterBlock(self, planner_params(), validate=_validate)
        self.log = self.get_logger()
        self.uav_ids = tuple(self.params["uav_ids"])
        self._state_file = self.params["state_file"]
        self._lock = threading.Condition()
        self._odom: dict = {}
        self._history: list = []  # [plan_store.StoredPlan], oldest first, <= PLAN_HISTORY
        self._plan_source = ""
        self._pending: _Request | None = None
        self._solving = False
        self._solver_ready = False  # set by the worker once the solver is imported
        self._seq = 0
        # What the followers say they fly (their /diagnostics), and whether the automatic
        # rejoin for the newest trigger was spent: one per trigger, so that a follower that
        # can never fly this planner's plans does not make it replan forever.
        self._acceptance = FleetAcceptance()
        self._rejoin_spent = False
        self._rejoin_due = None  # (refused plan, monotonic deadline) until its rejoin is enqueued
        # Epoch of the request the worker solves (it may still be published), ns.
        self._inflight_t0_ns = None
        self._repeat: _Repeat | None = None  # the plan being repeated, see "Repeats"
        self._repeats_of_newest = 0
        self._closing = False
        self._startup_report = None  # (level, event, message, values) for the first heartbeat
        # What the heartbeat says of the state file: "" (off), "ok", or the problem (WARN).
        self._state_problem = ""
        self._pub_plan = self.create_publisher(MultiDOFJointTrajectory, "/fleet/plan", qos.PLAN)
        self._pub_markers = self.create_publisher(MarkerArray, "/fleet/plan_markers", qos.MARKERS)
        # A reader that matches gets a heartbeat at once (and the start-up report, if it
        # still waits): a monitor, or the operator after a restart, learns the plan in
        # force without waiting for the next period.
        self._pub_diag = self.create_publisher(
            DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_diag_matched))
        if self._state_file:
            self._recover()
        for uid in self.uav_ids:
            self.create_subscription(Odometry, f"/{uid}/odom", lambda m, u=uid: self._on_odom(u, m), qos.ODOMETRY)
        self.create_subscription(MultiDOFJointTrajectory, "/fleet/replan", self._on_trigger, qos.TRIGGER)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, qos.DIAGNOSTICS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._heartbeat, clock=steady)
        # One early heartbeat, once discovery has had a moment: a restarted planner reports
        # its recovered plan without waiting for the first full period.
        self._early = self.create_timer(0.3, self._early_heartbeat, clock=steady)
        # The deadline of a due rejoin; the answers themselves are checked as they come.
        self.create_timer(0.5, self._rejoin_when_answered, clock=steady)
        self._worker = threading.Thread(target=self._work, name="bcbs_solver", daemon=True)
        self._worker.start()
        fast_log(self.log, LoggingSeverity.INFO,
             f"planner: uav_ids {list(self.uav_ids)}, E_d {self.params['separation_m']:g} m, "
             f"degree {self.params['degree']}, start_delay {self.params['start_delay_s']:g} s, "
             f"state_file {self._state_file or '(off)'}")

    def close(self):
        with self._lock:
            self._closing = True
            self._lock.notify_all()
        self._worker.join(timeout=5.0)

    # ------------------------------------------------------------------ restart

    def _recover(self):
        """Load the state file; re-publish its newest plan unchanged. Never raises."""
        path = self._state_file
        try:
            stored = plan_store.load_plans(path)
            for item in stored:
                foreign = [u for u in item.plan.uav_ids if u not in self.uav_ids]
                if foreign:
                    raise InvalidInputError(f"{path}: uav_ids", foreign,
                                            f"not in this planner's uav_ids {list(self.uav_ids)}: a file of "
                                            "another fleet or mission")
        except BcbsError as exc:
            text = f"state file refused, starting with no plan in force: {exc}"
            self._state_problem = f"refused at start: {exc}"
            fast_log(self.log, LoggingSeverity.ERROR, text)
            self._startup_report = (ERROR, "state_file_refused", text, {})
            return
        if not stored:
            fast_log(self.log, LoggingSeverity.INFO, f"state file {path} does not exist yet: starting with no plan "
                                                 "in force")
            return
        self._history = stored[-PLAN_HISTORY:]
        self._plan_source = "recovered"
        newest = self._history[-1]
        plan = newest.plan
        msg = codec.plan_to_msg(plan)
        self._pub_plan.publish(msg)
        self._start_repeat(msg, self.params.values)
        self._pub_markers.publish(codec.plan_markers(plan))
        text = (f"plan recovered from {path} without solving: epoch {plan.epoch_s:.3f} s, "
                f"T = {plan.duration_s:.3f} s, {len(plan.uav_ids)} UAVs; re-published unchanged")
        fast_log(self.log, LoggingSeverity.INFO, text)
        self._startup_report = (OK, "plan_recovered", text, {
            "T_s": f"{plan.duration_s:.3f}", "plan_source": "recovered", "uav_ids": ",".join(plan.uav_ids),
            "certified_min_separation_m": f"{newest.certified_min_separation_m:.1f}"})

    # ------------------------------------------------------------------ diagnostics

    def _diag(self, level, event, message, seq=None, trigger_stamp="", **values):
        with self._lock:
            stamp = self._history[-1].plan.stamp_ns if self._history else None
        kv = {"event": event, "trigger": "" if seq is None else seq, "trigger_stamp": trigger_stamp,
              "solve_time_ms": "", "T_s": "", "certified_min_separation_m": "", "iterations": "",
              "plan_stamp": _seconds(stamp)}
        kv.update(values)
        if self._closing and event != "heartbeat":
            fast_log(self.log, LoggingSeverity.INFO, f"(closing) {message}")
            return
        self._pub_diag.publish(codec.diagnostic_array(self.get_clock().now().nanoseconds, level, message, kv))
        fast_log(self.log, {ERROR: LoggingSeverity.ERROR, WARN: LoggingSeverity.WARN}.get(level, LoggingSeverity.INFO),
             message)

    def _on_diag_matched(self, info):
        if info.current_count_change > 0:
            self._heartbeat()

    def _early_heartbeat(self):
        self._early.cancel()
        self._heartbeat()

    def _heartbeat(self):
        # /diagnostics is volatile: the one-off start-up report waits until a reader has
        # matched (the heartbeat's plan_stamp, T_s and plan_source carry it anyway).
        # The planner's own /diagnostics reader (the followers' statuses) matches its
        # writer too: wait for one more, the monitor's.
        if self._startup_report is not None and self._pub_diag.get_subscription_count() > 1:
            level, event, text, values = self._startup_report
            self._startup_report = None
            self._diag(level, event, text, **values)
        now = self.get_clock().now().nanoseconds
        max_age = self.params["max_odom_age_s"]
        fresh, stale = [], []
        with self._lock:
            busy = self._solving or self._pending is not None or not self._solver_ready
            loading = not self._solver_ready
            for u in self.uav_ids:
                odom = self._odom.get(u)
                if odom is None:
                    stale.append(f"{u} none")
                elif now <= 0:
                    # Under use_sim_time before the first /clock, the age of early odometry
                    # (stamps below max_odom_age_s) looked fresh, and a client that waited for
                    # fresh odometry sent a trigger the planner had to refuse (fault report,
                    # 20 % loss: /clock's reader matched seconds after odometry's).
                    stale.append(f"{u} (no ROS time yet: no /clock received)")
                elif now - odom.stamp_ns > max_age * 1e9:
                    stale.append(f"{u} {(now - odom.stamp_ns) * 1e-9:.2f} s")
                elif odom.stamp_ns - now > max_age * 1e9:  # clocks that disagree
                    stale.append(f"{u} {(now - odom.stamp_ns) * 1e-9:.2f} s (ahead of this clock)")
                else:
                    fresh.append(u)
            newest = self._history[-1] if self._history else None
            source = self._plan_source
            refused_by = sorted(self._acceptance.refusals(newest.plan.stamp_ns)) if newest is not None else []
            repeats = self._repeats_of_newest
        level, text = OK, "loading the solver" if loading else "solving" if busy else "idle"
        if stale:
            level = WARN
            text += f"; odometry older than max_odom_age_s = {max_age:g} s or missing: {', '.join(stale)}"
        if self._state_problem:
            level = WARN
            text += f"; state file {self._state_problem}"
        if refused_by:
            level = WARN
            text += (f"; the newest plan was refused by {', '.join(refused_by)}: the fleet flies more than one "
                     "plan")
        plan = None if newest is None else newest.plan
        self._pub_diag.publish(codec.diagnostic_array(now, level, text, {
            "event": "heartbeat", "trigger": self._seq, "fresh_odometry": ",".join(fresh),
            "stale_odometry": ", ".join(stale), "busy": str(busy).lower(),
            "plan_stamp": "" if plan is None else _seconds(plan.stamp_ns),
            "T_s": "" if plan is None else f"{plan.duration_s:.3f}",
            "certified_min_separation_m": "" if newest is None else f"{newest.certified_min_separation_m:.1f}",
            "plan_source": source, "refused_by": ",".join(refused_by), "plan_repeats": repeats,
            "state_file": "" if not self._state_file else (self._state_problem or "ok")}))

    # ------------------------------------------------------------------ inputs

    def _on_odom(self, uid, msg):
        try:
            sample = codec.decode_odometry(msg)
        except BcbsError as exc:
            self.log.warn(f"ignored odometry of {uid}: {exc}", throttle_duration_sec=5.0)
            return
        with self._lock:
            self._odom[uid] = sample

    def _on_trigger(self, msg):
        self._seq += 1
        seq = self._seq
        self._rejoin_spent = False
        self._rejoin_due = None  # this trigger replans the whole fleet anyway
        now = self.get_clock().now().nanoseconds
        try:
            tag = _seconds(codec.time_to_ns(msg.header.stamp))
        except Exception:  # a message this broken still gets its answer
            tag = ""
        try:
            if now <= 0:
                # use_sim_time before the first /clock message: every epoch and age
                # computed now would be relative to t = 0.
                raise InvalidInputError("ROS time", now, "the clock has not started (use_sim_time and no /clock "
                                                         "received yet)")
            trigger = codec.decode_trigger(msg)
            unknown = [u for u in trigger.uav_ids if u not in self.uav_ids]
            if unknown:
                raise InvalidInputError("joint_names", unknown,
                                        f"unknown UAV id; this planner commands {list(self.uav_ids)}")
            values = dict(self.params.values)
            with self._lock:
                odometry = {u: self._odom.get(u) for u in self.uav_ids}
            for uid in trigger.uav_ids:
                self._check_fresh(uid, odometry[uid], now, values["max_odom_age_s"])
        except BcbsError as exc:
            self._diag(ERROR, "trigger_refused", f"trigger {seq} refused: {exc}; plan in force kept", seq, tag)
            return
        except Exception as exc:  # a hostile message must not take the planner down
            self._diag(ERROR, "trigger_refused", f"trigger {seq} refused: unreadable ({exc!r}); plan in force "
                                                 "kept", seq, tag)
            return
        with self._lock:
            t0 = self._next_epoch_locked(now, values)
        request = _Request(seq, tag, trigger, now, t0, odometry, values)
        with self._lock:
            replaced = self._pending
            self._pending = request
            self._lock.notify_all()
        if replaced is not None:
            self._diag(WARN, "superseded", f"{replaced.label} superseded by trigger {seq} before its solve "
                                           "started (the latest trigger wins)", trigger_stamp=replaced.tag,
                       **replaced.answers)

    def _on_diagnostics(self, msg):
        """Follower statuses: which plan each UAV holds, and its refusals of our plans."""
        try:
            statuses = codec.follower_statuses(msg)
        except Exception:  # a hostile message must not take the planner down
            return
        with self._lock:
            plans = {s.plan.stamp_ns: s.plan for s in self._history}
            newest = self._history[-1].plan if self._history else None
        for uid, _level, message, kv in statuses:
            if uid not in self.uav_ids:
                continue
            stamps = [match_stamp(stamp_ns_of(kv.get(key, "")), plans)
                      for key in ("plan_stamp", "pending_plan_stamp")]
            with self._lock:
                refusal = self._acceptance.observe(uid, kv.get("event", ""), *stamps, message=message,
                                                   follower_time_ns=follower_time_ns_of(stamps[0], kv.get("time_into_plan_s", "")))
            if refusal is not None and refusal.stamp_ns in plans:  # not a plan of ours: not our business
                self._on_refusal(refusal, plans[refusal.stamp_ns], newest)
        if self._rejoin_due is not None:
            self._rejoin_when_answered()

    def _on_refusal(self, refusal, plan, newest):
        """A follower refused one of our plans: say so, and rejoin the fleet if it is the newest."""
        uid = refusal.uav_id
        with self._lock:
            held = self._plan_at(uid, plan.stamp_ns, lock=False)
        stays = f"the plan with epoch {held.epoch_s:.3f} s" if held is not None else "straight flight (no plan)"
        if plan is not newest:
            self._diag(WARN, "plan_refused_by_follower",
                       f"{uid} refused the plan with epoch {plan.epoch_s:.3f} s ({refusal.reason}); a newer plan "
                       "has been published since", refused_by=uid, refused_plan_stamp=_seconds(plan.stamp_ns))
            return
        split = (f"{uid} refused the newest plan (epoch {plan.epoch_s:.3f} s): {refusal.reason}. It stays on "
                 f"{stays}, so the fleet no longer flies one plan certified as a whole")
        rejoin = self.params["rejoin_on_refusal"] and not self._rejoin_spent
        if rejoin:
            then = "replanning the fleet from the plan each UAV flies toward the same goals (rejoin)"
        elif not self.params["rejoin_on_refusal"]:
            then = "rejoin_on_refusal is off: send a trigger"
        elif self._rejoin_due is not None and self._rejoin_due[0].stamp_ns == plan.stamp_ns:
            # A later answer to the same plan: the rejoin it belongs to is still waiting
            # for every answer (the fault report's text said "spent" here, 0.65 s before
            # that rejoin was published).
            then = "the rejoin for this plan is waiting for every follower's answer and will plan it too"
        else:
            then = "the automatic rejoin for this trigger was already spent: send a trigger"
        self._diag(ERROR, "plan_refused_by_follower", f"{split}; {then}", refused_by=uid,
                   refused_plan_stamp=_seconds(plan.stamp_ns))
        if not rejoin:
            return
        self._rejoin_spent = True
        # Not at once: the other followers' answers to the same late plan come within a
        # few hundred ms, and a UAV not heard from yet would be predicted on the refused
        # plan (CI: a rejoin refused because two such starts were 291 m apart).
        self._rejoin_due = (plan, time.monotonic() + REJOIN_WAIT_S)

    def _rejoin_when_answered(self):
        """Timer: enqueue the due rejoin once every UAV of its plan answered it, or after
        REJOIN_WAIT_S."""
        due = self._rejoin_due
        if due is None:
            return
        plan, deadline = due
        with self._lock:
            # Only an answer counts, not a heartbeat that passed the plan over: heartbeats
            # queued during a link cut arrive just before the plan_accepted of a follower
            # that then took the late plan over, and would start the rejoin without it.
            answered = all(self._acceptance.refused(u, plan.stamp_ns)
                           or (self._acceptance.newest_held(u) or -1) >= plan.stamp_ns for u in plan.uav_ids)
        if answered or time.monotonic() >= deadline:
            self._rejoin_due = None
            self._enqueue_rejoin(plan)

    def _enqueue_rejoin(self, plan, attempt=0):
        """A request toward ``plan``'s goals for every UAV in it, epoch now + start_delay_s
        * 2**attempt, unless a trigger already waits (it replans the whole fleet anyway)."""
        now = self.get_clock().now().nanoseconds
        values = dict(self.params.values)
        values["start_delay_s"] *= 2 ** attempt
        goals = [final_state(plan, u) for u in plan.uav_ids]
        try:
            trigger = codec.ReplanRequest(now, tuple(plan.uav_ids), np.array([g[0] for g in goals]),
                                          np.array([g[1] for g in goals]))
        except BcbsError as exc:
            self._diag(ERROR, "rejoin_refused", f"rejoin after trigger {self._seq} impossible: {exc}",
                       rejoin_of=self._seq)
            return
        with self._lock:
            if self._pending is not None:
                return
            odometry = {u: self._odom.get(u) for u in self.uav_ids}
            self._pending = _Request(self._seq, "", trigger, now, self._next_epoch_locked(now, values),
                                     odometry, values, rejoin_target=plan, attempt=attempt)
            self._lock.notify_all()

    def _retry_rejoin(self, req):
        """After a rejoin that published nothing (its solve failed or ended after its
        epoch): again with twice the start delay, up to MAX_REJOIN_ATTEMPTS in all, while
        its plan is still the newest and still refused."""
        with self._lock:
            newest = self._history[-1].plan if self._history else None
            current = newest is not None and newest.stamp_ns == req.rejoin_target.stamp_ns \
                and bool(self._acceptance.refusals(newest.stamp_ns))
        if not current:
            return
        if req.attempt + 1 >= MAX_REJOIN_ATTEMPTS:
            self._diag(ERROR, "rejoin_abandoned", f"{req.label}: no rejoin plan after {MAX_REJOIN_ATTEMPTS} "
                       "attempts; the fleet still flies more than one plan: send a trigger", rejoin_of=req.seq)
            return
        fast_log(self.log, LoggingSeverity.WARN, f"{req.label}: trying again with start_delay_s "
                 f"{req.values['start_delay_s'] * 2:g} s (attempt {req.attempt + 2} of {MAX_REJOIN_ATTEMPTS})")
        self._enqueue_rejoin(req.rejoin_target, req.attempt + 1)

    def _next_epoch_locked(self, now_ns, values):
        """Epoch of a new request, ns: now + start_delay_s, and at least EPOCH_STEP_NS after
        the newest plan's epoch and the epoch of the request being solved (point 2 above).
        Call with the lock held."""
        t0 = now_ns + int(round(values["start_delay_s"] * 1e9))
        earlier = [s.plan.stamp_ns for s in self._history[-1:]]
        if self._inflight_t0_ns is not None:
            earlier.append(self._inflight_t0_ns)
        return max([t0] + [e + EPOCH_STEP_NS for e in earlier])

    @staticmethod
    def _check_fresh(uid, odom, now_ns, max_age, why=""):
        if odom is None:
            raise InvalidInputError(f"/{uid}/odom", None, f"no odometry received{why}: cannot plan from an "
                                                          "unknown state")
        age = (now_ns - odom.stamp_ns) * 1e-9
        if age > max_age:
            raise InvalidInputError(f"/{uid}/odom", f"{age:.3f} s old",
                                    f"stale odometry (max_odom_age_s = {max_age:g}){why}")
        if age < -max_age:
            raise InvalidInputError(f"/{uid}/odom", f"{-age:.3f} s ahead",
                                    f"stamped ahead of this planner's ROS time ({now_ns * 1e-9:.3f} s) by more than "
                                    f"max_odom_age_s = {max_age:g}: the clocks disagree{why}")

    # ------------------------------------------------------------------ worker

    def _work(self):
        # scipy.optimize is imported here, in the worker, not at module import: it is half
        # of the planner's import time (1.2 of 2.5 s measured on a loaded 2-core machine),
        # and a restarted planner must be up and reporting its recovered plan first.
        from ..core.solver import SolverOptions, solve
        self._solve = solve
        self._solver_options = SolverOptions
        self._warm_up()
        with self._lock:
            self._solver_ready = True
        while True:
            repeat = None
            with self._lock:
                while self._pending is None and not self._closing:
                    repeat = self._repeat
                    if repeat is None:
                        self._lock.wait()
                        continue
                    wait_s = repeat.due - time.monotonic()
                    if wait_s <= 0.0:
                        break
                    self._lock.wait(wait_s)
                    repeat = None
                if self._closing:
                    return
                if self._pending is not None:
                    repeat = None
                    request, self._pending = self._pending, None
                    self._solving = True
                    self._inflight_t0_ns = request.t0_ns
            if repeat is not None:
                try:
                    self._repeat_step(repeat)
                except Exception as exc:  # never let a DDS hiccup kill the worker
                    with self._lock:
                        if self._repeat is repeat:
                            self._repeat = None
                    fast_log(self.log, LoggingSeverity.WARN, f"plan re-publication stopped: {exc!r}")
                continue
            try:
                published = self._handle(request)
                if request.rejoin and not published:
                    self._retry_rejoin(request)
            except Exception as exc:  # a bug must not kill the worker: report and go on
                try:
                    self._diag(ERROR, "internal_error", f"{request.label}: internal error {exc!r}; plan in "
                                                        "force kept", trigger_stamp=request.tag,
                               **request.answers)
                except Exception:  # the node is being destroyed
                    pass
            finally:
                with self._lock:
                    self._solving = False
                    self._inflight_t0_ns = None

    def _warm_up(self):
        """One case-1 solve and the plan path after it (plan, message, markers, the
        prediction on it), nothing published: the first trigger of a process otherwise pays
        for the first calls (measured in three fresh processes at load 6-7: the first case-1
        solve 24-43 ms, the next two 20-29 ms; the plan path after it 1.7-6.2 ms, then
        0.8-5.5 ms). Never raises."""
        try:
            from ..core.scenario import load_scenario
            problem = load_scenario("case1")
            result = self._solve(problem, budget_s=5.0)
            if not result.success:
                return
            ids = tuple(u.id for u in problem.uavs)
            plan = codec.make_plan(10**9, ids, result.control_points, result.T_s)
            codec.plan_to_msg(plan)
            codec.plan_markers(plan)
            vehicle = problem.uavs[0].vehicle
            for t_ns in (10**9, 10**9 + int(2 * result.T_s * 1e9)):
                self._plan_state(plan, ids[0], t_ns, vehicle)
            final_state(plan, ids[0])
        except Exception as exc:  # a warm-up must never stop the planner
            fast_log(self.log, LoggingSeverity.WARN, f"solver warm-up failed (the first trigger will be slower): {exc!r}")

    def _start_repeat(self, msg, values):
        """After publishing ``msg``: repeat it until acknowledged (see "Repeats")."""
        period = values["plan_repeat_period_s"]
        with self._lock:
            self._repeats_of_newest = 0
            self._repeat = _Repeat(msg, period, values["plan_repeat_for_s"]) if period > 0.0 else None
            self._lock.notify_all()

    def _repeat_step(self, repeat: _Repeat):
        """One period of the repetition, in the worker: done if every reader acknowledged,
        given up after ``plan_repeat_for_s``, else the same message once more."""
        now = time.monotonic()
        if self._pub_plan.wait_for_all_acked(Duration(seconds=0)):
            done = ""
        elif now >= repeat.until:
            done = (f"plan with epoch {codec.time_to_ns(repeat.msg.header.stamp) * 1e-9:.3f} s still not "
                    f"acknowledged by every reader {now - repeat.published:.1f} s after it was published "
                    f"({repeat.count} re-publications): left to DDS's own retransmission")
        else:
            self._pub_plan.publish(repeat.msg)
            with self._lock:
                repeat.count += 1
                repeat.due = time.monotonic() + repeat.period_s
                if self._repeat is repeat:
                    self._repeats_of_newest = repeat.count
            return
        with self._lock:
            if self._repeat is repeat:
                self._repeat = None
        if done:
            fast_log(self.log, LoggingSeverity.WARN, done)

    def _plan_at(self, uid, t_ns, lock=True):
        """The plan ``uid`` flies at ``t_ns``: the newest with ``uid`` whose epoch is <= t_ns
        and that its follower neither refused nor passed over (its heartbeats past that
        epoch name an older plan), or None. ``lock=False``: the caller holds it."""
        if lock:
            with self._lock:
                return self._plan_at(uid, t_ns, lock=False)
        flown = [s.plan for s in self._history if s.plan.stamp_ns <= t_ns and uid in s.plan.uav_ids
                 and not self._acceptance.refused(uid, s.plan.stamp_ns)
                 and not self._acceptance.passed_over(uid, s.plan.stamp_ns)]
        return flown[-1] if flown else None

    def _predict(self, uid, odom, t0_ns, vehicle, max_dev_m):
        """(position (3,), velocity (3,), source text, the plan it came from or None) of
        ``uid`` at t0."""
        plan_then = self._plan_at(uid, t0_ns)
        plan_now = self._plan_at(uid, odom.stamp_ns)
        if plan_then is not None:
            if plan_now is not None:
                p_odom_plan = self._plan_state(plan_now, uid, odom.stamp_ns, vehicle)[0]
                dev = float(np.linalg.norm(p_odom_plan - odom.position_m))
            else:
                # No plan in force yet at the odometry's stamp (a trigger between a plan's
                # publication and its epoch): the UAV holds straight flight until then,
                # so that is where the plan must start.
                dt = (plan_then.stamp_ns - odom.stamp_ns) * 1e-9
                p_hold = odom.position_m + odom.velocity_mps * dt
                dev = float(np.linalg.norm(plan_then.control_points_of(uid)[0] - p_hold))
            if dev <= max_dev_m:
                p, v = self._plan_state(plan_then, uid, t0_ns, vehicle)
                return p, v, "plan", plan_then
            source = f"odometry ({dev:.1f} m off its plan)"
        else:
            source = "odometry"
        dt = (t0_ns - odom.stamp_ns) * 1e-9
        return odom.position_m + odom.velocity_mps * dt, odom.velocity_mps.copy(), source, None

    @staticmethod
    def _warm_start(specs, plans, t0_ns):
        """The solver's start from the rest of the plan in force: ``(T left s, rows)`` with,
        per UAV spec, the part of its curve after t0 (de Casteljau at tau0, (n+1, 3)) when
        it is predicted from that plan and keeps that plan's goal, else None; None when
        no UAV qualifies. ``plans``: the plan each UAV's start came from, or None. (Measured
        on case-1 replans with the goals kept, README "The solver": at tau0 <= 0.5, 6-16
        SLSQP iterations instead of 10-34; at tau0 0.6-0.8, 21-33 instead of 17-26, no gain.)"""
        stamps = [p.stamp_ns for p in plans if p is not None]
        if not stamps:
            return None
        stamp = max(set(stamps), key=stamps.count)  # the plan most of the fleet flies
        plan = next(p for p in plans if p is not None and p.stamp_ns == stamp)
        tau0 = plan.time_into_plan_s(t0_ns) / plan.duration_s
        if not 0.0 < tau0 < 1.0:
            return None
        rows = []
        for spec, used in zip(specs, plans):
            row = None
            if used is not None and used.stamp_ns == stamp and spec.degree == (plan.degree,) * 3:
                goal_p, goal_v = final_state(plan, spec.id)
                if np.allclose(goal_p, spec.goal.position, atol=1e-6) \
                        and np.allclose(goal_v, spec.goal.velocity, atol=1e-6):
                    row = bernstein.subdivide(plan.control_points_of(spec.id), tau0)[1]
            rows.append(row)
        if all(r is None for r in rows):
            return None
        return plan.duration_s * (1.0 - tau0), rows

    @staticmethod
    def _plan_state(plan, uid, t_ns, vehicle):
        traj = plan.trajectory_of(uid)
        t = plan.time_into_plan_s(t_ns)
        if t <= plan.duration_s:
            p, v, _ = traj.sample(max(t, 0.0))
            return p[0], v[0]
        p_end, v_end, _ = traj.sample(plan.duration_s)
        p, v, _ = loiter_circle(p_end[0], v_end[0], vehicle).sample(t - plan.duration_s)
        return p[0], v[0]

    def _fleet_goals(self, req: _Request):
        """({id: (goal position (3,), goal velocity (3,), field text)} in uav_ids order,
        kept-goal ids, left-out ids); raises InvalidInputError for an unnamed UAV it
        cannot cover."""
        trig, max_age = req.trigger, req.values["max_odom_age_s"]
        with self._lock:
            newest = self._history[-1].plan if self._history else None
        named = {uid: (trig.goal_positions[k], trig.goal_velocities[k], f"points[0].velocities[{k}].linear")
                 for k, uid in enumerate(trig.uav_ids)}
        goals, kept, left_out, uncovered = {}, [], [], []
        for uid in self.uav_ids:
            if uid in named:
                goals[uid] = named[uid]
                continue
            odom = req.odometry.get(uid)
            if newest is not None and uid in newest.uav_ids:
                self._check_fresh(uid, odom, req.now_ns, max_age,
                                  f" ({uid} is not named but flies the plan in force, so the new plan must "
                                  "cover it)")
                p, v = final_state(newest, uid)
                goals[uid] = (p, v, f"goal of {uid} kept from the plan in force")
                kept.append(uid)
            elif odom is not None and (req.now_ns - odom.stamp_ns) * 1e-9 <= max_age:
                uncovered.append(uid)
            else:
                left_out.append(uid)
        if uncovered:
            raise InvalidInputError(
                "joint_names", list(trig.uav_ids),
                f"{', '.join(uncovered)} {'fly' if len(uncovered) > 1 else 'flies'} (fresh odometry) with no plan "
                "in force and no goal in this trigger: name every flying UAV, so that the plan is certified "
                "against it")
        return goals, kept, left_out

    def _handle(self, req: _Request) -> bool:
        """Solve one request and publish its plan; True if a plan was published."""
        values, trig = req.values, req.trigger
        try:
            goals, kept, left_out = self._fleet_goals(req)
        except BcbsError as exc:
            self._diag(ERROR, "trigger_refused", f"{req.label} refused: {exc}; plan in force kept",
                       trigger_stamp=req.tag, **req.answers)
            return False
        try:
            vehicle = vehicle_from_values(values)
            uavs, sources, plans_used = [], [], []
            for uid, (goal_p, goal_v, field) in goals.items():
                p, v, src, used = self._predict(uid, req.odometry[uid], req.t0_ns, vehicle,
                                                values["max_plan_deviation_m"])
                plans_used.append(used)
                sources.append(f"{uid} from {src}")
                start = BoundaryState.from_position_velocity(p, v, field=f"{uid} start velocity",
                                                             position_field=f"{uid} start position")
                goal = BoundaryState.from_position_velocity(goal_p, goal_v, field=field)
                if uid in trig.uav_ids:
                    self._check_reachable(uid, trig.uav_ids.index(uid), goal, vehicle)
                uavs.append(UavSpec(id=uid, start=start, goal=goal, vehicle=vehicle, degree=values["degree"]))
            problem = Problem(uavs=tuple(uavs), separation_m=values["separation_m"], nodes=values["nodes"])
        except BcbsError as exc:
            self._diag(ERROR, "trigger_refused", f"{req.label} refused: invalid start or goal: {exc}; "
                                                 "plan in force kept", trigger_stamp=req.tag, **req.answers)
            return False
        ids = tuple(goals)
        scope = dict(uav_ids=",".join(ids), named=",".join(trig.uav_ids), kept_goals=",".join(kept),
                     left_out=",".join(left_out), start_states="; ".join(sources))
        budget = values["solve_budget_s"] or None
        warm = self._warm_start(problem.uavs, plans_used, req.t0_ns)
        scope["warm_start"] = "" if warm is None else ",".join(
            u.id for u, row in zip(problem.uavs, warm[1]) if row is not None)
        result = self._solve(problem, budget_s=budget, warm_start=warm,
                             options=self._solver_options(optimizer=values["optimizer"]))
        cert = result.report.separation.min_lower_bound_m if result.report is not None else math.nan
        stats = dict(solve_time_ms=f"{result.solve_time_s * 1e3:.1f}", T_s=f"{result.T_s:.3f}",
                     certified_min_separation_m=f"{cert:.1f}", iterations=result.iterations,
                     optimizer=result.stats.get("optimizer", ""), **scope)
        if not result.success:
            self._diag(ERROR, "solve_failed", f"{req.label}: no certified-safe plan "
                                              f"({result.status.value}): {result.message}; plan in force kept",
                       trigger_stamp=req.tag, **req.answers, cause=result.status.value, **stats)
            return False
        now = self.get_clock().now().nanoseconds
        if now >= req.t0_ns:
            self._diag(ERROR, "late", f"{req.label}: the solve finished {(now - req.t0_ns) * 1e-9:.3f} s after "
                                      f"the plan epoch; raise start_delay_s ({values['start_delay_s']:g} s); "
                                      "plan in force kept", trigger_stamp=req.tag, **req.answers, **stats)
            return False
        plan = codec.make_plan(req.t0_ns, ids, result.control_points, result.T_s)
        stored = plan_store.StoredPlan(plan, float(cert))
        with self._lock:
            if self._closing:
                return False
            history = (self._history + [stored])[-PLAN_HISTORY:]
        # The file first: a crash between the two then leaves a planner that knows a plan
        # the followers may not have yet, and its re-publication at restart delivers it;
        # the other order could leave followers on a plan the restarted planner never knew.
        file_note = ""
        if self._state_file:
            try:
                plan_store.save_plans(self._state_file, history)
                self._state_problem = ""
            except (OSError, ValueError, TypeError) as exc:
                # Not only the disk: a value JSON cannot hold must not cost the plan itself
                # (a one-UAV plan's +inf certificate once did, every trigger internal_error).
                file_note = f"; state file NOT written ({exc}): a restart would not know this plan"
                self._state_problem = f"not written: {exc}"
        # Known before it is out: a follower's answer can come back within milliseconds,
        # and a refusal of a plan not yet in the history would be taken for someone else's.
        with self._lock:
            self._history = history
            self._plan_source = "published"
        msg = codec.plan_to_msg(plan)
        self._pub_plan.publish(msg)
        self._start_repeat(msg, values)
        stats["handling_ms"] = f"{(time.monotonic() - req.received) * 1e3:.1f}"
        self._pub_markers.publish(codec.plan_markers(plan))
        kept_text = f"; goals kept for {', '.join(kept)}" if kept else ""
        left_text = f"; left out (no plan, no fresh odometry): {', '.join(left_out)}" if left_out else ""
        level = ERROR if file_note else OK
        anytime_text = ""
        if "anytime_degree" in result.stats:
            stats["anytime_degree"] = result.stats["anytime_degree"]
            anytime_text = (f"; solve_budget_s ran out: the verified degree-{result.stats['anytime_degree']} "
                            f"plan of the warm-start chain (degree {values['degree']} not reached)")
            level = max(level, WARN)
        self._diag(level, "plan_published",
                   f"{req.label}: plan published, T = {result.T_s:.3f} s, epoch {plan.epoch_s:.3f} s, "
                   f"solved in {result.solve_time_s * 1e3:.1f} ms, {len(ids)} UAVs certified pairwise"
                   f"{kept_text}{left_text}{anytime_text}{file_note}", trigger_stamp=req.tag, **req.answers,
                   **stats)
        return True

    @staticmethod
    def _check_reachable(uid, k, goal, vehicle):
        field = f"points[0].velocities[{k}].linear"
        if not vehicle.v_min_mps <= goal.speed_mps <= vehicle.v_max_mps:
            raise InvalidInputError(field, f"{goal.speed_mps:.2f} m/s",
                                    f"goal speed of {uid} outside [{vehicle.v_min_mps:g}, {vehicle.v_max_mps:g}] m/s")
        g = goal.flight_path_angle_rad
        if not vehicle.gamma_min_rad <= g <= vehicle.gamma_max_rad:
            lo, hi = math.degrees(vehicle.gamma_min_rad), math.degrees(vehicle.gamma_max_rad)
            raise InvalidInputError(field, f"{math.degrees(g):.2f} deg",
                                    f"goal flight-path angle of {uid} outside [{lo:g}, {hi:g}] deg")


#: Python's GIL hand-over interval in the planner process, s (CPython's default: 5 ms).
#: While the worker solves in Python code, the executor thread waits up to this long for
#: the GIL at every callback; at the default a burst of triggers outran the executor and
#: the DDS reader dropped some (measured: 147 of 1100 at 200 triggers/s).
SWITCH_INTERVAL_S = 0.0005


def main(args=None):
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    return run_node(Planner, args)


if __name__ == "__main__":
    raise SystemExit(main())
