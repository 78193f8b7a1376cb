"""Domain randomisation: per-episode draws, their effect, and what stays nominal."""

import hashlib

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401  (registers the env)
from uav_land_env.config import EnvConfig, load_config
from uav_land_env.randomization import RandomizationConfig, draw_randomization, episode_config
from uav_land_env.sensors.calibration import fitted_tag_model
from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.geometric_tags import GeometricTagSensor
from uav_land_env.sensors.tag_bundle import TagBundleConfig

WIDE = {
    "randomization.enabled": True,
    "randomization.mass_fraction": 0.2,
    "randomization.inertia_fraction": 0.3,
    "randomization.max_thrust_fraction": 0.1,
    "randomization.motor_time_constant_fraction": 0.5,
    "randomization.drag_fraction": 0.5,
    "randomization.camera_focal_length_fraction": 0.05,
    "randomization.camera_principal_point_px": 8.0,
    "randomization.camera_mount_rotation_rad": 0.03,
    "randomization.sensor_noise_fraction": 0.5,
    "randomization.rover_speed_mps": 1.0,
    "randomization.rover_trajectory_fraction": 0.3,
}
# (name in info, half-width: the value lies in [centre - width, centre + width])
EXPECTED_RANGES = {
    "mass_scale": (1.0, 0.2), "inertia_scale": (1.0, 0.3), "max_thrust_scale": (1.0, 0.1),
    "motor_time_constant_scale": (1.0, 0.5), "drag_scale": (1.0, 0.5),
    "camera_focal_length_scale": (1.0, 0.05), "camera_principal_point_du_px": (0.0, 8.0),
    "camera_principal_point_dv_px": (0.0, 8.0), "camera_mount_roll_rad": (0.0, 0.03),
    "camera_mount_pitch_rad": (0.0, 0.03), "camera_mount_yaw_rad": (0.0, 0.03),
    "gps_noise_scale": (1.0, 0.5), "wheel_odometry_noise_scale": (1.0, 0.5),
    "imu_noise_scale": (1.0, 0.5), "drone_odometry_noise_scale": (1.0, 0.5),
    "tag_noise_scale": (1.0, 0.5), "rover_speed_offset_mps": (0.0, 1.0),
    "rover_trajectory_scale": (1.0, 0.3),
}  # fmt: skip


def episode_hash(overrides, seed=0, steps=60, scenario="random"):
    env = gym.make("MovingPadLanding-v0", scenario=scenario, overrides=overrides)
    digest = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    for k in range(steps):
        action = np.array([np.sin(0.05 * k), 0.5, 1.0, 0.1], np.float32)
        obs, reward, terminated, _, info = env.step(action)
        for key in sorted(obs):
            digest.update(obs[key].tobytes())
        if terminated:
            break
    env.close()
    return digest.hexdigest()


def reset_values(overrides, seed, scenario="random"):
    env = gym.make("MovingPadLanding-v0", scenario=scenario, overrides=overrides)
    _, info = env.reset(seed=seed)
    env.close()
    return info.get("randomization")


def test_disabled_by_default_and_ranges_alone_change_nothing():
    assert not EnvConfig().randomization.enabled
    assert reset_values({}, 0) is None
    # Ranges without ``enabled`` are ignored: the very same episode.
    ranges_only = {k: v for k, v in WIDE.items() if k != "randomization.enabled"}
    assert episode_hash(ranges_only) == episode_hash({})


def test_enabled_with_zero_ranges_flies_the_nominal_episode():
    # The draws come from their own generator: nothing else in the episode moves.
    assert episode_hash({"randomization.enabled": True}) == episode_hash({})


def test_values_lie_in_their_ranges_and_follow_the_seed():
    draws = [reset_values(WIDE, seed) for seed in range(8)]
    for values in draws:
        assert set(values) == set(EXPECTED_RANGES)
        for name, (centre, width) in EXPECTED_RANGES.items():
            assert isinstance(values[name], float)
            assert centre - width <= values[name] <= centre + width, name
    assert reset_values(WIDE, 3) == draws[3]
    assert draws[0] != draws[1]
    spread = np.ptp([[v[name] for name in EXPECTED_RANGES] for v in draws], axis=0)
    assert np.all(spread > 0.0)


def test_later_resets_draw_new_values():
    env = gym.make("MovingPadLanding-v0", scenario="random", overrides=WIDE)
    _, first = env.reset(seed=0)
    _, second = env.reset()
    step_info = env.step(np.zeros(4, np.float32))[4]
    env.close()
    assert first["randomization"] != second["randomization"]
    assert "randomization" not in step_info


def test_public_calibration_stays_nominal():
    env = gym.make("MovingPadLanding-v0", scenario="random", overrides=WIDE)
    nominal = load_config("random", WIDE)
    env.reset(seed=1)
    assert env.unwrapped.config == nominal
    env.close()


def hover_thrust_n(overrides, seed, seconds=8.0):
    """Collective thrust the autopilot settles on, hovering from an airborne start."""
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", obs_mode="state",
                   overrides={"task.start": "airborne", "task.airborne_height_m": [5, 5],
                              "rover.speed_mps": 0.0, **overrides})
    _, info = env.reset(seed=seed)
    for _ in range(round(seconds * 20)):
        env.step(np.zeros(4, np.float32))
    thrust = env.unwrapped._sim.autopilot.collective_thrust_n
    env.close()
    return thrust, info.get("randomization")


def test_drawn_mass_changes_the_hover_thrust():
    heavy = {"randomization.enabled": True, "randomization.mass_fraction": 0.3}
    nominal_thrust, _ = hover_thrust_n({}, 0)
    assert nominal_thrust == pytest.approx(2.0 * 9.81, rel=0.01)
    for seed in (3, 4):  # a lighter and a heavier drone (mass scales 0.76 and 1.29)
        thrust, values = hover_thrust_n(heavy, seed)
        # The nominal autopilot's integrator finds the true weight.
        assert thrust == pytest.approx(2.0 * values["mass_scale"] * 9.81, rel=0.01)
        assert abs(values["mass_scale"] - 1.0) > 0.15


def test_randomized_episodes_stay_finite():
    env = gym.make("MovingPadLanding-v0", scenario="randomized", obs_mode="sensors")
    rng = np.random.default_rng(0)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        assert all(np.isfinite(v).all() for v in info["randomization"].values())
        for _ in range(100):
            action = rng.uniform(-1, 1, 4).astype(np.float32) * env.action_space.high
            obs, reward, terminated, truncated, info = env.step(action)
            assert np.isfinite(reward)
            assert all(np.isfinite(v).all() for v in obs.values())
            assert np.isfinite(info["wind_mps"]).all()
            if terminated or truncated:
                break
    env.close()


def test_episode_config_applies_every_draw():
    config = load_config("random", WIDE)
    values = draw_randomization(config.randomization, np.random.default_rng(5))
    episode = episode_config(config, values)
    assert episode.airframe.mass_kg == pytest.approx(2.0 * values["mass_scale"])
    assert episode.sensors.gps.noise_m == pytest.approx(1.2 * values["gps_noise_scale"])
    assert episode.tag_model.pixel_noise_px == pytest.approx(
        config.tag_model.pixel_noise_px * values["tag_noise_scale"])
    # A longer focal length is a narrower field of view.
    assert episode.camera.fx_px == pytest.approx(
        config.camera.fx_px * values["camera_focal_length_scale"])
    assert episode.camera.principal_point_offset_px == pytest.approx(
        (values["camera_principal_point_du_px"], values["camera_principal_point_dv_px"]))
    assert episode.rover.circle_radius_m == pytest.approx(12.0 * values["rover_trajectory_scale"])


def test_camera_calibration_error_biases_the_tag_measurement():
    # 5 m above the pad, the true mount pitched 0.02 rad: a nominally calibrated chain
    # sees the pad about 5 m * 0.02 = 0.1 m off; an exact calibration sees it right.
    nominal = CameraConfig()
    true_camera = CameraConfig(mount_rotation_rad=(0.0, 0.02, 0.0))
    model = fitted_tag_model()
    bundle = TagBundleConfig()
    drone = np.array([0.0, 0.0, 5.0])
    pad = np.array([0.0, 0.0, 0.0])
    eye = np.eye(3)

    def mean_position(sensor):
        rng = np.random.default_rng(0)
        blocks = [sensor.measure(0.0, rng, drone, eye, eye, pad, eye) for _ in range(200)]
        return np.mean([b["tag_position_m"] for b in blocks], axis=0)

    exact = mean_position(GeometricTagSensor(true_camera, bundle, model))
    miscalibrated = mean_position(
        GeometricTagSensor(true_camera, bundle, model, calibration=nominal))
    assert np.linalg.norm(exact[:2]) < 0.02
    assert np.linalg.norm(miscalibrated[:2] - exact[:2]) == pytest.approx(0.1, abs=0.02)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"randomization.mass_fraction": 0.5}, "randomization.mass_fraction"),
        ({"randomization.drag_fraction": -0.1}, "randomization.drag_fraction"),
        ({"randomization.camera_mount_rotation_rad": 0.3},
         "randomization.camera_mount_rotation_rad"),
        ({"randomization.enabled": True, "randomization.mass_fraction": 0.3,
          "randomization.max_thrust_fraction": 0.3}, "randomization.mass_fraction"),
    ],
)
def test_bad_ranges_name_the_field(overrides, match):
    with pytest.raises(ValueError, match=match):
        load_config("seed_straight", overrides)


def test_enabled_must_be_a_bool():
    with pytest.raises(TypeError, match="randomization.enabled"):
        RandomizationConfig(enabled="yes")


@pytest.mark.parametrize("overrides", [
    {"sensors.gps.bias_m": 34.2},
    {"rover.trajectory": "circle", "rover.circle_radius_m": 150.0},
])
def test_a_config_that_loads_resets_on_every_seed(overrides):
    # Both pass the load-time check of the draws' ends; rebuilding each episode's copy
    # used to scale the drawn values a second time and fail 33 (22) of these 100 resets.
    env = gym.make("MovingPadLanding-v0", scenario="randomized", overrides=overrides)
    for seed in range(100):
        env.reset(seed=seed)
    env.close()


def test_an_episode_copy_is_one_draw_not_a_distribution():
    config = load_config("randomized", {"sensors.gps.bias_m": 34.2})
    values = draw_randomization(config.randomization, np.random.default_rng(5))
    episode = episode_config(config, values)
    assert not episode.randomization.enabled
    assert episode.sensors.gps.bias_m == pytest.approx(34.2 * values["gps_noise_scale"])
    assert config.randomization.enabled  # the nominal config is untouched
