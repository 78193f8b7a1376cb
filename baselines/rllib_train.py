"""PPO training on RLlib (``uav-land train --backend rllib --config configs/rllib/X.yaml``).

The recipe format is :mod:`baselines.rllib_config`. What the trainer builds:

* **Env.** Each RLlib env is :class:`StagedEnv` around the SB3 trainer's own env
  (:func:`baselines.training_envs.make_env`: ``gym.make`` of the env id, optionally in
  ``LearnerObservation``), wrapped in Gymnasium's ``NormalizeReward`` and a reward clip
  when ``normalize.rewards`` is on (the SB3 trainer's VecNormalize does the same per
  process). Training seeds start at the SB3 trainer's ``TRAIN_SEED_BASE`` (disjoint from
  the protocol's 0-99).
* **Dict observations.** RLlib has no default encoder for a Dict space: the env-to-module
  pipeline flattens it (``FlattenObservations``, keys in sorted order) and, with
  ``normalize.observations``, normalises it with a running ``MeanStdFilter``.
* **Policy.** RLlib's default PPO module: separate actor and critic MLPs; with
  ``model.initial_log_std`` a state-independent action log-std starting there, and with
  ``model.ortho_init`` SB3's orthogonal initialisation.
* **Curriculum** (a documented subset of the SB3 trainer's): a stage starts at the first
  training iteration whose env-step count has passed its ``start_timesteps``; every env
  switches at its next episode start, so no episode is cut. The stage is sent to every
  env runner after every iteration, so a runner that Ray restarted catches up.
* **Outcomes.** Every finished episode's outcome (``landed``, ``crashed``, ``timeout``...)
  is counted per iteration; ``progress.csv`` has one row per iteration.

Output folder::

    checkpoint/            the final RLlib checkpoint (``Algorithm.save_to_path``) with
                           uav_land_policy.json and observation_filter.npz (what
                           ``--policy rllib:PATH`` needs besides the module's weights)
    checkpoints/<steps>/   the same every ``checkpoint_freq`` env steps
    progress.csv           per iteration: env steps, episodes, outcomes, return, steps/s
    training.json          command, recipe, steps, wall time, steps/s, stages, versions
    learning_curve.png     success rate and episode return against env steps

Evaluate: ``uav-land evaluate --policy rllib:OUT`` (:mod:`baselines.rllib_policy`).
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.rllib_config import load_rllib_config
from baselines.training_envs import TRAIN_SEED_BASE, make_env
from uav_land_env import ENV_ID
from uav_land_env.env import OUTCOMES

RLLIB_EXTRA_HINT = ("RLlib training needs RLlib and its dependencies: "
                    "pip install -e '.[rllib]'")
#: The file beside a checkpoint's RLlib state that says how the policy sees the env.
POLICY_FILE = "uav_land_policy.json"
#: The observation filter's statistics, read from an env runner (the driver's own
#: runner never samples, so the checkpoint's copy of the filter is empty).
FILTER_FILE = "observation_filter.npz"
#: Where a run folder keeps its final checkpoint.
FINAL_CHECKPOINT = "checkpoint"
#: The env id RLlib knows the env by (registered with Ray Tune's registry).
RLLIB_ENV_NAME = "uav_land_staged"


class StagedEnv(gym.Env):
    """The env of one curriculum stage, switched to another stage at an episode start.

    ``stages`` are :func:`~baselines.training_envs.make_env` keyword mappings that all give
    the same observation and action spaces. :meth:`set_stage` takes effect at the next
    :meth:`reset`, so a running episode is never cut.
    """

    metadata = {"render_modes": []}

    def __init__(self, stages: list[dict[str, Any]]) -> None:
        if not stages:
            raise ValueError("StagedEnv needs at least one stage")
        self.stages = [dict(s) for s in stages]
        self.stage = 0
        self._pending = 0
        self._env = make_env(self.stages[0])
        self.observation_space = self._env.observation_space
        self.action_space = self._env.action_space

    def set_stage(self, stage: int) -> None:
        if not 0 <= stage < len(self.stages):
            raise ValueError(f"stage must be in [0, {len(self.stages) - 1}], got {stage}")
        self._pending = stage

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._pending != self.stage:
            self._env.close()
            self._env = make_env(self.stages[self._pending])
            if (self._env.observation_space != self.observation_space
                    or self._env.action_space != self.action_space):
                raise ValueError(f"curriculum stage {self._pending} changes the observation "
                                 "or action space; every stage must keep obs_mode, "
                                 "action_scale and the learner observation")
            self.stage = self._pending
        return self._env.reset(seed=seed, options=options)

    def step(self, action):
        return self._env.step(action)

    def close(self) -> None:
        self._env.close()


def make_training_env(env_config: dict[str, Any]) -> gym.Env:
    """RLlib's env creator: :class:`StagedEnv` of ``env_config["stages"]``, with reward
    normalisation if ``env_config["normalize_rewards"]`` (``gamma``, ``clip_reward``)."""
    env: gym.Env = StagedEnv(list(env_config["stages"]))
    if env_config.get("normalize_rewards"):
        clip = float(env_config["clip_reward"])
        env = gym.wrappers.NormalizeReward(env, gamma=float(env_config["gamma"]))
        if math.isfinite(clip):
            env = gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -clip, clip)))
    return env


def _outcome_callback_class():
    from ray.rllib.callbacks.callbacks import RLlibCallback

    class EpisodeOutcomes(RLlibCallback):
        """Counts every finished episode's outcome (lifetime sums; the driver differences
        them per iteration)."""

        def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
            info = episode.get_infos(-1) or {}
            outcome = info.get("outcome") or "timeout"
            metrics_logger.log_value("uav_land/episodes", 1, reduce="lifetime_sum")
            metrics_logger.log_value(f"uav_land/outcome/{outcome}", 1, reduce="lifetime_sum")

    return EpisodeOutcomes


def _connectors(normalize_observations: bool, clip_obs: float):
    """The env-to-module pipeline factory: flatten the Dict, then (optionally) normalise."""
    def build(env=None, spaces=None, device=None):
        from ray.rllib.connectors.env_to_module import FlattenObservations, MeanStdFilter

        pipeline = [FlattenObservations()]
        if normalize_observations:
            pipeline.append(MeanStdFilter(clip_by_value=clip_obs))
        return pipeline

    return build


def build_algorithm_config(config: dict[str, Any], seed: int):
    """The RLlib ``PPOConfig`` of a validated recipe (:func:`load_rllib_config`)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    register_env(RLLIB_ENV_NAME, make_training_env)
    resources, ppo, model = config["resources"], dict(config["ppo"]), config["model"]
    env_stages = [{**config["env_kwargs"], "scenario": s["scenario"],
                   "overrides": s["overrides"], "max_episode_steps": s["max_episode_steps"]}
                  for s in config["curriculum"]]
    gamma = ppo.get("gamma", 0.99)
    env_config = {"stages": env_stages, "normalize_rewards": config["normalize"]["rewards"],
                  "gamma": gamma, "clip_reward": config["normalize"]["clip_reward"]}
    if "train_batch_size" in ppo:
        ppo["train_batch_size_per_learner"] = ppo.pop("train_batch_size")
    if "lambda" in ppo:
        ppo["lambda_"] = ppo.pop("lambda")
    model_config = {"fcnet_hiddens": list(model["fcnet_hiddens"]),
                    "fcnet_activation": model["fcnet_activation"],
                    "vf_share_layers": model["vf_share_layers"],
                    "free_log_std": model["initial_log_std"] is not None}
    return (
        PPOConfig()
        .environment(RLLIB_ENV_NAME, env_config=env_config)
        .framework("torch")
        .env_runners(num_env_runners=resources["num_env_runners"],
                     num_envs_per_env_runner=resources["num_envs_per_env_runner"],
                     num_cpus_per_env_runner=resources["num_cpus_per_env_runner"],
                     env_to_module_connector=_connectors(config["normalize"]["observations"],
                                                         config["normalize"]["clip_obs"]))
        .training(**ppo)
        .rl_module(model_config=model_config)
        .callbacks(_outcome_callback_class())
        .debugging(seed=TRAIN_SEED_BASE + seed, log_level="ERROR")
    )


def _initialise_weights(algo, initial_log_std: float | None, ortho_init: bool) -> None:
    """SB3's initialisation on the learner, then copied to every env runner:
    ``ortho_init`` (orthogonal weights, gain sqrt(2) in the hidden layers, 0.01 on the
    action mean, 1 on the value; zero biases: the untrained policy's mean action is about
    zero, a hover, instead of a random push) and the free action log-std."""
    def assign(learner):
        import torch

        module = learner.module["default_policy"]
        with torch.no_grad():
            if ortho_init:
                for name, parameter in module.named_parameters():
                    if name.endswith("bias"):
                        parameter.zero_()
                    elif name.endswith("weight"):
                        gain = (0.01 if name.startswith("pi.") else
                                1.0 if name.startswith("vf.") else math.sqrt(2.0))
                        torch.nn.init.orthogonal_(parameter, gain=gain)
            if initial_log_std is not None:
                module.pi.log_std.fill_(initial_log_std)
        return True

    results = algo.learner_group.foreach_learner(assign)
    if hasattr(results, "get"):  # remote learners: wait for them
        results.get()
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group,
                                       inference_only=True)


def _filter_arrays(stats, clip: float) -> dict[str, np.ndarray]:
    """What :mod:`baselines.rllib_policy` reads of a filter's ``RunningStat``."""
    return {"mean": np.asarray(stats.mean, np.float64), "std": np.asarray(stats.std, np.float64),
            "count": np.asarray(stats.num_pushes), "clip": np.asarray(clip)}


def _filter_statistics(algo) -> dict[str, np.ndarray] | None:
    """The observation filter's mean, std and count from the first env runner that samples."""
    from ray.rllib.utils.filter import RunningStat

    def state_of(runner):
        return runner.get_state(components="env_to_module_connector")

    remote = algo.env_runner_group.num_remote_env_runners() > 0
    states = algo.env_runner_group.foreach_env_runner(state_of, local_env_runner=not remote)
    if not states:
        raise RuntimeError("no healthy env runner answered for the observation filter's "
                           "statistics; the checkpoint would normalise with empty ones")
    connector = states[0]["env_to_module_connector"]
    if "MeanStdFilter" not in connector:
        return None
    filter_state = connector["MeanStdFilter"][None]
    stats = RunningStat.from_state(filter_state["running_stats"][0])
    return _filter_arrays(stats, filter_state["clip_by_value"])


def save_checkpoint(algo, path: Path, config: dict[str, Any], env_steps: int) -> Path:
    """An RLlib checkpoint at ``path`` plus what :mod:`baselines.rllib_policy` reads."""
    path = Path(path).resolve()
    algo.save_to_path(str(path))
    env_kwargs = config["env_kwargs"]
    (path / POLICY_FILE).write_text(json.dumps({
        "format": 1, "env_id": ENV_ID, "obs_mode": env_kwargs["obs_mode"],
        "action_scale": env_kwargs["action_scale"],
        "learner_observation": env_kwargs["learner_observation"],
        "learner_extras": list(env_kwargs["learner_extras"]),
        "module": "learner_group/learner/rl_module/default_policy",
        "observation_filter": FILTER_FILE if config["normalize"]["observations"] else None,
        "env_steps": env_steps,
    }, indent=2) + "\n")
    stats = _filter_statistics(algo) if config["normalize"]["observations"] else None
    if stats is not None:
        np.savez(path / FILTER_FILE, **stats)
    return path


def _sync_stage(runner, stage: int) -> list[int]:
    """The stages a runner's envs flew last (its episodes in progress), then ``stage`` for
    their next episodes."""
    envs = runner.env.unwrapped
    flown = [int(x) for x in envs.get_attr("stage")]
    envs.call("set_stage", stage)
    return flown


def _connect(address: str | None, num_cpus: int | None) -> str:
    from baselines.ray_backend import connect

    return connect(address, None if (address or os.environ.get("RAY_ADDRESS")) else num_cpus)


def train_rllib(
    config_path: str | Path,
    out_dir: str | Path,
    timesteps: int | None = None,
    seed: int = 0,
    address: str | None = None,
    progress: bool = True,
    command: str | None = None,
) -> Path:
    """Train PPO on RLlib from a recipe; returns the final checkpoint folder.

    ``timesteps`` overrides the recipe's ``n_timesteps``; ``seed`` seeds PPO and the
    training envs (``TRAIN_SEED_BASE + seed`` and up). Without
    ``address`` (or ``RAY_ADDRESS``) a local Ray is started with ``resources.num_cpus``
    cores; with one, the cluster is joined and its resources used.
    """
    wall_start = time.perf_counter()
    config = load_rllib_config(config_path)
    total = int(timesteps if timesteps is not None else config["n_timesteps"])
    if total < 1:
        raise ValueError(f"timesteps must be a positive integer, got {timesteps!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    try:
        import ray
        import torch
        from tqdm import tqdm
    except ImportError as error:
        raise ImportError(RLLIB_EXTRA_HINT) from error
    try:
        algo_config = build_algorithm_config(config, seed)
    except ImportError as error:
        raise ImportError(f"{RLLIB_EXTRA_HINT} ({error})") from error
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started_ray = not ray.is_initialized()
    where = _connect(address, config["resources"]["num_cpus"])
    stages = config["curriculum"]
    rows: list[dict[str, Any]] = []
    stage, stage_started = 0, [0] + [None] * (len(stages) - 1)
    last_counts: Counter = Counter()
    algo = None
    bar = tqdm(total=total, desc="RLlib PPO env steps", unit="step", disable=not progress,
               dynamic_ncols=True)
    try:
        algo = algo_config.build_algo()
        _initialise_weights(algo, config["model"]["initial_log_std"],
                            config["model"]["ortho_init"])
        learn_start = time.perf_counter()
        env_steps, next_checkpoint = 0, config["checkpoint_freq"] or math.inf
        while env_steps < total:
            result = algo.train()
            runners = result.get("env_runners", {})
            env_steps = int(result.get("num_env_steps_sampled_lifetime",
                                       runners.get("num_env_steps_sampled_lifetime", 0)))
            counts = Counter({k.split("/")[-1]: int(v) for k, v in _flatten(runners).items()
                              if k.startswith("uav_land/")})
            new = counts - last_counts
            last_counts = counts
            outcomes = {o: new.get(o, 0) for o in OUTCOMES}
            outcomes["timeout"] = new.get("timeout", 0)
            episodes = new.get("episodes", 0)
            flown_stage = stage
            while stage + 1 < len(stages) and env_steps >= stages[stage + 1]["start_timesteps"]:
                stage += 1
                stage_started[stage] = env_steps
            # Sent every iteration: a runner that Ray restarted comes back at stage 0.
            env_stages = algo.env_runner_group.foreach_env_runner(
                lambda runner, s=stage: _sync_stage(runner, s),
                local_env_runner=algo.env_runner_group.num_remote_env_runners() == 0)
            rows.append({"iteration": len(rows), "env_steps": env_steps, "stage": flown_stage,
                         "env_stages": " ".join(str(x) for x in sorted(
                             {st for runner in env_stages for st in runner})),
                         "episodes": episodes, **{f"n_{k}": v for k, v in outcomes.items()},
                         "success_rate": outcomes["landed"] / episodes if episodes else None,
                         "episode_return_mean": runners.get("episode_return_mean"),
                         **_learner_metrics(result),
                         "time_s": time.perf_counter() - learn_start})
            _write_progress(out / "progress.csv", rows)  # readable while it trains
            bar.update(min(env_steps, total) - bar.n)
            window = _window_success(rows)
            bar.set_postfix(stage=stage, success="-" if window is None else f"{window:.0%}")
            if env_steps >= next_checkpoint:
                save_checkpoint(algo, out / "checkpoints" / f"{env_steps:09d}", config, env_steps)
                next_checkpoint += config["checkpoint_freq"]
        learn_s = time.perf_counter() - learn_start
        final = save_checkpoint(algo, out / FINAL_CHECKPOINT, config, env_steps)
    finally:
        bar.close()
        if algo is not None:
            algo.stop()
        if started_ray:
            ray.shutdown()  # the local Ray this call started, or its connection to a cluster
    curve = plot_rllib_curve(rows, out / "learning_curve.png", stage_started)

    record = {
        "command": command or f"train_rllib({str(config_path)!r}, {str(out_dir)!r}, "
                              f"timesteps={timesteps}, seed={seed})",
        "backend": "rllib", "config_path": str(config_path), "config": config,
        "env_id": ENV_ID, "seed": seed, "ray": where,
        "timesteps_requested": total, "steps": env_steps, "iterations": len(rows),
        "wall_time_s": time.perf_counter() - wall_start, "learn_time_s": learn_s,
        "steps_per_s": env_steps / learn_s,
        "stages": [{"scenario": str(s["scenario"]), "start_timesteps": s["start_timesteps"],
                    "started_at_step": start} for s, start in zip(stages, stage_started,
                                                                   strict=True)],
        "episodes": int(last_counts.get("episodes", 0)),
        "outcomes": {k: v for k, v in last_counts.items() if k != "episodes"},
        "success_rate_last_episodes": _window_success(rows),
        "files": {"checkpoint": FINAL_CHECKPOINT + "/", "progress": "progress.csv",
                  "learning_curve": curve.name},
        "versions": {"python": platform.python_version(), "ray": ray.__version__,
                     "torch": torch.__version__, "gymnasium": gym.__version__,
                     "numpy": np.__version__},
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform()},
    }
    (out / "training.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    return final


#: The learner's statistics kept per iteration (RLlib's names).
LEARNER_METRICS = ("entropy", "mean_kl_loss", "vf_explained_var", "policy_loss", "vf_loss")


def _learner_metrics(result: dict[str, Any]) -> dict[str, float | None]:
    learner = result.get("learners", {}).get("default_policy", {})
    return {key: (None if learner.get(key) is None else float(learner[key]))
            for key in LEARNER_METRICS}


def _flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for key, value in tree.items():
        out.update(_flatten(value, f"{prefix}/{key}" if prefix else str(key)))
    return out


#: Episodes in the rolling success rate (as the SB3 trainer's).
SUCCESS_WINDOW = 100


def _window_success(rows: list[dict[str, Any]], window: int = SUCCESS_WINDOW) -> float | None:
    """Success of the last iterations' episodes, back to at least ``window`` episodes."""
    episodes = landed = 0
    for row in reversed(rows):
        episodes += row["episodes"]
        landed += row["n_landed"]
        if episodes >= window:
            break
    return landed / episodes if episodes else None


def _write_progress(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def plot_rllib_curve(rows: list[dict[str, Any]], png_path: Path,
                     stage_started: list[int | None]) -> Path:
    """Success rate (rolling, at least 100 episodes) and mean episode return per iteration
    against env steps; dashed lines where a curriculum stage began."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 6), constrained_layout=True)
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True)
    steps = [r["env_steps"] for r in rows]
    top.plot(steps, [np.nan if r["episode_return_mean"] is None else r["episode_return_mean"]
                     for r in rows],
             label="mean episode return, normalised rewards (RLlib's window)")
    rates = [_window_success(rows[:i + 1]) for i in range(len(rows))]
    bottom.plot(steps, [np.nan if r is None else 100 * r for r in rates],
                label=f"training, last >= {SUCCESS_WINDOW} episodes")
    for start in stage_started[1:]:
        if start is not None:
            for axis in (top, bottom):
                axis.axvline(start, color="grey", linestyle="--", linewidth=0.8)
    top.set_ylabel("episode return")
    bottom.set_ylabel("success rate (%)")
    bottom.set_ylim(-2, 102)
    bottom.set_xlabel("env steps")
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
        axis.legend(loc="best", fontsize="small")
    figure.suptitle("RLlib PPO on MovingPadLanding-v0 (dashed: curriculum stage changes)")
    png_path = Path(png_path)
    figure.savefig(png_path, dpi=100)
    return png_path


def run_train_rllib(args, command: str | None) -> int:
    """``uav-land train --backend rllib``: train, print where everything went; 2 on a bad
    recipe or a missing extra."""
    out = args.out or str(Path("runs") / f"rllib_{Path(args.config).stem}")
    try:
        train_rllib(args.config, out, args.timesteps, args.seed, address=args.address,
                    progress=not args.no_progress, command=command)
    except (ValueError, ImportError) as error:
        print(f"uav-land train: error: {error}", file=sys.stderr)
        return 2
    record = json.loads((Path(out) / "training.json").read_text())
    rate = record["success_rate_last_episodes"]
    print(f"{record['steps']:,} steps in {record['learn_time_s']:.0f} s "
          f"({record['steps_per_s']:,.0f} steps/s); success rate of the last "
          f"{SUCCESS_WINDOW}+ training episodes: {'-' if rate is None else f'{100 * rate:.0f} %'}")
    print(f"wrote {out}/ (checkpoint/, training.json, progress.csv, learning_curve.png)")
    print(f"evaluate: uav-land evaluate --policy rllib:{out}")
    return 0
