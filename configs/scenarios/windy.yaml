description: >
  The reference scenario (drone on the ground at home, the rover at about (5, 5) m
  driving a straight line at 0.5 m/s) in a 5 m/s mean wind from a random direction, with
  MIL-F-8785C low-altitude turbulence (about 1 m/s gusts along and across the wind) and
  1-cosine gusts to 8 m/s (3 m/s over the mean, 2 s long, about two a minute).
rover:
  trajectory: straight
  speed_mps: 0.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 0.2
wind:
  mean_speed_mps: 5.0
  direction_rad: 0.0
  direction_jitter_rad: 3.14159
  turbulence: true
  gust_amplitude_mps: [3.0, 3.0]
  gust_duration_s: 2.0
  gust_rate_per_min: 2.0
  shear_exponent: 0.0
