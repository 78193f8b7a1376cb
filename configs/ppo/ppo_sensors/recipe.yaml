# uav-land reproduce ppo_sensors (--dry-run prints the command). What it reached:
# results/models/ppo_sensors/README.md.
description: >
  PPO-sensors: an SB3 PPO actor on the frame-invariant learner observation of the sensors
  observation (uav_land_env.wrappers), trained by DAgger from the reference policy over a
  mixture that covers the whole standard suite (every trajectory kind, speeds to 10 m/s,
  the fast turns, starts all round home, wind and gusts, randomisation, every fault kind,
  low-battery aborts), with a curriculum advanced by the student's measured success and the
  checkpoint selected on the whole suite with training seeds. Its optional learner features:
  battery_reserve, home_near and pad_near (the battery guard, the home radius and the
  touchdown gate made resolvable) and last_command / command_average (its own recent
  commands; the previous one noised in the fit, dagger.input_noise).
model_dir: results/models/ppo_sensors
parts:
  # All 12 iterations of imitate.yaml; the shipped student is iteration 10's (the best on
  # the selection episodes).
  - {name: imitate, kind: imitate, config: imitate.yaml}
