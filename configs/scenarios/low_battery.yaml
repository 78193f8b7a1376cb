description: >
  The reference drive (seed_straight) started on a nearly flat battery: the state of
  charge starts between 15.2 % and 16.2 %, just above the mission's 15 % battery guard,
  which the flight drains through within about 5 to 15 s, before the landing is
  complete. The right end is an abort: return to launch and land at home (outcome
  `aborted`), with the charge still well above the autopilot's own 7 % RTL failsafe.
rover:
  trajectory: straight
  speed_mps: 0.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 0.2
faults:
  low_battery:
    initial_soc: [0.152, 0.162]
