"""The float64 numpy copy of a PPO actor gives SB3's deterministic action."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import uav_land_env  # noqa: E402,F401
from baselines.numpy_actor import NumpyActor  # noqa: E402
from baselines.policy_loading import load_ppo_policy  # noqa: E402

MODELS = Path(__file__).resolve().parents[2] / "results" / "models"


@pytest.mark.parametrize(("agent", "obs_mode"), [("ppo_sensors", "sensors"),
                                                 ("ppo_state", "state")])
def test_the_numpy_actor_is_the_sb3_actor(agent: str, obs_mode: str) -> None:
    env = gym.make("MovingPadLanding-v0", obs_mode=obs_mode)
    policy = load_ppo_policy(MODELS / agent, env)
    env.close()
    model = policy.model
    actor = NumpyActor(model.policy)
    rng = np.random.default_rng(0)
    batch = {k: rng.normal(size=(64, *space.shape)).astype(np.float32)
             for k, space in model.observation_space.spaces.items()}
    torch_actions, _ = model.predict(batch, deterministic=True)
    numpy_actions = actor(batch, vectorized=True)
    assert numpy_actions.shape == torch_actions.shape == (64, 4)
    np.testing.assert_allclose(numpy_actions, torch_actions, atol=2e-5)
    single = {k: v[0] for k, v in batch.items()}
    assert actor(single, vectorized=False).shape == (4,)
    np.testing.assert_array_equal(actor(single, vectorized=False), numpy_actions[0])


def test_torch_threads_do_not_change_the_evaluated_action() -> None:
    import torch

    env = gym.make("MovingPadLanding-v0", obs_mode="sensors")
    policy = load_ppo_policy(MODELS / "ppo_sensors", env)
    obs, _ = env.reset(seed=3)
    env.close()
    threads = torch.get_num_threads()
    actions = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            policy._first_call = True
            actions.append(policy.predict(obs, deterministic=True)[0])
    finally:
        torch.set_num_threads(threads)
    np.testing.assert_array_equal(actions[0], actions[1])
