# The fleet file of paper case 1 (bcbs_ros/scenarios/case1.yaml, Table 1): what each node of
# the fleet needs beyond the /** file of its executable, read after it. Written by
# bcbs_ros.fleet_layout.fleet_params (test/ros/test_params_files.py checks they agree).
# Each UAV's nodes run in its namespace, which gives their uav_id and node names:
#   ros2 run bcbs_ros sim_uav --ros-args -r __ns:=/uav2 \
#     --params-file $(ros2 pkg prefix bcbs_ros)/share/bcbs_ros/config/sim_uav.yaml \
#     --params-file $(ros2 pkg prefix bcbs_ros)/share/bcbs_ros/config/case1_fleet.yaml
# (follower: the same with follower.yaml; planner and sim_clock without -r __ns).
# initial_position_m: start [x, y, z] in map, ENU, m. initial_speed_mps: start speed, m/s.
# initial_flight_path_angle_deg: start flight-path angle, deg (positive climbing).
# initial_heading_deg: start heading, deg from +x (east) toward +y (north).
# wait_for_subscribers: the 2 N + 1 nodes of the fleet (-). uav_ids, separation_m: the
# UAVs the planner commands and E_d, m. Case 1's followers need nothing more than follower.yaml.
/sim_clock:
  ros__parameters:
    wait_for_subscribers: 7
/uav1/sim_uav:
  ros__parameters:
    initial_position_m: [0.0, 3000.0, 3000.0]
    initial_speed_mps: 25.0
    initial_flight_path_angle_deg: 0.0
    initial_heading_deg: -90.0
/uav2/sim_uav:
  ros__parameters:
    initial_position_m: [2600.0, -1500.0, 3000.0]
    initial_speed_mps: 25.0
    initial_flight_path_angle_deg: 0.0
    initial_heading_deg: 150.0
/uav3/sim_uav:
  ros__parameters:
    initial_position_m: [-2600.0, -1500.0, 3000.0]
    initial_speed_mps: 25.0
    initial_flight_path_angle_deg: 0.0
    initial_heading_deg: 30.0
/planner:
  ros__parameters:
    uav_ids: [uav1, uav2, uav3]
    separation_m: 300.0
# The same per-UAV values for nodes started by name outside a namespace, with their uav_id
# (such a node then runs in /<uav_id>):
#   ros2 run bcbs_ros sim_uav --ros-args -r __node:=sim_uav2 \
#     --params-file .../config/sim_uav.yaml --params-file .../config/case1_fleet.yaml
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
