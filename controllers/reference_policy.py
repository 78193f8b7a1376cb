"""The reference policy: rover EKF + tag filter + FOV-constrained MPC + mission tree.

It consumes only the ``sensors`` observation and the public calibration (camera
intrinsics and mount, tag layout, autopilot limits, rates), never simulator truth::

    policy = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, episode_start=True)

``predict`` has stable-baselines3's signature and accepts single or batched observations
(a ``VecEnv``'s dict of ``(n_envs, ...)`` arrays). Each batch slot owns its estimators,
MPC warm start and behaviour tree; a slot is reset when ``episode_start`` is true for it
(SB3's ``evaluate_policy`` passes exactly that). When calling ``predict`` by hand for a
new episode, pass ``episode_start=True`` (or call :meth:`ReferencePolicy.reset`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any

import numpy as np

from controllers.disturbance import DisturbanceObserver
from controllers.guidance import (
    GuidanceConfig,
    aim_point_m,
    allowed_error_m,
    altitude_hold_mps,
    chase_velocity_mps,
    descent_velocity_mps,
    home_descent_continues,
    home_velocity_mps,
    limit_correction_mps,
    reacquire_velocity_mps,
    touchdown_abort,
    touchdown_ready,
    yaw_rate_radps,
)
from controllers.mission import MissionConfig, MissionContext, create_mission_tree
from controllers.mpc import (
    IDENTIFIED_VELOCITY_LAG_S,
    FovMpc,
    MpcConfig,
    camera_footprint_bound_m,
    vertical_fov_rad,
)
from controllers.relative_motion import RelativeVelocityConfig, RelativeVelocityEstimator
from controllers.rover_ekf import RoverEkf, RoverEkfConfig
from controllers.tag_filter import TagFilter, TagFilterConfig
from uav_land_env.frames import lowest_foot_below_m, yaw_from_quat
from uav_land_env.validation import check_range

_OFFBOARD_INDEX = 1  # autopilot_mode one-hot order: DISARMED, OFFBOARD, HOLD, LAND, RTL


def _body_z_horizontal(quaternion_xyzw: np.ndarray) -> np.ndarray:
    """The horizontal part of the body's z axis in the world (``sin(tilt)`` long): where
    the thrust leans, and, times ``-L``, where legs of length ``L`` put the feet."""
    x, y, z, w = (float(q) for q in quaternion_xyzw)
    return np.array([2.0 * (x * z + w * y), 2.0 * (y * z - w * x)])


@dataclass(frozen=True)
class Calibration:
    """What a real operator knows about the vehicle: read from ``env.unwrapped.config``.

    Attributes:
        control_dt_s: agent step.
        hfov_rad, image_width_px, image_height_px: camera intrinsics.
        camera_below_body_m: camera mount offset below the body centre.
        landing_gear_height_m: body-centre height above a surface when the feet touch it.
        landing_gear_offset_m: (x, y) of the feet from the body centre, forward and left.
        max_horizontal_speed_mps, max_up_speed_mps, max_yaw_rate_radps: autopilot limits.
        printed_tag_half_sizes_m: half the printed edge of each bundle tag (tag layout).
    """

    control_dt_s: float
    hfov_rad: float
    image_width_px: int
    image_height_px: int
    camera_below_body_m: float
    landing_gear_height_m: float
    max_horizontal_speed_mps: float
    max_up_speed_mps: float
    max_yaw_rate_radps: float
    printed_tag_half_sizes_m: tuple[float, ...] = (0.25, 0.09375, 0.03125)
    landing_gear_offset_m: tuple[float, float] = (0.14, 0.14)

    @classmethod
    def from_config(cls, config: Any) -> Calibration:
        """Extract the public calibration from an :class:`~uav_land_env.config.EnvConfig`."""
        return cls(
            control_dt_s=config.sim.control_dt_s,
            hfov_rad=config.camera.hfov_rad,
            image_width_px=config.camera.width_px,
            image_height_px=config.camera.height_px,
            camera_below_body_m=-config.camera.mount_position_body_m[2],
            landing_gear_height_m=config.airframe.leg_length_m,
            max_horizontal_speed_mps=config.autopilot.max_horizontal_speed_mps,
            max_up_speed_mps=config.autopilot.max_up_speed_mps,
            max_yaw_rate_radps=config.autopilot.max_yaw_rate_radps,
            printed_tag_half_sizes_m=tuple(
                float(size) / 2.0 for size in config.bundle.printed_sizes_m
            ),
            landing_gear_offset_m=tuple(float(v) for v in config.airframe.leg_offset_m),
        )

    @property
    def vfov_rad(self) -> float:
        return vertical_fov_rad(self.hfov_rad, self.image_width_px, self.image_height_px)


@dataclass(frozen=True)
class ReferencePolicyConfig:
    """Parameters of every part of the reference policy.

    The defaults are the pad-motion model: the MPC predicts the pad on a coordinated turn
    at the rover's IMU yaw rate and, while the rover turns, the drone with the autopilot's
    identified velocity lag; the touchdown gate also watches the relative velocity; the
    landing gear is regulated onto the pad at the drone's attitude. The seed's model (the
    pad at constant velocity, an instant velocity response, the position gate alone and
    the body centre) is :meth:`constant_velocity_model`, the teacher of the shipped
    learned agents.
    """

    mission: MissionConfig = field(default_factory=MissionConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    # The autopilot's identified velocity lag (used while the rover turns, see
    # lag_model_min_turn_rate_radps), and the MPC's per-axis bound at the autopilot's
    # 12 m/s horizontal limit: chasing a 10 m/s pad, a 10 m/s bound left no speed to close
    # a gap behind it.
    mpc: MpcConfig = field(default_factory=lambda: MpcConfig(
        velocity_lag_s=IDENTIFIED_VELOCITY_LAG_S, max_speed_mps=12.0))
    rover_ekf: RoverEkfConfig = field(default_factory=RoverEkfConfig)
    # The white-noise-acceleration model, not the reference's position-heavy Q: the
    # reference filter learns the rover's velocity over ~10 s, and every cm/s of lag in the
    # MPC's feed-forward is a steady offset at touchdown (circle: 0 of 8 landings against
    # 8 of 8). Its acceleration PSD is sized for a braking rover (2 m/s^2 for ~1 s:
    # stop_and_go went from 0-4 of 8 at q = 1-3 to 8 of 8 at q = 30, with seed_straight's
    # accuracy unchanged, because vision fixes near the pad are millimetre-precise).
    tag_filter: TagFilterConfig = field(
        default_factory=lambda: TagFilterConfig(
            process_model="white_noise_acceleration", acceleration_psd_m2ps3=30.0
        )
    )
    footprint_fraction: float = 0.8
    touchdown_loss_timeout_s: float = 0.3
    touchdown_commit_max_age_s: float = 0.1
    touchdown_revoke_height_margin_m: float = 0.08
    # A committed touchdown whose offset exceeds this is abandoned at any height (the pad
    # top is 0.6 m across; the feet are 0.28 m apart).
    touchdown_off_pad_error_m: float = 0.2
    # Wheel odometry into the tag filter while the tag is out of view (variance, or None
    # for never). Fused while the tag is seen too, its 0.3 m/s noise made the feed-forward
    # jitter (seed_straight median 0.8 -> 3 cm); fused only without vision it keeps the
    # dead-reckoned offset honest when the rover brakes under a drone that lost the tag.
    odometry_variance_m2ps2: float | None = 0.1
    # The MPC predicts the pad on a coordinated turn at the rover's IMU yaw rate; False
    # predicts a straight line (the seed's constant velocity).
    predict_pad_turn: bool = True
    # The touchdown gate also on the relative velocity (from the vision fixes), and the
    # abort of a committed touchdown that drifts; False: the position gate alone.
    touchdown_velocity_gate: bool = True
    # With mpc.velocity_lag_s > 0: the lag model only while the rover turns at least this
    # fast (IMU yaw rate), the lag-free MPC otherwise. The lag's lead is what holds a fast
    # turn's offset at zero, but on straight drives (10 m/s) and the figure-8's
    # straight stretches the lag model made touchdown errors worse (6 -> 19 cm, 3 -> 6 cm
    # over 10 seeds each); 0 uses the lag model everywhere.
    lag_model_min_turn_rate_radps: float = 0.25
    # The landing gear's geometry under tilt. A drone that leans (into wind, or against
    # drag at speed) carries its feet off the body's vertical: their centre is displaced
    # by about ``landing_gear_height * sin(tilt)``, and the lowest foot hangs lower than
    # a level drone's. True regulates the gear's centre onto the pad (at contact the
    # drone levels about its feet, so the body ends above where they touched) and holds
    # the funnel's gate height for the lowest foot (a 30 deg lean at 10 m/s put a rear
    # foot on the roof while the body held the level gate height, and tipped the drone).
    # False: the body centre and a level gear (the seed's).
    tilt_aware_gear: bool = True
    # With the tilt-aware gear: with a foot on the pad and the drone leaning more than
    # this, the touchdown flies the pad's motion without correcting the offset.
    contact_correction_max_tilt_rad: float = 0.35
    # With the tilt-aware gear: up to this lean the contact press starts when the lowest
    # foot reaches the contact margin (a nearly level drone pressed a centimetre late by
    # the body's height, and a braking rover slid it off). A drone leaning further holds
    # against drag or wind: cutting its thrust lets that force slide it across the pad (at
    # 10 m/s into a crash), so it presses only once its body is down at the margin, that
    # is, once it has levelled on its feet.
    press_by_gear_max_tilt_rad: float = 0.1
    # With the tilt-aware gear: a lean that grows by more than this with the feet on the
    # pad means the drone is tipping over a foot (a rover braking under a drone that leans
    # into its drag); the touchdown then levels it and presses (0: off). The level command
    # is the drone's own velocity less tipping_level_gain_mps times the thrust's
    # horizontal lean (sin tilt).
    tipping_tilt_rise_rad: float = 0.08
    tipping_level_gain_mps: float = 3.0
    # Wind-aware tracking: an estimate of the horizontal disturbance the autopilot's
    # velocity loop has not yet rejected (a gust), from the drone's velocity against the
    # identified lag model's prediction (controllers.disturbance), subtracted from the
    # MPC's command. The estimate follows its samples at this rate (1/s; 0: off) and is
    # capped at disturbance_max_mps.
    disturbance_gain_per_s: float = 0.0
    disturbance_max_mps: float = 1.5
    # Only the estimate's part beyond this length is rejected: in still air the lag
    # model's own mismatch (a few cm/s in a turn) must not move the drone.
    disturbance_deadband_mps: float = 0.1
    relative_velocity: RelativeVelocityConfig = field(default_factory=RelativeVelocityConfig)
    home_xy_m: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def with_pad_motion_model(cls, **changes: Any) -> ReferencePolicyConfig:
        """The pad-motion model, which is the default (``cls(**changes)``); kept as a name
        for scripts written while it was opt-in."""
        return cls(**changes)

    @classmethod
    def constant_velocity_model(cls, **changes: Any) -> ReferencePolicyConfig:
        """The seed's model, the default before the pad-motion model: the MPC holds the
        pad at constant velocity and the drone at its commanded velocity (10 m/s bound),
        the touchdown gate checks the position alone and the body centre is regulated.
        The descent arrives at the gate height at full rate. The shipped PPO-state
        agent was distilled from it (``--policy reference:constant_velocity``). It cannot land a
        pad turning at 1.5 m/s^2 and tips the drone on a 10 m/s pad."""
        base = cls(mpc=MpcConfig(), predict_pad_turn=False, touchdown_velocity_gate=False,
                   lag_model_min_turn_rate_radps=0.0, tilt_aware_gear=False,
                   guidance=GuidanceConfig(gate_approach_gain_per_s=0.0))
        return replace(base, **changes)

    @classmethod
    def fast_descent_model(cls, **changes: Any) -> ReferencePolicyConfig:
        """The default policy descending faster high up: ``descent_rate_mps`` plus 0.3 m/s
        per metre above the touchdown gate (``guidance.descent_rate_per_m``, capped at
        ``max_descent_rate_mps``), so about 1 m/s from 4 m and the default 0.3 m/s near the
        gate, where the gate approach slows it anyway. A teacher for learned agents that
        should land sooner than the reference: it cuts the descent, two thirds of a
        ``seed_straight`` landing, by about half, at the price of touchdown accuracy (the
        offset has less time to settle before the gate)."""
        base = cls()
        base = replace(base, guidance=replace(base.guidance, descent_rate_per_m=0.3))
        return replace(base, **changes)

    def with_overrides(self, overrides: Mapping[str, Any]) -> ReferencePolicyConfig:
        """This configuration with dotted overrides, e.g. ``{"mpc.position_weight": 28.0,
        "guidance.descent_rate_per_m": 0.3, "tilt_aware_gear": False}`` (a section and its
        field, or a top-level field). An unknown key is a ``ValueError`` naming it and the
        valid names; every value is checked as the sections' own constructors check it."""
        if not isinstance(overrides, Mapping):
            raise TypeError(f"overrides must be a mapping of dotted keys to values, got "
                            f"{overrides!r}")
        top_names = {f.name for f in fields(self)}
        sections: dict[str, dict[str, Any]] = {}
        top: dict[str, Any] = {}
        for key, value in overrides.items():
            if not isinstance(key, str):
                raise TypeError(f"override keys are dotted names, got {key!r}")
            section, _, name = key.partition(".")
            if section not in top_names:
                raise ValueError(f"unknown reference policy setting {key!r}; the top-level "
                                 f"names are {sorted(top_names)}")
            current = getattr(self, section)
            if not name:
                if is_dataclass(current):
                    raise ValueError(f"{key!r} is a section; override one of its fields, "
                                     f"e.g. {key}.{fields(current)[0].name}")
                top[section] = value
                continue
            if not is_dataclass(current):
                raise ValueError(f"unknown reference policy setting {key!r}: {section!r} "
                                 f"is a value, not a section")
            names = {f.name for f in fields(current)}
            if name not in names:
                raise ValueError(f"unknown reference policy setting {key!r}; {section} has "
                                 f"{sorted(names)}")
            sections.setdefault(section, {})[name] = value
        changed = {}
        for section, values in sections.items():
            try:
                changed[section] = replace(getattr(self, section), **values)
            except (TypeError, ValueError) as error:  # name the section the value is in
                raise type(error)(f"reference policy {section}: {error}") from None
        return replace(self, **top, **changed)

    def __post_init__(self) -> None:
        for name in ("predict_pad_turn", "touchdown_velocity_gate", "tilt_aware_gear"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be a bool, got {getattr(self, name)!r}")
        check_range("contact_correction_max_tilt_rad", self.contact_correction_max_tilt_rad,
                    0.0, 1.5, low_inclusive=False)
        check_range("press_by_gear_max_tilt_rad", self.press_by_gear_max_tilt_rad, 0.0, 1.5)
        check_range("tipping_tilt_rise_rad", self.tipping_tilt_rise_rad, 0.0, 1.5)
        check_range("tipping_level_gain_mps", self.tipping_level_gain_mps, 0.0, 20.0)
        check_range("touchdown_off_pad_error_m", self.touchdown_off_pad_error_m, 0.0, 10.0,
                    low_inclusive=False)
        check_range("disturbance_gain_per_s", self.disturbance_gain_per_s, 0.0, 100.0)
        check_range("disturbance_max_mps", self.disturbance_max_mps, 0.0, 10.0)
        check_range("disturbance_deadband_mps", self.disturbance_deadband_mps, 0.0, 10.0)
        rate = self.lag_model_min_turn_rate_radps
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0.0 <= rate < 10.0:
            raise ValueError("lag_model_min_turn_rate_radps must be a number in [0, 10) rad/s, "
                             f"got {rate!r}")


class ReferencePilot:
    """The reference stack for one drone (one batch slot)."""

    def __init__(self, calibration: Calibration, config: ReferencePolicyConfig) -> None:
        self.calibration = calibration
        self.config = config
        guidance = config.guidance
        if guidance.touchdown_height_m != calibration.landing_gear_height_m:
            # The touchdown height is the landing gear's: take it from the calibration.
            guidance = GuidanceConfig(
                **{**guidance.__dict__, "touchdown_height_m": calibration.landing_gear_height_m}
            )
        self.guidance = guidance
        self.mpc = FovMpc(config.mpc)
        # The lag-free MPC for straight stretches, when the lag model is gated on turning.
        self.straight_mpc = (FovMpc(replace(config.mpc, velocity_lag_s=0.0))
                             if config.mpc.velocity_lag_s > 0.0
                             and config.lag_model_min_turn_rate_radps > 0.0 else None)
        self.reset()

    def reset(self) -> None:
        """Forget everything: a new episode."""
        for mpc in (self.mpc, self.straight_mpc):
            if mpc is not None:
                mpc.reset()
        self.ekf = RoverEkf(self.config.rover_ekf)
        self.tag_filter = TagFilter(self.config.tag_filter)
        self.relative_velocity = RelativeVelocityEstimator(self.config.relative_velocity)
        self.time_s = 0.0  # the pilot's own clock: control steps since the reset
        self.context = MissionContext()
        self.tree = create_mission_tree(self.context, self.config.mission)
        self.last_command_mps = np.zeros(2)
        self.contact_tilt_rad: float | None = None  # the lean when the feet reached the pad
        self.home_descending = False  # a return to launch has begun its descent onto home
        self.pad_height_m: float | None = None  # pad top in the drone's estimated frame
        self.relative_m: np.ndarray | None = None  # drone minus landing point, last known
        self.dead_reckoned_xy_m = np.zeros(2)  # integral of the drone's velocity estimate
        self.pad_yaw_rad: float | None = None  # pad heading from vision, turned by the IMU
        self.fallbacks_at_reset = self._mpc_fallbacks()
        self.disturbance = DisturbanceObserver(
            self.calibration.control_dt_s, IDENTIFIED_VELOCITY_LAG_S,
            self.config.disturbance_gain_per_s, self.config.disturbance_max_mps,
            self.config.disturbance_deadband_mps)
        self.telemetry: dict[str, Any] = {}

    def _mpc_fallbacks(self) -> int:
        straight = 0 if self.straight_mpc is None else self.straight_mpc.fallback_count
        return self.mpc.fallback_count + straight

    def _tag_margin_m(self, footprint_half_m: float) -> float:
        """Half the printed size of the largest tag that fits half the footprint.

        The footprint bound must keep in view the tag that matters at this height: the
        0.40 m tag high up, the 0.05 m one near touchdown. A fixed 0.25 m margin (half the
        big tag) would pin the bound to its floor below a metre and make the MPC fight it.
        """
        fitting = [h for h in self.calibration.printed_tag_half_sizes_m
                   if h <= 0.5 * footprint_half_m]
        return max(fitting) if fitting else min(self.calibration.printed_tag_half_sizes_m)

    def _gear_under_tilt_m(self, quaternion_xyzw: np.ndarray
                           ) -> tuple[np.ndarray, float, float]:
        """The landing gear at the drone's attitude: ``(centre_offset_xy, foot_drop,
        tilt_rad)``.

        The feet sit at ``(+-a, +-b, -L)`` in the body frame (``landing_gear_offset_m``,
        ``landing_gear_height_m``). Their centre, ``-L`` along the body's z axis ``z_b``, is
        ``-L (z_b,x, z_b,y)`` off the body centre horizontally. The lowest foot is
        ``L r_zz + a |r_zx| + b |r_zy|`` below it (``r_z*``: the world-z row of the body
        rotation), which is ``foot_drop`` more than a level drone's ``L``. The tilt is
        ``acos(r_zz)``.
        """
        length = self.calibration.landing_gear_height_m
        centre = -length * _body_z_horizontal(quaternion_xyzw)
        depth, r_zz = lowest_foot_below_m(quaternion_xyzw, length,
                                          self.calibration.landing_gear_offset_m)
        return centre, max(depth - length, 0.0), math.acos(max(-1.0, min(1.0, r_zz)))

    # ------------------------------------------------------------------ one step
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The velocity setpoint ``[vx, vy, vz, yaw_rate]`` (ENU) for one observation."""
        start = time.perf_counter()
        cal, g = self.calibration, self.guidance
        dt = cal.control_dt_s
        self.time_s += dt
        drone = np.asarray(obs["drone_position_m"], dtype=float)
        yaw = yaw_from_quat(obs["drone_quaternion_xyzw"])

        # ---- estimation: rover EKF (GPS, odometry, IMU) and the tag filter (vision)
        self.ekf.step(obs, dt)
        imu_fresh = float(obs["rover_imu_age_s"][0]) <= self.config.mission.vision_timeout_s
        rover_yaw_rate = float(obs["rover_imu_yaw_rate_radps"][0]) if imu_fresh else 0.0
        self.tag_filter.predict(dt, rover_yaw_rate)
        tag_age_s = float(obs["tag_age_s"][0])
        seen_now = obs["tag_visible"][0] > 0.5 and tag_age_s <= 1e-6
        tag_yaw = float(obs["tag_yaw_rad"][0]) if seen_now else None
        drone_velocity = np.asarray(obs["drone_velocity_mps"], dtype=float)
        # The autopilot's position estimate drifts (GPS-grade navigation); its velocity
        # does not. Integrating the velocity gives a frame that is drift-free over a
        # landing, so the tag velocity learnt in it carries no drift-rate bias (which the
        # MPC would otherwise turn into a steady touchdown offset).
        self.dead_reckoned_xy_m += drone_velocity[:2] * dt
        if seen_now:
            self.pad_yaw_rad = tag_yaw
        elif self.pad_yaw_rad is not None:
            self.pad_yaw_rad += rover_yaw_rate * dt
        variance = self.config.odometry_variance_m2ps2
        odometry_new = obs["rover_odom_new"][0] > 0.5
        # Wheel odometry keeps the pad's velocity current while vision is absent (a rover
        # braking under a drone that lost the tag); while the tag is seen, vision alone.
        if variance is not None and odometry_new and not seen_now and self.tag_filter.initialised:
            heading = self.pad_yaw_rad if self.pad_yaw_rad is not None else self.ekf.yaw_rad
            forward, left = (float(v) for v in obs["rover_odom_velocity_mps"])
            c_h, s_h = math.cos(heading), math.sin(heading)
            self.tag_filter.update_velocity(
                np.array([c_h * forward - s_h * left, s_h * forward + c_h * left]), variance
            )
        if seen_now:
            tag_world = drone + np.asarray(obs["tag_position_m"], dtype=float)
            self.tag_filter.update(self.dead_reckoned_xy_m + obs["tag_position_m"][:2])
            self.ekf.update_vision(tag_world[:2], tag_yaw)
            self.pad_height_m = float(tag_world[2])
            height = float(-obs["tag_position_m"][2])
            # The fresh measurement is the best relative position (no filter lag).
            relative = -np.asarray(obs["tag_position_m"][:2], dtype=float)
            self.relative_velocity.update(self.time_s, relative)
        if not self.tag_filter.initialised:
            tag_velocity = self.ekf.velocity_mps
        elif seen_now or self.config.odometry_variance_m2ps2 is None:
            tag_velocity = self.tag_filter.smoothed_velocity_mps
        else:  # vision absent: the filter's velocity, kept current by the odometry
            tag_velocity = self.tag_filter.velocity_mps
        if not seen_now:
            pad_z = self.pad_height_m if self.pad_height_m is not None else 0.0
            height = float(drone[2] - pad_z)
            if self.relative_m is None:
                relative = np.zeros(2)
            else:
                # Dead-reckon the last measured offset with the relative velocity: the tag
                # filter's position lags by decimetres (R = 0.4 m^2), the offset does not.
                relative = self.relative_m + (drone_velocity[:2] - tag_velocity) * dt
        self.relative_m = relative if (seen_now or self.relative_m is not None) else None
        # The height that the gate laws compare with the landing-gear height: the lowest
        # foot's, expressed as the body height a level drone would have.
        gear_height, tilt_rad = height, 0.0  # tilt_rad: read with the tilt-aware gear only
        if self.config.tilt_aware_gear:
            gear_offset_xy, foot_drop, tilt_rad = self._gear_under_tilt_m(
                obs["drone_quaternion_xyzw"])
            relative = relative + gear_offset_xy
            gear_height = height - foot_drop
        # Learnt in the air only: on the pad the contact, not the wind, stops the drone.
        disturbance = self.disturbance.update(
            drone_velocity[:2], gear_height > g.touchdown_height_m + g.contact_margin_m)

        # ---- footprint and funnel
        camera_height = max(height - cal.camera_below_body_m, 0.0)
        footprint_radius = camera_height * math.tan(0.5 * cal.vfov_rad)
        bound = camera_footprint_bound_m(
            camera_height, cal.hfov_rad, cal.vfov_rad, yaw,
            margin_m=self._tag_margin_m(footprint_radius),
            fraction=self.config.footprint_fraction,
        )
        aim_offset, lookahead_s = aim_point_m(g, np.zeros(2), tag_velocity, height,
                                              footprint_radius)
        aim_relative = relative - aim_offset  # drone minus aim point
        error = float(np.hypot(*relative))
        aim_error = float(np.hypot(*aim_relative))
        allowed = allowed_error_m(g, height)

        # ---- mission tree
        c = self.context
        mode = obs["autopilot_mode"]
        c.armed = bool(obs["autopilot_armed"][0] > 0.5)
        c.offboard = bool(mode[_OFFBOARD_INDEX] > 0.5)
        c.altitude_m = float(drone[2])
        c.battery_soc = float(obs["battery_soc"][0])
        c.tag_age_s = tag_age_s
        inside = tag_age_s <= self.config.mission.vision_timeout_s and aim_error < allowed
        c.tracking_stable_s = c.tracking_stable_s + dt if inside else 0.0
        recently_seen = tag_age_s <= self.config.mission.vision_timeout_s
        # Commit only on a fresh detection: a dead-reckoned error can look small while the
        # pad has braked away. A commitment is revoked once the tag has been out of view
        # longer than touchdown_loss_timeout_s before contact (both use the same clock, so
        # the two can never hold at once).
        fresh = tag_age_s <= self.config.touchdown_commit_max_age_s
        relative_velocity = self.relative_velocity.estimate(self.time_s)
        if relative_velocity is None:  # too few recent fixes: the estimates' difference
            relative_velocity = drone_velocity[:2] - tag_velocity
        relative_speed = float(np.hypot(*relative_velocity))
        gate_on_velocity = self.config.touchdown_velocity_gate
        c.touchdown_ready = fresh and touchdown_ready(
            g, error, gear_height, *((relative_velocity, relative) if gate_on_velocity else ()))
        # Revoke only clearly above the pad: the dead-reckoned height is good to a few cm,
        # and a drone already on the pad must not climb off it.
        clear_of_pad = (gear_height
                        > g.touchdown_height_m + self.config.touchdown_revoke_height_margin_m)
        # A commitment is also revoked when it drifts: the error or the relative speed grew
        # past the abort thresholds (above the gate's, so noise does not flip it back).
        # A fresh detection measures the height to millimetres, so down to the contact
        # margin the feet are known to be clear: the abort has the whole committed descent
        # from the gate, not just the first few centimetres of it.
        drifting = (gate_on_velocity and c.touchdown and touchdown_abort(g, error, relative_speed)
                    and (clear_of_pad or (fresh and gear_height > g.touchdown_height_m
                                          + g.contact_margin_m)))
        # Sliding across the roof (a gust at contact) is abandoned at any height: the feet
        # on the pad do not hold the drone, and going on descends past the roof's edge.
        # The signs: fresh fixes that move faster than the abort speed, or an offset (the
        # dead-reckoned one too) that puts the feet off the pad.
        sliding = gate_on_velocity and c.touchdown and (
            (fresh and relative_speed > g.touchdown_abort_relative_speed_mps)
            or error > self.config.touchdown_off_pad_error_m)
        c.touchdown_lost = drifting or sliding or (
            tag_age_s > self.config.touchdown_loss_timeout_s and clear_of_pad)
        self.tree.tick_once()
        phase = c.phase

        # ---- guidance for the phase
        mpc_solution = None
        compensation = np.zeros(2)  # the disturbance rejection added to the MPC's command
        descending = False
        yaw_rate = 0.0
        if phase == "setup":
            command = np.zeros(3)
        elif phase == "takeoff":
            command = np.array([0.0, 0.0, altitude_hold_mps(g, drone[2], g.target_altitude_m)])
        elif phase == "chase":
            distance = float(np.hypot(*(self.ekf.position_m - drone[:2])))
            horizon = min(g.chase_prediction_max_s, distance / g.chase_max_speed_mps)
            target = self.ekf.predict_position(horizon)
            horizontal = chase_velocity_mps(g, drone[:2], target, self.ekf.velocity_mps)
            command = np.array([*horizontal, altitude_hold_mps(g, drone[2], g.target_altitude_m)])
            yaw_rate = yaw_rate_radps(g, yaw, self.ekf.velocity_mps, None)
        elif phase == "abort":
            home = np.asarray(self.config.home_xy_m)
            self.home_descending = home_descent_continues(
                g, float(np.hypot(*(home - drone[:2]))), self.home_descending)
            command = home_velocity_mps(g, drone, home, self.home_descending)
        else:  # track, descend, touchdown: the MPC regulates the drone onto the aim point
            x0 = relative if phase == "track" else aim_relative
            # The pad turns with the rover: the IMU yaw rate (0 when stale) lets the MPC
            # predict the curve, and the drone's velocity seeds its autopilot-lag model.
            turn_rate = rover_yaw_rate if self.config.predict_pad_turn else 0.0
            mpc = self.mpc
            if (self.straight_mpc is not None
                    and abs(rover_yaw_rate) < self.config.lag_model_min_turn_rate_radps):
                mpc = self.straight_mpc
            mpc_solution = mpc.solve(x0, tag_velocity, self.last_command_mps, bound,
                                          drone_velocity_mps=drone_velocity[:2],
                                          target_yaw_rate_radps=turn_rate)
            # Cap the correction about the feed-forward, the command that holds the offset
            # on a curve (it leads the pad velocity by about tau * omega rad): capping about the pad
            # velocity would clip the lead and bring the offset back.
            horizontal = limit_correction_mps(g, mpc_solution.command_mps,
                                              mpc_solution.feedforward_mps, height)
            # With the tilt-aware gear: the lowest foot is at the pad in the touchdown.
            on_pad = (phase == "touchdown" and self.config.tilt_aware_gear
                      and gear_height <= g.touchdown_height_m + g.contact_margin_m)
            if on_pad and tilt_rad > self.config.contact_correction_max_tilt_rad:
                # A leaning drone with a foot on the pad: a correction now tilts it about
                # that foot and can tip it over (a fast circle and a 10 m/s chase did, at
                # 30 deg), so fly the pad's motion alone and let the descent finish the
                # contact. A level drone keeps correcting: under a braking rover the
                # correction is what keeps the feet on the roof.
                horizontal = np.asarray(mpc_solution.feedforward_mps, dtype=float)
            tipping = False
            if not on_pad:
                self.contact_tilt_rad = None
            elif self.contact_tilt_rad is None:
                self.contact_tilt_rad = tilt_rad
            else:
                tipping = (self.config.tipping_tilt_rise_rad > 0.0 and tilt_rad
                           > self.contact_tilt_rad + self.config.tipping_tilt_rise_rad)
            if tipping:
                # Tipping over a foot: the feet stop with a braking pad while the body goes
                # on, and a setpoint from the lagging pad-velocity estimate makes the
                # autopilot lean further to keep accelerating. Command the drone's own
                # velocity less the thrust's lean (the autopilot levels it) and press.
                lean = _body_z_horizontal(obs["drone_quaternion_xyzw"])
                horizontal = drone_velocity[:2] - self.config.tipping_level_gain_mps * lean
            if not on_pad and not tipping:
                # Wind-aware: command against the disturbance the velocity loop has not yet
                # rejected, so that the drone's velocity is the one the MPC planned.
                compensation = self.disturbance.rejection_mps()
                horizontal = horizontal - compensation
            press_height = (gear_height if tilt_rad <= self.config.press_by_gear_max_tilt_rad
                            else height)
            feet_down = tipping or press_height <= g.touchdown_height_m + g.contact_margin_m
            if phase == "track":
                vz = altitude_hold_mps(g, drone[2], g.target_altitude_m)
            elif phase == "descend" and not recently_seen:
                vz = reacquire_velocity_mps(g, height)
            elif phase == "descend":
                vz, descending = descent_velocity_mps(g, aim_error, gear_height)
            elif (not feet_down or not recently_seen
                  or (gate_on_velocity
                      and relative_speed >= g.touchdown_max_relative_speed_mps)):
                # Press only on a contact that vision confirms, and (with the velocity
                # gate) not while the drone slides: a dead-reckoned height says nothing
                # about whether the pad is still under the feet, and cutting the thrust
                # in a gust hands the drone to the wind.
                vz, descending = -g.touchdown_speed_mps, True
            else:
                # Feet on the pad: press down so that the rotors hand the weight to the
                # legs and friction carries the drone when the rover brakes or turns (the
                # seed's PX4 LAND + disarm did this by cutting thrust).
                vz, descending = -g.contact_press_speed_mps, True
            command = np.array([horizontal[0], horizontal[1], vz])
            yaw_rate = yaw_rate_radps(g, yaw, tag_velocity, tag_yaw)

        # The MPC's own command (its rate cost's previous input), without the rejection.
        self.last_command_mps = command[:2] + compensation
        action = np.array([*command, yaw_rate], dtype=np.float32)
        high = np.array([cal.max_horizontal_speed_mps, cal.max_horizontal_speed_mps,
                         cal.max_up_speed_mps, cal.max_yaw_rate_radps], dtype=np.float32)
        action = np.clip(action, -high, high)
        self.disturbance.command(action[:2])
        self.telemetry = {
            "phase": phase,
            "ekf_state": self.ekf.state,
            "ekf_covariance_diag": np.diag(self.ekf.covariance).copy(),
            "tag_filter_position_m": (
                self.tag_filter.position_m - self.dead_reckoned_xy_m + drone[:2]
                if self.tag_filter.initialised else None
            ),
            "tag_velocity_mps": np.asarray(tag_velocity, dtype=float).copy(),
            "height_above_pad_m": height,
            "horizontal_error_m": error,
            "relative_velocity_mps": np.asarray(relative_velocity, dtype=float).copy(),
            "aim_error_m": aim_error,
            "allowed_error_m": allowed,
            "lookahead_s": lookahead_s,
            "descending": descending,
            "footprint_bound_m": bound,
            "mpc_predicted_relative_m": (None if mpc_solution is None
                                         else mpc_solution.predicted_relative_positions_m),
            "mpc_status": None if mpc_solution is None else mpc_solution.status,
            "mpc_solve_time_s": None if mpc_solution is None else mpc_solution.solve_time_s,
            "mpc_fallbacks": self._mpc_fallbacks() - self.fallbacks_at_reset,
            "disturbance_mps": disturbance.copy(),
            "disturbance_rejection_mps": np.asarray(compensation, dtype=float).copy(),
            "action": action.copy(),
            "compute_time_s": time.perf_counter() - start,
        }
        return action


class ReferencePolicy:
    """SB3-compatible wrapper: one :class:`ReferencePilot` per batch slot."""

    def __init__(self, calibration: Calibration, config: ReferencePolicyConfig | None = None,
                 record_telemetry: bool = False, action_scale: str = "physical") -> None:
        if action_scale not in ("physical", "normalized"):
            raise ValueError(f"action_scale must be 'physical' or 'normalized' (the env's), got "
                             f"{action_scale!r}")
        self.calibration = calibration
        self.config = config or ReferencePolicyConfig()
        self.record_telemetry = record_telemetry
        # A normalized env takes [-1, 1] times its bounds, which are the autopilot limits of
        # the calibration: divide the physical setpoint by them.
        self.action_scale = action_scale
        self._action_high = np.array(
            [calibration.max_horizontal_speed_mps, calibration.max_horizontal_speed_mps,
             calibration.max_up_speed_mps, calibration.max_yaw_rate_radps], dtype=np.float32)
        self.pilots: list[ReferencePilot] = []
        self.history: list[list[dict[str, Any]]] = []

    @classmethod
    def for_env(cls, env: Any, config: ReferencePolicyConfig | None = None,
                record_telemetry: bool = False) -> ReferencePolicy:
        """Build from an env (gymnasium env, wrapped or not, or an SB3 ``VecEnv``); the
        actions follow the env's ``action_scale`` (physical, or normalized to its bounds)."""
        if hasattr(env, "get_attr") and hasattr(env, "num_envs"):  # an SB3 VecEnv
            env_config = env.get_attr("config")[0]
            obs_mode = env.get_attr("obs_mode")[0]
            action_scale = env.get_attr("action_scale")[0]
        else:
            unwrapped = getattr(env, "unwrapped", env)
            env_config = unwrapped.config
            obs_mode = getattr(unwrapped, "obs_mode", None)
            action_scale = getattr(unwrapped, "action_scale", "physical")
        if obs_mode not in (None, "sensors", "rgb"):
            raise ValueError(
                f"the reference policy needs obs_mode='sensors' (it never reads truth); this "
                f"env has obs_mode={obs_mode!r}"
            )
        return cls(Calibration.from_config(env_config), config, record_telemetry, action_scale)

    def reset(self, slot: int | None = None) -> None:
        """Reset one slot (or all): call at the start of an episode."""
        slots = range(len(self.pilots)) if slot is None else [slot]
        for index in slots:
            self.pilots[index].reset()
            if self.record_telemetry:
                self.history[index] = []

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Actions for single or batched ``sensors`` observations (SB3 ``predict``)."""
        if not isinstance(observation, dict) or "tag_visible" not in observation:
            raise ValueError(
                "the reference policy needs the 'sensors' observation dict (obs_mode="
                "'sensors'); got "
                + (f"keys {sorted(observation)}" if isinstance(observation, dict)
                   else type(observation).__name__)
            )
        batched = np.ndim(observation["battery_soc"]) == 2
        n = observation["battery_soc"].shape[0] if batched else 1
        while len(self.pilots) < n:
            self.pilots.append(ReferencePilot(self.calibration, self.config))
            self.history.append([])
        starts = np.zeros(n, dtype=bool)
        if episode_start is not None:
            starts = np.broadcast_to(np.asarray(episode_start, dtype=bool), (n,))
        actions = np.zeros((n, 4), dtype=np.float32)
        for i in range(n):
            if starts[i]:
                self.reset(i)
            obs_i = {k: v[i] for k, v in observation.items()} if batched else observation
            actions[i] = self.pilots[i].act(obs_i)
            if self.record_telemetry:
                self.history[i].append(self.pilots[i].telemetry)
        if self.action_scale == "normalized":
            actions = actions / self._action_high
        return (actions if batched else actions[0]), None
