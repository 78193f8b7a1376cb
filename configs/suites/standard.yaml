description: >
  Every scenario of the benchmark, each evaluated on the protocol's seeded episodes
  (seeds 0, 1, 2, ...): the reference system's straight drive, the same drive
  started from any bearing around home, faster and curved rover
  paths, stop-and-go, fully random drives, the disturbance and fault scenarios, and the
  envelope: a fast tight circle, the MBZIRC figure-8 speed, a 10 m/s chase, gusts at
  touchdown and a figure-8 in gusty wind.
  `uav-land evaluate --suite standard --episodes 100`.
scenarios:
  - seed_straight
  - rotated_starts
  - straight_fast
  - circle
  - figure8
  - lane_change
  - stop_and_go
  - random
  - windy
  - randomized
  - gps_degraded
  - tag_occlusion
  - link_loss
  - low_battery
  - circle_fast
  - figure8_fast
  - straight_10
  - gusty_touchdown
  - figure8_windy
