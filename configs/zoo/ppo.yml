# PPO on MovingPadLanding-v0 for RL Baselines3 Zoo, read by the zoo as it is:
#   python -m rl_zoo3.train --algo ppo --env MovingPadLanding-v0 \
#       --gym-packages uav_land_env -conf configs/zoo/ppo.yml
# The env is the registered default (sensors observation, seed_straight, physical
# setpoints), so the zoo's training and evaluation envs are the same env; the wrapper gives
# the policy the frame-invariant learner observation and turns its heading-frame actions
# into the env's ENU setpoints. `uav-land train --config configs/zoo/ppo.yml` reads the
# same file. A starting point, not a tuned recipe: the shipped agents are
# configs/ppo/<agent>/.
MovingPadLanding-v0:
  n_envs: 2
  n_timesteps: !!float 2e6
  policy: MultiInputPolicy
  env_wrapper: uav_land_env.wrappers.LearnerObservation
  normalize: true
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.Tanh, log_std_init=-1.0)"
