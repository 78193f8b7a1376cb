description: >
  Everything randomised per episode: the trajectory kind (one of the six), the speed
  (0.5 to 3.5 m/s), the rover's start position (within 4 m of (5, 5)) and heading, and the
  drone's start heading.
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
