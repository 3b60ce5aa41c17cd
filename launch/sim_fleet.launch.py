"""A simulated fleet as bcbs-demo runs it: sim_clock, a sim_uav and a follower per UAV, the planner.

    ros2 launch bcbs_ros sim_fleet.launch.py [scenario:=case1] [clock_observers:=0]

The node set (executables, namespaces) is :func:`bcbs_ros.fleet_layout.fleet_layout` of the
scenario, each node started as bcbs-demo starts it: a UAV's sim_uav and follower in
``/<id>``, which gives their uav_id and names, every node with two params files, its
installed ``share/bcbs_ros/config/<executable>.yaml`` and the scenario's fleet file
(:func:`bcbs_ros.fleet_layout.fleet_params`, written to a temporary directory). The
clock starts once every node of the fleet (and ``clock_observers`` more /clock readers)
is up, at real speed: ``ros2 param set /sim_clock speedup 5.0`` speeds it up. Triggers go
to ``/fleet/replan`` (``msg_schemas/fleet_replan.schema.json``).
"""
import os
import tempfile

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.fleet_layout import fleet_layout, fleet_params, write_params_file


def _fleet(context):
    """The Node actions of the scenario's fleet, in fleet_layout's order."""
    share = FindPackageShare("bcbs_ros").perform(context)
    problem = load_scenario(LaunchConfiguration("scenario").perform(context))
    observers = int(LaunchConfiguration("clock_observers").perform(context))
    fleet_file = str(write_params_file(fleet_params(problem, clock_observers=observers),
                                       os.path.join(tempfile.mkdtemp(prefix="bcbs_fleet_"), "fleet_params.yaml")))
    return [Node(package="bcbs_ros", executable=spec.executable, namespace=spec.namespace or None, output="screen",
                 parameters=[os.path.join(share, spec.params_file), fleet_file])
            for spec in fleet_layout(problem, clock_observers=observers)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="case1",
                              description="Packaged scenario name (bcbs_ros/scenarios/) or path of a "
                                          "scenario YAML file: the UAVs, their start states and vehicle, "
                                          "the separation."),
        DeclareLaunchArgument("clock_observers", default_value="0",
                              description="/clock readers beside the fleet's nodes that sim time waits "
                                          "for before it starts (a sim-time monitor of your own: 1)."),
        OpaqueFunction(function=_fleet),
    ])
