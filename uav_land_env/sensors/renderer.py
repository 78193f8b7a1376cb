"""Images of the downward camera: an exact planar renderer and a PyBullet reference.

HomographyRenderer
------------------
The scene below a drone is planar pieces: the ground (z = 0), the rover's chassis sides,
its roof (z = ``roof_height_m``) and the pad on it (z = ``roof_height_m + PAD_THICKNESS_M``).
A plane with origin ``o`` and in-plane axes ``e1, e2`` maps to the image through the
homography ``H = K [R^T e1, R^T e2, R^T (o - c)]`` (``R = R_world_camera``, ``c`` the optical
centre), so each piece is drawn exactly for a pinhole camera, back to front:

1. the ground, an infinite plane with a periodic seeded texture (``make_ground_texture``,
   2 cm texels over a 20.48 m tile) warped with ``cv2.warpPerspective`` and
   ``BORDER_WRAP``; far ground, where a pixel covers many texels, fades to the texture's
   mean instead of aliasing;
2. the chassis sides that face the camera and the roof, flat-coloured polygons clipped to
   the near plane and filled with anti-aliased edges;
3. the pad texture (``TagBundleConfig.make_pad_texture``, 1280 texels per metre, with a
   5 cm border of roof colour so that its edge is filtered too), warped into its bounding
   box from a box-filtered mip chain, supersampled up to 4 x 4 and averaged when a pixel
   covers several texels: each pixel then integrates the texture over its area, as a
   sensor pixel does, so a 0.40 m tag at 8 m (13 px) is neither aliased nor over-blurred
   (``PAD_SUPERSAMPLE_BUDGET`` caps the samples; close up, where the pad is large, one
   bilinear sample per pixel from the matching level is used);
4. the sky, a constant, over every pixel whose ray does not point down (above the
   horizon, which no surface below the camera can reach).

The wheels and the drone itself are not drawn.  Pixel centres sit at integer coordinates
(OpenCV), the convention of ``CameraConfig.project_points``, so rendered features land
where that function puts them.  Surfaces at or above the camera are culled; the camera is
assumed to be above the rover's roof.

PyBulletCameraRenderer
----------------------
The same camera through ``getCameraImage(ER_TINY_RENDERER)`` of a physics client whose
scene is ``uav_land_env.sim.world.World``'s.  The projection matrix is built from ``K``
(not from a field of view) so that OpenGL's pixel-corner convention maps onto OpenCV's
pixel centres; TinyRenderer's rasteriser then still draws the image
``TINY_RENDERER_OFFSET_PX`` off, which the matrix compensates.  Lighting is flat (ambient
only) so that grey levels are the textures' own, as in the planar renderer.  PyBullet
samples textures nearest-neighbour without mip-maps: above about 5 m its tags alias.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from uav_land_env.frames import rotation_z
from uav_land_env.pad_geometry import (
    PAD_TEXTURE_PX_PER_M,
    PAD_THICKNESS_M,
    ROVER_CHASSIS_CLEARANCE_M,
)
from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.tag_bundle import TagBundleConfig
from uav_land_env.validation import check_int_range, check_positive, check_vector

GROUND_TEXEL_M = 0.02
GROUND_TILE_TEXELS = 1024
#: Shortest wavelength in the ground texture, texels: below it the texture has no detail,
#: so it survives minification by up to this factor / 2 without aliasing.
GROUND_MIN_WAVELENGTH_TEXELS = 8.0
#: Ground fades to its mean from this many texels per pixel (at the chosen mip level) ...
GROUND_FADE_START_TEXELS = 3.0
#: ... to this many, where its finest detail would alias.
GROUND_FADE_END_TEXELS = 8.0
#: Grid step (pixels) on which the ground's footprint is evaluated for the fade.
FOOTPRINT_GRID_STEP_PX = 32

#: Colours, RGB 0-255; greyscale images use their luminance (ITU-R 601, as cv2 does).
SKY_RGB = (180, 205, 235)
ROOF_RGB = (191, 38, 26)  # the PyBullet chassis colour (0.75, 0.15, 0.10)
WALL_RGB = (134, 27, 18)  # the chassis sides, shaded
GROUND_TINT_RGB = (0.45, 0.55, 0.40)  # the PyBullet ground colour
GROUND_MEAN_GREY = 110.0
GROUND_STD_GREY = 26.0
#: Border of roof colour around the pad texture (metres, limited by the roof's overhang).
PAD_TEXTURE_BORDER_M = 0.05
#: Largest supersampling factor (per axis) of the pad, and the most samples it may take.
PAD_MAX_SUPERSAMPLE = 4
PAD_SUPERSAMPLE_BUDGET = 320 * 240
_LUMA = np.array([0.299, 0.587, 0.114])
_FILL_SHIFT = 4  # fillPoly sub-pixel bits
_DRAW_LIMIT_FACTOR = 4.0  # polygons are clipped to this many image sizes around the image

#: Where ER_TINY_RENDERER draws a scene point relative to ``CameraConfig.project_points``
#: when given an exact pinhole projection matrix (pixels, (u, v)); measured with detected
#: tag corners, see tests/sensors/test_renderer.py.
TINY_RENDERER_OFFSET_PX = (0.5, -0.5)


def _grey(rgb: tuple[float, float, float]) -> float:
    return float(_LUMA @ np.asarray(rgb, dtype=float))


def make_ground_texture(
    seed: int, tile_texels: int = GROUND_TILE_TEXELS, rgb: bool = False
) -> np.ndarray:
    """A periodic grass/asphalt-like noise tile, uint8 ``(n, n)`` (or ``(n, n, 3)``).

    Band-limited fractal noise made in the Fourier domain, so the tile repeats seamlessly
    and has no detail finer than ``GROUND_MIN_WAVELENGTH_TEXELS``: patches of metres, tufts
    of decimetres.  Depends only on ``seed`` and ``tile_texels``.
    """
    check_int_range("tile_texels", tile_texels, 16, 8192)
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((tile_texels, tile_texels))
    freq = np.fft.fftfreq(tile_texels)  # cycles per texel
    radius = np.hypot(freq[:, None], freq[None, :])
    cutoff = 1.0 / GROUND_MIN_WAVELENGTH_TEXELS
    low = 1.0 / tile_texels
    # 1/f amplitude (pink noise), a smooth cutoff at the shortest wavelength, no DC.
    amplitude = np.where(radius > 0.0, 1.0 / np.maximum(radius, low), 0.0)
    amplitude *= np.exp(-((radius / cutoff) ** 4))
    noise = np.fft.ifft2(np.fft.fft2(white) * amplitude).real
    noise = (noise - noise.mean()) / noise.std()
    grey = np.clip(GROUND_MEAN_GREY + GROUND_STD_GREY * noise, 0.0, 255.0)
    if not rgb:
        return np.rint(grey).astype(np.uint8)
    tint = np.asarray(GROUND_TINT_RGB) / _grey(GROUND_TINT_RGB)
    return np.rint(np.clip(grey[..., None] * tint, 0.0, 255.0)).astype(np.uint8)


def _mip_chain(texture: np.ndarray, min_side: int = 4) -> list[np.ndarray]:
    """Box-filtered halvings (INTER_AREA keeps texel centres at ``(i + 0.5) * 2``)."""
    levels = [texture]
    while min(levels[-1].shape[:2]) >= 2 * min_side:
        rows, cols = levels[-1].shape[:2]
        levels.append(
            cv2.resize(levels[-1], ((cols + 1) // 2, (rows + 1) // 2), interpolation=cv2.INTER_AREA)
        )
    return levels


def _clip_polygon(points: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a convex polygon ``(N, d)`` where
    ``points @ normal + offset >= 0``."""
    if len(points) == 0:
        return points
    side = points @ normal + offset
    kept = []
    n = len(points)
    for i in range(n):
        j = (i + 1) % n
        if side[i] >= 0.0:
            kept.append(points[i])
        if (side[i] >= 0.0) != (side[j] >= 0.0):
            t = side[i] / (side[i] - side[j])
            kept.append(points[i] + t * (points[j] - points[i]))
    return np.array(kept).reshape(-1, points.shape[1])


def _clip_to_rect(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    for axis in range(2):
        normal = np.zeros(2)
        normal[axis] = 1.0
        points = _clip_polygon(points, normal, -low[axis])
        points = _clip_polygon(points, -normal, high[axis])
    return points


def _footprint_m(H_plane_image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Largest extent (m) on the plane of one pixel at each ``uv`` ``(N, 2)``: the largest
    singular value of the image-to-plane Jacobian; inf behind the camera."""
    ones = np.ones((len(uv), 1))
    plane = np.hstack([uv, ones]) @ H_plane_image.T
    w = plane[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = plane[:, :2] / w[:, None]
        # d(xy)/d(uv) = (A - xy b^T) / w with A, b the first two columns of the map.
        A = H_plane_image[:2, :2]
        b = H_plane_image[2, :2]
        J = (A[None] - xy[:, :, None] * b[None, None, :]) / w[:, None, None]
    trace = np.sum(J * J, axis=(1, 2))
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    largest = 0.5 * trace + np.sqrt(np.maximum(0.25 * trace**2 - det**2, 0.0))
    footprint = np.sqrt(largest)
    footprint[~(w > 0.0) | ~np.isfinite(footprint)] = np.inf
    return footprint


class HomographyRenderer:
    """Exact pinhole images of the ground, rover roof and tag pad; see the module docstring.

    Args:
        camera: Intrinsics and image size.
        bundle: The pad's tag layout (its ``pad_size_m`` is the pad drawn).
        roof_size_m: (length x, width y) of the rover roof, metres.
        roof_height_m: Height of the roof above the ground, metres.
        ground_seed: Seed of the ground texture (generated once, here).
        rgb: Render ``(H, W, 3)`` RGB instead of ``(H, W)`` grey.
    """

    def __init__(
        self,
        camera: CameraConfig,
        bundle: TagBundleConfig,
        roof_size_m: tuple[float, float],
        roof_height_m: float,
        ground_seed: int,
        rgb: bool = False,
    ) -> None:
        self.camera = camera
        self.bundle = bundle
        self.roof_size_m = check_vector("roof_size_m", roof_size_m, 2, 0.0)
        for i, extent in enumerate(self.roof_size_m):
            check_positive(f"roof_size_m[{i}]", extent)
        self.roof_height_m = check_positive("roof_height_m", roof_height_m)
        self.pad_height_m = self.roof_height_m + PAD_THICKNESS_M
        self.chassis_bottom_m = min(ROVER_CHASSIS_CLEARANCE_M, self.roof_height_m)
        self.rgb = bool(rgb)
        self._K = camera.intrinsics_matrix()

        self._sky = self._colour(SKY_RGB)
        self._roof = self._colour(ROOF_RGB)
        self._wall = self._colour(WALL_RGB)
        self.ground_texture = make_ground_texture(ground_seed, rgb=self.rgb)
        # Each mip level tiled 3x3: the warp then samples with BORDER_REPLICATE, which
        # OpenCV runs about 2.5x faster than BORDER_WRAP. The camera sits over the middle
        # tile, so the view up to a full tile (20 m) away in every direction is exact;
        # beyond that the far-ground fade has already taken the texture to its mean.
        self._ground_levels = [
            np.tile(level, (3, 3) + (1,) * (level.ndim - 2))
            for level in _mip_chain(self.ground_texture)
        ]
        mean = self.ground_texture.reshape(-1, 3 if self.rgb else 1).mean(axis=0)
        self._ground_mean = tuple(float(m) for m in mean) if self.rgb else float(mean[0])

        overhang = (np.array(self.roof_size_m) - np.array(bundle.pad_size_m)) / 2.0
        border_m = float(np.clip(min(overhang.min(), PAD_TEXTURE_BORDER_M), 0.0, None))
        pad = bundle.make_pad_texture(PAD_TEXTURE_PX_PER_M)
        border = round(border_m * PAD_TEXTURE_PX_PER_M)
        roof_grey = round(_grey(ROOF_RGB))
        if self.rgb:
            pad = cv2.cvtColor(pad, cv2.COLOR_GRAY2RGB)
            pad = cv2.copyMakeBorder(pad, *[border] * 4, cv2.BORDER_CONSTANT, value=ROOF_RGB)
        else:
            pad = cv2.copyMakeBorder(pad, *[border] * 4, cv2.BORDER_CONSTANT, value=roof_grey)
        self._pad_levels = _mip_chain(pad)
        # (rows, cols) of the texture run along pad (x, y).
        self._pad_half_extent_m = np.array(pad.shape[:2]) / (2.0 * PAD_TEXTURE_PX_PER_M)

    # ------------------------------------------------------------------ public
    def render(
        self,
        camera_position_world_m: np.ndarray,
        R_world_camera: np.ndarray,
        rover_xy_m: tuple[float, float],
        rover_yaw_rad: float,
        *,
        margin_px: int = 0,
    ) -> np.ndarray:
        """The camera's image: uint8 ``(H, W)`` grey, or ``(H, W, 3)`` RGB.

        ``margin_px`` extends the image by that many pixels on every side (same intrinsics,
        principal point shifted), for lens distortion applied afterwards; see
        ``camera_effects.distortion_margin_px``.
        """
        check_int_range("margin_px", margin_px, 0, 1024)
        c = np.asarray(camera_position_world_m, dtype=float).reshape(3)
        R = np.asarray(R_world_camera, dtype=float).reshape(3, 3)
        K = self._K.copy()
        K[0, 2] += margin_px
        K[1, 2] += margin_px
        size = (self.camera.width_px + 2 * margin_px, self.camera.height_px + 2 * margin_px)
        shape = (size[1], size[0], 3) if self.rgb else (size[1], size[0])
        image = np.empty(shape, dtype=np.uint8)

        self._draw_ground(image, K, c, R)
        R_world_rover = rotation_z(rover_yaw_rad)
        rover = np.array([rover_xy_m[0], rover_xy_m[1], 0.0])
        if c[2] > self.chassis_bottom_m:
            self._draw_walls(image, K, c, R, rover, R_world_rover)
        if c[2] > self.roof_height_m:
            half = np.array(self.roof_size_m) / 2.0
            roof = self._rectangle(rover, R_world_rover, half, self.roof_height_m)
            self._fill(image, K, c, R, roof, self._roof)
        if c[2] > self.pad_height_m:
            self._draw_pad(image, K, c, R, rover, R_world_rover)
        self._draw_sky(image, K, R)
        return image

    # ------------------------------------------------------------------ pieces
    def _colour(self, rgb: tuple[int, int, int]) -> float | tuple[float, ...]:
        return tuple(float(v) for v in rgb) if self.rgb else float(round(_grey(rgb)))

    @staticmethod
    def _plane_homography(
        K: np.ndarray, c: np.ndarray, R: np.ndarray, origin: np.ndarray, axes: np.ndarray
    ) -> np.ndarray:
        """Plane (a, b, 1) -> image, for the plane ``origin + a axes[:, 0] + b axes[:, 1]``."""
        return K @ np.column_stack([R.T @ axes[:, 0], R.T @ axes[:, 1], R.T @ (origin - c)])

    def _draw_ground(self, image: np.ndarray, K: np.ndarray, c: np.ndarray, R: np.ndarray):
        height, width = image.shape[:2]
        if c[2] <= 0.0:
            image[...] = self._sky
            return
        # Texture origin at the tile corner nearest the camera: OpenCV's warp keeps source
        # coordinates in 16 bits, so they must stay small where the ground is visible.
        tile_m = GROUND_TILE_TEXELS * GROUND_TEXEL_M
        origin = np.array(
            [math.floor(c[0] / tile_m) * tile_m, math.floor(c[1] / tile_m) * tile_m, 0]
        )
        H = self._plane_homography(K, c, R, origin, np.eye(3)[:, :2])
        H_inv = np.linalg.inv(H)

        step = FOOTPRINT_GRID_STEP_PX
        gu = np.linspace(0.0, width - 1.0, max(2, math.ceil(width / step) + 1))
        gv = np.linspace(0.0, height - 1.0, max(2, math.ceil(height / step) + 1))
        grid = np.stack(np.meshgrid(gu, gv), axis=-1).reshape(-1, 2)
        footprint_texels = _footprint_m(H_inv, grid) / GROUND_TEXEL_M
        finest = footprint_texels.min()
        if not math.isfinite(finest):  # no ground in view: the sky covers everything
            image[...] = self._sky
            return
        n_levels = len(self._ground_levels)
        level = int(np.clip(math.floor(math.log2(max(finest, 1.0))), 0, n_levels - 1))
        texels_per_px = footprint_texels / 2.0**level

        scale = 1.0 / (GROUND_TEXEL_M * 2.0**level)
        tile_texels = self._ground_levels[level].shape[1] / 3.0  # offset to the middle tile
        T = np.array([[scale, 0.0, tile_texels - 0.5], [0.0, scale, tile_texels - 0.5],
                      [0.0, 0.0, 1.0]])
        cv2.warpPerspective(
            self._ground_levels[level],
            T @ H_inv,
            (width, height),
            dst=image,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        if texels_per_px.max() <= GROUND_FADE_START_TEXELS:
            return
        span = GROUND_FADE_END_TEXELS - GROUND_FADE_START_TEXELS
        alpha = np.clip((GROUND_FADE_END_TEXELS - texels_per_px) / span, 0.0, 1.0)
        alpha = cv2.resize(
            alpha.reshape(len(gv), len(gu)).astype(np.float32),
            (width, height),
            interpolation=cv2.INTER_LINEAR,
        )
        mean = np.empty_like(image)
        mean[...] = self._ground_mean
        image[...] = cv2.blendLinear(image, mean, alpha, 1.0 - alpha)

    @staticmethod
    def _rectangle(
        rover: np.ndarray, R_world_rover: np.ndarray, half: np.ndarray, height_m: float
    ) -> np.ndarray:
        corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
        local = np.column_stack([corners, np.full(4, height_m)])
        return rover + local @ R_world_rover.T

    def _draw_walls(self, image, K, c, R, rover, R_world_rover) -> None:
        hx, hy = np.array(self.roof_size_m) / 2.0
        low, high = self.chassis_bottom_m, self.roof_height_m
        camera_rover = R_world_rover.T @ (c - rover)
        # (outward normal axis, sign, half extent along it, half extent across it)
        for axis, sign in ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)):
            reach = (hx, hy)[axis]
            if sign * camera_rover[axis] <= reach:
                continue  # back face
            across = (hy, hx)[axis]
            ends = np.array([[sign * reach, -across], [sign * reach, across]])
            if axis == 1:
                ends = ends[:, ::-1]
            local = np.array([[*ends[0], low], [*ends[1], low], [*ends[1], high], [*ends[0], high]])
            self._fill(image, K, c, R, rover + local @ R_world_rover.T, self._wall)

    def _project_clipped(
        self, K: np.ndarray, c: np.ndarray, R: np.ndarray, polygon_world: np.ndarray, size
    ) -> np.ndarray:
        """Polygon clipped to the near plane and to a generous box around the image."""
        in_camera = (polygon_world - c) @ R
        in_camera = _clip_polygon(in_camera, np.array([0.0, 0.0, 1.0]), -self.camera.near_clip_m)
        if len(in_camera) < 3:
            return np.empty((0, 2))
        uv = (in_camera @ K.T)[:, :2] / in_camera[:, 2:3]
        extent = np.array(size, dtype=float) * _DRAW_LIMIT_FACTOR
        return _clip_to_rect(uv, -extent, np.array(size) + extent)

    def _fill(self, image, K, c, R, polygon_world, colour) -> None:
        uv = self._project_clipped(K, c, R, polygon_world, image.shape[1::-1])
        if len(uv) < 3:
            return
        points = np.rint(uv * (1 << _FILL_SHIFT)).astype(np.int32)
        cv2.fillPoly(image, [points], colour, lineType=cv2.LINE_AA, shift=_FILL_SHIFT)

    def _draw_pad(self, image, K, c, R, rover, R_world_rover) -> None:
        height, width = image.shape[:2]
        outline = self._rectangle(rover, R_world_rover, self._pad_half_extent_m, self.pad_height_m)
        uv = self._project_clipped(K, c, R, outline, (width, height))
        if len(uv) < 3:
            return
        x0 = max(0, math.floor(uv[:, 0].min()) - 1)
        y0 = max(0, math.floor(uv[:, 1].min()) - 1)
        x1 = min(width, math.ceil(uv[:, 0].max()) + 2)
        y1 = min(height, math.ceil(uv[:, 1].max()) + 2)
        if x1 <= x0 or y1 <= y0:
            return
        origin = rover + R_world_rover @ [0.0, 0.0, self.pad_height_m]
        H_inv = np.linalg.inv(self._plane_homography(K, c, R, origin, R_world_rover[:, :2]))
        roi_to_image = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
        H_roi_plane = H_inv @ roi_to_image

        centre = np.clip(uv.mean(axis=0), (x0, y0), (x1 - 1, y1 - 1))
        texels_per_px = _footprint_m(H_inv, centre[None])[0] * PAD_TEXTURE_PX_PER_M
        if not math.isfinite(texels_per_px):
            texels_per_px = 1.0
        # Supersample the box k x k and average (INTER_AREA): a pixel then integrates the
        # texture over its area, as a sensor pixel does; the budget bounds the cost.
        area = (x1 - x0) * (y1 - y0)
        k = min(
            PAD_MAX_SUPERSAMPLE,
            math.ceil(texels_per_px),
            math.isqrt(PAD_SUPERSAMPLE_BUDGET // area) if area else 1,
        )
        k = max(1, k)
        lod = math.log2(max(texels_per_px / k, 1.0))
        level = min(math.floor(lod), len(self._pad_levels) - 1)
        roi = image[y0:y1, x0:x1]
        if k == 1:
            self._warp_pad_level(level, H_roi_plane, roi)
            return
        fine = cv2.resize(roi, None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
        # Super pixel (xs, ys) has its centre at roi pixel ((xs + 0.5) / k - 0.5, ...).
        fine_to_roi = np.array(
            [[1.0 / k, 0.0, 0.5 / k - 0.5], [0.0, 1.0 / k, 0.5 / k - 0.5], [0, 0, 1]]
        )
        self._warp_pad_level(level, H_roi_plane @ fine_to_roi, fine)
        roi[...] = cv2.resize(fine, roi.shape[1::-1], interpolation=cv2.INTER_AREA)

    def _warp_pad_level(self, level: int, H_roi_plane: np.ndarray, dst: np.ndarray) -> np.ndarray:
        texture = self._pad_levels[level]
        base_rows, base_cols = self._pad_levels[0].shape[:2]
        rows, cols = texture.shape[:2]
        s_row, s_col = rows / base_rows, cols / base_cols
        ppm = PAD_TEXTURE_PX_PER_M
        # Pad (a = x forward, b = y left) -> texel (col, row): image-up = +x, right = -y.
        T = np.array(
            [
                [0.0, -ppm * s_col, base_cols / 2.0 * s_col - 0.5],
                [-ppm * s_row, 0.0, base_rows / 2.0 * s_row - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        return cv2.warpPerspective(
            texture,
            T @ H_roi_plane,
            (dst.shape[1], dst.shape[0]),
            dst=dst,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_TRANSPARENT,
        )

    def _draw_sky(self, image: np.ndarray, K: np.ndarray, R: np.ndarray) -> None:
        """Fill pixels whose ray points up: ``(R K^-1 p)_z >= 0`` is a half-plane."""
        height, width = image.shape[:2]
        line = R[2] @ np.linalg.inv(K)  # world-z of the ray through (u, v, 1)
        rect = np.array(
            [[-0.5, -0.5], [width - 0.5, -0.5], [width - 0.5, height - 0.5], [-0.5, height - 0.5]]
        )
        sky = _clip_polygon(rect, line[:2], line[2])
        if len(sky) < 3:
            return
        points = np.rint(sky * (1 << _FILL_SHIFT)).astype(np.int32)
        cv2.fillPoly(image, [points], self._sky, lineType=cv2.LINE_AA, shift=_FILL_SHIFT)


class PyBulletCameraRenderer:
    """The camera rendered by PyBullet's TinyRenderer, as a reference for the planar one.

    Args:
        camera: Intrinsics and image size.
        physics_client_id: The client whose bodies are drawn (e.g. ``World.client_id``).
        rgb: Return ``(H, W, 3)`` RGB instead of ``(H, W)`` grey.
        far_m: Far clipping plane; the near plane is ``camera.near_clip_m``.
        offset_correction_px: Where TinyRenderer draws points relative to the pinhole
            projection, compensated in the projection matrix; ``(0, 0)`` for none.
        supersampling: render at this multiple of the resolution and area-average down.
            TinyRenderer samples textures nearest-neighbour without mip-maps; at 1 a tag of
            a few pixels per cell aliases (single-tag tilt errors of 2-3 deg at 2.5-4 m), at
            2 it agrees with the exact renderer to a fraction of a degree. Costs the square.
    """

    def __init__(
        self,
        camera: CameraConfig,
        physics_client_id: int,
        *,
        rgb: bool = False,
        far_m: float = 1000.0,
        offset_correction_px: tuple[float, float] = TINY_RENDERER_OFFSET_PX,
        supersampling: int = 1,
    ) -> None:
        import pybullet

        from uav_land_env.validation import check_int_range

        self._p = pybullet
        self.camera = camera
        self.client_id = physics_client_id
        self.rgb = bool(rgb)
        far_m = check_positive("far_m", far_m)
        offset = check_vector("offset_correction_px", offset_correction_px, 2)
        self.supersampling = check_int_range("supersampling", supersampling, 1, 4)
        # The large image keeps the FOV; its pixel centres average back onto the small
        # image's ((W - 1) / 2 principal point) under an area resize.
        self._render_camera = CameraConfig(
            width_px=camera.width_px * self.supersampling,
            height_px=camera.height_px * self.supersampling,
            hfov_rad=camera.hfov_rad,
            mount_position_body_m=camera.mount_position_body_m,
            principal_point_offset_px=tuple(
                self.supersampling * offset for offset in camera.principal_point_offset_px
            ),
        ) if self.supersampling > 1 else camera
        self.projection_matrix = opengl_projection(self._render_camera, far_m, offset)

    def render(self, camera_position_world_m: np.ndarray, R_world_camera: np.ndarray) -> np.ndarray:
        """The camera's image of the physics scene (uint8 grey or RGB)."""
        view = opengl_view(camera_position_world_m, R_world_camera)
        width, height = self._render_camera.width_px, self._render_camera.height_px
        _, _, rgba, _, _ = self._p.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=self.projection_matrix,
            renderer=self._p.ER_TINY_RENDERER,
            shadow=0,
            lightAmbientCoeff=1.0,
            lightDiffuseCoeff=0.0,
            lightSpecularCoeff=0.0,
            flags=self._p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client_id,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]
        if self.supersampling > 1:
            rgb = cv2.resize(rgb, (self.camera.width_px, self.camera.height_px),
                             interpolation=cv2.INTER_AREA)
        if self.rgb:
            return np.ascontiguousarray(rgb)
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def opengl_view(camera_position_world_m: np.ndarray, R_world_camera: np.ndarray) -> list[float]:
    """Column-major OpenGL view matrix of an OpenCV-frame camera pose.

    OpenGL's eye axes are OpenCV's with y and z flipped (x right, y up, looking down -z).
    """
    c = np.asarray(camera_position_world_m, dtype=float).reshape(3)
    R_world_eye = np.asarray(R_world_camera, dtype=float) @ np.diag([1.0, -1.0, -1.0])
    view = np.eye(4)
    view[:3, :3] = R_world_eye.T
    view[:3, 3] = -R_world_eye.T @ c
    return view.T.ravel().tolist()


def opengl_projection(
    camera: CameraConfig, far_m: float, offset_correction_px: tuple[float, float] = (0.0, 0.0)
) -> list[float]:
    """Column-major OpenGL projection of the pinhole ``K``, mapping OpenCV pixel centres
    (integers) onto OpenGL's (half-integers), less ``offset_correction_px``."""
    width, height = camera.width_px, camera.height_px
    near = camera.near_clip_m
    cx = camera.cx_px - offset_correction_px[0]
    cy = camera.cy_px - offset_correction_px[1]
    projection = np.zeros((4, 4))
    projection[0, 0] = 2.0 * camera.fx_px / width
    projection[0, 2] = 1.0 - 2.0 * (cx + 0.5) / width
    projection[1, 1] = 2.0 * camera.fy_px / height
    projection[1, 2] = 2.0 * (cy + 0.5) / height - 1.0
    projection[2, 2] = -(far_m + near) / (far_m - near)
    projection[2, 3] = -2.0 * far_m * near / (far_m - near)
    projection[3, 2] = -1.0
    return projection.T.ravel().tolist()


__all__ = [
    "GROUND_TEXEL_M",
    "HomographyRenderer",
    "PyBulletCameraRenderer",
    "TINY_RENDERER_OFFSET_PX",
    "make_ground_texture",
    "opengl_projection",
    "opengl_view",
]
