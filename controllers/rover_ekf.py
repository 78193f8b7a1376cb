"""Extended Kalman filter for the ground rover's planar state, in the world ENU frame.

This is the reference stack's rover EKF (see ``SEED_NOTES.md``, "Rover EKF"), rebuilt on
filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter` with the reference's defects fixed.

State and model
---------------
State ``[x, y, vx, vy, yaw]``: position (m) and velocity (m/s) in ENU, yaw in rad (0 = east,
counter-clockwise positive), always kept wrapped to ``[-pi, pi)``. The reference's
prediction is::

    x += vx dt,   y += vy dt,   yaw += omega_imu dt       (F = I, F[0,2] = F[1,3] = dt)

with the IMU yaw rate as the control input ``u`` (``B = [0, 0, 0, 0, dt]^T``), not a
measurement. By default (``coordinated_turn``) the velocity also turns with the IMU rate,
``v <- R(omega dt) v`` and ``p <- p + (integral of R(omega t) dt) v``: still linear in the
state for a given ``omega``, and exactly the reference ``F`` when ``omega = 0``. The
reference model holds the velocity fixed while the yaw turns, so on a circle every odometry
update has to drag the velocity round; at 8 m/s on a 20 m circle with GPS only its velocity
error is 2.7 m/s RMS against 1.0 m/s for the turning model (straight tracks: identical).

Process noise. The reference added ``Q = diag(0.05, 0.05, 0.2, 0.2, 0.05)`` once per
prediction at its 20 Hz loop. Here those numbers are variances *per 0.05 s step*
(``process_noise_step_s``) and are scaled by ``dt / process_noise_step_s``: a random walk's
variance grows linearly with time, so the filter is exactly the reference at 20 Hz and keeps
the same uncertainty growth per second if it is stepped at another rate (the reference's
per-call Q would silently double its process noise at 40 Hz).

Measurements (each fused once, when it is new)
----------------------------------------------
``gps``               ``[x, y]``, ``R = 1.5 I`` m^2. A fix that is ``age_s`` old is compared with
                      where the rover was then, ``h(x) = p - age_s v`` (a linear model).
``odometry``          wheel body velocity ``[forward, left]``, ``R = 0.1 I`` (m/s)^2, as the
                      nonlinear measurement ``h(x) = R(yaw)^T [vx, vy]`` with its Jacobian.
``vision_position``   ``[x, y]`` of the tag bundle, ``R = 0.05 I`` m^2.
``vision_yaw``        the bundle's yaw, ``R = 0.05`` rad^2.
``cog_yaw``           course-over-ground pseudo-yaw from two GPS fixes, ``R >= 0.1`` rad^2.

Why ``h(x) = R(yaw)^T v`` for odometry. The reference rotated the measured body velocity by
the estimated yaw and fused it as a world velocity with a fixed ``R``. That treats the
estimated yaw as exact: the yaw uncertainty never enters the velocity update, and the
velocity residual can never correct the yaw. The nonlinear measurement does both: its
Jacobian's yaw column (``[left, -forward]``) couples heading to the difference between the
GPS-derived world velocity and the wheel velocity, which makes yaw observable whenever the
rover moves. Its linearisation needs a roughly known yaw, so until the yaw is initialised
(by the first course-over-ground or vision yaw, or by ``reset(state=...)``) odometry is used
only when it reports standstill, as a zero-velocity update, which does not depend on yaw.

Course over ground. When the GPS has moved more than ``cog_min_displacement_m`` from the
last anchor fix, the bearing of the displacement is a yaw measurement (reference: 0.15 m,
``R = 0.1``). With a 1.2 m GPS error a 0.15 m baseline is pure noise, so by default the
baseline must also exceed ``cog_min_displacement_gps_sigmas`` standard deviations of the
difference of two fixes, and the variance used is the larger of ``cog_yaw_variance_rad2`` and
the bearing variance of that baseline, ``2 sigma_gps^2 / d^2``. The chord of a turning rover
points along its heading half-way through the turn, so half of the IMU-integrated turn since
the anchor is added. While odometry is fresh the baseline is the distance it says the rover
drove since the anchor, so a parked rover gets no course at all and GPS noise does not
inflate the weight; a reversing rover drives against its heading (``+ pi``). Without odometry
the GPS displacement is the baseline, and a parked rover still passes the 3-sigma gate on
about 1 % of fixes (raise ``cog_min_displacement_gps_sigmas`` to 4 for GPS-only use).
Setting ``cog_min_displacement_gps_sigmas = 0`` and ``cog_variance_from_baseline = False``
restores the reference behaviour, which with a 1.2 m GPS fuses a random heading at almost
every fix.

Defects of the reference fixed here: yaw innovations are wrapped to ``[-pi, pi)``; each
measurement is fused exactly once (``step`` reads the ``*_new`` flags) instead of stale GPS
and odometry being re-fused every tick, and every update runs once per cycle.

Innovation statistics. After each update the normalised innovation squared
``NIS = y^T S^-1 y`` is recorded per sensor (:attr:`RoverEkf.nis`); for a consistent filter
its mean is the measurement dimension (chi-square distributed).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from controllers.step_cache import cached_by_step
from uav_land_env.validation import (
    check_int_range,
    check_non_negative,
    check_positive,
    check_range,
)

STATE_DIM = 5
POSITION = slice(0, 2)
VELOCITY = slice(2, 4)
YAW = 4

#: Sensor names used as keys of :attr:`RoverEkf.nis`, with their measurement dimension.
SENSOR_DIMS: dict[str, int] = {
    "gps": 2,
    "odometry": 2,
    "vision_position": 2,
    "vision_yaw": 1,
    "cog_yaw": 1,
}

#: Age the environment reports for a measurement that was never received.
NEVER_RECEIVED_AGE_S = 60.0


def wrap_angle(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (a float, or an array element-wise) to ``[-pi, pi)``."""
    wrapped = (np.asarray(angle_rad, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def _rotation(yaw_rad: float) -> np.ndarray:
    """``R(yaw)``: maps body (forward, left) vectors to world ENU."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class RoverEkfConfig:
    """Noise model and gating of :class:`RoverEkf`.

    The noise defaults are the reference's values. Two defaults differ from the reference
    on purpose (module docstring): the course-over-ground gate accounts for GPS noise, and the
    prediction turns the velocity with the IMU yaw rate.

    Attributes:
        process_position_variance_m2: Position process noise per ``process_noise_step_s``.
        process_velocity_variance_m2ps2: Velocity process noise per ``process_noise_step_s``.
        process_yaw_variance_rad2: Yaw process noise per ``process_noise_step_s`` (IMU rate
            noise and bias integrated over one step).
        process_noise_step_s: Step the process variances refer to (the reference's 20 Hz);
            ``Q`` is scaled by ``dt / process_noise_step_s``.
        initial_position_variance_m2: ``P0`` position variance.
        initial_velocity_variance_m2ps2: ``P0`` velocity variance.
        initial_yaw_variance_rad2: ``P0`` yaw variance (the yaw itself is unknown until the
            first course-over-ground or vision yaw initialises it).
        gps_variance_m2: GPS position variance per axis.
        odometry_variance_m2ps2: Wheel-odometry body velocity variance per axis.
        vision_position_variance_m2: Vision (tag bundle) position variance per axis.
        vision_yaw_variance_rad2: Vision (tag bundle) yaw variance.
        course_over_ground: Fuse course-over-ground yaw pseudo-measurements (they assume a
            rover that drives along its heading).
        cog_yaw_variance_rad2: Course-over-ground yaw variance (a floor when
            ``cog_variance_from_baseline``).
        cog_min_displacement_m: GPS displacement from the anchor fix that triggers a
            course-over-ground update (reference 0.15 m).
        cog_min_displacement_gps_sigmas: The displacement must also exceed this many
            standard deviations of the difference of two GPS fixes, ``sqrt(2 gps_variance)``;
            0 disables this noise-aware threshold.
        cog_variance_from_baseline: Use ``max(cog_yaw_variance_rad2, 2 gps_variance / d^2)``
            for a baseline of length ``d`` instead of the fixed variance.
        cog_max_turn_rad: Skip the course-over-ground update (and move the anchor) when the
            rover turned more than this since the anchor: the chord is then no heading.
        standstill_speed_mps: Odometry speed below which the rover counts as stopped (used
            for zero-velocity updates before the yaw is known).
        odometry_timeout_s: Odometry older than this no longer measures the distance
            travelled for the course-over-ground baseline.
        imu_timeout_s: An IMU yaw rate older than this is not used as the control input
            (zero yaw rate is assumed instead).
        nis_history_length: Number of NIS values kept per sensor.
        coordinated_turn: Turn the predicted velocity with the IMU yaw rate (see the module
            docstring); ``False`` is the reference's constant-velocity ``F``.
    """

    process_position_variance_m2: float = 0.05
    process_velocity_variance_m2ps2: float = 0.2
    process_yaw_variance_rad2: float = 0.05
    process_noise_step_s: float = 0.05
    initial_position_variance_m2: float = 10.0
    initial_velocity_variance_m2ps2: float = 1.0
    initial_yaw_variance_rad2: float = 0.5
    gps_variance_m2: float = 1.5
    odometry_variance_m2ps2: float = 0.1
    vision_position_variance_m2: float = 0.05
    vision_yaw_variance_rad2: float = 0.05
    course_over_ground: bool = True
    cog_yaw_variance_rad2: float = 0.1
    cog_min_displacement_m: float = 0.15
    cog_min_displacement_gps_sigmas: float = 3.0
    cog_variance_from_baseline: bool = True
    cog_max_turn_rad: float = math.pi / 2.0
    standstill_speed_mps: float = 0.05
    odometry_timeout_s: float = 0.5
    imu_timeout_s: float = 0.5
    nis_history_length: int = 2000
    coordinated_turn: bool = True

    def __post_init__(self) -> None:
        for name in (
            "process_position_variance_m2",
            "process_velocity_variance_m2ps2",
            "process_yaw_variance_rad2",
        ):
            check_non_negative(name, getattr(self, name))
        for name in (
            "process_noise_step_s",
            "initial_position_variance_m2",
            "initial_velocity_variance_m2ps2",
            "initial_yaw_variance_rad2",
            "gps_variance_m2",
            "odometry_variance_m2ps2",
            "vision_position_variance_m2",
            "vision_yaw_variance_rad2",
            "cog_yaw_variance_rad2",
            "cog_min_displacement_m",
            "odometry_timeout_s",
            "imu_timeout_s",
        ):
            check_positive(name, getattr(self, name))
        check_range(
            "cog_min_displacement_gps_sigmas", self.cog_min_displacement_gps_sigmas, 0.0, 10.0
        )
        check_range("cog_max_turn_rad", self.cog_max_turn_rad, 0.0, math.pi, low_inclusive=False)
        check_non_negative("standstill_speed_mps", self.standstill_speed_mps)
        check_int_range("nis_history_length", self.nis_history_length, 1, 10**7)
        for name in ("course_over_ground", "cog_variance_from_baseline", "coordinated_turn"):
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise TypeError(f"{name} must be a bool (true/false), got {value!r}")

    def process_noise(self, dt_s: float) -> np.ndarray:
        """``Q`` for a prediction over ``dt_s`` seconds (diagonal, linear in ``dt_s``).

        The array is cached by ``dt_s`` (the control step repeats); do not modify it."""
        return cached_by_step(self, "_process_noise_cache", dt_s, self._process_noise)

    def _process_noise(self, dt_s: float) -> np.ndarray:
        per_step = np.array(
            [
                self.process_position_variance_m2,
                self.process_position_variance_m2,
                self.process_velocity_variance_m2ps2,
                self.process_velocity_variance_m2ps2,
                self.process_yaw_variance_rad2,
            ]
        )
        return np.diag(per_step * (dt_s / self.process_noise_step_s))

    def initial_covariance(self) -> np.ndarray:
        """``P0 = diag(position, position, velocity, velocity, yaw)`` variances."""
        return np.diag(
            [
                self.initial_position_variance_m2,
                self.initial_position_variance_m2,
                self.initial_velocity_variance_m2ps2,
                self.initial_velocity_variance_m2ps2,
                self.initial_yaw_variance_rad2,
            ]
        )


@dataclass
class NisStats:
    """Normalised innovation squared of one sensor: last value, running mean, recent history.

    Attributes:
        dim: Measurement dimension (the expected mean of a consistent filter's NIS).
        history: The most recent NIS values, oldest first.
        count: Number of updates since the last reset.
        total: Sum of all NIS values since the last reset.
    """

    dim: int
    history: deque[float] = field(default_factory=deque)
    count: int = 0
    total: float = 0.0

    @property
    def last(self) -> float:
        """The latest NIS, ``nan`` before the first update."""
        return self.history[-1] if self.history else math.nan

    @property
    def mean(self) -> float:
        """Mean NIS over all updates since the reset, ``nan`` before the first one."""
        return self.total / self.count if self.count else math.nan

    def record(self, nis: float) -> None:
        """Add one NIS value."""
        self.history.append(nis)
        self.count += 1
        self.total += nis


def _as_vector(name: str, value: object, length: int) -> np.ndarray:
    """``value`` as a finite float64 array of shape ``(length,)``, or a ValueError.

    A plain number is accepted where one element is expected.
    """
    if type(value) is np.ndarray and value.shape == (length,):
        # The observation's own arrays: a float64 copy, checked element by element (a
        # numpy reduction costs more than the check for two numbers).
        array = value.astype(float)
        if all(math.isfinite(v) for v in array.tolist()):
            return array
        raise ValueError(f"{name} must be finite, got {array.tolist()!r}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {length} finite numbers, got {value!r}") from None
    if array.ndim == 0 and length == 1:
        array = array.reshape(1)
    if array.shape != (length,):
        raise ValueError(
            f"{name} must have shape ({length},), got shape {array.shape}: {array.tolist()!r}"
        )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()!r}")
    return array


def _as_scalar(name: str, value: object) -> float:
    """``value`` (a number or a one-element array) as a finite float."""
    return float(_as_vector(name, value, 1)[0])


def _yaw_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """filterpy residual ``z - h(x)`` of a yaw measurement, wrapped to ``[-pi, pi)``."""
    return wrap_angle(np.subtract(z, hx))


class RoverEkf:
    """EKF of the rover's ``[x, y, vx, vy, yaw]`` in ENU; see the module docstring.

    Typical use at the control rate::

        ekf = RoverEkf()
        ekf.step(observation, dt_s=0.05)          # IMU predict, fresh GPS and odometry
        if tag_seen:
            ekf.update_vision(tag_xy_m, tag_yaw_rad)
        target_m = ekf.predict_position(horizon_s=0.5)
    """

    def __init__(self, config: RoverEkfConfig | None = None) -> None:
        self.config = config if config is not None else RoverEkfConfig()
        self._kf = ExtendedKalmanFilter(dim_x=STATE_DIM, dim_z=2, dim_u=1)
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self, state: np.ndarray | None = None, covariance: np.ndarray | None = None) -> None:
        """Forget everything; optionally start from a known ``state`` (then yaw counts as known).

        Args:
            state: Initial ``[x, y, vx, vy, yaw]``; default zeros with an uninitialised yaw.
            covariance: Initial ``5x5`` covariance; default ``config.initial_covariance()``.
        """
        x0 = np.zeros(STATE_DIM) if state is None else _as_vector("state", state, STATE_DIM)
        x0[YAW] = wrap_angle(x0[YAW])
        if covariance is None:
            p0 = self.config.initial_covariance()
        else:
            p0 = np.array(covariance, dtype=float)
            if p0.shape != (STATE_DIM, STATE_DIM) or not np.all(np.isfinite(p0)):
                raise ValueError(f"covariance must be a finite 5x5 matrix, got shape {p0.shape}")
            if not np.allclose(p0, p0.T) or np.any(np.linalg.eigvalsh(p0) <= 0.0):
                raise ValueError("covariance must be symmetric positive definite")
        self._kf.x = x0.reshape(STATE_DIM, 1)
        self._kf.P = p0
        self._yaw_initialised = state is not None
        self._time_s = 0.0
        self._yaw_rate_radps = 0.0
        self._odometry_body_mps = np.zeros(2)
        self._odometry_time_s = -math.inf
        self._odometry_path_since_anchor_m = 0.0
        self._cog_anchor_m: np.ndarray | None = None
        self._turn_since_anchor_rad = 0.0
        self._nis = {
            name: NisStats(dim, deque(maxlen=self.config.nis_history_length))
            for name, dim in SENSOR_DIMS.items()
        }

    # ------------------------------------------------------------------ read-out
    @property
    def state(self) -> np.ndarray:
        """Copy of ``[x, y, vx, vy, yaw]`` (m, m/s, rad)."""
        return self._kf.x[:, 0].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Copy of the ``5x5`` state covariance."""
        return self._kf.P.copy()

    @property
    def position_m(self) -> np.ndarray:
        """Estimated ENU position ``[x, y]``."""
        return self._kf.x[POSITION, 0].copy()

    @property
    def velocity_mps(self) -> np.ndarray:
        """Estimated ENU velocity ``[vx, vy]``."""
        return self._kf.x[VELOCITY, 0].copy()

    @property
    def yaw_rad(self) -> float:
        """Estimated yaw in ``[-pi, pi)`` (meaningless until :attr:`yaw_initialised`)."""
        return float(self._kf.x[YAW, 0])

    @property
    def yaw_initialised(self) -> bool:
        """Whether a course-over-ground, vision yaw or known initial state has set the yaw."""
        return self._yaw_initialised

    @property
    def nis(self) -> dict[str, NisStats]:
        """Innovation statistics per sensor (keys of :data:`SENSOR_DIMS`)."""
        return dict(self._nis)

    def predict_position(self, horizon_s: float) -> np.ndarray:
        """Where the rover will be in ``horizon_s`` seconds.

        The velocity is turned at the latest IMU yaw rate (a constant-turn arc), which is
        the constant-velocity extrapolation when the rover drives straight.
        """
        horizon_s = check_non_negative("horizon_s", horizon_s)
        return self.position_m + _turn_integral(self._yaw_rate_radps, horizon_s) @ self.velocity_mps

    # ------------------------------------------------------------------ prediction
    def predict(self, dt_s: float, yaw_rate_radps: float = 0.0) -> None:
        """Propagate the state by ``dt_s`` seconds with the IMU yaw rate as control input."""
        dt_s = check_non_negative("dt_s", dt_s)
        yaw_rate_radps = _as_scalar("yaw_rate_radps", yaw_rate_radps)
        kf = self._kf
        kf.F = np.eye(STATE_DIM)
        if self.config.coordinated_turn:
            kf.F[POSITION, VELOCITY] = _turn_integral(yaw_rate_radps, dt_s)
            kf.F[VELOCITY, VELOCITY] = _rotation(yaw_rate_radps * dt_s)
        else:
            kf.F[0, 2] = kf.F[1, 3] = dt_s
        kf.B = np.zeros((STATE_DIM, 1))
        kf.B[YAW, 0] = dt_s
        kf.Q = self.config.process_noise(dt_s)
        kf.predict(u=np.array([[yaw_rate_radps]]))
        kf.x[YAW, 0] = wrap_angle(kf.x[YAW, 0])
        self._time_s += dt_s
        self._yaw_rate_radps = yaw_rate_radps
        self._turn_since_anchor_rad += yaw_rate_radps * dt_s
        if self._odometry_is_fresh():
            self._odometry_path_since_anchor_m += float(np.hypot(*self._odometry_body_mps)) * dt_s

    # ------------------------------------------------------------------ updates
    def update_gps(self, xy_m: np.ndarray, age_s: float = 0.0) -> None:
        """Fuse one GPS fix ``[x, y]`` taken ``age_s`` seconds ago; then course over ground."""
        z = _as_vector("xy_m", xy_m, 2)
        age_s = check_non_negative("age_s", age_s)
        h = np.zeros((2, STATE_DIM))
        h[:, POSITION] = np.eye(2)
        h[:, VELOCITY] = -age_s * np.eye(2)
        self._linear_update("gps", z, h, self.config.gps_variance_m2 * np.eye(2))
        if self.config.course_over_ground:
            self._course_over_ground(z)

    def update_odometry(self, body_velocity_mps: np.ndarray) -> None:
        """Fuse a wheel-odometry body velocity ``[forward, left]`` (m/s)."""
        z = _as_vector("body_velocity_mps", body_velocity_mps, 2)
        self._odometry_body_mps = z
        self._odometry_time_s = self._time_s
        r = self.config.odometry_variance_m2ps2 * np.eye(2)
        if not self._yaw_initialised:
            if np.hypot(*z) < self.config.standstill_speed_mps:
                # Zero-velocity update: at standstill the yaw does not matter.
                h = np.zeros((2, STATE_DIM))
                h[:, VELOCITY] = np.eye(2)
                self._linear_update("odometry", _rotation(self.yaw_rad) @ z, h, r)
            return
        self._update("odometry", z, _odometry_jacobian, _odometry_h, r, np.subtract)

    def update_vision(self, xy_m: np.ndarray, yaw_rad: float | None = None) -> None:
        """Fuse a vision fix of the rover position ``[x, y]`` and, optionally, its yaw.

        The caller converts the tag bundle's pose to the rover's (pad offset and mounting
        yaw). The first vision yaw initialises the yaw if nothing has yet.
        """
        z = _as_vector("xy_m", xy_m, 2)
        yaw = None if yaw_rad is None else _as_scalar("yaw_rad", yaw_rad)
        h = np.zeros((2, STATE_DIM))
        h[:, POSITION] = np.eye(2)
        self._linear_update(
            "vision_position", z, h, self.config.vision_position_variance_m2 * np.eye(2)
        )
        if yaw is not None:
            self._yaw_update("vision_yaw", yaw, self.config.vision_yaw_variance_rad2)

    def step(self, observation: Mapping[str, np.ndarray], dt_s: float) -> None:
        """One control step: predict with the IMU yaw rate, then fuse fresh GPS and odometry.

        Reads ``rover_imu_yaw_rate_radps``, ``rover_imu_age_s``, ``rover_gps_position_m``,
        ``rover_gps_age_s``, ``rover_gps_new``, ``rover_odom_velocity_mps``,
        ``rover_odom_age_s`` and ``rover_odom_new``. A GPS fix or odometry sample is fused
        only when its ``*_new`` flag is 1, so each is used exactly once. The IMU yaw rate is
        the control input over this step whenever it is younger than ``imu_timeout_s``
        (a held rate is the best rate for this interval, not a re-fused measurement).
        """
        dt_s = check_positive("dt_s", dt_s)
        imu_age_s = _read_scalar(observation, "rover_imu_age_s")
        yaw_rate = _read_scalar(observation, "rover_imu_yaw_rate_radps")
        if imu_age_s > self.config.imu_timeout_s:
            yaw_rate = 0.0
        self.predict(dt_s, yaw_rate)
        if _read_flag(observation, "rover_gps_new"):
            gps_age_s = _read_scalar(observation, "rover_gps_age_s")
            if gps_age_s < NEVER_RECEIVED_AGE_S:
                self.update_gps(_read_vector(observation, "rover_gps_position_m", 2), gps_age_s)
        if _read_flag(observation, "rover_odom_new"):
            if _read_scalar(observation, "rover_odom_age_s") < NEVER_RECEIVED_AGE_S:
                self.update_odometry(_read_vector(observation, "rover_odom_velocity_mps", 2))

    # ------------------------------------------------------------------ internals
    def _update(
        self,
        sensor: str,
        z: np.ndarray,
        jacobian: Callable[[np.ndarray], np.ndarray],
        h: Callable[[np.ndarray], np.ndarray],
        r: np.ndarray,
        residual: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        """One filterpy EKF update; records the NIS and re-wraps the yaw."""
        kf = self._kf
        kf.update(z.reshape(-1, 1), jacobian, h, R=r, residual=residual)
        kf.x[YAW, 0] = wrap_angle(kf.x[YAW, 0])
        # Symmetrise: the Joseph form keeps P positive, but rounding breaks symmetry.
        kf.P = 0.5 * (kf.P + kf.P.T)
        self._nis[sensor].record((kf.y.T @ kf.SI @ kf.y).item())

    def _linear_update(self, sensor: str, z: np.ndarray, h: np.ndarray, r: np.ndarray) -> None:
        self._update(sensor, z, lambda _x: h, lambda x: h @ x, r, np.subtract)

    def _yaw_update(self, sensor: str, yaw_rad: float, variance_rad2: float) -> None:
        """Fuse a yaw measurement (wrapped residual), or initialise the yaw with the first."""
        if not self._yaw_initialised:
            self._initialise_yaw(yaw_rad, variance_rad2)
            return
        h = np.zeros((1, STATE_DIM))
        h[0, YAW] = 1.0
        self._update(
            sensor,
            np.array([yaw_rad]),
            lambda _x: h,
            lambda x: h @ x,
            np.array([[variance_rad2]]),
            _yaw_residual,
        )

    def _initialise_yaw(self, yaw_rad: float, variance_rad2: float) -> None:
        """Set the yaw and its variance; the old yaw carried no information to correlate."""
        kf = self._kf
        kf.x[YAW, 0] = wrap_angle(yaw_rad)
        kf.P[YAW, :] = 0.0
        kf.P[:, YAW] = 0.0
        kf.P[YAW, YAW] = variance_rad2
        self._yaw_initialised = True

    def _course_over_ground(self, gps_xy_m: np.ndarray) -> None:
        """Yaw from the bearing of the GPS displacement since the anchor fix.

        The baseline is the distance odometry says the rover travelled since the anchor
        when odometry is fresh (GPS noise then neither triggers an update nor inflates
        its weight; a stopped rover never triggers one), else the GPS displacement.
        """
        cfg = self.config
        if self._cog_anchor_m is None:
            self._move_anchor(gps_xy_m)
            return
        displacement = gps_xy_m - self._cog_anchor_m
        odometry_fresh = self._odometry_is_fresh()
        baseline_m = (
            self._odometry_path_since_anchor_m if odometry_fresh else float(np.hypot(*displacement))
        )
        baseline_sigma_m = math.sqrt(2.0 * cfg.gps_variance_m2)
        threshold_m = max(
            cfg.cog_min_displacement_m, cfg.cog_min_displacement_gps_sigmas * baseline_sigma_m
        )
        if baseline_m <= threshold_m:
            return
        turned_rad = self._turn_since_anchor_rad
        self._move_anchor(gps_xy_m)
        if abs(turned_rad) > cfg.cog_max_turn_rad:
            return
        # The chord of a constant-rate turn points along the heading at mid-turn.
        yaw_rad = math.atan2(displacement[1], displacement[0]) + 0.5 * turned_rad
        if odometry_fresh and self._odometry_body_mps[0] < 0.0:
            yaw_rad += math.pi  # reversing: the rover drives against its heading
        variance_rad2 = cfg.cog_yaw_variance_rad2
        if cfg.cog_variance_from_baseline:
            variance_rad2 = max(variance_rad2, baseline_sigma_m**2 / baseline_m**2)
        self._yaw_update("cog_yaw", yaw_rad, variance_rad2)

    def _odometry_is_fresh(self) -> bool:
        return self._time_s - self._odometry_time_s <= self.config.odometry_timeout_s

    def _move_anchor(self, gps_xy_m: np.ndarray) -> None:
        self._cog_anchor_m = gps_xy_m.copy()
        self._turn_since_anchor_rad = 0.0
        self._odometry_path_since_anchor_m = 0.0


def _turn_integral(yaw_rate_radps: float, duration_s: float) -> np.ndarray:
    """``integral_0^T R(omega t) dt``: maps a velocity to the displacement along a turn."""
    turn_rad = yaw_rate_radps * duration_s
    if abs(turn_rad) < 1e-9:
        return duration_s * np.eye(2)
    s, c = math.sin(turn_rad), math.cos(turn_rad)
    return np.array([[s, c - 1.0], [1.0 - c, s]]) / yaw_rate_radps


def _odometry_h(x: np.ndarray) -> np.ndarray:
    """Body velocity ``[forward, left] = R(yaw)^T [vx, vy]`` predicted from the state."""
    return _rotation(float(x[YAW, 0])).T @ x[VELOCITY]


def _odometry_jacobian(x: np.ndarray) -> np.ndarray:
    """Jacobian of :func:`_odometry_h`: ``[R^T, 0, d/dyaw]`` with ``d/dyaw = [left, -forward]``."""
    rt = _rotation(float(x[YAW, 0])).T
    forward, left = rt @ x[VELOCITY, 0]
    jacobian = np.zeros((2, STATE_DIM))
    jacobian[:, VELOCITY] = rt
    jacobian[:, YAW] = [left, -forward]
    return jacobian


def _read(observation: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    try:
        return observation[key]
    except KeyError:
        raise ValueError(
            f"observation lacks {key!r}; RoverEkf.step needs the rover GPS, odometry and IMU "
            f"keys of obs_mode='sensors' (got keys {sorted(observation)})"
        ) from None


def _read_vector(observation: Mapping[str, np.ndarray], key: str, length: int) -> np.ndarray:
    return _as_vector(f"observation[{key!r}]", _read(observation, key), length)


def _read_scalar(observation: Mapping[str, np.ndarray], key: str) -> float:
    return float(_read_vector(observation, key, 1)[0])


def _read_flag(observation: Mapping[str, np.ndarray], key: str) -> bool:
    return _read_scalar(observation, key) >= 0.5
