"""Teacher-student distillation: a sensor-only PPO policy imitates a privileged teacher.

DAgger (Ross et al., 2011) with a PPO teacher trained on ``state`` observations (truth):
each iteration flies episodes with a mix of teacher and student (the student alone from
the third iteration on), labels every visited state with the action the teacher takes
from :meth:`~uav_land_env.env.MovingPadLandingEnv.privileged_observation`, adds them to
the dataset and fits the student's action mean to the labels (mean squared error on the
normalised actions). The student sees only its ``sensors`` observation, through
VecNormalize statistics of the data it was trained on; the privileged observation is
used for the labels and never reaches it, so the result runs anywhere a sensors policy
does (``uav-land evaluate --policy ppo:OUT``).

The student is an SB3 PPO model built from a ``sensors`` hyperparameter file
(network, normalisation keys, env settings of its last curriculum stage, and the learner
observation if ``env_kwargs.learner_observation`` is on), so
``uav-land train --init-model OUT`` can fine-tune it with PPO.

    uav-land distill --teacher results/models/ppo_state \\
        --config configs/examples/ppo_sensors.yaml --out runs/student

Writes ``model.zip``, ``vecnormalize.pkl`` and ``distill.json`` (command, settings and,
per iteration, samples, episodes and the student's outcomes) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from baselines.action_fit import fit_action_mean
from baselines.arguments import positive_int
from baselines.normalization import normalized, save_statistics
from baselines.policy_loading import load_ppo_policy
from baselines.ppo_config import load_hyperparameters, ppo_kwargs
from baselines.training_envs import RL_EXTRA_HINT, TRAIN_SEED_BASE, make_env, stage_env_kwargs
from uav_land_env.observations import ObservationPacker

#: Episodes are seeded from here on: never the protocol's seeds (0, 1, ...) nor PPO's.
DISTILL_SEED_BASE = TRAIN_SEED_BASE + 500_000


def _teacher_share(iteration: int) -> float:
    """DAgger's beta: the teacher flies every episode first, half next, then none."""
    return {0: 1.0, 1: 0.5}.get(iteration, 0.0)


def distill(
    teacher: str | Path,
    config_path: str | Path,
    out_dir: str | Path,
    iterations: int = 8,
    episodes_per_iteration: int = 40,
    epochs: int = 8,
    batch_size: int = 512,
    learning_rate: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
    command: str | None = None,
) -> Path:
    """Distil ``teacher`` (a ``state`` PPO model) into a ``sensors`` student; returns the
    student's ``model.zip``. The student's settings come from ``config_path``."""
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError(RL_EXTRA_HINT) from error
    wall_start = time.perf_counter()
    hp = load_hyperparameters(config_path)
    env_kwargs = stage_env_kwargs(hp, hp["curriculum"][-1])
    if env_kwargs["obs_mode"] != "sensors":
        raise ValueError(f"{config_path}: the student is a sensors policy; env_kwargs.obs_mode "
                         f"is {env_kwargs['obs_mode']!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    env = make_env(env_kwargs)
    inner = env.unwrapped
    state_space = ObservationPacker("state").space
    teacher_policy = load_ppo_policy(
        teacher, SimpleNamespace(observation_space=state_space, action_space=env.action_space,
                                 unwrapped=inner))
    if teacher_policy.obs_mode != "state":
        raise ValueError(f"--teacher {str(teacher)!r} is a {teacher_policy.obs_mode!r} policy; "
                         "the teacher must be a state policy")
    # The student: an untrained PPO model of the config, with VecNormalize statistics that
    # follow the dataset (updated with each iteration's observations, as in training).
    holder = normalized(DummyVecEnv([lambda: make_env(env_kwargs)]), hp, training=True)
    student = PPO(hp["policy"], holder, device="cpu", seed=seed, verbose=0, **ppo_kwargs(hp))
    policy = student.policy
    optimizer = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    keys = list(env.observation_space.spaces)
    data_obs: dict[str, list[np.ndarray]] = {key: [] for key in keys}
    data_act: list[np.ndarray] = []
    history: list[dict[str, Any]] = []
    episode = 0
    try:
        from tqdm import tqdm

        bar = tqdm(total=iterations * episodes_per_iteration, desc="DAgger episodes",
                   disable=not progress)
        for iteration in range(iterations):
            share = _teacher_share(iteration)
            outcomes: Counter = Counter()
            student_outcomes: Counter = Counter()
            obs_batch: dict[str, list[np.ndarray]] = {key: [] for key in keys}
            for _ in range(episodes_per_iteration):
                by_teacher = bool(rng.random() < share)
                obs, _ = env.reset(seed=DISTILL_SEED_BASE + 1_000 * seed + episode)
                episode += 1
                episode_start = True
                while True:
                    label, _ = teacher_policy.predict(inner.privileged_observation(),
                                                      episode_start=np.array([episode_start]),
                                                      deterministic=True)
                    episode_start = False
                    label = np.clip(label, -1.0, 1.0)
                    for key in keys:
                        obs_batch[key].append(obs[key])
                    data_act.append(label)
                    if by_teacher:
                        action = label
                    else:
                        student_obs = holder.normalize_obs(
                            {key: obs[key][None] for key in keys})
                        action, _ = student.predict(student_obs, deterministic=True)
                        action = action[0]
                    obs, _, terminated, truncated, info = env.step(action)
                    if terminated or truncated:
                        outcome = info.get("outcome", "timeout")
                        outcomes[outcome] += 1
                        if not by_teacher:
                            student_outcomes[outcome] += 1
                        break
                bar.update(1)
            for key in keys:
                batch = np.stack(obs_batch[key])
                data_obs[key].extend(obs_batch[key])
                if key in holder.obs_rms:
                    holder.obs_rms[key].update(batch)
            loss = fit_action_mean(
                policy, optimizer,
                holder.normalize_obs({key: np.stack(data_obs[key]) for key in keys}),
                np.stack(data_act), epochs, batch_size, rng)
            n_student = sum(student_outcomes.values())
            history.append({
                "iteration": iteration, "teacher_share": share, "samples": len(data_act),
                "episodes": episodes_per_iteration, "outcomes": dict(outcomes),
                "student_episodes": n_student,
                "student_success_rate": (student_outcomes["landed"] / n_student
                                         if n_student else None),
                "student_outcomes": dict(student_outcomes), "loss": loss,
            })
            bar.set_postfix(loss=f"{loss:.4f}", student=_rate(student_outcomes))
        bar.close()
    finally:
        env.close()
    with torch.no_grad():
        policy.log_std.fill_(hp.get("init_log_std", -2.3))
    model_path = out / "model.zip"
    student.save(str(model_path))
    save_statistics(holder, out)
    holder.close()
    record = {
        "command": command or f"distill({str(teacher)!r}, {str(config_path)!r})",
        "teacher": str(teacher), "config_path": str(config_path), "env_kwargs": env_kwargs,
        "iterations": iterations, "episodes_per_iteration": episodes_per_iteration,
        "epochs": epochs, "batch_size": batch_size, "learning_rate": learning_rate,
        "seed": seed, "wall_time_s": time.perf_counter() - wall_start, "history": history,
    }
    (out / "distill.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    return model_path


def _rate(outcomes: Counter) -> str:
    n = sum(outcomes.values())
    return "-" if n == 0 else f"{outcomes['landed'] / n:.0%}"


def add_distill_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-land distill`` (and ``python -m baselines.distill``)."""
    parser.add_argument("--teacher", required=True,
                        help="state PPO model (model.zip or its folder), e.g. "
                             "results/models/ppo_state")
    parser.add_argument("--config", required=True,
                        help="sensors hyperparameter YAML (network, normalisation, env), e.g. "
                             "configs/examples/ppo_sensors.yaml")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--iterations", type=positive_int, default=8,
                        help="DAgger iterations (default: 8)")
    parser.add_argument("--episodes", type=positive_int, default=40,
                        help="episodes per iteration (default: 40)")
    parser.add_argument("--epochs", type=positive_int, default=8,
                        help="passes over the dataset per iteration (default: 8)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    return parser


def run_distill(args: argparse.Namespace, command: str | None = None) -> int:
    """Distil, then print where the student went; 2 on a bad teacher, config or path."""
    try:
        path = distill(args.teacher, args.config, args.out, iterations=args.iterations,
                       episodes_per_iteration=args.episodes, epochs=args.epochs,
                       seed=args.seed, command=command)
    except (ValueError, FileNotFoundError, ImportError) as error:
        print(f"distill: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {path.parent}/ (model.zip, vecnormalize.pkl, distill.json)\n"
          f"evaluate: uav-land evaluate --policy ppo:{path.parent}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = add_distill_arguments(argparse.ArgumentParser(
        prog="python -m baselines.distill",
        description="Distil a state PPO teacher into a sensors PPO student (DAgger)."))
    args = parser.parse_args(argv)
    command = "python -m baselines.distill " + " ".join(sys.argv[1:] if argv is None else argv)
    return run_distill(args, command)


if __name__ == "__main__":
    raise SystemExit(main())
