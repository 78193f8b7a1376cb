description: The rover drives 8 s at 2 m/s, brakes to a stop, waits 3 s, and starts again.
rover:
  trajectory: stop_and_go
  speed_mps: 2.0
  stop_and_go_drive_s: 8.0
  stop_and_go_stop_s: 3.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.2
