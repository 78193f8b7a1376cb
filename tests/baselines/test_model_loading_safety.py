"""Model folders are code (issue 14, item 6): normalisation statistics load without pickle
where they can, and the pickle fallback for old models says that it runs code. Also: the
frozen normaliser that policies act through is SB3's ``normalize_obs``, bit for bit."""

from __future__ import annotations

import pickle
import shutil
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

import uav_land_env  # noqa: E402, F401  (registers the env)
from baselines.cli import main  # noqa: E402
from baselines.normalization import (  # noqa: E402
    FrozenNormalizer,
    load_statistics,
    read_statistics_npz,
    save_statistics,
    vecnormalize_path,
    write_statistics_npz,
)
from baselines.policy_loading import load_ppo_policy  # noqa: E402

SHIPPED = Path(__file__).resolve().parents[2] / "results" / "models" / "ppo_state"


class _Crafted:
    """A pickle that writes a marker file when loaded: what a hostile model folder ships."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return exec, (f"import pathlib; pathlib.Path({str(self.marker)!r}).write_text('ran')",)


def _crafted_pickle(path: Path, marker: Path) -> None:
    path.write_bytes(pickle.dumps(_Crafted(marker)))


def _trained_normalizer(flat: bool = False, **kwargs) -> VecNormalize:
    """A VecNormalize with statistics from a few random steps of the real env."""
    def make() -> gym.Env:
        env = gym.make("MovingPadLanding-v0", obs_mode="state", max_episode_steps=20)
        return gym.wrappers.FlattenObservation(env) if flat else env

    normalizer = VecNormalize(DummyVecEnv([make]), **kwargs)
    normalizer.seed(0)
    normalizer.reset()
    for _ in range(25):
        normalizer.step(np.array([normalizer.action_space.sample()]))
    return normalizer


def _assert_same_normalisation(a, b, observation) -> None:
    _assert_same_observation(a.normalize_obs(observation), b.normalize_obs(observation))


def _assert_same_observation(x, y) -> None:
    if isinstance(x, dict):
        assert x.keys() == y.keys()
        for key in x:
            assert x[key].dtype == y[key].dtype
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
    else:
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)


def test_a_crafted_pickle_is_not_loaded_when_the_npz_exists(tmp_path: Path) -> None:
    normalizer = _trained_normalizer()
    pkl, npz = save_statistics(normalizer, tmp_path)
    assert (pkl, npz) == (tmp_path / "vecnormalize.pkl", tmp_path / "vecnormalize.npz")
    marker = tmp_path / "ran.txt"
    _crafted_pickle(pkl, marker)
    found = vecnormalize_path(tmp_path / "model.zip")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no pickle warning either: the pickle is not read
        loaded = load_statistics(found)
    assert not marker.exists()
    assert not loaded.training and not loaded.norm_reward
    observation = normalizer.get_original_obs()
    _assert_same_normalisation(loaded, normalizer, observation)


def test_the_pickle_fallback_warns_that_it_runs_code(tmp_path: Path) -> None:
    marker = tmp_path / "ran.txt"
    _crafted_pickle(tmp_path / "vecnormalize.pkl", marker)
    with pytest.warns(UserWarning, match=r"vecnormalize\.pkl: loading VecNormalize statistics "
                                         r"from a pickle, which runs any code"):
        with pytest.raises(AttributeError):  # exec returned None: no statistics
            load_statistics(tmp_path / "vecnormalize.pkl")
    assert marker.read_text() == "ran"  # what the warning is about


@pytest.mark.parametrize("kwargs", [
    {},
    {"norm_obs_keys": ["drone_position_m", "relative_velocity_mps"], "clip_obs": 3.0,
     "epsilon": 1e-4},
    {"flat": True},
    {"norm_obs": False},
])
def test_the_npz_round_trips_every_normaliser(tmp_path: Path, kwargs: dict) -> None:
    normalizer = _trained_normalizer(**kwargs)
    pkl, npz = save_statistics(normalizer, tmp_path / "vecnormalize.pkl")
    from_pickle, from_npz = pickle.loads(pkl.read_bytes()), read_statistics_npz(npz)
    for name in ("norm_obs", "norm_obs_keys", "clip_obs", "clip_reward", "gamma", "epsilon"):
        assert getattr(from_npz, name) == getattr(from_pickle, name), name
    if from_pickle.norm_obs:
        rms = from_pickle.obs_rms
        pairs = ([(rms[k], from_npz.obs_rms[k]) for k in rms] if isinstance(rms, dict)
                 else [(rms, from_npz.obs_rms)])
        for a, b in [*pairs, (from_pickle.ret_rms, from_npz.ret_rms)]:
            np.testing.assert_array_equal(a.mean, b.mean)
            np.testing.assert_array_equal(a.var, b.var)
            assert a.count == b.count
    _assert_same_normalisation(from_npz, from_pickle, normalizer.get_original_obs())


def test_a_real_model_acts_the_same_from_the_npz(tmp_path: Path) -> None:
    old, new = tmp_path / "old", tmp_path / "new"
    for folder in (old, new):
        folder.mkdir()
        for name in ("model.zip", "vecnormalize.pkl"):
            shutil.copyfile(SHIPPED / name, folder / name)
    with (SHIPPED / "vecnormalize.pkl").open("rb") as handle:
        write_statistics_npz(pickle.load(handle), new / "vecnormalize.npz")
    _crafted_pickle(new / "vecnormalize.pkl", tmp_path / "ran.txt")

    # The shipped model reads the learner observation (with the optional features its
    # saved space names): give it that directly, so the normalisers can be compared on the
    # observations they normalise.
    from stable_baselines3 import PPO

    from uav_land_env.wrappers import LearnerObservation, learner_extras_of

    extras = learner_extras_of(PPO.load(SHIPPED / "model.zip", device="cpu").observation_space)
    env = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="state"), extras=extras)
    with pytest.warns(UserWarning, match="old.vecnormalize.pkl"):
        from_pickle = load_ppo_policy(old, env)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        from_npz = load_ppo_policy(new, env)
    assert not (tmp_path / "ran.txt").exists()
    obs, _ = env.reset(seed=3)
    start = np.array([True])
    for _ in range(20):
        _assert_same_normalisation(from_npz.normalizer, from_pickle.normalizer, obs)
        a, _ = from_pickle.predict(obs, episode_start=start, deterministic=True)
        b, _ = from_npz.predict(obs, episode_start=start, deterministic=True)
        np.testing.assert_array_equal(a, b)
        obs, *_ = env.step(a)
        start = np.array([False])
    env.close()


def test_a_lone_npz_is_found_and_a_broken_one_named(tmp_path: Path) -> None:
    write_statistics_npz(_trained_normalizer(), tmp_path / "vecnormalize.npz")
    assert vecnormalize_path(tmp_path / "model.zip") == tmp_path / "vecnormalize.npz"
    assert load_statistics(tmp_path / "vecnormalize.npz").obs_rms
    broken = tmp_path / "broken" / "vecnormalize.npz"
    broken.parent.mkdir()
    broken.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"broken.vecnormalize\.npz is not a readable"):
        load_statistics(broken)
    np.savez(broken, meta=np.array([object()], dtype=object))  # a pickle inside: refused
    with pytest.raises(ValueError, match="not a readable"):
        load_statistics(broken)


def test_evaluate_help_says_a_model_folder_is_code(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "a model folder is code" in text
    assert "can run any command; load only models you trust" in text


@pytest.mark.parametrize("kwargs", [
    {},
    {"norm_obs_keys": ["drone_position_m", "relative_velocity_mps"], "clip_obs": 0.5,
     "epsilon": 1e-4},
    {"norm_obs_keys": []},
    {"flat": True},
    {"norm_obs": False},
])
def test_the_frozen_normaliser_normalises_as_sb3_does(kwargs: dict) -> None:
    normalizer = _trained_normalizer(**kwargs)
    frozen = FrozenNormalizer(normalizer)
    batch = normalizer.get_original_obs()
    single = ({key: value[0] for key, value in batch.items()} if isinstance(batch, dict)
              else batch[0])
    for obs in (batch, single):
        before = ({k: v.copy() for k, v in obs.items()} if isinstance(obs, dict)
                  else obs.copy())
        _assert_same_normalisation(frozen, normalizer, obs)
        _assert_same_observation(obs, before)  # the input is left alone


def test_the_frozen_normaliser_keeps_the_statistics_it_was_built_with() -> None:
    normalizer = _trained_normalizer()
    frozen = FrozenNormalizer(normalizer)
    obs = normalizer.get_original_obs()
    expected = normalizer.normalize_obs(obs)
    for _ in range(5):  # the running statistics move on
        normalizer.step(np.array([normalizer.action_space.sample()]))
    moved = normalizer.normalize_obs(obs)
    assert not np.array_equal(moved["drone_position_m"], expected["drone_position_m"])
    _assert_same_observation(frozen.normalize_obs(obs), expected)
    _assert_same_observation(FrozenNormalizer(normalizer).normalize_obs(obs), moved)
