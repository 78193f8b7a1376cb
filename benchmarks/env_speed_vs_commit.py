"""Single-env speed against another checkout, side by side: alternating fresh processes.

Each round runs the same fixed, smooth setpoint sequence (``env_throughput.setpoint``) on
``random`` from airborne starts (sensors observations, geometric tags, resets included)
once with this checkout and once with ``--baseline`` (another checkout of the project,
e.g. ``git worktree add /tmp/base 63ad382``; it is put first on ``PYTHONPATH``), in fresh
processes, so machine noise hits both alike. Reports the medians and their ratio.

Run:  python benchmarks/env_speed_vs_commit.py --baseline /tmp/base [--rounds 5]
Writes results/benchmarks/env_speed_vs_commit.{json,md}.
"""

from __future__ import annotations

import argparse
import inspect
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(__file__))
from _common import (  # noqa: E402
    add_baseline_arguments,
    add_out_argument,
    alternating_rounds,
    git_commit,
    machine_facts,
    markdown_table,
    write_results,
)
from env_throughput import setpoint  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

# One process's measurement: warm up, then time `steps` env steps of the setpoint
# sequence; `setpoint` is env_throughput's own, its source put into the program so that
# the baseline flies exactly this checkout's sequence.
_PROGRAM = """
import math, sys, time
import numpy as np, gymnasium as gym
import uav_land_env
""" + inspect.getsource(setpoint) + """
steps = int(sys.argv[1])
env = gym.make("MovingPadLanding-v0", scenario="random", overrides={"task.start": "airborne"})
env.reset(seed=0)
for step in range(200):
    env.step(setpoint(step))
env.reset(seed=1)
start = time.perf_counter()
for step in range(steps):
    _, _, terminated, truncated, _ = env.step(setpoint(step))
    if terminated or truncated:
        env.reset()
print(steps / (time.perf_counter() - start))
"""


def _rate(tree: Path, steps: int) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _PROGRAM, str(steps)], env=env, cwd=tree,
                         capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_baseline_arguments(parser, rounds=5)
    parser.add_argument("--steps", type=int, default=2000, help="env steps per process")
    add_out_argument(parser)
    args = parser.parse_args()
    baseline = Path(args.baseline).resolve()
    if not (baseline / "uav_land_env" / "__init__.py").is_file():
        parser.error(f"--baseline {baseline} is not a checkout of this project "
                     "(no uav_land_env/__init__.py there)")
    if args.rounds < 1 or args.steps < 1:
        parser.error("--rounds and --steps must be positive")
    rates = alternating_rounds(args.rounds, lambda tree: _rate(tree, args.steps),
                               baseline, ROOT)
    this, base = statistics.median(rates["this"]), statistics.median(rates["baseline"])
    # Each round's pair ran back to back, so its ratio cancels the slow drifts of a shared
    # machine that the two medians keep.
    paired = [a / b for a, b in zip(rates["this"], rates["baseline"], strict=True)]
    ratio = statistics.median(paired)
    commits = {"this": git_commit(ROOT) or "unknown",
               "baseline": git_commit(baseline) or "unknown"}
    payload = {"benchmark": "env_speed_vs_commit", "steps_per_process": args.steps,
               "rounds": args.rounds, "commits": commits, "steps_per_s_all": rates,
               "steps_per_s_median": {"this": this, "baseline": base},
               "ratio_of_medians": this / base, "paired_ratios": paired,
               "paired_ratio_median": ratio, "machine": machine_facts()}
    spread = f"{min(paired):.2f}-{max(paired):.2f}"
    table = (
        "# Single-env speed against another commit\n\n"
        + markdown_table(["checkout", "commit", "env steps/s (median)",
                          "ratio, median of the rounds' pairs (range)"],
                         [["this", commits["this"], f"{this:,.0f}", f"{ratio:.2f}x ({spread})"],
                          ["baseline", commits["baseline"], f"{base:,.0f}", "1.00x"]])
        + f"\n`python benchmarks/env_speed_vs_commit.py --baseline <checkout of "
        f"{commits['baseline']}> --rounds {args.rounds} --steps {args.steps}`: {args.rounds} "
        "alternating rounds of fresh processes, `random` from airborne starts, sensors "
        "observations, resets included.\n"
    )
    json_path, md_path = write_results("env_speed_vs_commit", payload, table, args.out)
    print(table)
    print(f"wrote {json_path} and {md_path}")


if __name__ == "__main__":
    main()
