"""What an occlusion fault does to a camera frame, so that the real detector fails on it.

``cover_pad`` paints the pad's image area (a quad ``COVER_SCALE`` times the pad, to hide
the tags under lens distortion too) a flat grey, as a tarp or a shadow-free cover would;
``glare`` saturates the whole frame, as the sun in the lens does. Both return a new image
and leave the input untouched.
"""

from __future__ import annotations

import cv2
import numpy as np

from uav_land_env.sensors.camera import CameraConfig

#: Cover size relative to the pad (a margin for distortion and the tags' white border).
COVER_SCALE = 1.15
COVER_GREY = 110
SATURATED = 255


def cover_pad(
    image: np.ndarray,
    camera: CameraConfig,
    pad_size_m: tuple[float, float],
    drone_position_m: np.ndarray,
    R_world_body: np.ndarray,
    pad_origin_m: np.ndarray,
    R_world_pad: np.ndarray,
) -> np.ndarray:
    """The frame with the pad covered, seen from the true drone pose (``uint8 (H, W, C)``)."""
    half_x, half_y = 0.5 * COVER_SCALE * pad_size_m[0], 0.5 * COVER_SCALE * pad_size_m[1]
    corners_pad = np.array([[half_x, half_y, 0.0], [half_x, -half_y, 0.0],
                            [-half_x, -half_y, 0.0], [-half_x, half_y, 0.0]])
    corners_world = np.asarray(pad_origin_m, float) + corners_pad @ np.asarray(R_world_pad).T
    position, R_world_camera = camera.camera_pose_world(drone_position_m, R_world_body)
    uv, depth = camera.project_points(corners_world, position, R_world_camera)
    covered = image.copy()
    if np.any(depth <= camera.near_clip_m):
        # A corner behind the camera: the cover fills the view.
        covered[...] = COVER_GREY
        return covered
    polygon = np.round(uv).astype(np.int32).reshape(-1, 1, 2)
    colour = (COVER_GREY,) * image.shape[2]
    cv2.fillConvexPoly(covered, polygon, colour)
    return covered


def glare(image: np.ndarray) -> np.ndarray:
    """The frame saturated white."""
    return np.full_like(image, SATURATED)
