"""The analytic tag sensor: what it detects, its noise and the onboard attitude chain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.geometric_tags import GeometricTagModelConfig, GeometricTagSensor
from uav_land_env.sensors.tag_block import (
    MAX_AGE_S,
    TAG_BLOCK_KEYS,
    TAG_BLOCK_SPACES,
    empty_tag_block,
    make_tag_block,
)
from uav_land_env.sensors.tag_bundle import TagBundleConfig

PAD_ORIGIN = np.array([5.0, 5.0, 0.36])
PAD_YAW = 0.4
R_WORLD_PAD = Rotation.from_euler("z", PAD_YAW).as_matrix()
EXACT = GeometricTagModelConfig(pixel_noise_px=0.0, edge_softness_px=(0.0, 0.0, 0.0))


def rot(seq: str, angles) -> np.ndarray:
    return Rotation.from_euler(seq, angles).as_matrix()


def above_pad(height_m: float, offset_m=(0.0, 0.0)) -> np.ndarray:
    """Body position ``height_m`` above the landing point (the camera is 0.10 m lower)."""
    return PAD_ORIGIN + [offset_m[0], offset_m[1], height_m]


def aligned() -> np.ndarray:
    """Level, facing along the rover: image-up = pad +x."""
    return rot("z", PAD_YAW)


def measure(sensor, rng, position, R_true=None, R_est=None, time_s=0.0, R_pad=R_WORLD_PAD):
    R_true = aligned() if R_true is None else R_true
    R_est = R_true if R_est is None else R_est
    return sensor.measure(time_s, rng, position, R_true, R_est, PAD_ORIGIN, R_pad)


def detection_rates(sensor, position, n=400, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.mean([measure(sensor, rng, position)["tag_ids_seen"] for _ in range(n)], axis=0)


def test_id_23_is_seen_from_8_m_and_id_19_is_not():
    sensor = GeometricTagSensor()
    probability = sensor.detection_probability(above_pad(8.0), aligned(), PAD_ORIGIN, R_WORLD_PAD)
    assert probability[0] > 0.85
    assert probability[2] < 0.01
    rates = detection_rates(sensor, above_pad(8.0))
    assert rates[0] > 0.8
    assert rates[2] < 0.02


def test_only_id_19_is_seen_just_above_the_pad():
    sensor = GeometricTagSensor()
    position = above_pad(0.3)  # camera 0.2 m above the pad
    probability = sensor.detection_probability(position, aligned(), PAD_ORIGIN, R_WORLD_PAD)
    np.testing.assert_allclose(probability, [0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_array_equal(detection_rates(sensor, position, n=50), [0.0, 0.0, 1.0])


def test_ids_23_and_11_are_seen_from_3_m():
    sensor = GeometricTagSensor()
    probability = sensor.detection_probability(above_pad(3.0), aligned(), PAD_ORIGIN, R_WORLD_PAD)
    assert probability[0] > 0.999
    assert probability[1] > 0.9
    assert probability[2] < 0.1
    rates = detection_rates(sensor, above_pad(3.0))
    assert rates[0] == 1.0
    assert rates[1] > 0.85


def test_some_tag_is_visible_on_the_whole_descent():
    sensor = GeometricTagSensor()
    for height in np.linspace(0.25, 8.0, 40):
        probability = sensor.detection_probability(
            above_pad(height), aligned(), PAD_ORIGIN, R_WORLD_PAD
        )
        assert 1 - np.prod(1 - probability) > 0.85, height


def test_out_of_view_pad_gives_an_empty_block_and_a_growing_age():
    sensor = GeometricTagSensor()
    rng = np.random.default_rng(1)
    block = measure(sensor, rng, above_pad(4.0, offset_m=(30.0, 0.0)))
    assert block["tag_age_s"][0] == MAX_AGE_S  # never detected
    for key, value in block.items():
        if key != "tag_age_s":
            np.testing.assert_array_equal(value, 0.0)

    assert measure(sensor, rng, above_pad(3.0), time_s=1.0)["tag_age_s"][0] == 0.0
    assert sensor.last_detection_time_s == 1.0
    ages = [
        measure(sensor, rng, above_pad(4.0, offset_m=(30.0, 0.0)), time_s=t)["tag_age_s"][0]
        for t in (1.5, 3.0, 100.0)
    ]
    np.testing.assert_allclose(ages, [0.5, 2.0, MAX_AGE_S])
    sensor.reset()
    assert measure(sensor, rng, above_pad(4.0, offset_m=(30.0, 0.0)))["tag_age_s"][0] == MAX_AGE_S


def test_a_tag_inside_the_margin_is_not_detected():
    camera = CameraConfig()
    model = GeometricTagModelConfig(edge_softness_px=(0.0, 0.0, 0.0))
    sensor = GeometricTagSensor(camera, model=model)
    height = 2.0
    uv, _ = sensor.project_tag_corners(above_pad(height), aligned(), PAD_ORIGIN, R_WORLD_PAD)
    edge_px = camera.width_px - 0.5 - model.detection_margin_px
    pad_left = R_WORLD_PAD[:, 1]
    for step_px, expected in ((-0.5, 1.0), (0.5, 0.0)):
        # Moving the drone to the pad's left moves the tags right in the image.
        shift_m = (edge_px - uv[0, :, 0].max() + step_px) * (height - 0.10) / camera.fx_px
        position = above_pad(height) + shift_m * pad_left
        probability = sensor.detection_probability(position, aligned(), PAD_ORIGIN, R_WORLD_PAD)
        assert probability[0] == expected


def test_steep_and_reversed_views_are_rejected():
    sensor = GeometricTagSensor(model=EXACT)
    position = above_pad(2.0)
    # Rolling the pad about its x axis tilts id 23 (on that axis) away from the camera ray,
    # which stays within 0.16 rad of vertical.
    for roll, expected in ((0.9, 1.0), (1.2, 0.0), (math.pi, 0.0)):
        R_pad = R_WORLD_PAD @ rot("x", roll)
        probability = sensor.detection_probability(position, aligned(), PAD_ORIGIN, R_pad)
        assert probability[0] == expected, roll
    assert probability.max() == 0.0  # upside down: nothing faces the camera


def true_relative(position) -> np.ndarray:
    return PAD_ORIGIN - position


def test_noise_free_report_is_the_truth_in_the_camera_pose_used():
    sensor = GeometricTagSensor(model=EXACT)
    rng = np.random.default_rng(0)
    position = above_pad(3.0, offset_m=(0.3, -0.2))
    R_true = aligned() @ rot("xyz", [0.1, -0.05, 0.2])
    block = measure(sensor, rng, position, R_true=R_true)
    assert block["tag_visible"][0] == 1.0
    np.testing.assert_allclose(block["tag_position_m"], true_relative(position), atol=1e-5)
    assert block["tag_yaw_rad"][0] == pytest.approx(PAD_YAW, abs=1e-6)
    assert block["tag_reprojection_error_px"][0] == 0.0
    uv, _ = sensor.project_tag_corners(position, R_true, PAD_ORIGIN, R_WORLD_PAD)
    seen = block["tag_ids_seen"].astype(bool)
    np.testing.assert_allclose(
        block["tag_pixel_center_px"], uv[seen].reshape(-1, 2).mean(axis=0), atol=1e-3
    )


def test_attitude_estimate_error_rotates_the_report():
    """Vision goes through the autopilot's attitude estimate, as onboard."""
    sensor = GeometricTagSensor(model=EXACT)
    rng = np.random.default_rng(0)
    position = above_pad(4.0, offset_m=(0.5, 0.2))
    R_true = aligned()
    R_error = rot("xyz", [0.04, -0.03, 0.15])
    block = measure(sensor, rng, position, R_true=R_true, R_est=R_error @ R_true)
    expected = R_error @ true_relative(position)
    np.testing.assert_allclose(block["tag_position_m"], expected, atol=1e-5)
    assert np.linalg.norm(expected - true_relative(position)) > 0.1
    pad_x = R_error @ R_WORLD_PAD[:, 0]
    assert block["tag_yaw_rad"][0] == pytest.approx(math.atan2(pad_x[1], pad_x[0]), abs=1e-6)


def test_yaw_is_wrapped():
    sensor = GeometricTagSensor(model=EXACT)
    R_pad = rot("z", math.pi - 0.05)
    R_est = rot("z", 0.1) @ R_pad
    block = sensor.measure(
        0.0, np.random.default_rng(0), PAD_ORIGIN + [0, 0, 3.0], R_pad, R_est, PAD_ORIGIN, R_pad
    )
    assert block["tag_yaw_rad"][0] == pytest.approx(-math.pi + 0.05, abs=1e-6)


def reports(sensor, position, n, seed=0):
    rng = np.random.default_rng(seed)
    blocks = [measure(sensor, rng, position) for _ in range(n)]
    seen = [b for b in blocks if b["tag_visible"][0]]
    return np.array([b["tag_position_m"] for b in seen]), np.array(
        [b["tag_yaw_rad"][0] for b in seen]
    )


def test_noisy_reports_are_unbiased_and_noise_grows_with_altitude():
    sensor = GeometricTagSensor()
    spreads = []
    for height in (1.0, 3.0, 8.0):
        positions, yaws = reports(sensor, above_pad(height, offset_m=(0.2, -0.1)), 1500)
        assert len(positions) > 1000
        np.testing.assert_allclose(
            positions.mean(axis=0), true_relative(above_pad(height, (0.2, -0.1))), atol=0.03
        )
        assert yaws.mean() == pytest.approx(PAD_YAW, abs=0.01)
        spreads.append((positions.std(axis=0), yaws.std()))
    for low, high in zip(spreads[:-1], spreads[1:], strict=True):
        assert np.all(high[0] > low[0])
        assert high[1] > low[1]


def test_noise_follows_the_documented_model_for_one_tag():
    camera = CameraConfig()
    model = GeometricTagModelConfig()
    sensor = GeometricTagSensor(camera, model=model)
    position = above_pad(8.0, offset_m=(0.3, 0.0))  # id 23 straight below the camera
    positions, yaws = reports(sensor, position, 3000)
    distance = 8.0 - 0.10
    sigma_over_f = model.pixel_noise_px / camera.fx_px
    lateral = model.lateral_noise_gain[0] * distance * sigma_over_f  # id 23 alone
    depth = model.depth_noise_gain[0] * distance**2 * sigma_over_f / 0.40
    yaw = model.yaw_noise_gain[0] * distance * sigma_over_f / 0.40
    std = positions.std(axis=0)
    assert std[0] == pytest.approx(lateral, rel=0.15)
    assert std[1] == pytest.approx(lateral, rel=0.15)
    assert std[2] == pytest.approx(depth, rel=0.15)
    assert yaws.std() == pytest.approx(yaw, rel=0.15)


def test_reprojection_error_and_pixel_centre_are_plausible():
    sensor = GeometricTagSensor()
    rng = np.random.default_rng(5)
    errors = [
        measure(sensor, rng, above_pad(0.3))["tag_reprojection_error_px"][0] for _ in range(500)
    ]
    # Only id 19: N = 4 corners, 8 coordinates, 6 absorbed by the pose, so the mean squared
    # error is 2 sigma^2 (2N - 6) / (2N) = sigma^2 / 2.
    assert np.mean(np.square(errors)) == pytest.approx(0.5 * 0.4**2, rel=0.15)
    block = measure(sensor, rng, above_pad(0.3))
    assert block["tag_pixel_center_px"] == pytest.approx([319.5, 239.5], abs=2.0)


def test_same_seed_same_blocks_and_fixed_random_consumption():
    def run(seed):
        sensor = GeometricTagSensor()
        rng = np.random.default_rng(seed)
        heights = np.linspace(8.0, 0.3, 30)
        return [measure(sensor, rng, above_pad(h), time_s=0.05 * i) for i, h in enumerate(heights)]

    for first, second in zip(run(7), run(7), strict=True):
        for key in TAG_BLOCK_KEYS:
            np.testing.assert_array_equal(first[key], second[key])
    assert any(
        not np.array_equal(a["tag_position_m"], b["tag_position_m"])
        for a, b in zip(run(7), run(8), strict=True)
    )
    # Seen or not, a step draws the same numbers.
    rng_seen, rng_unseen = np.random.default_rng(3), np.random.default_rng(3)
    measure(GeometricTagSensor(), rng_seen, above_pad(3.0))
    measure(GeometricTagSensor(), rng_unseen, above_pad(3.0, offset_m=(50.0, 0.0)))
    assert rng_seen.random() == rng_unseen.random()


def assert_block_fits_spaces(block):
    assert tuple(block) == TAG_BLOCK_KEYS
    for key, (shape, low, high) in TAG_BLOCK_SPACES.items():
        value = block[key]
        assert value.dtype == np.float32, key
        assert value.shape == shape, key
        assert np.all(value >= np.float32(low)) and np.all(value <= np.float32(high)), key


def test_blocks_match_the_declared_spaces():
    gym = pytest.importorskip("gymnasium")
    space = gym.spaces.Dict(
        {
            key: gym.spaces.Box(low, high, shape, np.float32)
            for key, (shape, low, high) in TAG_BLOCK_SPACES.items()
        }
    )
    sensor = GeometricTagSensor()
    rng = np.random.default_rng(2)
    for height in (0.3, 1.0, 3.0, 8.0, 40.0):
        for R_true in (aligned(), aligned() @ rot("xy", [0.3, -0.2])):
            block = measure(sensor, rng, above_pad(height, (0.3, 0.4)), R_true=R_true)
            assert_block_fits_spaces(block)
            assert space.contains(block)
    assert_block_fits_spaces(empty_tag_block(1e9))
    clipped = make_tag_block([1, 0, 0], [500.0, -500.0, 3.0], 7.0, [-3.0, 2000.0], 1e6)
    assert_block_fits_spaces(clipped)
    np.testing.assert_array_equal(clipped["tag_position_m"], [100.0, -100.0, 3.0])
    assert clipped["tag_yaw_rad"][0] == pytest.approx(7.0 - 2 * math.pi)
    # A yaw float32 would round onto +pi is stored as -pi.
    assert make_tag_block([0, 0, 1], [0, 0, 0], math.pi - 1e-9, [0, 0], 0)["tag_yaw_rad"][0] < 0
    assert make_tag_block([0, 0, 0], [1, 2, 3], 1.0, [5, 5], 1.0, age_s=2.0)["tag_visible"][0] == 0
    with pytest.raises(ValueError, match="ids_seen must have 3"):
        make_tag_block([1, 0], [0, 0, 0], 0.0, [0, 0], 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_viewing_angle_rad": (1.6, 1.0, 1.0)}, "max_viewing_angle_rad"),
        ({"pixel_noise_px": -0.1}, "pixel_noise_px"),
        ({"edge_softness_px": (1.0, -1.0, 1.0)}, "edge_softness_px"),
        ({"depth_noise_gain": (-1.0, 1.0, 1.0)}, "depth_noise_gain"),
        ({"min_edge_px": (10.0, 10.0)}, "min_edge_px"),
    ],
)
def test_invalid_model_configuration_names_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GeometricTagModelConfig(**kwargs)


def test_the_block_needs_a_three_tag_bundle():
    bundle = TagBundleConfig(
        tag_ids=(23, 11), tag_sizes_m=(0.4, 0.15), tag_positions_pad_m=((0.3, 0), (-0.2, 0))
    )
    with pytest.raises(ValueError, match="room for 3 tags"):
        GeometricTagSensor(bundle=bundle)


def test_projected_corners_agree_with_the_camera_model():
    camera = CameraConfig()
    bundle = TagBundleConfig()
    sensor = GeometricTagSensor(camera, bundle)
    position = above_pad(2.0, (0.1, 0.2))
    R_body = aligned() @ rot("xyz", [0.1, 0.05, -0.3])
    uv, depth = sensor.project_tag_corners(position, R_body, PAD_ORIGIN, R_WORLD_PAD)
    assert uv.shape == (3, 4, 2) and depth.shape == (3, 4)
    corners_world = PAD_ORIGIN + bundle.tag_corners_pad_m().reshape(-1, 3) @ R_WORLD_PAD.T
    expected_uv, expected_depth = camera.project_points(
        corners_world, *camera.camera_pose_world(position, R_body)
    )
    np.testing.assert_allclose(uv.reshape(-1, 2), expected_uv)
    np.testing.assert_allclose(depth.ravel(), expected_depth)
