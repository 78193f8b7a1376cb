"""The rendered-image detector on synthetic views of the pad texture: pose, ids, onboard chain."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_land_env.sensors.camera import R_BODY_CAMERA, CameraConfig
from uav_land_env.sensors.detector import (
    BundleDetector,
    Detection,
    DetectorConfig,
    refine_corners_by_edges,
)
from uav_land_env.sensors.geometric_tags import GeometricTagModelConfig, GeometricTagSensor
from uav_land_env.sensors.tag_block import MAX_AGE_S, TAG_BLOCK_KEYS, TAG_BLOCK_SPACES
from uav_land_env.sensors.tag_bundle import PAD_TEXTURE_PX_PER_M, TagBundleConfig

CAMERA = CameraConfig()
BUNDLE = TagBundleConfig()
TEXTURE = BUNDLE.make_pad_texture()
BACKGROUND = 128
SUPERSAMPLE = 3
PAD_ORIGIN = np.array([5.0, 5.0, 0.36])
PAD_YAW = 0.4
R_WORLD_PAD = Rotation.from_euler("z", PAD_YAW).as_matrix()
MOUNT_M = np.array(CAMERA.mount_position_body_m)


def rot(seq: str, angles) -> np.ndarray:
    return Rotation.from_euler(seq, angles).as_matrix()


def texture_to_pad(px_per_m: float = PAD_TEXTURE_PX_PER_M) -> np.ndarray:
    """Homogeneous map from texture (column, row) pixel centres to pad (x, y) metres.

    Image-up is pad +x and image-right pad -y, and the texture spans exactly the pad, so
    texel (c, r) has its centre at x = L/2 - (r + 0.5)/ppm, y = W/2 - (c + 0.5)/ppm.
    """
    half_x, half_y = BUNDLE.pad_size_m[0] / 2.0, BUNDLE.pad_size_m[1] / 2.0
    step = 1.0 / px_per_m
    return np.array(
        [[0.0, -step, half_x - step / 2.0], [-step, 0.0, half_y - step / 2.0], [0.0, 0.0, 1.0]]
    )


def render(
    R_camera_pad: np.ndarray,
    t_camera_pad_m: np.ndarray,
    camera: CameraConfig = CAMERA,
    principal_shift_px=(0.0, 0.0),
    margin_px: int = 0,
    texture: np.ndarray = TEXTURE,
) -> np.ndarray:
    """Pinhole view of the pad on a grey background: ``H = K [r1 r2 t]`` (pad z = 0).

    Rendered ``SUPERSAMPLE`` times larger and area-averaged down (anti-aliasing); the
    supersampled intrinsics keep pixel centres aligned: ``u' = s (u + 0.5) - 0.5``.
    ``margin_px`` extra pixels on every side (the principal point moves with them), and
    ``principal_shift_px`` moves the principal point (a renderer's offset).
    """
    s = SUPERSAMPLE
    K = camera.intrinsics_matrix()
    K[0, 2] += margin_px + principal_shift_px[0]
    K[1, 2] += margin_px + principal_shift_px[1]
    to_supersampled = np.array([[s, 0.0, (s - 1) / 2.0], [0.0, s, (s - 1) / 2.0], [0.0, 0.0, 1.0]])
    plane = np.column_stack([R_camera_pad[:, 0], R_camera_pad[:, 1], t_camera_pad_m])
    H = to_supersampled @ K @ plane @ texture_to_pad()
    size = (camera.width_px + 2 * margin_px, camera.height_px + 2 * margin_px)
    big = cv2.warpPerspective(
        texture,
        H,
        (size[0] * s, size[1] * s),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=BACKGROUND,
    )
    return cv2.resize(big, size, interpolation=cv2.INTER_AREA)


def camera_pose_of_pad(
    body_position: np.ndarray, R_world_body: np.ndarray, pad_origin=PAD_ORIGIN, R_world_pad=None
) -> tuple[np.ndarray, np.ndarray]:
    R_world_pad = R_WORLD_PAD if R_world_pad is None else R_world_pad
    camera_position, R_world_camera = CAMERA.camera_pose_world(body_position, R_world_body)
    return R_world_camera.T @ R_world_pad, R_world_camera.T @ (pad_origin - camera_position)


def render_world(body_position, R_world_body, **kwargs) -> np.ndarray:
    return render(*camera_pose_of_pad(body_position, R_world_body), **kwargs)


def above_pad(height_m: float, offset_m=(0.0, 0.0)) -> np.ndarray:
    """Body position ``height_m`` above the landing point (the camera is 0.10 m lower)."""
    return PAD_ORIGIN + [offset_m[0], offset_m[1], height_m]


def aimed_at_pad(height_m: float, R_world_body: np.ndarray) -> np.ndarray:
    """Body position ``height_m`` above the pad whose optical axis hits the landing point."""
    axis = (R_world_body @ R_BODY_CAMERA)[:, 2]
    camera_height = height_m + (R_world_body @ MOUNT_M)[2]
    camera_xy = -axis[:2] * camera_height / -axis[2]
    return above_pad(height_m, camera_xy - (R_world_body @ MOUNT_M)[:2])


def aligned(yaw_offset: float = 0.0) -> np.ndarray:
    """Level, facing along the rover (plus ``yaw_offset``)."""
    return rot("z", PAD_YAW + yaw_offset)


def true_relative(body_position) -> np.ndarray:
    return PAD_ORIGIN - body_position


def yaw_error(reported: float, truth: float = PAD_YAW) -> float:
    return abs((reported - truth + math.pi) % (2 * math.pi) - math.pi)


def expected_normal(R_world_body: np.ndarray) -> np.ndarray:
    return (R_world_body @ R_BODY_CAMERA).T @ [0.0, 0.0, 1.0]


def pose_errors(detector, R_camera_pad, t_camera_pad, image, hint=None):
    pose = detector.estimate_pose(detector.detect(image), hint)
    assert pose is not None
    position_error = np.linalg.norm(pose.t_camera_pad_m - t_camera_pad)
    # Yaw about the pad normal: the estimated pad x axis seen in the true pad frame.
    relative = R_camera_pad.T @ pose.R_camera_pad
    yaw = abs(math.atan2(relative[1, 0], relative[0, 0]))
    tilt = math.acos(np.clip(pose.R_camera_pad[:, 2] @ R_camera_pad[:, 2], -1.0, 1.0))
    return position_error, yaw, tilt, pose


def assert_not_visible(block, age_s=MAX_AGE_S):
    for key in TAG_BLOCK_KEYS:
        if key == "tag_age_s":
            np.testing.assert_allclose(block[key], [age_s], atol=1e-5)
        else:
            assert not np.any(block[key]), key


def marker_on_grey(tag_id: int, side_px: int, center=(320, 240)) -> np.ndarray:
    """A tag36h11 marker with its white margin pasted on the grey background."""
    image = np.full((CAMERA.height_px, CAMERA.width_px), BACKGROUND, dtype=np.uint8)
    printed = cv2.copyMakeBorder(
        _marker(tag_id, side_px),
        side_px // 8,
        side_px // 8,
        side_px // 8,
        side_px // 8,
        cv2.BORDER_CONSTANT,
        value=255,
    )
    top, left = center[1] - printed.shape[0] // 2, center[0] - printed.shape[1] // 2
    image[top : top + printed.shape[0], left : left + printed.shape[1]] = printed
    return image


def _marker(tag_id: int, side_px: int) -> np.ndarray:
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    return cv2.aruco.generateImageMarker(dictionary, tag_id, side_px)


@pytest.fixture
def detector() -> BundleDetector:
    return BundleDetector(CAMERA, BUNDLE, DetectorConfig())


# -- pose accuracy ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("height_m", "max_error_m"), [(1.0, 0.01), (2.0, 0.02), (4.0, 0.05)], ids=["1m", "2m", "4m"]
)
def test_pose_straight_above_the_pad(detector, height_m, max_error_m):
    body = above_pad(height_m, (0.04, -0.03))
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned(0.3))
    image = render(R_camera_pad, t_camera_pad)
    position_error, yaw, _, pose = pose_errors(
        detector, R_camera_pad, t_camera_pad, image, expected_normal(aligned(0.3))
    )
    assert position_error < max_error_m
    assert yaw < math.radians(2.0)
    assert pose.reprojection_error_px < 0.5


@pytest.mark.parametrize("height_m", [2.0, 4.0])
def test_pose_from_a_blurred_noisy_frame(detector, height_m):
    # Blur 0.8 px and noise 6 grey levels.  Depth is the weak axis (it rests on the apparent
    # tag size): the analytic sensor's default depth sigma at 4 m is 6 cm.
    rng = np.random.default_rng(7)
    for yaw_offset in (0.5, -2.0, 2.9):
        R_world_body = aligned(yaw_offset) @ rot("xy", rng.uniform(-0.15, 0.15, 2))
        body = aimed_at_pad(height_m, R_world_body)
        image = cv2.GaussianBlur(render_world(body, R_world_body), (0, 0), 0.8)
        image = np.clip(image + rng.normal(0.0, 6.0, image.shape), 0, 255).astype(np.uint8)
        block = detector.measure(0.0, image, body, R_world_body)
        error = block["tag_position_m"] - true_relative(body)
        assert np.linalg.norm(error[:2]) < 0.005 * height_m
        assert abs(error[2]) < 0.02 * height_m
        assert yaw_error(float(block["tag_yaw_rad"][0])) < math.radians(1.0)


def test_id_23_is_detected_from_8_m(detector):
    for offset, yaw_offset in [((0.0, 0.0), 0.0), ((0.6, -0.4), 1.0), ((-0.5, 0.7), -2.0)]:
        body, R_world_body = above_pad(8.0, offset), aligned(yaw_offset)
        block = detector.measure(0.0, render_world(body, R_world_body), body, R_world_body)
        assert block["tag_ids_seen"][0] == 1.0
        assert block["tag_ids_seen"][2] == 0.0
        np.testing.assert_allclose(block["tag_position_m"], true_relative(body), atol=0.3)


def test_id_19_and_a_good_pose_just_above_the_pad(detector):
    body = above_pad(0.3)  # camera 0.2 m above the pad: id 19 is 67 px wide
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned(0.5))
    image = render(R_camera_pad, t_camera_pad)
    detection = detector.detect(image)
    assert detection.tag_ids == (19,)  # 23 and 11 are cut by the image border
    position_error, yaw, tilt, _ = pose_errors(detector, R_camera_pad, t_camera_pad, image)
    assert position_error < 0.003
    assert yaw < math.radians(1.0)
    assert tilt < math.radians(2.0)
    block = detector.measure(0.0, image, body, aligned(0.5))
    np.testing.assert_allclose(block["tag_position_m"], true_relative(body), atol=0.003)
    assert yaw_error(float(block["tag_yaw_rad"][0])) < math.radians(1.0)


def test_single_tag_ippe_picks_the_tilt_that_fits(detector):
    # Only id 19 is decodable from 0.3 m, here under a 20 deg roll: the flipped IPPE
    # solution fits worse, and the expected normal agrees.
    R_world_body = aligned() @ rot("x", math.radians(20.0))
    body = aimed_at_pad(0.3, R_world_body)
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, R_world_body)
    image = render(R_camera_pad, t_camera_pad)
    assert detector.detect(image).tag_ids == (19,)
    for hint in (None, expected_normal(R_world_body)):
        position_error, yaw, tilt, _ = pose_errors(
            detector, R_camera_pad, t_camera_pad, image, hint
        )
        assert position_error < 0.002
        assert yaw < math.radians(0.5)
        assert tilt < math.radians(1.0)
    block = detector.measure(0.0, image, body, R_world_body)
    np.testing.assert_allclose(block["tag_position_m"], true_relative(body), atol=0.002)

    # Only id 23 from 6 m.  An 18 px tag barely constrains its tilt (8 deg moves its corners
    # 0.1 px), which the 0.3 m lever arm from id 23 to the bundle origin turns into cm.
    R_world_body = aligned(-1.2)
    body = above_pad(6.0, (0.3, 0.2))
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, R_world_body)
    image = render(R_camera_pad, t_camera_pad)
    assert detector.detect(image).tag_ids == (23,)
    hint = expected_normal(R_world_body)
    position_error, yaw, tilt, _ = pose_errors(detector, R_camera_pad, t_camera_pad, image, hint)
    assert position_error < 0.015 * np.linalg.norm(t_camera_pad)
    assert yaw < math.radians(2.0)
    assert tilt < math.radians(10.0)


def test_ippe_square_corner_order_gives_the_tag_yaw():
    # Any other corner order than OpenCV's IPPE_SQUARE one would show up as a 90 or
    # 180 deg yaw error (or a mirrored pose with a large reprojection error).
    detector = BundleDetector()
    for yaw_offset in (0.0, 0.7, 1.6, -2.4, 3.1):
        body = above_pad(0.4)
        R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned(yaw_offset))
        _, yaw, _, pose = pose_errors(
            detector, R_camera_pad, t_camera_pad, render(R_camera_pad, t_camera_pad)
        )
        assert yaw < math.radians(1.0)
        assert pose.reprojection_error_px < 0.2


def test_edge_refinement_removes_the_corner_bias():
    body = above_pad(2.0, (0.1, 0.0))
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned(0.6))
    image = render(R_camera_pad, t_camera_pad)
    raw = BundleDetector(config=DetectorConfig(edge_refinement=False)).detect(image)
    truth = np.array(
        [
            CAMERA.project_camera_points(
                BUNDLE.tag_corners_pad_m()[k] @ R_camera_pad.T + t_camera_pad
            )[0]
            for k in raw.bundle_indices
        ]
    )
    refined = refine_corners_by_edges(image, raw.corners_px)
    raw_error = np.sqrt(np.mean(np.sum((raw.corners_px - truth) ** 2, axis=2)))
    refined_error = np.sqrt(np.mean(np.sum((refined - truth) ** 2, axis=2)))
    assert refined_error < 0.1
    assert refined_error < 0.5 * raw_error
    np.testing.assert_array_equal(
        refine_corners_by_edges(image, np.zeros((0, 4, 2))).shape, (0, 4, 2)
    )


# -- the onboard chain -----------------------------------------------------------------------


TILTED = {
    "roll20": rot("x", math.radians(20.0)),
    "pitch15": rot("y", math.radians(-15.0)),
    "roll15-pitch18": rot("xy", np.radians([15.0, 18.0])),
}


@pytest.mark.parametrize("yaw_offset", [0.3, -1.1, 2.6])
@pytest.mark.parametrize("tilt", TILTED.values(), ids=TILTED.keys())
def test_tilted_camera_reports_the_world_position(detector, tilt, yaw_offset):
    R_world_body = aligned(yaw_offset) @ tilt
    body = aimed_at_pad(2.0, R_world_body)
    image = render_world(body, R_world_body)
    block = detector.measure(1.0, image, body, R_world_body)
    assert block["tag_visible"][0] == 1.0
    np.testing.assert_allclose(block["tag_position_m"], true_relative(body), atol=0.02)
    assert yaw_error(float(block["tag_yaw_rad"][0])) < math.radians(2.0)
    assert block["tag_age_s"][0] == 0.0


def test_the_block_matches_the_noise_free_analytic_sensor(detector):
    # Same frames and conventions as GeometricTagSensor: with zero pixel noise it reports
    # the truth, and the rendered detector must agree with it.
    R_world_body = aligned(0.8) @ rot("xy", [0.2, -0.1])
    body = aimed_at_pad(2.0, R_world_body)
    sensor = GeometricTagSensor(CAMERA, BUNDLE, GeometricTagModelConfig(pixel_noise_px=0.0))
    analytic = sensor.measure(
        0.0, np.random.default_rng(0), body, R_world_body, R_world_body, PAD_ORIGIN, R_WORLD_PAD
    )
    rendered = detector.measure(0.0, render_world(body, R_world_body), body, R_world_body)
    assert analytic["tag_visible"][0] == rendered["tag_visible"][0] == 1.0
    np.testing.assert_allclose(rendered["tag_position_m"], analytic["tag_position_m"], atol=0.02)
    np.testing.assert_allclose(rendered["tag_yaw_rad"], analytic["tag_yaw_rad"], atol=0.02)
    # The pixel centre is the mean of the seen tags' pinhole corners.
    corners_px, _ = sensor.project_tag_corners(body, R_world_body, PAD_ORIGIN, R_WORLD_PAD)
    seen = rendered["tag_ids_seen"].astype(bool)
    np.testing.assert_array_equal(seen, [True, True, False])
    np.testing.assert_allclose(
        rendered["tag_pixel_center_px"], corners_px[seen].reshape(-1, 2).mean(axis=0), atol=0.1
    )


def test_attitude_estimate_error_rotates_the_report(detector):
    R_true = aligned(0.2) @ rot("x", math.radians(18.0))
    body = aimed_at_pad(2.0, R_true)
    image = render_world(body, R_true)
    R_error = rot("xyz", np.radians([1.5, -2.0, 3.0]))
    R_est = R_error @ R_true
    truth_block = detector.measure(0.0, image, body, R_true)
    est_block = detector.measure(0.0, image, body, R_est)
    # Same image, same camera-frame pose: the report turns by R_est R_true^T exactly.
    np.testing.assert_allclose(
        est_block["tag_position_m"], R_error @ truth_block["tag_position_m"], atol=1e-4
    )
    rotated_x = R_error @ R_WORLD_PAD[:, 0]
    assert yaw_error(
        float(est_block["tag_yaw_rad"][0]), math.atan2(rotated_x[1], rotated_x[0])
    ) < math.radians(2.0)
    # ... and the error now shows in the world position (about 2 m x 3.5 deg = 0.1 m).
    assert np.linalg.norm(est_block["tag_position_m"] - true_relative(body)) > 0.05


# -- what must not be detected ---------------------------------------------------------------


def blank(value: int) -> np.ndarray:
    return np.full((CAMERA.height_px, CAMERA.width_px), value, dtype=np.uint8)


def test_frames_without_the_bundle_give_a_clean_empty_block(detector):
    rng = np.random.default_rng(3)
    noise = rng.integers(0, 256, (CAMERA.height_px, CAMERA.width_px), dtype=np.uint8)
    coarse_noise = cv2.resize(
        rng.integers(0, 2, (60, 80), dtype=np.uint8) * 255,
        (640, 480),
        interpolation=cv2.INTER_NEAREST,
    )
    # Only id 23 would be decodable from 6 m; put its centre on the image's left border.
    body = above_pad(6.0)
    R_world_body = aligned(0.5)
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, R_world_body)
    center_23 = R_camera_pad @ BUNDLE.tag_centers_pad_m()[0] + t_camera_pad
    shift = np.array([-center_23[0] - (CAMERA.cx_px + 0.5) * center_23[2] / CAMERA.fx_px, 0, 0])
    partial = render(R_camera_pad, t_camera_pad + shift)
    shown = BUNDLE.tag_corners_pad_m()[0] @ R_camera_pad.T + t_camera_pad + shift
    u_corners = CAMERA.project_camera_points(shown)[0][:, 0]
    assert u_corners.min() < -5.0 and u_corners.max() > 5.0  # id 23 really is cut
    frames = {
        "no pad": render(R_camera_pad, t_camera_pad + [40.0, 0.0, 0.0]),
        "blank": blank(0),
        "saturated": blank(255),
        "grey": blank(BACKGROUND),
        "noise": noise,
        "coarse noise": coarse_noise,
        "partial tag": partial,
        "foreign id": marker_on_grey(5, 120),
        "rgb noise": rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
    }
    for name, image in frames.items():
        block = detector.measure(0.0, image, body, R_world_body)
        assert_not_visible(block)
        assert detector.detect(image).n_tags == 0, name
    assert detector.last_detection_time_s is None


def clutter(rng: np.random.Generator) -> np.ndarray:
    """Random rectangles and bundle markers, some rotated, scaled or cut by the border."""
    image = np.full((CAMERA.height_px, CAMERA.width_px), rng.integers(0, 256), dtype=np.uint8)
    for _ in range(rng.integers(1, 12)):
        x, y = rng.integers(-80, 640), rng.integers(-80, 480)
        w, h = rng.integers(2, 200, size=2)
        cv2.rectangle(image, (int(x), int(y)), (int(x + w), int(y + h)), int(rng.integers(256)), -1)
    for _ in range(rng.integers(0, 3)):
        side = int(rng.integers(8, 160))
        marker = cv2.copyMakeBorder(
            _marker(int(rng.choice(BUNDLE.tag_ids)), side),
            4,
            4,
            4,
            4,
            cv2.BORDER_CONSTANT,
            value=255,
        )
        center = rng.uniform([-50, -50], [690, 530])
        M = cv2.getRotationMatrix2D(
            (marker.shape[1] / 2, marker.shape[0] / 2), rng.uniform(0, 360), 1
        )
        M[:, 2] += center - [marker.shape[1] / 2, marker.shape[0] / 2]
        cv2.warpAffine(marker, M, (640, 480), dst=image, borderMode=cv2.BORDER_TRANSPARENT)
    if rng.random() < 0.5:
        noise = rng.normal(0.0, rng.uniform(1, 60), image.shape)
        image = np.clip(image + noise, 0, 255).astype(np.uint8)
    return image


def test_random_frames_never_raise_and_stay_in_bounds(detector):
    rng = np.random.default_rng(11)
    R_world_body = aligned() @ rot("xy", [0.1, -0.2])
    visible = 0
    for step in range(40):
        block = detector.measure(0.05 * step, clutter(rng), above_pad(3.0), R_world_body)
        for key, (shape, low, high) in TAG_BLOCK_SPACES.items():
            assert block[key].shape == shape
            assert np.all(np.isfinite(block[key]))
            assert np.all(block[key] >= np.float32(low)) and np.all(block[key] <= np.float32(high))
        visible += int(block["tag_visible"][0])
    # A flat marker seen head-on is a valid bundle detection; some frames must have one.
    assert 0 < visible < 40


def test_foreign_and_duplicate_ids_are_ignored(detector):
    body = above_pad(3.0)
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned())
    image = render(R_camera_pad, t_camera_pad)
    # A foreign marker (id 5) and a second copy of id 11 beside the pad.
    image[20:140, 20:140] = cv2.copyMakeBorder(
        _marker(5, 96), 12, 12, 12, 12, cv2.BORDER_CONSTANT, value=255
    )
    clean = detector.detect(render(R_camera_pad, t_camera_pad))
    detection = detector.detect(image)
    assert detection.tag_ids == clean.tag_ids == (23, 11)
    image[300:460, 20:180] = cv2.copyMakeBorder(
        _marker(11, 128), 16, 16, 16, 16, cv2.BORDER_CONSTANT, value=255
    )
    assert detector.detect(image).tag_ids == (23,)
    block = detector.measure(0.0, image, body, aligned())
    np.testing.assert_array_equal(block["tag_ids_seen"], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(block["tag_position_m"], true_relative(body), atol=0.05)


def test_a_fit_over_the_error_limit_is_rejected():
    strict = BundleDetector(config=DetectorConfig(max_reprojection_error_px=1e-4))
    body = above_pad(2.0)
    image = render_world(body, aligned())
    assert strict.detect(image).n_tags == 2
    assert strict.estimate_pose(strict.detect(image)) is None
    assert_not_visible(strict.measure(0.0, image, body, aligned()))
    empty = Detection((), np.zeros(0, dtype=int), np.zeros((0, 4, 2)), np.zeros((0, 4, 2)))
    assert strict.estimate_pose(empty) is None


# -- the block ---------------------------------------------------------------------------------


def test_block_layout_bounds_and_age(detector):
    body = above_pad(2.0, (0.2, -0.1))
    seen = render_world(body, aligned())
    frames = [(0.0, seen), (0.5, blank(0)), (1.25, blank(255)), (2.0, seen), (2.05, blank(0))]
    ages = []
    for time_s, image in frames:
        block = detector.measure(time_s, image, body, aligned())
        assert tuple(block) == TAG_BLOCK_KEYS
        for key, (shape, low, high) in TAG_BLOCK_SPACES.items():
            assert block[key].shape == shape, key
            assert block[key].dtype == np.float32, key
            assert np.all(block[key] >= np.float32(low)) and np.all(block[key] <= np.float32(high))
        ages.append(float(block["tag_age_s"][0]))
    np.testing.assert_allclose(ages, [0.0, 0.5, 1.25, 0.0, 0.05], atol=1e-6)
    assert detector.last_detection_time_s == 2.0
    detector.reset()
    assert detector.last_detection_time_s is None
    assert_not_visible(detector.measure(3.0, blank(0), body, aligned()), MAX_AGE_S)
    block = detector.measure(3.0, seen, body, aligned())
    np.testing.assert_array_equal(block["tag_ids_seen"], [1.0, 1.0, 0.0])
    assert 0.0 < block["tag_reprojection_error_px"][0] < 0.5
    corners = detector.detect(seen).ideal_corners_px
    np.testing.assert_allclose(
        block["tag_pixel_center_px"], corners.reshape(-1, 2).mean(axis=0), atol=1e-3
    )


def test_colour_images_are_accepted_and_bad_arrays_are_refused(detector):
    body = above_pad(2.0)
    grey = render_world(body, aligned())
    rgb = np.repeat(grey[:, :, None], 3, axis=2)
    rgba = np.concatenate([rgb, np.full_like(grey[:, :, None], 255)], axis=2)
    expected = detector.detect(grey).corners_px
    for image in (rgb, rgba, grey[:, :, None]):
        np.testing.assert_allclose(detector.detect(image).corners_px, expected, atol=1e-6)
    with pytest.raises(TypeError, match="uint8"):
        detector.detect(grey.astype(np.float32))
    with pytest.raises(ValueError, match="480x640"):
        detector.detect(grey[:, :320])
    with pytest.raises(ValueError, match="channels"):
        detector.detect(np.zeros((480, 640, 2), dtype=np.uint8))


# -- distortion and renderer offsets -----------------------------------------------------------


def distort(image_with_margin: np.ndarray, k1: float, k2: float, margin_px: int) -> np.ndarray:
    """Radially distorted frame from a pinhole frame rendered with ``margin_px`` margins."""
    u, v = np.meshgrid(
        np.arange(CAMERA.width_px, dtype=float), np.arange(CAMERA.height_px, dtype=float)
    )
    distorted = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    K = CAMERA.intrinsics_matrix()
    converge = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    dist = np.array([k1, k2, 0.0, 0.0])
    ideal = cv2.undistortPoints(distorted, K, dist, P=K, criteria=converge).reshape(
        CAMERA.height_px, CAMERA.width_px, 2
    )
    return cv2.remap(
        image_with_margin,
        (ideal[..., 0] + margin_px).astype(np.float32),
        (ideal[..., 1] + margin_px).astype(np.float32),
        cv2.INTER_LINEAR,
    )


def test_radial_distortion_is_undone_before_the_fit():
    k1, k2, margin = -0.25, 0.06, 200
    body = above_pad(1.5, (0.35, 0.25))
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned(0.4))
    image = distort(render(R_camera_pad, t_camera_pad, margin_px=margin), k1, k2, margin)
    matched = BundleDetector(config=DetectorConfig(radial_distortion=(k1, k2)))
    error, yaw, _, _ = pose_errors(matched, R_camera_pad, t_camera_pad, image)
    assert error < 0.01
    assert yaw < math.radians(1.0)
    ignored = BundleDetector(config=DetectorConfig(max_reprojection_error_px=100.0))
    assert pose_errors(ignored, R_camera_pad, t_camera_pad, image)[0] > 3 * error


def test_corner_offset_undoes_a_shifted_renderer():
    body = above_pad(2.0, (0.1, 0.1))  # ids 23 and 11; 19 is far too small
    R_camera_pad, t_camera_pad = camera_pose_of_pad(body, aligned())
    shifted = render(R_camera_pad, t_camera_pad, principal_shift_px=(0.5, -0.5))
    corrected = BundleDetector(config=DetectorConfig(corner_offset_px=(0.5, -0.5)))
    detection = corrected.detect(shifted)
    assert detection.tag_ids == (23, 11)
    truth = [
        CAMERA.project_camera_points(BUNDLE.tag_corners_pad_m()[k] @ R_camera_pad.T + t_camera_pad)[
            0
        ]
        for k in detection.bundle_indices
    ]
    # The test renderer places edges to 1/3 px (supersampled point sampling of the texture).
    np.testing.assert_allclose(detection.corners_px, truth, atol=0.2)
    assert pose_errors(corrected, R_camera_pad, t_camera_pad, shifted)[0] < 0.01
    uncorrected = BundleDetector().detect(shifted).corners_px
    assert np.abs(np.mean(uncorrected - np.array(truth), axis=(0, 1)) - [0.5, -0.5]).max() < 0.1


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="max_reprojection_error_px"):
        DetectorConfig(max_reprojection_error_px=0.0)
    with pytest.raises(ValueError, match="adaptive_threshold_window_max_px"):
        DetectorConfig(adaptive_threshold_window_min_px=15, adaptive_threshold_window_max_px=7)
    with pytest.raises(ValueError, match="error_correction_rate"):
        DetectorConfig(error_correction_rate=1.5)
    with pytest.raises(ValueError, match="radial_distortion"):
        DetectorConfig(radial_distortion=(0.1,))
    with pytest.raises(TypeError, match="edge_refinement"):
        DetectorConfig(edge_refinement=1)
    with pytest.raises(ValueError, match="3-tag bundle"):
        BundleDetector(
            bundle=TagBundleConfig(
                tag_ids=(23,), tag_sizes_m=(0.4,), tag_positions_pad_m=((0.0, 0.0),)
            )
        )
    params = DetectorConfig(min_marker_edge_px=8.0).aruco_parameters(CAMERA)
    assert params.minMarkerPerimeterRate == pytest.approx(32.0 / 640.0)
    assert params.cornerRefinementMethod == cv2.aruco.CORNER_REFINE_SUBPIX
