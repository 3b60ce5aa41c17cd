"""The node set of a simulated fleet: what ``bcbs-demo`` and ``launch/sim_fleet.launch.py`` start.

For a scenario's problem: ``sim_clock``; per UAV, in the namespace ``/<id>``, a ``sim_uav``
that starts from the UAV's start state and a ``follower``; then the ``planner``,
commanding every UAV at the scenario's separation and around its no-fly zones
(``no_fly_zones``, set only when there are some); a scenario's wind (``wind_mps``, set only
when not still air) goes to the simulators, the followers and the planner alike. Each node is started only with its
namespace and params files (:func:`ros_arguments`): first the ``/**`` file of its
executable, ``config/<executable>.yaml``, which holds bcbs-demo's rates and delays
(:data:`DEMO_PARAMETERS`: a light simulation; a planner start delay that suffices because
the demo slows sim time while a plan is solved), then the scenario's fleet file,
:func:`fleet_params` (``config/case1_fleet.yaml`` for case 1), keyed by each node's fully
qualified name: start states, UAV ids, separation, the sim clock's wait count and, where
it differs from the nodes' default (paper Table 2), the scenario's vehicle, given to every
node so that the simulators fly, the followers check and the planner plans for the same
airframe. A per-UAV node takes its ``uav_id`` and its name from the namespace.

Plain Python without ROS imports: the launch file, the demo and the tests share it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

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

#: bcbs-demo's rates and delays, by executable: the values of the ``/**`` files
#: ``config/<executable>.yaml`` too (so a fleet started with those files runs as the demo).
DEMO_PARAMETERS = {
    "sim_clock": {"speedup": CLOCK_SPEEDUP, "rate_hz": CLOCK_RATE_HZ},
    "sim_uav": {"use_sim_time": True, "rate_hz": SIM_RATE_HZ, "command_timeout_s": SIM_COMMAND_TIMEOUT_S},
    "sim_jsbsim": {"use_sim_time": True, "rate_hz": SIM_RATE_HZ, "command_timeout_s": SIM_COMMAND_TIMEOUT_S},
    "follower": {"use_sim_time": True, "rate_hz": FOLLOWER_RATE_HZ},
    "planner": {"use_sim_time": True, "start_delay_s": PLANNER_START_DELAY_S},
}

#: Parameters that differ from UAV to UAV, by executable: a fleet file gives them, not the
#: ``/**`` file every node of that executable reads (``uav_id`` only to a node started by
#: name outside a namespace; in ``/<id>`` the namespace gives it).
PER_UAV_PARAMETERS = {
    "sim_uav": ("uav_id", "initial_position_m", "initial_speed_mps", "initial_flight_path_angle_deg",
                "initial_heading_deg"),
    "sim_jsbsim": ("uav_id", "initial_position_m", "initial_speed_mps", "initial_flight_path_angle_deg",
                   "initial_heading_deg", "controls_log"),
    "follower": ("uav_id",),
}

#: The simulators a fleet can fly in, executables with sim_uav's topics and start
#: parameters: the point-mass model of the planner, or JSBSim's 6-DOF aircraft.
SIMULATORS = ("sim_uav", "sim_jsbsim")

#: Node name, by executable, of a per-UAV node started by name outside a namespace
#: (``-r __node:=sim_uav2``; it then runs in ``/<uav_id>``): the fleet file keeps a section
#: under that name too, with the ``uav_id`` the namespace would give.
NAMED_BY_UAV = {"sim_uav": "sim_{uav_id}", "sim_jsbsim": "sim_{uav_id}", "follower": "follower_{uav_id}"}


@dataclass(frozen=True)
class NodeSpec:
    """One node to start.

    Attributes
    ----------
    executable : console script (``ros2 run bcbs_ros <executable>``), also the module
        ``bcbs_ros.ros.<executable>``.
    name : node name, the executable's own (no ``__node`` remap needed).
    parameters : {name: value} of the scenario for this node, beside its ``/**`` file: its
        section of the fleet file; each value of the type the node declares (float, int,
        bool, str, list of str or float).
    namespace : ``/<uav_id>`` for a per-UAV node (``-r __ns:=/<uav_id>``), "" for a node
        of the whole fleet in the root namespace.
    """

    executable: str
    name: str
    parameters: dict
    namespace: str = ""

    @property
    def params_file(self) -> str:
        """The ``/**`` parameter file of the executable, relative to the package share
        directory and to the source tree."""
        return f"config/{self.executable}.yaml"

    @property
    def fqn(self) -> str:
        """Fully qualified node name, e.g. ``/uav2/sim_uav`` or ``/planner``: its key in a
        fleet file."""
        return f"{self.namespace}/{self.name}"

    @property
    def label(self) -> str:
        """A file name for the node's log, unique in the fleet: ``uav2_sim_uav``, ``planner``."""
        return self.fqn.strip("/").replace("/", "_")


def start_parameters(start) -> dict:
    """The sim_uav parameters of a :class:`bcbs_ros.core.boundary.BoundaryState` start:
    position m, speed m/s, flight-path angle and heading in degrees."""
    return {"initial_position_m": [float(x) for x in start.position_m], "initial_speed_mps": float(start.speed_mps),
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


def fleet_layout(problem, *, clock_observers: int = 0, simulator: str = "sim_uav") -> tuple:
    """The nodes of ``problem``'s fleet, a tuple of :class:`NodeSpec` in start order:
    sim_clock, then per UAV its sim_uav and its follower in ``/<id>``, then the planner.

    Parameters
    ----------
    problem : :class:`bcbs_ros.core.problem.Problem` (e.g. ``load_scenario("case1")``).
    clock_observers : /clock readers beside the fleet's own nodes that sim time waits for
        (bcbs-demo's monitor: 1). sim_clock holds the clock until 2 N + 1 + clock_observers
        subscriptions matched: a sim_uav and a follower per UAV, the planner, the observers.
    simulator : the executable of each UAV's simulator, one of :data:`SIMULATORS`.

    Raises
    ------
    InvalidInputError : clock_observers not an integer >= 0, an unknown simulator, or UAVs
        of different vehicles.
    """
    if isinstance(clock_observers, bool) or not isinstance(clock_observers, int) or clock_observers < 0:
        raise InvalidInputError("clock_observers", clock_observers, "must be an integer >= 0")
    if simulator not in SIMULATORS:
        raise InvalidInputError("simulator", simulator, f"must be one of {', '.join(SIMULATORS)}")
    ids = [u.id for u in problem.uavs]
    fleet_vehicle = vehicle_overrides(_fleet_vehicle(problem))
    nodes = [NodeSpec("sim_clock", "sim_clock", {"wait_for_subscribers": 2 * len(ids) + 1 + clock_observers})]
    # The scenario's wind (set only when there is one): the truth the simulators fly in, the
    # planner's estimate, and the followers' hold before the first plan. Starts are air-relative.
    wind = {"wind_mps": [float(w) for w in problem.wind_mps]} if any(problem.wind_mps) else {}
    for u in problem.uavs:
        nodes.append(NodeSpec(simulator, simulator, {**start_parameters(u.start), **fleet_vehicle, **wind},
                              f"/{u.id}"))
        nodes.append(NodeSpec("follower", "follower", {**fleet_vehicle, **wind}, f"/{u.id}"))
    zones = {"no_fly_zones": zones_to_flat(problem.no_fly_zones)} if problem.no_fly_zones else {}
    nodes.append(NodeSpec("planner", "planner", {"uav_ids": ids, "separation_m": float(problem.separation_m),
                                                 **zones, **wind, **fleet_vehicle}))
    return tuple(nodes)


def fleet_params(problem, *, clock_observers: int = 0, extra: dict | None = None,
                 simulator: str = "sim_uav") -> dict:
    """The fleet file of ``problem``: a ROS 2 params-file document (``yaml.safe_dump`` it),
    read by each node of :func:`fleet_layout` after its ``/**`` file.

    One section per node under its fully qualified name (``/uav2/sim_uav``, ``/planner``:
    :attr:`NodeSpec.parameters`), then, for a per-UAV node started by name outside a
    namespace, the same values and its ``uav_id`` under that name (``sim_uav2``,
    :data:`NAMED_BY_UAV`). ``extra`` : {executable: {name: value}} added to every node of
    that executable (bcbs-demo: :data:`DEMO_PARAMETERS` and its flags' values); it wins
    over the scenario's values. A node with nothing to set has no section (case 1's
    followers in their namespaces). Raises as :func:`fleet_layout`.
    """
    specs = fleet_layout(problem, clock_observers=clock_observers, simulator=simulator)
    sections = {spec.fqn: {**spec.parameters, **(extra or {}).get(spec.executable, {})} for spec in specs}
    for spec in specs:
        if spec.namespace and spec.executable in NAMED_BY_UAV:
            uav_id = spec.namespace.rsplit("/", 1)[-1]
            sections[NAMED_BY_UAV[spec.executable].format(uav_id=uav_id)] = {"uav_id": uav_id, **sections[spec.fqn]}
    return {key: {"ros__parameters": values} for key, values in sections.items() if values}


def ros_arguments(spec: NodeSpec, params_files) -> list:
    """The ROS arguments that start ``spec`` as a user would: its namespace, if any, and the
    params files in order (its ``/**`` file, then the fleet file), nothing else."""
    args = ["--ros-args"] + (["-r", f"__ns:={spec.namespace}"] if spec.namespace else [])
    for path in params_files:
        args += ["--params-file", str(path)]
    return args


def write_params_file(document: dict, path) -> Path:
    """Write a params-file ``document`` (e.g. :func:`fleet_params`) as YAML to ``path``
    (its directory created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.dump(document, Dumper=_PlainDumper, sort_keys=False, default_flow_style=None))
    return path


class _PlainDumper(yaml.SafeDumper):
    """Writes a value seen twice in full: rcl's params-file parser takes no YAML aliases."""

    def ignore_aliases(self, data):
        return True
