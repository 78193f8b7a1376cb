description: >
  The reference drive (seed_straight: drone on the ground at home, a straight drive at
  0.5 m/s) with the rover starting at a uniformly drawn bearing all round home and a
  distance of 3 to 10 m, heading in a uniformly drawn direction. A policy that reads the
  world frame instead of the scene sees each start as a new world.
rover:
  trajectory: straight
  speed_mps: 0.5
  start_distance_range_m: [3.0, 10.0]
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 3.14159
