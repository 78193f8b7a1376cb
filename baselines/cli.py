"""``uav-land``: the benchmark's command line.

Subcommands:
  evaluate    run the evaluation protocol (default: the reference MPC policy on
              seed_straight, 5 episodes), print a table, write JSON/CSV/Markdown
  train       PPO with stable-baselines3 from a hyperparameter file (configs/ppo/AGENT/*.yaml)
  imitate     DAgger from the reference policy into a learned student
  reproduce   run a shipped agent's recipe (configs/ppo/AGENT/recipe.yaml) part by part
  compare     evaluation files in, one Markdown/CSV table and a chart out
  plots       the five reference plots of one logged episode (trajectory, velocity
              tracking, landing funnel, filter performance, tracking errors)
  video       one episode to MP4: onboard camera with detections, chase view, overlay
  scenarios   list the shipped scenarios and suites with their descriptions
  config      print the configuration reference (every key, its type, default and
              meaning), or a scenario's resolved values as YAML
  smoke       fly a few short episodes with a simple scripted climb-and-chase and print
              what happened (a check that the installation works)
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from baselines.arguments import (
    PPO_TRUST_NOTE,
    check_output_file,
    check_output_folder,
    episode_count,
    file_stem,
    non_negative_int,
    positive_int,
)


def _evaluation_outputs(out: str, name: str) -> Path:
    """The ``--out`` folder, checked with every file it will get before any episode runs."""
    folder = check_output_folder(out)
    for ext in ("json", "csv", "md"):
        check_output_file(folder / f"{name}.{ext}", "output file")
    return folder


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from baselines.evaluate import evaluate, summarize, summary_table, write_evaluation
    from uav_land_env import load_config

    records, summaries = [], []
    try:
        # Everything that can be checked is checked before the first episode: the output
        # files, and every scenario (not only the one about to be flown).
        out = _evaluation_outputs(args.out, args.name)
        if args.suite is not None:
            from baselines.suites import load_suite

            scenarios = list(load_suite(args.suite).scenarios)
        else:
            scenarios = args.scenario or ["seed_straight"]
        for scenario in scenarios:
            load_config(scenario)
        if args.backend == "ray":
            from baselines.ray_backend import evaluate_on_ray

            if args.workers is not None and (args.address or os.environ.get("RAY_ADDRESS")):
                raise ValueError("--workers sizes a local Ray; a cluster (--address or "
                                 "RAY_ADDRESS) has its own cores: leave --workers out")
            per_scenario = [records for records, _ in evaluate_on_ray(
                [(args.policy, scenario, args.episodes, args.seed) for scenario in scenarios],
                tag_source=args.tag_source, address=args.address, num_cpus=args.workers,
                episodes_per_task=args.episodes_per_task)]
        elif args.workers is not None and args.workers > 1:
            if args.address is not None:
                raise ValueError("--address names a Ray cluster; add --backend ray")
            from baselines.evaluation_tasks import evaluate_in_processes

            per_scenario = [records for records, _ in evaluate_in_processes(
                [(args.policy, scenario, args.episodes, args.seed) for scenario in scenarios],
                args.workers, tag_source=args.tag_source,
                episodes_per_task=args.episodes_per_task)]
        else:
            if args.address is not None:
                raise ValueError("--address names a Ray cluster; add --backend ray")
            per_scenario = (evaluate(args.policy, scenario, args.episodes, args.seed,
                                     tag_source=args.tag_source)
                            for scenario in tqdm(scenarios, desc="scenarios",
                                                 disable=len(scenarios) < 2))
        for scenario_records in per_scenario:
            records += scenario_records
            summaries.append(summarize(scenario_records))
    except ImportError as error:  # the Ray extra
        print(f"uav-land evaluate: error: {error}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as error:
        print(f"uav-land evaluate: error: {_one_line(error)}", file=sys.stderr)
        return 2
    command = "uav-land evaluate " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else None
    paths = write_evaluation(records, summaries, out, args.name, command)
    print(summary_table(summaries))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def _one_line(error: Exception) -> str:
    # A YAML error spans lines (the file, line and column on the next); one line for the CLI.
    return " ".join(str(error).split())


def _cmd_scenarios(_: argparse.Namespace) -> int:
    from baselines.suites import available_suites, load_suite
    from uav_land_env import available_scenarios, load_config

    for name in available_scenarios():
        description = " ".join(load_config(name).description.split())
        print(f"{name:18s} {description}")
    print("\nsuites (uav-land evaluate --suite NAME):")
    for name in available_suites():
        print(f"{name:18s} {', '.join(load_suite(name).scenarios)}")
    return 0


def _cmd_smoke(args: argparse.Namespace) -> int:
    import gymnasium as gym
    import numpy as np

    import uav_land_env  # noqa: F401

    try:
        env = gym.make("MovingPadLanding-v0", scenario=args.scenario, obs_mode="state")
    except (ValueError, TypeError) as error:
        print(f"uav-land smoke: error: {_one_line(error)}", file=sys.stderr)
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


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``uav-land <cmd>: error: ...`` (exit 2), as every
    other user error of the CLI; the usage is one ``--help`` away. Subcommands inherit it."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


#: Commands whose arguments live in their own modules: (module, argument adder, runner,
#: help, description).
_MODULE_COMMANDS = {
    "train": ("baselines.train", "add_train_arguments", "run_train",
              "train PPO from a hyperparameter file", None),
    "distill": ("baselines.distill", "add_distill_arguments", "run_distill",
                "DAgger: a sensors PPO student imitates a state PPO teacher",
                "Distil a state PPO teacher into a sensors PPO student (DAgger); fine-tune "
                "it afterwards with train --init-model."),
    "imitate": ("baselines.imitate", "add_imitate_arguments", "run_imitate",
                "DAgger: a learned student imitates the reference policy",
                "Train a student (an SB3 PPO actor on the frame-invariant learner "
                "observation) by DAgger from the reference policy, over a scenario mixture "
                "with a success-driven curriculum; fine-tune it afterwards with train "
                "--init-model."),
    "reproduce": ("baselines.recipes", "add_reproduce_arguments", "run_reproduce",
                  "train a shipped agent again from its recipe",
                  "Run the parts of a shipped agent's recipe (configs/ppo/AGENT/) in order, "
                  "each starting from the previous part's model; the result goes to --out "
                  "(default runs/reproduce/AGENT)."),
    "compare": ("baselines.compare", "add_compare_arguments", "run_compare",
                "one table and chart from evaluation files", None),
    "plots": ("baselines.plots", "add_plots_arguments", "run_plots",
              "the five reference plots of one episode",
              "Plot a logged episode (--log) or record one first."),
    "video": ("baselines.video", "add_video_arguments", "run_video",
              "one episode to MP4 (camera, chase view, overlay)", None),
    "config": ("baselines.config_reference", "add_config_arguments", "run_config",
               "print the configuration reference, or a scenario's resolved values", None),
}


def _run_with_command(run, name: str, args: argparse.Namespace) -> int:
    return run(args, f"uav-land {name} " + " ".join(sys.argv[2:]))


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``uav-land`` parser. With ``command``, only that command's module is imported
    and its arguments added (the others are listed with their help); None: all of them."""
    parser = _Parser(
        prog="uav-land",
        description="Vision-based quadrotor landing on a moving ground vehicle: benchmark CLI.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p_eval = sub.add_parser(
        "evaluate", help="evaluate a policy on seeded episodes (the README's main job)",
        description="Run seeded episodes (seeds SEED, SEED+1, ...) of each scenario and "
        "report the success rate with its Wilson 95 %% interval, touchdown errors and "
        "failure categories.",
    )
    p_eval.add_argument("--policy", default="reference",
                        help="reference (the MPC pipeline, default), "
                        "reference:constant_velocity (the seed's constant-velocity pad "
                        "model), reference:fast_descent (faster high up), random, "
                        "ppo:PATH (an SB3 model) or "
                        "rllib:PATH (a run or checkpoint of train --backend rllib). "
                        f"Warning: {PPO_TRUST_NOTE}; an RLlib checkpoint holds pickles too")
    where = p_eval.add_mutually_exclusive_group()
    where.add_argument("--scenario", action="append",
                       help="scenario name or YAML path; repeat for several "
                       "(default: seed_straight; `uav-land scenarios` lists them)")
    where.add_argument("--suite",
                       help="a suite of scenarios from configs/suites/ (standard: every "
                       "scenario; smoke: two quick ones) or a suite YAML path")
    p_eval.add_argument("--episodes", type=episode_count, default=5,
                        help="episodes per scenario (default: 5)")
    p_eval.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of the first episode (default: 0)")
    p_eval.add_argument("--tag-source", default="geometric", choices=["geometric", "render"],
                        help="geometric (analytic, fast; default) or render (camera image + "
                        "OpenCV AprilTag detector)")
    p_eval.add_argument("--out", default="runs/eval",
                        help="output folder (default: runs/eval); checked before the "
                        "first episode")
    p_eval.add_argument("--name", type=file_stem, default="evaluation",
                        help="file name stem of the outputs, without a folder (default: "
                        "evaluation)")
    p_eval.add_argument("--backend", default="local", choices=["local", "ray"],
                        help="local (this process; default) or ray (Ray tasks on a local Ray "
                        "or, with --address / RAY_ADDRESS, a cluster; needs the [ray] "
                        "extra). The records are the same")
    p_eval.add_argument("--address", default=None,
                        help="with --backend ray: the cluster to join, e.g. 10.0.0.1:6379 "
                        "(default: RAY_ADDRESS, else a local Ray)")
    p_eval.add_argument("--workers", type=positive_int, default=None,
                        help="fly the episodes in this many local worker processes (default: "
                        "1, this process); with --backend ray, the cores of the local Ray. "
                        "The records are the same")
    p_eval.add_argument("--episodes-per-task", type=episode_count, default=10,
                        help="with --workers or --backend ray: consecutive seeds per task "
                        "(default: 10)")
    p_eval.set_defaults(func=_cmd_evaluate)
    # The other commands' modules import matplotlib, torch, OpenCV...: only the command
    # being run has its module imported and its arguments added, so that `uav-land
    # --help` and every command start fast.
    for name, (module, adder, runner, help_text, description) in _MODULE_COMMANDS.items():
        command_parser = sub.add_parser(name, help=help_text, description=description)
        if command not in (None, name):
            continue
        imported = importlib.import_module(module)
        getattr(imported, adder)(command_parser)
        run = getattr(imported, runner)
        if name in ("distill", "imitate"):  # they record the command line they ran
            run = functools.partial(_run_with_command, run, name)
        command_parser.set_defaults(func=run)
    p_scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    p_scen.set_defaults(func=_cmd_scenarios)
    p_smoke = sub.add_parser("smoke", help="fly short scripted episodes to check the install")
    p_smoke.add_argument("--scenario", default="seed_straight",
                         help="scenario name or YAML path (default: seed_straight)")
    p_smoke.add_argument("--episodes", type=episode_count, default=2,
                         help="number of episodes (default: 2)")
    p_smoke.add_argument("--max-steps", type=positive_int, default=400,
                         help="steps per episode at 20 Hz (default: 400 = 20 s)")
    p_smoke.add_argument("--seed", type=non_negative_int, default=0,
                         help="first episode seed (default: 0)")
    p_smoke.set_defaults(func=_cmd_smoke)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``uav-land`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(command if command in _MODULE_COMMANDS else "").parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
