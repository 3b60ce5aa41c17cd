r"""``sim_uav``: one simulated fixed-wing UAV, the point mass of Eq. (1) integrated by RK4.

State ``s = (x, y, z, v, gamma, psi)``, the velocity air-relative (airspeed, air-relative
flight-path angle and heading); controls ``u = (F_T, alpha, phi)``. It flies in the
constant wind of its parameter ``wind_mps`` (the truth; it never reads ``/fleet/wind``):
the position rate is the air velocity plus the wind, and odometry reports the ground
velocity. Every
``1 / rate_hz`` s of ROS time (sim time under ``use_sim_time``) it integrates Eq. (1)
(:func:`bcbs_ros.core.dynamics.point_mass_rhs`, aerodynamics of Eq. (2)) with fixed-step
RK4 over the elapsed time, controls held over each step, then publishes
``/<uav_id>/odom`` (nav_msgs/Odometry, sensor-data QoS; pose in ``world_frame``, default
``map``, twist in the child frame ``<uav_id>/base_link`` per REP-105, see
:func:`bcbs_ros.ros.codec.encode_odometry`), from the setpoints and feedforward of
``/<uav_id>/command/trajectory`` (in ``world_frame``, others ignored with a warning) and
``/<uav_id>/command/feedforward``. Its topic names are relative, resolved in its
namespace as the follower's (``-r __ns:=/uav2``, or ``/<uav_id>`` without one:
:mod:`bcbs_ros.ros.names`).
It simulates the aircraft, not the plan: it never reads ``/fleet/plan``. The initial
state parameters are the state at its first tick (the first ROS time it sees).

Control law (documented tracking feedback). From the follower's latest setpoint
(p_c, v_c, a_c at its stamp, extrapolated to the step time at constant acceleration) and
feedforward u_ff, with v the UAV's ground velocity:

.. math::

    a_{des} = a_c + k_p (p_c - p) + k_d (v_c - v), \qquad
    u = u_{ff} + \mathrm{inv}(v, a_{des}) - \mathrm{inv}(v, a_c),

where inv is the exact inversion of Eq. (1) at the UAV's own velocity, air-relative in the
true wind (:func:`bcbs_ros.core.dynamics.invert`; an autopilot knows its own air data): the
bracket is the control change that turns the
commanded acceleration into the corrected one. On the commanded trajectory (zero error)
u = u_ff exactly. Defaults k_p = 0.16 1/s^2, k_d = 0.8 1/s: a critically damped error
with natural frequency 0.4 rad/s, slow next to the dynamics and fast next to a 200 s
plan. Then u is saturated at the vehicle limits (thrust in [thrust_min, thrust_max],
|alpha| <= alpha_max, |phi| <= phi_max). With no feedforward younger than
``command_timeout_s`` it uses inv(v, a_des); with no setpoint either, inv(v, 0): straight
flight on its current velocity.

Setpoint age. The law extrapolates the newest setpoint from its stamp (the acceleration
held), so a late one is close on a smooth curve but misses a plan switch, where the
commanded acceleration jumps; the tracking error that follows grows with that age
(``bench/switch_transient.py``). Per ``SETPOINT_AGE_WINDOW_S`` of ROS time the sim logs,
when one of them is above ``SETPOINT_AGE_LOG_S`` or a step had no setpoint, the oldest
setpoint it flew on (a slow follower or delivery), the longest gap between two of its
own ticks (a late tick integrates the whole gap on the setpoint it has then, which may
be stamped after the step: a negative age) and the steps flown without a fresh setpoint.
The last window is logged at exit and when ROS time is reset.
"""
from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..core.dynamics import invert, point_mass_rhs
from ..core.errors import BcbsError, InvalidInputError
from ..core.plan import MAX_ABS_POSITION_M
from ..core.wind import check_wind, ground_velocity
from . import codec, qos, run_node
from .names import DEFAULT_UAV_ID, VehicleNode
from .params import (Param, ParameterBlock, check_uav_id, check_world_frame, rate_param, uav_id_param,
                     validate_vehicle, vehicle_from_values, vehicle_params, wind_param, world_frame_param)


def sim_params(uav_id: str = DEFAULT_UAV_ID):
    """The simulator's parameters; ``uav_id`` the default of ``uav_id`` (its namespace's)."""
    return [
        uav_id_param(uav_id),
        world_frame_param(),
        Param("initial_position_m", [0.0, 0.0, 3000.0],
              f"Initial position (x, y, z) in world_frame, ENU, m; each |value| <= {MAX_ABS_POSITION_M:g} m.",
              size=3, read_only=True),
        Param("initial_speed_mps", 25.0, "Initial airspeed v, m/s (in still air also the ground speed).",
              0.1, 500.0, read_only=True),
        Param("initial_flight_path_angle_deg", 0.0, "Initial air-relative flight-path angle gamma, deg "
              "(positive climbing).", -89.0, 89.0, read_only=True),
        Param("initial_heading_deg", 0.0, "Initial air-relative heading psi, deg, from +x (east) toward +y "
              "(north).", -360.0, 360.0, read_only=True),
        wind_param("The wind this UAV flies in, the truth (not /fleet/wind)"),
        rate_param(50.0, "Integration (RK4 step) and odometry rate"),
        Param("kp_per_s2", 0.16, "Tracking feedback gain on the position error, 1/s^2.", 0.0, 100.0),
        Param("kd_per_s", 0.8, "Tracking feedback gain on the velocity error, 1/s.", 0.0, 100.0),
        Param("command_timeout_s", 1.0, "Commands older than this (ROS time) are ignored, s.", 0.01, 60.0),
        *vehicle_params(),
    ]


def _validate(values):
    check_uav_id(values["uav_id"])
    check_world_frame(values["world_frame"])
    validate_vehicle(values)
    check_wind(values["wind_mps"], vehicle_from_values(values))
    p = values["initial_position_m"]
    if any(abs(c) > MAX_ABS_POSITION_M for c in p):
        raise InvalidInputError("initial_position_m", p, f"|value| must be <= {MAX_ABS_POSITION_M:g} m")


def rk4_step(state, controls, dt, vehicle, wind_mps=None):
    """One RK4 step of Eq. (1) in the wind (3,) m/s (None: still air), controls held;
    state (6,) air-relative, dt s. Returns (6,)."""
    def f(s):
        return point_mass_rhs(s, *controls, vehicle, wind_mps=wind_mps)
    k1 = f(state)
    k2 = f(state + 0.5 * dt * k1)
    k3 = f(state + 0.5 * dt * k2)
    k4 = f(state + dt * k3)
    return state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def velocity_of(state, wind_mps=None) -> np.ndarray:
    """Ground velocity (3,) of a state (x, y, z, v, gamma, psi), m/s: the air velocity
    plus the wind (3,) m/s (None: still air)."""
    v, g, psi = state[3], state[4], state[5]
    air = v * np.array([math.cos(g) * math.cos(psi), math.cos(g) * math.sin(psi), math.sin(g)])
    return air if wind_mps is None else ground_velocity(air, wind_mps)


def control_law(state, setpoint, feedforward, now_ns, vehicle, kp, kd, wind_mps=None):
    """Controls (F_T, alpha, phi) of the documented law (module docstring), saturated.

    setpoint : codec.Setpoint or None; feedforward : codec.Feedforward or None;
    wind_mps : the true wind (3,) m/s (None: still air).
    """
    vel = velocity_of(state, wind_mps)
    if setpoint is None:
        fs = invert(vel, np.zeros(3), vehicle, wind_mps=wind_mps)
        u = np.array([fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]])
    else:
        p_c, v_c = setpoint.extrapolate(now_ns)
        a_c = setpoint.acceleration_mps2
        a_des = a_c + kp * (p_c - state[:3]) + kd * (v_c - vel)
        fb = invert(np.stack([vel, vel]), np.stack([a_des, a_c]), vehicle, wind_mps=wind_mps)
        u = np.array([fb.thrust_n[0], fb.alpha_rad[0], fb.phi_rad[0]])
        if feedforward is not None:
            u_ff = np.array([feedforward.thrust_n, feedforward.alpha_rad, feedforward.phi_rad])
            u = u_ff + u - np.array([fb.thrust_n[1], fb.alpha_rad[1], fb.phi_rad[1]])
    return np.array([
        min(max(u[0], vehicle.thrust_min_n), vehicle.thrust_max_n),
        min(max(u[1], -vehicle.alpha_max_rad), vehicle.alpha_max_rad),
        min(max(u[2], -vehicle.phi_max_rad), vehicle.phi_max_rad),
    ])


#: Window of the setpoint-age record, s of ROS time.
SETPOINT_AGE_WINDOW_S = 10.0
#: Ages and tick gaps up to this are not logged, s: two periods of the follower's and the
#: sim's default 50 Hz plus a local delivery. (Slower followers, such as the ROS tests'
#: 5 Hz ones, make every window log.)
SETPOINT_AGE_LOG_S = 0.05


class SetpointAgeRecord:
    """Per window of ROS time: the oldest setpoint flown on, the longest tick gap and the
    steps flown without a fresh setpoint (module docstring).

    :meth:`step` takes one integration step: its ROS time, the age of the setpoint it used
    (None: no fresh setpoint) and the gap of the tick it belongs to, all ns. It returns
    the line to log when that step closes a window worth logging, else None; :meth:`flush`
    returns that of the open window (at exit, or before a ROS time reset) and closes it.
    """

    def __init__(self, window_s: float = SETPOINT_AGE_WINDOW_S, log_s: float = SETPOINT_AGE_LOG_S):
        self.window_ns = int(window_s * 1e9)
        self.log_ns = int(log_s * 1e9)
        self._start = None

    def _open(self, t_ns):
        self._start = t_ns
        self._age, self._age_at = None, t_ns
        self._gap, self._gap_at = 0, t_ns
        self._missing = 0

    def flush(self):
        """The open window's line (or None), and no window open."""
        if self._start is None:
            return None
        age_logged = self._age is not None and self._age > self.log_ns
        line = None
        if age_logged or self._gap > self.log_ns or self._missing:
            age = "no setpoint" if self._age is None else \
                f"setpoint age up to {self._age * 1e-6:.0f} ms at t = {self._age_at * 1e-9:.2f} s"
            line = (f"{age}, tick gap up to {self._gap * 1e-6:.0f} ms at t = {self._gap_at * 1e-9:.2f} s, "
                    f"{self._missing} steps without a setpoint (ROS time, window from {self._start * 1e-9:.2f} s)")
        self._start = None
        return line

    def step(self, t_ns: int, age_ns, gap_ns: int):
        line = None
        if self._start is not None and (t_ns < self._start or t_ns - self._start >= self.window_ns):
            line = self.flush()
        if self._start is None:
            self._open(t_ns)
        if age_ns is None:
            self._missing += 1
        elif self._age is None or age_ns > self._age:
            self._age, self._age_at = age_ns, t_ns
        if gap_ns > self._gap:
            self._gap, self._gap_at = gap_ns, t_ns
        return line


class SimUav(VehicleNode):
    def __init__(self):
        super().__init__("sim_uav", sim_params)
        self.params = ParameterBlock(self, sim_params(self.uav_id), validate=_validate)
        self.frame = self.params["world_frame"]
        self.log = self.get_logger()
        self.state = np.array([*self.params["initial_position_m"], self.params["initial_speed_mps"],
                               math.radians(self.params["initial_flight_path_angle_deg"]),
                               math.radians(self.params["initial_heading_deg"])])
        self.controls = None
        self._setpoint = None
        self._feedforward = None
        self._last_ns = None
        self._dt_ns = int(round(1e9 / self.params["rate_hz"]))
        self._ages = SetpointAgeRecord()
        self._pub = self.create_publisher(Odometry, "odom", qos.ODOMETRY)
        self.create_subscription(MultiDOFJointTrajectory, "command/trajectory", self._on_setpoint, qos.COMMAND)
        self.create_subscription(JointState, "command/feedforward", self._on_feedforward, qos.COMMAND)
        self.create_timer(1.0 / self.params["rate_hz"], self._tick)
        self.log.info(f"sim_uav {self.uav_id}: start {self.state.round(3).tolist()} "
                      "(x, y, z m, v m/s, gamma rad, psi rad)")

    @property
    def wind(self) -> np.ndarray:
        """The true wind (3,) m/s: the parameter, which a test may change in flight (a gust)."""
        return np.array(self.params["wind_mps"])

    def _on_setpoint(self, msg):
        try:
            self._setpoint = codec.decode_setpoint(msg, frame=self.frame)
        except BcbsError as exc:
            self.log.warn(f"ignored setpoint: {exc}")

    def _on_feedforward(self, msg):
        try:
            self._feedforward = codec.decode_feedforward(msg)
        except BcbsError as exc:
            self.log.warn(f"ignored feedforward: {exc}")

    def _fresh(self, cmd, now_ns):
        if cmd is None:
            return None
        return cmd if abs(now_ns - cmd.stamp_ns) <= self.params["command_timeout_s"] * 1e9 else None

    def _tick(self):
        now = self.get_clock().now().nanoseconds
        if self._last_ns is None or now < self._last_ns:
            if self._last_ns is not None:
                self._log_ages(self._ages.flush())  # sim time reset: close the old window
            self._last_ns = now  # first tick, or sim time was reset: start integrating from here
            self._publish(now, np.zeros(3))
            return
        vehicle = self.params.vehicle()
        kp, kd, wind = self.params["kp_per_s2"], self.params["kd_per_s"], self.wind
        t = self._last_ns
        prev_phi = self.controls[2] if self.controls is not None else 0.0
        while t < now:
            step = min(self._dt_ns, now - t)
            setpoint = self._fresh(self._setpoint, t)
            self._log_ages(self._ages.step(t, None if setpoint is None else t - setpoint.stamp_ns,
                                           now - self._last_ns))
            u = control_law(self.state, setpoint, self._fresh(self._feedforward, t),
                            t, vehicle, kp, kd, wind)
            self.state = rk4_step(self.state, u, step * 1e-9, vehicle, wind)
            self.controls = u
            t += step
        elapsed = (now - self._last_ns) * 1e-9
        self._last_ns = now
        rhs = point_mass_rhs(self.state, *self.controls, vehicle, wind_mps=wind) \
            if self.controls is not None else np.zeros(6)
        phidot = (self.controls[2] - prev_phi) / elapsed if self.controls is not None and elapsed > 0 else 0.0
        self._publish(now, np.array([phidot, rhs[4], rhs[5]]))

    def _log_ages(self, line):
        if line:
            self.log.info(line)

    def close(self):
        """At exit (:func:`bcbs_ros.ros.run_node`): the last window of the age record."""
        self._log_ages(self._ages.flush())

    def _publish(self, now, rates):
        phi = self.controls[2] if self.controls is not None else 0.0
        # REP-103 roll of the body frame is minus the phi of Eq. (1) (see codec).
        self._pub.publish(codec.encode_odometry(now, self.uav_id, self.state, roll_rad=-phi,
                                                rates=(-rates[0], rates[1], rates[2]), frame=self.frame,
                                                wind_mps=self.wind))


def main(args=None):
    return run_node(SimUav, args)


if __name__ == "__main__":
    raise SystemExit(main())
