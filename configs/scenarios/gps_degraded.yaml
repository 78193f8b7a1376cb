description: >
  GPS faults on a long chase: the rover starts about 30 m away driving straight at
  2 m/s; its GPS drops out for 10 s shortly after the chase begins (t = 4 s) and, at
  random times between 3 s and 40 s (three a minute on average), jumps by a 3 m bias
  for 5 to 10 s. The chase must dead-reckon the rover on its EKF and wheel odometry,
  and the landing must not trust a jumped fix over the tag.
rover:
  trajectory: straight
  speed_mps: 2.0
  start_position_m: [30.0, 10.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.2
faults:
  gps_dropout:
    windows:
      - {start_s: 4.0, duration_s: 10.0}
  gps_bias_jump:
    rate_per_min: 3.0
    duration_s: [5.0, 10.0]
    time_range_s: [3.0, 40.0]
    magnitude_m: 3.0
