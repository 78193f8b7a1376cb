"""Your own policy through the benchmark's evaluation protocol: anything with SB3's
``predict(obs, state, episode_start, deterministic)`` and an ``obs_mode``.

The example flies a naive pursuit from the truth (``obs_mode="state"``): climb, chase the
pad, descend when above it. It lands slow pads and shows how to read the protocol's
summary (success rate with its Wilson interval, touchdown errors, outcomes).

    python -m baselines.examples.evaluate_own_policy [--episodes 3]
"""

from __future__ import annotations

import argparse

import numpy as np

from baselines.evaluate import evaluate, summarize


class NaivePursuit:
    """Chase the pad's truth position, feed its velocity forward, descend over it."""

    obs_mode = "state"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        offset = np.asarray(observation["relative_position_m"], dtype=float)  # pad - drone
        pad_velocity = np.asarray(observation["rover_velocity_mps"], dtype=float)
        horizontal = pad_velocity[:2] + 1.0 * offset[:2]
        distance = float(np.hypot(*offset[:2]))
        climb = 1.0 if distance > 1.0 and offset[2] > -3.0 else -0.4
        action = np.array([*horizontal, climb, 0.0], dtype=np.float32)
        return np.clip(action, -3.0, 3.0), None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--scenario", default="seed_straight")
    args = parser.parse_args(argv)
    records = evaluate("naive_pursuit", args.scenario, episodes=args.episodes,
                       policy_object=NaivePursuit(), progress=False)
    summary = summarize(records)
    low, high = summary["success_rate_wilson95"]
    print(f"{args.scenario}: success {100 * summary['success_rate']:.0f} % "
          f"[{100 * low:.0f}, {100 * high:.0f}], outcomes {summary['outcomes']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
