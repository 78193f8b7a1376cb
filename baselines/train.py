"""PPO training from a hyperparameter file (``uav-land train``).

The file's format and validation: :mod:`baselines.ppo_config`. The envs it trains on:
:mod:`baselines.training_envs`; their normalisation: :mod:`baselines.normalization`;
loading the result as a policy: :mod:`baselines.policy_loading`.

:func:`train` writes into its output folder::

    model.zip            the final policy          vecnormalize.pkl   its observation statistics
    training.json        command, config, steps, wall time, steps/s, curriculum, outcomes
    learning_curve.png   episode return and success rate vs timesteps (from the Monitor logs)
    monitor/stage<i>.monitor.csv   per-episode return, length, is_success (one per stage)
    logs/                progress.csv and, if ``tensorboard`` is installed, TensorBoard events
    checkpoints/         ppo_<N>_steps.zip + ppo_vecnormalize_<N>_steps.pkl
    best/                best_model.zip + vecnormalize.pkl (EvalCallback's best mean return)
    eval/evaluations.npz EvalCallback's history

Example::

    from baselines.train import train
    from baselines.policy_loading import load_ppo_policy
    model_path = train("configs/examples/ppo_state.yaml", timesteps=20_000, out_dir="runs/try")
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.arguments import non_negative_int, positive_int
from baselines.normalization import (
    load_statistics,
    normalized,
    save_statistics,
    vecnormalize_path,
)
from baselines.policy_loading import resolve_model_path
from baselines.ppo_config import (
    VEC_ENVS,
    check_int,
    check_vec_env,
    load_hyperparameters,
    ppo_kwargs,
)
from baselines.training_envs import (
    EVAL_SEED_BASE,
    RL_EXTRA_HINT,
    TRAIN_SEED_BASE,
    eval_env_kwargs,
    make_vec_env,
    stage_env_kwargs,
)
from uav_land_env import ENV_ID
from uav_land_env.env import OUTCOMES

SUCCESS_WINDOW = 100  # episodes in the rolling success rate (as SB3's stats window)


# ----------------------------------------------------------------------------- callbacks
def _callback_classes():
    """SB3 callback classes, built on first use so that this module imports without SB3."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class CurriculumCallback(BaseCallback):
        """Moves to the next stage's scenario at the first rollout end past its start.

        The new VecEnv shares the VecNormalize statistics of the old one; PPO's rollout
        state is reset so the next rollout starts from fresh episodes. (Other callbacks
        read ``training_env`` from ``model.get_env()``, so they follow.)
        """

        def __init__(self, stages, build_env) -> None:
            super().__init__()
            self.stages = stages
            self.build_env = build_env
            self.index = 0
            self.actual_starts = [0] + [None] * (len(stages) - 1)

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            target = self.index
            while (target + 1 < len(self.stages)
                   and self.num_timesteps >= self.stages[target + 1]["start_timesteps"]):
                target += 1
            if target == self.index:
                return
            old = self.model.get_env()
            new = self.build_env(target, old)
            self.model.set_env(new, force_reset=False)
            self.model._last_obs = new.reset()
            self.model._last_episode_starts = np.ones(new.num_envs, dtype=bool)
            old.close()
            self.index = target
            self.actual_starts[target] = self.num_timesteps
            self.logger.record("curriculum/stage", target)

    class OutcomeCallback(BaseCallback):
        """Logs the outcome mix and touchdown error of the last ``SUCCESS_WINDOW`` episodes.

        (SB3 itself logs ``rollout/success_rate`` from ``info["is_success"]``.)
        """

        def __init__(self) -> None:
            super().__init__()
            self.window: deque[str] = deque(maxlen=SUCCESS_WINDOW)
            self.errors: deque[float] = deque(maxlen=SUCCESS_WINDOW)
            self.episodes = 0

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    self.episodes += 1
                    self.window.append(info.get("outcome", "timeout"))
                    if info.get("touchdown_error_m") is not None:
                        self.errors.append(float(info["touchdown_error_m"]))
            return True

        def _on_rollout_end(self) -> None:
            if not self.window:
                return
            counts = Counter(self.window)
            for outcome in (*OUTCOMES, "timeout"):
                self.logger.record(f"outcome/{outcome}", counts.get(outcome, 0) / len(self.window))
            if self.errors:
                self.logger.record("outcome/touchdown_error_median_cm",
                                   100.0 * float(np.median(self.errors)))

        def success_rate(self) -> float | None:
            return (sum(o == "landed" for o in self.window) / len(self.window)
                    if self.window else None)

    class ProgressCallback(BaseCallback):
        """A tqdm bar over all stages (SB3's own bar needs ``rich``)."""

        def __init__(self, total: int, outcomes: OutcomeCallback, enabled: bool) -> None:
            super().__init__()
            self.total, self.outcomes, self.enabled = total, outcomes, enabled
            self.bar = None

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="step", desc="PPO", disable=not self.enabled,
                            dynamic_ncols=True)

        def _on_step(self) -> bool:
            self.bar.update(self.num_timesteps - self.bar.n)
            return True

        def _on_rollout_end(self) -> None:
            rate = self.outcomes.success_rate()
            if rate is not None:
                self.bar.set_postfix(success=f"{100 * rate:.0f}%", refresh=False)

        def _on_training_end(self) -> None:
            self.bar.close()

    class SaveVecNormalizeCallback(BaseCallback):
        """Saves the training VecNormalize next to EvalCallback's new best model."""

        def __init__(self, path: Path) -> None:
            super().__init__()
            self.path = path

        def _on_step(self) -> bool:
            normalizer = self.model.get_vec_normalize_env()
            if normalizer is not None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                save_statistics(normalizer, self.path)
            return True

    class SeededEvalCallback(EvalCallback):
        """EvalCallback that replays the same seeded episodes at every evaluation."""

        def __init__(self, *args, eval_seed: int, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.eval_seed = eval_seed

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(self.eval_seed)
            return super()._on_step()

    return (CurriculumCallback, OutcomeCallback, ProgressCallback, SaveVecNormalizeCallback,
            SeededEvalCallback)


# ----------------------------------------------------------------------------- training
def _tensorboard_available() -> bool:
    return importlib.util.find_spec("tensorboard") is not None


def _env_seed(seed: int, stage: int) -> int:
    return TRAIN_SEED_BASE + 10_000 * seed + 1_000 * stage


def train(
    config_path: str | Path,
    timesteps: int | None = None,
    n_envs: int | None = None,
    out_dir: str | Path = "runs/ppo",
    seed: int = 0,
    progress: bool = True,
    command: str | None = None,
    init_model: str | Path | None = None,
    vec_env: str | None = None,
) -> Path:
    """Train PPO from a hyperparameter file; returns the path of the final ``model.zip``.

    ``init_model``: start from this saved model's weights (and its VecNormalize statistics,
    ``vecnormalize.pkl`` beside it or a checkpoint's ``ppo_vecnormalize_<n>_steps.pkl``)
    instead of a fresh network: the second part of a two-part recipe. Its observation and
    action spaces must be this file's.

    ``timesteps`` / ``n_envs`` / ``vec_env`` override the file's ``n_timesteps`` /
    ``n_envs`` (``auto``: one env per core) / ``vec_env`` (``subprocess``, ``dummy`` or
    ``batched``).
    The folder layout is in this module's docstring. With ``subprocess`` and more than one
    env the envs run in SubprocVecEnv worker processes (started by ``forkserver``), so a
    script calling this needs the ``if __name__ == "__main__":`` guard.
    """
    wall_start = time.perf_counter()
    hp = load_hyperparameters(config_path)
    try:
        import stable_baselines3
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.callbacks import CheckpointCallback
        from stable_baselines3.common.logger import configure
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError(RL_EXTRA_HINT) from error
    total = check_int("timesteps", timesteps if timesteps is not None else hp["n_timesteps"], 1)
    if n_envs is None:
        n_envs = hp["n_envs"]
    n_envs = (os.cpu_count() or 1) if n_envs == "auto" else check_int("n_envs", n_envs, 1)
    vec_env = check_vec_env("vec_env", vec_env if vec_env is not None else hp["vec_env"])
    in_subprocesses = vec_env == "subprocess" and n_envs > 1
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (Curriculum, Outcomes, Progress, SaveVecNormalize, SeededEval) = _callback_classes()
    # The MLP is tiny: more torch threads only contend with the env worker processes.
    threads_before = torch.get_num_threads()
    torch.set_num_threads(1)
    stages = hp["curriculum"]

    def build_env(index: int, previous=None):
        venv = make_vec_env(stage_env_kwargs(hp, stages[index]), n_envs,
                            _env_seed(seed, index), subprocess=in_subprocesses, vec_env=vec_env,
                            monitor_file=out / "monitor" / f"stage{index}")
        venv = normalized(venv, hp, training=True)
        if previous is not None and hp["normalize"]:
            venv.obs_rms, venv.ret_rms = previous.obs_rms, previous.ret_rms
        return venv

    tensorboard = _tensorboard_available()
    if not tensorboard:
        print("uav-land train: note: TensorBoard logs are off (the tensorboard package is not "
              "installed: pip install tensorboard); logs/progress.csv is still written",
              file=sys.stderr)
    venv = eval_env = model = None
    try:
        venv = build_env(0)
        model = PPO(hp["policy"], venv, device="cpu", seed=seed, verbose=0, **ppo_kwargs(hp))
        if init_model is not None:
            _load_initial_weights(model, venv, init_model, hp)
        venv.seed(_env_seed(seed, 0))  # PPO(seed=...) re-seeded the envs with `seed` itself
        model.set_logger(configure(str(out / "logs"), ["csv", "tensorboard"] if tensorboard
                                   else ["csv"]))
        outcomes = Outcomes()
        peers = [outcomes]
        if hp["checkpoint_freq"]:
            peers.append(CheckpointCallback(max(hp["checkpoint_freq"] // n_envs, 1),
                                            str(out / "checkpoints"), name_prefix="ppo",
                                            save_vecnormalize=True))
        if hp["eval_freq"]:
            eval_env = normalized(make_vec_env(eval_env_kwargs(hp), 1, EVAL_SEED_BASE + seed,
                                                subprocess=False), hp, training=False)
            peers.append(SeededEval(
                eval_env, eval_seed=EVAL_SEED_BASE + seed,
                callback_on_new_best=SaveVecNormalize(out / "best" / "vecnormalize.pkl"),
                n_eval_episodes=hp["n_eval_episodes"],
                eval_freq=max(hp["eval_freq"] // n_envs, 1), log_path=str(out / "eval"),
                best_model_save_path=str(out / "best"), deterministic=True, verbose=0,
            ))
        curriculum = Curriculum(stages, build_env)
        callbacks = [*peers, curriculum, Progress(total, outcomes, progress)]
        learn_start = time.perf_counter()
        model.learn(total, callback=callbacks, progress_bar=False)
        learn_s = time.perf_counter() - learn_start
        model_path = out / "model.zip"
        model.save(str(model_path))
        normalizer = model.get_vec_normalize_env()
        if normalizer is not None:
            save_statistics(normalizer, out / "vecnormalize.pkl")
    finally:
        current = model.get_env() if model is not None else venv  # the current stage's
        if current is not None:
            current.close()
        if eval_env is not None:
            eval_env.close()
        torch.set_num_threads(threads_before)
    monitors = [(start, out / "monitor" / f"stage{i}.monitor.csv")
                for i, start in enumerate(curriculum.actual_starts) if start is not None]
    eval_kwargs = eval_env_kwargs(hp)
    curve = plot_learning_curve(
        monitors, out / "learning_curve.png", out / "eval" / "evaluations.npz",
        eval_label=f"eval on {eval_kwargs['scenario']} (deterministic)",
    )
    record = {
        "command": command or (f"train({str(config_path)!r}, timesteps={timesteps}, "
                               f"n_envs={n_envs}, out_dir={str(out_dir)!r}, seed={seed})"),
        "config_path": str(config_path),
        "init_model": None if init_model is None else str(init_model),
        "config": hp,
        "env_id": ENV_ID,
        "seed": seed,
        "n_envs": n_envs,
        "vec_env": ("BatchedVecEnv" if vec_env == "batched" else
                    "SubprocVecEnv" if in_subprocesses else "DummyVecEnv"),
        "timesteps_requested": total,
        "steps": int(model.num_timesteps),
        "wall_time_s": time.perf_counter() - wall_start,
        "learn_time_s": learn_s,
        "steps_per_s": model.num_timesteps / learn_s,
        "stages": [{"scenario": str(s["scenario"]), "start_timesteps": s["start_timesteps"],
                    "started_at_step": start}
                   for s, start in zip(stages, curriculum.actual_starts, strict=True)],
        "episodes": outcomes.episodes,
        "success_rate_last_episodes": outcomes.success_rate(),
        "outcomes_last_episodes": dict(Counter(outcomes.window)),
        "tensorboard": tensorboard,
        "files": {"model": "model.zip",
                  "vecnormalize": "vecnormalize.pkl" if hp["normalize"] else None,
                  "learning_curve": curve.name, "logs": "logs/"},
        "versions": {"python": platform.python_version(),
                     "stable_baselines3": stable_baselines3.__version__,
                     "torch": torch.__version__, "gymnasium": gym.__version__,
                     "numpy": np.__version__},
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "torch_threads": 1},
    }
    (out / "training.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    return model_path


def _load_initial_weights(model, venv, init_model: str | Path, hp: dict[str, Any]) -> None:
    """Copy a saved model's policy weights (and normalisation statistics) into ``model``."""
    from stable_baselines3 import PPO

    path = resolve_model_path(init_model)
    saved = PPO.load(str(path), device="cpu")
    if (saved.observation_space != model.observation_space
            or saved.action_space != model.action_space):
        raise ValueError(f"--init-model {str(path)!r} was trained with other observation or "
                         "action spaces than this configuration's")
    model.policy.load_state_dict(saved.policy.state_dict())
    if hp.get("init_log_std") is not None and hasattr(model.policy, "log_std"):
        import torch

        with torch.no_grad():
            model.policy.log_std.fill_(hp["init_log_std"])
    if hp["normalize"]:
        stats_path = vecnormalize_path(path)
        if stats_path is None:
            raise ValueError(f"--init-model {str(path)!r}: no VecNormalize statistics beside "
                             "it (vecnormalize.pkl or ppo_vecnormalize_<n>_steps.pkl)")
        stats = load_statistics(stats_path)
        venv.obs_rms, venv.ret_rms = stats.obs_rms, stats.ret_rms


# ----------------------------------------------------------------------------- learning curve
def _read_monitor(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lengths, returns, successes) of a Monitor CSV (first line: a JSON comment)."""
    import csv

    if not path.is_file():
        return np.zeros(0), np.zeros(0), np.zeros(0)
    with path.open() as handle:
        handle.readline()
        rows = list(csv.DictReader(handle))
    lengths = np.array([float(r["l"]) for r in rows])
    returns = np.array([float(r["r"]) for r in rows])
    success = np.array([r.get("is_success") in ("True", "1", "1.0") for r in rows], dtype=float)
    return lengths, returns, success


def _rolling_mean(values: np.ndarray, window: int) -> np.ndarray:
    cumulative = np.concatenate([[0.0], np.cumsum(values)])
    index = np.arange(1, values.size + 1)
    start = np.maximum(index - window, 0)
    return (cumulative[index] - cumulative[start]) / (index - start)


def plot_learning_curve(
    stage_monitors: list[tuple[int, Path]], png_path: Path, evaluations: Path | None = None,
    eval_label: str = "eval (deterministic)",
) -> Path:
    """Episode return and success rate vs timesteps from Monitor logs (one per stage,
    each with the timestep its stage began at), plus EvalCallback's results if given."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    steps, returns, success = [], [], []
    for start, path in stage_monitors:
        lengths, stage_returns, stage_success = _read_monitor(path)
        steps.append(start + np.cumsum(lengths))
        returns.append(stage_returns)
        success.append(stage_success)
    x = np.concatenate(steps) if steps else np.zeros(0)
    r = np.concatenate(returns) if returns else np.zeros(0)
    s = np.concatenate(success) if success else np.zeros(0)
    figure = Figure(figsize=(8, 6), constrained_layout=True)
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True)
    window = max(1, min(SUCCESS_WINDOW, x.size))
    if x.size:
        top.plot(x, r, ".", alpha=0.25, markersize=3, label="episode return")
        top.plot(x, _rolling_mean(r, window), label=f"mean of last {window}")
        bottom.plot(x, 100 * _rolling_mean(s, window), label=f"training, last {window} episodes")
    else:
        top.text(0.5, 0.5, "no finished episodes yet", ha="center", transform=top.transAxes)
    if evaluations is not None and Path(evaluations).is_file():
        data = np.load(evaluations)
        if data["timesteps"].size:
            top.errorbar(data["timesteps"], data["results"].mean(axis=1),
                         yerr=data["results"].std(axis=1), fmt="o", label=eval_label)
            if "successes" in data and data["successes"].size:
                bottom.plot(data["timesteps"], 100 * data["successes"].mean(axis=1), "o",
                            label=eval_label)
    for start, _ in stage_monitors[1:]:
        for axis in (top, bottom):
            axis.axvline(start, color="grey", linestyle="--", linewidth=0.8)
    top.set_ylabel("episode return")
    bottom.set_ylabel("success rate (%)")
    bottom.set_ylim(-2, 102)
    bottom.set_xlabel("timesteps")
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(loc="best", fontsize="small")
    figure.suptitle("PPO on MovingPadLanding-v0 (dashed: curriculum stage changes)")
    png_path = Path(png_path)
    figure.savefig(png_path, dpi=100)
    return png_path


# ----------------------------------------------------------------------------- command line


def add_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-land train``."""
    parser.add_argument("--config", required=True,
                        help="PPO hyperparameter YAML, or the name of a packaged one "
                        "(ppo_state, ppo_sensors: configs/examples/); with --backend rllib "
                        "an RLlib recipe (configs/rllib/*.yaml)")
    parser.add_argument("--backend", choices=("sb3", "rllib"), default="sb3",
                        help="sb3: stable-baselines3 in this process (default); rllib: "
                        "RLlib PPO on a local Ray or a cluster (the rllib extra)")
    parser.add_argument("--address", default=None,
                        help="with --backend rllib: the Ray cluster to join, e.g. "
                        "10.0.0.1:6379 (default: RAY_ADDRESS, else a local Ray)")
    parser.add_argument("--timesteps", type=positive_int, default=None,
                        help="total env steps (default: the file's n_timesteps; 2e5 works)")
    parser.add_argument("--n-envs", type=positive_int, default=None,
                        help="parallel envs, one process each (default: the file's n_envs; "
                        f"'auto' there = one per core, {os.cpu_count()} here)")
    parser.add_argument("--out", default=None,
                        help="output folder (default: runs/<config file name>)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of PPO and of the training envs (default: 0)")
    parser.add_argument("--vec-env", choices=VEC_ENVS, default=None,
                        help="subprocess (one process per env), dummy (all envs in this "
                        "process) or batched (the native vector env, in this process); "
                        "default: the file's vec_env, else subprocess")
    parser.add_argument("--init-model", default=None,
                        help="start from this saved model (.zip, with its VecNormalize "
                        "statistics beside it) instead of fresh weights")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def run_train(args: argparse.Namespace) -> int:
    """``uav-land train``: train, then print where everything went; 2 on a bad config."""
    command = "uav-land train " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else None
    if args.backend == "rllib":
        given = (("--n-envs", args.n_envs), ("--vec-env", args.vec_env),
                 ("--init-model", args.init_model))
        sb3_only = [flag for flag, value in given if value is not None]
        if sb3_only:
            print(f"uav-land train: error: {', '.join(sb3_only)} is for --backend sb3; an RLlib "
                  "recipe sets its env runners in resources:", file=sys.stderr)
            return 2
        from baselines.rllib_train import run_train_rllib

        return run_train_rllib(args, command)
    if args.address is not None:
        print("uav-land train: error: --address names a Ray cluster; add --backend rllib",
              file=sys.stderr)
        return 2
    out = args.out or str(Path("runs") / Path(args.config).stem)
    try:
        model_path = train(args.config, args.timesteps, args.n_envs, out, args.seed,
                           progress=not args.no_progress, command=command,
                           init_model=args.init_model, vec_env=args.vec_env)
    except (ValueError, ImportError) as error:
        print(f"uav-land train: error: {error}", file=sys.stderr)
        return 2
    record = json.loads((model_path.parent / "training.json").read_text())
    rate = record["success_rate_last_episodes"]
    print(f"{record['steps']:,} steps in {record['learn_time_s']:.0f} s "
          f"({record['steps_per_s']:,.0f} steps/s, {record['n_envs']} envs); success rate of "
          f"the last {SUCCESS_WINDOW} training episodes: "
          f"{'-' if rate is None else f'{100 * rate:.0f} %'}")
    print(f"wrote {model_path.parent}/ (model.zip, training.json, learning_curve.png, logs/)")
    print(f"evaluate: uav-land evaluate --policy ppo:{model_path}")
    return 0

