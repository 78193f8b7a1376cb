"""The lean vec-env classes give SB3's results bit for bit, with less copying."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

import uav_land_env  # noqa: E402, F401
from baselines.lean_vec_env import LeanDummyVecEnv, LeanVecNormalize  # noqa: E402

NORM_KEYS = ["drone_position_m", "drone_velocity_mps", "relative_position_m", "battery_soc"]


def _factories():
    return [lambda: gym.make("MovingPadLanding-v0", scenario="airborne_random", obs_mode="state",
                             action_scale="normalized", max_episode_steps=40)
            for _ in range(2)]


def _pair(lean: bool):
    venv = (LeanDummyVecEnv if lean else DummyVecEnv)(_factories())
    norm = (LeanVecNormalize if lean else VecNormalize)(
        venv, norm_obs=True, norm_reward=True, clip_obs=10.0, norm_obs_keys=NORM_KEYS)
    norm.seed(7)
    return norm


def test_same_observations_rewards_infos_and_statistics_as_sb3():
    sb3, lean = _pair(False), _pair(True)
    obs_a, obs_b = sb3.reset(), lean.reset()
    rng = np.random.default_rng(0)
    dones_seen = 0
    for _ in range(120):  # three episodes per env: resets and terminal observations too
        actions = rng.uniform(-0.3, 0.3, size=(2, 4)).astype(np.float32)
        obs_a, rew_a, done_a, info_a = sb3.step(actions)
        obs_b, rew_b, done_b, info_b = lean.step(actions)
        assert obs_a.keys() == obs_b.keys()
        for key in obs_a:
            assert np.array_equal(obs_a[key], obs_b[key]), key
            assert obs_a[key].dtype == obs_b[key].dtype
        assert np.array_equal(rew_a, rew_b) and np.array_equal(done_a, done_b)
        for a, b in zip(info_a, info_b, strict=True):
            assert a.keys() == b.keys()
            if "terminal_observation" in a:
                dones_seen += 1
                for key in a["terminal_observation"]:
                    assert np.array_equal(a["terminal_observation"][key],
                                          b["terminal_observation"][key])
    assert dones_seen >= 4
    for key in NORM_KEYS:
        assert np.array_equal(sb3.obs_rms[key].mean, lean.obs_rms[key].mean)
        assert np.array_equal(sb3.obs_rms[key].var, lean.obs_rms[key].var)
        assert sb3.obs_rms[key].count == lean.obs_rms[key].count
    assert np.array_equal(sb3.ret_rms.var, lean.ret_rms.var)
    sb3.close()
    lean.close()


def test_returned_arrays_are_not_shared_with_later_steps():
    lean = _pair(True)
    first = lean.reset()
    kept = {key: value.copy() for key, value in first.items()}
    _, _, _, infos = lean.step(np.zeros((2, 4), dtype=np.float32))
    infos[0]["mine"] = 1
    lean.step(np.zeros((2, 4), dtype=np.float32))
    for key in kept:
        assert np.array_equal(first[key], kept[key]), key
    assert "mine" not in lean.venv.buf_infos[0]
    lean.close()


def test_saved_statistics_load_as_plain_sb3_vecnormalize(tmp_path):
    lean = _pair(True)
    lean.reset()
    lean.step(np.zeros((2, 4), dtype=np.float32))
    path = tmp_path / "vecnormalize.pkl"
    lean.save(str(path))
    with path.open("rb") as handle:
        loaded = pickle.load(handle)
    assert type(loaded) is VecNormalize
    assert np.array_equal(loaded.obs_rms["drone_position_m"].mean,
                          lean.obs_rms["drone_position_m"].mean)
    restored = VecNormalize.load(str(path), DummyVecEnv(_factories()))
    assert restored.norm_obs_keys == NORM_KEYS
    lean.close()
    restored.close()


def test_keys_with_different_counts_update_as_in_sb3():
    sb3, lean = _pair(False), _pair(True)
    sb3.reset()
    lean.reset()
    extra = np.random.default_rng(1).normal(size=(5, 3))
    for norm in (sb3, lean):  # one key has seen more samples than the others
        norm.obs_rms["drone_position_m"].update(extra)
    actions = np.full((2, 4), 0.2, dtype=np.float32)
    for _ in range(10):
        sb3.step(actions)
        lean.step(actions)
    for key in NORM_KEYS:
        assert sb3.obs_rms[key].count == lean.obs_rms[key].count
        assert np.array_equal(sb3.obs_rms[key].mean, lean.obs_rms[key].mean), key
        assert np.array_equal(sb3.obs_rms[key].var, lean.obs_rms[key].var), key
    assert lean.obs_rms["drone_position_m"].count != lean.obs_rms["battery_soc"].count
    sb3.close()
    lean.close()
