description: >
  PPO-state: DAgger from the reference policy (its pad-motion default). The student is an SB3 PPO
  actor on the frame-invariant learner observation built from the privileged state
  observation (truth); the reference policy flies from the sensors observation and labels
  every state the student visits. The mixture covers the standard suite: every trajectory kind, speeds to
  10 m/s, start bearings all round home, wind, randomisation, every fault kind and
  low-battery starts that must end in an abort.
obs_mode: state
tag_source: geometric
teacher: reference
student:
  net_arch: [256, 256]
  activation_fn: Tanh
  # The action std it is saved with: small, so that a PPO fine-tune starts near the
  # imitated behaviour (the mean is what imitation fits).
  log_std_init: -2.3
  gamma: 0.995
  # Learner extras (uav_land_env.wrappers): the state of charge above the battery guard,
  # the home and pad offsets scaled so that the teacher's thresholds are resolvable (raw,
  # not normalised), and the student's own command memory (normalised below).
  extras: [battery_reserve, last_command, command_average, home_near, pad_near]
  # Every continuous feature; the 0/1 flags (armed, mode) stay raw.
  norm_obs_keys: [home_offset_m, drone_velocity_mps, gravity_body,
                  drone_angular_velocity_radps, battery_soc, pad_offset_m,
                  pad_relative_velocity_mps, pad_velocity_mps, pad_heading,
                  rover_yaw_rate_radps, last_command, command_average]
dagger:
  iterations: 12
  episodes_per_iteration: 100
  # By iterations since a mixture component joined: the teacher flies all of its first
  # episodes, half of the next, then the student flies (the teacher still labels).
  teacher_share: [1.0, 0.5, 0.0]
  epochs: 4
  # Early iterations have little data: fit at least this many batches each time.
  min_gradient_steps: 3000
  batch_size: 1024
  learning_rate: 1.0e-3
  # Noise on the remembered command, in the fit only: the student must not learn to
  # repeat whatever was sent last instead of reading the scene.
  input_noise: {last_command: 1.0}
  max_episode_steps: 2400
curriculum:
  advance_at_success: 0.8
  max_iterations_per_level: 3
  levels:
    - - {scenario: rotated_starts, weight: 2.0}
      - {name: rotated_starts_0-1.5mps, scenario: rotated_starts,
         overrides: {rover.speed_mps: 0.75, rover.speed_jitter_mps: 0.75}}
      - {scenario: seed_straight}
    - - {name: random_all_round, scenario: random, weight: 3.0,
         overrides: {rover.start_distance_range_m: [3.0, 12.0]}}
      - {scenario: straight_fast}
      - {scenario: circle}
      - {scenario: figure8}
      - {scenario: lane_change}
      - {scenario: stop_and_go}
      - {scenario: windy}
      - {scenario: circle_fast}
      - {scenario: figure8_fast}
      - {scenario: figure8_windy}
    - - {scenario: randomized}
      - {scenario: straight_10, weight: 3.0}
      - {scenario: gusty_touchdown}
      - {scenario: gps_degraded}
      - {scenario: tag_occlusion}
      - {scenario: link_loss}
      - {scenario: low_battery, weight: 3.0}
      - {name: random_windy, scenario: random,
         overrides: {rover.start_distance_range_m: [3.0, 12.0], wind.mean_speed_mps: 5.0,
                     wind.direction_jitter_rad: 3.14159, wind.turbulence: true}}
      - {name: random_sensor_faults, scenario: random,
         overrides: {rover.start_distance_range_m: [3.0, 12.0],
                     faults.camera_frame_drop.rate_per_min: 6.0,
                     faults.camera_frame_drop.duration_s: [0.2, 1.0],
                     faults.wheel_odometry_dropout.rate_per_min: 2.0,
                     faults.wheel_odometry_dropout.duration_s: [2.0, 5.0],
                     faults.rover_stop.rate_per_min: 1.0,
                     faults.rover_turn.rate_per_min: 1.0}}
      - {name: random_low_battery, scenario: random, weight: 2.0,
         overrides: {rover.start_distance_range_m: [3.0, 12.0],
                     faults.low_battery.initial_soc: [0.152, 0.165]}}
selection:
  scenarios: [seed_straight, rotated_starts, straight_fast, circle, figure8, lane_change,
              stop_and_go, random, windy, randomized, gps_degraded, tag_occlusion, link_loss,
              low_battery, circle_fast, figure8_fast, straight_10, gusty_touchdown,
              figure8_windy]
  episodes_per_scenario: 2
  final_candidates: 5
  final_episodes_per_scenario: 3
  final_episodes_by_scenario: {low_battery: 20, straight_10: 10, randomized: 10,
                               figure8_fast: 6, random: 6, figure8_windy: 6}
