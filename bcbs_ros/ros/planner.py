"""``planner``: the central vehicle's replanner, a ROS adapter over :mod:`bcbs_ros.fleet`.

Subscribes ``/<uav_id>/odom`` for every id in ``uav_ids`` (absolute names, whatever the
planner's own namespace), ``/fleet/replan`` (triggers) and ``/diagnostics`` (the
followers' statuses); odometry and triggers must be in ``world_frame`` (default ``map``),
and plans and markers are stamped with it. Publishes ``/fleet/plan`` (its writer history
keeps every UAV's plan in force for late followers, :mod:`bcbs_ros.fleet.latched`),
``/fleet/plan_markers`` (:mod:`bcbs_ros.ros.markers`; the newest array again every second,
for RViz) and ``/diagnostics`` (status ``bcbs_planner``: an answer to every trigger, and a
heartbeat). ``/fleet/wind`` (geometry_msgs/Vector3Stamped in ``world_frame``) sets the
``wind_mps`` parameter, the wind estimate the next trigger is planned with. A trigger is
checked in the executor and handled in a worker thread, so the executor never blocks on a
solve; the solve itself runs in a child process (``solver_isolation``,
:mod:`bcbs_ros.fleet.solver_process`), since SciPy's SLSQP holds the GIL. The behaviour
(queue, prediction, kept goals, rejoin, repeats, state file) and every key and event:
``docs/planner.md``.
"""
from __future__ import annotations

import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from ..core.errors import BcbsError, InvalidInputError
from ..core.wind import check_wind
from ..fleet import answers
from ..fleet.acceptance import stamp_text
from ..fleet.answers import ERROR, OK, WARN
from ..fleet.goals import check_trigger
from ..fleet.latched import LatchedPlans
from ..fleet.planning import plan_request, warm_up
from ..fleet.rejoin import MAX_REJOIN_ATTEMPTS, Retry, rejoin_delay_s
from ..fleet.repeats import Repeat, Step, expired_text
from ..fleet.solver_process import SolverProcessClosed, SolverProcessDied
from ..fleet.state import PlannerState
from . import codec, fast_log, markers, plan_store, qos, run_node
from .params import ParameterBlock, vehicle_from_values
from .planner_params import OPTIMIZERS, planner_params, validate_planner  # noqa: F401 (OPTIMIZERS re-exported)
from .planner_params import type_empty_zones

_SEVERITY = {ERROR: LoggingSeverity.ERROR, WARN: LoggingSeverity.WARN, OK: LoggingSeverity.INFO}


class Planner(Node):
    """The node: parameters, topics, timers and the worker thread over a PlannerState."""

    def __init__(self):
        super().__init__("planner")
        self.params = ParameterBlock(self, planner_params(), validate=validate_planner)
        type_empty_zones(self)
        self.log = self.get_logger()
        self.uav_ids = tuple(self.params["uav_ids"])
        self.frame = self.params["world_frame"]
        self._state_file = self.params["state_file"]
        self._state = PlannerState(self.uav_ids)
        self._startup_report = None  # an Answer for the first heartbeat with a reader
        self._state_problem = ""  # what the heartbeat says of the state file ("": fine)
        plan_qos = qos.plan_writer(len(self.uav_ids))
        self._pub_plan = self.create_publisher(MultiDOFJointTrajectory, "/fleet/plan", plan_qos)
        self._latched = LatchedPlans(plan_qos.depth)  # the writer history, for late followers
        self._pub_markers = self.create_publisher(MarkerArray, "/fleet/plan_markers", qos.MARKERS)
        self._markers = None  # the array of the plans in force, re-published for volatile readers (RViz)
        # Time on target of the newest plans made for one (stamp ns -> arrival ns): their rejoin keeps it.
        self._arrival_of = {}
        # A reader that matches gets a heartbeat at once (and the start-up report, if it
        # still waits): a monitor, or the operator after a restart, learns the plan in force.
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS,
                                               event_callbacks=PublisherEventCallbacks(matched=self._on_diag_matched))
        if self._state_file:
            self._recover()
        for uid in self.uav_ids:
            self.create_subscription(Odometry, f"/{uid}/odom", lambda m, u=uid: self._on_odom(u, m), qos.ODOMETRY)
        self.create_subscription(MultiDOFJointTrajectory, "/fleet/replan", self._on_trigger, qos.TRIGGER)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, qos.DIAGNOSTICS)
        self.create_subscription(Vector3Stamped, "/fleet/wind", self._on_wind, qos.WIND)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._heartbeat, clock=steady)
        # One early heartbeat once discovery has had a moment: a restarted planner reports
        # its recovered plan without waiting for the first full period.
        self._early = self.create_timer(0.3, self._early_heartbeat, clock=steady)
        self.create_timer(0.5, self._rejoin_when_answered, clock=steady)  # a due rejoin's deadline
        self.create_timer(markers.REPUBLISH_PERIOD_S, self._republish_markers, clock=steady)
        self._process = None  # the SolverProcess (solver_isolation "process"), once the worker started it
        self._worker = threading.Thread(target=self._work, name="bcbs_solver", daemon=True)
        self._worker.start()
        p = self.params
        fast_log(self.log, LoggingSeverity.INFO, f"planner: uav_ids {list(self.uav_ids)}, E_d {p['separation_m']:g} m, "
                 f"degree {p['degree']}, start_delay {p['start_delay_s']:g} s, state_file {self._state_file or '(off)'}")

    def close(self):
        self._state.close()
        process = self._process
        if process is not None:  # wakes a solve in progress; the child does not outlive the node
            process.close()
        self._worker.join(timeout=5.0)

    def _recover(self):
        """Load the state file; re-publish its plans in force unchanged (each UAV's newest,
        the newest plan last). Never raises."""
        path = self._state_file
        try:
            stored = plan_store.load_fleet_plans(path, self.uav_ids)
        except BcbsError as exc:
            text = f"state file refused, starting with no plan in force: {exc}"
            self._state_problem = f"refused at start: {exc}"
            fast_log(self.log, LoggingSeverity.ERROR, text)
            self._startup_report = answers.Answer(ERROR, "state_file_refused", text)
            return
        if not stored:
            fast_log(self.log, LoggingSeverity.INFO, f"state file {path} does not exist yet: starting with no plan "
                                                     "in force")
            return
        self._state.commit(stored, "recovered")
        self._publish_plan(stored[-1].plan, self.params.values)
        self._startup_report = answers.recovered(path, stored[-1])
        fast_log(self.log, LoggingSeverity.INFO, self._startup_report.message)

    def _answer(self, answer: answers.Answer):
        values = dict(answer.values)
        seq, tag = values.pop("seq", None), values.pop("trigger_stamp", "")
        if self._state.closing:
            fast_log(self.log, LoggingSeverity.INFO, f"(closing) {answer.message}")
            return
        kv = answers.answer_values(answer.event, seq, tag, self._state.newest_stamp_ns(), values)
        self._pub_diag.publish(codec.diagnostic_array(self.get_clock().now().nanoseconds, answer.level,
                                                      answer.message, kv))
        fast_log(self.log, _SEVERITY[answer.level], answer.message)

    def _on_diag_matched(self, info):
        if info.current_count_change > 0:
            self._heartbeat()

    def _early_heartbeat(self):
        self._early.cancel()
        self._heartbeat()

    def _heartbeat(self):
        # /diagnostics is volatile: the start-up report waits for a reader other than this
        # planner's own (the followers' statuses), the monitor's.
        if self._startup_report is not None and self._pub_diag.get_subscription_count() > 1:
            report, self._startup_report = self._startup_report, None
            self._answer(report)
        now = self.get_clock().now().nanoseconds
        beat = self._state.heartbeat(now, self.params["max_odom_age_s"], bool(self._state_file), self._state_problem,
                                     wind_mps=self.params["wind_mps"], wind_warn_mps=self.params["wind_warn_mps"])
        self._pub_diag.publish(codec.diagnostic_array(now, beat.level, beat.message, beat.values))

    def _on_odom(self, uid, msg):
        try:
            self._state.set_odometry(uid, codec.decode_odometry(msg, frame=self.frame))
        except BcbsError as exc:
            self.log.warn(f"ignored odometry of {uid}: {exc}", throttle_duration_sec=5.0)

    def _on_wind(self, msg):
        """A new wind estimate: the ``wind_mps`` parameter, through its checks (a refused
        one is answered ``wind_refused`` and the estimate in force stays). No replan."""
        in_force = self.params["wind_mps"]
        try:
            sample = codec.decode_wind(msg, frame=self.frame)
            wind = check_wind(sample.wind_mps, self.params.vehicle(), field="/fleet/wind vector")
            result = self.set_parameters([Parameter("wind_mps", Parameter.Type.DOUBLE_ARRAY,
                                                    [float(w) for w in wind])])[0]
            if not result.successful:
                raise InvalidInputError("/fleet/wind", wind.tolist(), result.reason)
        except Exception as exc:  # a hostile message must not take the planner down
            self._answer(answers.wind_refused(str(exc) if isinstance(exc, BcbsError) else f"unreadable ({exc!r})",
                                              in_force))
            return
        if list(in_force) != list(self.params["wind_mps"]):
            fast_log(self.log, LoggingSeverity.INFO, f"wind estimate now ({answers.wind_text(wind)}) m/s; "
                                                     "used from the next trigger")

    def _on_trigger(self, msg):
        seq = self._state.new_trigger()
        now = self.get_clock().now().nanoseconds
        try:
            tag = stamp_text(codec.time_to_ns(msg.header.stamp))
        except Exception:  # a message this broken still gets its answer
            tag = ""
        try:
            if now <= 0:  # use_sim_time before the first /clock: every epoch and age would be off
                raise InvalidInputError("ROS time", now, "the clock has not started (use_sim_time and no /clock "
                                                         "received yet)")
            trigger = codec.decode_trigger(msg, frame=self.frame)
            values = dict(self.params.values)
            odometry = self._state.odometry_snapshot()
            check_trigger(trigger, self.uav_ids, odometry, now, values["max_odom_age_s"])
        except Exception as exc:  # a hostile message must not take the planner down
            self._answer(answers.trigger_refused(seq, tag, str(exc) if isinstance(exc, BcbsError)
                                                 else f"unreadable ({exc!r})", self.params["replan_scope"]))
            return
        replaced = self._state.enqueue(seq, tag, trigger, now, odometry, values)
        if replaced is not None:
            self._answer(answers.superseded(replaced, seq))

    def _on_diagnostics(self, msg):
        """Follower statuses: which plan each UAV holds, and its refusals of our plans."""
        try:
            statuses = codec.follower_statuses(msg)
        except Exception:  # a hostile message must not take the planner down
            return
        for refusal, plan, newest in self._state.observe_followers(statuses):
            self._answer(self._state.refusal_answer(refusal, plan, newest, self.params["rejoin_on_refusal"],
                                                    time.monotonic()))
        if self._state.rejoin_waiting():
            self._rejoin_when_answered()

    def _rejoin_when_answered(self):
        """Timer and follower answers: enqueue the due rejoin once it is ready."""
        plan = self._state.take_due_rejoin(time.monotonic())
        if plan is not None:
            self._enqueue_rejoin(plan)

    def _enqueue_rejoin(self, plan, attempt=0):
        """A rejoin toward ``plan``'s goals, epoch now + start_delay_s * 2**attempt; returns
        that delay, s."""
        values = dict(self.params.values)
        values["start_delay_s"] = rejoin_delay_s(values["start_delay_s"], attempt)
        try:
            self._state.enqueue_rejoin(plan, attempt, self.get_clock().now().nanoseconds, values,
                                       self._arrival_of.get(plan.stamp_ns))
        except BcbsError as exc:
            self._answer(answers.rejoin_impossible(self._state.seq, exc))
        return values["start_delay_s"]

    def _retry_rejoin(self, req):
        step = self._state.retry_after(req)
        if step is Retry.ABANDON:
            self._answer(answers.rejoin_abandoned(req, MAX_REJOIN_ATTEMPTS))
        elif step is Retry.AGAIN:
            delay_s = self._enqueue_rejoin(req.rejoin_target, req.attempt + 1)
            fast_log(self.log, LoggingSeverity.WARN, f"{req.label}: trying again with start_delay_s "
                     f"{delay_s:g} s (attempt {req.attempt + 2} of {MAX_REJOIN_ATTEMPTS})")

    def _start_solver(self):
        """The solve: the core's, in this thread, or a SolverProcess's (``solver_isolation``).
        Started here, not at module import: a restarted planner must be up and reporting
        its recovered plan first; the process is started by this thread, whose end ends it."""
        from ..core.options import SolverOptions
        self._solver_options = SolverOptions
        if self.params["solver_isolation"] == "thread":
            from ..core.solver import solve
            self._solve = solve
            return
        from ..fleet.solver_process import SolverProcess
        if self._state.closing:
            raise SolverProcessClosed("the planner closed before its solver started")
        try:
            self._process = SolverProcess()
        except OSError as exc:  # no process to be had (limits, no executable): plan anyway
            fast_log(self.log, LoggingSeverity.ERROR, f"solver process not started ({exc!r}): solving in the "
                                                      "worker thread; a long solve will stall the node")
            from ..core.solver import solve
            self._solve = solve
            return
        self._solve = self._process.solve
        if self._state.closing:  # close() ran before it could see the process: _work's finally ends it
            raise SolverProcessClosed("the planner closed while its solver started")

    def _work(self):
        try:
            self._start_solver()
            self._serve()
        except SolverProcessClosed:
            pass
        finally:
            if self._process is not None:
                self._process.close()

    def _serve(self):
        solve = self._solve
        try:  # the first trigger of a process would otherwise pay for the first calls
            plan = warm_up(solve)
            if plan is not None:
                markers.plan_markers(plan, vehicle_from_values(self.params.values), frame_id=self.frame)
                codec.plan_to_msg(plan)
        except SolverProcessClosed:
            raise
        except Exception as exc:  # a warm-up must never stop the planner
            fast_log(self.log, LoggingSeverity.WARN, f"solver warm-up failed (the first trigger will be slower): {exc!r}")
        self._state.set_solver_ready()
        while (job := self._state.wait_for_work(time.monotonic)) is not None:
            if isinstance(job, Repeat):
                self._repeat_step(job)
                continue
            try:
                if not self._handle(job) and job.rejoin:
                    self._retry_rejoin(job)
            except Exception as exc:  # a bug must not kill the worker: report and go on
                try:
                    self._answer(answers.internal_error(job, exc))
                except Exception:  # the node is being destroyed
                    pass
            finally:
                self._state.finished()

    def _repeat_step(self, repeat):
        """One period of the repetition of the newest plan (see ``docs/planner.md``)."""
        try:
            step = self._state.repeat_step(repeat, time.monotonic(), self._pub_plan.wait_for_all_acked(Duration(seconds=0)))
            if step is Step.AGAIN:
                self._send(self._state.newest_plan(), repeat.msg, self._state.in_force_plans())
                self._state.repeat_sent(repeat, time.monotonic())
            elif step is Step.EXPIRED:
                fast_log(self.log, LoggingSeverity.WARN, expired_text(repeat, time.monotonic()))
        except Exception as exc:  # never let a DDS hiccup kill the worker
            self._state.stop_repeat(repeat)
            fast_log(self.log, LoggingSeverity.WARN, f"plan re-publication stopped: {exc!r}")

    def _handle(self, req) -> bool:
        """Solve one request and publish its plan; True if a plan was published."""
        try:
            out = plan_request(req, self.uav_ids, self._state.newest_plan(), self._state.plan_at, vehicle_from_values,
                               self._solve, self._solver_options, lambda: self.get_clock().now().nanoseconds)
        except SolverProcessDied as exc:
            self._answer(answers.solver_died(req, exc))
            return False
        except SolverProcessClosed:  # the node is closing
            return False
        if out.plan is None:
            self._answer(out.answer)
            return False
        stored = plan_store.StoredPlan(out.plan, float(answers.certificate_m(out.result)))
        items = self._state.items_with(stored)
        if items is None:  # closing
            return False
        # The file first: a crash between the two then leaves a planner that knows a plan
        # the followers may not have yet, and its re-publication at restart delivers it;
        # the other order could leave followers on a plan the restarted planner never knew.
        file_note = ""
        if self._state_file:
            try:
                plan_store.save_plans(self._state_file, items)
                self._state_problem = ""
            except (OSError, ValueError, TypeError) as exc:  # not only the disk: a value JSON cannot hold
                file_note = f"; state file NOT written ({exc}): a restart would not know this plan"
                self._state_problem = f"not written: {exc}"
        self._state.commit(items, "published")
        if req.trigger.arrival_ns is not None:
            stamps = {i.plan.stamp_ns for i in items}
            self._arrival_of = {k: v for k, v in self._arrival_of.items() if k in stamps}
            self._arrival_of[out.plan.stamp_ns] = req.trigger.arrival_ns
        self._publish_plan(out.plan, req.values)
        stats = dict(out.stats, handling_ms=f"{(time.monotonic() - req.received) * 1e3:.1f}")
        self._answer(answers.published(req, out.result, out.plan, out.fleet, stats, file_note))
        return True

    def _send(self, plan, msg, in_force):
        """Publish ``msg`` (of ``plan``, the newest), first re-publishing those of the plans
        in force ``in_force`` the writer history would lose (:mod:`bcbs_ros.fleet.latched`)."""
        for older in self._latched.to_republish(plan, in_force):
            self._pub_plan.publish(codec.plan_to_msg(older, frame=self.frame))
            self._latched.sent(older)
        self._pub_plan.publish(msg)
        self._latched.sent(plan)

    def _publish_plan(self, plan, values):
        """Publish ``plan`` and the markers of every plan in force, and repeat it until
        acknowledged."""
        msg = codec.plan_to_msg(plan, frame=self.frame)
        in_force = self._state.in_force_plans()
        self._send(plan, msg, in_force)
        self._state.start_repeat(msg, plan.stamp_ns, values["plan_repeat_period_s"], values["plan_repeat_for_s"],
                                 time.monotonic())
        self._markers = markers.in_force_markers(in_force, vehicle_from_values(values),
                                                 self.uav_ids, frame_id=self.frame,
                                                 zones=values.get("no_fly_zones", ()))
        self._pub_markers.publish(self._markers)

    def _republish_markers(self):
        if self._markers is not None:
            self._pub_markers.publish(self._markers)


#: Python's GIL hand-over interval in the planner process, s (CPython's default: 5 ms).
#: While the worker solves in Python code, the executor thread waits up to this long for
#: the GIL at every callback, and a burst of triggers could outrun it and the DDS reader
#: drop some.
SWITCH_INTERVAL_S = 0.0005


def main(args=None):
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    return run_node(Planner, args)


if __name__ == "__main__":
    raise SystemExit(main())
