# ppo_state, part 3 of 4 (recipe.yaml): from part 2's model (ground.yaml) to ground starts
# with the PX4-like take-off (the autopilot ignores horizontal setpoints until 0.15 m up)
# and an approach cone. Everything but the budget, the exploration reset, the approach
# cone, the curriculum and the evaluation scenario is part 2's.
MovingPadLanding-v0:
  base: ground.yaml
  # 1 M more steps from part 2's model (3 M in all).
  n_timesteps: !!float 1e6
  # Part 2's policy had shrunk its action std to 0.04 (log -3.3): too little to find the
  # climb a ground start now needs. Back to part 1's initial 0.1.
  init_log_std: -2.3
  # 2 envs on 2 cores: in-process envs beat worker processes (no pipes).
  vec_env: dummy
  env_kwargs:
    # Merged into part 1's reward overrides. Part 2 flew at the pad below 1 m and into the
    # rover's side: with a 45-degree cone capped at 2 m, "closer" means over the roof first.
    overrides: {reward.approach_cone_slope: 1.0, reward.approach_cone_cap_m: 2.0}
  # Ground starts at home against the straight drive, widened around the reference
  # scenario (seed_straight: 0.5 m/s, start (5, 5) m +- 0.5 m, heading 0 +- 0.2 rad) to
  # 0.25-1.25 m/s, a 3 m start disc and any heading, so the policy learns the take-off,
  # the chase and the touchdown rather than one path. 40 s per episode: the reference
  # lands in ~18 s from the ground.
  curriculum:
    - start_timesteps: 0
      scenario: seed_straight
      overrides: {rover.speed_mps: 0.75, rover.speed_jitter_mps: 0.5,
                  rover.start_position_jitter_m: 3.0, rover.start_yaw_jitter_rad: 3.14159}
      max_episode_steps: 800
  # EvalCallback: every 100 k steps, 10 seeded episodes (the same ones each time) of
  # eval_scenario; the best mean return is kept in best/ with its statistics.
  eval_scenario: seed_straight
