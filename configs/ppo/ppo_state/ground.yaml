# ppo_state, part 2 of 4 (recipe.yaml): from part 1's model (air.yaml) to ground starts.
# Everything but the budget, the checkpoint interval and the curriculum is part 1's.
MovingPadLanding-v0:
  base: air.yaml
  # 1 M more steps from part 1's model (2 M in all).
  n_timesteps: !!float 1e6
  # Part 1 learnt to land from the air; from the ground it tipped over: full horizontal
  # commands while still sitting on its feet. So:
  # 1. start low (1-2 m) and at rest, up to 10 m from a 0.5-1.5 m/s rover: learn to
  #    approach from low down without matching the rover's velocity first;
  # 2. the evaluation's ground start with slow rovers, then every trajectory kind.
  curriculum:
    - start_timesteps: 0
      scenario: airborne_random
      overrides: {task.airborne_height_m: [1.0, 2.0], task.airborne_offset_m: 10.0,
                  task.airborne_match_rover_velocity: false, rover.speed_mps: 1.0,
                  rover.speed_jitter_mps: 0.5}
      max_episode_steps: 600
    - start_timesteps: 300000
      scenario: random
      overrides: {rover.speed_mps: 1.0, rover.speed_jitter_mps: 0.5}
      max_episode_steps: 1200
    - start_timesteps: 800000
      scenario: random
      max_episode_steps: 1200
  checkpoint_freq: 250000
