description: >
  The MBZIRC 2019 chase speed: the rover drives a figure eight (Bernoulli lemniscate, 30 m
  half width, tightest turn 10 m in radius) at 4.2 m/s (15 km/h), up to 1.8 m/s^2 of
  centripetal acceleration in the loops.
rover:
  trajectory: figure8
  speed_mps: 4.2
  figure8_half_width_m: 30.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.3
