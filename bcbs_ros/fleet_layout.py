"""The node set of a simulated fleet: what ``bcbs-demo`` and ``launch/sim_fleet.launch.py`` start.

For a scenario's problem: ``sim_clock``; per UAV a ``sim_uav`` named ``sim_<id>`` that
starts from the UAV's start state and a ``follower`` named ``follower_<id>``; then the
``planner``, commanding every UAV at the scenario's separation and around its no-fly
zones (``no_fly_zones``, set only when there are some). Every node runs on sim time.
The rates and delays are bcbs-demo's (a light simulation; a planner start delay that
suffices because the demo slows sim time while a plan is solved); every other
parameter keeps the node's default, as listed in ``config/<executable>.yaml``. A
scenario's vehicle, where it differs from the nodes' default (paper Table 2), goes to
every node, so that the simulators fly, the followers check and the planner plans for
the same airframe.

Plain Python without ROS imports: the launch file, the demo and the tests share it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .core.errors import InvalidInputError
from .core.vehicle import Vehicle
from .core.zones import zones_to_flat

#: Integration and odometry rate of each sim_uav, Hz of sim time.
SIM_RATE_HZ = 10.0
#: Setpoint rate of each follower, Hz of sim time.
FOLLOWER_RATE_HZ = 5.0
#: Publications of /clock per wall second.
CLOCK_RATE_HZ = 50.0
#: Sim seconds per wall second at start; bcbs-demo changes it during the flight, and
#: ``ros2 param set /sim_clock speedup X`` does the same by hand.
CLOCK_SPEEDUP = 1.0
#: Commands older than this are ignored by a sim_uav, s of sim time: a follower starved
#: of CPU for a moment must not send its UAV straight (the simulator's fallback).
SIM_COMMAND_TIMEOUT_S = 3.0
#: Plan epoch = trigger time + this, s of sim time.
PLANNER_START_DELAY_S = 1.0

#: Parameters that differ from UAV to UAV, by executable: the per-UAV sections of a
#: fleet file (``config/case1_fleet.yaml``) or the command line give them, not the
#: ``/**`` file every node of that executable reads.
PER_UAV_PARAMETERS = {
    "sim_uav": ("uav_id", "initial_position_m", "initial_speed_mps", "initial_flight_path_angle_deg",
                "initial_heading_deg"),
    "follower": ("uav_id",),
}


@dataclass(frozen=True)
class NodeSpec:
    """One node to start.

    Attributes
    ----------
    executable : console script (``ros2 run bcbs_ros <executable>``), also the module
        ``bcbs_ros.ros.<executable>``.
    name : node name (``-r __node:=<name>``).
    parameters : {name: value} set beside the node's defaults (``-p name:=value``), each
        value of the type the node declares (float, int, bool, str, list of str or float).
    """

    executable: str
    name: str
    parameters: dict

    @property
    def params_file(self) -> str:
        """The ``/**`` parameter file of the executable, relative to the package share
        directory and to the source tree."""
        return f"config/{self.executable}.yaml"


def start_parameters(start) -> dict:
    """The sim_uav parameters of a :class:`bcbs_ros.core.boundary.BoundaryState` start:
    position m, speed m/s, flight-path angle and heading in degrees."""
    return {"initial_position_m": list(start.position_m), "initial_speed_mps": start.speed_mps,
            "initial_flight_path_angle_deg": math.degrees(start.flight_path_angle_rad),
            "initial_heading_deg": math.degrees(start.heading_rad)}


def vehicle_overrides(vehicle: Vehicle) -> dict:
    """The vehicle parameters (public keys, angles in degrees) in which ``vehicle``
    differs from the nodes' default :class:`bcbs_ros.core.vehicle.Vehicle`."""
    default = Vehicle()
    # to_public_dict is in field order (angles as *_deg keys): pair each key with its field.
    return {key: float(value) for (key, value), f in zip(vehicle.to_public_dict().items(), fields(Vehicle))
            if getattr(vehicle, f.name) != getattr(default, f.name)}


def _fleet_vehicle(problem) -> Vehicle:
    """The one vehicle of every UAV (the planner takes one); InvalidInputError if they differ."""
    vehicles = {u.vehicle for u in problem.uavs}
    if len(vehicles) != 1:
        raise InvalidInputError("uavs.vehicle", sorted(u.id for u in problem.uavs),
                                "the UAVs fly different vehicles: the planner takes one vehicle for the fleet")
    return vehicles.pop()


def fleet_layout(problem, *, clock_observers: int = 0) -> tuple:
    """The nodes of ``problem``'s fleet, a tuple of :class:`NodeSpec` in start order:
    sim_clock, then per UAV its sim_uav and its follower, then the planner.

    Parameters
    ----------
    problem : :class:`bcbs_ros.core.problem.Problem` (e.g. ``load_scenario("case1")``).
    clock_observers : /clock readers beside the fleet's own nodes that sim time waits for
        (bcbs-demo's monitor: 1). sim_clock holds the clock until 2 N + 1 + clock_observers
        subscriptions matched: a sim_uav and a follower per UAV, the planner, the observers.

    Raises
    ------
    InvalidInputError : clock_observers not an integer >= 0, or UAVs of different vehicles.
    """
    if isinstance(clock_observers, bool) or not isinstance(clock_observers, int) or clock_observers < 0:
        raise InvalidInputError("clock_observers", clock_observers, "must be an integer >= 0")
    ids = [u.id for u in problem.uavs]
    fleet_vehicle = vehicle_overrides(_fleet_vehicle(problem))
    nodes = [NodeSpec("sim_clock", "sim_clock", {
        "speedup": CLOCK_SPEEDUP, "rate_hz": CLOCK_RATE_HZ,
        "wait_for_subscribers": 2 * len(ids) + 1 + clock_observers})]
    for u in problem.uavs:
        nodes.append(NodeSpec("sim_uav", f"sim_{u.id}", {
            "use_sim_time": True, "uav_id": u.id, **start_parameters(u.start), "rate_hz": SIM_RATE_HZ,
            "command_timeout_s": SIM_COMMAND_TIMEOUT_S, **fleet_vehicle}))
        nodes.append(NodeSpec("follower", f"follower_{u.id}", {
            "use_sim_time": True, "uav_id": u.id, "rate_hz": FOLLOWER_RATE_HZ, **fleet_vehicle}))
    zones = {"no_fly_zones": zones_to_flat(problem.no_fly_zones)} if problem.no_fly_zones else {}
    nodes.append(NodeSpec("planner", "planner", {
        "use_sim_time": True, "uav_ids": ids, "separation_m": problem.separation_m,
        "start_delay_s": PLANNER_START_DELAY_S, **zones, **fleet_vehicle}))
    return tuple(nodes)
