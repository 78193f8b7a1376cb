description: >
  The reference scenario in a 3 m/s breeze from a random direction, with two scheduled
  1-cosine gusts of 5 m/s (to 8 m/s in all, 3 s long, starting 15.5 s and 18 s into the
  episode) timed to hit during the final descent and touchdown, which in still air
  happens 17-19 s in.
rover:
  trajectory: straight
  speed_mps: 0.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 0.2
wind:
  mean_speed_mps: 3.0
  direction_rad: 0.0
  direction_jitter_rad: 3.14159
  turbulence: false
  gust_amplitude_mps: [5.0, 5.0]
  gust_duration_s: 3.0
  gust_start_times_s: [15.5, 18.0]
