# Case 7 of Yu et al. (IEEE Access), Table 3: case 1 with one parameter changed.
# Table 3 case 7 changes v_i, the initial speed of every UAV, only.
# Everything else as case1.yaml: Table 1 boundary conditions (km there, metres here),
# Table 2 vehicle, E_d 300 m (ERRATA item 8: the paper gives none).
# The paper's Table 3 reports T = 201.0632 s (BCBS) and 195.375 s (GPM) for this case.
name: case7
description: >-
  Paper Table 3 case 7: case 1 (Tables 1 and 2) with initial speed 22 m/s for all UAVs
  instead of 25 m/s (goal speed stays 25 m/s); E_d 300 m, degree 6, 100 nodes.
separation_m: 300.0
degree: 6
nodes: 100
vehicle:
  mass_kg: 2.6
  wing_area_m2: 0.2589
  air_density: 1.225
  gravity_mps2: 9.81
  cd0: 0.01631
  k_induced: 0.04525
  cl_alpha: 4.2
  v_min_mps: 18.0
  v_max_mps: 32.0
  a_max_mps2: 10.0
  gamma_min_deg: -20.0
  gamma_max_deg: 30.0
  alpha_max_deg: 10.0
  phi_max_deg: 24.0
  thrust_min_n: 0.0
  thrust_max_n: 10.0
uavs:
  - id: uav1
    start: {position_m: [0.0, 3000.0, 3000.0], speed_mps: 22.0, flight_path_angle_deg: 0.0, heading_deg: -90.0}
    goal: {position_m: [0.0, -3000.0, 4000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: -90.0}
  - id: uav2
    start: {position_m: [2600.0, -1500.0, 3000.0], speed_mps: 22.0, flight_path_angle_deg: 0.0, heading_deg: 150.0}
    goal: {position_m: [-2600.0, 1500.0, 4000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: 150.0}
  - id: uav3
    start: {position_m: [-2600.0, -1500.0, 3000.0], speed_mps: 22.0, flight_path_angle_deg: 0.0, heading_deg: 30.0}
    goal: {position_m: [2600.0, 1500.0, 4000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: 30.0}
