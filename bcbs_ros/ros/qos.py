"""Named QoS profiles of every bcbs_ros topic, each policy with its reason.

Pass these to ``create_publisher`` / ``create_subscription`` instead of a bare depth, so
that a publisher and its subscribers cannot drift apart.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)


def _plan_profile(depth: int) -> QoSProfile:
    """Reliable, transient-local, keep-last ``depth``: every ``/fleet/plan`` profile."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: ``/fleet/plan``, a reader of the newest message only (monitors, recorders, tools).
#: Reliable: a lost plan would leave a UAV on an old one, and a plan is one small message
#: (the control points only), so retransmission costs little. Transient-local with depth
#: 1: a reader that starts late gets the newest plan message at once.
PLAN = _plan_profile(1)

#: Depth of the followers' ``/fleet/plan`` reader (:data:`PLAN_IN_FORCE`): it must hold
#: the whole writer history replayed to a late follower (:func:`plan_writer`), so fleets
#: of up to PLAN_READER_DEPTH - PLAN_WRITER_SLACK UAVs get every plan in force.
PLAN_READER_DEPTH = 256
#: Messages the planner's writer history holds beyond one per UAV: re-publications of
#: the plans in force (:mod:`bcbs_ros.fleet.latched`) are needed once every few replans.
PLAN_WRITER_SLACK = 4

#: ``/fleet/plan``, the followers' reader: as :data:`PLAN`, but deep enough for the
#: planner's whole writer history, so that a follower that starts (or restarts) late
#: after named replans receives the plan in force of its UAV, not only the newest message.
#: The depth is not matched between writer and reader: any transient-local plan writer
#: serves it.
PLAN_IN_FORCE = _plan_profile(PLAN_READER_DEPTH)


def plan_writer(uav_count: int) -> QoSProfile:
    """The planner's ``/fleet/plan`` writer for ``uav_count`` UAVs: reliable and
    transient-local as :data:`PLAN`, with a history of one message per UAV plus
    PLAN_WRITER_SLACK (capped at PLAN_READER_DEPTH): it holds every UAV's plan in force
    (:mod:`bcbs_ros.fleet.latched`), replayed oldest first to a late reader."""
    return _plan_profile(min(int(uav_count) + PLAN_WRITER_SLACK, PLAN_READER_DEPTH))


#: ``/fleet/replan``. Reliable: an operator's trigger must not vanish. Volatile: a trigger
#: is an order for now; replaying an old one to a restarted planner would re-fly it.
#: Depth 100 absorbs a burst while the planner's executor is slowed by a solve, so that
#: every trigger is answered (the planner keeps only the latest request anyway); a depth
#: below the triggers that arrive during one solve would drop some unanswered.
TRIGGER = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: ``/fleet/wind`` (the planner's reader). Reliable: an estimate sent once (an operator's,
#: or an estimator's on change) must arrive. Volatile: it matches writers of either
#: durability, and at start the planner's ``wind_mps`` parameter gives the estimate, so a
#: latched old sample is not needed. Depth 1: only the newest estimate is in force.
WIND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: ``/<id>/odom``: the sensor-data profile (best effort, volatile, depth 5). A late state
#: is worth less than the next one; never stall the simulator on a slow reader.
ODOMETRY = qos_profile_sensor_data

#: ``/<id>/command/trajectory`` and ``/<id>/command/feedforward``, published at rate_hz.
#: Best effort: a control loop wants the newest setpoint, not a retransmitted old one.
#: Depth 10 lets a reader that wakes up late still see the samples in between (tests
#: measure the switch jump from them).
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: ``/<id>/command/mode`` (hold / plan / loiter), published on change. Reliable and
#: transient-local so that a late subscriber learns the current mode.
MODE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: ``/diagnostics``: reliable and volatile, as diagnostic aggregators expect; each status
#: is self-contained, so history beyond a burst is useless. Depth 100: the planner answers
#: every trigger, and a writer history shorter than a storm's answers would overwrite
#: some before a reader acknowledged them.
DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: ``/fleet/plan_markers``. Transient-local, depth 1: a late reader that asks for the
#: latched sample (rviz/fleet.rviz does) draws the plan in force at once. RViz's MarkerArray
#: display subscribes reliable and volatile by default: a transient-local writer serves a
#: volatile reader too (only newer samples), and the planner re-publishes the newest array
#: every markers.REPUBLISH_PERIOD_S for it. Reliable: it also serves a reliable reader,
#: and a best-effort one; a best-effort writer would match no reliable reader.
MARKERS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: ``/clock``. Best effort, depth 1: rclpy's time source subscribes that way, and only the
#: newest time matters (the simulator integrates whatever time has elapsed).
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
