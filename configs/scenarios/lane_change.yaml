description: The rover changes lanes (3.5 m) every 40 m while driving at 2 m/s.
rover:
  trajectory: lane_change
  speed_mps: 2.0
  lane_width_m: 3.5
  lane_change_length_m: 15.0
  lane_change_period_m: 40.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.2
