"""Calibrate the geometric tag model against the rendered OpenCV detector.

:func:`sample_views` flies the camera over the pad at heights 0.3-12 m, with offsets that
put the bundle anywhere in (and partly out of) the view, tilts and yaws, renders each view
with :class:`~uav_land_env.sensors.renderer.HomographyRenderer` and runs
:class:`~uav_land_env.sensors.detector.BundleDetector` on it. For every tag it records
what the geometric model looks at (corners inside the image, shortest apparent edge,
viewing angle) and whether the detector found it; for every view the bundle pose error.

:func:`fit_tag_model` fits, per tag: the logistic detectability in the shortest apparent
edge (50 % point and width, by maximum likelihood), the largest viewing angle at which the
detector still finds the tag, and the lateral, depth and yaw noise gains of the model
(robust median-based scale of the detector's errors over the model's scale, from views
where that tag is the largest one detected). :func:`write_tag_model` stores them in
``configs/perception/geometric_tag_model.yaml``, the geometric sensor's defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from uav_land_env.frames import euler_to_quat, quat_to_rotation_matrix, rotation_z, wrap_angle
from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.detector import BundleDetector, DetectorConfig
from uav_land_env.sensors.geometric_tags import GeometricTagModelConfig
from uav_land_env.sensors.renderer import HomographyRenderer
from uav_land_env.sensors.tag_bundle import TagBundleConfig
from uav_land_env.sensors.tag_model_file import FITTED_MODEL_FILE, fitted_tag_model

__all__ = ["FITTED_MODEL_FILE", "fit_tag_model", "fitted_tag_model", "sample_views",
           "write_tag_model"]

HEIGHT_BINS_M = (0.3, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 12.0)
ROOF_SIZE_M = (1.2, 0.8)
ROOF_HEIGHT_M = 0.45
PAD_TOP_M = ROOF_HEIGHT_M + 0.01


@dataclass
class ViewSamples:
    """Per view and per tag measurements (arrays with one row per view)."""

    height_m: np.ndarray  # camera height above the pad
    in_image: np.ndarray  # (n, 3) all corners inside with the margin
    edge_px: np.ndarray  # (n, 3) shortest apparent edge
    viewing_angle_rad: np.ndarray  # (n, 3)
    distance_m: np.ndarray  # (n, 3) camera to tag centre
    detected: np.ndarray  # (n, 3) found by the detector
    pose_found: np.ndarray  # (n,) PnP accepted
    lateral_error_m: np.ndarray  # (n,) camera-frame x/y error of the bundle origin (norm)
    depth_error_m: np.ndarray  # (n,) camera-frame z error
    yaw_error_rad: np.ndarray  # (n,)
    position_error_m: np.ndarray  # (n,) 3-D error of the bundle origin
    poses: list = field(default_factory=list)  # (drone position, R_world_body, rover yaw)


def _view_pose(rng: np.random.Generator, camera: CameraConfig, height_m: float,
               max_tilt_rad: float) -> tuple[np.ndarray, np.ndarray, float]:
    """A drone pose whose camera is ``height_m`` above the pad, the pad somewhere in view."""
    roll, pitch = rng.uniform(-max_tilt_rad, max_tilt_rad, 2)
    yaw = rng.uniform(-math.pi, math.pi)
    rover_yaw = rng.uniform(-math.pi, math.pi)
    R_world_body = quat_to_rotation_matrix(euler_to_quat(roll, pitch, yaw))
    # Where the camera axis meets the pad plane, offset so the pad lands anywhere in view
    # (up to 10 % beyond the frame edge, so partial views are sampled too).
    half_x = height_m * math.tan(camera.hfov_rad / 2)
    half_y = height_m * math.tan(camera.vfov_rad / 2)
    u, v = rng.uniform(-1.1, 1.1, 2)
    R_world_camera = R_world_body @ camera.R_body_camera
    offset_world = R_world_camera[:, 0] * u * half_x + R_world_camera[:, 1] * v * half_y
    camera_position = np.array([-offset_world[0], -offset_world[1], PAD_TOP_M + height_m])
    body_position = camera_position - R_world_body @ np.asarray(camera.mount_position_body_m)
    return body_position, R_world_body, rover_yaw


def sample_views(
    views_per_bin: int,
    seed: int = 0,
    camera: CameraConfig | None = None,
    bundle: TagBundleConfig | None = None,
    detector_config: DetectorConfig | None = None,
    max_tilt_rad: float = 0.35,
    margin_px: float = 4.0,
    progress: bool = False,
) -> ViewSamples:
    """Render and detect ``views_per_bin`` views in each height bin."""
    camera = camera or CameraConfig()
    bundle = bundle or TagBundleConfig()
    renderer = HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, ground_seed=seed)
    detector = BundleDetector(camera, bundle, detector_config or DetectorConfig())
    rng = np.random.default_rng(seed)
    corners_pad = bundle.tag_corners_pad_m()
    centres_pad = bundle.tag_centers_pad_m()
    rows: dict[str, list] = {k: [] for k in ViewSamples.__dataclass_fields__}
    bins = list(zip(HEIGHT_BINS_M[:-1], HEIGHT_BINS_M[1:], strict=True))
    iterator = [(lo, hi) for lo, hi in bins for _ in range(views_per_bin)]
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc="views")
    for lo, hi in iterator:
        height = rng.uniform(lo, hi)
        body, R_world_body, rover_yaw = _view_pose(rng, camera, height, max_tilt_rad)
        R_world_pad = rotation_z(rover_yaw)
        pad_origin = np.array([0.0, 0.0, PAD_TOP_M])
        cam_pos, R_world_camera = camera.camera_pose_world(body, R_world_body)
        image = renderer.render(cam_pos, R_world_camera, (0.0, 0.0), rover_yaw)
        detection = detector.detect(image)
        R_camera_pad = R_world_camera.T @ R_world_pad
        t_camera_pad = R_world_camera.T @ (pad_origin - cam_pos)
        # Geometry the analytic model uses, per tag.
        corners_cam = corners_pad.reshape(-1, 3) @ R_camera_pad.T + t_camera_pad
        uv, depth = camera.project_camera_points(corners_cam)
        uv = uv.reshape(bundle.n_tags, 4, 2)
        depth = depth.reshape(bundle.n_tags, 4)
        inside = (
            (depth > camera.near_clip_m)
            & (uv[..., 0] >= -0.5 + margin_px) & (uv[..., 0] <= camera.width_px - 0.5 - margin_px)
            & (uv[..., 1] >= -0.5 + margin_px) & (uv[..., 1] <= camera.height_px - 0.5 - margin_px)
        ).all(axis=1)
        edges = np.linalg.norm(uv - np.roll(uv, -1, axis=1), axis=2).min(axis=1)
        centres_cam = centres_pad @ R_camera_pad.T + t_camera_pad
        distances = np.linalg.norm(centres_cam, axis=1)
        normal = R_camera_pad[:, 2]
        cos_view = np.clip(-(centres_cam @ normal) / distances, -1.0, 1.0)
        detected = np.isin(np.array(bundle.tag_ids), np.array(detection.tag_ids, dtype=int))
        pose = detector.estimate_pose(detection, R_world_camera.T @ np.array([0.0, 0.0, 1.0]))
        rows["height_m"].append(height)
        rows["in_image"].append(inside)
        rows["edge_px"].append(edges)
        rows["viewing_angle_rad"].append(np.arccos(cos_view))
        rows["distance_m"].append(distances)
        rows["detected"].append(detected)
        rows["pose_found"].append(pose is not None)
        if pose is None:
            rows["lateral_error_m"].append(np.nan)
            rows["depth_error_m"].append(np.nan)
            rows["yaw_error_rad"].append(np.nan)
            rows["position_error_m"].append(np.nan)
        else:
            error = pose.t_camera_pad_m - t_camera_pad
            rows["lateral_error_m"].append(float(np.hypot(error[0], error[1])))
            rows["depth_error_m"].append(float(error[2]))
            x_est, x_true = pose.R_camera_pad[:, 0], R_camera_pad[:, 0]
            rows["yaw_error_rad"].append(float(wrap_angle(
                math.atan2(x_est[1], x_est[0]) - math.atan2(x_true[1], x_true[0]))))
            rows["position_error_m"].append(float(np.linalg.norm(error)))
        rows["poses"].append((body, R_world_body, rover_yaw))
    arrays = {k: (v if k == "poses" else np.array(v)) for k, v in rows.items()}
    return ViewSamples(**arrays)


def _fit_logistic(edge_px: np.ndarray, detected: np.ndarray) -> tuple[float, float]:
    """Maximum-likelihood ``(e50, width)`` of ``P(detected) = sigmoid((e - e50) / width)``."""

    def negative_log_likelihood(params: np.ndarray) -> float:
        e50, log_width = params
        z = (edge_px - e50) / math.exp(log_width)
        # log(sigmoid(z)) and log(1 - sigmoid(z)), computed stably.
        return float(np.sum(np.logaddexp(0.0, -z) * detected + np.logaddexp(0.0, z) * ~detected))

    from scipy.optimize import minimize  # SciPy's optimiser costs 0.5 s to import

    start = np.array([float(np.median(edge_px)), 0.0])
    result = minimize(negative_log_likelihood, start, method="Nelder-Mead",
                      options={"xatol": 1e-3, "fatol": 1e-6, "maxiter": 2000})
    e50, log_width = result.x
    return float(e50), float(math.exp(log_width))


def fit_tag_model(
    samples: ViewSamples,
    camera: CameraConfig | None = None,
    bundle: TagBundleConfig | None = None,
    prior: GeometricTagModelConfig | None = None,
) -> tuple[GeometricTagModelConfig, dict]:
    """Fit the per-tag detectability and noise gains; return the model and fit statistics."""
    camera = camera or CameraConfig()
    bundle = bundle or TagBundleConfig()
    prior = prior or GeometricTagModelConfig()
    n_tags = bundle.n_tags
    min_edge, softness, max_angle = [], [], []
    k_lat, k_depth, k_yaw = [], [], []
    stats: dict = {"tags": {}}
    sigma_over_f = prior.pixel_noise_px / camera.fx_px
    # The tag the PnP relies on: the largest apparent one detected.
    edges_detected = np.where(samples.detected, samples.edge_px, -1.0)
    dominant = np.argmax(edges_detected, axis=1)
    for k in range(n_tags):
        usable = samples.in_image[:, k] & (samples.viewing_angle_rad[:, k] < 1.3)
        edge, found = samples.edge_px[usable, k], samples.detected[usable, k]
        if found.any() and (~found).any():
            e50, width = _fit_logistic(edge, found)
        else:  # never or always found: keep the prior
            e50, width = prior.min_edge_px[k], prior.edge_softness_px[k]
        min_edge.append(round(max(e50, 0.0), 3))
        softness.append(round(min(max(width, 0.05), 20.0), 3))
        # Largest viewing angle with reliable detection (edge well above threshold).
        large = usable & (samples.edge_px[:, k] > e50 + 3 * width)
        angles = samples.viewing_angle_rad[large, k]
        found_large = samples.detected[large, k]
        angle_limit = float(np.max(angles[found_large])) if found_large.any() else 1.1
        max_angle.append(round(min(angle_limit, math.pi / 2 - 0.01), 4))
        # Noise gains over the model's scale, from views where this tag dominates.
        rows = samples.pose_found & samples.detected[:, k] & (dominant == k)
        d = samples.distance_m[rows, k]
        size = bundle.tag_sizes_m[k]
        if rows.sum() >= 10:
            # Robust scale estimates: a handful of far, oblique views would dominate an RMS.
            # Median of a 2-D Gaussian error norm is 1.1774 sigma; of |1-D error|, 0.6745.
            lateral = samples.lateral_error_m[rows] / (d * sigma_over_f)
            depth = samples.depth_error_m[rows] / (d * d * sigma_over_f / size)
            yaw = samples.yaw_error_rad[rows] / (d * sigma_over_f / size)
            k_lat.append(round(float(np.median(lateral) / 1.1774), 4))
            k_depth.append(round(float(np.median(np.abs(depth)) / 0.6745), 4))
            k_yaw.append(round(float(np.median(np.abs(yaw)) / 0.6745), 4))
        else:
            k_lat.append(prior.lateral_noise_gain[k])
            k_depth.append(prior.depth_noise_gain[k])
            k_yaw.append(prior.yaw_noise_gain[k])
        stats["tags"][int(bundle.tag_ids[k])] = {
            "views_in_image": int(usable.sum()),
            "detections": int(found.sum()),
            "noise_views": int(rows.sum()),
        }
    model = GeometricTagModelConfig(
        detection_margin_px=prior.detection_margin_px,
        min_edge_px=tuple(min_edge),
        edge_softness_px=tuple(softness),
        max_viewing_angle_rad=tuple(max_angle),
        pixel_noise_px=prior.pixel_noise_px,
        lateral_noise_gain=tuple(k_lat),
        depth_noise_gain=tuple(k_depth),
        yaw_noise_gain=tuple(k_yaw),
    )
    stats["views"] = int(samples.height_m.size)
    return model, stats


def write_tag_model(model: GeometricTagModelConfig, path: Path, header: str) -> None:
    """Store a fitted model as YAML (the geometric sensor's defaults)."""
    data = {name: (list(value) if isinstance(value, tuple) else value)
            for name, value in model.__dict__.items()}
    text = "".join(f"# {line}\n" for line in header.splitlines()) + yaml.safe_dump(
        data, sort_keys=False)
    Path(path).write_text(text)
