"""The onboard camera as the environment uses it: render, degrade, detect.

One :class:`CameraSensor` per environment. Per step it renders the downward camera's image
through the TRUE drone pose (the fast homography renderer, or PyBullet's TinyRenderer as
the reference path), applies the configured lens and sensor effects (distortion, exposure,
noise, motion blur, drawn from the env's generator), and runs the real AprilTag detector
and PnP, rotating the result into the world with the autopilot's ESTIMATED attitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uav_land_env.sensors.camera_effects import (
    Exposure,
    apply_effects,
    distortion_margin_px,
    draw_exposure,
)
from uav_land_env.sensors.detector import BundleDetector, DetectorConfig
from uav_land_env.sensors.renderer import HomographyRenderer, PyBulletCameraRenderer
from uav_land_env.sensors.tag_block import MAX_AGE_S, empty_tag_block
from uav_land_env.validation import check_choice, check_int_range

if TYPE_CHECKING:
    from uav_land_env.config import EnvConfig
    from uav_land_env.sensors.camera import CameraConfig

RENDERERS = ("homography", "pybullet")


@dataclass(frozen=True)
class PerceptionConfig:
    """How camera images are made.

    Attributes:
        renderer: ``"homography"`` (exact planar scene through OpenCV warps, a few ms) or
            ``"pybullet"`` (PyBullet's TinyRenderer of the physics scene, the reference
            path, about 70 ms per frame).
        ground_texture_seed: seed of the procedural ground texture (fixed per env, so the
            texture is built once).
        image_channels: 1 (grey, default) or 3 (RGB) for ``obs_mode="rgb"``.
    """

    renderer: str = "homography"
    ground_texture_seed: int = 0
    image_channels: int = 1

    def __post_init__(self) -> None:
        check_choice("perception.renderer", self.renderer, RENDERERS)
        check_int_range("perception.ground_texture_seed", self.ground_texture_seed, 0, 2**31)
        check_choice("perception.image_channels", self.image_channels, (1, 3))


class CameraSensor:
    """Renders camera frames and turns them into the tag observation block."""

    def __init__(
        self, config: EnvConfig, physics_client_id: int, calibration: CameraConfig | None = None
    ) -> None:
        """``config.camera`` is the true camera the image is rendered through;
        ``calibration`` (default: the same) is the one the detector's PnP believes in, as
        with a domain-randomised camera and its nominal calibration."""
        self.config = config
        camera, perception = config.camera, config.perception
        rgb = perception.image_channels == 3
        if perception.renderer == "homography":
            self._renderer = HomographyRenderer(
                camera, config.bundle, config.rover.roof_size_m, config.rover.roof_height_m,
                perception.ground_texture_seed, rgb=rgb,
            )
        else:
            self._renderer = PyBulletCameraRenderer(camera, physics_client_id, rgb=rgb)
        effects = config.camera_effects
        detector_config = config.detector
        if effects.has_distortion and detector_config.radial_distortion is None:
            # The detector must undistort with the lens the renderer applied.
            detector_config = DetectorConfig(
                **{**detector_config.__dict__, "radial_distortion": (effects.k1, effects.k2)}
            )
        self._detector = BundleDetector(calibration or camera, config.bundle, detector_config)
        self._margin_px = distortion_margin_px(effects, camera)
        self._exposure = Exposure()
        self.shape = (camera.height_px, camera.width_px, perception.image_channels)
        self.last_image: np.ndarray | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """New episode: draw the exposure, forget the last detection."""
        self._exposure = draw_exposure(self.config.camera_effects, rng)
        self._detector.reset()
        self.last_image = None

    def capture(
        self,
        rng: np.random.Generator,
        drone_position_m: np.ndarray,
        R_world_body: np.ndarray,
        drone_velocity_mps: np.ndarray,
        body_rates_radps: np.ndarray,
        rover_xy_m: tuple[float, float],
        rover_yaw_rad: float,
        rover_velocity_mps: tuple[float, float],
        landing_height_m: float,
    ) -> np.ndarray:
        """One camera frame from the true pose, uint8 ``(H, W, C)``."""
        camera = self.config.camera
        position, R_world_camera = camera.camera_pose_world(drone_position_m, R_world_body)
        if isinstance(self._renderer, HomographyRenderer):
            image = self._renderer.render(position, R_world_camera, rover_xy_m, rover_yaw_rad,
                                          margin_px=self._margin_px)
        else:
            image = self._renderer.render(position, R_world_camera)
        effects = self.config.camera_effects
        if not effects.is_identity:
            # Blur comes from motion relative to the pad the camera looks at.
            relative_velocity = np.asarray(drone_velocity_mps, dtype=float) - (
                rover_velocity_mps[0], rover_velocity_mps[1], 0.0
            )
            image = apply_effects(
                image, rng, effects, camera, exposure=self._exposure,
                camera_velocity_camera_mps=R_world_camera.T @ relative_velocity,
                camera_angular_velocity_camera_radps=camera.R_body_camera.T
                @ np.asarray(body_rates_radps, dtype=float),
                scene_depth_m=max(float(position[2]) - landing_height_m, 0.05),
            )
        if image.ndim == 2:
            image = image[:, :, None]
        self.last_image = image
        return image

    def measure(
        self, time_s: float, image: np.ndarray, drone_position_m: np.ndarray,
        R_world_body_estimated: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """The tag block of one frame (detector + PnP through the estimated attitude)."""
        frame = image[:, :, 0] if image.shape[2] == 1 else image
        return self._detector.measure(time_s, frame, drone_position_m, R_world_body_estimated)

    def no_detection(self, time_s: float) -> dict[str, np.ndarray]:
        """The tag block of a step without a usable frame (a dropped frame): no detection,
        and the age of the last one."""
        last = self._detector.last_detection_time_s
        return empty_tag_block(MAX_AGE_S if last is None else time_s - last)
