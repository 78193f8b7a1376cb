# uav-land reproduce ppo_sensors (uav-land reproduce ppo_sensors --dry-run prints the
# commands). Each PPO part starts from the previous part's output model and its
# VecNormalize statistics; what each part reached: results/models/ppo_sensors/README.md.
description: >
  PPO on sensor observations: a student distilled by DAgger from the shipped PPO-state
  agent, then two PPO fine-tunes.
model_dir: results/models/ppo_sensors
parts:
  # DAgger: 12 iterations of 60 episodes; the labels are the teacher's actions from the
  # privileged state observation.
  - {name: student, kind: distill, config: student.yaml, teacher: results/models/ppo_state,
     iterations: 12, episodes: 60}
  - {name: finetune1, kind: train, config: finetune1.yaml, n_envs: 2, output: best}
  - {name: finetune2, kind: train, config: finetune2.yaml, n_envs: 2, output: best}
