description: >
  Domain randomisation for robustness and sim-to-real: the random scenario (any of the six
  trajectories, 0.5 to 3.5 m/s, random start and headings) flown by a drone whose mass,
  inertia, motors and drag, camera intrinsics and mount, and sensor noise levels are
  drawn per episode around the nominal (public) calibration, in a light, turbulent wind
  of 0 to 4 m/s from any direction with occasional gusts.
rover:
  trajectory: random
  speed_mps: 2.0
  speed_jitter_mps: 1.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 4.0
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 3.14159
task:
  drone_start_yaw_jitter_rad: 3.14159
randomization:
  enabled: true
  mass_fraction: 0.15
  inertia_fraction: 0.2
  max_thrust_fraction: 0.1
  motor_time_constant_fraction: 0.5
  drag_fraction: 0.3
  camera_focal_length_fraction: 0.03
  camera_principal_point_px: 5.0
  camera_mount_rotation_rad: 0.02
  sensor_noise_fraction: 0.3
  rover_speed_mps: 0.0
  rover_trajectory_fraction: 0.2
wind:
  mean_speed_mps: 2.0
  mean_speed_jitter_mps: 2.0
  direction_jitter_rad: 3.14159
  turbulence: true
  gust_amplitude_mps: [0.5, 2.0]
  gust_duration_s: 3.0
  gust_rate_per_min: 1.0
# faults: (fault rates are added here by the robustness work)
