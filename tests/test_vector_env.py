"""The native vector env: Gymnasium API, autoreset, and equality with the single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

import uav_land_env  # noqa: F401
from controllers.reference_policy import ReferencePolicy
from uav_land_env.vector_env import MovingPadLandingVectorEnv

ENV_ID = "MovingPadLanding-v0"


def make_vec(n: int, **kwargs) -> MovingPadLandingVectorEnv:
    return gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def fly_reference(envs: MovingPadLandingVectorEnv, seed: int, steps: int):
    """Reference-policy actions on the vector env; per episode slot: actions, observations,
    rewards, flags and infos, step by step."""
    n = envs.num_envs
    policy = ReferencePolicy.for_env(envs.envs[0])
    obs, _ = envs.reset(seed=seed)
    starts = np.ones(n, dtype=bool)
    ended = np.zeros(n, dtype=bool)
    records = []
    for _ in range(steps):
        actions, _ = policy.predict(obs, episode_start=starts)
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        records.append((actions, obs, rewards, terminated, truncated, infos))
        # Next-step autoreset: the step after an end resets, so its observation starts anew.
        starts = ended.copy()
        ended = terminated | truncated
    return records


def replay_single(scenario: str, seed: int, actions: list[np.ndarray], **kwargs):
    """The same actions in one gym.make env, with the vector env's reset rule."""
    env = gym.make(ENV_ID, scenario=scenario, **kwargs)
    env.reset(seed=seed)
    out, ended = [], False
    for action in actions:
        if ended:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
            ended = False
            continue
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info))
        ended = terminated or truncated
    env.close()
    return out


def test_make_vec_builds_the_native_vector_env():
    envs = make_vec(3, scenario="circle", obs_mode="state")
    try:
        assert isinstance(envs, MovingPadLandingVectorEnv)
        assert isinstance(envs, VectorEnv)
        assert envs.num_envs == 3
        assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        assert envs.action_space.shape == (3, 4)
        obs, infos = envs.reset(seed=0)
        assert envs.observation_space.contains(obs)
        assert obs["battery_soc"].shape == (3, 1)
        obs, rewards, terminated, truncated, infos = envs.step(np.zeros((3, 4), np.float32))
        assert rewards.shape == terminated.shape == truncated.shape == (3,)
        assert envs.observation_space.contains(obs)
    finally:
        envs.close()


@pytest.mark.parametrize("scenario", ["airborne_random", "seed_straight"])
def test_every_slot_replays_the_single_env_bit_for_bit(scenario):
    # The reference policy lands the airborne starts within the window (contacts, the end
    # of an episode, its autoreset and a second episode); seed_straight adds the ground
    # start and take-off.
    n, seed, steps = 3, 40, 345 if scenario == "airborne_random" else 150
    envs = make_vec(n, scenario=scenario, obs_mode="sensors")
    try:
        records = fly_reference(envs, seed, steps)
    finally:
        envs.close()
    ends = 0
    for i in range(n):
        single = replay_single(scenario, seed + i, [r[0][i] for r in records],
                               obs_mode="sensors")
        for step, (record, twin) in enumerate(zip(records, single, strict=True)):
            _, obs, rewards, terminated, truncated, infos = record
            t_obs, t_reward, t_term, t_trunc, t_info = twin
            for key, value in t_obs.items():
                np.testing.assert_array_equal(obs[key][i], value,
                                              err_msg=f"slot {i} step {step} {key}")
            assert rewards[i] == t_reward, (i, step)
            assert (terminated[i], truncated[i]) == (t_term, t_trunc), (i, step)
            if "outcome" in t_info:
                assert infos["outcome"][i] == t_info["outcome"]
                assert infos["_outcome"][i]
                ends += 1
    if scenario == "airborne_random":
        assert ends == n  # every slot landed and began a second episode in the window


def single_env_second_reset(seed: int, steps: int, **kwargs) -> dict[str, np.ndarray]:
    """A single env's observation after ``steps`` zero actions and an unseeded reset."""
    env = gym.make(ENV_ID, **kwargs)
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(np.zeros(4, np.float32))
    obs, _ = env.reset()
    env.close()
    return obs


def test_same_step_autoreset_reports_the_final_observation():
    kwargs = dict(scenario="seed_straight", obs_mode="state")
    envs = MovingPadLandingVectorEnv(2, max_episode_steps=5, autoreset_mode="same_step",
                                     **kwargs)
    try:
        envs.reset(seed=3)
        for _ in range(4):
            _, _, _, truncated, infos = envs.step(np.zeros((2, 4), np.float32))
            assert not truncated.any() and "final_obs" not in infos
        obs, _, terminated, truncated, infos = envs.step(np.zeros((2, 4), np.float32))
        assert truncated.all() and not terminated.any()
        assert infos["_final_obs"].all()
        assert set(infos["final_obs"][0]) == set(obs)
        # The returned observation is already the next episode's first one.
        for i in range(2):
            twin = single_env_second_reset(3 + i, 5, **kwargs)
            for key, value in twin.items():
                np.testing.assert_array_equal(obs[key][i], value, err_msg=key)
        # The next step flies the new episode (no reset step in same-step mode).
        _, rewards, _, truncated, _ = envs.step(np.zeros((2, 4), np.float32))
        assert not truncated.any() and np.all(rewards != 0.0)
    finally:
        envs.close()


def test_next_step_autoreset_ignores_the_action_and_resets():
    kwargs = dict(scenario="seed_straight", obs_mode="state")
    envs = make_vec(2, max_episode_steps=3, **kwargs)
    try:
        envs.reset(seed=5)
        for _ in range(3):
            _, _, _, truncated, _ = envs.step(np.zeros((2, 4), np.float32))
        assert truncated.all()
        climb = np.tile(np.array([0.0, 0.0, 2.0, 0.0], np.float32), (2, 1))
        obs, rewards, terminated, truncated, _ = envs.step(climb)
        assert not truncated.any() and not terminated.any()
        np.testing.assert_array_equal(rewards, [0.0, 0.0])
        for i in range(2):  # the reset observation, untouched by the ignored climb
            twin = single_env_second_reset(5 + i, 3, **kwargs)
            for key, value in twin.items():
                np.testing.assert_array_equal(obs[key][i], value, err_msg=key)
    finally:
        envs.close()


def test_the_vector_env_names_bad_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        MovingPadLandingVectorEnv(0)
    with pytest.raises(TypeError, match="num_envs"):
        MovingPadLandingVectorEnv(2.5)
    with pytest.raises(ValueError, match="autoreset_mode"):
        MovingPadLandingVectorEnv(1, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="render_mode"):
        MovingPadLandingVectorEnv(1, render_mode="rgb_array")
    with pytest.raises(ValueError, match="max_episode_steps"):
        MovingPadLandingVectorEnv(1, max_episode_steps=0)
    with pytest.raises(ValueError, match="scenario"):
        MovingPadLandingVectorEnv(1, scenario="no_such_scenario")
    envs = MovingPadLandingVectorEnv(2, obs_mode="state")
    try:
        with pytest.raises(RuntimeError, match="reset"):
            envs.step(np.zeros((2, 4), np.float32))
        envs.reset(seed=0)
        with pytest.raises(ValueError, match="shape"):
            envs.step(np.zeros((3, 4), np.float32))
        with pytest.raises(ValueError, match="seed"):
            envs.reset(seed=[1, 2, 3])
        bad = np.zeros((2, 4), np.float32)
        bad[1, 0] = np.nan
        with pytest.raises(ValueError, match="NaN|finite"):
            envs.step(bad)
    finally:
        envs.close()
    with pytest.raises(RuntimeError, match="closed"):
        envs.reset()
