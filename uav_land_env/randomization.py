"""Domain randomisation: per-episode draws of the vehicle, camera, sensors and rover.

With ``randomization.enabled`` the environment draws, at every ``reset``, one value of
each quantity below from the episode's randomisation generator (a child of the env's
``np_random``, so switching randomisation on does not shift any other random draw) and
flies the episode in the per-episode :class:`~uav_land_env.config.EnvConfig` that
:func:`episode_config` derives with ``dataclasses.replace``. Every draw is uniform in
``nominal * (1 +- fraction)`` or ``nominal +- offset``; all draws happen whatever the
ranges are, so one seed gives one set of values. The values are reported in
``info["randomization"]`` on reset.

What stays nominal, on purpose:

* ``env.unwrapped.config`` is the public calibration a controller may read (camera
  intrinsics and mount, airframe, limits); the draws are the truth it does not know.
* The autopilot is built from the nominal airframe (its mass, inertia and motor limits
  are what a PX4 parameter file holds); its velocity and rate integrators absorb the
  difference, as on a real vehicle.
* The onboard tag chain (PnP and mount) uses the nominal camera while the camera sees
  through the drawn one, which gives the position and yaw errors of a real calibration
  error (see :class:`~uav_land_env.sensors.geometric_tags.GeometricTagSensor`).

Nothing in PyBullet is rebuilt: mass and inertia go to the drone body through
``changeDynamics``; motors, drag, sensors and the rover are Python objects.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uav_land_env.sim.trajectories import MAX_ROVER_SPEED_MPS
from uav_land_env.validation import check_range

if TYPE_CHECKING:  # config imports this module's config class
    from uav_land_env.config import EnvConfig
    from uav_land_env.sensors.camera import CameraConfig
    from uav_land_env.sensors.geometric_tags import GeometricTagModelConfig
    from uav_land_env.sensors.navigation import SensorsConfig
    from uav_land_env.sim.airframe import AirframeConfig
    from uav_land_env.sim.rover import RoverConfig

# Name and upper bound of every range, in the order of the draws (do not reorder: a seed
# would give other values).
_RANGES: tuple[tuple[str, float], ...] = (
    ("mass_fraction", 0.3),
    ("inertia_fraction", 0.5),
    ("max_thrust_fraction", 0.3),
    ("motor_time_constant_fraction", 1.0),
    ("drag_fraction", 1.0),
    ("camera_focal_length_fraction", 0.2),
    ("camera_principal_point_px", 50.0),
    ("camera_mount_rotation_rad", 0.1),
    ("sensor_noise_fraction", 1.0),
    ("rover_speed_mps", 4.0),
    ("rover_trajectory_fraction", 0.5),
)

# One uniform draw in [-1, 1] per drawn value; slices into that vector by name.
_DRAWS = {
    "mass": 0, "inertia": 1, "max_thrust": 2, "motor_time_constant": 3, "drag": 4,
    "focal_length": 5, "principal_point": slice(6, 8), "mount_rotation": slice(8, 11),
    "gps_noise": 11, "wheel_odometry_noise": 12, "imu_noise": 13,
    "drone_odometry_noise": 14, "tag_noise": 15, "rover_speed": 16, "rover_trajectory": 17,
}  # fmt: skip
_N_DRAWS = 18
_MIN_THRUST_TO_WEIGHT = 1.2  # as AirframeConfig demands


@dataclass(frozen=True)
class RandomizationConfig:
    """Ranges of the per-episode draws (default: disabled, every range zero).

    ``*_fraction`` fields are relative half-widths: a value is drawn uniformly in
    ``nominal * [1 - fraction, 1 + fraction]``; the others are absolute half-widths.

    Attributes:
        enabled: draw at every reset; when false the ranges are ignored and episodes are
            exactly those of the nominal configuration.
        mass_fraction: take-off mass, in ``[0, 0.3]``.
        inertia_fraction: the three moments of inertia (one factor), in ``[0, 0.5]``.
        max_thrust_fraction: motor constant (thrust at full command), in ``[0, 0.3]``.
        motor_time_constant_fraction: motor lag, in ``[0, 1]``.
        drag_fraction: linear and quadratic drag coefficients (one factor), in ``[0, 1]``.
        camera_focal_length_fraction: true focal length (the field of view follows), in
            ``[0, 0.2]``.
        camera_principal_point_px: true principal point offset, per image axis, in
            ``[0, 50]`` px.
        camera_mount_rotation_rad: true mount roll, pitch and yaw, each, in ``[0, 0.1]``.
        sensor_noise_fraction: noise levels, one factor per sensor (GPS noise and bias,
            wheel odometry, rover IMU noise and bias, drone odometry noise and drift, the
            geometric tag model's pixel noise), in ``[0, 1]``.
        rover_speed_mps: offset added to the rover's cruise speed (the result is clipped
            to ``[0, 12]``), in ``[0, 4]``.
        rover_trajectory_fraction: trajectory shape (circle radius, figure-8 width, lane
            width and lengths, stop-and-go times, waypoint area; one factor), in
            ``[0, 0.5]``.
    """

    enabled: bool = False
    mass_fraction: float = 0.0
    inertia_fraction: float = 0.0
    max_thrust_fraction: float = 0.0
    motor_time_constant_fraction: float = 0.0
    drag_fraction: float = 0.0
    camera_focal_length_fraction: float = 0.0
    camera_principal_point_px: float = 0.0
    camera_mount_rotation_rad: float = 0.0
    sensor_noise_fraction: float = 0.0
    rover_speed_mps: float = 0.0
    rover_trajectory_fraction: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise TypeError(f"randomization.enabled must be true or false, got {self.enabled!r}")
        for name, high in _RANGES:
            check_range(f"randomization.{name}", getattr(self, name), 0.0, high)

    @property
    def randomizes_camera(self) -> bool:
        """Whether the true camera differs from the nominal one in some episodes."""
        return self.enabled and (self.camera_focal_length_fraction > 0.0
                                 or self.camera_principal_point_px > 0.0
                                 or self.camera_mount_rotation_rad > 0.0)


def check_randomization_fits(randomization: RandomizationConfig, config: EnvConfig) -> None:
    """Raise if some drawable episode would be invalid: an airframe that could not lift
    off (T/W < 1.2), or a drawn value outside its field's range (a 190 m circle scaled by
    1.2, say), which would otherwise fail only at the reset that draws it."""
    if not randomization.enabled:
        return
    airframe = config.airframe
    heaviest_n = airframe.hover_thrust_n * (1.0 + randomization.mass_fraction)
    weakest_n = 4.0 * airframe.max_thrust_per_motor_n * (1.0 - randomization.max_thrust_fraction)
    if weakest_n < _MIN_THRUST_TO_WEIGHT * heaviest_n:
        raise ValueError(
            "randomization.mass_fraction and randomization.max_thrust_fraction allow an "
            f"airframe with a thrust-to-weight ratio of {weakest_n / heaviest_n:.2f} "
            f"(< {_MIN_THRUST_TO_WEIGHT}); narrow one of the ranges"
        )
    # Every drawn field is monotonic in its one draw and every range an interval, so the
    # draws at both ends of [-1, 1] bound every episode.
    for end in (-1.0, 1.0):
        values = _values(randomization, np.full(_N_DRAWS, end))
        for section, scaled, ranges in _SECTIONS:
            try:
                scaled(config, values)
            except (ValueError, TypeError) as error:
                message = str(error)
                if not message.startswith(f"{section}."):
                    message = f"{section}.{message}"
                names = ", ".join(f"randomization.{name}" for name in ranges)
                side = "low" if end < 0 else "high"
                raise ValueError(
                    f"at the {side} end of their ranges, {names} draw an invalid {section}: "
                    f"{message}; narrow the ranges or move the nominal value inward"
                ) from error
        _check_drawn_lens(randomization, config, values, end)


def _check_drawn_lens(randomization: RandomizationConfig, config: EnvConfig,
                      values: dict[str, float], end: float) -> None:
    """The lens must not fold the image of a drawn camera either (a shorter focal length
    widens the view out to where the distortion turns back)."""
    # Imported here: uav_land_env.config imports this module.
    from uav_land_env.config import check_distortion

    try:
        check_distortion(config.camera_effects, _scaled_camera(config, values))
    except ValueError as error:
        side = "low" if end < 0 else "high"
        raise ValueError(
            f"at the {side} end of its range, randomization.camera_focal_length_fraction = "
            f"{randomization.camera_focal_length_fraction:g} draws a camera whose image the "
            f"lens folds: {error}; narrow the range or weaken the distortion"
        ) from error


def draw_randomization(
    randomization: RandomizationConfig, rng: np.random.Generator
) -> dict[str, float]:
    """One episode's values: scale factors (``*_scale``) and offsets, named with units."""
    return _values(randomization, rng.uniform(-1.0, 1.0, size=_N_DRAWS))


def _values(randomization: RandomizationConfig, u: np.ndarray) -> dict[str, float]:
    """The named values for the uniform draws ``u`` (each in ``[-1, 1]``)."""
    r = randomization
    noise = r.sensor_noise_fraction
    du, dv = (r.camera_principal_point_px * u[_DRAWS["principal_point"]]).tolist()
    roll, pitch, yaw = (r.camera_mount_rotation_rad * u[_DRAWS["mount_rotation"]]).tolist()

    def scale(fraction: float, key: str) -> float:
        return 1.0 + fraction * float(u[_DRAWS[key]])

    return {
        "mass_scale": scale(r.mass_fraction, "mass"),
        "inertia_scale": scale(r.inertia_fraction, "inertia"),
        "max_thrust_scale": scale(r.max_thrust_fraction, "max_thrust"),
        "motor_time_constant_scale": scale(r.motor_time_constant_fraction, "motor_time_constant"),
        "drag_scale": scale(r.drag_fraction, "drag"),
        "camera_focal_length_scale": scale(r.camera_focal_length_fraction, "focal_length"),
        "camera_principal_point_du_px": du,
        "camera_principal_point_dv_px": dv,
        "camera_mount_roll_rad": roll,
        "camera_mount_pitch_rad": pitch,
        "camera_mount_yaw_rad": yaw,
        "gps_noise_scale": scale(noise, "gps_noise"),
        "wheel_odometry_noise_scale": scale(noise, "wheel_odometry_noise"),
        "imu_noise_scale": scale(noise, "imu_noise"),
        "drone_odometry_noise_scale": scale(noise, "drone_odometry_noise"),
        "tag_noise_scale": scale(noise, "tag_noise"),
        "rover_speed_offset_mps": r.rover_speed_mps * float(u[_DRAWS["rover_speed"]]),
        "rover_trajectory_scale": scale(r.rover_trajectory_fraction, "rover_trajectory"),
    }


def episode_config(config: EnvConfig, values: dict[str, float]) -> EnvConfig:
    """The nominal ``config`` with one episode's drawn ``values`` (from
    :func:`draw_randomization`) applied; every section validates itself again.

    The copy is one draw, not a distribution: its ``randomization`` is disabled. Were it
    not, rebuilding it would check the drawn values against the ranges once more, scaling
    them a second time (a GPS bias of 34.2 m drawn to 44 m, then checked as 58 m), and
    refuse at reset a draw that :func:`check_randomization_fits` allowed for the nominal
    configuration. Every draw lies between the ends that check covers.
    """
    return dataclasses.replace(
        config,
        airframe=_scaled_airframe(config, values),
        camera=_scaled_camera(config, values),
        sensors=_scaled_sensors(config, values),
        tag_model=_scaled_tag_model(config, values),
        rover=_scaled_rover(config, values),
        randomization=dataclasses.replace(config.randomization, enabled=False),
    )


def _scaled_airframe(config: EnvConfig, values: dict[str, float]) -> AirframeConfig:
    a = config.airframe
    drag = values["drag_scale"]
    return dataclasses.replace(
        a,
        mass_kg=a.mass_kg * values["mass_scale"],
        inertia_kgm2=tuple(i * values["inertia_scale"] for i in a.inertia_kgm2),
        max_thrust_per_motor_n=a.max_thrust_per_motor_n * values["max_thrust_scale"],
        motor_time_constant_s=a.motor_time_constant_s * values["motor_time_constant_scale"],
        drag_linear_ns_per_m=tuple(d * drag for d in a.drag_linear_ns_per_m),
        drag_quadratic_ns2_per_m2=tuple(d * drag for d in a.drag_quadratic_ns2_per_m2),
    )


def _scaled_camera(config: EnvConfig, values: dict[str, float]) -> CameraConfig:
    c = config.camera
    # A longer focal length narrows the field of view: tan(hfov / 2) = (W / 2) / f.
    hfov_rad = 2.0 * math.atan(math.tan(c.hfov_rad / 2.0) / values["camera_focal_length_scale"])
    return dataclasses.replace(
        c,
        hfov_rad=hfov_rad,
        principal_point_offset_px=(
            c.principal_point_offset_px[0] + values["camera_principal_point_du_px"],
            c.principal_point_offset_px[1] + values["camera_principal_point_dv_px"],
        ),
        mount_rotation_rad=(
            c.mount_rotation_rad[0] + values["camera_mount_roll_rad"],
            c.mount_rotation_rad[1] + values["camera_mount_pitch_rad"],
            c.mount_rotation_rad[2] + values["camera_mount_yaw_rad"],
        ),
    )


def _scaled_tag_model(config: EnvConfig, values: dict[str, float]) -> GeometricTagModelConfig:
    return dataclasses.replace(
        config.tag_model, pixel_noise_px=config.tag_model.pixel_noise_px * values["tag_noise_scale"]
    )


def _scaled_sensors(config: EnvConfig, values: dict[str, float]) -> SensorsConfig:
    replace = dataclasses.replace
    s = config.sensors
    gps, odom, imu = (values["gps_noise_scale"], values["wheel_odometry_noise_scale"],
                      values["imu_noise_scale"])
    drone = values["drone_odometry_noise_scale"]
    d = s.drone_odometry
    return replace(
        s,
        gps=replace(s.gps, noise_m=s.gps.noise_m * gps, bias_m=s.gps.bias_m * gps),
        wheel_odometry=replace(s.wheel_odometry, noise_mps=s.wheel_odometry.noise_mps * odom),
        imu=replace(s.imu, noise_radps=s.imu.noise_radps * imu,
                    bias_radps=s.imu.bias_radps * imu),
        drone_odometry=replace(
            d,
            position_noise_m=d.position_noise_m * drone,
            velocity_noise_mps=d.velocity_noise_mps * drone,
            attitude_noise_rad=d.attitude_noise_rad * drone,
            angular_velocity_noise_radps=d.angular_velocity_noise_radps * drone,
            position_drift_m=d.position_drift_m * drone,
            vertical_drift_m=d.vertical_drift_m * drone,
        ),
    )


def _scaled_rover(config: EnvConfig, values: dict[str, float]) -> RoverConfig:
    r = config.rover
    k = values["rover_trajectory_scale"]
    speed = min(MAX_ROVER_SPEED_MPS, max(0.0, r.speed_mps + values["rover_speed_offset_mps"]))
    return dataclasses.replace(
        r,
        speed_mps=speed,
        circle_radius_m=r.circle_radius_m * k,
        figure8_half_width_m=r.figure8_half_width_m * k,
        lane_width_m=r.lane_width_m * k,
        # One factor for both keeps the period at least twice the change length.
        lane_change_length_m=r.lane_change_length_m * k,
        lane_change_period_m=r.lane_change_period_m * k,
        stop_and_go_drive_s=r.stop_and_go_drive_s * k,
        stop_and_go_stop_s=r.stop_and_go_stop_s * k,
        waypoint_area_m=r.waypoint_area_m * k,
    )


# Section, its derivation and the ranges that drive it, for check_randomization_fits.
_SECTIONS = (
    ("airframe", _scaled_airframe, ("mass_fraction", "inertia_fraction", "max_thrust_fraction",
                                    "motor_time_constant_fraction", "drag_fraction")),
    ("camera", _scaled_camera, ("camera_focal_length_fraction", "camera_principal_point_px",
                                "camera_mount_rotation_rad")),
    ("sensors", _scaled_sensors, ("sensor_noise_fraction",)),
    ("tag_model", _scaled_tag_model, ("sensor_noise_fraction",)),
    ("rover", _scaled_rover, ("rover_trajectory_fraction",)),
)
