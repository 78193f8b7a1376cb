"""PPO training throughput: environment steps per second of ``uav-land train``.

Trains the shipped PPO configurations for a fixed number of steps (checkpoints and the
evaluation callback off, so only rollouts and updates are timed) with 1, 2 and 4
environments, each in SubprocVecEnv worker processes, in one DummyVecEnv process and in the
native vector env (`vec_env: batched`, one process), and,
side by side in the same run, the bare environment's steps per second in this process
(random actions, one core): the ratio says how much of the machine PPO's rollout and
update leave to the simulation. Goal: at least 1,000 env steps/s with 2 environments.
Writes ``results/benchmarks/ppo_throughput.{json,md}``.

    python benchmarks/ppo_throughput.py                    # 40 k steps per setting
    python benchmarks/ppo_throughput.py --steps 10000 --n-envs 2
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.arguments import positive_int  # noqa: E402
from benchmarks._common import (  # noqa: E402
    add_out_argument,
    machine_facts,
    markdown_table,
    write_results,
)

CONFIGS = {"state": ROOT / "configs/examples/ppo_state.yaml",
           "sensors": ROOT / "configs/examples/ppo_sensors.yaml"}


def _timing_config(source: Path, folder: Path) -> Path:
    """The shipped file (its base: chain resolved) with checkpoints and evaluations off
    (they are not training)."""
    from baselines.ppo_config import read_hyperparameter_file

    data = read_hyperparameter_file(source)
    for hp in data.values():
        hp["eval_freq"] = 0
        hp["checkpoint_freq"] = 0
    path = folder / source.name
    path.write_text(yaml.safe_dump(data))
    return path


def _bare_env_steps_per_s(obs_mode: str, steps: int) -> float:
    import gymnasium as gym

    import uav_land_env  # noqa: F401

    env = gym.make("MovingPadLanding-v0", scenario="airborne_random", obs_mode=obs_mode,
                   action_scale="normalized", max_episode_steps=600)
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.1)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=positive_int, default=40_000,
                        help="PPO steps per setting (default: 40000)")
    parser.add_argument("--n-envs", type=positive_int, action="append",
                        help="environment counts (default: 1, 2, 4)")
    parser.add_argument("--obs-mode", choices=sorted(CONFIGS), action="append",
                        help="observation modes (default: state and sensors)")
    add_out_argument(parser)
    args = parser.parse_args(argv)
    from baselines.ppo_config import VEC_ENVS
    from baselines.train import train

    rows, records = [], []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for obs_mode in args.obs_mode or ["state", "sensors"]:
            config = _timing_config(CONFIGS[obs_mode], folder)
            bare = _bare_env_steps_per_s(obs_mode, 5_000)
            for n_envs, vec_env in [(n, v) for n in args.n_envs or [1, 2, 4]
                                    for v in (("dummy",) if n == 1 else VEC_ENVS)]:
                out = folder / f"{obs_mode}_{n_envs}_{vec_env}"
                train(config, timesteps=args.steps, n_envs=n_envs, out_dir=out,
                      progress=False, vec_env=vec_env)
                record = json.loads((out / "training.json").read_text())
                rate = record["steps_per_s"]
                records.append({"obs_mode": obs_mode, "n_envs": n_envs,
                                "vec_env": record["vec_env"], "steps": record["steps"],
                                "ppo_steps_per_s": rate, "bare_env_steps_per_s": bare})
                rows.append([obs_mode, n_envs, record["vec_env"], f"{record['steps']:,}",
                             f"{rate:,.0f}",
                             f"{bare:,.0f}", f"{rate / bare:.2f}"])
                print(rows[-1], flush=True)
    table = markdown_table(["observations", "envs", "vec env", "steps", "PPO env steps/s",
                            "bare env steps/s (1 core)", "ratio"], rows)
    command = "python benchmarks/ppo_throughput.py " + " ".join(argv or sys.argv[1:])
    facts = machine_facts()
    report = (f"# PPO training throughput\n\n`{command.strip()}` (commit {facts['commit']}, "
              f"{facts['cpu_count']} cores). Goal: >= 1,000 env steps/s with 2 envs.\n\n"
              + table)
    write_results("ppo_throughput", {"command": command.strip(), "machine": facts,
                                     "runs": records}, report, args.out)
    print(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
