description: >
  The reference system's scenario: the drone on the ground at home, the rover spawned at
  about (5, 5) m driving a straight line at 0.5 m/s (start jittered by the seed).
rover:
  trajectory: straight
  speed_mps: 0.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 0.2
