"""Touchdown classification: landed on the moving pad, off the pad, and crashes."""

import math

import numpy as np
import pytest

from uav_land_env.env import MovingPadLandingEnv

AIRBORNE = {
    "task.start": "airborne",
    "task.airborne_offset_m": 0.0,
    "task.airborne_height_m": [2.5, 2.5],
    "sensors.drone_odometry.position_drift_m": 0.0,
}


def descend(env, obs, offset_pad_m=(0.0, 0.0), descent_mps=0.4, away_m=0.0, steps=600):
    """Fly with privileged state: hold an offset from the landing point and descend."""
    info = {}
    for _ in range(steps):
        yaw = float(obs["rover_yaw_rad"][0])
        c, s = math.cos(yaw), math.sin(yaw)
        offset = np.array([c * offset_pad_m[0] - s * offset_pad_m[1] + away_m,
                           s * offset_pad_m[0] + c * offset_pad_m[1]])
        error = obs["relative_position_m"][:2] + offset
        velocity = obs["rover_velocity_mps"][:2] + 1.5 * error
        vz = -descent_mps if np.linalg.norm(error) < 0.05 or away_m else 0.0
        obs, _, terminated, truncated, info = env.step(
            np.array([velocity[0], velocity[1], vz, 0.0], np.float32)
        )
        if terminated or truncated:
            return obs, info
    return obs, info


@pytest.mark.parametrize("speed_mps", [0.5, 3.0])
def test_gentle_descent_onto_the_moving_pad_lands_with_the_right_error(speed_mps):
    env = MovingPadLandingEnv(
        "straight_fast", obs_mode="state", overrides={**AIRBORNE, "rover.speed_mps": speed_mps}
    )
    obs, _ = env.reset(seed=0)
    for _ in range(100):  # let the rover reach its speed with the drone following
        obs, *_ = env.step(np.array([*obs["rover_velocity_mps"][:2], 0.0, 0.0], np.float32))
    obs, info = descend(env, obs, offset_pad_m=(0.10, -0.05))
    assert info["outcome"] == "landed" and info["is_success"]
    # The reported error is the drone centre's horizontal offset from the landing point
    # in the pad frame, which the controller held at (0.10, -0.05) m.
    truth = float(np.linalg.norm(obs["relative_position_m"][:2]))
    assert info["touchdown_error_m"] == pytest.approx(truth, abs=0.01)
    assert info["touchdown_error_m"] == pytest.approx(math.hypot(0.10, 0.05), abs=0.03)
    assert info["impact_speed_mps"] < 0.6
    env.close()


def test_gentle_descent_onto_the_ground_is_landed_off_pad():
    env = MovingPadLandingEnv("seed_straight", obs_mode="state", overrides=AIRBORNE)
    obs, _ = env.reset(seed=0)
    _, info = descend(env, obs, away_m=4.0, descent_mps=0.5)
    assert info["outcome"] == "landed_off_pad"
    assert not info["is_success"] and "touchdown_error_m" not in info
    env.close()


def test_fast_descent_onto_the_pad_is_a_crash():
    env = MovingPadLandingEnv("seed_straight", obs_mode="state", overrides=AIRBORNE)
    obs, _ = env.reset(seed=0)
    _, info = descend(env, obs, descent_mps=1.5)
    assert info["outcome"] == "crashed"
    assert info["impact_speed_mps"] > env.config.task.crash_impact_speed_mps
    env.close()


def test_the_ground_start_is_not_a_landing():
    env = MovingPadLandingEnv("seed_straight", obs_mode="state")
    env.reset(seed=0)
    for _ in range(100):  # sitting disarmed on the ground for 5 s
        _, _, terminated, _, info = env.step(np.zeros(4, np.float32))
        assert not terminated
    env.close()


def test_flipping_over_is_a_crash():
    env = MovingPadLandingEnv("seed_straight", obs_mode="state", overrides=AIRBORNE)
    env.reset(seed=0)
    # Tip the drone upside down through the physics client: no controller recovers that.
    world = env._sim.world
    pos, _ = world.get_drone_pose()
    world.client.resetBasePositionAndOrientation(world.drone_id, pos, (1.0, 0.0, 0.0, 0.0))
    _, _, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert terminated and info["outcome"] == "crashed"
    env.close()
