"""The frozen normaliser that policies act through is SB3's ``normalize_obs``, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

import uav_land_env  # noqa: E402, F401  (registers the env)
from baselines.normalization import FrozenNormalizer  # noqa: E402


def _trained(flat: bool = False, **kwargs) -> VecNormalize:
    def make() -> gym.Env:
        env = gym.make("MovingPadLanding-v0", obs_mode="state", max_episode_steps=20)
        return gym.wrappers.FlattenObservation(env) if flat else env

    normalizer = VecNormalize(DummyVecEnv([make]), **kwargs)
    normalizer.seed(0)
    normalizer.reset()
    for _ in range(25):
        normalizer.step(np.array([normalizer.action_space.sample()]))
    return normalizer


def _assert_equal(x, y) -> None:
    if isinstance(y, dict):
        assert x.keys() == y.keys()
        for key in y:
            assert x[key].dtype == y[key].dtype, key
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
    else:
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kwargs", [
    {},
    {"norm_obs_keys": ["drone_position_m", "relative_velocity_mps"], "clip_obs": 0.5,
     "epsilon": 1e-4},
    {"norm_obs_keys": []},
    {"flat": True},
    {"norm_obs": False},
])
def test_it_normalises_as_sb3_does(kwargs: dict) -> None:
    normalizer = _trained(**kwargs)
    frozen = FrozenNormalizer(normalizer)
    batch = normalizer.get_original_obs()
    single = ({key: value[0] for key, value in batch.items()} if isinstance(batch, dict)
              else batch[0])
    for obs in (batch, single):
        before = ({k: v.copy() for k, v in obs.items()} if isinstance(obs, dict)
                  else obs.copy())
        _assert_equal(frozen.normalize_obs(obs), normalizer.normalize_obs(obs))
        _assert_equal(obs, before)  # the input is left alone


def test_it_keeps_the_statistics_it_was_built_with() -> None:
    normalizer = _trained()
    frozen = FrozenNormalizer(normalizer)
    obs = normalizer.get_original_obs()
    expected = normalizer.normalize_obs(obs)
    for _ in range(5):  # the running statistics move on
        normalizer.step(np.array([normalizer.action_space.sample()]))
    moved = normalizer.normalize_obs(obs)
    assert not np.array_equal(moved["drone_position_m"], expected["drone_position_m"])
    _assert_equal(frozen.normalize_obs(obs), expected)
    _assert_equal(FrozenNormalizer(normalizer).normalize_obs(obs), moved)
