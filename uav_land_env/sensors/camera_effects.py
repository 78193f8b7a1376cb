"""Image degradations of the downward camera: lens distortion, exposure, noise, motion blur.

Every effect is off by default, so ``apply_effects`` with a default
``CameraEffectsConfig`` returns the rendered image unchanged: the ideal pinhole image that
``CameraConfig`` describes exactly.

Order of the effects (the order light takes through a camera)::

    motion blur (scene integrated over the exposure, in the ideal image plane)
    -> radial lens distortion (geometric, cv2.remap through precomputed maps)
    -> exposure gain and offset (drawn once per episode with ``draw_exposure``)
    -> additive Gaussian sensor noise -> clip and round to uint8

Distortion
----------
OpenCV's radial model on normalised coordinates ``(x, y) = ((u - cx) / fx, (v - cy) / fy)``
of the ideal image: ``x_d = x (1 + k1 r^2 + k2 r^4)``, the same for ``y``.  The distorted
image keeps the intrinsics ``K`` of ``CameraConfig``; a detector on it must either pass
``distortion_coefficients(config)`` to ``cv2.solvePnP`` / ``cv2.undistortPoints`` or map its
corners back with ``undistort_points`` before using the ideal ``K``.  ``cv2.undistortPoints``
runs a fixed 5 iterations unless given ``criteria``: fine for mild lenses (5e-3 px at the
corners for k1 = -0.04), but 38 px off at the corners for (k1, k2) = (-0.25, 0.06) on the
default 100-degree camera; ``undistort_points`` iterates to convergence.

Barrel distortion (``k1 < 0``) shows more of the scene than the ideal image: the corners of
the distorted image look beyond the ideal image's edges.  Render the ideal image with a
margin of ``distortion_margin_px(config, camera)`` pixels on every side
(``HomographyRenderer.render(..., margin_px=...)``); ``apply_effects`` recognises the margin
from the image shape and crops it.  Without it the missing border is filled by replicating
the edge pixels.

Motion blur
-----------
One linear kernel for the whole image, from the image-plane velocity of the principal
point's scene point: with camera-frame linear velocity ``v`` (relative to the scene) and
angular velocity ``w`` and the scene depth ``Z`` along the optical axis, the scene point on
the optical axis moves at ``(du, dv)/dt = (-fx (v_x / Z + w_y), fy (-v_y / Z + w_x))``.
The kernel is the segment swept over ``exposure_time_s``, centred on the pixel (so it blurs
without shifting); the radial (zoom) blur of ``v_z`` is not modelled.  It is skipped when
the segment is shorter than half a pixel.  Pass the velocity relative to the surface that
matters (the pad, on a moving rover).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.validation import check_range, check_vector

#: Blur kernels shorter than this (pixels) are not applied.
MIN_BLUR_LENGTH_PX = 0.5
#: Longest blur kernel applied; longer motions are clamped to it (pixels).
MAX_BLUR_LENGTH_PX = 101.0
MAX_NOISE_SIGMA = 64.0
MAX_EXPOSURE_TIME_S = 0.1
MAX_RADIAL_COEFFICIENT = 1.0
_NEWTON_ITERATIONS = 30


def _check_range_pair(name: str, value: object, low: float, high: float) -> tuple[float, float]:
    pair = check_vector(name, value, 2, low, high)
    if pair[0] > pair[1]:
        raise ValueError(f"{name} must be (low, high) with low <= high, got {list(pair)}")
    return pair


@dataclass(frozen=True)
class CameraEffectsConfig:
    """Which image degradations to apply and how strongly; all off by default.

    Attributes:
        k1: Radial distortion coefficient of ``r^2`` (OpenCV model), in [-1, 1].
        k2: Radial distortion coefficient of ``r^4``, in [-1, 1].
        gain_range: (low, high) of the per-episode exposure gain, drawn uniformly; in
            [0.1, 4].  (1, 1) leaves the brightness unchanged.
        offset_range: (low, high) of the per-episode brightness offset in grey levels, in
            [-128, 128].
        noise_sigma: Standard deviation of the additive Gaussian sensor noise, grey levels,
            in [0, 64].
        exposure_time_s: Shutter time for the motion blur, seconds, in [0, 0.1]; 0 disables
            the blur.
    """

    k1: float = 0.0
    k2: float = 0.0
    gain_range: tuple[float, float] = (1.0, 1.0)
    offset_range: tuple[float, float] = (0.0, 0.0)
    noise_sigma: float = 0.0
    exposure_time_s: float = 0.0

    def __post_init__(self) -> None:
        limit = MAX_RADIAL_COEFFICIENT
        object.__setattr__(self, "k1", check_range("k1", self.k1, -limit, limit))
        object.__setattr__(self, "k2", check_range("k2", self.k2, -limit, limit))
        gain = _check_range_pair("gain_range", self.gain_range, 0.1, 4.0)
        offset = _check_range_pair("offset_range", self.offset_range, -128.0, 128.0)
        object.__setattr__(self, "gain_range", gain)
        object.__setattr__(self, "offset_range", offset)
        check_range("noise_sigma", self.noise_sigma, 0.0, MAX_NOISE_SIGMA)
        check_range("exposure_time_s", self.exposure_time_s, 0.0, MAX_EXPOSURE_TIME_S)

    @property
    def has_distortion(self) -> bool:
        return self.k1 != 0.0 or self.k2 != 0.0

    @property
    def is_identity(self) -> bool:
        """True when ``apply_effects`` returns its input unchanged."""
        return (
            not self.has_distortion
            and self.gain_range == (1.0, 1.0)
            and self.offset_range == (0.0, 0.0)
            and self.noise_sigma == 0.0
            and self.exposure_time_s == 0.0
        )


@dataclass(frozen=True)
class Exposure:
    """One episode's brightness: ``out = gain * image + offset_grey`` (grey levels)."""

    gain: float = 1.0
    offset_grey: float = 0.0


def draw_exposure(config: CameraEffectsConfig, rng: np.random.Generator) -> Exposure:
    """Draw an episode's exposure (call at reset).  Draws two uniforms, always."""
    gain = rng.uniform(*config.gain_range)
    offset = rng.uniform(*config.offset_range)
    return Exposure(float(gain), float(offset))


# ---------------------------------------------------------------------------- distortion
def distortion_coefficients(config: CameraEffectsConfig) -> np.ndarray:
    """OpenCV ``distCoeffs`` ``(k1, k2, p1, p2, k3)`` of the lens, for ``cv2.solvePnP``."""
    return np.array([config.k1, config.k2, 0.0, 0.0, 0.0])


def distort_points(
    uv_ideal_px: np.ndarray, config: CameraEffectsConfig, camera: CameraConfig
) -> np.ndarray:
    """Where ideal (pinhole) pixels ``(N, 2)`` appear in the distorted image."""
    uv = np.asarray(uv_ideal_px, dtype=float).reshape(-1, 2)
    xy = (uv - (camera.cx_px, camera.cy_px)) / (camera.fx_px, camera.fy_px)
    r2 = np.sum(xy * xy, axis=1, keepdims=True)
    scale = 1.0 + config.k1 * r2 + config.k2 * r2 * r2
    return xy * scale * (camera.fx_px, camera.fy_px) + (camera.cx_px, camera.cy_px)


def undistort_points(
    uv_distorted_px: np.ndarray, config: CameraEffectsConfig, camera: CameraConfig
) -> np.ndarray:
    """Ideal (pinhole) pixels ``(N, 2)`` of distorted-image pixels: the inverse of
    ``distort_points`` (Newton's method on the radius, to 1e-12 of a normalised unit)."""
    uv = np.asarray(uv_distorted_px, dtype=float).reshape(-1, 2)
    if not config.has_distortion or uv.size == 0:
        return uv.copy()
    xy = (uv - (camera.cx_px, camera.cy_px)) / (camera.fx_px, camera.fy_px)
    r_distorted = np.hypot(xy[:, 0], xy[:, 1])
    r = r_distorted.copy()
    for _ in range(_NEWTON_ITERATIONS):
        r2 = r * r
        residual = r * (1.0 + config.k1 * r2 + config.k2 * r2 * r2) - r_distorted
        slope = 1.0 + 3.0 * config.k1 * r2 + 5.0 * config.k2 * r2 * r2
        r -= residual / slope
        if np.max(np.abs(residual)) < 1e-12:
            break
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(r_distorted > 0.0, r / r_distorted, 1.0)
    return xy * scale[:, None] * (camera.fx_px, camera.fy_px) + (camera.cx_px, camera.cy_px)


def _check_monotonic(config: CameraEffectsConfig, camera: CameraConfig) -> None:
    """The radial map must be one-to-one out to the distorted image's corner, or the
    remap folds the image (strong barrel distortion of a wide lens)."""
    corner = math.hypot(camera.width_px / 2.0 / camera.fx_px, camera.height_px / 2.0 / camera.fy_px)
    radius = np.linspace(0.0, 4.0 * corner, 4096)
    distorted = radius * (1.0 + config.k1 * radius**2 + config.k2 * radius**4)
    # d/dr [r (1 + k1 r^2 + k2 r^4)] = 1 + 3 k1 r^2 + 5 k2 r^4
    slope = 1.0 + 3.0 * config.k1 * radius**2 + 5.0 * config.k2 * radius**4
    folded = np.flatnonzero(slope <= 0.0)
    reach = distorted[: folded[0]].max() if folded.size else distorted.max()
    if reach <= corner:
        raise ValueError(
            f"k1={config.k1:g}, k2={config.k2:g} fold the image of a camera with "
            f"hfov_rad={camera.hfov_rad:g}: the distorted radius stops growing before the "
            "image corner; use smaller |k1|, |k2|"
        )


@functools.lru_cache(maxsize=8)
def _ideal_source_map(camera: CameraConfig, k1: float, k2: float) -> np.ndarray:
    """For every distorted-image pixel, the ideal-image pixel it sees (float64, H x W x 2)."""
    config = CameraEffectsConfig(k1=k1, k2=k2)
    _check_monotonic(config, camera)
    u, v = np.meshgrid(np.arange(camera.width_px), np.arange(camera.height_px))
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    source = undistort_points(pixels, config, camera)
    return source.reshape(camera.height_px, camera.width_px, 2)


def distortion_margin_px(config: CameraEffectsConfig, camera: CameraConfig) -> int:
    """Pixels the ideal image must extend beyond the image on every side so that the
    distorted image samples no border (0 without distortion or with pincushion)."""
    if not config.has_distortion:
        return 0
    source = _ideal_source_map(camera, config.k1, config.k2)
    overshoot = max(
        -source[..., 0].min(),
        source[..., 0].max() - (camera.width_px - 1),
        -source[..., 1].min(),
        source[..., 1].max() - (camera.height_px - 1),
    )
    return max(0, math.ceil(overshoot + 1.0))


@functools.lru_cache(maxsize=8)
def _remap_maps(
    camera: CameraConfig, k1: float, k2: float, margin_px: int
) -> tuple[np.ndarray, np.ndarray]:
    source = _ideal_source_map(camera, k1, k2) + margin_px
    return cv2.convertMaps(
        source[..., 0].astype(np.float32), source[..., 1].astype(np.float32), cv2.CV_16SC2
    )


# ---------------------------------------------------------------------------- motion blur
def motion_blur_kernel(
    camera: CameraConfig,
    exposure_time_s: float,
    camera_velocity_camera_mps: np.ndarray,
    scene_depth_m: float,
    camera_angular_velocity_camera_radps: np.ndarray = (0.0, 0.0, 0.0),
) -> np.ndarray | None:
    """The normalised linear blur kernel (float32, odd square), or None below half a pixel.

    See the module docstring for the image-plane velocity.
    """
    depth = check_range("scene_depth_m", scene_depth_m, 0.0, None, low_inclusive=False)
    v = np.asarray(camera_velocity_camera_mps, dtype=float)
    w = np.asarray(camera_angular_velocity_camera_radps, dtype=float)
    du = -camera.fx_px * (v[0] / depth + w[1]) * exposure_time_s
    dv = camera.fy_px * (-v[1] / depth + w[0]) * exposure_time_s
    length = math.hypot(du, dv)
    if not math.isfinite(length) or length < MIN_BLUR_LENGTH_PX:
        return None
    if length > MAX_BLUR_LENGTH_PX:
        du, dv = du * MAX_BLUR_LENGTH_PX / length, dv * MAX_BLUR_LENGTH_PX / length
        length = MAX_BLUR_LENGTH_PX
    half = math.ceil(max(abs(du), abs(dv)) / 2.0) + 1
    size = 2 * half + 1
    kernel = np.zeros((size, size), dtype=np.float64)
    # Splat evenly spaced samples of the segment bilinearly: an anti-aliased line.
    n_samples = max(8, math.ceil(4 * length))
    s = (np.arange(n_samples) + 0.5) / n_samples - 0.5
    x = half + s * du
    y = half + s * dv
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    np.add.at(kernel, (y0, x0), (1 - fx) * (1 - fy))
    np.add.at(kernel, (y0, x0 + 1), fx * (1 - fy))
    np.add.at(kernel, (y0 + 1, x0), (1 - fx) * fy)
    np.add.at(kernel, (y0 + 1, x0 + 1), fx * fy)
    return (kernel / kernel.sum()).astype(np.float32)


# ---------------------------------------------------------------------------- pipeline
def apply_effects(
    image: np.ndarray,
    rng: np.random.Generator,
    config: CameraEffectsConfig,
    camera: CameraConfig,
    *,
    exposure: Exposure | None = None,
    camera_velocity_camera_mps: np.ndarray = (0.0, 0.0, 0.0),
    camera_angular_velocity_camera_radps: np.ndarray = (0.0, 0.0, 0.0),
    scene_depth_m: float | None = None,
) -> np.ndarray:
    """Degrade a rendered uint8 image (grey ``(H, W)`` or colour ``(H, W, 3)``).

    ``image`` is either the camera's size or that size plus an equal margin on every side
    (see ``distortion_margin_px``); the result has the camera's size.  ``exposure`` is the
    episode's draw from ``draw_exposure``; it may be None only when ``gain_range`` and
    ``offset_range`` are fixed, and then their fixed values are used.  The velocities
    (camera frame, relative to the scene) and ``scene_depth_m`` (along the optical axis)
    drive the motion blur; the depth is required when ``exposure_time_s > 0``.  Randomness: one
    standard normal per output value when ``noise_sigma > 0``, nothing otherwise.
    """
    if image.dtype != np.uint8:
        raise TypeError(f"image must be uint8, got {image.dtype}")
    margin = _margin_of(image, camera)
    if exposure is None:
        if config.gain_range[0] != config.gain_range[1] or (
            config.offset_range[0] != config.offset_range[1]
        ):
            raise ValueError(
                "exposure is None but gain_range/offset_range are ranges: draw the episode's "
                "exposure with draw_exposure(config, env.np_random) at reset and pass it"
            )
        exposure = Exposure(config.gain_range[0], config.offset_range[0])

    out = image
    if config.exposure_time_s > 0.0:
        if scene_depth_m is None:
            raise ValueError(
                "exposure_time_s > 0 needs scene_depth_m (metres along the optical axis, e.g. "
                "the height above the pad for a level camera) for the motion blur"
            )
        kernel = motion_blur_kernel(
            camera,
            config.exposure_time_s,
            camera_velocity_camera_mps,
            scene_depth_m,
            camera_angular_velocity_camera_radps,
        )
        if kernel is not None:
            out = cv2.filter2D(out, -1, kernel, borderType=cv2.BORDER_REPLICATE)
    if config.has_distortion:
        map1, map2 = _remap_maps(camera, config.k1, config.k2, margin)
        out = cv2.remap(out, map1, map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    elif margin:
        out = out[margin:-margin, margin:-margin]

    if exposure.gain == 1.0 and exposure.offset_grey == 0.0 and config.noise_sigma == 0.0:
        return np.ascontiguousarray(out) if out is not image else image.copy()
    # One saturating pass: round(gain * image + sigma * noise + offset), clipped to uint8.
    if config.noise_sigma > 0.0:
        noise = rng.standard_normal(out.shape, dtype=np.float32)
        return cv2.addWeighted(
            out, exposure.gain, noise, config.noise_sigma, exposure.offset_grey, dtype=cv2.CV_8U
        )
    return cv2.addWeighted(out, exposure.gain, out, 0.0, exposure.offset_grey)


def _margin_of(image: np.ndarray, camera: CameraConfig) -> int:
    extra_rows = image.shape[0] - camera.height_px
    extra_cols = image.shape[1] - camera.width_px
    if extra_rows != extra_cols or extra_rows < 0 or extra_rows % 2:
        raise ValueError(
            f"image is {image.shape[1]}x{image.shape[0]} px; expected the camera's "
            f"{camera.width_px}x{camera.height_px} or that plus an equal margin on every side"
        )
    return extra_rows // 2


__all__ = [
    "CameraEffectsConfig",
    "Exposure",
    "apply_effects",
    "distort_points",
    "distortion_coefficients",
    "distortion_margin_px",
    "draw_exposure",
    "motion_blur_kernel",
    "undistort_points",
]
