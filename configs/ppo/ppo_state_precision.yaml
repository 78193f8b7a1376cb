# PPO on state observations, part 4 of 4: from part 3's model (ppo_state_takeoff.yaml,
# results/models/ppo_state_part3) on the same ground starts, paying for precision. Train:
#   uav-land train --config configs/ppo/ppo_state_precision.yaml \
#     --init-model results/models/ppo_state_part3/model.zip --out runs/ppo_state_precision
# Everything but the budget, the accuracy bonus's scale and the learning rate is part 3's.
MovingPadLanding-v0:
  # Part 4 of the PPO-state recipe: 0.6 M more steps from part 3's model (3.6 M in all).
  n_timesteps: !!float 6e5
  # 2 envs on 2 cores: in-process envs beat worker processes (no pipes).
  vec_env: dummy
  policy: MultiInputPolicy  # the observation is a Dict of float32 Boxes
  # One env process per core. The rollout is n_steps x n_envs steps, so it grows with the
  # machine; batch_size divides it for any n_envs.
  n_envs: auto
  # Observations mix metres (~0-50), m/s, rad/s and one-hot flags: normalise the
  # continuous ones. The one-hot mode and armed flag stay raw: they are constant in
  # OFFBOARD flight, so their running std is ~0 and a rare mode change would saturate.
  # The reward is normalised too: the success bonus (50-100) dwarfs the per-step terms
  # (~0.01-0.1), and unscaled returns make the value loss dominate PPO's update.
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    norm_obs_keys: [drone_position_m, drone_velocity_mps, drone_quaternion_xyzw,
                    drone_angular_velocity_radps, rover_position_m, rover_velocity_mps,
                    rover_yaw_rad, rover_yaw_rate_radps, relative_position_m,
                    relative_velocity_mps, battery_soc]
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
  # A third of part 3's: fine corrections of a policy that already lands.
  learning_rate: !!float 1e-4
  # A small entropy bonus keeps the action std from collapsing before the first
  # landings are found (they are rare early on); 0 is the MuJoCo default.
  ent_coef: 0.001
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
    obs_mode: state
    scenario: airborne_random
    tag_source: geometric  # only the reward's "tag in view" term reads it in state mode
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
                reward.approach_cone_slope: 1.0, reward.approach_cone_cap_m: 2.0,
                # Part 3 landed 75 % of seed_straight, all ~24 cm off centre (overshooting
                # forward-left) and its misses just beyond the pad's side: with the
                # default 5 cm scale the accuracy bonus is worth < 1 at 20 cm. 20 cm:
                # 18 of 50 there, 39 at 5 cm.
                reward.accuracy_scale_m: 0.2}
    # 30 s per episode for the airborne stages: the reference lands in ~20 s from the
    # ground, 5-10 s from the air; hovering beyond that teaches nothing.
    max_episode_steps: 600
  # Curriculum of part 3: ground starts at home against the straight drive, widened
  # around the reference scenario (seed_straight: 0.5 m/s, start (5, 5) m +- 0.5 m, heading
  # 0 +- 0.2 rad) to 0.25-1.25 m/s, a 3 m start disc and any heading, so the policy learns
  # the take-off, the chase and the touchdown rather than one path. 40 s per episode:
  # the reference lands in ~18 s from the ground.
  curriculum:
    - start_timesteps: 0
      scenario: seed_straight
      overrides: {rover.speed_mps: 0.75, rover.speed_jitter_mps: 0.5,
                  rover.start_position_jitter_m: 3.0, rover.start_yaw_jitter_rad: 3.14159}
      max_episode_steps: 800
  eval_scenario: seed_straight
  # EvalCallback: every 50 k steps, 20 seeded episodes (the same ones each time, never
  # the protocol's) of eval_scenario; the best mean return is kept in best/ with its
  # statistics. More and more often than part 3's 10 per 100 k: its checkpoints swung
  # between 50 % and 90 % landed.
  eval_freq: 50000
  n_eval_episodes: 20
  checkpoint_freq: 250000
