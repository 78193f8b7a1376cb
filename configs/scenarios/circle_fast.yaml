description: >
  A fast, tight turn: the rover drives an 8 m radius circle at 3.5 m/s (counter-clockwise),
  a centripetal acceleration of 1.5 m/s^2, eight times the `circle` scenario's.
rover:
  trajectory: circle
  speed_mps: 3.5
  circle_radius_m: 8.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.3
