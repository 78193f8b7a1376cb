"""Pinhole model of the drone's downward-looking camera.

Frames
------
* World: ENU, metres.  Body: FLU (x forward, y left, z up), ``R_world_body`` maps body
  vectors to world.
* Camera: the OpenCV optical frame, x right in the image, y down in the image, z along the
  optical axis.  The camera is body-fixed and looks straight down, with image-up along body
  forward, so its axes expressed in the body frame are::

      x_cam = -y_body    (image right = body right)
      y_cam = -x_body    (image down  = body backward)
      z_cam = -z_body    (optical axis = body down)

  ``R_body_camera`` has these three vectors as columns; it is a proper rotation
  (``x_cam x y_cam = (-y) x (-x) = -z = z_cam``, det +1).

Pixels
------
OpenCV convention: pixel centres sit at integer coordinates, so a ``W`` pixel wide image
spans ``u`` in ``[-0.5, W - 0.5]`` and its centre is ``cx = (W - 1) / 2``.  The horizontal
field of view spans the full image width, ``fx = (W / 2) / tan(hfov / 2)``, pixels are
square (``fy = fx``) and there is no distortion.  A renderer given ``vfov_rad`` and the
aspect ratio ``W / H`` therefore produces images that these intrinsics describe exactly.
Checked with PyBullet (``computeProjectionMatrixFOV(degrees(vfov_rad), W / H, ...)`` and a
view matrix with up = ``-y_cam``): the OpenGL/EGL renderer puts OpenCV-detected tag corners
within 1 px of ``project_points`` with no mean offset; ``ER_TINY_RENDERER`` images sit
about (+0.5, -0.5) px off, which a rendered detector on that renderer should correct.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uav_land_env.validation import check_int_range, check_range, check_vector

#: Camera axes (columns) expressed in the body FLU frame; see the module docstring.
R_BODY_CAMERA: np.ndarray = np.array(
    [
        [0.0, -1.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
    ]
)
R_BODY_CAMERA.flags.writeable = False

MAX_IMAGE_WIDTH_PX = 1280
MAX_IMAGE_HEIGHT_PX = 960


def world_to_camera(
    points_world_m: np.ndarray,
    camera_position_world_m: np.ndarray,
    R_world_camera: np.ndarray,
) -> np.ndarray:
    """Express world points ``(N, 3)`` in the camera frame: ``R_world_camera^T (p - c)``.

    Row-vector form: ``(p - c) @ R_world_camera`` is the same product without a transpose.
    """
    return (np.asarray(points_world_m) - camera_position_world_m) @ R_world_camera


@dataclass(frozen=True)
class CameraConfig:
    """Intrinsics and mounting of the body-fixed, downward-looking camera.

    Defaults reproduce PX4's ``mono_cam`` field of view (1.74 rad horizontal) at a reduced
    640x480 resolution; the reference stack ran 1280x960, the largest size accepted here.

    Attributes:
        width_px: Image width in pixels (16 to 1280).
        height_px: Image height in pixels (16 to 960).
        hfov_rad: Horizontal field of view, edge to edge of the image, in radians.
        mount_position_body_m: Optical centre in the body FLU frame (0.10 m below the body
            centre by default).
        near_clip_m: Points closer than this along the optical axis are treated as behind
            the camera (also the near plane a renderer should use).
        principal_point_offset_px: ``(du, dv)`` of the principal point from the image
            centre, within a quarter of the image width and height (0 for an ideal lens).
        mount_rotation_rad: small ``(roll, pitch, yaw)`` of the camera mount about body
            x, y, z (FLU), each in ``[-0.5, 0.5]`` rad, applied as ``Rz Ry Rx`` to the
            straight-down mount; ``R_body_camera`` and ``camera_pose_world`` include it.
    """

    width_px: int = 640
    height_px: int = 480
    hfov_rad: float = 1.74
    mount_position_body_m: tuple[float, float, float] = (0.0, 0.0, -0.10)
    near_clip_m: float = 0.01
    principal_point_offset_px: tuple[float, float] = (0.0, 0.0)
    mount_rotation_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    fx_px: float = field(init=False, repr=False, compare=False)
    fy_px: float = field(init=False, repr=False, compare=False)
    cx_px: float = field(init=False, repr=False, compare=False)
    cy_px: float = field(init=False, repr=False, compare=False)
    vfov_rad: float = field(init=False, repr=False, compare=False)
    _R_body_camera: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_int_range("width_px", self.width_px, 16, MAX_IMAGE_WIDTH_PX)
        check_int_range("height_px", self.height_px, 16, MAX_IMAGE_HEIGHT_PX)
        check_range(
            "hfov_rad", self.hfov_rad, 0.0, math.pi, low_inclusive=False, high_inclusive=False
        )
        mount = check_vector("mount_position_body_m", self.mount_position_body_m, 3, -2.0, 2.0)
        object.__setattr__(self, "mount_position_body_m", mount)
        check_range("near_clip_m", self.near_clip_m, 1e-4, 1.0)
        du, dv = check_vector("principal_point_offset_px", self.principal_point_offset_px, 2)
        check_range("principal_point_offset_px[0]", du, -self.width_px / 4, self.width_px / 4)
        check_range("principal_point_offset_px[1]", dv, -self.height_px / 4, self.height_px / 4)
        object.__setattr__(self, "principal_point_offset_px", (du, dv))
        rotation = check_vector("mount_rotation_rad", self.mount_rotation_rad, 3, -0.5, 0.5)
        object.__setattr__(self, "mount_rotation_rad", rotation)
        object.__setattr__(self, "_R_body_camera", _mounted(rotation))
        fx = (self.width_px / 2.0) / math.tan(self.hfov_rad / 2.0)
        object.__setattr__(self, "fx_px", fx)
        object.__setattr__(self, "fy_px", fx)
        object.__setattr__(self, "cx_px", (self.width_px - 1) / 2.0 + du)
        object.__setattr__(self, "cy_px", (self.height_px - 1) / 2.0 + dv)
        object.__setattr__(self, "vfov_rad", 2.0 * math.atan((self.height_px / 2.0) / fx))

    @property
    def R_body_camera(self) -> np.ndarray:
        """Rotation mapping camera-frame vectors to body FLU (read-only 3x3)."""
        return self._R_body_camera

    def intrinsics_matrix(self) -> np.ndarray:
        """The 3x3 OpenCV camera matrix ``K`` (a fresh array)."""
        return np.array(
            [
                [self.fx_px, 0.0, self.cx_px],
                [0.0, self.fy_px, self.cy_px],
                [0.0, 0.0, 1.0],
            ]
        )

    def camera_pose_world(
        self, body_position_world_m: np.ndarray, R_world_body: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera optical centre and ``R_world_camera`` for a given body pose."""
        R_world_body = np.asarray(R_world_body, dtype=float)
        position = (
            np.asarray(body_position_world_m, dtype=float)
            + R_world_body @ self.mount_position_body_m
        )
        return position, R_world_body @ self._R_body_camera

    def project_camera_points(self, points_camera_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project camera-frame points ``(N, 3)`` to pixels.

        Returns ``(uv, depth)``: ``uv`` of shape ``(N, 2)`` and ``depth`` (the camera-frame
        z, metres) of shape ``(N,)``.  Points at or behind ``near_clip_m`` are projected
        with their depth clamped to ``near_clip_m`` so the result stays finite; callers
        must reject them using ``depth``.
        """
        depth = points_camera_m[:, 2]
        inv_depth = 1.0 / np.maximum(depth, self.near_clip_m)
        uv = points_camera_m[:, :2] * inv_depth[:, None]
        uv *= (self.fx_px, self.fy_px)
        uv += (self.cx_px, self.cy_px)
        return uv, depth.copy()

    def project_points(
        self,
        points_world_m: np.ndarray,
        camera_position_world_m: np.ndarray,
        R_world_camera: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Project world points ``(N, 3)`` from a camera pose; see ``project_camera_points``."""
        return self.project_camera_points(
            world_to_camera(points_world_m, camera_position_world_m, R_world_camera)
        )

    def in_image(self, uv: np.ndarray, depth: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """Mask of points in front of the camera and at least ``margin_px`` inside the image."""
        low = margin_px - 0.5
        return (
            (depth > self.near_clip_m)
            & (uv[:, 0] >= low)
            & (uv[:, 0] <= self.width_px - 0.5 - margin_px)
            & (uv[:, 1] >= low)
            & (uv[:, 1] <= self.height_px - 0.5 - margin_px)
        )


def _mounted(roll_pitch_yaw_rad: tuple[float, float, float]) -> np.ndarray:
    """``R_body_camera`` of a mount rotated by (roll, pitch, yaw) about body x, y, z."""
    if not any(roll_pitch_yaw_rad):
        return R_BODY_CAMERA  # the exact straight-down mount, bit for bit
    roll, pitch, yaw = roll_pitch_yaw_rad
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    rotated = rz @ ry @ rx @ R_BODY_CAMERA
    rotated.flags.writeable = False
    return rotated
