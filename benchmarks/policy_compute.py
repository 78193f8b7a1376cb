"""Compute per step of the whole reference policy (estimators + tree + MPC + guidance).

Flies seeded ``seed_straight`` and ``circle`` episodes with the reference policy and times
every ``predict`` call, next to the MPC solve inside it (from the policy's telemetry).

Run:  python benchmarks/policy_compute.py [--episodes 5] [--out DIR]
Writes results/benchmarks/policy_compute.{json,md} (or DIR's).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

sys.path.insert(0, os.path.dirname(__file__))
from _common import (  # noqa: E402
    add_out_argument,
    machine_facts,
    markdown_table,
    pin_to_one_core,
    write_results,
)

import uav_land_env  # noqa: E402,F401
from controllers import ReferencePolicy  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5, help="episodes per scenario")
    add_out_argument(parser)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be positive")
    core = pin_to_one_core()
    results, rows = {}, []
    for scenario in ("seed_straight", "circle"):
        env = gym.make("MovingPadLanding-v0", scenario=scenario)
        policy = ReferencePolicy.for_env(env)
        total_ms, mpc_ms, env_ms = [], [], []
        for seed in tqdm(range(args.episodes), desc=scenario):
            obs, _ = env.reset(seed=seed)
            start_flag = True
            while True:
                t0 = time.perf_counter()
                action, _ = policy.predict(obs, episode_start=start_flag)
                t1 = time.perf_counter()
                obs, _, terminated, truncated, _ = env.step(action)
                env_ms.append(1000 * (time.perf_counter() - t1))
                total_ms.append(1000 * (t1 - t0))
                solve = policy.pilots[0].telemetry["mpc_solve_time_s"]
                if solve is not None:
                    mpc_ms.append(1000 * solve)
                start_flag = False
                if terminated or truncated:
                    break
        env.close()
        stats = {
            "policy_step_ms_median": float(np.median(total_ms)),
            "policy_step_ms_p99": float(np.percentile(total_ms, 99)),
            "mpc_solve_ms_median": float(np.median(mpc_ms)),
            "mpc_solve_ms_p99": float(np.percentile(mpc_ms, 99)),
            "env_step_ms_median": float(np.median(env_ms)),
            "steps": len(total_ms),
            "mpc_steps": len(mpc_ms),
        }
        results[scenario] = stats
        rows.append([scenario, stats["steps"], f"{stats['policy_step_ms_median']:.2f}",
                     f"{stats['policy_step_ms_p99']:.2f}", f"{stats['mpc_solve_ms_median']:.3f}",
                     f"{stats['mpc_solve_ms_p99']:.3f}", f"{stats['env_step_ms_median']:.2f}"])
    table = (
        "# Reference policy compute per step (one core)\n\n"
        + markdown_table(["scenario", "steps", "policy median (ms)", "policy p99 (ms)",
                          "MPC solve median (ms)", "MPC solve p99 (ms)",
                          "env step median (ms)"], rows)
        + f"\n`python benchmarks/policy_compute.py --episodes {args.episodes}`: the policy "
        "includes the rover EKF (filterpy), the tag filter, the py_trees tick, the OSQP MPC "
        "and the guidance; the 50 ms control period is the budget.\n"
    )
    payload = {"benchmark": "policy_compute", "episodes": args.episodes, "pinned_core": core,
               "machine": machine_facts(), "results": results}
    write_results("policy_compute", payload, table, args.out)
    print(table)


if __name__ == "__main__":
    main()
