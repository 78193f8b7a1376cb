"""RLlib PPO against the SB3 trainer on the same task: env steps/s and success against steps.

The task is the first curriculum stage of the PPO-state example: landing on a stopped
rover's pad from 1.0-2.5 m above it (``configs/rllib/air.yaml``). Both backends train it
from scratch with the same env, reward weights and PPO settings (each normalises what its
recipe says: both the observations, SB3 also the rewards):

* **RLlib**: ``uav-land train --backend rllib --config configs/rllib/air.yaml`` (a local
  Ray with 2 CPUs: one env runner with 2 envs, the learner in the driver).
* **SB3**: ``configs/examples/ppo_state.yaml`` with its curriculum cut to the same stage and
  the same budget, 2 envs (``--sb3-vec-env``, default ``dummy``: both envs in the
  training process, the SB3 trainer's fastest setting on 2 cores).

They run one after the other in this process (never at the same time). Reported for each:
env steps, learning wall time and steps/s (the ratio RLlib / SB3 is the comparable figure);
the training success rate (the last 100 or more finished episodes, stochastic actions)
against env steps; the first step at which it reached 80 %; and a deterministic evaluation
of the final policy on ``--episodes`` seeded episodes of the task (seeds 0, 1, ...; the
training seeds start at 1,000,000).

Then ``--speed-rounds`` interleaved short runs of each trainer (``--speed-steps`` each, the
order alternating) give the steps/s ratio measured side by side.

Run:  python benchmarks/rllib_vs_sb3.py [--timesteps 1000000 --episodes 50]
Writes results/benchmarks/rllib_vs_sb3.{json,md,png}; the runs go to runs/rllib_vs_sb3/.
A backend whose run folder already holds a finished run (training.json) is not trained
again unless ``--retrain``: its figures are read back (the JSON says so).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks._common import (  # noqa: E402
    RESULTS_DIR,
    add_out_argument,
    machine_facts,
    markdown_table,
    write_results,
)

REPO = Path(__file__).resolve().parent.parent
RLLIB_RECIPE = REPO / "configs" / "rllib" / "air.yaml"
SB3_EXAMPLE = REPO / "configs" / "examples" / "ppo_state.yaml"
SUCCESS_GOAL = 0.8
WINDOW = 100
#: Env-step marks at which the success rates are tabled.
MARKS = (100_000, 200_000, 400_000, 600_000, 800_000, 1_000_000)


def sb3_recipe(rllib_config: dict[str, Any], timesteps: int, vec_env: str, path: Path) -> Path:
    """The SB3 example cut to the RLlib recipe's stage and budget (a file that inherits
    the example and lists only what it changes)."""
    import yaml

    stage = rllib_config["curriculum"][0]
    block = {"base": str(SB3_EXAMPLE), "n_timesteps": timesteps, "n_envs": 2,
             "vec_env": vec_env, "eval_freq": 0, "checkpoint_freq": 0,
             "curriculum": [{"start_timesteps": 0, "scenario": stage["scenario"],
                             "overrides": stage["overrides"],
                             "max_episode_steps": stage["max_episode_steps"]}]}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"MovingPadLanding-v0": block}, sort_keys=False))
    return path


def stage_scenario(rllib_config: dict[str, Any], path: Path) -> Path:
    """The stage as a scenario file (its task and rover overrides; the reward weights do
    not change the outcome), for the deterministic evaluation."""
    import yaml

    from uav_land_env.config import read_yaml_mapping, scenario_path

    stage = rllib_config["curriculum"][0]
    data = read_yaml_mapping(scenario_path(stage["scenario"]))
    for key, value in stage["overrides"].items():
        section, name = key.split(".", 1)
        if section in ("task", "rover"):
            data.setdefault(section, {})[name] = value
    data["name"] = "air_stage"
    data["description"] = "The first stage of the PPO-state example (benchmarks/rllib_vs_sb3.py)."
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def sb3_curve(run: Path) -> list[tuple[int, float]]:
    """(env steps, success of the last 100 episodes) at each finished episode."""
    from baselines.train import _read_monitor, _rolling_mean

    lengths, _, success = _read_monitor(run / "monitor" / "stage0.monitor.csv")
    steps = np.cumsum(lengths).astype(int)
    return [(int(step), float(rate))
            for step, rate in zip(steps, _rolling_mean(success, WINDOW), strict=True)]


def rllib_curve(run: Path) -> list[tuple[int, float]]:
    """(env steps, success of the last >= 100 episodes) at each training iteration."""
    from baselines.rllib_train import _window_success

    with (run / "progress.csv").open() as handle:
        rows = [{"env_steps": int(r["env_steps"]), "episodes": int(r["episodes"]),
                 "n_landed": int(r["n_landed"])} for r in csv.DictReader(handle)]
    return [(rows[i]["env_steps"], rate) for i in range(len(rows))
            if (rate := _window_success(rows[:i + 1], WINDOW)) is not None]


def thinned(curve: list[tuple[int, float]], points: int = 200) -> list[tuple[int, float]]:
    """At most about ``points`` evenly spaced points of a curve, its last one kept."""
    if len(curve) <= points:
        return curve
    step = len(curve) / points
    return [curve[int(i * step)] for i in range(points)] + [curve[-1]]


def at_mark(curve: list[tuple[int, float]], mark: int) -> float | None:
    """The rolling success at the last point at or before ``mark`` (None past the run)."""
    if not curve or curve[-1][0] < mark:
        return None
    before = [rate for step, rate in curve if step <= mark]
    return before[-1] if before else None


def evaluate_final(policy: str, scenario: Path, episodes: int, max_steps: int) -> dict[str, Any]:
    import gymnasium as gym

    from baselines.evaluate import learned_observation_mode, make_policy, run_episode

    env = gym.make("MovingPadLanding-v0", scenario=str(scenario), max_episode_steps=max_steps,
                   obs_mode=learned_observation_mode(policy))
    try:
        agent = make_policy(policy, env)
        records = [run_episode(env, agent, seed, policy, "air_stage") for seed in range(episodes)]
    finally:
        env.close()
    outcomes: dict[str, int] = {}
    for r in records:
        outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
    landed = [r.touchdown_error_m for r in records if r.success]
    return {"episodes": episodes, "landed": len(landed), "success_rate": len(landed) / episodes,
            "outcomes": outcomes,
            "median_touchdown_error_m": sorted(landed)[len(landed) // 2] if landed else None}


def speed_rounds(config: dict[str, Any], rounds: int, steps: int, vec_env: str,
                 folder: Path) -> dict[str, Any]:
    """Short runs of both trainers on the task, interleaved (the order alternates by
    round): env steps/s of each (learning only, start-up excluded) and the paired ratio."""
    import shutil

    from baselines.rllib_train import train_rllib
    from baselines.train import train

    recipe = sb3_recipe(config, steps, vec_env, folder / "sb3_speed.yaml")
    per_round = []
    for index in range(rounds):
        order = ("rllib", "sb3") if index % 2 == 0 else ("sb3", "rllib")
        result = {}
        for name in order:
            run = folder / f"speed_{name}"
            shutil.rmtree(run, ignore_errors=True)
            if name == "rllib":
                train_rllib(RLLIB_RECIPE, run, timesteps=steps, progress=False)
            else:
                train(recipe, out_dir=run, progress=False)
            result[name] = json.loads((run / "training.json").read_text())["steps_per_s"]
        per_round.append(result)
    ratios = sorted(r["rllib"] / r["sb3"] for r in per_round)
    return {"rounds": per_round, "steps_per_round": steps,
            "median_steps_per_s": {name: sorted(r[name] for r in per_round)[rounds // 2]
                                   for name in ("rllib", "sb3")},
            "paired_ratio_median": ratios[rounds // 2],
            "paired_ratio_range": [ratios[0], ratios[-1]]}


def plot(curves: dict[str, list[tuple[int, float]]], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7, 4), constrained_layout=True)
    FigureCanvasAgg(figure)
    axis = figure.subplots()
    for name, curve in curves.items():
        axis.plot([s for s, _ in curve], [100 * r for _, r in curve], label=name)
    axis.axhline(100 * SUCCESS_GOAL, color="grey", linestyle="--", linewidth=0.8,
                 label="80 % goal")
    axis.set_xlabel("env steps")
    axis.set_ylabel("training success, last 100 episodes (%)")
    axis.set_ylim(-2, 102)
    axis.grid(alpha=0.3)
    axis.legend(loc="best", fontsize="small")
    axis.set_title("PPO landing on a stopped pad from the air: RLlib and SB3")
    figure.savefig(path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timesteps", type=int, default=1_000_000)
    parser.add_argument("--episodes", type=int, default=50,
                        help="deterministic evaluation episodes of each final policy")
    parser.add_argument("--sb3-vec-env", choices=("dummy", "subprocess"), default="dummy")
    parser.add_argument("--runs", default="runs/rllib_vs_sb3", help="where the runs go")
    parser.add_argument("--retrain", action="store_true",
                        help="train again even where a finished run exists")
    parser.add_argument("--speed-rounds", type=int, default=3,
                        help="interleaved short runs of each trainer for the steps/s ratio "
                        "(0: none)")
    parser.add_argument("--speed-steps", type=int, default=20_000,
                        help="env steps of each short run")
    parser.add_argument("--note", default="",
                        help="what else ran on the machine (goes into the results)")
    add_out_argument(parser)
    args = parser.parse_args(argv)
    from baselines.rllib_config import load_rllib_config
    from baselines.rllib_train import train_rllib
    from baselines.train import train

    config = load_rllib_config(RLLIB_RECIPE)
    runs = Path(args.runs)
    runs.mkdir(parents=True, exist_ok=True)
    scenario = stage_scenario(config, runs / "air_stage.yaml")
    max_steps = config["curriculum"][0]["max_episode_steps"]
    backends: dict[str, dict[str, Any]] = {}
    curves: dict[str, list[tuple[int, float]]] = {}
    order = [("rllib", runs / "rllib"), ("sb3", runs / "sb3")]
    for name, run in order:
        reused = (run / "training.json").is_file() and not args.retrain
        start = time.perf_counter()
        if not reused:
            if name == "rllib":
                train_rllib(RLLIB_RECIPE, run, timesteps=args.timesteps)
            else:
                recipe = sb3_recipe(config, args.timesteps, args.sb3_vec_env,
                                    runs / "sb3_air.yaml")
                train(recipe, out_dir=run)
        record = json.loads((run / "training.json").read_text())
        curve = rllib_curve(run) if name == "rllib" else sb3_curve(run)
        policy = f"rllib:{run}" if name == "rllib" else f"ppo:{run / 'model.zip'}"
        curves[name] = curve
        reached = next((step for step, rate in curve if rate >= SUCCESS_GOAL), None)
        backends[name] = {
            "run": str(run), "reused_earlier_run": reused,
            "wall_time_s": None if reused else time.perf_counter() - start,
            "steps": record["steps"], "learn_time_s": record["learn_time_s"],
            "steps_per_s": record["steps_per_s"],
            "first_step_at_80_percent": reached,
            "success_at": {str(m): at_mark(curve, m) for m in MARKS},
            "final_training_success": curve[-1][1] if curve else None,
            "evaluation": evaluate_final(policy, scenario, args.episodes, max_steps),
            "curve": thinned(curve),
            "versions": record.get("versions"),
        }
    speed = (speed_rounds(config, args.speed_rounds, args.speed_steps, args.sb3_vec_env, runs)
             if args.speed_rounds > 0 else None)
    out = Path(args.out) if args.out else RESULTS_DIR
    out.mkdir(parents=True, exist_ok=True)
    plot(curves, out / "rllib_vs_sb3.png")
    ratio = backends["rllib"]["steps_per_s"] / backends["sb3"]["steps_per_s"]
    payload = {"task": "air stage of the PPO-state example (configs/rllib/air.yaml)",
               "command": "python benchmarks/rllib_vs_sb3.py " + " ".join(argv or sys.argv[1:]),
               "note": args.note, "machine": machine_facts(),
               "rllib_to_sb3_steps_per_s_of_the_learning_runs": ratio, "speed": speed,
               "backends": backends}

    def pct(value: float | None) -> str:
        return "-" if value is None else f"{100 * value:.0f} %"

    rows = [[name, f"{b['steps']:,}", f"{b['learn_time_s'] / 60:.1f}",
             f"{b['steps_per_s']:,.0f}",
             "-" if b["first_step_at_80_percent"] is None else f"{b['first_step_at_80_percent']:,}",
             *[pct(b["success_at"][str(m)]) for m in MARKS],
             f"{b['evaluation']['landed']}/{b['evaluation']['episodes']}",
             "-" if b["evaluation"]["median_touchdown_error_m"] is None
             else f"{100 * b['evaluation']['median_touchdown_error_m']:.1f}"]
            for name, b in backends.items()]
    table = markdown_table(
        ["backend", "env steps", "learn min", "steps/s", "first step at 80 %",
         *[f"success at {m // 1000}k" for m in MARKS], "final policy, deterministic",
         "its median error (cm)"], rows)
    text = (f"# RLlib and SB3 on the same PPO task\n\n`{payload['command']}` (commit "
            f"{payload['machine']['commit']}, {payload['machine']['cpu_count']} cores"
            f"{'; ' + args.note if args.note else ''}).\n\n"
            "Landing on a stopped pad from 1.0-2.5 m (`configs/rllib/air.yaml`; SB3: the "
            "PPO-state example cut to this stage). Training success: the last 100 or more "
            "finished episodes, stochastic actions. Final policy: deterministic, seeds "
            f"0-{args.episodes - 1}, 15 s episodes.\n\n{table}\n"
            f"RLlib / SB3 env steps/s of the learning runs above: {ratio:.2f}x (one after the "
            "other; see the note for what else ran). "
            + ("" if speed is None else
               f"Interleaved short runs ({args.speed_rounds} rounds of "
               f"{args.speed_steps:,} steps each): RLlib "
               f"{speed['median_steps_per_s']['rllib']:,.0f} and SB3 "
               f"{speed['median_steps_per_s']['sb3']:,.0f} env steps/s (medians); "
               f"paired ratio {speed['paired_ratio_median']:.2f}x (rounds "
               f"{speed['paired_ratio_range'][0]:.2f}-{speed['paired_ratio_range'][1]:.2f}x). ")
            + "Curve: `rllib_vs_sb3.png`.\n")
    json_path, md_path = write_results("rllib_vs_sb3", payload, text, out)
    print(text)
    print(f"wrote {json_path}, {md_path} and {out / 'rllib_vs_sb3.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
