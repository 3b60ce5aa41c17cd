# Parameters of the bcbs_ros sim_jsbsim (one UAV flown by JSBSim's 6-DOF J3Cub through our
# autopilot; optional extra bcbs_ros[jsbsim]), one file for every such simulator whatever
# its name or namespace. The same topics and start parameters as sim_uav. Values: the
# node's defaults, except where bcbs-demo runs it otherwise ("demo").
# Per UAV, so not here (all start only): uav_id, from the namespace; initial_position_m
# [x, y, z] in map, ENU, m; initial_speed_mps (airspeed), m/s; initial_flight_path_angle_deg,
# deg; initial_heading_deg, deg from +x (east) toward +y (north); controls_log, a CSV of the
# flown thrust, alpha and roll beside the feedforward (empty: none). bcbs-demo --sim jsbsim
# flies scenario j3cub_case1, whose vehicle block is the identified J3Cub:
#   ros2 run bcbs_ros sim_jsbsim --ros-args -r __ns:=/uav2 \
#     --params-file $(ros2 pkg prefix bcbs_ros)/share/bcbs_ros/config/sim_jsbsim.yaml \
#     --params-file <fleet file with the uav's start>
/**:
  ros__parameters:
    # Run on sim time from sim_clock's /clock (rclpy's own parameter). Demo (default false).
    use_sim_time: true
    # Odometry rate, Hz of ROS time (JSBSim itself steps at 120 Hz). Start only.
    # Range [1, 1000]. Demo: 10.0 (default 50.0).
    rate_hz: 10.0
    # Tracking feedback gain on the position error, 1/s^2. Range [0, 100].
    kp_per_s2: 0.16
    # Tracking feedback gain on the velocity error, 1/s. Range [0, 100].
    kd_per_s: 0.8
    # Commands older than this (ROS time) are ignored, s. Range [0.01, 60].
    # Demo: 3.0, so that a follower starved of CPU for a moment does not send its UAV
    # straight (default 1.0).
    command_timeout_s: 3.0
    # Vehicle (paper Table 2). The same values on the planner, every follower and every
    # sim_uav: the planner plans, the follower checks and the simulator flies this airframe.
    # Mass M, kg. Range [0.01, 10000].
    mass_kg: 2.6
    # Effective wing area S, m^2. Range [0.0001, 1000].
    wing_area_m2: 0.2589
    # Air density rho, kg/m^3. Range [0.01, 2].
    air_density: 1.225
    # Gravitational acceleration g, m/s^2. Range [0.1, 30].
    gravity_mps2: 9.81
    # Zero-lift drag coefficient C_D0 (-). Range [0, 1].
    cd0: 0.01631
    # Induced-drag factor K in C_D = C_D0 + K C_L^2 (-). Range [0, 10].
    k_induced: 0.04525
    # Lift slope C_L_alpha, 1/rad. Range [0.1, 20].
    cl_alpha: 4.2
    # Minimum airspeed, m/s (below v_max_mps). Range [0.1, 500].
    v_min_mps: 18.0
    # Maximum airspeed, m/s (above v_min_mps). Range [0.1, 500].
    v_max_mps: 32.0
    # Limit of the inertial acceleration |p''|, m/s^2. Range [0.01, 200].
    a_max_mps2: 10.0
    # Minimum flight-path angle, deg (positive climbing; below gamma_max_deg). Range [-89, 89].
    gamma_min_deg: -20.0
    # Maximum flight-path angle, deg (above gamma_min_deg). Range [-89, 89].
    gamma_max_deg: 30.0
    # Angle-of-attack limit |alpha|, deg (< 45: linear lift model). Range [0.1, 44.9].
    alpha_max_deg: 10.0
    # Roll limit |phi|, deg. Range [0.1, 89].
    phi_max_deg: 24.0
    # Minimum thrust, N (below thrust_max_n). Range [0, 100000].
    thrust_min_n: 0.0
    # Maximum thrust, N (above thrust_min_n). Range [0.001, 100000].
    thrust_max_n: 10.0
    # World frame (ENU, REP-103) of odometry, triggers, plans and setpoints: messages are
    # stamped with it, odometry, triggers and plans in another frame are refused. Start only.
    world_frame: map
    # Identification JSON of the aircraft (bench/identify_jsbsim.py --save); empty: the
    # packaged J3Cub one. Start only.
    identification: ""
    # Constant wind (x, y, z) in world_frame, ENU, m/s: the air mass's velocity over the
    # ground, the truth JSBSim flies in. Each |value| <= 100. Start only.
    wind_mps: [0.0, 0.0, 0.0]
