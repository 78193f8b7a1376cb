"""Camera images: the planar (homography) renderer, the PyBullet reference, camera effects.

Rendered images are checked the way the perception stack will use them: OpenCV's ArUco
detector must decode the bundle's tags and put their corners where
``CameraConfig.project_points`` puts the bundle's corner geometry.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
import pytest

from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.camera_effects import (
    CameraEffectsConfig,
    Exposure,
    apply_effects,
    distort_points,
    distortion_coefficients,
    distortion_margin_px,
    draw_exposure,
    motion_blur_kernel,
    undistort_points,
)
from uav_land_env.sensors.renderer import (
    SKY_RGB,
    TINY_RENDERER_OFFSET_PX,
    HomographyRenderer,
    PyBulletCameraRenderer,
    make_ground_texture,
)
from uav_land_env.sensors.tag_bundle import TagBundleConfig
from uav_land_env.sim.world import PAD_THICKNESS_M

ROOF_SIZE_M = (1.2, 0.8)
ROOF_HEIGHT_M = 0.45
PAD_HEIGHT_M = ROOF_HEIGHT_M + PAD_THICKNESS_M
ROVER_XY_M = (3.0, -2.0)
ROVER_YAW_RAD = 0.6


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@pytest.fixture(scope="module")
def camera() -> CameraConfig:
    return CameraConfig()


@pytest.fixture(scope="module")
def bundle() -> TagBundleConfig:
    return TagBundleConfig()


@pytest.fixture(scope="module")
def renderer(camera, bundle) -> HomographyRenderer:
    return HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, ground_seed=7)


@pytest.fixture(scope="module")
def detector() -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    return cv2.aruco.ArucoDetector(dictionary, params)


@pytest.fixture(scope="module")
def world():
    from uav_land_env.sim.airframe import AirframeConfig
    from uav_land_env.sim.world import RoverGeometry, World

    geometry = RoverGeometry(
        roof_size_m=ROOF_SIZE_M, roof_height_m=ROOF_HEIGHT_M, pad_size_m=(1.1, 0.6)
    )
    w = World(AirframeConfig(), geometry, 1 / 240)
    w.client.resetBasePositionAndOrientation(w.drone_id, (100, 100, 5), (0, 0, 0, 1))
    w.set_rover(ROVER_XY_M, ROVER_YAW_RAD, (0.0, 0.0), 0.0)
    yield w
    w.close()


def camera_above_pad(
    camera: CameraConfig,
    body_height_above_pad_m: float,
    *,
    yaw_offset_rad: float = 0.0,
    roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
    offset_xy_m: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Camera pose of a drone hovering over the pad (body frame FLU, camera mounted below)."""
    R_world_body = rot_z(ROVER_YAW_RAD + yaw_offset_rad) @ rot_x(roll_rad) @ rot_y(pitch_rad)
    body = np.array(
        [
            ROVER_XY_M[0] + offset_xy_m[0],
            ROVER_XY_M[1] + offset_xy_m[1],
            PAD_HEIGHT_M + body_height_above_pad_m,
        ]
    )
    return camera.camera_pose_world(body, R_world_body)


def true_corners_world(bundle: TagBundleConfig) -> np.ndarray:
    pad_origin = np.array([ROVER_XY_M[0], ROVER_XY_M[1], PAD_HEIGHT_M])
    return bundle.tag_corners_pad_m() @ rot_z(ROVER_YAW_RAD).T + pad_origin


def detect(detector, image: np.ndarray) -> dict[int, np.ndarray]:
    corners, ids, _ = detector.detectMarkers(image)
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners, strict=True)}


def corner_errors_px(detections, bundle, camera, position, R_world_camera) -> dict[int, float]:
    corners = true_corners_world(bundle)
    errors = {}
    for tag_id, found in detections.items():
        uv, _ = camera.project_points(corners[bundle.tag_index(tag_id)], position, R_world_camera)
        errors[tag_id] = float(np.abs(found - uv).max())
    return errors


def render_above(renderer, camera, height_m, **pose):
    position, R_world_camera = camera_above_pad(camera, height_m, **pose)
    image = renderer.render(position, R_world_camera, ROVER_XY_M, ROVER_YAW_RAD)
    return image, position, R_world_camera


# ---------------------------------------------------------------------------- geometry
@pytest.mark.parametrize(
    ("height_m", "required_ids"),
    [(0.7, {23, 11, 19}), (1.0, {23, 11}), (2.0, {23, 11}), (4.0, {23})],
)
def test_straight_down_corners_match_the_projection(
    renderer, camera, bundle, detector, height_m, required_ids
):
    image, position, R = render_above(renderer, camera, height_m)
    assert image.shape == (camera.height_px, camera.width_px)
    assert image.dtype == np.uint8
    found = detect(detector, image)
    assert required_ids <= set(found) <= set(bundle.tag_ids)
    errors = corner_errors_px(found, bundle, camera, position, R)
    assert max(errors.values()) < 1.0, errors


def test_large_tag_is_decoded_from_eight_metres(renderer, camera, bundle, detector):
    image, position, R = render_above(
        renderer, camera, 8.0, yaw_offset_rad=0.5, offset_xy_m=(0.4, -0.3)
    )
    found = detect(detector, image)
    assert 23 in found
    assert corner_errors_px(found, bundle, camera, position, R)[23] < 1.0


def test_large_tag_at_eight_metres_decodes_in_most_poses(renderer, camera, detector):
    """The 0.40 m tag is 13 px at 8 m (1.7 px per cell): decoding is marginal for the
    default detector in poses aligned with the pixel grid; 8 px per cell in the
    perspective removal makes it reliable, which the image must allow."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.perspectiveRemovePixelPerCell = 8
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    fine_detector = cv2.aruco.ArucoDetector(dictionary, params)
    rng = np.random.default_rng(0)
    decoded = {"default": 0, "8 px per cell": 0}
    n_poses = 12
    for _ in range(n_poses):
        image, _, _ = render_above(
            renderer,
            camera,
            8.0,
            yaw_offset_rad=float(rng.choice([0.0, rng.uniform(-np.pi, np.pi)])),
            offset_xy_m=tuple(rng.uniform(-0.5, 0.5, 2)),
        )
        decoded["default"] += 23 in detect(detector, image)
        decoded["8 px per cell"] += 23 in detect(fine_detector, image)
    assert decoded["8 px per cell"] >= n_poses - 1, decoded
    assert decoded["default"] >= n_poses // 2, decoded


def test_smallest_tag_is_decoded_just_above_the_pad(renderer, camera, bundle, detector):
    # Body 0.3 m above the pad puts the camera 0.2 m above it.
    image, position, R = render_above(renderer, camera, 0.3, yaw_offset_rad=-0.4)
    assert position[2] - PAD_HEIGHT_M == pytest.approx(0.2)
    found = detect(detector, image)
    assert 19 in found
    assert corner_errors_px(found, bundle, camera, position, R)[19] < 1.0


@pytest.mark.parametrize(
    ("height_m", "offset_xy_m", "required_ids"),
    [(1.0, (0.3, 0.2), {23, 11}), (2.5, (0.2, -0.5), {23, 11})],
)
def test_tilted_camera_and_yawed_rover_keep_corners_within_a_pixel(
    renderer, camera, bundle, detector, height_m, offset_xy_m, required_ids
):
    # 20 deg of roll looks h tan(20 deg) to the side: the offsets keep the tags in view.
    image, position, R = render_above(
        renderer,
        camera,
        height_m,
        yaw_offset_rad=1.1,
        roll_rad=math.radians(20.0),
        offset_xy_m=offset_xy_m,
    )
    found = detect(detector, image)
    assert required_ids <= set(found)
    errors = corner_errors_px(found, bundle, camera, position, R)
    assert max(errors.values()) < 1.0, errors


def test_horizon_shows_sky_above_and_ground_below(renderer, camera):
    # Pitched 80 deg at 10 m: the optical axis is 10 deg below the horizon.
    position, R = camera_above_pad(camera, 10.0, pitch_rad=math.radians(80.0))
    image = renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD)
    sky_grey = round(0.299 * SKY_RGB[0] + 0.587 * SKY_RGB[1] + 0.114 * SKY_RGB[2])
    is_sky = image == sky_grey
    # A positive pitch tilts the optical axis backward: image-down (body backward) is up.
    assert is_sky[-1].all()
    assert not is_sky[0].any()
    assert 0.2 < is_sky.mean() < 0.6
    # Looking up (pitched past 90 deg) leaves only sky; at ground level, too.
    position, R = camera_above_pad(camera, 10.0, pitch_rad=math.radians(135.0))
    assert (renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD) == sky_grey).all()
    image = renderer.render(np.array([0.0, 0.0, -1.0]), R, ROVER_XY_M, ROVER_YAW_RAD)
    assert (image == sky_grey).all()


def test_camera_just_above_the_roof_near_the_pad_edge_renders(renderer, camera):
    """Pad corners behind the camera are clipped at the near plane, not projected."""
    position = np.array([ROVER_XY_M[0] + 0.4, ROVER_XY_M[1], PAD_HEIGHT_M + 0.02])
    R = rot_z(ROVER_YAW_RAD) @ rot_y(math.radians(60.0)) @ camera.R_body_camera
    image = renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD)
    assert image.shape == (camera.height_px, camera.width_px)
    assert (image == 255).mean() > 0.1  # the white pad fills much of the view


def test_ground_texture_is_seeded(camera, bundle):
    a = make_ground_texture(5, tile_texels=128)
    np.testing.assert_array_equal(a, make_ground_texture(5, tile_texels=128))
    assert np.abs(a.astype(int) - make_ground_texture(6, tile_texels=128)).mean() > 10
    position = np.array([20.0, 30.0, 6.0])
    R = rot_z(0.3) @ camera.R_body_camera
    images = [
        HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, seed).render(
            position, R, ROVER_XY_M, ROVER_YAW_RAD
        )
        for seed in (11, 11, 12)
    ]
    np.testing.assert_array_equal(images[0], images[1])
    assert np.abs(images[0].astype(int) - images[2]).mean() > 10


def test_ground_texture_tiles_seamlessly():
    tile = make_ground_texture(3, tile_texels=256).astype(float)
    # Across the wrap the step between neighbours is like any step inside the tile.
    inside = np.abs(np.diff(tile, axis=1)).mean()
    across = np.abs(tile[:, 0] - tile[:, -1]).mean()
    assert across < 1.5 * inside


def test_rgb_render_matches_grey_render(camera, bundle):
    grey = HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, 4)
    colour = HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, 4, rgb=True)
    position, R = camera_above_pad(camera, 1.5, roll_rad=0.2)
    a = grey.render(position, R, ROVER_XY_M, ROVER_YAW_RAD)
    b = colour.render(position, R, ROVER_XY_M, ROVER_YAW_RAD)
    assert b.shape == (camera.height_px, camera.width_px, 3)
    difference = np.abs(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY).astype(int) - a)
    assert np.percentile(difference, 99) <= 6


def test_margin_extends_the_view_with_the_same_intrinsics(renderer, camera):
    position, R = camera_above_pad(camera, 2.0)
    plain = renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD)
    wide = renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD, margin_px=20)
    assert wide.shape == (camera.height_px + 40, camera.width_px + 40)
    inner = wide[20:-20, 20:-20].astype(int)
    # The ground's fade is evaluated on a grid tied to the image size: allow a grey level.
    assert np.abs(inner - plain).max() <= 2


def test_renderer_configuration_errors_name_the_field(camera, bundle):
    with pytest.raises(ValueError, match="roof_size_m"):
        HomographyRenderer(camera, bundle, (1.2, 0.0), ROOF_HEIGHT_M, 0)
    with pytest.raises(ValueError, match="roof_height_m"):
        HomographyRenderer(camera, bundle, ROOF_SIZE_M, -0.1, 0)
    renderer = HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, 0)
    with pytest.raises(ValueError, match="margin_px"):
        renderer.render(np.array([0, 0, 5.0]), np.eye(3), (0, 0), 0.0, margin_px=-1)


# ---------------------------------------------------------------------------- PyBullet
def test_tiny_renderer_offset_is_measured_and_corrected(world, camera, bundle, detector):
    raw = PyBulletCameraRenderer(camera, world.client_id, offset_correction_px=(0.0, 0.0))
    corrected = PyBulletCameraRenderer(camera, world.client_id)
    residuals = {"raw": [], "corrected": []}
    for height_m, yaw_offset, roll in ((1.2, 0.3, 0.1), (1.8, -0.9, -0.15), (2.5, 2.0, 0.0)):
        position, R = camera_above_pad(
            camera, height_m, yaw_offset_rad=yaw_offset, roll_rad=roll, offset_xy_m=(0.1, 0.2)
        )
        corners = true_corners_world(bundle)
        for name, reference in (("raw", raw), ("corrected", corrected)):
            for tag_id, found in detect(detector, reference.render(position, R)).items():
                uv, _ = camera.project_points(corners[bundle.tag_index(tag_id)], position, R)
                residuals[name].append(found - uv)
    raw_mean = np.concatenate(residuals["raw"]).mean(axis=0)
    corrected_mean = np.concatenate(residuals["corrected"]).mean(axis=0)
    print(f"\nTinyRenderer corner offset (u, v): raw {raw_mean}, corrected {corrected_mean}")
    np.testing.assert_allclose(raw_mean, TINY_RENDERER_OFFSET_PX, atol=0.2)
    np.testing.assert_allclose(corrected_mean, (0.0, 0.0), atol=0.15)


@pytest.mark.parametrize("height_m", [1.0, 2.0, 4.0])
def test_homography_renderer_agrees_with_pybullet(
    world, renderer, camera, bundle, detector, height_m
):
    reference = PyBulletCameraRenderer(camera, world.client_id)
    position, R = camera_above_pad(
        camera, height_m, yaw_offset_rad=0.4, roll_rad=0.1, offset_xy_m=(0.15, -0.1)
    )
    ours = detect(detector, renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD))
    theirs = detect(detector, reference.render(position, R))
    assert 23 in ours and 23 in theirs
    # A tag at the edge of decodability (tag 11 at 4 m, 10 px) may be decoded by only one
    # of them: PyBullet samples textures nearest-neighbour, the planar renderer filters.
    corners = true_corners_world(bundle)
    marginal = set()
    for tag_id in bundle.tag_ids:
        uv, _ = camera.project_points(corners[bundle.tag_index(tag_id)], position, R)
        if np.linalg.norm(uv[0] - uv[1]) < 12.0:
            marginal.add(tag_id)
    assert set(ours) ^ set(theirs) <= marginal
    for tag_id in set(ours) & set(theirs):
        assert np.abs(ours[tag_id] - theirs[tag_id]).max() < 2.0, tag_id


def test_pybullet_renderer_returns_grey_and_rgb(world, camera):
    position, R = camera_above_pad(camera, 2.0)
    grey = PyBulletCameraRenderer(camera, world.client_id).render(position, R)
    rgb = PyBulletCameraRenderer(camera, world.client_id, rgb=True).render(position, R)
    assert grey.shape == (camera.height_px, camera.width_px) and grey.dtype == np.uint8
    assert rgb.shape == (camera.height_px, camera.width_px, 3)
    # A white spot of the pad (beside the tags) is white, with flat lighting.
    pad_origin = np.array([ROVER_XY_M[0], ROVER_XY_M[1], PAD_HEIGHT_M])
    white_spot = pad_origin + rot_z(ROVER_YAW_RAD) @ [0.0, 0.27, 0.0]
    uv, _ = camera.project_points(white_spot[None], position, R)
    u, v = np.rint(uv[0]).astype(int)
    assert grey[v, u] > 240
    assert tuple(rgb[v, u]) == (grey[v, u],) * 3


def test_render_time_per_frame_is_reported(world, renderer, camera):
    """Prints the cost of a 640x480 frame (run with -s); never asserts a timing."""
    reference = PyBulletCameraRenderer(camera, world.client_id)
    poses = [camera_above_pad(camera, h, yaw_offset_rad=0.3, roll_rad=0.1) for h in (1, 4, 10)]
    timings = {}
    for name, render, repeats in (
        ("HomographyRenderer", lambda p, R: renderer.render(p, R, ROVER_XY_M, ROVER_YAW_RAD), 30),
        ("PyBulletCameraRenderer (TinyRenderer)", reference.render, 3),
    ):
        start = time.perf_counter()
        for _ in range(repeats):
            for position, R in poses:
                render(position, R)
        timings[name] = (time.perf_counter() - start) / (repeats * len(poses)) * 1e3
    print()
    for name, ms in timings.items():
        print(f"{name}: {ms:.2f} ms per {camera.width_px}x{camera.height_px} frame")
    assert all(ms > 0 for ms in timings.values())


# ---------------------------------------------------------------------------- effects
def flat_image(camera: CameraConfig, grey: int = 128) -> np.ndarray:
    return np.full((camera.height_px, camera.width_px), grey, dtype=np.uint8)


def test_default_effects_leave_the_image_unchanged(renderer, camera):
    image, _, _ = render_above(renderer, camera, 2.0)
    config = CameraEffectsConfig()
    assert config.is_identity
    out = apply_effects(image, np.random.default_rng(0), config, camera)
    np.testing.assert_array_equal(out, image)


def test_noise_standard_deviation_matches_sigma(camera):
    config = CameraEffectsConfig(noise_sigma=6.0)
    out = apply_effects(flat_image(camera), np.random.default_rng(1), config, camera)
    noise = out.astype(float) - 128.0
    assert abs(noise.mean()) < 0.1
    assert noise.std() == pytest.approx(6.0, rel=0.1)


def test_effects_are_seeded(renderer, camera):
    image, _, _ = render_above(renderer, camera, 2.0)
    config = CameraEffectsConfig(noise_sigma=3.0, gain_range=(0.7, 1.3), offset_range=(-20, 20))

    def run(seed):
        rng = np.random.default_rng(seed)
        exposure = draw_exposure(config, rng)
        return apply_effects(image, rng, config, camera, exposure=exposure)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_exposure_is_drawn_from_the_ranges_and_applied(camera):
    config = CameraEffectsConfig(gain_range=(0.5, 1.5), offset_range=(-30.0, 10.0))
    rng = np.random.default_rng(2)
    draws = [draw_exposure(config, rng) for _ in range(200)]
    gains = np.array([d.gain for d in draws])
    offsets = np.array([d.offset_grey for d in draws])
    assert 0.5 <= gains.min() and gains.max() <= 1.5 and gains.std() > 0.2
    assert -30.0 <= offsets.min() and offsets.max() <= 10.0
    out = apply_effects(flat_image(camera, 100), rng, config, camera, exposure=Exposure(1.5, -10.0))
    assert (out == 140).all()
    saturated = apply_effects(
        flat_image(camera, 200), rng, config, camera, exposure=Exposure(1.5, 0.0)
    )
    assert (saturated == 255).all()
    with pytest.raises(ValueError, match="draw_exposure"):
        apply_effects(flat_image(camera), rng, config, camera)


def test_motion_blur_is_zero_without_motion(renderer, camera):
    image, _, _ = render_above(renderer, camera, 2.0)
    config = CameraEffectsConfig(exposure_time_s=0.02)
    out = apply_effects(image, np.random.default_rng(0), config, camera, scene_depth_m=2.0)
    np.testing.assert_array_equal(out, image)
    # 0.01 m/s at 2 m for 20 ms moves the image 0.03 px: below half a pixel, skipped.
    assert motion_blur_kernel(camera, 0.02, (0.01, 0.0, 0.0), 2.0) is None
    with pytest.raises(ValueError, match="scene_depth_m"):
        apply_effects(image, np.random.default_rng(0), config, camera)


def test_motion_blur_smears_along_the_image_motion(camera):
    # 1 m/s along camera x at 2 m depth for 20 ms: f * 1 * 0.02 / 2 = 2.7 px along u.
    velocity = np.array([1.0, 0.0, 0.0])
    expected_length = camera.fx_px * 1.0 * 0.02 / 2.0
    kernel = motion_blur_kernel(camera, 0.02, velocity, 2.0)
    assert kernel is not None and kernel.sum() == pytest.approx(1.0, abs=1e-6)
    rows, cols = np.indices(kernel.shape)
    centre = (kernel.shape[0] - 1) / 2
    assert (kernel * cols).sum() == pytest.approx(centre, abs=1e-6)  # no shift
    assert (kernel * rows).sum() == pytest.approx(centre, abs=1e-6)
    spread_u = math.sqrt((kernel * (cols - centre) ** 2).sum())
    spread_v = math.sqrt((kernel * (rows - centre) ** 2).sum())
    # A uniform segment of length L has standard deviation L / sqrt(12) (+ the splat's).
    assert spread_u == pytest.approx(expected_length / math.sqrt(12), abs=0.2)
    assert spread_v < 0.05

    config = CameraEffectsConfig(exposure_time_s=0.02)
    dot = np.zeros((camera.height_px, camera.width_px), np.uint8)
    dot[240, 300:303] = 255
    dot[200:203, 320] = 255
    out = apply_effects(
        dot,
        np.random.default_rng(0),
        config,
        camera,
        camera_velocity_camera_mps=velocity,
        scene_depth_m=2.0,
    )
    assert np.count_nonzero(out[240]) > 3  # the horizontal run got longer
    assert np.count_nonzero(out[:, 301]) == 1  # and no taller
    # Rotation about camera y moves the image along u too: f * w_y * T.
    turning = motion_blur_kernel(camera, 0.02, (0, 0, 0), 2.0, (0.0, 0.5, 0.0))
    assert turning is not None and turning.shape[0] >= math.ceil(camera.fx_px * 0.5 * 0.02 / 2)


def test_distortion_moves_corners_where_the_model_says(renderer, camera, bundle, detector):
    config = CameraEffectsConfig(k1=-0.04, k2=0.002)
    margin = distortion_margin_px(config, camera)
    assert margin > 20
    position, R = camera_above_pad(camera, 1.5, yaw_offset_rad=0.4, offset_xy_m=(0.4, 0.3))
    ideal = renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD, margin_px=margin)
    distorted = apply_effects(ideal, np.random.default_rng(0), config, camera)
    assert distorted.shape == (camera.height_px, camera.width_px)
    found = detect(detector, distorted)
    assert 23 in found
    corners = true_corners_world(bundle)
    for tag_id, detected in found.items():
        uv, _ = camera.project_points(corners[bundle.tag_index(tag_id)], position, R)
        expected = distort_points(uv, config, camera)
        assert np.abs(detected - expected).max() < 1.0, tag_id
        # Undistorting the detections recovers the pinhole corners.
        assert np.abs(undistort_points(detected, config, camera) - uv).max() < 1.0
        # And solvePnP with the same coefficients sees the same thing.
        np.testing.assert_allclose(
            cv2.undistortPoints(
                detected.reshape(-1, 1, 2).astype(np.float64),
                camera.intrinsics_matrix(),
                distortion_coefficients(config),
                P=camera.intrinsics_matrix(),
            ).reshape(-1, 2),
            undistort_points(detected, config, camera),
            atol=0.05,
        )
    # Without the margin the border is replicated, and the image keeps its size.
    unpadded = renderer.render(position, R, ROVER_XY_M, ROVER_YAW_RAD)
    assert apply_effects(unpadded, np.random.default_rng(0), config, camera).shape == (
        camera.height_px,
        camera.width_px,
    )


def test_undistort_inverts_distort(camera):
    config = CameraEffectsConfig(k1=0.05, k2=-0.003)
    points = np.random.default_rng(0).uniform((0, 0), (639, 479), (200, 2))
    np.testing.assert_allclose(
        distort_points(undistort_points(points, config, camera), config, camera),
        points,
        atol=1e-9,
    )
    assert distortion_margin_px(config, camera) == 0  # pincushion needs no margin


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"k1": 1.5}, "k1"),
        ({"k2": "0.1"}, "k2"),
        ({"gain_range": (1.5, 1.0)}, "gain_range"),
        ({"gain_range": (0.0, 1.0)}, "gain_range"),
        ({"offset_range": (0.0, 200.0)}, "offset_range"),
        ({"noise_sigma": -1.0}, "noise_sigma"),
        ({"exposure_time_s": 0.5}, "exposure_time_s"),
    ],
)
def test_effects_configuration_errors_name_the_field(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        CameraEffectsConfig(**kwargs)


def test_folding_distortion_and_wrong_image_size_are_rejected(camera):
    with pytest.raises(ValueError, match="fold"):
        distortion_margin_px(CameraEffectsConfig(k1=-0.2), camera)
    odd = np.zeros((camera.height_px + 3, camera.width_px + 3), np.uint8)
    with pytest.raises(ValueError, match="margin"):
        apply_effects(odd, np.random.default_rng(0), CameraEffectsConfig(), camera)
    with pytest.raises(TypeError, match="uint8"):
        apply_effects(
            flat_image(camera).astype(float),
            np.random.default_rng(0),
            CameraEffectsConfig(),
            camera,
        )
