"""A scenario of your own, given as a mapping (a YAML file path works the same way), flown
by the reference policy for one seeded episode.

    python -m baselines.examples.custom_scenario [--seed 0]
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import uav_land_env  # noqa: F401  (registers MovingPadLanding-v0)
from controllers import ReferencePolicy

#: Every key a scenario leaves out keeps its default (configs/REFERENCE.md lists them all).
MY_SCENARIO = {
    "description": "A 6 m circle at 1.5 m/s in a 3 m/s crosswind.",
    "rover": {"trajectory": "circle", "speed_mps": 1.5, "circle_radius_m": 6.0,
              "start_position_m": [5.0, 5.0]},
    "wind": {"mean_speed_mps": 3.0, "direction_rad": 1.57},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    env = gym.make("MovingPadLanding-v0", scenario=MY_SCENARIO)
    policy = ReferencePolicy.for_env(env)
    obs, info = env.reset(seed=args.seed)
    start, steps = True, 0
    while True:
        action, _ = policy.predict(obs, episode_start=start)
        start = False
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        if terminated or truncated:
            break
    env.close()
    error = info.get("touchdown_error_m")
    print(f"{info.get('outcome') or 'timeout'} after {steps} steps"
          + (f", touchdown error {100 * error:.1f} cm" if error is not None else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
