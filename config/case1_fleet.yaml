# The per-UAV parameters of paper case 1's fleet (bcbs_ros/scenarios/case1.yaml, Table 1),
# keyed by the node names bcbs-demo gives (sim_<uav_id>, follower_<uav_id>). Read after
# the node's own file, e.g.
#   ros2 run bcbs_ros sim_uav --ros-args -r __node:=sim_uav2 \
#     --params-file .../config/sim_uav.yaml --params-file .../config/case1_fleet.yaml
# uav_id: id of the UAV, a ROS name (its topics /<uav_id>/...). initial_position_m:
# start [x, y, z] in map, ENU, m. initial_speed_mps: start speed, m/s.
# initial_flight_path_angle_deg: start flight-path angle, deg (positive climbing).
# initial_heading_deg: start heading, deg from +x (east) toward +y (north).
sim_uav1:
  ros__parameters:
    uav_id: uav1
    initial_position_m: [0.0, 3000.0, 3000.0]
    initial_speed_mps: 25.0
    initial_flight_path_angle_deg: 0.0
    initial_heading_deg: -90.0
follower_uav1:
  ros__parameters:
    uav_id: uav1
sim_uav2:
  ros__parameters:
    uav_id: uav2
    initial_position_m: [2600.0, -1500.0, 3000.0]
    initial_speed_mps: 25.0
    initial_flight_path_angle_deg: 0.0
    initial_heading_deg: 150.0
follower_uav2:
  ros__parameters:
    uav_id: uav2
sim_uav3:
  ros__parameters:
    uav_id: uav3
    initial_position_m: [-2600.0, -1500.0, 3000.0]
    initial_speed_mps: 25.0
    initial_flight_path_angle_deg: 0.0
    initial_heading_deg: 30.0
follower_uav3:
  ros__parameters:
    uav_id: uav3
