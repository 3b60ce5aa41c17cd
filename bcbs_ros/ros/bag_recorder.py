"""Record topics to a rosbag2 bag in MCAP storage (what ``ros2 bag record`` writes on Jazzy).

:class:`BagWriter` holds the bag: the ``rosbags`` library writes it (pure Python, the
optional extra ``bag``) from a thread of its own, so that a slow disk never holds up the
executor that receives the messages. :class:`BagRecorder` takes a node and subscribes
to each :class:`Topic` with ``raw=True``: the message arrives as its CDR bytes, which go
into the bag as they are, stamped with their receive time (system clock, ns, as
``ros2 bag record`` stamps them without ``--use-sim-time``). Each topic's type and the
QoS its publishers offer go into ``metadata.yaml`` (``offered_qos_profiles``), so that
``ros2 bag play`` republishes a transient-local plan as transient-local.

Close order: stop the executor that spins the node first, then :meth:`BagRecorder.close`
(it drains the queue and writes ``metadata.yaml``), then destroy the node.
"""
from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from . import qos

#: rosbag2 metadata version written: Jazzy's (``offered_qos_profiles`` as a list).
BAG_VERSION = 9
#: Wall seconds :meth:`BagWriter.close` waits for the writer thread to drain the queue.
DRAIN_TIMEOUT_S = 30.0

#: ``/rosout`` as rcl publishes it (``rcl/logging_rosout.h``): reliable, transient-local,
#: depth 1000, 10 s lifespan, so a late reader gets the recent log lines.
ROSOUT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    lifespan=Duration(seconds=10),
)


@dataclass(frozen=True)
class Topic:
    """One recorded topic: its absolute ``name``, message class ``msg_type`` and the QoS
    its publishers offer (also the profile the recorder subscribes with, so it matches)."""

    name: str
    msg_type: type
    qos: QoSProfile

    @property
    def type_name(self) -> str:
        """The ROS type name, e.g. ``nav_msgs/msg/Odometry``."""
        return f"{self.msg_type.__module__.split('.')[0]}/msg/{self.msg_type.__name__}"


def fleet_topics(ids) -> list:
    """Every topic of a flight of the UAVs ``ids``: clock, triggers, plans, markers,
    diagnostics, log, and per UAV odometry and the three command topics."""
    topics = [Topic("/clock", Clock, qos.CLOCK), Topic("/fleet/replan", MultiDOFJointTrajectory, qos.TRIGGER),
              Topic("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN),
              Topic("/fleet/plan_markers", MarkerArray, qos.MARKERS),
              Topic("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS), Topic("/rosout", Log, ROSOUT)]
    for u in ids:
        topics += [Topic(f"/{u}/odom", Odometry, qos.ODOMETRY),
                   Topic(f"/{u}/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND),
                   Topic(f"/{u}/command/feedforward", JointState, qos.COMMAND),
                   Topic(f"/{u}/command/mode", String, qos.MODE)]
    return topics


def _bag_qos(profile: QoSProfile):
    """The rclpy profile as rosbags' ``Qos`` (the fields of ``offered_qos_profiles``)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                    QosTime)

    def span(d):
        sec, nsec = divmod(d.nanoseconds, 1_000_000_000)
        return QosTime(sec, nsec)
    return Qos(QosHistory[profile.history.name], profile.depth, QosReliability[profile.reliability.name],
               QosDurability[profile.durability.name], span(profile.deadline), span(profile.lifespan),
               QosLiveliness[profile.liveliness.name], span(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


class BagWriter:
    """A rosbag2 bag in MCAP storage at directory ``path`` (it must not exist) with one
    connection per topic of ``topics``; :meth:`put` queues a message, a thread writes."""

    def __init__(self, path, topics):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
        typestore = get_typestore(Stores.ROS2_JAZZY)
        self.path = path
        self._writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {t.name: self._writer.add_connection(
            t.name, t.type_name, typestore=typestore, offered_qos_profiles=[_bag_qos(t.qos)]) for t in topics}
        self._queue = queue.SimpleQueue()
        self._closed = threading.Event()
        self._error = None
        self._thread = threading.Thread(target=self._drain, name="bag_writer", daemon=True)
        self._thread.start()

    def put(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Queue the CDR bytes ``data`` of one message on ``topic`` received at
        ``stamp_ns``; dropped once the bag is closing."""
        if not self._closed.is_set():
            self._queue.put((topic, stamp_ns, data))

    def _drain(self):
        while True:
            item = self._queue.get()
            if item is None:
                return
            topic, stamp_ns, data = item
            try:
                self._writer.write(self._connections[topic], stamp_ns, data)
            except Exception as exc:  # raised by close(): a bag with a hole is not silent
                self._error = exc
                return

    def close(self) -> None:
        """Write what is queued, then ``metadata.yaml``; raises what a write raised."""
        if self._closed.is_set():
            return
        self._closed.set()
        self._queue.put(None)
        self._thread.join(timeout=DRAIN_TIMEOUT_S)
        self._writer.close()
        if self._error is not None:
            raise RuntimeError(f"writing the bag {self.path} failed: {self._error!r}") from self._error


class BagRecorder:
    """Records ``topics`` as ``node`` receives them into a new bag at ``path``.

    The subscriptions are created on ``node`` (before its executor spins, or between
    spins); :meth:`close` after the executor stopped. ``received`` counts the messages
    received per topic ({name: int}, written by the executor's thread).
    """

    def __init__(self, node, path, topics):
        self.writer = BagWriter(path, topics)
        self.received = {t.name: 0 for t in topics}
        self._subs = [node.create_subscription(t.msg_type, t.name, self._callback(t.name), t.qos, raw=True)
                      for t in topics]

    def _callback(self, topic):
        def record(data):
            self.received[topic] += 1
            self.writer.put(topic, time.time_ns(), data)
        return record

    def close(self) -> None:
        """Close the bag (see :meth:`BagWriter.close`)."""
        self.writer.close()
