"""Tag bundle layout, the pad texture and its committed render assets."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.tag_bundle import (
    DEFAULT_ASSET_DIR,
    PAD_TEXTURE_PX_PER_M,
    PRINTED_SCALE,
    TagBundleConfig,
    write_pad_assets,
)


def detect_markers(gray: np.ndarray) -> dict[int, np.ndarray]:
    """ids -> (4, 2) corners in ArUco order, from OpenCV's AprilTag 36h11 detector."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    detector = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners, strict=True)}


def pad_to_texture_px(points_pad_m: np.ndarray, bundle: TagBundleConfig, px_per_m: float):
    """Pad (x, y) -> texture (column, row) in OpenCV pixel-centre coordinates."""
    rows = round(bundle.pad_size_m[0] * px_per_m)
    cols = round(bundle.pad_size_m[1] * px_per_m)
    x, y = points_pad_m[..., 0], points_pad_m[..., 1]
    return np.stack([cols / 2 - y * px_per_m - 0.5, rows / 2 - x * px_per_m - 0.5], axis=-1)


def test_default_bundle_matches_the_reference():
    bundle = TagBundleConfig()
    assert bundle.tag_ids == (23, 11, 19)
    assert bundle.tag_sizes_m == (0.40, 0.15, 0.05)
    assert PRINTED_SCALE == 1.25
    np.testing.assert_allclose(bundle.printed_sizes_m, [0.5, 0.1875, 0.0625])
    assert bundle.tag_index(19) == 2
    with pytest.raises(ValueError, match="tag id 7 is not in the bundle"):
        bundle.tag_index(7)


def test_corners_are_in_aruco_order_with_marker_up_along_pad_x():
    corners = TagBundleConfig().tag_corners_pad_m()
    assert corners.shape == (3, 4, 3)
    np.testing.assert_array_equal(corners[..., 2], 0.0)
    # id 19 (5 cm) at the origin: top-left, top-right, bottom-right, bottom-left.
    np.testing.assert_allclose(
        corners[2, :, :2],
        [[0.025, 0.025], [0.025, -0.025], [-0.025, -0.025], [-0.025, 0.025]],
    )
    np.testing.assert_allclose(corners[0].mean(axis=0), [0.30, 0.0, 0.0])
    np.testing.assert_allclose(np.ptp(corners[0, :, 0]), 0.40)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        # The reference README's offsets: the printed tags overlap.
        (
            {"tag_positions_pad_m": ((0.15, 0.0), (-0.10, 0.0), (0.0, 0.0))},
            "printed tags 23 and 11 overlap",
        ),
        (
            {"tag_positions_pad_m": ((0.30, 0.0), (-0.20, 0.0), (-0.12, 0.0))},
            "printed tags 11 and 19 overlap",
        ),
        ({"pad_size_m": (0.9, 0.6)}, r"tag 23 at \(0.3, 0\) m, printed 0.5 m wide, leaves"),
        (
            {"tag_positions_pad_m": ((0.30, 0.0), (-0.20, 0.25), (0.0, 0.0))},
            "tag 11 .* leaves",
        ),
        ({"tag_ids": (23, 11, 23)}, "unique"),
        ({"tag_ids": (23, 11, 600)}, r"tag_ids\[2\]"),
        ({"tag_sizes_m": (0.4, 0.15)}, "tag_sizes_m must have 3"),
        ({"tag_sizes_m": (0.4, -0.15, 0.05)}, r"tag_sizes_m\[1\]"),
        ({"tag_positions_pad_m": ((0.3, 0.0), (-0.2, 0.0))}, "one \\(x, y\\) per tag"),
        ({"family": "tag25h9"}, "family"),
    ],
)
def test_invalid_layouts_are_rejected_with_the_ids(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TagBundleConfig(**kwargs)


def test_touching_printed_areas_are_allowed_and_lists_become_tuples():
    # Tag 23's white margin ends exactly at the pad edge in the default layout.
    bundle = TagBundleConfig(
        tag_ids=[23, 11, 19],
        tag_positions_pad_m=[[0.30, 0.0], [-0.20, 0.0], [0.0, 0.0]],
        pad_size_m=[1.1, 0.6],
    )
    assert bundle == TagBundleConfig()
    hash(bundle)


@pytest.mark.parametrize(
    ("bundle", "px_per_m"),
    [
        (TagBundleConfig(), PAD_TEXTURE_PX_PER_M),
        # Off-axis tags pin down the sign of the pad y axis in the texture.
        (
            TagBundleConfig(tag_positions_pad_m=((0.25, 0.0), (-0.30, 0.15), (-0.30, -0.15))),
            640.0,
        ),
    ],
)
def test_texture_holds_detectable_tags_at_their_positions(bundle, px_per_m):
    texture = bundle.make_pad_texture(px_per_m)
    assert texture.dtype == np.uint8
    assert texture.shape == (round(1.1 * px_per_m), round(0.6 * px_per_m))
    found = detect_markers(texture)
    assert sorted(found) == sorted(bundle.tag_ids)
    expected = pad_to_texture_px(bundle.tag_corners_pad_m(), bundle, px_per_m)
    for index, tag_id in enumerate(bundle.tag_ids):
        # OpenCV puts corners on the outermost black pixels' centres: half a texel inside.
        np.testing.assert_allclose(found[tag_id], expected[index], atol=1.0)


def test_committed_assets_are_what_the_generator_writes(tmp_path):
    paths = write_pad_assets(tmp_path)
    assert {p.name for p in paths.values()} == {"pad_texture.png", "pad.obj", "pad.mtl"}
    committed = cv2.imread(str(DEFAULT_ASSET_DIR / "pad_texture.png"), cv2.IMREAD_UNCHANGED)
    regenerated = cv2.imread(str(paths["texture"]), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(committed, regenerated)
    np.testing.assert_array_equal(committed, TagBundleConfig().make_pad_texture())
    for name in ("pad.obj", "pad.mtl"):
        assert (DEFAULT_ASSET_DIR / name).read_text() == (tmp_path / name).read_text()
    assert (DEFAULT_ASSET_DIR / "pad_texture.png").stat().st_size < 300_000


def test_obj_quad_spans_the_pad_with_texture_up_along_pad_x():
    obj, mtl = TagBundleConfig().pad_obj_text()
    vertices = np.array(
        [[float(v) for v in line.split()[1:]] for line in obj.splitlines() if line.startswith("v ")]
    )
    uvs = np.array(
        [
            [float(v) for v in line.split()[1:]]
            for line in obj.splitlines()
            if line.startswith("vt ")
        ]
    )
    np.testing.assert_allclose(np.ptp(vertices, axis=0), [1.1, 0.6, 0.0])
    # OBJ v = 0 is the image bottom = pad -x; u grows along pad -y (image right).
    np.testing.assert_allclose(uvs[:, 1], 0.5 + vertices[:, 0] / 1.1)
    np.testing.assert_allclose(uvs[:, 0], 0.5 - vertices[:, 1] / 0.6)
    assert "map_Kd pad_texture.png" in mtl


def test_pybullet_renders_the_pad_where_the_camera_model_projects_it():
    p = pytest.importorskip("pybullet")
    camera = CameraConfig()
    bundle = TagBundleConfig()
    client = p.connect(p.DIRECT)
    try:
        pad_origin = np.array([1.0, 2.0, 0.3])
        R_world_pad = Rotation.from_euler("z", 0.7).as_matrix()
        visual = p.createVisualShape(
            p.GEOM_MESH, fileName=str(DEFAULT_ASSET_DIR / "pad.obj"), physicsClientId=client
        )
        body = p.createMultiBody(
            baseVisualShapeIndex=visual,
            basePosition=pad_origin.tolist(),
            baseOrientation=Rotation.from_matrix(R_world_pad).as_quat().tolist(),
            physicsClientId=client,
        )
        texture = p.loadTexture(str(DEFAULT_ASSET_DIR / "pad_texture.png"), physicsClientId=client)
        p.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=client)

        drone = pad_origin + [0.1, -0.05, 1.5]
        R_world_body = Rotation.from_euler("xyz", [0.05, -0.08, 1.9]).as_matrix()
        position, R_world_camera = camera.camera_pose_world(drone, R_world_body)
        view = p.computeViewMatrix(
            position.tolist(),
            (position + R_world_camera[:, 2]).tolist(),
            (-R_world_camera[:, 1]).tolist(),
        )
        projection = p.computeProjectionMatrixFOV(
            math.degrees(camera.vfov_rad),
            camera.width_px / camera.height_px,
            camera.near_clip_m,
            50.0,
        )
        width, height, rgba, _, _ = p.getCameraImage(
            camera.width_px,
            camera.height_px,
            view,
            projection,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=client,
        )
    finally:
        p.disconnect(client)
    gray = cv2.cvtColor(
        np.asarray(rgba, np.uint8).reshape(height, width, 4)[..., :3], cv2.COLOR_RGB2GRAY
    )
    found = detect_markers(gray)
    assert sorted(found) == [11, 19, 23]
    corners_world = pad_origin + bundle.tag_corners_pad_m().reshape(-1, 3) @ R_world_pad.T
    uv, _ = camera.project_points(corners_world, position, R_world_camera)
    for index, tag_id in enumerate(bundle.tag_ids):
        # Same corners in the same order; the tiny renderer sits about half a pixel off.
        np.testing.assert_allclose(found[tag_id], uv[4 * index : 4 * index + 4], atol=2.0)
