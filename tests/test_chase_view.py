"""The rgb_array chase view: numpy ground, TinyRenderer vehicles, nothing else changed."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import uav_land_env  # noqa: F401  (registers MovingPadLanding-v0)
from uav_land_env import chase_view


def _flown_env(render_mode: str | None = "rgb_array") -> gym.Env:
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", render_mode=render_mode)
    env.reset(seed=0)
    for _ in range(60):  # take off and fly towards the rover
        env.step(np.array([0.5, 0.5, 1.0, 0.0], np.float32))
    return env


def test_the_frame_is_the_rasterised_one_plus_a_grid() -> None:
    env = _flown_env()
    inner = env.unwrapped
    frame = env.render()
    rasterised = chase_view.rasterised_chase_frame(inner._sim.world.client,
                                                   *inner._chase_camera())
    env.close()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    differs = np.any(np.abs(frame.astype(int) - rasterised.astype(int)) > 3, axis=2)
    grid = np.all(frame == np.array(chase_view.GRID_RGB, np.uint8), axis=2)
    assert 0.01 < grid.mean() < 0.3  # the grid is drawn
    assert (differs & ~grid).mean() < 0.02  # elsewhere: the same picture (edges aside)
    # The vehicles are drawn: colours that are neither ground, grid nor sky.
    palette = np.array([chase_view.GROUND_RGB, chase_view.GRID_RGB, chase_view.SKY_RGB])
    other = ~np.any(np.all(frame[:, :, None, :] == palette[None, None], axis=3), axis=2)
    assert other.sum() > 200


def test_rendering_changes_neither_the_scene_nor_the_episode() -> None:
    rendered, plain = _flown_env(), _flown_env(render_mode=None)
    inner = rendered.unwrapped
    colour = inner._sim.world.client.getVisualShapeData(inner._sim.world.ground_id)[0][7]
    for _ in range(20):
        rendered.render()
        a = rendered.step(np.array([0.3, 0.0, 0.2, 0.1], np.float32))[0]
        b = plain.step(np.array([0.3, 0.0, 0.2, 0.1], np.float32))[0]
        assert all(np.array_equal(a[k], b[k]) for k in a)
    assert inner._sim.world.client.getVisualShapeData(inner._sim.world.ground_id)[0][7] == colour
    rendered.close()
    plain.close()
