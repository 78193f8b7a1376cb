description: The rover drives a figure eight (Bernoulli lemniscate, 15 m half width) at 1.5 m/s.
rover:
  trajectory: figure8
  speed_mps: 1.5
  figure8_half_width_m: 15.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.3
