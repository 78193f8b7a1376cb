# PPO on privileged state observations (an upper bound for the sensor-based baselines).
# RL Zoo layout: the top-level key is the env id; keys beyond RL Zoo's (curriculum, eval_*,
# checkpoint_freq) are this benchmark's. Train:
#   uav-land train --config configs/ppo/ppo_state.yaml --out runs/ppo_state
# Validated by baselines.train.load_hyperparameters (unknown keys fail, with a suggestion).
MovingPadLanding-v0:
  # 5 M steps = 69 h of simulated flight; at ~1.3 k steps/s on 2 cores about 1 h, scaling
  # with cores (n_envs: auto). The state policy needs no memory, so this is its budget.
  n_timesteps: !!float 5e6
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
  # Separate 128x128 tanh actor and critic. log_std_init -1 (std 0.37 of the normalised
  # range = 4.4 m/s horizontally): the default std 1 (12 m/s) makes early episodes fly
  # off at full speed, and the autopilot clips such noise anyway.
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.Tanh,
    log_std_init=-1.0, ortho_init=True)"
  env_kwargs:
    obs_mode: state
    scenario: airborne_random
    tag_source: geometric  # only the reward's "tag in view" term reads it in state mode
    action_scale: normalized  # Box(-1, 1) scaled by the autopilot limits
    overrides: {}
    # 30 s per episode for the airborne stages: the reference lands in ~20 s from the
    # ground, 5-10 s from the air; hovering beyond that teaches nothing.
    max_episode_steps: 600
  # Curriculum: each stage starts at its start_timesteps (checked at rollout ends) and
  # runs until the next; stages past the total budget are skipped. Observation and
  # action spaces stay the same, so one policy and one VecNormalize span all stages.
  curriculum:
    # 1. Start in the air within 3 m of the pad, moving with the rover: learn to track
    #    and touch down (the scenario made for this).
    - start_timesteps: 0
      scenario: airborne_random
    # 2. Farther and higher: learn to catch up (offsets up to 10 m, heights up to 10 m).
    - start_timesteps: 1500000
      scenario: airborne_random
      overrides: {task.airborne_offset_m: 10.0, task.airborne_height_m: [2.0, 10.0]}
      max_episode_steps: 900
    # 3. The evaluation setting: disarmed on the ground at home, every trajectory kind.
    #    60 s episodes (the reference needs ~20 s; the registered limit is 120 s).
    - start_timesteps: 3000000
      scenario: random
      max_episode_steps: 1200
  # EvalCallback: every 50 k steps, 10 seeded episodes (the same ones each time) of the
  # last stage's setting; the best mean return is kept in best/ with its statistics.
  eval_freq: 50000
  n_eval_episodes: 10
  checkpoint_freq: 500000
