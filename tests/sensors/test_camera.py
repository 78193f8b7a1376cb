"""Camera intrinsics, mounting and projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uav_land_env.sensors.camera import R_BODY_CAMERA, CameraConfig, world_to_camera


def rot(axis: str, angle_rad: float) -> np.ndarray:
    return Rotation.from_euler(axis, angle_rad).as_matrix()


def test_intrinsics_follow_from_the_field_of_view():
    camera = CameraConfig()
    assert camera.fx_px == pytest.approx(320 / math.tan(0.87))
    assert camera.fx_px == pytest.approx(269.5, abs=0.6)
    assert camera.fy_px == camera.fx_px
    assert (camera.cx_px, camera.cy_px) == (319.5, 239.5)
    assert camera.vfov_rad == pytest.approx(2 * math.atan(240 / camera.fx_px))
    assert camera.vfov_rad == pytest.approx(1.453, abs=1e-3)
    np.testing.assert_allclose(
        camera.intrinsics_matrix(),
        [[camera.fx_px, 0, 319.5], [0, camera.fx_px, 239.5], [0, 0, 1]],
    )
    big = CameraConfig(width_px=1280, height_px=960)
    assert big.fx_px == pytest.approx(2 * camera.fx_px)
    assert big.vfov_rad == pytest.approx(camera.vfov_rad)


def test_camera_axes_are_a_proper_rotation_with_image_up_forward():
    R = CameraConfig().R_body_camera
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(R @ [0, 0, 1], [0, 0, -1])  # optical axis = body down
    np.testing.assert_array_equal(R @ [0, -1, 0], [1, 0, 0])  # image up = body forward
    np.testing.assert_array_equal(R @ [1, 0, 0], [0, -1, 0])  # image right = body right
    assert not R_BODY_CAMERA.flags.writeable


def level_view(camera: CameraConfig, points_body: np.ndarray):
    drone = np.array([2.0, -1.0, 5.0])
    position, R_world_camera = camera.camera_pose_world(drone, np.eye(3))
    return camera.project_points(drone + np.asarray(points_body), position, R_world_camera)


def test_point_below_lands_on_the_principal_point_and_forward_is_image_up():
    camera = CameraConfig()
    mount_z = camera.mount_position_body_m[2]
    uv, depth = level_view(
        camera,
        [[0.0, 0.0, mount_z - 3.0], [1.0, 0.0, mount_z - 3.0], [0.0, 1.0, mount_z - 3.0]],
    )
    np.testing.assert_allclose(uv[0], [camera.cx_px, camera.cy_px])
    np.testing.assert_allclose(depth, [3.0, 3.0, 3.0])
    # 1 m forward at 3 m depth: f/3 pixels up the image, same column.
    np.testing.assert_allclose(uv[1], [camera.cx_px, camera.cy_px - camera.fy_px / 3.0])
    # 1 m to the left: f/3 pixels to the left.
    np.testing.assert_allclose(uv[2], [camera.cx_px - camera.fx_px / 3.0, camera.cy_px])


def test_image_edges_match_the_field_of_view():
    camera = CameraConfig()
    depth = 4.0
    half_width = depth * math.tan(camera.hfov_rad / 2)
    # Body right edge of the view -> the right edge of the image (u = W - 0.5).
    uv, _ = level_view(camera, [[0.0, -half_width, camera.mount_position_body_m[2] - depth]])
    assert uv[0, 0] == pytest.approx(camera.width_px - 0.5)


def test_tilting_the_drone_moves_the_view():
    camera = CameraConfig()
    pitch = 0.2  # positive pitch about body y (FLU) puts the nose down
    drone = np.zeros(3)
    R_world_body = rot("y", pitch)
    position, R_world_camera = camera.camera_pose_world(drone, R_world_body)
    below_camera = position + [0.0, 0.0, -5.0]
    uv, _ = camera.project_points(below_camera[None], position, R_world_camera)
    # The optical axis now points backward, so the ground straight below moves up the image.
    np.testing.assert_allclose(uv[0], [camera.cx_px, camera.cy_px - camera.fy_px * math.tan(pitch)])

    # Yawed 90 deg left, a point east of the drone is on the body's right: image right.
    position, R_world_camera = camera.camera_pose_world(drone, rot("z", math.pi / 2))
    uv, _ = camera.project_points(position + [[1.0, 0.0, -5.0]], position, R_world_camera)
    assert uv[0, 0] > camera.cx_px + 50
    assert uv[0, 1] == pytest.approx(camera.cy_px)


def test_points_behind_the_camera_are_reported_by_depth():
    camera = CameraConfig()
    uv, depth = level_view(camera, [[0.0, 0.0, 2.0], [0.0, 0.0, -2.0]])
    assert depth[0] < 0 < depth[1]
    assert np.all(np.isfinite(uv))
    np.testing.assert_array_equal(camera.in_image(uv, depth), [False, True])


def test_world_to_camera_matches_the_rotation_definition():
    rng = np.random.default_rng(3)
    R_world_camera = Rotation.random(random_state=4).as_matrix()
    position = rng.normal(size=3)
    points = rng.normal(size=(5, 3))
    expected = np.array([R_world_camera.T @ (p - position) for p in points])
    np.testing.assert_allclose(world_to_camera(points, position, R_world_camera), expected)


@settings(max_examples=50, deadline=None)
@given(
    quaternion=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: np.linalg.norm(q) > 0.1
    ),
    point_camera=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.2, 20)),
)
def test_projection_inverts_to_the_camera_ray(quaternion, point_camera):
    camera = CameraConfig()
    R_world_camera = Rotation.from_quat(quaternion).as_matrix()
    position = np.array([1.0, 2.0, 3.0])
    point_world = position + R_world_camera @ np.array(point_camera)
    uv, depth = camera.project_points(point_world[None], position, R_world_camera)
    K_inv = np.linalg.inv(camera.intrinsics_matrix())
    recovered = depth[0] * (K_inv @ [uv[0, 0], uv[0, 1], 1.0])
    np.testing.assert_allclose(recovered, point_camera, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width_px": 2000}, "width_px"),
        ({"height_px": 8}, "height_px"),
        ({"hfov_rad": 3.2}, "hfov_rad"),
        ({"mount_position_body_m": (0.0, 0.0)}, "mount_position_body_m"),
        ({"near_clip_m": 0.0}, "near_clip_m"),
    ],
)
def test_invalid_configuration_names_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CameraConfig(**kwargs)


def test_lists_from_yaml_become_tuples():
    camera = CameraConfig(mount_position_body_m=[0.0, 0.0, -0.1])
    assert camera.mount_position_body_m == (0.0, 0.0, -0.1)
    assert camera == CameraConfig()
    hash(camera)
