# Case 1 of Yu et al. (IEEE Access), Section IV-A, with a no-fly zone: the three straight
# paths cross at the origin, where a column of radius 1 km (no altitude bound) is closed.
# Boundary conditions: Table 1 (km there, metres here; angles in degrees as printed).
# Vehicle: Table 2 (ERRATA item 9: its "T_max (N) 10" is the thrust limit thrust_max_n).
# separation_m: the paper never gives E_d (ERRATA item 8); 300 m is this package's default.
name: case1_nofly
description: >-
  Case 1 (Tables 1 and 2) around a no-fly column of radius 1 km at the origin, where the
  three straight paths cross; E_d 300 m, degree 6, 100 nodes.
separation_m: 300.0
degree: 6
nodes: 100
no_fly_zones:
  - {center_m: [0.0, 0.0], radius_m: 1000.0}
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
    start: {position_m: [0.0, 3000.0, 3000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: -90.0}
    goal: {position_m: [0.0, -3000.0, 4000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: -90.0}
  - id: uav2
    start: {position_m: [2600.0, -1500.0, 3000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: 150.0}
    goal: {position_m: [-2600.0, 1500.0, 4000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: 150.0}
  - id: uav3
    start: {position_m: [-2600.0, -1500.0, 3000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: 30.0}
    goal: {position_m: [2600.0, 1500.0, 4000.0], speed_mps: 25.0, flight_path_angle_deg: 0.0, heading_deg: 30.0}
