description: >
  The reference drive (seed_straight) with the pad covered for 3 s during the landing:
  the cover comes when the drone's landing gear first descends below 1.5 m over the pad.
  The descent must stop and climb to re-acquire, wait the cover out (searching by GPS
  once the tag has been lost for too long), then re-acquire the tag and land.
rover:
  trajectory: straight
  speed_mps: 0.5
  start_position_m: [5.0, 5.0]
  start_position_jitter_m: 0.5
  start_yaw_rad: 0.0
  start_yaw_jitter_rad: 0.2
faults:
  tag_occlusion:
    kind: cover
    below_height_m: 1.5
    duration_s: [3.0, 3.0]
