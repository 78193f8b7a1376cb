"""PPO with stable-baselines3 directly on the env, then the benchmark's protocol for the
score. The policy reads the frame-invariant learner observation (``LearnerObservation``:
everything relative to the drone in its heading frame) and acts in the same frame.

    python -m baselines.examples.train_sb3 [--timesteps 100000] [--episodes 5]

A few thousand steps only show the plumbing; a policy that lands takes far more (the
shipped agents are trained by imitation, `uav-land reproduce ppo_sensors`).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
from stable_baselines3 import PPO

import uav_land_env  # noqa: F401  (registers MovingPadLanding-v0)
from baselines.evaluate import evaluate, summarize
from uav_land_env.wrappers import LearnerFeatures


class Agent:
    """The trained model as a protocol policy: learner features in, ENU setpoints out."""

    obs_mode = "sensors"

    def __init__(self, model: PPO, control_dt_s: float) -> None:
        self.model = model
        self.features = LearnerFeatures("sensors", control_dt_s)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if episode_start is not None and bool(episode_start):
            self.features.reset()
        learner = self.features(observation)
        action, _ = self.model.predict(learner, deterministic=deterministic)
        return self.features.to_world(action), None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args(argv)
    env = uav_land_env.wrappers.LearnerObservation(gym.make(
        "MovingPadLanding-v0", scenario="seed_straight", obs_mode="sensors"))
    model = PPO("MultiInputPolicy", env, n_steps=1024, batch_size=256, seed=0, verbose=0)
    model.learn(args.timesteps)
    control_dt_s = env.unwrapped.config.sim.control_dt_s
    env.close()
    records = evaluate("my_ppo", "seed_straight", episodes=args.episodes,
                       policy_object=Agent(model, control_dt_s), progress=False)
    summary = summarize(records)
    print(f"after {args.timesteps} steps: success {100 * summary['success_rate']:.0f} %, "
          f"outcomes {summary['outcomes']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
