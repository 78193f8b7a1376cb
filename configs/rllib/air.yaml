description: >
  RLlib PPO on privileged state observations, the first curriculum stage of the PPO-state
  example (configs/examples/ppo_state.yaml): landing on a stopped rover's pad from
  1.0-2.5 m above it, at most 0.5 m off. The env, reward weights and PPO settings are that
  file's, translated to RLlib's names, so the two backends train the same task side by
  side (benchmarks/rllib_vs_sb3.py); only the rewards are left unnormalised (see normalize).
# 1 M env steps = 14 h of simulated flight.
n_timesteps: 1000000
env_kwargs:
  obs_mode: state
  scenario: airborne_random
  tag_source: geometric
  action_scale: normalized
  # The learning reward weights of the SB3 example (why: there): progress x5, a crash
  # costs 10, a small time penalty, so hovering forever does not pay.
  overrides: {reward.progress_weight: 5.0, reward.smoothness_weight: 0.005,
              reward.tracking_weight: 0.1, reward.crash_penalty: 10.0,
              reward.off_pad_penalty: 10.0, reward.time_penalty: 0.02,
              task.airborne_height_m: [1.0, 2.5], task.airborne_offset_m: 0.5,
              rover.speed_mps: 0.0, rover.speed_jitter_mps: 0.0}
  # 15 s per episode: a descent from 2.5 m takes about 3 s.
  max_episode_steps: 300
resources:
  # One sampling process with 2 envs beside the learner (this process): 2 cores.
  num_env_runners: 1
  num_envs_per_env_runner: 2
  num_cpus_per_env_runner: 1
  num_cpus: 2
ppo:
  # SB3's n_steps 1024 x 2 envs per rollout, 10 epochs of 256-sample minibatches.
  train_batch_size: 2048
  minibatch_size: 256
  num_epochs: 10
  lr: 3.0e-4
  gamma: 0.995
  lambda: 0.95
  clip_param: 0.2
  # SB3 does not clip the value loss; RLlib's default (10) would cut its gradient while
  # the critic is still learning the returns (a landing pays 50-100).
  vf_clip_param: .inf
  vf_loss_coeff: 0.5
  entropy_coeff: 0.001
  grad_clip: 0.5
  # SB3's PPO has no KL penalty, only the clipped objective.
  use_kl_loss: false
model:
  fcnet_hiddens: [128, 128]
  fcnet_activation: tanh
  vf_share_layers: false
  # SB3's log_std_init -2.3: std 0.1 of the normalised action range; a larger std crashes
  # every touchdown by exploration noise alone.
  initial_log_std: -2.3
  # SB3's ortho_init: orthogonal weights, the action mean's layer at gain 0.01, so the
  # untrained policy hovers instead of pushing in a random direction.
  ortho_init: true
normalize:
  observations: true
  # Raw rewards. Gymnasium's NormalizeReward (one running return statistic per env) slowed
  # learning here: 30 % training success at 150 k steps with it, 90 % without.
  rewards: false
  clip_obs: 10.0
checkpoint_freq: 250000
