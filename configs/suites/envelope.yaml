description: >
  The reference policy's envelope: a fast tight turn (1.5 m/s^2), the MBZIRC figure-8
  speed (4.2 m/s), a 10 m/s chase, gusts timed for the touchdown, and a 3 m/s figure-8 in
  a 6 m/s gusty wind (touchdown accuracy in wind on a curve). All are in the standard suite
  too; this suite evaluates them alone.
  `uav-land evaluate --suite envelope --episodes 100`.
scenarios:
  - circle_fast
  - figure8_fast
  - straight_10
  - gusty_touchdown
  - figure8_windy
