"""Leaner drop-ins for SB3's ``DummyVecEnv`` and ``VecNormalize`` (same results, less copying).

With 2 envs on 2 cores PPO spends a fifth of its time outside the simulation and the
network, in SB3's defensive copies and per-key statistics (profile of 8 k training
steps on ``state`` observations): ``DummyVecEnv`` deep-copies every info dict and the
observation buffer each step, ``VecNormalize`` deep-copies the observation again and
calls ``np.mean``/``np.var`` once per observation key (11 keys).

:class:`LeanDummyVecEnv` copies the observation arrays and each info dict one level deep
(the env builds a fresh info dict per step, so nothing is shared with a later step), and
:class:`LeanVecNormalize` updates all the keys' running statistics from one batched mean
and variance. Both give bit-identical observations, rewards, infos and statistics to
SB3's classes (``tests/baselines/test_lean_vec_env.py`` checks it step by step), and a
saved :class:`LeanVecNormalize` unpickles as a plain SB3 ``VecNormalize``, so saved
statistics load without this module.
"""

from __future__ import annotations

import copyreg

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize


class LeanDummyVecEnv(DummyVecEnv):
    """``DummyVecEnv`` with one-level copies instead of ``deepcopy`` of obs and infos."""

    def step_wait(self):
        # SB3 2.x DummyVecEnv.step_wait, with one-level copies of the infos.
        for env_idx in range(self.num_envs):
            obs, self.buf_rews[env_idx], terminated, truncated, info = self.envs[env_idx].step(
                self.actions[env_idx]
            )
            self.buf_dones[env_idx] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[env_idx]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[env_idx] = self.envs[env_idx].reset()
            self.buf_infos[env_idx] = info
            self._save_obs(env_idx, obs)
        return (self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones),
                [dict(info) for info in self.buf_infos])

    def _obs_from_buf(self):
        if self.keys == [None]:
            return self.buf_obs[None].copy()
        return {key: self.buf_obs[key].copy() for key in self.keys}


class LeanVecNormalize(VecNormalize):
    """``VecNormalize`` with batched statistics updates and no ``deepcopy``."""

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.old_obs = obs
        self.old_reward = rewards
        if self.training and self.norm_obs:
            if isinstance(obs, dict) and isinstance(self.obs_rms, dict):
                self._update_dict_statistics(obs)
            else:
                self.obs_rms.update(obs)
        obs = self.normalize_obs(obs)
        if self.training:
            self._update_reward(rewards)
        rewards = self.normalize_reward(rewards)
        for idx, done in enumerate(dones):
            if done and "terminal_observation" in infos[idx]:
                infos[idx]["terminal_observation"] = self.normalize_obs(
                    infos[idx]["terminal_observation"])
        self.returns[dones] = 0
        return obs, rewards, dones, infos

    def _update_dict_statistics(self, obs: dict[str, np.ndarray]) -> None:
        # One mean and one variance over every key's columns: the per-column results are
        # the ones RunningMeanStd.update computes key by key (axis-0 reductions never mix
        # columns), for one numpy call instead of one per key.
        keys = list(self.obs_rms)
        n = obs[keys[0]].shape[0]
        columns = [obs[key].reshape(n, -1) for key in keys]
        stacked = np.concatenate(columns, axis=1)
        batch_mean, batch_var = np.mean(stacked, axis=0), np.var(stacked, axis=0)
        stats = [self.obs_rms[key] for key in keys]
        # RunningMeanStd.update_from_moments, elementwise over all keys at once; each
        # column carries its key's count, so keys updated apart still come out right.
        sizes = [block.shape[1] for block in columns]
        count = np.repeat([rms.count for rms in stats], sizes)
        mean = np.concatenate([rms.mean.reshape(-1) for rms in stats])
        var = np.concatenate([rms.var.reshape(-1) for rms in stats])
        delta = batch_mean - mean
        tot_count = count + n
        new_mean = mean + delta * n / tot_count
        m_a = var * count
        m_b = batch_var * n
        m_2 = m_a + m_b + np.square(delta) * count * n / (count + n)
        new_var = m_2 / (count + n)
        start = 0
        for rms, size in zip(stats, sizes, strict=True):
            stop = start + size
            rms.mean = new_mean[start:stop].reshape(rms.mean.shape)
            rms.var = new_var[start:stop].reshape(rms.var.shape)
            rms.count = n + rms.count
            start = stop

    def normalize_obs(self, obs):
        if not isinstance(obs, dict):
            return super().normalize_obs(obs)
        out = {key: np.array(value, copy=True) for key, value in obs.items()}
        if self.norm_obs:
            for key in self.norm_obs_keys:
                out[key] = self._normalize_obs(obs[key], self.obs_rms[key]).astype(np.float32)
        return out

    def __reduce_ex__(self, protocol):
        # Pickle as SB3's own class: saved statistics load with VecNormalize.load anywhere.
        return (copyreg._reconstructor, (VecNormalize, object, None), self.__getstate__())
