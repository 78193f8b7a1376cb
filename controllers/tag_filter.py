"""Tag-relative Kalman filter: the tag bundle's horizontal position and velocity in ENU.

This is the filter that drives the reference controller (``SEED_NOTES.md``, "Tag-relative
Kalman filter"), on filterpy's :class:`~filterpy.kalman.KalmanFilter`. The reference ran it in
NED ``[n, e, vn, ve]``; here it is ENU ``[x, y, vx, vy]`` like everything outside the
autopilot. Its input is the tag position in the world, ``drone position + relative vision
measurement``, each time the tag is seen; it is predicted every control step.

Model (reference defaults)
--------------------------
* Constant velocity, ``F = [[I, dt I], [0, I]]``.
* ``Q = diag(0.05, 0.05, 0.005, 0.005)`` per 0.05 s step (the reference's 20 Hz loop),
  scaled by ``dt / process_noise_step_s`` so that other control rates keep the same
  uncertainty growth per second.
* ``R = diag(0.4, 0.4)`` m^2.
* Initialised from the first detection with zero velocity; ``P0 = diag(R, R, 16, 16)``: the
  reference did not record its ``P0``, and a 4 m/s velocity standard deviation covers rovers
  up to about 8 m/s at two sigma.
* Output velocity smoothed by an exponential moving average, advanced once per detection,
  ``v_s = 0.15 v_kf + 0.85 v_s`` (time constant about 6.7 detections, 0.33 s at 20 Hz), then
  clamped per axis to ``max_velocity_mps`` (10 m/s, above the fastest 8 m/s rover). While the
  tag is unseen the smoothed velocity is held.

Optional process model
----------------------
``process_model="white_noise_acceleration"`` replaces the reference's ``Q`` by the
continuous white-noise-acceleration model, per axis
``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]`` with ``q = acceleration_psd_m2ps3``. The reference's
``Q`` puts most of its noise on the position, independently of the velocity, and almost none
on the velocity: the filter explains a turn or a speed change as position jumps and learns
the new velocity slowly. A rover's uncertainty is in its acceleration, which is what this
model states with one physical number. Measured at 20 Hz with ``R``-sized noise (0.63 m),
RMS error of the Kalman velocity after settling, reference vs ``q = 1``:

* constant velocity, any speed: 0.12 vs 0.51 m/s;
* 2 m/s on a 10 m circle: 1.1 vs 0.55 m/s;
* 8 m/s on a 20 m circle: 6.5 vs 1.6 m/s;
* 4 m/s, stopping and starting every 5 s: 1.9 vs 1.2 m/s.

Neither dominates: the reference model is the quieter one on the seed scenario (straight at
0.5 m/s; its smoothed velocity stays within 0.15 m/s of the truth 99 % of the time, against
20 % for ``q = 1``, which would make a parked rover look moving to the yaw logic), the
white-noise-acceleration model the one that follows turning or accelerating rovers. The
reference variant is therefore the default, and the other one is a configuration switch.

Turn rate and velocity inputs
-----------------------------
``predict(dt, yaw_rate_radps)`` takes the rover's relayed IMU yaw rate and turns the
velocity state (and the smoothed output) as a coordinated turn; with 0 it is the plain
constant-velocity model. ``update_velocity`` fuses a direct velocity measurement (wheel
odometry through the pad heading), which is independent of the vision fixes.

The rover EKF (:mod:`controllers.rover_ekf`) can also take these vision fixes through
``update_vision``; it fuses them with GPS and wheel odometry and is the estimator to use when
the tag is not in view. Feeding the EKF's velocity into this filter as a measurement would
count the same detections twice, so the two are kept separate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from controllers.step_cache import cached_by_step
from uav_land_env.validation import check_choice, check_non_negative, check_positive, check_range

STATE_DIM = 4
POSITION = slice(0, 2)
VELOCITY = slice(2, 4)

PROCESS_MODELS = ("reference", "white_noise_acceleration")


@dataclass(frozen=True)
class TagFilterConfig:
    """Noise model and output smoothing of :class:`TagFilter`; defaults are the reference's.

    Attributes:
        process_model: ``"reference"`` (diagonal per-step ``Q``) or
            ``"white_noise_acceleration"``; see the module docstring.
        process_position_variance_m2: Reference ``Q`` position term per
            ``process_noise_step_s``.
        process_velocity_variance_m2ps2: Reference ``Q`` velocity term per
            ``process_noise_step_s``.
        process_noise_step_s: Step the reference ``Q`` refers to (20 Hz); ``Q`` scales with
            ``dt / process_noise_step_s``.
        acceleration_psd_m2ps3: Spectral density of the target acceleration for the
            white-noise-acceleration model.
        measurement_variance_m2: Variance of the tag's world position per axis (``R``).
        initial_velocity_variance_m2ps2: Velocity variance at initialisation (``P0``); the
            position starts with ``measurement_variance_m2``.
        velocity_smoothing: EMA weight of the new filter velocity, in ``(0, 1]``.
        max_velocity_mps: Per-axis clamp of the smoothed velocity.
    """

    process_model: str = "reference"
    process_position_variance_m2: float = 0.05
    process_velocity_variance_m2ps2: float = 0.005
    process_noise_step_s: float = 0.05
    acceleration_psd_m2ps3: float = 1.0
    measurement_variance_m2: float = 0.4
    initial_velocity_variance_m2ps2: float = 16.0
    velocity_smoothing: float = 0.15
    max_velocity_mps: float = 10.0

    def __post_init__(self) -> None:
        check_choice("process_model", self.process_model, PROCESS_MODELS)
        check_non_negative("process_position_variance_m2", self.process_position_variance_m2)
        check_non_negative("process_velocity_variance_m2ps2", self.process_velocity_variance_m2ps2)
        for name in (
            "process_noise_step_s",
            "acceleration_psd_m2ps3",
            "measurement_variance_m2",
            "initial_velocity_variance_m2ps2",
            "max_velocity_mps",
        ):
            check_positive(name, getattr(self, name))
        check_range("velocity_smoothing", self.velocity_smoothing, 0.0, 1.0, low_inclusive=False)

    def process_noise(self, dt_s: float) -> np.ndarray:
        """``Q`` over ``dt_s`` seconds for the configured process model.

        The array is cached by ``dt_s`` (the control step repeats); do not modify it."""
        return cached_by_step(self, "_process_noise_cache", dt_s, self._process_noise)

    def _process_noise(self, dt_s: float) -> np.ndarray:
        if self.process_model == "reference":
            per_step = [self.process_position_variance_m2] * 2 + [
                self.process_velocity_variance_m2ps2
            ] * 2
            return np.diag(per_step) * (dt_s / self.process_noise_step_s)
        q = self.acceleration_psd_m2ps3
        axis = q * np.array([[dt_s**3 / 3.0, dt_s**2 / 2.0], [dt_s**2 / 2.0, dt_s]])
        return np.kron(axis, np.eye(2))  # state order [x, y, vx, vy]


class TagFilter:
    """Constant-velocity Kalman filter of the tag's ENU position; see the module docstring.

    Per control step::

        tag_filter.predict(dt_s)
        if tag_seen:
            tag_filter.update(drone_xy_m + relative_tag_xy_m)
        aim_m = tag_filter.position_m + tag_filter.smoothed_velocity_mps * lookahead_s
    """

    def __init__(self, config: TagFilterConfig | None = None) -> None:
        self.config = config if config is not None else TagFilterConfig()
        self._kf = KalmanFilter(dim_x=STATE_DIM, dim_z=2)
        self._kf.H = np.hstack([np.eye(2), np.zeros((2, 2))])
        self._kf.R = self.config.measurement_variance_m2 * np.eye(2)
        self.reset()

    def reset(self) -> None:
        """Forget the tag: the next :meth:`update` initialises the filter."""
        self._initialised = False
        self._kf.x = np.zeros((STATE_DIM, 1))
        self._kf.P = np.eye(STATE_DIM)
        self._smoothed_velocity_mps = np.zeros(2)
        self._time_since_update_s = math.inf
        self._last_nis = math.nan

    @property
    def initialised(self) -> bool:
        """Whether a detection has initialised the filter since the last reset."""
        return self._initialised

    @property
    def position_m(self) -> np.ndarray:
        """Filtered tag position ``[x, y]`` (ENU)."""
        return self._state(POSITION)

    @property
    def velocity_mps(self) -> np.ndarray:
        """Kalman-filter tag velocity ``[vx, vy]`` (unsmoothed)."""
        return self._state(VELOCITY)

    @property
    def smoothed_velocity_mps(self) -> np.ndarray:
        """EMA-smoothed, per-axis clamped velocity: the controller's feed-forward."""
        self._require_initialised()
        return self._smoothed_velocity_mps.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Copy of the ``4x4`` state covariance."""
        self._require_initialised()
        return self._kf.P.copy()

    @property
    def time_since_update_s(self) -> float:
        """Seconds of prediction since the last detection (``inf`` before the first)."""
        return self._time_since_update_s

    @property
    def last_nis(self) -> float:
        """Normalised innovation squared of the latest detection (``nan`` before one)."""
        return self._last_nis

    def predict(self, dt_s: float, yaw_rate_radps: float = 0.0) -> None:
        """Propagate by ``dt_s`` seconds (a no-op on the state before initialisation).

        ``yaw_rate_radps`` (the rover's IMU yaw rate, relayed by the rover) turns the
        velocity as a coordinated turn: a rover on a curve changes direction, not speed, and
        a constant-velocity model that ignores it lags by a centripetal acceleration times
        its time constant. With 0 this is exactly the constant-velocity model. The smoothed
        velocity output turns by the same angle.
        """
        dt_s = check_non_negative("dt_s", dt_s)
        if not math.isfinite(yaw_rate_radps):
            raise ValueError(f"yaw_rate_radps must be finite, got {yaw_rate_radps!r}")
        self._time_since_update_s += dt_s
        if not self._initialised:
            return
        angle = yaw_rate_radps * dt_s
        c, s = math.cos(angle), math.sin(angle)
        turn = np.array([[c, -s], [s, c]])
        if abs(angle) > 1e-9:
            # Exact position over a constant-rate turn: integral of R(w t) dt.
            w = yaw_rate_radps
            sweep = np.array([[s / w, -(1.0 - c) / w], [(1.0 - c) / w, s / w]])
        else:
            sweep = dt_s * np.eye(2)
        f = np.eye(STATE_DIM)
        f[POSITION, VELOCITY] = sweep
        f[VELOCITY, VELOCITY] = turn
        self._kf.predict(F=f, Q=self.config.process_noise(dt_s))
        self._smoothed_velocity_mps = turn @ self._smoothed_velocity_mps

    def update(self, tag_position_m: np.ndarray) -> None:
        """Fuse one detection: the tag's world ENU position ``[x, y]``."""
        z = np.array(tag_position_m, dtype=float)
        if z.shape != (2,) or not np.all(np.isfinite(z)):
            raise ValueError(
                "tag_position_m must be 2 finite numbers [x, y] (ENU, m), "
                f"got {np.asarray(tag_position_m)!r}"
            )
        self._time_since_update_s = 0.0
        if not self._initialised:
            self._kf.x = np.concatenate([z, np.zeros(2)]).reshape(STATE_DIM, 1)
            self._kf.P = np.diag(
                [self.config.measurement_variance_m2] * 2
                + [self.config.initial_velocity_variance_m2ps2] * 2
            )
            self._smoothed_velocity_mps = np.zeros(2)
            self._initialised = True
            return
        self._kf.update(z.reshape(2, 1))
        self._last_nis = (self._kf.y.T @ self._kf.SI @ self._kf.y).item()
        alpha = self.config.velocity_smoothing
        smoothed = alpha * self._kf.x[VELOCITY, 0] + (1.0 - alpha) * self._smoothed_velocity_mps
        limit = self.config.max_velocity_mps
        self._smoothed_velocity_mps = np.clip(smoothed, -limit, limit)

    def update_velocity(self, velocity_mps: np.ndarray, variance_m2ps2: float) -> None:
        """Fuse a direct measurement of the tag's ENU velocity ``[vx, vy]``.

        The rover's wheel odometry, rotated into the world by the pad's heading, measures
        the pad's velocity without waiting for positions to differentiate; when the rover
        brakes, this is what tells the filter first. It is independent of the vision
        fixes, so fusing both counts nothing twice. Ignored before the first detection.
        """
        z = np.array(velocity_mps, dtype=float)
        if z.shape != (2,) or not np.all(np.isfinite(z)):
            raise ValueError(f"velocity_mps must be 2 finite numbers, got {velocity_mps!r}")
        variance = check_positive("variance_m2ps2", variance_m2ps2)
        if not self._initialised:
            return
        h = np.zeros((2, STATE_DIM))
        h[:, VELOCITY] = np.eye(2)
        # The smoothed output advances on vision fixes only, at its documented rate.
        self._kf.update(z.reshape(2, 1), R=variance * np.eye(2), H=h)

    def _state(self, part: slice) -> np.ndarray:
        self._require_initialised()
        return self._kf.x[part, 0].copy()

    def _require_initialised(self) -> None:
        if not self._initialised:
            raise RuntimeError(
                "TagFilter has no estimate yet: check `initialised` or call update() first"
            )
