# uav-land reproduce ppo_state (--dry-run prints the command). What it reached:
# results/models/ppo_state/README.md.
description: >
  PPO-state: an SB3 PPO actor on the frame-invariant learner observation of the state
  observation (truth; uav_land_env.wrappers), trained by DAgger from the reference policy over a
  mixture that covers the whole standard suite (every trajectory kind, speeds to 10 m/s,
  the fast turns, starts all round home, wind and gusts, randomisation, every fault kind,
  low-battery aborts), with a curriculum advanced by the student's measured success and the
  checkpoint selected on the whole suite with training seeds.
model_dir: results/models/ppo_state
parts:
  # All 12 iterations of imitate.yaml; the shipped student is iteration 10's (the best of
  # the final selection stage's 5 candidates).
  - {name: imitate, kind: imitate, config: imitate.yaml}
