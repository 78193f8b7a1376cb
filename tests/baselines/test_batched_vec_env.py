"""The SB3 adapter of the native vector env gives what a DummyVecEnv of make_env gives."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.batched_vec_env import BatchedVecEnv  # noqa: E402
from baselines.lean_vec_env import LeanDummyVecEnv  # noqa: E402
from baselines.training_envs import make_env, make_vec_env  # noqa: E402


def assert_obs_equal(a: dict, b: dict, where) -> None:
    assert set(a) == set(b), where
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=f"{where} {key}")


@pytest.mark.parametrize("learner", [True, False])
def test_batched_vec_env_matches_dummy_vec_env(learner):
    # Airborne starts, strong random setpoints and a short episode limit: crashes,
    # timeouts and their resets all happen within the window.
    kwargs = dict(scenario="airborne_random", obs_mode="sensors", max_episode_steps=100,
                  learner_observation=learner,
                  learner_extras=(["battery_reserve", "last_command", "command_average"]
                                  if learner else None))
    n = 3
    dummy = LeanDummyVecEnv([partial(make_env, kwargs) for _ in range(n)])
    batched = BatchedVecEnv(kwargs, n)
    try:
        assert batched.observation_space == dummy.observation_space
        assert batched.action_space == dummy.action_space
        dummy.seed(11)
        batched.seed(11)
        assert_obs_equal(dummy.reset(), batched.reset(), "reset")
        rng = np.random.default_rng(0)
        outcomes = set()
        for step in range(220):
            actions = rng.uniform(-1.0, 1.0, (n, 4)).astype(np.float32) * [3, 3, 2.5, 0.5]
            actions[:, 2] -= 2.0
            oa, ra, da, ia = dummy.step(actions)
            ob, rb, db, ib = batched.step(actions)
            assert_obs_equal(oa, ob, step)
            np.testing.assert_array_equal(ra, rb)
            assert ra.dtype == rb.dtype
            np.testing.assert_array_equal(da, db)
            for i in range(n):
                assert set(ia[i]) == set(ib[i]), (step, i)
                for key, value in ia[i].items():
                    if key == "terminal_observation":
                        assert_obs_equal(value, ib[i][key], (step, i, key))
                    elif isinstance(value, np.ndarray):
                        np.testing.assert_array_equal(value, ib[i][key])
                    else:
                        assert value == ib[i][key], (step, i, key)
                if da[i]:
                    outcomes.add(ia[i]["outcome"])
                    assert "is_success" in ib[i]
        assert {"timeout", "crashed"} <= outcomes
    finally:
        dummy.close()
        batched.close()


def test_make_vec_env_builds_the_batched_adapter():
    kwargs = dict(scenario="seed_straight", obs_mode="state", learner_observation=True)
    venv = make_vec_env(kwargs, 2, seed=4, vec_env="batched")
    try:
        assert isinstance(venv.venv, BatchedVecEnv)
        obs = venv.reset()
        assert obs["battery_soc"].shape == (2, 1)
        venv.step(np.zeros((2, 4), np.float32))
    finally:
        venv.close()
