description: >
  Touchdown accuracy in wind on a curve: the rover drives a figure eight (Bernoulli
  lemniscate, 20 m half width, tightest turn about 6.7 m in radius) at 3 m/s, up to
  1.4 m/s^2 of centripetal acceleration, in a 6 m/s mean wind from a random direction with
  MIL-F-8785C low-altitude turbulence and 1-cosine gusts of 3 m/s over the mean (2 s long,
  about two a minute).
rover:
  trajectory: figure8
  speed_mps: 3.0
  figure8_half_width_m: 20.0
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.3
wind:
  mean_speed_mps: 6.0
  direction_rad: 0.0
  direction_jitter_rad: 3.14159
  turbulence: true
  gust_amplitude_mps: [3.0, 3.0]
  gust_duration_s: 2.0
  gust_rate_per_min: 2.0
  shear_exponent: 0.0
