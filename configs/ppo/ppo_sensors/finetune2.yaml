# ppo_sensors, PPO fine-tune 2 (recipe.yaml, part 3 of 3): 1.4 M more steps from fine-tune
# 1's best model (finetune1.yaml), so the student has 2 M steps of PPO on sensor
# observations. Everything but the budget and the kept action std is fine-tune 1's.
MovingPadLanding-v0:
  base: finetune1.yaml
  # 0.6 M + 1.4 M = 2 M steps of PPO.
  n_timesteps: !!float 1.4e6
  # Fine-tune 1's action std is kept (no reset).
  init_log_std: null
