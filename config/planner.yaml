# Parameters of the bcbs_ros planner, every one of them (docs/planner.md says what each
# does). Values: the node's defaults, except where bcbs-demo runs it otherwise ("demo").
#   ros2 run bcbs_ros planner --ros-args --params-file $(ros2 pkg prefix bcbs_ros)/share/bcbs_ros/config/planner.yaml
# Parameters marked "start only" are read at start-up; the others may be set at run time
# (ros2 param set /planner NAME VALUE); a value out of range is refused.
/**:
  ros__parameters:
    # Run on sim time from sim_clock's /clock (rclpy's own parameter). Demo (default
    # false); false on vehicles that fly on the wall clock.
    use_sim_time: true
    # Ids of the UAVs this planner commands, ROS names: topics /<id>/odom... Start only.
    # Demo: the scenario's UAVs (case 1: these, the default).
    uav_ids: [uav1, uav2, uav3]
    # Minimum separation E_d between every pair of UAVs, m. Range [1, 100000].
    # Demo: the scenario's (case 1: 300, the default).
    separation_m: 300.0
    # No-fly zones, vertical cylinders no plan may enter: 5 numbers per zone
    # [c_x, c_y, r, z_min, z_max], m (-.inf / .inf: open bound), [] for none; applied at
    # the next trigger. E.g. [0.0, 0.0, 1000.0, -.inf, .inf]: a 1 km column at the origin.
    no_fly_zones: []
    # Bezier degree n of every axis (-). Range [3, 40].
    degree: 6
    # LGL nodes m at which the NLP imposes the path constraints (-). Range [10, 2000].
    nodes: 100
    # What solves the requested degree: slsqp, or interior (quality mode: interior-point
    # from the verified degree-6 plan; SLSQP takes over where it gives no verified plan), or
    # sqp (SLSQP's rounds with a sparse QP step; from 20 UAVs on the default in place of slsqp).
    optimizer: slsqp
    # Which UAVs a trigger replans: fleet (every UAV flying a plan, the unnamed keeping
    # their goals) or named (only the named ones, certified against the others' plans in
    # force, which keep flying them and get no new message).
    replan_scope: fleet
    # Odometry older than this (ROS time) at a trigger is stale, s. Range [0.001, 3600].
    max_odom_age_s: 0.5
    # Wall-time budget of one solve, s (0: none); when it runs out, the highest verified
    # degree of the warm-start chain is published, or no plan. Range [0, 600].
    solve_budget_s: 0.0
    # Where a trigger's solve runs: process (a persistent child process: the heartbeat,
    # triggers and odometry go on during a long solve, and a solve past solve_budget_s
    # plus a margin is stopped) or thread (a worker thread of the planner). Start only.
    solver_isolation: process
    # Plan epoch t0 = trigger time + this, s of ROS time: time to solve and deliver.
    # Range [0.01, 600]. Demo: 1.0, since it slows sim time while a plan is solved
    # (default 2.0).
    start_delay_s: 1.0
    # A UAV further than this from the plan it flies is predicted from its odometry
    # instead, m. Range [0.1, 100000].
    max_plan_deviation_m: 50.0
    # When a follower refuses the newest plan, replan the whole fleet once from the plans
    # really flown toward the newest plan's goals (true/false).
    rejoin_on_refusal: true
    # Until every /fleet/plan reader acknowledged the newest plan, publish it again every
    # this many wall seconds, s (0: never). Range [0, 60].
    plan_repeat_period_s: 0.1
    # Stop repeating an unacknowledged plan this many wall seconds after it was published,
    # s. Range [0, 600].
    plan_repeat_for_s: 5.0
    # File that keeps the plans in force across a restart, one per mission ("": off).
    # Start only.
    state_file: ""
    # The wind estimate in force (wx, wy, wz), ENU m/s: the velocity of the air mass over
    # the ground; used at the next trigger and carried with its plan; /fleet/wind sets it.
    # |w| below v_min_mps. Demo: --wind plus --wind-error.
    wind_mps: [0.0, 0.0, 0.0]
    # The heartbeat warns (wind_change_mps) when the estimate differs from the wind of the
    # plan in force by more than this, m/s. Range [0, 500].
    wind_warn_mps: 2.0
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
