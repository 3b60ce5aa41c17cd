"""The demo's own ROS node: sends the triggers and records what the fleet does.

It runs on a private :class:`rclpy.context.Context` (so rclpy installs no signal
handlers: Ctrl-C is a KeyboardInterrupt in the demo's main thread, which then stops
everything in order) and is spun by one background thread. :meth:`Monitor.close` stops
that thread and joins it before it destroys the node and shuts the context down: a node
destroyed while the executor still waits on it makes the spin thread fail with
``InvalidHandle`` (and ``Executor.shutdown`` does not wait for a spin in progress).
Close it while the other nodes still run: Fast DDS can deadlock in the destruction of a
participant or its writers while it processes other participants leaving.
An exception in a callback ends the spin thread and is raised by the next
:meth:`Monitor.wait`, so it is not lost and does not show as a timeout.
"""
from __future__ import annotations

import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory

from .ros import codec, qos

#: Seconds one spin of the background thread waits for work: how soon it sees a stop.
SPIN_PERIOD_S = 0.05
#: Seconds :meth:`Monitor.close` waits for the spin thread (it ends within one spin).
JOIN_TIMEOUT_S = 10.0
#: Seconds ``sim_clock`` gets to offer and answer its parameter service.
PARAMETER_TIMEOUT_S = 20.0


class MonitorError(RuntimeError):
    """A callback of the demo's node failed (the original exception is the cause)."""


class Monitor:
    """Records odometry, setpoints, plans and planner answers of the UAVs ``ids``.

    Everything recorded is guarded by ``lock`` (a Condition notified on every record):
    ``odom`` and ``setpoints`` ({uav_id: [samples]}), ``plans`` (distinct plans in order
    of arrival), ``answers`` ({trigger seq as str: [(level, message, key-values)]}) and
    ``heartbeat`` (the planner's latest heartbeat key-values). With ``bag`` (a path) every
    topic of the flight is also recorded there (:mod:`bcbs_ros.ros.bag_recorder`).
    """

    def __init__(self, ids, bag=None):
        self.ids = list(ids)
        self.lock = threading.Condition()
        self.odom = {u: [] for u in self.ids}
        self.setpoints = {u: [] for u in self.ids}
        self.plans, self.answers, self.heartbeat = [], {}, {}
        self._error = None
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bcbs_demo", context=self.context,
                                      parameter_overrides=[Parameter("use_sim_time", value=True)])
        for u in self.ids:
            self.node.create_subscription(Odometry, f"/{u}/odom", lambda m, u=u: self._add(
                self.odom[u], codec.decode_odometry(m)), qos.ODOMETRY)
            self.node.create_subscription(MultiDOFJointTrajectory, f"/{u}/command/trajectory", lambda m, u=u: self._add(
                self.setpoints[u], codec.decode_setpoint(m)), qos.COMMAND)
        self.node.create_subscription(MultiDOFJointTrajectory, "/fleet/plan",
                                      lambda m: self._add_plan(codec.decode_plan(m)), qos.PLAN)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, qos.DIAGNOSTICS)
        self.trigger_pub = self.node.create_publisher(MultiDOFJointTrajectory, "/fleet/replan", qos.TRIGGER)
        self.recorder = None
        if bag is not None:
            from .ros.bag_recorder import BagRecorder, fleet_topics  # the optional extra "bag"
            self.recorder = BagRecorder(self.node, bag, fleet_topics(self.ids))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="bcbs_demo_spin", daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            while not self._stop.is_set():
                self.executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        except Exception as exc:  # raised to the main thread by wait()
            with self.lock:
                self._error = exc
                self.lock.notify_all()

    def _add(self, store, item):
        with self.lock:
            store.append(item)
            self.lock.notify_all()

    def _add_plan(self, plan):
        # The planner may send the newest plan again until every reader acknowledged it:
        # a copy is not a new plan.
        with self.lock:
            if not (self.plans and self.plans[-1].same_as(plan)):
                self.plans.append(plan)
                self.lock.notify_all()

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name != codec.PLANNER_STATUS_NAME:
                continue
            kv = {v.key: v.value for v in st.values}
            with self.lock:
                if kv.get("event") == "heartbeat":
                    self.heartbeat = kv
                else:
                    self.answers.setdefault(kv.get("trigger"), []).append((codec.status_level(st), st.message, kv))
                self.lock.notify_all()

    def wait(self, predicate, timeout, what):
        """Block until ``predicate()`` (called under ``lock``) is true; TimeoutError after
        ``timeout`` wall seconds, MonitorError if a callback failed."""
        deadline = time.monotonic() + timeout
        with self.lock:
            while True:
                if self._error is not None:
                    raise MonitorError(f"the demo's node failed while waiting for {what}: "
                                       f"{self._error!r}") from self._error
                if predicate():
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
                self.lock.wait(min(left, 0.2))

    def sim_now(self):
        """Sim time as the UAVs' odometry has it, ns: the oldest of their newest stamps."""
        with self.lock:
            return min((o[-1].stamp_ns for o in self.odom.values() if o), default=0)

    def wait_fresh_odometry(self, max_age_s, timeout):
        """Block until every UAV's newest odometry is at most ``max_age_s`` (s of sim time)
        older than this node's clock: sims that fell behind a fast clock catch up once it
        is slowed, and a trigger sent before would be refused for stale odometry."""
        def fresh():
            now = self.node.get_clock().now().nanoseconds
            return all(o and now - o[-1].stamp_ns <= max_age_s * 1e9 for o in self.odom.values())
        self.wait(fresh, timeout, f"odometry of every UAV younger than {max_age_s:g} s")

    def set_speedup(self, value):
        """Set ``sim_clock``'s ``speedup``; raises if it does not answer or refuses (a
        mission flown at the wrong speed-up would still "succeed")."""
        client = self.node.create_client(SetParameters, "/sim_clock/set_parameters")
        try:
            if not client.wait_for_service(timeout_sec=PARAMETER_TIMEOUT_S):
                raise TimeoutError(f"sim_clock's parameter service did not appear within {PARAMETER_TIMEOUT_S:g} s")
            req = SetParameters.Request(parameters=[ParameterMsg(name="speedup", value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))])
            future = client.call_async(req)
            done = threading.Event()
            future.add_done_callback(lambda _: done.set())
            if not done.wait(PARAMETER_TIMEOUT_S):
                raise TimeoutError(f"sim_clock did not answer setting speedup = {value:g} "
                                   f"within {PARAMETER_TIMEOUT_S:g} s")
        finally:
            self.node.destroy_client(client)
        result = future.result().results[0]
        if not result.successful:
            raise RuntimeError(f"sim_clock refused speedup = {value:g}: {result.reason}")

    def trigger(self, seq, ids, goals, velocities, timeout=120.0):
        """Publish trigger ``seq`` and return the planner's first answer to it,
        ``(level, message, key-values)``."""
        self.trigger_pub.publish(codec.encode_trigger(ids, goals, velocities, stamp=self.node.get_clock().now()))
        self.wait(lambda: str(seq) in self.answers, timeout, f"the planner's answer to trigger {seq}")
        with self.lock:
            return self.answers[str(seq)][0]

    def close(self):
        """Stop and join the spin thread, close the bag (no callback writes to it any
        more), then destroy the node and shut the context down. Raises what the bag's
        close raised, after the rest."""
        self._stop.set()
        self.executor.wake()
        self._thread.join(timeout=JOIN_TIMEOUT_S)
        try:
            if self.recorder is not None:  # kept even when a callback hangs: it only queues
                self.recorder.close()
        finally:
            if not self._thread.is_alive():  # a callback hangs: destroying under it would fail in it
                self.executor.shutdown()
                self.node.destroy_node()
                rclpy.try_shutdown(context=self.context)
