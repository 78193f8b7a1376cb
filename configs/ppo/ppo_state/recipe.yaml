# uav-land reproduce ppo_state (uav-land reproduce ppo_state --dry-run prints the commands).
# Each part starts from the previous part's output model and its VecNormalize statistics;
# what each part reached: results/models/ppo_state/README.md.
description: >
  PPO on privileged state observations (an upper bound for the sensor-based agents), four
  PPO parts: landing from the air, ground starts, the PX4-like take-off with an approach
  cone, then an accuracy bonus.
model_dir: results/models/ppo_state
parts:
  # From scratch. The shipped run was stopped at 1 M of air.yaml's 2 M steps and part 2
  # continued from that point; `timesteps` ends the part there.
  - {name: air, kind: train, config: air.yaml, timesteps: 1000000, n_envs: 2}
  - {name: ground, kind: train, config: ground.yaml, n_envs: 2}
  # Its checkpoints swing (the final model landed 50 % of 20 evaluation episodes, the
  # callback's best 90 %): hand on the evaluation callback's best.
  - {name: takeoff, kind: train, config: takeoff.yaml, n_envs: 2, output: best}
  - {name: precision, kind: train, config: precision.yaml, n_envs: 2, output: best}
