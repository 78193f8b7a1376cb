description: The reference scenario with the rover four times faster (2 m/s, straight).
rover:
  trajectory: straight
  speed_mps: 2.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.2
