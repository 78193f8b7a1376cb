"""Analytic ("geometric") AprilTag bundle sensor: no rendering, calibrated noise.

Each step the four corners of every tag are projected through the TRUE camera pose.  A tag
is detected when

1. all four corners are in front of the camera and at least ``detection_margin_px``
   inside the image,
2. its viewing angle (between the tag normal and the ray from the camera to the tag
   centre) is at most ``max_viewing_angle_rad`` (< pi/2, so the tag also faces the camera),
3. a Bernoulli draw passes with probability
   ``1 / (1 + exp(-(e - min_edge_px) / edge_softness_px))``, where ``e`` is the shortest
   apparent edge of the tag in pixels (a hard threshold when the softness is 0).

The bundle pose is then reported through the onboard chain: the true bundle origin in the
camera frame plus noise (camera axes), rotated to the world with the ESTIMATED attitude
(``R_world_body_estimated @ R_body_camera``) and shifted by the camera mount rotated the
same way.  Attitude-estimation error therefore shows up in the relative position exactly
as it does on the vehicle.

Noise model
-----------
With pixel noise ``sigma`` (px), focal length ``f`` (px), and for each detected tag ``i``
its distance ``d_i`` (camera to tag centre, m) and size ``s_i`` (m), per-tag standard
deviations are::

    lateral  (camera x, y):  k_lat   * d_i      * sigma / f
    depth    (camera z):     k_depth * d_i ** 2 * sigma / (f * s_i)
    yaw      (about the pad normal): k_yaw * d_i * sigma / (f * s_i)

(the lateral one is the pixel error seen at range ``d``; depth follows from
``d = f s / e``, so ``dd = d^2 de / (f s)``; yaw is an edge-direction error
``~ sigma / e``).  The detected tags are combined by inverse-variance weighting, as a
single PnP over all detected corners would: the combined sigma is
``1 / sqrt(sum_i 1 / sigma_i ** 2)``, so the largest apparent tag dominates.  Averaging
four corners would give gains of about 0.5 / 0.7 / 0.7; the defaults (0.5 / 1.0 / 1.0)
allow for detector imperfections until they are re-fitted against a real detector.

The lever arm between the detected tags and the bundle origin (a yaw error moving the
origin when only id 23 is seen) is not modelled.

The pixel centre is the mean of the detected corners plus ``sigma`` corner noise; the
reprojection error is the RMS corner residual a PnP fit would leave,
``sqrt(sum |n_k|^2 / N * (2N - 6) / (2N))`` over the ``N`` detected corners' simulated
noise ``n_k`` (six pose parameters absorb part of the noise; at least one degree of
freedom is kept).

Randomness: every call draws the same numbers from ``rng`` (one uniform per tag, then
``4 + 8 n_tags`` standard normals) whether or not anything is seen, so the noise stream
does not depend on visibility.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.tag_block import (
    MAX_AGE_S,
    N_BUNDLE_TAGS,
    check_bundle_fits_block,
    empty_tag_block,
    make_tag_block,
)
from uav_land_env.sensors.tag_bundle import TagBundleConfig
from uav_land_env.validation import check_range, check_vector

# Layout of the standard normals drawn per call (see the module docstring).
_LATERAL_X, _LATERAL_Y, _DEPTH, _YAW = 0, 1, 2, 3
_CORNER_NOISE_START = 4


PerTag = tuple[float, float, float]


@dataclass(frozen=True)
class GeometricTagModelConfig:
    """Detection and noise parameters of the analytic tag sensor, per tag.

    Per-tag values are tuples in the bundle's id order (23, 11, 19). The shipped defaults
    (``configs/perception/geometric_tag_model.yaml``, loaded by
    :func:`fitted_tag_model`) are fitted against the rendered OpenCV detector by
    ``benchmarks/perception_calibration.py``; the values below are the first guesses used
    when no fit is available.

    Attributes:
        detection_margin_px: Every corner must lie this far inside the image.
        min_edge_px: Shortest apparent tag edge at which detection is 50 % likely.
        edge_softness_px: Logistic width of that transition; 0 makes it a hard threshold.
        max_viewing_angle_rad: Largest angle between the tag normal and the camera ray to
            the tag centre, in [0, pi/2).
        pixel_noise_px: Standard deviation of the corner pixel noise (per axis).
        lateral_noise_gain: ``k_lat`` of the lateral position noise.
        depth_noise_gain: ``k_depth`` of the depth noise.
        yaw_noise_gain: ``k_yaw`` of the yaw noise.
    """

    detection_margin_px: float = 4.0
    min_edge_px: PerTag = (10.0, 10.0, 10.0)
    edge_softness_px: PerTag = (1.5, 1.5, 1.5)
    max_viewing_angle_rad: PerTag = (1.1, 1.1, 1.1)
    pixel_noise_px: float = 0.4
    lateral_noise_gain: PerTag = (0.5, 0.5, 0.5)
    depth_noise_gain: PerTag = (1.0, 1.0, 1.0)
    yaw_noise_gain: PerTag = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        check_range("detection_margin_px", self.detection_margin_px, 0.0, 100.0)
        check_vector("min_edge_px", self.min_edge_px, N_BUNDLE_TAGS, 0.0, 1000.0)
        check_vector("edge_softness_px", self.edge_softness_px, N_BUNDLE_TAGS, 0.0, 100.0)
        check_vector("max_viewing_angle_rad", self.max_viewing_angle_rad, N_BUNDLE_TAGS,
                     0.0, math.pi / 2 - 1e-6)
        check_range("pixel_noise_px", self.pixel_noise_px, 0.0, 20.0)
        for name in ("lateral_noise_gain", "depth_noise_gain", "yaw_noise_gain"):
            check_vector(name, getattr(self, name), N_BUNDLE_TAGS, 0.0, 1000.0)


class GeometricTagSensor:
    """Tag bundle detections computed from geometry; produces the tag observation block.

    Args:
        camera: Camera intrinsics and mounting.
        bundle: Tag layout; must hold ``N_BUNDLE_TAGS`` (3) tags to fit the block.
        model: Detection and noise parameters.
        calibration: The camera the onboard chain believes in (the public calibration),
            when it differs from the true ``camera`` that decides what is seen (domain
            randomisation). A PnP on the true image with the nominal intrinsics reports
            the camera-frame origin ``(x, y, z)`` as ``(x + z du / f, y + z dv / f,
            z f_nominal / f)`` (``f``, ``du, dv``: the true focal length and the
            principal point's offset from the nominal one), rotated with the nominal
            mount. ``None``: the calibration is exact.

    Call ``reset()`` at the start of an episode, then ``measure(...)`` once per step.
    The per-tag work is plain Python on floats: for three tags that is several times
    faster than numpy's per-call overhead.
    """

    def __init__(
        self,
        camera: CameraConfig | None = None,
        bundle: TagBundleConfig | None = None,
        model: GeometricTagModelConfig | None = None,
        calibration: CameraConfig | None = None,
    ) -> None:
        self.camera = camera or CameraConfig()
        self.bundle = bundle or TagBundleConfig()
        self.model = model or GeometricTagModelConfig()
        n_tags = self.bundle.n_tags
        check_bundle_fits_block(self.bundle.tag_ids)
        self._n_tags = n_tags
        self._n_corners = 4 * n_tags
        # Corners first, then tag centres: one product puts all of them in the camera frame.
        self._points_pad_m = np.concatenate(
            [self.bundle.tag_corners_pad_m().reshape(-1, 3), self.bundle.tag_centers_pad_m()]
        )
        self._sizes_sq_m2 = [size * size for size in self.bundle.tag_sizes_m]
        self._R_body_camera = self.camera.R_body_camera
        self._mount_body_m = np.array(self.camera.mount_position_body_m)
        camera, model = self.camera, self.model
        onboard = calibration or camera
        self.calibration = onboard
        self._calibration_error = onboard != camera
        self._R_body_camera_onboard = onboard.R_body_camera
        self._mount_body_onboard_m = np.array(onboard.mount_position_body_m)
        self._depth_ratio = onboard.fx_px / camera.fx_px
        self._lateral_shift = ((camera.cx_px - onboard.cx_px) / camera.fx_px,
                               (camera.cy_px - onboard.cy_px) / camera.fy_px)
        self._intrinsics = (camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px)
        # A corner is inside the image with the margin iff |x| <= bound_x z and |y| <= bound_y z
        # (the allowed pixel interval is symmetric about the principal point).
        self._frustum = (
            (camera.width_px / 2.0 - model.detection_margin_px) / camera.fx_px,
            (camera.height_px / 2.0 - model.detection_margin_px) / camera.fy_px,
        )
        self._near_m = camera.near_clip_m
        self._cos_max_view = [math.cos(a) for a in model.max_viewing_angle_rad]
        self._n_normals = _CORNER_NOISE_START + 2 * self._n_corners
        sigma_over_f = model.pixel_noise_px / camera.fx_px
        # Per-tag standard-deviation scales (see the noise model in the module docstring).
        self._lateral_scale = [k * sigma_over_f for k in model.lateral_noise_gain]
        self._depth_scale = [k * sigma_over_f for k in model.depth_noise_gain]
        self._yaw_scale = [k * sigma_over_f for k in model.yaw_noise_gain]
        self._last_detection_s: float | None = None

    @property
    def last_detection_time_s(self) -> float | None:
        """Time of the last detection since ``reset()``, or None."""
        return self._last_detection_s

    def reset(self) -> None:
        """Forget the last detection (the age restarts at ``MAX_AGE_S``)."""
        self._last_detection_s = None

    def _camera_geometry(
        self,
        drone_position_world_m: np.ndarray,
        R_world_body: np.ndarray,
        pad_origin_world_m: np.ndarray,
        R_world_pad: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bundle origin, ``R_camera_pad`` and (corners, then centres) in the camera frame."""
        R_world_camera = R_world_body @ self._R_body_camera
        camera_position = drone_position_world_m + R_world_body @ self._mount_body_m
        R_camera_pad = R_world_camera.T @ R_world_pad
        origin_camera = (pad_origin_world_m - camera_position) @ R_world_camera
        points_camera = self._points_pad_m @ R_camera_pad.T
        points_camera += origin_camera
        return origin_camera, R_camera_pad, points_camera

    def _tag_views(
        self, points_camera: list[list[float]], pad_normal_camera: list[float]
    ) -> list[tuple[float, float, list[tuple[float, float]]] | None]:
        """Per tag: None if it cannot be detected, else (probability, distance m, pixel corners)."""
        fx, fy, cx, cy = self._intrinsics
        bound_x, bound_y = self._frustum
        near = self._near_m
        nx, ny, nz = pad_normal_camera
        min_edges_px = self.model.min_edge_px
        softnesses = self.model.edge_softness_px
        views: list[tuple[float, float, list[tuple[float, float]]] | None] = []
        for k in range(self._n_tags):
            corners: list[tuple[float, float]] = []
            for x, y, z in points_camera[4 * k : 4 * k + 4]:
                if z <= near or abs(x) > bound_x * z or abs(y) > bound_y * z:
                    break
                corners.append((fx * x / z + cx, fy * y / z + cy))
            else:
                tx, ty, tz = points_camera[self._n_corners + k]
                distance = math.sqrt(tx * tx + ty * ty + tz * tz)
                # cos(viewing angle) = -normal . ray / |ray|; also rejects tags seen from behind.
                if -(nx * tx + ny * ty + nz * tz) >= self._cos_max_view[k] * distance:
                    (u0, v0), (u1, v1), (u2, v2), (u3, v3) = corners
                    edge = min(
                        math.hypot(u1 - u0, v1 - v0),
                        math.hypot(u2 - u1, v2 - v1),
                        math.hypot(u3 - u2, v3 - v2),
                        math.hypot(u0 - u3, v0 - v3),
                    )
                    min_edge_px, softness = min_edges_px[k], softnesses[k]
                    if softness > 0.0:
                        margin = max(-50.0, min(50.0, (edge - min_edge_px) / softness))
                        probability = 1.0 / (1.0 + math.exp(-margin))
                    else:
                        probability = 1.0 if edge >= min_edge_px else 0.0
                    views.append((probability, distance, corners))
                    continue
            views.append(None)
        return views

    def _views_from_pose(
        self,
        drone_position_world_m: np.ndarray,
        R_world_body: np.ndarray,
        pad_origin_world_m: np.ndarray,
        R_world_pad: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        origin_camera, R_camera_pad, points_camera = self._camera_geometry(
            drone_position_world_m, R_world_body, pad_origin_world_m, R_world_pad
        )
        views = self._tag_views(points_camera.tolist(), R_camera_pad[:, 2].tolist())
        return origin_camera, R_camera_pad, points_camera, views

    def project_tag_corners(
        self,
        drone_position_world_m: np.ndarray,
        R_world_body: np.ndarray,
        pad_origin_world_m: np.ndarray,
        R_world_pad: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pixel corners ``(n_tags, 4, 2)`` and depths ``(n_tags, 4)`` (m) of every tag.

        Corners are in ``TagBundleConfig.tag_corners_pad_m`` order (ArUco order), tags in
        ``bundle.tag_ids`` order.  A depth at or below ``camera.near_clip_m`` means the
        corner is behind the camera (its pixel position is then meaningless).
        """
        _, _, points_camera = self._camera_geometry(
            np.asarray(drone_position_world_m, float),
            np.asarray(R_world_body, float),
            np.asarray(pad_origin_world_m, float),
            np.asarray(R_world_pad, float),
        )
        uv, depth = self.camera.project_camera_points(points_camera[: self._n_corners])
        return uv.reshape(self._n_tags, 4, 2), depth.reshape(self._n_tags, 4)

    def detection_probability(
        self,
        drone_position_world_m: np.ndarray,
        R_world_body: np.ndarray,
        pad_origin_world_m: np.ndarray,
        R_world_pad: np.ndarray,
    ) -> np.ndarray:
        """Probability ``(n_tags,)`` that ``measure`` detects each tag from this true pose."""
        views = self._views_from_pose(
            np.asarray(drone_position_world_m, float),
            np.asarray(R_world_body, float),
            np.asarray(pad_origin_world_m, float),
            np.asarray(R_world_pad, float),
        )[3]
        return np.array([0.0 if view is None else view[0] for view in views])

    def measure(
        self,
        time_s: float,
        rng: np.random.Generator,
        drone_position_world_m: np.ndarray,
        R_world_body_true: np.ndarray,
        R_world_body_estimated: np.ndarray,
        pad_origin_world_m: np.ndarray,
        R_world_pad: np.ndarray,
        occluded: bool = False,
    ) -> dict[str, np.ndarray]:
        """One step of the sensor: the tag observation block (see ``tag_block``).

        Args:
            time_s: Simulation time, for ``tag_age_s``.
            rng: The env's generator; see the module docstring for what is drawn.
            drone_position_world_m: True body position, ENU, float array (3,).
            R_world_body_true: True attitude (3, 3); decides what the camera sees.
            R_world_body_estimated: Autopilot's attitude estimate (3, 3); rotates the
                camera-frame measurement to the world, as onboard.
            pad_origin_world_m: Bundle origin (landing point), ENU, float array (3,).
            R_world_pad: Pad attitude (3, 3).
            occluded: A fault hides the pad (covered, glare, no frame): nothing is
                detected. The step's random numbers are drawn all the same, so a fault
                does not shift the draws of the steps after it.
        """
        origin_camera, R_camera_pad, _, views = self._views_from_pose(
            drone_position_world_m, R_world_body_true, pad_origin_world_m, R_world_pad
        )
        uniforms = rng.random(self._n_tags).tolist()
        normals = rng.standard_normal(self._n_normals).tolist()
        detected = [
            view is not None and draw < view[0] for view, draw in zip(views, uniforms, strict=True)
        ]
        if occluded or not any(detected):
            last = self._last_detection_s
            return empty_tag_block(MAX_AGE_S if last is None else time_s - last)
        self._last_detection_s = time_s

        # Inverse-variance combination over the detected tags (module docstring), and the
        # noisy pixel corners of the same tags.
        inv_var_lateral = inv_var_depth = inv_var_yaw = 0.0
        sum_u = sum_v = sum_noise_sq = 0.0
        n_corners = 0
        sigma_px = self.model.pixel_noise_px
        for k, view in enumerate(views):
            if not detected[k]:
                continue
            _, distance, corners = view
            d2 = distance * distance
            size_sq = self._sizes_sq_m2[k]
            inv_var_lateral += 1.0 / (self._lateral_scale[k] ** 2 * d2 + 1e-30)
            inv_var_depth += size_sq / (self._depth_scale[k] ** 2 * d2 * d2 + 1e-30)
            inv_var_yaw += size_sq / (self._yaw_scale[k] ** 2 * d2 + 1e-30)
            base = _CORNER_NOISE_START + 8 * k
            for j, (u, v) in enumerate(corners):
                noise_u = sigma_px * normals[base + 2 * j]
                noise_v = sigma_px * normals[base + 2 * j + 1]
                sum_u += u + noise_u
                sum_v += v + noise_v
                sum_noise_sq += noise_u * noise_u + noise_v * noise_v
            n_corners += 4
        lateral_sigma = 1.0 / math.sqrt(inv_var_lateral)
        depth_sigma = 1.0 / math.sqrt(inv_var_depth)
        yaw_error = normals[_YAW] / math.sqrt(inv_var_yaw)
        noisy_origin_camera = origin_camera + (
            lateral_sigma * normals[_LATERAL_X],
            lateral_sigma * normals[_LATERAL_Y],
            depth_sigma * normals[_DEPTH],
        )

        if self._calibration_error:
            x, y, z = noisy_origin_camera
            shift_u, shift_v = self._lateral_shift
            noisy_origin_camera = np.array((x + z * shift_u, y + z * shift_v,
                                            z * self._depth_ratio))

        # Onboard chain: camera-frame measurement through the ESTIMATED attitude.
        R_world_camera_est = R_world_body_estimated @ self._R_body_camera_onboard
        relative_position = (
            R_world_camera_est @ noisy_origin_camera
            + R_world_body_estimated @ self._mount_body_onboard_m
        )
        pad_x_camera = (
            math.cos(yaw_error) * R_camera_pad[:, 0] + math.sin(yaw_error) * R_camera_pad[:, 1]
        )
        pad_x_world = (R_world_camera_est[:2] @ pad_x_camera).tolist()
        yaw = math.atan2(pad_x_world[1], pad_x_world[0])

        dof_fraction = max(2 * n_corners - 6, 1) / (2 * n_corners)
        reprojection_error = math.sqrt(sum_noise_sq / n_corners * dof_fraction)
        return make_tag_block(
            detected,
            relative_position,
            yaw,
            (sum_u / n_corners, sum_v / n_corners),
            reprojection_error,
        )
