"""The rendered camera path against the geometric model and PyBullet's renderer."""

import math

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401
from uav_land_env.config import load_config
from uav_land_env.frames import euler_to_quat, quat_to_rotation_matrix
from uav_land_env.sensors.calibration import (
    FITTED_MODEL_FILE,
    HEIGHT_BINS_M,
    PAD_TOP_M,
    ROOF_HEIGHT_M,
    ROOF_SIZE_M,
    fitted_tag_model,
    sample_views,
)
from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.detector import BundleDetector
from uav_land_env.sensors.geometric_tags import GeometricTagSensor
from uav_land_env.sensors.renderer import HomographyRenderer, PyBulletCameraRenderer
from uav_land_env.sensors.tag_bundle import TagBundleConfig
from uav_land_env.sim.airframe import AirframeConfig
from uav_land_env.sim.world import RoverGeometry, World


def test_the_fitted_model_ships_and_is_the_env_default():
    assert FITTED_MODEL_FILE.is_file()
    assert load_config().tag_model == fitted_tag_model()


def test_geometric_detection_rate_matches_the_rendered_detector_per_bin():
    """Fresh views (seed 11, never used by the fit): within 10 points per tag and bin."""
    samples = sample_views(120, seed=11)
    sensor = GeometricTagSensor(CameraConfig(), TagBundleConfig(), fitted_tag_model())
    pad = np.array([0.0, 0.0, PAD_TOP_M])
    probabilities = []
    for body, R_world_body, rover_yaw in samples.poses:
        c, s = math.cos(rover_yaw), math.sin(rover_yaw)
        R_world_pad = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        probabilities.append(sensor.detection_probability(body, R_world_body, pad, R_world_pad))
    probabilities = np.array(probabilities)
    index = np.digitize(samples.height_m, HEIGHT_BINS_M[1:-1])
    gaps = []
    for b in range(len(HEIGHT_BINS_M) - 1):
        rows = index == b
        for k in range(3):
            gap = abs(samples.detected[rows, k].mean() - probabilities[rows, k].mean())
            gaps.append(gap)
            assert gap <= 0.10, (HEIGHT_BINS_M[b], k, gap)
    assert max(gaps) > 0.0  # the comparison is not vacuous


def _pose(height_m, roll, pitch, yaw, offset_xy):
    R_world_body = quat_to_rotation_matrix(euler_to_quat(roll, pitch, yaw))
    camera = CameraConfig()
    camera_position = np.array([offset_xy[0], offset_xy[1], PAD_TOP_M + height_m])
    body = camera_position - R_world_body @ np.asarray(camera.mount_position_body_m)
    return body, R_world_body


@pytest.mark.parametrize("height_m", [1.0, 2.5, 4.0])
def test_homography_and_pybullet_renders_give_the_same_detection(height_m):
    camera, bundle = CameraConfig(), TagBundleConfig()
    world = World(AirframeConfig(), RoverGeometry(ROOF_SIZE_M, ROOF_HEIGHT_M, (1.1, 0.6)),
                  1 / 240)
    try:
        rover_yaw = 0.4
        world.set_rover((0.0, 0.0), rover_yaw, (0.0, 0.0), 0.0)
        world.client.resetBasePositionAndOrientation(world.drone_id, (50, 50, 5), (0, 0, 0, 1))
        body, R_world_body = _pose(height_m, 0.08, -0.05, 1.0, (0.1, -0.15))
        position, R_world_camera = camera.camera_pose_world(body, R_world_body)
        homography = HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, 0)
        # 2x supersampling: TinyRenderer samples textures nearest-neighbour, and a 4 m tag of
        # 2 px per cell aliases into 3 deg of tilt at 1x (see PyBulletCameraRenderer).
        pybullet_renderer = PyBulletCameraRenderer(camera, world.client_id, supersampling=2)
        detector = BundleDetector(camera, bundle)
        up_camera = R_world_camera.T @ np.array([0.0, 0.0, 1.0])
        results = []
        for image in (homography.render(position, R_world_camera, (0.0, 0.0), rover_yaw),
                      pybullet_renderer.render(position, R_world_camera)):
            detection = detector.detect(image)
            pose = detector.estimate_pose(detection, up_camera)
            assert pose is not None
            results.append((detection.tag_ids, pose))
    finally:
        world.close()
    (ids_a, pose_a), (ids_b, pose_b) = results
    assert ids_a == ids_b and 23 in ids_a
    assert np.linalg.norm(pose_a.t_camera_pad_m - pose_b.t_camera_pad_m) < 0.02
    relative = pose_a.R_camera_pad.T @ pose_b.R_camera_pad
    angle = math.acos(max(-1.0, min(1.0, (np.trace(relative) - 1.0) / 2.0)))
    assert angle < math.radians(2.0)


@pytest.mark.parametrize("obs_mode", ["sensors", "rgb"])
def test_rendered_tag_source_lands_the_observation_in_its_space(obs_mode):
    env = gym.make("MovingPadLanding-v0", obs_mode=obs_mode, tag_source="render",
                   overrides={"task.start": "airborne", "task.airborne_offset_m": 0.0})
    obs, _ = env.reset(seed=0)
    seen = 0
    for _ in range(20):
        velocity = obs["tag_position_m"][:2] if obs["tag_visible"][0] else np.zeros(2)
        obs, _, terminated, truncated, _ = env.step(
            np.array([velocity[0], velocity[1], 0.0, 0.0], np.float32))
        assert env.observation_space.contains(obs)
        seen += int(obs["tag_visible"][0])
        if terminated or truncated:
            break
    env.close()
    assert seen >= 15  # straight above the pad at 2-6 m the real detector sees it
    if obs_mode == "rgb":
        image = obs["camera_image"]
        assert image.dtype == np.uint8 and image.shape == (480, 640, 1)
        assert image.std() > 10
