# PPO on sensor observations, part 2 of 2: from the model of part 1 (ppo_sensors.yaml,
# its 1 M-step checkpoint) to ground starts. Train:
#   uav-land train --config configs/ppo/ppo_sensors_ground.yaml \
#     --init-model runs/ppo_sensors/checkpoints/ppo_1000000_steps.zip --out runs/ppo_sensors_ground
# Everything but the budget and the curriculum is part 1's.
MovingPadLanding-v0:
  # Part 2 of the PPO-sensors recipe: 1 M more steps from part 1's model (2 M in all).
  n_timesteps: !!float 1e6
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
                reward.off_pad_penalty: 10.0, reward.time_penalty: 0.02}
    # 30 s per episode for the airborne stages: the reference lands in ~20 s from the
    # ground, 5-10 s from the air; hovering beyond that teaches nothing.
    max_episode_steps: 600
  # Curriculum of part 2. Part 1 (ppo_sensors.yaml) learnt to land from the air; from the
  # ground it tipped over: full horizontal commands while still sitting on its feet. So:
  # 1. start low (1-2 m) and at rest, up to 10 m from a 0.5-1.5 m/s rover: learn to
  #    approach from low down without matching the rover's velocity first;
  # 2. the evaluation's ground start with slow rovers, then every trajectory kind.
  curriculum:
    - start_timesteps: 0
      scenario: airborne_random
      overrides: {task.airborne_height_m: [1.0, 2.0], task.airborne_offset_m: 10.0,
                  task.airborne_match_rover_velocity: false, rover.speed_mps: 1.0,
                  rover.speed_jitter_mps: 0.5}
      max_episode_steps: 600
    - start_timesteps: 300000
      scenario: random
      overrides: {rover.speed_mps: 1.0, rover.speed_jitter_mps: 0.5}
      max_episode_steps: 1200
    - start_timesteps: 800000
      scenario: random
      max_episode_steps: 1200
  # EvalCallback: every 100 k steps, 10 seeded episodes (the same ones each time) of the
  # last stage's setting; the best mean return is kept in best/ with its statistics.
  eval_freq: 100000
  n_eval_episodes: 10
  checkpoint_freq: 250000
