"""SB3 ``VecEnv`` adapter of the native batched vector env (``vec_env: batched``).

:class:`BatchedVecEnv` runs :class:`uav_land_env.vector_env.MovingPadLandingVectorEnv`
in same-step autoreset mode and gives what SB3 expects of a ``VecEnv``: stacked
observations, ``dones``, a list of info dicts with ``terminal_observation`` and
``TimeLimit.truncated``, and seeding through :meth:`seed` before :meth:`reset`. It also
does what :func:`baselines.training_envs.make_env` wraps around each single env: the
learner observation (``learner_observation``, ``learner_extras``) and the episode-end
info (:class:`baselines.training_envs.EpisodeEndInfo`).

For the same seeds and actions it returns what a ``DummyVecEnv`` of ``make_env`` envs
returns (observations, rewards, dones and infos; ``tests/baselines`` checks it step by
step), while the physics of all its envs runs vectorised in one process.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from baselines.training_envs import mark_episode_end
from uav_land_env.vector_env import MovingPadLandingVectorEnv
from uav_land_env.wrappers import LearnerFeatures


class BatchedVecEnv(VecEnv):
    """``n_envs`` episodes of one ``env_kwargs`` (a training file's) as one SB3 ``VecEnv``.

    Args:
        env_kwargs: ``gym.make`` arguments of ``MovingPadLanding-v0`` (``scenario``,
            ``obs_mode``, ``tag_source``, ``action_scale``, ``overrides``,
            ``max_episode_steps``) plus ``learner_observation`` and ``learner_extras``.
        n_envs: number of episodes.
    """

    def __init__(self, env_kwargs: Mapping[str, Any], n_envs: int) -> None:
        kwargs = {k: v for k, v in env_kwargs.items() if v is not None}
        self.learner = bool(kwargs.pop("learner_observation", False))
        extras = list(kwargs.pop("learner_extras", None) or [])
        if not kwargs.get("overrides"):
            kwargs.pop("overrides", None)
        self.vector_env = MovingPadLandingVectorEnv(num_envs=n_envs,
                                                    autoreset_mode="same_step", **kwargs)
        single = self.vector_env.envs[0]
        self._features: list[LearnerFeatures] = []
        observation_space = single.observation_space
        if self.learner:
            dt = single.config.sim.control_dt_s
            self._features = [LearnerFeatures(single.obs_mode, dt, extras=extras)
                              for _ in range(n_envs)]
            observation_space = self._features[0].space
        super().__init__(n_envs, observation_space, single.action_space)
        self._keys = list(observation_space.spaces)
        self._seeds: list[int | None] = [None] * n_envs
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> dict[str, np.ndarray]:
        """Reset every episode with the seeds of :meth:`seed` (then unseeded)."""
        self.vector_env.reset(seed=list(self._seeds))
        self._seeds = [None] * self.num_envs
        self.reset_infos = [{} for _ in range(self.num_envs)]
        observations = self.vector_env.episode_observations
        rows = []
        for i, obs in enumerate(observations):
            if self.learner:
                self._features[i].reset()
            rows.append(self._convert(i, obs))
        return self._stack(rows)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict]]:
        actions = self._actions
        if self.learner and actions.shape == (self.num_envs, 4):
            # Heading-frame actions, as LearnerObservation takes them (any other shape:
            # the vector env's own error names it).
            # Each slot's features turn its action into the setpoint and record it.
            actions = np.stack([features.to_world(action) for features, action
                                in zip(self._features, actions, strict=True)])
        infos, finals = self.vector_env.step_episodes(actions)
        venv = self.vector_env
        dones = venv.terminations | venv.truncations
        rows = []
        out_infos = []
        for i in range(self.num_envs):
            info = infos[i]
            if finals[i] is not None:
                final_obs, final_info = finals[i]
                final_info = dict(final_info)
                mark_episode_end(final_info)  # what EpisodeEndInfo does to each env
                final_info["TimeLimit.truncated"] = bool(venv.truncations[i]
                                                         and not venv.terminations[i])
                terminal = self._convert(i, final_obs)
                final_info["terminal_observation"] = terminal
                if self.learner:
                    self._features[i].reset()
                self.reset_infos[i] = info
                info = final_info
            else:
                info = dict(info)
                info["TimeLimit.truncated"] = False
            rows.append(self._convert(i, venv.episode_observations[i]))
            out_infos.append(info)
        return self._stack(rows), venv.rewards.astype(np.float32), dones.copy(), out_infos

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seed the next :meth:`reset`: episode ``i`` gets ``seed + i``."""
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))
        self._seeds = [seed + i for i in range(self.num_envs)]
        return list(self._seeds)

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.vector_env.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for i in self._get_indices(indices):
            setattr(self.vector_env.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self.vector_env.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ helpers
    def _convert(self, i: int, obs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return self._features[i](obs) if self.learner else obs

    def _stack(self, rows: list[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {key: np.stack([row[key] for row in rows]) for key in self._keys}
