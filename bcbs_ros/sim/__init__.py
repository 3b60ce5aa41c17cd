"""JSBSim flight: identification of the planner's point-mass vehicle, the autopilot that
flies a follower's commands on JSBSim's control surfaces, and the JSBSim wrapper.

numpy and the optional ``jsbsim`` package only (extra ``jsbsim``); nothing here imports
rclpy, and :mod:`bcbs_ros.core` never imports this package.
"""
