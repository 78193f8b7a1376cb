"""``MovingPadLanding-v0`` as a native Gymnasium ``VectorEnv`` (its ``vector_entry_point``).

::

    import gymnasium as gym
    import uav_land_env  # noqa: F401

    envs = gym.make_vec("MovingPadLanding-v0", num_envs=16,
                        vectorization_mode="vector_entry_point", scenario="circle")
    obs, infos = envs.reset(seed=0)            # episode i is seeded 0 + i
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())

All N episodes live in one process, each in a PyBullet world of its own, and step one
after the other with the single env's own code (no subprocesses, no pipes, no wrappers
per episode). Two faster-looking designs were measured and rejected: computing the
autopilot, motors and drag of all N episodes in numpy was slower than this loop (numpy's
per-call cost, and the cache misses of interleaving N PyBullet worlds), and one PyBullet
world for all episodes couples their contacts through Bullet's solver, so an episode no
longer replays its single-env twin.

**Equality.** Sub-episode ``i`` after ``reset(seed=s)`` is, bit for bit, the episode of
``gym.make("MovingPadLanding-v0", ...)`` reset with seed ``s + i`` and given the same
actions (observations, rewards, terminations, infos), and its later (autoreset) episodes
are the single env's next unseeded resets. The tests compare whole episodes step by step.

**Autoreset** follows Gymnasium 1.x: ``autoreset_mode="next_step"`` (the default; the step
after an episode ends resets it and ignores its action, reward 0) or ``"same_step"`` (the
ended episode's observation and info go to ``infos["final_obs"]`` / ``infos["final_info"]``
and the reset observation is returned at once; what SB3 adapters expect).

**Limits.** No rendering (``render_mode=None``; ``vectorization_mode="sync"`` renders),
and every episode flies one scenario.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from uav_land_env.config import EnvConfig, load_config
from uav_land_env.env import DEFAULT_MAX_EPISODE_STEPS, MovingPadLandingEnv

__all__ = ["MovingPadLandingVectorEnv"]

_AUTORESET_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
                    AutoresetMode.NEXT_STEP.value: AutoresetMode.NEXT_STEP,
                    AutoresetMode.SAME_STEP.value: AutoresetMode.SAME_STEP}


class MovingPadLandingVectorEnv(VectorEnv):
    """N ``MovingPadLanding-v0`` episodes stepped together in one PyBullet client.

    Args:
        num_envs: number of episodes, at least 1.
        scenario, obs_mode, tag_source, overrides, config, action_scale: as for
            ``gym.make("MovingPadLanding-v0", ...)``; every episode gets the same.
        max_episode_steps: truncation, as ``gym.make``'s ``TimeLimit`` (default 2400).
        autoreset_mode: ``"next_step"`` (default) or ``"same_step"``.
        render_mode: must be ``None``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Path | Mapping[str, Any] = "seed_straight",
        obs_mode: str = "sensors",
        tag_source: str = "geometric",
        overrides: Mapping[str, Any] | None = None,
        config: EnvConfig | None = None,
        action_scale: str = "physical",
        max_episode_steps: int | None = DEFAULT_MAX_EPISODE_STEPS,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise TypeError(f"num_envs must be an int, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        if max_episode_steps is not None and (
                isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int)
                or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be a positive int or None, got "
                             f"{max_episode_steps!r}")
        mode = _AUTORESET_MODES.get(autoreset_mode) if isinstance(autoreset_mode, str) \
            else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be 'next_step' or 'same_step' (or the "
                             f"AutoresetMode members), got {autoreset_mode!r}")
        if render_mode is not None:
            raise ValueError(f"the batched vector env renders nothing (render_mode=None); got "
                             f"render_mode={render_mode!r}; use gym.make_vec(..., "
                             "vectorization_mode='sync') for rendered episodes")
        if config is None:
            config = load_config(scenario, overrides)
        elif overrides:
            raise ValueError("pass either config or overrides, not both")
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = None
        self.max_episode_steps = max_episode_steps
        self.config = config
        # The spec gym.make gives the unwrapped env: the limit lives in its TimeLimit, so the
        # env draws each episode's rover path for the default length.
        spec = copy.deepcopy(gym.spec("MovingPadLanding-v0"))
        spec.max_episode_steps = None
        self.envs: list[MovingPadLandingEnv] = []
        for _ in range(self.num_envs):
            env = MovingPadLandingEnv(obs_mode=obs_mode, tag_source=tag_source, config=config,
                                      action_scale=action_scale)
            env.spec = spec
            self.envs.append(env)
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._observations = create_empty_array(self.single_observation_space, self.num_envs)
        self._env_obs: list[Any] = [None] * self.num_envs
        self._rewards = np.zeros(self.num_envs, dtype=np.float64)
        self._terminations = np.zeros(self.num_envs, dtype=np.bool_)
        self._truncations = np.zeros(self.num_envs, dtype=np.bool_)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._has_reset = False
        self._closed = False

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every episode; an int ``seed`` seeds episode ``i`` with ``seed + i``."""
        self._check_open()
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int, None or a list of num_envs="
                                 f"{self.num_envs} seeds; got {len(seeds)} seeds")
        super().reset(seed=None)
        infos: dict[str, Any] = {}
        for i, env in enumerate(self.envs):
            self._env_obs[i], info = env.reset(seed=seeds[i], options=options)
            infos = self._add_info(infos, info, i)
        self._terminations[:] = False
        self._truncations[:] = False
        self._autoreset[:] = False
        self._elapsed[:] = 0
        self._has_reset = True
        self._observations = concatenate(self.single_observation_space, self._env_obs,
                                         self._observations)
        return copy.deepcopy(self._observations), infos

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every running episode; (next-step mode) reset the ones that ended."""
        step_infos, finals = self.step_episodes(actions)
        infos: dict[str, Any] = {}
        for i, info in enumerate(step_infos):
            if finals[i] is not None:
                final_obs, final_info = finals[i]
                infos = self._add_info(infos, {"final_obs": final_obs, "final_info": final_info},
                                       i)
            infos = self._add_info(infos, info, i)
        self._observations = concatenate(self.single_observation_space, self._env_obs,
                                         self._observations)
        return (copy.deepcopy(self._observations), self._rewards.copy(),
                self._terminations.copy(), self._truncations.copy(), infos)

    def step_episodes(
        self, actions: Any
    ) -> tuple[list[dict[str, Any]], list[tuple[dict[str, np.ndarray], dict[str, Any]] | None]]:
        """:meth:`step` without the batching of observations and infos (for adapters).

        Returns each episode's info and, in same-step mode, ``(final_obs, final_info)`` of
        the episodes that ended (else ``None``). The episodes' observations are then in
        :attr:`episode_observations`, the rewards and flags in :attr:`rewards`,
        :attr:`terminations` and :attr:`truncations`.
        """
        self._check_open()
        if not self._has_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        actions = np.asarray(actions)
        expected = (self.num_envs, *self.single_action_space.shape)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected} (num_envs, 4), got "
                             f"{actions.shape}")
        stepping = np.flatnonzero(~self._autoreset).tolist()
        # Every action is checked before any episode moves.
        valid = {i: self.envs[i]._validate_action(actions[i]) for i in stepping}
        pending = {}
        for i in stepping:
            pending[i] = self.envs[i]._begin_step(valid[i])
            self.envs[i]._sim.advance()
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
        infos: list[dict[str, Any]] = []
        finals: list[tuple[dict[str, np.ndarray], dict[str, Any]] | None] = []
        for i, env in enumerate(self.envs):
            final = None
            if i not in pending:  # next-step autoreset: this step resets the episode
                self._env_obs[i], info = env.reset()
                self._rewards[i] = 0.0
                self._terminations[i] = self._truncations[i] = False
                self._elapsed[i] = 0
            else:
                obs, reward, terminated, _, info = env._end_step(*pending[i])
                self._elapsed[i] += 1
                # gym.make's TimeLimit: truncated once the step count reaches the limit.
                truncated = bool(self.max_episode_steps is not None
                                 and self._elapsed[i] >= self.max_episode_steps)
                self._env_obs[i], self._rewards[i] = obs, reward
                self._terminations[i], self._truncations[i] = terminated, truncated
                if same_step and (terminated or truncated):
                    final = (obs, info)
                    self._env_obs[i], info = env.reset()
                    self._elapsed[i] = 0
            infos.append(info)
            finals.append(final)
        self._autoreset = (self._terminations | self._truncations) & (not same_step)
        return infos, finals

    @property
    def episode_observations(self) -> list[dict[str, np.ndarray]]:
        """Each episode's latest observation (what :meth:`step` batches), not copied."""
        return self._env_obs

    @property
    def rewards(self) -> np.ndarray:
        """The last step's rewards."""
        return self._rewards

    @property
    def terminations(self) -> np.ndarray:
        """The last step's terminations."""
        return self._terminations

    @property
    def truncations(self) -> np.ndarray:
        """The last step's truncations."""
        return self._truncations

    def close_extras(self, **kwargs: Any) -> None:
        """Release the episodes' PyBullet clients."""
        if not self._closed:
            self._closed = True
            for env in self.envs:
                env.close()

    # ------------------------------------------------------------------ helpers
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the vector env is closed; create a new one")

    def __repr__(self) -> str:
        return f"MovingPadLandingVectorEnv(num_envs={self.num_envs})"
