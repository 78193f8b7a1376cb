# An example PPO hyperparameter file (not a shipped recipe): PPO on privileged state
# observations from scratch, landing from the air, then from the ground. It was part 1 of
# the earlier four-part PPO-state agent (results/models/HISTORY.md), and it is the state
# workload of benchmarks/ppo_throughput.py. A file of your own can inherit it with
# `base: ppo_state.yaml` and list only what it changes.
# RL Zoo layout: the top-level key is the env id; the keys beyond RL Zoo's (vec_env,
# curriculum, eval_*, checkpoint_freq, init_log_std, base) are this benchmark's
# (baselines/ppo_config.py). Train:
#   uav-land train --config configs/examples/ppo_state.yaml --out runs/ppo_state
MovingPadLanding-v0:
  # 2 M steps = 28 h of simulated flight, about 40 min at ~900 steps/s on 2 cores.
  n_timesteps: !!float 2e6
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
  learning_rate: !!float 3e-4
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
                reward.off_pad_penalty: 10.0, reward.time_penalty: 0.02}
    # 30 s per episode for the airborne stages: the reference lands in ~20 s from the
    # ground, 5-10 s from the air; hovering beyond that teaches nothing.
    max_episode_steps: 600
  # Curriculum: each stage starts at its start_timesteps (checked at rollout ends) and
  # runs until the next; stages past the total budget are skipped. Observation and
  # action spaces stay the same, so one policy and one VecNormalize span all stages.
  # The rover speeds up stage by stage: the untrained policy's zero action means "stand
  # still", so over a moving rover it loses the pad before it learns anything.
  curriculum:
    # 1. Just above a stopped rover's pad (0.6-2 m): learn to descend and touch down.
    - start_timesteps: 0
      scenario: airborne_random
      overrides: {task.airborne_height_m: [1.0, 2.5], task.airborne_offset_m: 0.5,
                  rover.speed_mps: 0.0, rover.speed_jitter_mps: 0.0}
      max_episode_steps: 300
    # 2. Above a slow rover (0-1 m/s): learn to match its velocity.
    - start_timesteps: 150000
      scenario: airborne_random
      overrides: {task.airborne_height_m: [1.0, 3.0], task.airborne_offset_m: 1.0,
                  rover.speed_mps: 0.5, rover.speed_jitter_mps: 0.5}
      max_episode_steps: 300
    # 3. Higher, farther, every trajectory kind at 0.5-3.5 m/s (the scenario's defaults).
    - start_timesteps: 400000
      scenario: airborne_random
      max_episode_steps: 600
    # 4. The evaluation setting from the ground at home, first with slow rovers ...
    - start_timesteps: 900000
      scenario: random
      overrides: {rover.speed_mps: 1.0, rover.speed_jitter_mps: 0.5}
      max_episode_steps: 1200
    # 5. ... then every trajectory kind at 0.5-3.5 m/s (60 s episodes; the reference
    #    lands in ~20 s; the registered limit is 120 s).
    - start_timesteps: 1400000
      scenario: random
      max_episode_steps: 1200
  # EvalCallback: every 100 k steps, 10 seeded episodes (the same ones each time) of the
  # last stage's setting; the best mean return is kept in best/ with its statistics.
  eval_freq: 100000
  n_eval_episodes: 10
  checkpoint_freq: 500000
