"""The ``planner`` node's parameters: names, defaults, units, ranges, and their checks.

Declared by :class:`bcbs_ros.ros.params.ParameterBlock`; what each one does in the
planner's behaviour: ``docs/planner.md``.
"""
from __future__ import annotations

from dataclasses import dataclass

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from ..core.errors import InvalidInputError
# The solver's options module imports no SciPy: the planner loads SciPy in its worker only.
from ..core.options import OPTIMIZERS
from ..core.problem import DEFAULT_DEGREE, DEFAULT_NODES, DEFAULT_SEPARATION_M
from ..core.wind import check_wind
from ..core.zones import zones_from_flat
from ..fleet.partial import REPLAN_SCOPES
from ..fleet.solver_process import SOLVER_ISOLATIONS
from .params import (DEGREE_PARAM_RANGE, Param, check_uav_id, check_world_frame, validate_vehicle,
                     vehicle_from_values, vehicle_params, wind_param, world_frame_param)


@dataclass(frozen=True)
class ZonesParam(Param):
    """``no_fly_zones``: a flat double array, 5 numbers per zone [c_x, c_y, r, z_min, z_max]
    (m; -inf / +inf, ``-.inf`` / ``.inf`` in YAML, for an open bound), empty for none.
    ROS parameters cannot nest lists, hence flat. Dynamically typed so that an empty list
    (which ``ros2 param set`` and a params file type as bool, byte or nothing) means "no
    zone"; the value is checked here (:func:`bcbs_ros.core.zones.zones_from_flat`) and is
    a tuple of NoFlyZone in the planner's values."""

    @property
    def kind(self) -> str:
        return "zones"

    def descriptor(self) -> ParameterDescriptor:
        return ParameterDescriptor(name=self.name, type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                   description=self.description, read_only=self.read_only, dynamic_typing=True)

    def check(self, value):
        return zones_from_flat(value, self.name)


def type_empty_zones(node) -> None:
    """Give an empty ``no_fly_zones`` its declared type: ``[]`` in a params file reads as
    unset, and the default ``[]`` as a byte array; readers of the parameter (``ros2 param
    get``, a get_parameters client) should see an empty double array."""
    p = node.get_parameter("no_fly_zones")
    if p.type_ != Parameter.Type.DOUBLE_ARRAY and not p.value:
        node.set_parameters([Parameter("no_fly_zones", Parameter.Type.DOUBLE_ARRAY, [])])


def planner_params():
    """The planner's parameters, one :class:`bcbs_ros.ros.params.Param` each."""
    return [
        Param("uav_ids", ["uav1", "uav2", "uav3"], "Ids of the UAVs this planner commands (ROS names).",
              read_only=True),
        world_frame_param(),
        Param("separation_m", DEFAULT_SEPARATION_M, "Minimum separation E_d between every pair, m.", 1.0, 1.0e5),
        ZonesParam("no_fly_zones", [],
                   "No-fly zones, vertical cylinders no plan may enter: 5 numbers per zone "
                   "[c_x, c_y, r, z_min, z_max], m (ENU, world_frame; r > 0, z_min < z_max; -.inf / .inf "
                   "for an open bound), empty for none. Applied at the next trigger; a start or goal inside "
                   "a zone is refused."),
        Param("degree", DEFAULT_DEGREE, "Bezier degree n of every axis (-).", *DEGREE_PARAM_RANGE),
        Param("nodes", DEFAULT_NODES, "LGL nodes m at which the NLP imposes the path constraints (-).", 10, 2000),
        Param("optimizer", "slsqp",
              "What solves the requested degree: 'slsqp' (default) or 'interior' (quality mode: a "
              "primal-dual interior-point method from the verified degree-6 plan, or on a replan from the "
              "rest of the plan in force; closer to the optimum at high degrees; SLSQP takes over where it "
              "gives no verified plan) or 'sqp' (SLSQP's working-set rounds with a sparse QP step, the "
              "default from 20 UAVs on).",
              read_only=False),
        Param("replan_scope", "fleet",
              "Which UAVs a trigger replans (-): 'fleet' (default) every UAV flying a plan, the unnamed "
              "keeping their goals; 'named' only the UAVs it names, certified against the others' plans in "
              "force (curve, then the whole loiter circle), which keep flying them and get no new message.",
              read_only=False),
        Param("max_odom_age_s", 0.5, "Odometry older than this (ROS time) at a trigger is stale, s.", 0.001, 3600.0),
        Param("solve_budget_s", 0.0, "Wall-time budget of one solve, s (0: none). When it runs out after a "
              "lower degree of the solver's warm-start chain was verified, that plan is published (WARN, "
              "anytime_degree); otherwise no plan and the plan in force stays.", 0.0, 600.0),
        Param("solver_isolation", "process",
              "Where a trigger's solve runs (-): 'process' (default) a persistent child process, so that "
              "the heartbeat, triggers and odometry go on during a long solve (SciPy's SLSQP holds the GIL) "
              "and a solve still running solve_budget_s plus a margin after it began is stopped; 'thread' "
              "a worker thread of the planner (no hand-over to another process per solve; a long solve "
              "then stalls the node).", read_only=True),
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
        wind_param("The wind estimate in force, used at the next trigger and carried with its plan; "
                   "/fleet/wind updates it"),
        Param("wind_warn_mps", 2.0, "The heartbeat warns (wind_change_mps) when the wind estimate differs "
              "from the wind of the plan in force by more than this, m/s.", 0.0, 500.0),
        *vehicle_params(),
    ]


def validate_planner(values):
    """The checks across parameters that ranges cannot say; InvalidInputError naming one."""
    ids = values["uav_ids"]
    for k, uid in enumerate(ids):
        check_uav_id(uid, f"uav_ids[{k}]")
    if len(set(ids)) != len(ids):
        raise InvalidInputError("uav_ids", ids, "ids must be unique")
    if values["optimizer"] not in OPTIMIZERS:
        raise InvalidInputError("optimizer", values["optimizer"], f"must be one of {', '.join(map(repr, OPTIMIZERS))}")
    if values["replan_scope"] not in REPLAN_SCOPES:
        raise InvalidInputError("replan_scope", values["replan_scope"],
                                f"must be one of {', '.join(map(repr, REPLAN_SCOPES))}")
    if values["solver_isolation"] not in SOLVER_ISOLATIONS:
        raise InvalidInputError("solver_isolation", values["solver_isolation"],
                                f"must be one of {', '.join(map(repr, SOLVER_ISOLATIONS))}")
    check_world_frame(values["world_frame"])
    if "\0" in values["state_file"]:
        raise InvalidInputError("state_file", values["state_file"], "must not contain NUL")
    validate_vehicle(values)
    check_wind(values["wind_mps"], vehicle_from_values(values))
