"""A simulated fleet as bcbs-demo runs it: sim_clock, a sim_uav and a follower per UAV, the planner.

    ros2 launch bcbs_ros sim_fleet.launch.py [scenario:=case1] [clock_observers:=0]

The node set (executables, node names, per-node parameters) is
:func:`bcbs_ros.fleet_layout.fleet_layout` of the scenario; each node first reads its
installed ``share/bcbs_ros/config/<executable>.yaml``, then its per-node values. The
clock starts once every node of the fleet (and ``clock_observers`` more /clock readers)
is up, at real speed: ``ros2 param set /sim_clock speedup 5.0`` speeds it up. Triggers go
to ``/fleet/replan`` (``msg_schemas/fleet_replan.schema.json``).
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.fleet_layout import fleet_layout


def _fleet(context):
    """The Node actions of the scenario's fleet, in fleet_layout's order."""
    share = FindPackageShare("bcbs_ros").perform(context)
    problem = load_scenario(LaunchConfiguration("scenario").perform(context))
    observers = int(LaunchConfiguration("clock_observers").perform(context))
    return [Node(package="bcbs_ros", executable=spec.executable, name=spec.name, output="screen",
                 parameters=[os.path.join(share, spec.params_file), dict(spec.parameters)])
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
