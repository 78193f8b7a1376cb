"""``uav-land``: the benchmark's command line.

Subcommands:
  scenarios   list the shipped scenarios with their descriptions
  smoke       fly a few short episodes with a simple scripted climb-and-chase and print
              what happened (a check that the installation works)
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _cmd_scenarios(_: argparse.Namespace) -> int:
    from uav_land_env import available_scenarios, load_config

    for name in available_scenarios():
        description = " ".join(load_config(name).description.split())
        print(f"{name:18s} {description}")
    return 0


def _cmd_smoke(args: argparse.Namespace) -> int:
    import gymnasium as gym
    import numpy as np

    import uav_land_env  # noqa: F401

    try:
        env = gym.make("MovingPadLanding-v0", scenario=args.scenario, obs_mode="state")
    except ValueError as error:
        print(f"uav-land smoke: error: {error}", file=sys.stderr)
        return 2
    steps = 0
    start = time.perf_counter()
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + episode)
        info: dict = {}
        for _ in range(args.max_steps):
            # Climb to 4 m, then follow the rover with privileged state (no perception).
            height = obs["drone_position_m"][2]
            chase = obs["rover_velocity_mps"][:2] + 0.8 * obs["relative_position_m"][:2]
            action = np.array([*chase, np.clip(4.0 - height, -1.0, 2.0), 0.0], np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            if terminated or truncated:
                break
        distance = float(np.linalg.norm(obs["relative_position_m"][:2]))
        print(f"episode {episode}: t = {info['time_s']:.1f} s, mode {info['mode']}, "
              f"height {obs['drone_position_m'][2]:.2f} m, {distance:.2f} m from the pad, "
              f"outcome {info.get('outcome', 'running')}")
    elapsed = time.perf_counter() - start
    env.close()
    print(f"{steps} steps in {elapsed:.2f} s: {steps / elapsed:,.0f} steps/s "
          f"({steps / elapsed / 20:.0f}x real time)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uav-land",
        description="Vision-based quadrotor landing on a moving ground vehicle: benchmark CLI.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p_scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    p_scen.set_defaults(func=_cmd_scenarios)
    p_smoke = sub.add_parser("smoke", help="fly short scripted episodes to check the install")
    p_smoke.add_argument("--scenario", default="seed_straight",
                         help="scenario name or YAML path (default: seed_straight)")
    p_smoke.add_argument("--episodes", type=_positive_int, default=2,
                         help="number of episodes (default: 2)")
    p_smoke.add_argument("--max-steps", type=_positive_int, default=400,
                         help="steps per episode at 20 Hz (default: 400 = 20 s)")
    p_smoke.add_argument("--seed", type=int, default=0, help="first episode seed (default: 0)")
    p_smoke.set_defaults(func=_cmd_smoke)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``uav-land`` console script."""
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
