description: >
  Two quick scenarios for CI and a first look: the reference system's straight drive and
  a random drive. `uav-land evaluate --suite smoke --episodes 2`.
scenarios:
  - seed_straight
  - random
