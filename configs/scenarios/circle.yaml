description: The rover drives a 12 m radius circle at 1.5 m/s (counter-clockwise).
rover:
  trajectory: circle
  speed_mps: 1.5
  circle_radius_m: 12.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.3
