"""The environments that PPO training, distillation and imitation build.

``env_kwargs`` here are a validated hyperparameter file's (:mod:`baselines.ppo_config`):
``gym.make`` arguments of ``MovingPadLanding-v0`` (``obs_mode``, ``scenario``,
``tag_source``, ``action_scale``, ``overrides``, ``max_episode_steps``) plus
``learner_observation`` (wrap the env in
:class:`uav_land_env.wrappers.LearnerObservation`). :func:`stage_env_kwargs` and
:func:`eval_env_kwargs` derive them for one curriculum stage and for the evaluation
callback; :func:`make_env` builds one env, :func:`make_vec_env` a monitored VecEnv.

Seeds: training envs are seeded from :data:`TRAIN_SEED_BASE` on and the evaluation
callback from :data:`EVAL_SEED_BASE` on, so neither replays the protocol's episodes
(``baselines.evaluate`` seeds episode ``i`` with ``i``).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym

from uav_land_env import ENV_ID

RL_EXTRA_HINT = "PPO training and loading need stable-baselines3 and torch: pip install -e '.[rl]'"
TRAIN_SEED_BASE = 1_000_000
EVAL_SEED_BASE = 1_000_000_000


def mark_episode_end(info: dict[str, Any]) -> None:
    """Put ``is_success`` and ``outcome`` in an episode's last info (a timeout's too)."""
    info["is_success"] = bool(info.get("is_success", False))
    info.setdefault("outcome", "timeout")


class EpisodeEndInfo(gym.Wrapper):
    """Puts ``is_success`` and ``outcome`` in every episode's last info (timeouts too).

    The env reports them only on termination; Monitor's ``info_keywords`` need them on
    truncation as well.
    """

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            mark_episode_end(info)
        return obs, reward, terminated, truncated, info


def make_env(env_kwargs: Mapping[str, Any]) -> gym.Env:
    """One env from ``env_kwargs``: ``gym.make`` of the env id (``None`` values and empty
    ``overrides`` left out), in :class:`~uav_land_env.wrappers.LearnerObservation` if
    ``learner_observation`` is true (with ``learner_extras``), in :class:`EpisodeEndInfo`."""
    import uav_land_env  # noqa: F401  (registers the id in subprocesses)

    kwargs = {k: v for k, v in env_kwargs.items() if v is not None}
    learner = bool(kwargs.pop("learner_observation", False))
    extras = list(kwargs.pop("learner_extras", None) or [])
    if not kwargs.get("overrides"):
        kwargs.pop("overrides", None)
    env = gym.make(ENV_ID, **kwargs)
    if learner:
        from uav_land_env.wrappers import LearnerObservation

        env = LearnerObservation(env, extras=extras)
    return EpisodeEndInfo(env)


def make_vec_env(
    env_kwargs: Mapping[str, Any], n_envs: int, seed: int, subprocess: bool = True,
    monitor_file: str | Path | None = None, vec_env: str | None = None,
):
    """``n_envs`` envs of :func:`make_env` in a SubprocVecEnv (a lean DummyVecEnv for one
    env or ``subprocess=False``; with ``vec_env="batched"`` the native vector env's SB3
    adapter, :class:`baselines.batched_vec_env.BatchedVecEnv`, which gives the same), in a
    VecMonitor that logs ``is_success`` (to ``monitor_file`` if given); env ``i``'s first
    reset uses ``seed + i``."""
    try:
        from stable_baselines3.common.vec_env import SubprocVecEnv, VecMonitor

        from baselines.lean_vec_env import LeanDummyVecEnv
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError(RL_EXTRA_HINT) from error
    if vec_env == "batched":
        from baselines.batched_vec_env import BatchedVecEnv

        venv = BatchedVecEnv(env_kwargs, n_envs)
    else:
        factories = [partial(make_env, dict(env_kwargs)) for _ in range(n_envs)]
        # LeanDummyVecEnv: SB3's DummyVecEnv without its deep copies (same results).
        venv = (SubprocVecEnv(factories) if subprocess and n_envs > 1
                else LeanDummyVecEnv(factories))
    if monitor_file is not None:
        Path(monitor_file).parent.mkdir(parents=True, exist_ok=True)
    venv = VecMonitor(venv, str(monitor_file) if monitor_file else None,
                      info_keywords=("is_success",))
    venv.seed(seed)
    return venv


def stage_env_kwargs(hp: Mapping[str, Any], stage: Mapping[str, Any]) -> dict[str, Any]:
    """The env of one curriculum stage: ``hp["env_kwargs"]`` with the stage's scenario,
    overrides and episode limit."""
    return {**hp["env_kwargs"], "scenario": stage["scenario"], "overrides": stage["overrides"],
            "max_episode_steps": stage["max_episode_steps"]}


def eval_env_kwargs(hp: Mapping[str, Any]) -> dict[str, Any]:
    """The evaluation callback's env: ``eval_scenario`` with the file's ``env_kwargs`` if
    set, else the last curriculum stage's."""
    if "eval_scenario" in hp:
        return {**hp["env_kwargs"], "scenario": hp["eval_scenario"]}
    return stage_env_kwargs(hp, hp["curriculum"][-1])
