description: >
  A car-speed chase: the reference scenario with the rover driving straight at 10 m/s
  (36 km/h), reached at its 2 m/s^2 acceleration limit. The drone flies at up to the
  autopilot's 12 m/s horizontal limit to catch it.
rover:
  trajectory: straight
  speed_mps: 10.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 0.2
