# PPO on sensor observations, part 3 of 4: from part 2's model (ppo_sensors_ground.yaml,
# results/models/ppo_sensors_part2) to ground starts with the PX4-like takeoff
# (the autopilot ignores horizontal setpoints until 0.15 m up) and an approach cone. Train:
#   uav-land train --config configs/ppo/ppo_sensors_takeoff.yaml \
#     --init-model results/models/ppo_sensors_part2/model.zip --out runs/ppo_sensors_takeoff
# Everything but the budget, the exploration reset, the approach cone and the curriculum
# is part 1's.
MovingPadLanding-v0:
  # Part 3 of the PPO-sensors recipe: 1 M more steps from part 2's model (3 M in all).
  n_timesteps: !!float 1e6
  # Part 2's policy had shrunk its action std to 0.04 (log -3.2): too little to find the
  # climb a ground start now needs. 0.135 (vz +- 0.4 m/s): its mean vz on the ground is
  # -0.45 m/s.
  init_log_std: -2.0
  # 2 envs on 2 cores: in-process envs beat worker processes (no pipes).
  vec_env: dummy
  policy: MultiInputPolicy  # the observation is a Dict of float32 Boxes
  # One env process per core. The rollout is n_steps x n_envs steps, so it grows with the
  # machine; batch_size divides it for any n_envs.
  n_envs: auto
  # Normalise the continuous entries; the 0/1 flags (armed, mode one-hot, the rover
  # sensors' *_new, tag_visible, tag_ids_seen) stay raw: several are near-constant, so
  # their running std is ~0 and a rare flip would saturate. The ages (60 s = never)
  # and the tag block's stale values when the tag is out of view are kept normalised:
  # tag_visible and tag_age_s tell the policy when to ignore them.
  # The reward is normalised too: the success bonus (50-100) dwarfs the per-step terms
  # (~0.01-0.1), and unscaled returns make the value loss dominate PPO's update.
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    norm_obs_keys: [drone_position_m, drone_velocity_mps, drone_quaternion_xyzw,
                    drone_angular_velocity_radps, battery_soc, rover_gps_position_m,
                    rover_gps_age_s, rover_odom_velocity_mps, rover_odom_age_s,
                    rover_imu_yaw_rate_radps, rover_imu_age_s, tag_position_m, tag_yaw_rad,
                    tag_age_s, tag_pixel_center_px, tag_reprojection_error_px]
  # 1024 steps per env = 51 s of flight: several airborne episodes (5-30 s) per env and
  # rollout, so advantages see episode ends, not only truncated fragments.
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  # 20 Hz control: gamma 0.995 is a 200-step (10 s) horizon, as long as a descent from
  # 6 m at the 1.5 m/s descent limit plus the catch-up, so the touchdown bonus reaches
  # the start state. (0.99 would see only 5 s ahead.)
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  # A small entropy bonus keeps the action std from collapsing before the first
  # landings are found (rarer than with state: the tag must also stay in view).
  ent_coef: 0.002
  clip_range: 0.2
  vf_coef: 0.5
  max_grad_norm: 0.5
  # Separate 128x128 tanh actor and critic. log_std_init -2.3 (std 0.1 of the normalised
  # range = 1.2 m/s horizontally, 0.3 m/s vertically): touchdown tolerates ~1 m/s of
  # relative speed (crash_impact_speed_mps), and with std 0.37 (log_std -1) or 0.22 (-1.5)
  # exploration noise alone crashed every touchdown, so PPO learnt to never touch down.
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh,
    log_std_init=-2.3, ortho_init=True)"
  env_kwargs:
    obs_mode: sensors
    scenario: airborne_random
    # The analytic tag model fitted to the rendered detector (fast enough for RL);
    # evaluate with --tag-source render to test the transfer to real images.
    tag_source: geometric
    action_scale: normalized  # Box(-1, 1) scaled by the autopilot limits
    # Reward weights for learning (the benchmark's success metric does not depend on them):
    # progress x5 so approaching dominates the action-noise penalties; a crash costs 10,
    # not 50, and time 0.02 per step: with a crash dearer than a slow timeout PPO learnt to
    # hover forever rather than risk a touchdown (0 landings in 2 M steps). Measured in
    # 150 k-step trials from just above a stopped pad: 0 % -> 50 % success.
    overrides: {reward.progress_weight: 5.0, reward.smoothness_weight: 0.005,
                reward.tracking_weight: 0.1, reward.crash_penalty: 10.0,
                reward.off_pad_penalty: 10.0, reward.time_penalty: 0.02,
                # Part 2 flew at the pad below 1 m and into the rover's side: with a
                # 45-degree cone capped at 2 m, "closer" means over the roof first.
                reward.approach_cone_slope: 1.0, reward.approach_cone_cap_m: 2.0}
    # 30 s per episode for the airborne stages: the reference lands in ~20 s from the
    # ground, 5-10 s from the air; hovering beyond that teaches nothing.
    max_episode_steps: 600
  # Curriculum of part 3: ground starts at home against the straight drive, widened
  # around the reference scenario (seed_straight: 0.5 m/s, start (5, 5) m +- 0.5 m, heading
  # 0 +- 0.2 rad) to 0.25-1.25 m/s, a 3 m start disc and any heading. Part 2's policy
  # sat on the ground (vz < 0 there: 0 take-offs in 250 k steps of ground starts), so a
  # bridging stage first starts it at rest 1-1.5 m up (the lowest airborne start), up
  # to 10 m from the pad, where the approach cone pays for climbing. 40 s per episode.
  curriculum:
    - start_timesteps: 0
      scenario: seed_straight
      overrides: {task.start: airborne, task.airborne_height_m: [1.0, 1.5],
                  task.airborne_offset_m: 10.0, task.airborne_match_rover_velocity: false,
                  rover.speed_mps: 0.75, rover.speed_jitter_mps: 0.5,
                  rover.start_position_jitter_m: 3.0, rover.start_yaw_jitter_rad: 3.14159}
      max_episode_steps: 800
    - start_timesteps: 250000
      scenario: seed_straight
      overrides: {rover.speed_mps: 0.75, rover.speed_jitter_mps: 0.5,
                  rover.start_position_jitter_m: 3.0, rover.start_yaw_jitter_rad: 3.14159}
      max_episode_steps: 800
  eval_scenario: seed_straight
  # EvalCallback: every 100 k steps, 10 seeded episodes (the same ones each time) of the
  # last stage's setting; the best mean return is kept in best/ with its statistics.
  eval_freq: 100000
  n_eval_episodes: 10
  checkpoint_freq: 250000
