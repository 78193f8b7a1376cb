# ppo_state, part 4 of 4 (recipe.yaml): from part 3's best model (takeoff.yaml) on the same
# ground starts, paying for precision. Everything but the budget, the accuracy bonus's
# scale, the learning rate and the evaluation callback is part 3's.
MovingPadLanding-v0:
  base: takeoff.yaml
  # 0.6 M more steps from part 3's model.
  n_timesteps: !!float 6e5
  # Part 3's action std is kept (no reset).
  init_log_std: null
  # A third of part 3's: fine corrections of a policy that already lands.
  learning_rate: !!float 1e-4
  env_kwargs:
    # Part 3 landed 75 % of seed_straight, all ~24 cm off centre (overshooting
    # forward-left) and its misses just beyond the pad's side: with the default 5 cm scale
    # the accuracy bonus is worth < 1 at 20 cm. 20 cm: 18 of 50 there, 39 at 5 cm.
    overrides: {reward.accuracy_scale_m: 0.2}
  # EvalCallback: every 50 k steps, 20 seeded episodes (never the protocol's) of
  # eval_scenario. More and more often than part 3's 10 per 100 k: its checkpoints swung
  # between 50 % and 90 % landed.
  eval_freq: 50000
  n_eval_episodes: 20
