"""``sim_clock``: publishes ``/clock`` faster than real time, for ``use_sim_time`` nodes.

Sim time advances ``speedup`` times as fast as the steady (monotonic) clock of this
process: ``t_sim = start_time_s + speedup * (t_steady - t_start)``, published
``rate_hz`` times per wall second. With ``wait_for_subscribers`` > 0 the clock stays at
``start_time_s`` until that many ``/clock`` subscriptions have matched, so a mission does
not start before its nodes are up. Changing ``speedup`` at run time re-anchors the clock:
sim time never jumps.

Parameters (``--ros-args -p name:=value``): see :data:`PARAMS`.
"""
from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from . import qos, run_node
from .codec import ns_to_time
from .params import Param, ParameterBlock

PARAMS = [
    Param("speedup", 10.0, "Sim seconds per wall second (-).", 0.01, 1000.0),
    Param("rate_hz", 100.0, "Publications of /clock per wall second, Hz.", 1.0, 2000.0, read_only=True),
    Param("start_time_s", 0.0, "Sim time at start, s.", 0.0, 1.0e9, read_only=True),
    Param("wait_for_subscribers", 0,
          "Hold the clock at start_time_s until this many /clock subscriptions matched (0: start at once) (-).",
          0, 10000, read_only=True),
]


class SimClock(Node):
    def __init__(self):
        super().__init__("sim_clock")
        self.params = ParameterBlock(self, PARAMS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pub = self.create_publisher(ClockMsg, "/clock", qos.CLOCK)
        self._sim_ns = int(round(self.params["start_time_s"] * 1e9))
        self._anchor = None  # (steady ns, sim ns, speedup) once running
        self._msg = ClockMsg()
        self.create_timer(1.0 / self.params["rate_hz"], self._tick, clock=self._steady)
        self.get_logger().info(
            f"sim_clock: x{self.params['speedup']:g} at {self.params['rate_hz']:g} Hz from "
            f"{self.params['start_time_s']:g} s" + (f", waiting for {self.params['wait_for_subscribers']} "
                                                     "subscribers" if self.params["wait_for_subscribers"] else ""))

    def _tick(self):
        now = self._steady.now().nanoseconds
        speedup = self.params["speedup"]
        if self._anchor is None:
            if self._pub.get_subscription_count() < self.params["wait_for_subscribers"]:
                self._publish()
                return
            self._anchor = (now, self._sim_ns, speedup)
            self.get_logger().info("sim_clock: running")
        t0, s0, k = self._anchor
        if speedup != k:
            self._anchor = (now, self._sim_ns, speedup)
            t0, s0, k = self._anchor
        self._sim_ns = s0 + int(k * (now - t0))
        self._publish()

    def _publish(self):
        self._msg.clock = ns_to_time(self._sim_ns)
        self._pub.publish(self._msg)


def main(args=None):
    return run_node(SimClock, args)


if __name__ == "__main__":
    raise SystemExit(main())
