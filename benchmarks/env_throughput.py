"""Environment throughput: steps per second and real-time factor, one process, one core.

Measures ``MovingPadLanding-v0`` with ``state`` and ``sensors`` (geometric tags)
observations, side by side: the modes are interleaved in rounds so that machine noise
hits both alike, and the median over rounds is reported. Each round flies a fixed,
smooth setpoint sequence (chase the rover, descend, wander) from airborne starts plus the
reference ground start, resetting on termination (reset cost included).

Run:  python benchmarks/env_throughput.py [--steps 3000] [--rounds 5]
Writes results/benchmarks/env_throughput.{json,md}.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from _common import (  # noqa: E402
    add_out_argument,
    machine_facts,
    markdown_table,
    pin_to_one_core,
    write_results,
)

import uav_land_env  # noqa: E402,F401

GOAL_RTF = 60.0
REFERENCE_RTF = 19.0  # best PyBullet drone env measured on this machine (issue 2)


def setpoint(step: int) -> np.ndarray:
    """A smooth, deterministic setpoint sequence exercising every axis."""
    t = step * 0.05
    return np.array(
        [1.5 * math.sin(0.3 * t), 1.5 * math.cos(0.2 * t), 0.8 * math.sin(0.5 * t),
         0.3 * math.sin(0.1 * t)], dtype=np.float32
    )


def run_round(env: gym.Env, steps: int, seed: int) -> float:
    env.reset(seed=seed)
    start = time.perf_counter()
    for step in range(steps):
        _, _, terminated, truncated, _ = env.step(setpoint(step))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="env steps per round")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds per mode")
    add_out_argument(parser)
    args = parser.parse_args()
    if args.steps < 1 or args.rounds < 1:
        parser.error("--steps and --rounds must be positive")
    core = pin_to_one_core()
    configs = {
        "state": dict(obs_mode="state"),
        "sensors (geometric tags)": dict(obs_mode="sensors", tag_source="geometric"),
    }
    scenarios = [("random", {"task.start": "airborne"}), ("seed_straight", {})]
    envs = {
        (name, scenario): gym.make("MovingPadLanding-v0", scenario=scenario, overrides=ovr,
                                   **kwargs)
        for name, kwargs in configs.items() for scenario, ovr in scenarios
    }
    control_hz = next(iter(envs.values())).unwrapped.config.sim.control_hz
    for env in envs.values():  # warm-up: imports, caches
        run_round(env, 200, seed=0)
    rates: dict[str, list[float]] = {name: [] for name in configs}
    for round_index in tqdm(range(args.rounds), desc="rounds"):
        for (name, _), env in envs.items():
            rates[name].append(run_round(env, args.steps // 2, seed=round_index))
    for env in envs.values():
        env.close()

    results = {}
    rows = []
    for name, values in rates.items():
        median = statistics.median(values)
        rtf = median / control_hz
        results[name] = {
            "steps_per_s_median": median,
            "steps_per_s_all": values,
            "real_time_factor": rtf,
            "goal_real_time_factor": GOAL_RTF,
            "meets_goal": rtf >= GOAL_RTF,
        }
        rows.append([name, f"{median:,.0f}", f"{rtf:.0f}x", f"{rtf / REFERENCE_RTF:.1f}x",
                     "yes" if rtf >= GOAL_RTF else "no"])
    payload = {
        "benchmark": "env_throughput",
        "control_hz": control_hz,
        "physics_hz": 240,
        "steps_per_round": args.steps,
        "rounds": args.rounds,
        "pinned_core": core,
        "machine": machine_facts(),
        "results": results,
    }
    table = (
        "# Environment throughput (one process, one core)\n\n"
        + markdown_table(
            ["observations", "env steps/s (median)", "real-time factor",
             f"vs {REFERENCE_RTF:.0f}x PyBullet drone baseline", f"goal {GOAL_RTF:.0f}x met"],
            rows,
        )
        + f"\n`python benchmarks/env_throughput.py --steps {args.steps} --rounds {args.rounds}`"
        f"; {args.rounds} interleaved rounds, median; 240 Hz physics, {control_hz:g} Hz control,"
        " resets included.\n"
    )
    json_path, md_path = write_results("env_throughput", payload, table, args.out)
    print(table)
    print(f"wrote {json_path} and {md_path}")


if __name__ == "__main__":
    main()
