"""The same seed means the same noise in every observation mode and tag source.

The camera (image noise, effects) and the geometric tag sensor draw from generators of
their own, so that an ``rgb`` or a render-tag episode meets the same GPS, odometry, wind and
true trajectory as a ``sensors`` one under the same actions.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401  (registers the env)

STEPS = 40


def _rollout(obs_mode: str, tag_source: str, seed: int = 21) -> tuple[list, list]:
    env = gym.make("MovingPadLanding-v0", scenario="windy", obs_mode=obs_mode,
                   tag_source=tag_source)
    try:
        obs, _ = env.reset(seed=seed)
        gps, truth = [], []
        # A fixed climb-and-drift action sequence: the same for every mode.
        action = np.array([0.5, -0.3, 1.0, 0.1], dtype=np.float32)
        for _ in range(STEPS):
            obs, *_ = env.step(action)
            gps.append(np.asarray(obs["rover_gps_position_m"], dtype=float).copy())
            t = env.unwrapped.truth()
            truth.append(np.concatenate([t["drone_position_m"], t["rover_position_m"]]))
        return gps, truth
    finally:
        env.close()


@pytest.mark.parametrize("obs_mode,tag_source", [("rgb", "geometric"), ("sensors", "render")])
def test_other_modes_meet_the_sensors_modes_noise_and_trajectory(obs_mode, tag_source):
    gps_ref, truth_ref = _rollout("sensors", "geometric")
    gps, truth = _rollout(obs_mode, tag_source)
    np.testing.assert_array_equal(np.array(gps), np.array(gps_ref))
    np.testing.assert_array_equal(np.array(truth), np.array(truth_ref))
