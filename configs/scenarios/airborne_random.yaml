description: >
  For RL curricula: the random scenario, but the drone starts armed in OFFBOARD, 2-6 m
  above and within 3 m of the pad, moving with the rover.
rover:
  trajectory: random
  speed_mps: 2.0
  speed_jitter_mps: 1.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 4.0
  start_yaw_jitter_rad: 3.14159
task:
  start: airborne
  airborne_height_m: [2.0, 6.0]
  airborne_offset_m: 3.0
  drone_start_yaw_jitter_rad: 3.14159
