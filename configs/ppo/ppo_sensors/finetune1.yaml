# ppo_sensors, PPO fine-tune 1 (recipe.yaml, part 2 of 3): PPO from the distilled student
# (student.yaml) on the student's own settings: its 0.6 M-step budget, learning rate 1e-4
# (fine corrections of a policy that already lands), action std reset to 0.1
# (init_log_std -2.3: distillation fits only the mean) and evaluation callback.
MovingPadLanding-v0:
  base: student.yaml
