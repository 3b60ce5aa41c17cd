# Parameters of the bcbs_ros sim_clock, every one of them: it publishes /clock for the
# use_sim_time nodes. Values: the node's defaults, except where bcbs-demo runs it
# otherwise ("demo").
#   ros2 run bcbs_ros sim_clock --ros-args --params-file $(ros2 pkg prefix bcbs_ros)/share/bcbs_ros/config/sim_clock.yaml
/**:
  ros__parameters:
    # Sim seconds per wall second (-); may be set at run time
    # (ros2 param set /sim_clock speedup 5.0). Range [0.01, 1000]. Demo: 1.0 at start,
    # changed by the demo during the flight (default 10.0).
    speedup: 1.0
    # Publications of /clock per wall second, Hz. Start only. Range [1, 2000].
    # Demo: 50.0 (default 100.0).
    rate_hz: 50.0
    # Sim time at start, s. Start only. Range [0, 1e9].
    start_time_s: 0.0
    # Hold the clock at start_time_s until this many /clock subscriptions matched (0:
    # start at once) (-). Start only. Range [0, 10000]. 7: the 2 N + 1 nodes of a fleet of
    # N = 3 (a sim_uav and a follower per UAV, the planner), so that the mission starts
    # from the start states; the demo adds its own monitor, 8 (default 0).
    wait_for_subscribers: 7
