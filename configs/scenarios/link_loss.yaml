description: >
  The offboard link (companion computer to autopilot) is lost twice, each time for
  longer than the autopilot's 1 s offboard-loss timeout: 2.5 s during the chase
  (t = 3.5 s) and 2.5 s during the descent (when the landing gear first comes below
  2 m over the pad). The autopilot falls back to HOLD, and re-enters OFFBOARD 0.5 s
  after setpoints stream again; the mission must pick up from wherever HOLD left it.
  The rover drives straight at 1 m/s from about 12 m away.
rover:
  trajectory: straight
  speed_mps: 1.0
  start_position_m: [10.0, 6.0]
  start_position_jitter_m: 0.5
  start_yaw_jitter_rad: 0.2
faults:
  offboard_link_loss:
    windows:
      - {start_s: 3.5, duration_s: 2.5}
    below_height_m: 2.0
    duration_s: [2.5, 2.5]
