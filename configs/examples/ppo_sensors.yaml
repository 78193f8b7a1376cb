# An example PPO hyperparameter file (not a shipped recipe): a 256x256 PPO policy on the
# raw sensors observation. It was the student of the earlier distilled PPO-sensors agent
# (uav-land distill --config this file; results/models/HISTORY.md) and its fine-tunes, and
# it is the sensors workload of benchmarks/ppo_throughput.py. RL Zoo layout; the keys
# beyond RL Zoo's are this benchmark's (baselines/ppo_config.py).
MovingPadLanding-v0:
  # A fine-tune's budget (distillation counts episodes, not steps).
  n_timesteps: !!float 6e5
  # The action std of the student (distillation fits only the mean) and of the fine-tune.
  init_log_std: -2.3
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
  # Fine corrections of a policy that already lands.
  learning_rate: !!float 1e-4
  # A small entropy bonus keeps the action std from collapsing before the first
  # landings are found (rarer than with state: the tag must also stay in view).
  ent_coef: 0.002
  clip_range: 0.2
  vf_coef: 0.5
  max_grad_norm: 0.5
  # Separate 256x256 tanh actor and critic: the student maps noisy GPS, odometry and tag
  # readings to what the teacher does from truth (the 128x128 student's imitation loss
  # stopped falling at 0.015).
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh,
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
    overrides: {reward.progress_weight: 5.0,
                reward.tracking_weight: 0.1, reward.crash_penalty: 10.0,
                reward.off_pad_penalty: 10.0, reward.time_penalty: 0.02,
                # The weights of the last part of the PPO-only sensors attempt
                # (results/models/HISTORY.md), kept for the fine-tune. PPO-state part 2
                # flew at the pad below 1 m and into the rover's side: with a 45-degree
                # cone capped at 2 m, "closer" means over the roof first.
                reward.approach_cone_slope: 1.0, reward.approach_cone_cap_m: 2.0,
                # The PPO-only sensors agent took off and reached the pad but its setpoints
                # jumped with the sensor noise (+-0.5 of the range within a second) and
                # it crashed there: ten times the smoothness weight. And the accuracy
                # bonus at a 20 cm scale (the default 5 cm pays < 1 of 50 at 20 cm).
                reward.smoothness_weight: 0.05, reward.accuracy_scale_m: 0.2}
    # 30 s per episode for the airborne stages: the reference lands in ~20 s from the
    # ground, 5-10 s from the air; hovering beyond that teaches nothing.
    max_episode_steps: 600
  # Ground starts against the straight drive, around the reference scenario (seed_straight:
  # 0.5 m/s, start (5, 5) m +- 0.5 m, heading 0 +- 0.2 rad) at 0.25-0.75 m/s, from a
  # 1.5 m disc, heading +- 0.6 rad: where the teacher is good (it lands 96 % of
  # seed_straight, 45 % of its part 3's wider 0.25-1.25 m/s, any-heading family).
  curriculum:
    - start_timesteps: 0
      scenario: seed_straight
      overrides: {rover.speed_mps: 0.5, rover.speed_jitter_mps: 0.25,
                  rover.start_position_jitter_m: 1.5, rover.start_yaw_jitter_rad: 0.6}
      max_episode_steps: 800
  eval_scenario: seed_straight
  # EvalCallback: every 50 k steps, 20 seeded episodes (the same ones each time, never
  # the protocol's) of eval_scenario; the best mean return is kept in best/.
  eval_freq: 50000
  n_eval_episodes: 20
  checkpoint_freq: 250000
