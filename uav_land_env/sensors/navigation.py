"""Navigation sensors: the drone's odometry and the rover's GPS, wheel odometry and IMU.

Every measurement carries its age. A sensor samples on its own clock (``rate_hz``); the
observation holds the newest sample, how old it is, and a ``new`` flag that is 1 only on
the first observation after the sample was taken. A sensor that has never produced a
sample (or is in a dropout) is marked by its growing age and ``new = 0``: a missing
measurement is never repeated as if it were fresh.

Noise is white Gaussian plus, where real sensors have one, a slowly wandering bias
modelled as a first-order Gauss-Markov process with a steady-state standard deviation and
a correlation time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uav_land_env.validation import check_range

#: Age reported for a measurement that has never been received.
MAX_AGE_S = 60.0
#: Correlation times of the wandering errors: 10 ms (white, in effect) to about 12 days.
_TIME_CONSTANT_RANGE_S = (0.01, 1.0e6)


def _gauss_markov_step(
    state: np.ndarray, sigma: float, tau_s: float, dt_s: float, rng: np.random.Generator
) -> np.ndarray:
    """Advance a first-order Gauss-Markov process with steady-state std ``sigma``."""
    if sigma <= 0.0:
        return state * 0.0
    phi = math.exp(-dt_s / tau_s)
    return phi * state + sigma * math.sqrt(1.0 - phi * phi) * rng.standard_normal(state.shape)


@dataclass(frozen=True)
class DroneOdometryConfig:
    """Error model of the autopilot's state estimate (what PX4's EKF2 would publish).

    Attributes:
        position_noise_m: white noise on the published position.
        velocity_noise_mps: white noise on the published velocity.
        attitude_noise_rad: white noise on the published attitude (small rotation).
        angular_velocity_noise_radps: white noise on the published body rates.
        position_drift_m: steady-state std of the slowly wandering position error, which
            the autopilot itself also flies on (GPS-grade navigation drift).
        vertical_drift_m: same, vertical axis.
        drift_time_constant_s: correlation time of the drift.
    """

    position_noise_m: float = 0.02
    velocity_noise_mps: float = 0.03
    attitude_noise_rad: float = 0.005
    angular_velocity_noise_radps: float = 0.01
    position_drift_m: float = 0.3
    vertical_drift_m: float = 0.1
    drift_time_constant_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("position_noise_m", "velocity_noise_mps", "attitude_noise_rad",
                     "angular_velocity_noise_radps", "position_drift_m", "vertical_drift_m"):
            check_range(f"sensors.drone_odometry.{name}", getattr(self, name), 0.0, 10.0)
        check_range("sensors.drone_odometry.drift_time_constant_s", self.drift_time_constant_s,
                    *_TIME_CONSTANT_RANGE_S)


@dataclass(frozen=True)
class GpsConfig:
    """Rover GPS relayed to the drone: ENU position at ``rate_hz``.

    Attributes:
        rate_hz: fix rate.
        noise_m: per-axis white noise (the reference Gazebo GPS gave about 1.2 m).
        bias_m: steady-state std of a wandering bias (0 disables the bias walk).
        bias_time_constant_s: correlation time of the bias.
    """

    rate_hz: float = 10.0
    noise_m: float = 1.2
    bias_m: float = 0.0
    bias_time_constant_s: float = 120.0

    def __post_init__(self) -> None:
        check_range("sensors.gps.rate_hz", self.rate_hz, 0.1, 1000.0)
        check_range("sensors.gps.noise_m", self.noise_m, 0.0, 50.0)
        check_range("sensors.gps.bias_m", self.bias_m, 0.0, 50.0)
        check_range("sensors.gps.bias_time_constant_s", self.bias_time_constant_s,
                    *_TIME_CONSTANT_RANGE_S)


@dataclass(frozen=True)
class WheelOdometryConfig:
    """Rover wheel odometry: body velocity (forward, left) at ``rate_hz``.

    Attributes:
        rate_hz: measurement rate.
        noise_mps: per-axis white noise on the measured velocity.
    """

    rate_hz: float = 20.0
    noise_mps: float = 0.3

    def __post_init__(self) -> None:
        check_range("sensors.wheel_odometry.rate_hz", self.rate_hz, 0.1, 1000.0)
        check_range("sensors.wheel_odometry.noise_mps", self.noise_mps, 0.0, 10.0)


@dataclass(frozen=True)
class ImuConfig:
    """Rover IMU yaw rate at ``rate_hz`` with white noise and a wandering bias.

    Attributes:
        rate_hz: measurement rate.
        noise_radps: white noise on the measured yaw rate.
        bias_radps: steady-state std of the wandering bias (0 disables it).
        bias_time_constant_s: correlation time of the bias.
    """

    rate_hz: float = 20.0
    noise_radps: float = 0.02
    bias_radps: float = 0.005
    bias_time_constant_s: float = 300.0

    def __post_init__(self) -> None:
        check_range("sensors.imu.rate_hz", self.rate_hz, 0.1, 1000.0)
        check_range("sensors.imu.noise_radps", self.noise_radps, 0.0, 5.0)
        check_range("sensors.imu.bias_radps", self.bias_radps, 0.0, 5.0)
        check_range("sensors.imu.bias_time_constant_s", self.bias_time_constant_s,
                    *_TIME_CONSTANT_RANGE_S)


@dataclass(frozen=True)
class SensorsConfig:
    """All navigation sensors."""

    drone_odometry: DroneOdometryConfig = field(default_factory=DroneOdometryConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    wheel_odometry: WheelOdometryConfig = field(default_factory=WheelOdometryConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)


class SampleClock:
    """Decides when a periodic sensor takes its next sample and how old the last one is."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz
        self.reset(0.0)

    def reset(self, time_s: float) -> None:
        self.next_sample_s = time_s
        self.last_sample_s = -math.inf
        self.delivered = True

    def due(self, time_s: float) -> bool:
        # A small tolerance absorbs float error in the accumulated simulation time.
        return time_s + 1e-9 >= self.next_sample_s

    def mark_sampled(self, time_s: float) -> None:
        self.last_sample_s = time_s
        periods = math.floor((time_s + 1e-9 - self.next_sample_s) / self.period_s) + 1
        self.next_sample_s += periods * self.period_s
        self.delivered = False

    def age_s(self, time_s: float) -> float:
        return min(MAX_AGE_S, time_s - self.last_sample_s)

    def take_new_flag(self) -> float:
        """1.0 the first time a sample is reported, then 0.0."""
        if self.delivered:
            return 0.0
        self.delivered = True
        return 1.0


class DroneOdometry:
    """Truth + drift + white noise, as the autopilot's estimator publishes it."""

    def __init__(self, config: DroneOdometryConfig) -> None:
        self.config = config
        self.drift_enu_m = np.zeros(3)

    def reset(self, rng: np.random.Generator) -> None:
        c = self.config
        sigma = np.array([c.position_drift_m, c.position_drift_m, c.vertical_drift_m])
        self.drift_enu_m = sigma * rng.standard_normal(3)

    def advance(self, dt_s: float, rng: np.random.Generator) -> None:
        """Let the drift wander over one control step."""
        c = self.config
        phi = math.exp(-dt_s / c.drift_time_constant_s)
        sigma = np.array([c.position_drift_m, c.position_drift_m, c.vertical_drift_m])
        self.drift_enu_m = phi * self.drift_enu_m + sigma * math.sqrt(
            1.0 - phi * phi
        ) * rng.standard_normal(3)

    def measure(
        self,
        rng: np.random.Generator,
        position_m: np.ndarray,
        velocity_mps: np.ndarray,
        rotation_world_body: np.ndarray,
        angular_velocity_body_radps: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (position, velocity, R_world_body, body rates) as published."""
        c = self.config
        noise = rng.standard_normal(12)
        position = position_m + self.drift_enu_m + c.position_noise_m * noise[0:3]
        velocity = velocity_mps + c.velocity_noise_mps * noise[3:6]
        rates = angular_velocity_body_radps + c.angular_velocity_noise_radps * noise[9:12]
        rotation = rotation_world_body @ _small_rotation(c.attitude_noise_rad * noise[6:9])
        return position, velocity, rotation, rates


def _small_rotation(rotation_vector: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    angle = float(np.linalg.norm(rotation_vector))
    if angle < 1e-12:
        return np.eye(3)
    kx, ky, kz = rotation_vector / angle
    k = np.array([[0.0, -kz, ky], [kz, 0.0, -kx], [-ky, kx, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


class RoverSensors:
    """The rover's GPS, wheel odometry and IMU, each on its own clock."""

    def __init__(self, config: SensorsConfig) -> None:
        self.config = config
        self.gps_clock = SampleClock(config.gps.rate_hz)
        self.odom_clock = SampleClock(config.wheel_odometry.rate_hz)
        self.imu_clock = SampleClock(config.imu.rate_hz)
        self.gps_position_m = np.zeros(2)
        self.odom_velocity_mps = np.zeros(2)
        self.imu_yaw_rate_radps = np.zeros(1)
        self.gps_bias_m = np.zeros(2)
        self.imu_bias_radps = np.zeros(1)
        # Faults, set by the environment each step: sensors that deliver nothing
        # ("gps", "wheel_odometry", "imu") and a GPS bias jump added to every fix.
        self.dropouts: set[str] = set()
        self.gps_fault_offset_m: tuple[float, float] | None = None

    def reset(self, rng: np.random.Generator, time_s: float) -> None:
        """Forget every sample and draw fresh biases."""
        c = self.config
        for clock in (self.gps_clock, self.odom_clock, self.imu_clock):
            clock.reset(time_s)
        self.gps_position_m = np.zeros(2)
        self.odom_velocity_mps = np.zeros(2)
        self.imu_yaw_rate_radps = np.zeros(1)
        self.gps_bias_m = c.gps.bias_m * rng.standard_normal(2)
        self.imu_bias_radps = c.imu.bias_radps * rng.standard_normal(1)
        self.dropouts = set()
        self.gps_fault_offset_m = None

    def sample(
        self,
        time_s: float,
        dt_s: float,
        rng: np.random.Generator,
        rover_xy_m: tuple[float, float],
        rover_body_velocity_mps: tuple[float, float],
        rover_yaw_rate_radps: float,
    ) -> None:
        """Take the samples that are due at ``time_s`` (called once per control step)."""
        c = self.config
        # Biases wander every step, whether or not a sample is taken.
        self.gps_bias_m = _gauss_markov_step(
            self.gps_bias_m, c.gps.bias_m, c.gps.bias_time_constant_s, dt_s, rng
        )
        self.imu_bias_radps = _gauss_markov_step(
            self.imu_bias_radps, c.imu.bias_radps, c.imu.bias_time_constant_s, dt_s, rng
        )
        noise = rng.standard_normal(5)
        if self.gps_clock.due(time_s) and "gps" not in self.dropouts:
            self.gps_position_m = (
                np.asarray(rover_xy_m) + self.gps_bias_m + c.gps.noise_m * noise[0:2]
            )
            if self.gps_fault_offset_m is not None:
                self.gps_position_m += self.gps_fault_offset_m
            self.gps_clock.mark_sampled(time_s)
        if self.odom_clock.due(time_s) and "wheel_odometry" not in self.dropouts:
            self.odom_velocity_mps = (
                np.asarray(rover_body_velocity_mps) + c.wheel_odometry.noise_mps * noise[2:4]
            )
            self.odom_clock.mark_sampled(time_s)
        if self.imu_clock.due(time_s) and "imu" not in self.dropouts:
            self.imu_yaw_rate_radps = (
                rover_yaw_rate_radps + self.imu_bias_radps + c.imu.noise_radps * noise[4:5]
            )
            self.imu_clock.mark_sampled(time_s)
        # A dropped-out sensor skips its slot: its clock moves on without a sample.
        for name, clock in (("gps", self.gps_clock), ("wheel_odometry", self.odom_clock),
                            ("imu", self.imu_clock)):
            if name in self.dropouts and clock.due(time_s):
                clock.next_sample_s += clock.period_s * (
                    math.floor((time_s + 1e-9 - clock.next_sample_s) / clock.period_s) + 1
                )

    def observation(self, time_s: float) -> dict[str, np.ndarray]:
        """The rover block of the observation (float32 arrays)."""
        f = np.float32
        return {
            "rover_gps_position_m": self.gps_position_m.astype(f),
            "rover_gps_age_s": np.array([self.gps_clock.age_s(time_s)], f),
            "rover_gps_new": np.array([self.gps_clock.take_new_flag()], f),
            "rover_odom_velocity_mps": self.odom_velocity_mps.astype(f),
            "rover_odom_age_s": np.array([self.odom_clock.age_s(time_s)], f),
            "rover_odom_new": np.array([self.odom_clock.take_new_flag()], f),
            "rover_imu_yaw_rate_radps": self.imu_yaw_rate_radps.astype(f),
            "rover_imu_age_s": np.array([self.imu_clock.age_s(time_s)], f),
            "rover_imu_new": np.array([self.imu_clock.take_new_flag()], f),
        }


def check_rates(sensors: SensorsConfig, control_hz: float) -> None:
    """Sensors sample at control steps: a rate above the control rate cannot be honoured."""
    for name, rate in (("gps", sensors.gps.rate_hz),
                       ("wheel_odometry", sensors.wheel_odometry.rate_hz),
                       ("imu", sensors.imu.rate_hz)):
        if rate > control_hz + 1e-9:
            raise ValueError(
                f"sensors.{name}.rate_hz = {rate:g} exceeds sim.control_hz = {control_hz:g}; "
                "sensors are sampled at control steps, so lower the sensor rate or raise "
                "the control rate"
            )
