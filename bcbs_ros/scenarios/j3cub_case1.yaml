# j3cub_case1: paper case 1's geometry (a 3 km circle crossed by three UAVs) flown by
# JSBSim's J3Cub; climb 500 -> 700 m, boundary speed 26 m/s, E_d 300 m.
# Written by bench/identify_jsbsim.py (bcbs_ros.sim.identify) from JSBSim trims at 600 m:
# - mass_kg, wing_area_m2: JSBSim's inertia/mass-slugs and metrics/Sw-sqft; air_density: its
#   atmosphere at that altitude; gravity_mps2: standard.
# - cl_alpha, cd0, k_induced: least squares over 15 level and 20 steady-turn trims of JSBSim's
#   wind-axis lift and drag: C_L = C_La (alpha_b - alpha_0), C_D = C_D0 + K C_L^2; zero-lift body
#   angle alpha_0 = -5.40 deg (planner alpha = alpha_b - alpha_0); residuals RMS C_L 0.032, C_D 0.0016.
# - v_min_mps: 1.25 x the lowest level-trim speed 17.50 m/s; v_max_mps: highest level trim needing <= 0.6 thrust_max.
# - thrust_max_n: 0.85 x the least full-throttle thrust over [v_min, v_max] (706 N); thrust_min_n:
#   the largest idle thrust there (51 N) + 0.05 of the range (both worst cases: thrust varies with speed).
# - alpha_max_deg: the lift line's alpha at C_L,max (level at the stall speed) / 1.25.
# - phi_max_deg: the steepest bank (grid up to 30 deg) trimmed at v_min with alpha <= alpha_max;
#   a_max_mps2: g tan(phi_max).
# - gamma_max_deg / gamma_min_deg: 0.7 x the steepest steady climb (3.94 deg) / descent (-3.41 deg)
#   of this model with the thrust limits.
# Figures rounded to 4 significant digits.
name: j3cub_case1
description: 'Paper case 1''s geometry flown by JSBSim''s J3Cub (identified vehicle): three UAVs cross
  a 3 km circle, climbing 500 -> 700 m at 26 m/s; E_d 300 m.'
separation_m: 300.0
degree: 6
nodes: 100
vehicle:
  mass_kg: 438.7
  wing_area_m2: 16.58
  air_density: 1.156
  gravity_mps2: 9.81
  cd0: 0.0241
  k_induced: 0.05181
  cl_alpha: 6.329
  v_min_mps: 21.88
  v_max_mps: 32.0
  a_max_mps2: 5.664
  gamma_min_deg: -2.387
  gamma_max_deg: 2.757
  alpha_max_deg: 10.62
  phi_max_deg: 30.0
  thrust_min_n: 78.35
  thrust_max_n: 599.8
uavs:
- id: uav1
  start:
    position_m: [0.0, 3000.0, 500.0]
    speed_mps: 26.0
    flight_path_angle_deg: 0.0
    heading_deg: -90.0
  goal:
    position_m: [0.0, -3000.0, 700.0]
    speed_mps: 26.0
    flight_path_angle_deg: 0.0
    heading_deg: -90.0
- id: uav2
  start:
    position_m: [2598.076211, -1500.0, 500.0]
    speed_mps: 26.0
    flight_path_angle_deg: 0.0
    heading_deg: 150.0
  goal:
    position_m: [-2598.076211, 1500.0, 700.0]
    speed_mps: 26.0
    flight_path_angle_deg: 0.0
    heading_deg: 150.0
- id: uav3
  start:
    position_m: [-2598.076211, -1500.0, 500.0]
    speed_mps: 26.0
    flight_path_angle_deg: 0.0
    heading_deg: 30.0
  goal:
    position_m: [2598.076211, 1500.0, 700.0]
    speed_mps: 26.0
    flight_path_angle_deg: 0.0
    heading_deg: 30.0
