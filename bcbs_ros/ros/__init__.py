"""ROS 2 adapters of bcbs_ros: message codec, QoS profiles, parameters, and the nodes.

Executables (``ros2 run bcbs_ros NAME`` or the console scripts of the same name):
``planner``, ``follower``, ``sim_uav``, ``sim_clock``. Every message conversion sits in
:mod:`.codec`, matching the layouts in ``msg_schemas/``. Imports rclpy and the message
packages; :mod:`bcbs_ros.core` never does.
"""
