"""The ``render_mode="rgb_array"`` chase view: PyBullet draws the vehicles, numpy the ground.

PyBullet's TinyRenderer spends about 90 % of a chase frame on the ground, a 2 km box whose
two huge faces it rasterises pixel by pixel. The ground is a flat plane of one colour, so
it is cheaper to compute: the ground body is made transparent for the render (TinyRenderer
skips it; the physics is untouched), the vehicles are drawn as before, and every
background pixel is coloured by intersecting its camera ray with ``z = 0``: the ground's
colour as TinyRenderer lights it, a faint 1 m grid (so that motion reads in a video), and
white above the horizon, as before. The frame costs a fraction of the fully rasterised one
(``benchmarks/render_speed.py`` measures both side by side,
``results/benchmarks/render_speed.md``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pybullet as p

#: The ground colour TinyRenderer produced for the ground box's material under its
#: default light, in RGB.
GROUND_RGB = (107, 131, 95)
GRID_RGB = (92, 114, 82)
SKY_RGB = (255, 255, 255)
GRID_SPACING_M = 1.0
GRID_RANGE_M = 35.0
FOV_DEG = 60.0
NEAR_M, FAR_M = 0.05, 200.0
_PALETTE = np.array([SKY_RGB, GROUND_RGB, GRID_RGB], dtype=np.uint8)


@lru_cache(maxsize=4)
def _pixel_tangents(width: int, height: int, fov_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Per column ``x`` and per row ``y`` of the normalised image plane (OpenGL camera
    frame: x right, y up, looking along -z), shapes ``(1, width)`` and ``(height, 1)``."""
    tan_half = math.tan(math.radians(fov_deg) / 2.0)
    x = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * tan_half * width / height
    y = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * tan_half
    return x.astype(np.float32)[None, :], y.astype(np.float32)[:, None]


def _ground_image(view: list[float], width: int, height: int) -> np.ndarray:
    """The ground plane (with its grid) and the sky as the camera of ``view`` sees them.

    A pixel's ray is ``x r0 + y r1 - r2`` (``r0..r2`` the camera axes in the world), so
    each world component is a row term plus a column term: broadcasting a row vector and
    a column vector builds every ray without a per-pixel matrix product."""
    v = np.asarray(view, dtype=np.float64).reshape(4, 4).T  # column-major in PyBullet
    rotation, translation = v[:3, :3], v[:3, 3]
    eye = -rotation.T @ translation
    x, y = _pixel_tangents(width, height, FOV_DEG)
    r0, r1, r2 = rotation.astype(np.float32)
    ray = [x * r0[k] + (y * r1[k] - r2[k]) for k in range(3)]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(ray[2] < -1e-6, np.float32(-eye[2]) / ray[2], np.float32(np.inf))
    distance = s * np.sqrt(ray[0] ** 2 + ray[1] ** 2 + ray[2] ** 2)
    ground = distance < FAR_M
    # Lines a few pixels wide at any distance: their width grows with the distance.
    half_width = np.float32(0.012) * np.maximum(np.float32(1.0), distance / np.float32(4.0))
    # No grid beyond GRID_RANGE_M, where its lines would alias into moire.
    on_grid = np.zeros_like(ground)
    near = distance < GRID_RANGE_M
    for k in range(2):
        hit = np.where(ground, np.float32(eye[k]) + s * ray[k], 0.0) / GRID_SPACING_M
        on_grid |= np.abs(hit - np.round(hit)) * GRID_SPACING_M < half_width
    on_grid &= near
    # Palette lookup, not boolean-mask assignment (ten times slower on 0.3 M pixels).
    index = ground.astype(np.uint8) + (ground & on_grid)
    return _PALETTE[index]


def render_chase_frame(client, ground_id: int, target_m: list[float], distance_m: float,
                       yaw_deg: float, pitch_deg: float, width: int = 640,
                       height: int = 480) -> np.ndarray:
    """An ``(height, width, 3)`` ``uint8`` RGB frame of the scene from a camera at
    ``distance_m`` from ``target_m``, at ``yaw_deg`` / ``pitch_deg`` (PyBullet's
    yaw-pitch-roll camera, z up): TinyRenderer draws every body but the ground, the ground
    and sky come from :func:`_ground_image`."""
    view = client.computeViewMatrixFromYawPitchRoll(target_m, distance_m, yaw_deg, pitch_deg,
                                                    0.0, 2)
    projection = client.computeProjectionMatrixFOV(FOV_DEG, width / height, NEAR_M, FAR_M)
    colour = client.getVisualShapeData(ground_id)[0][7]
    client.changeVisualShape(ground_id, -1, rgbaColor=[*colour[:3], 0.0])
    try:
        _, _, rgba, _, segmentation = client.getCameraImage(
            width, height, view, projection, renderer=p.ER_TINY_RENDERER)
    finally:
        client.changeVisualShape(ground_id, -1, rgbaColor=list(colour))
    frame = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    background = np.asarray(segmentation).reshape(height, width) < 0
    np.copyto(frame, _ground_image(view, width, height), where=background[:, :, None])
    return frame


def rasterised_chase_frame(client, target_m: list[float], distance_m: float, yaw_deg: float,
                           pitch_deg: float, width: int = 640, height: int = 480) -> np.ndarray:
    """The same frame with TinyRenderer drawing the ground too (what ``render()`` did
    before :func:`render_chase_frame`): the reference for its tests and its benchmark."""
    view = client.computeViewMatrixFromYawPitchRoll(target_m, distance_m, yaw_deg, pitch_deg,
                                                    0.0, 2)
    projection = client.computeProjectionMatrixFOV(FOV_DEG, width / height, NEAR_M, FAR_M)
    _, _, rgba, _, _ = client.getCameraImage(width, height, view, projection,
                                             renderer=p.ER_TINY_RENDERER)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
