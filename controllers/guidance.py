"""Guidance laws of the reference policy: chase, vision tracking, funnel descent, yaw.

Every function is pure: it maps estimates to a velocity setpoint (ENU, m/s) or a yaw rate
and returns the numbers it used, so that telemetry and tests can see them. The mission
tree (:mod:`controllers.mission`) decides which law runs.

Reference formulas (``SEED_NOTES.md``):

* lookahead ``t_la = max(0, k_la (h - h_td))`` and aim point ``tag + v_s t_la``, the offset
  clipped to ``0.7`` of the camera footprint radius;
* allowed error ``eps_max = max(0.2, 0.4 h)``; descend at ``descent_rate_mps`` only while
  ``|err| < eps_max``, otherwise hold height and re-centre (the gate really holds: one of
  the reference versions descended unconditionally);
* touchdown when ``h <= h_td + 0.1`` and ``|err| < touchdown_max_error_m`` (the seed's
  0.15 m let touchdowns land 10 cm off; 0.05 m is what a 3 cm median needs), the descent
  holding at that gate height until then; not in the seed: also only while the relative
  speed is below ``touchdown_max_relative_speed_mps`` and the error predicted at contact,
  ``|err + v_rel (h - h_td) / touchdown_speed|``, is inside the same gate; a committed
  touchdown is aborted (back to the gate height) when the error or the relative speed
  grows past ``touchdown_abort_error_m`` or ``touchdown_abort_relative_speed_mps``;
* while the tag is lost during the descent, climb (``reacquire_climb_mps``) to regain it;
* yaw rate ``clip(0.6 wrap(atan2(v) - yaw), +-0.4)`` when the rover moves faster than
  0.15 m/s, otherwise look-at control.

Heights here are the drone body's height above the pad surface, ``h``. The seed measured
height above the ground with the pad at 0.36 m; ``touchdown_height_m`` is the body height
above the pad at which the feet touch (the landing-gear length).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_land_env.frames import wrap_angle_fast
from uav_land_env.validation import check_positive, check_range


@dataclass(frozen=True)
class GuidanceConfig:
    """Parameters of the guidance laws (reference values where the seed had one).

    Departures from the seed, each measured with ``benchmarks/landing_quality.py``:

    * ``lookahead_gain`` 0 (seed 0.5): the MPC already feeds the tag velocity forward, so
      aiming ``v t_la`` ahead of the tag only biased the touchdown point (seed_straight
      median 3-5 cm with it, about 1 cm without). Set 0.5 to get the seed's aim point.
    * ``touchdown_max_error_m`` 0.05 (seed 0.15), with the descent holding at the gate
      height until it is met.
    * ``touchdown_max_relative_speed_mps``, ``touchdown_abort_error_m``,
      ``touchdown_abort_relative_speed_mps``: the touchdown gate on the relative velocity,
      and the abort of a committed touchdown that drifts (see :func:`touchdown_ready` and
      :func:`touchdown_abort`). The abort thresholds sit above the gate's, so that a
      commitment made at the gate is not revoked by the noise of the next measurement.
    * ``gate_approach_gain_per_s``, ``gate_approach_min_mps``: the descent slows into the
      touchdown gate height (``min_mps + gain (h - h_gate)``); 0 gain arrives at full rate.
    * ``correction_speed_*``, ``reacquire_climb_mps``, ``contact_press_speed_mps``: a
      correction-speed cap near the pad, a climb to re-acquire a lost tag, and pressing the
      feet on the pad after contact (the seed's PX4 LAND + disarm did the latter).
    * ``home_landing_exit_radius_m``: the descent onto home, once begun inside
      ``home_landing_radius_m``, goes on until the estimated position leaves this wider
      radius (see :func:`home_descent_continues`). With the single radius, the drone
      position estimate's noise (a few decimetres) carried it back and forth across the
      edge, and each crossing outward climbed back to the target altitude.
    """

    target_altitude_m: float = 4.0
    altitude_gain_per_s: float = 1.0
    max_climb_mps: float = 2.0
    max_sink_mps: float = 1.0
    chase_gain_per_s: float = 0.6
    chase_max_speed_mps: float = 11.0
    chase_prediction_max_s: float = 2.0
    descent_rate_mps: float = 0.3
    descent_rate_per_m: float = 0.0
    max_descent_rate_mps: float = 1.0
    touchdown_speed_mps: float = 0.3
    touchdown_height_m: float = 0.2
    touchdown_height_margin_m: float = 0.1
    touchdown_max_error_m: float = 0.05
    touchdown_max_relative_speed_mps: float = 0.25
    touchdown_abort_error_m: float = 0.08
    touchdown_abort_relative_speed_mps: float = 0.4
    lookahead_gain: float = 0.0
    lookahead_fov_fraction: float = 0.7
    funnel_min_error_m: float = 0.2
    funnel_slope: float = 0.4
    yaw_gain: float = 0.6
    yaw_rate_limit_radps: float = 0.4
    yaw_moving_speed_mps: float = 0.15
    reacquire_climb_mps: float = 0.5
    contact_margin_m: float = 0.03
    contact_press_speed_mps: float = 1.5
    correction_speed_base_mps: float = 0.3
    correction_speed_per_m: float = 0.6
    home_landing_radius_m: float = 0.5
    home_landing_exit_radius_m: float = 1.0
    home_descent_mps: float = 0.7
    gate_approach_gain_per_s: float = 2.0
    gate_approach_min_mps: float = 0.05

    def __post_init__(self) -> None:
        check_range("guidance.target_altitude_m", self.target_altitude_m, 1.0, 25.0)
        for name in ("altitude_gain_per_s", "max_climb_mps", "max_sink_mps", "chase_gain_per_s",
                     "chase_max_speed_mps", "descent_rate_mps", "touchdown_speed_mps",
                     "touchdown_height_m", "touchdown_max_error_m", "funnel_min_error_m",
                     "yaw_gain", "home_landing_radius_m", "home_landing_exit_radius_m",
                     "home_descent_mps",
                     "reacquire_climb_mps", "correction_speed_base_mps", "contact_margin_m",
                     "contact_press_speed_mps", "touchdown_max_relative_speed_mps",
                     "touchdown_abort_error_m", "touchdown_abort_relative_speed_mps"):
            check_positive(f"guidance.{name}", getattr(self, name))
        for name in ("chase_prediction_max_s", "touchdown_height_margin_m", "lookahead_gain",
                     "correction_speed_per_m", "descent_rate_per_m", "gate_approach_gain_per_s",
                     "gate_approach_min_mps",
                     "funnel_slope", "yaw_rate_limit_radps", "yaw_moving_speed_mps"):
            check_range(f"guidance.{name}", getattr(self, name), 0.0, 100.0)
        check_range("guidance.max_descent_rate_mps", self.max_descent_rate_mps, 0.0, 10.0)
        check_range("guidance.lookahead_fov_fraction", self.lookahead_fov_fraction, 0.0, 1.0)
        if self.touchdown_abort_error_m <= self.touchdown_max_error_m:
            raise ValueError(
                "guidance.touchdown_abort_error_m must exceed guidance.touchdown_max_error_m "
                f"({self.touchdown_abort_error_m:g} <= {self.touchdown_max_error_m:g}): a "
                "touchdown committed at the gate would be aborted at once"
            )
        if self.touchdown_abort_relative_speed_mps <= self.touchdown_max_relative_speed_mps:
            raise ValueError(
                "guidance.touchdown_abort_relative_speed_mps must exceed "
                "guidance.touchdown_max_relative_speed_mps "
                f"({self.touchdown_abort_relative_speed_mps:g} <= "
                f"{self.touchdown_max_relative_speed_mps:g})"
            )
        if self.home_landing_exit_radius_m < self.home_landing_radius_m:
            raise ValueError(
                "guidance.home_landing_exit_radius_m must be at least "
                f"guidance.home_landing_radius_m ({self.home_landing_exit_radius_m:g} < "
                f"{self.home_landing_radius_m:g}): the descent would stop where it begins"
            )


def altitude_hold_mps(config: GuidanceConfig, altitude_m: float, target_m: float) -> float:
    """Vertical velocity that brings the altitude to ``target_m`` (P law, limited)."""
    vz = config.altitude_gain_per_s * (target_m - altitude_m)
    return min(config.max_climb_mps, max(-config.max_sink_mps, vz))


def chase_velocity_mps(
    config: GuidanceConfig,
    drone_xy_m: np.ndarray,
    rover_xy_m: np.ndarray,
    rover_velocity_mps: np.ndarray,
) -> np.ndarray:
    """GPS chase: fly toward the rover's predicted position with its velocity fed forward.

    ``rover_xy_m`` is the EKF's position predicted ahead by the caller; the feed-forward
    makes the drone match the rover's motion, the P term closes the gap.
    """
    command = rover_velocity_mps + config.chase_gain_per_s * (rover_xy_m - drone_xy_m)
    speed = float(np.hypot(*command))
    if speed > config.chase_max_speed_mps:
        command = command * (config.chase_max_speed_mps / speed)
    return command


def allowed_error_m(config: GuidanceConfig, height_m: float) -> float:
    """The funnel: horizontal error allowed for descending at height ``height_m``."""
    return max(config.funnel_min_error_m, config.funnel_slope * max(height_m, 0.0))


def aim_point_m(
    config: GuidanceConfig,
    tag_xy_m: np.ndarray,
    tag_velocity_mps: np.ndarray,
    height_m: float,
    footprint_radius_m: float,
) -> tuple[np.ndarray, float]:
    """Lookahead aim point ``tag + v_s t_la`` (offset clipped to the FOV), and ``t_la``."""
    lookahead_s = max(0.0, config.lookahead_gain * (height_m - config.touchdown_height_m))
    offset = tag_velocity_mps * lookahead_s
    limit = config.lookahead_fov_fraction * footprint_radius_m
    norm = float(np.hypot(*offset))
    if norm > limit > 0.0:
        offset = offset * (limit / norm)
    elif limit <= 0.0:
        offset = offset * 0.0
    return tag_xy_m + offset, lookahead_s


def descent_velocity_mps(
    config: GuidanceConfig, error_m: float, height_m: float
) -> tuple[float, bool]:
    """Funnel gate: ``(vz, inside)``; descend only while the error is inside the funnel.

    The descent stops at the touchdown gate height (``touchdown_height_m`` plus its
    margin): below it only the committed touchdown, once :func:`touchdown_ready`, goes on.
    Without that floor the funnel's 0.2 m minimum error would let the feet reach the pad
    before the touchdown criteria were ever checked.
    """
    inside = error_m < allowed_error_m(config, height_m)
    gate_m = config.touchdown_height_m + config.touchdown_height_margin_m
    # Faster high up where the funnel is wide, never slower than descent_rate_mps.
    above_gate_m = max(height_m - gate_m, 0.0)
    faster = config.descent_rate_mps + config.descent_rate_per_m * above_gate_m
    rate = max(config.descent_rate_mps, min(faster, config.max_descent_rate_mps))
    if config.gate_approach_gain_per_s > 0.0:
        # Slow down into the gate: arriving at full rate, the autopilot's vertical lag
        # overshot it by several centimetres, enough for a leaning drone's lowest foot
        # to touch the pad before the touchdown was committed (and tip the drone).
        rate = min(rate, config.gate_approach_min_mps
                   + config.gate_approach_gain_per_s * above_gate_m)
    descend = -rate if inside else 0.0
    # Near the gate, hold it (climbing back if the descent overshot it); the feet must not
    # brush the pad before the touchdown is committed.
    if height_m >= gate_m - 1e-9:  # tolerance: 0.2 + 0.1 is 0.30000000000000004
        return descend, inside
    hold = config.altitude_gain_per_s * (gate_m - height_m)
    return max(descend, min(hold, config.max_climb_mps)), inside


def limit_correction_mps(
    config: GuidanceConfig,
    command_mps: np.ndarray,
    target_velocity_mps: np.ndarray,
    height_m: float,
) -> np.ndarray:
    """Cap the MPC's correction ``|u - v_tag|`` by a speed that shrinks near the pad.

    The footprint bound is soft with a large L1 weight, so once the error exceeds it the
    MPC corrects at full speed; near the pad the footprint is a few decimetres, the tilt
    of a hard correction swings the body-fixed camera off the tag, and the recovery
    oscillates. Correcting at most ``correction_speed_base_mps + correction_speed_per_m h``
    keeps the tilt, and so the view, in check.

    ``target_velocity_mps`` is the velocity the correction is measured from: the reference
    pilot passes the MPC's feed-forward, which on a curve leads the pad velocity by the
    autopilot lag; capping about the pad velocity would clip that lead.
    """
    limit = config.correction_speed_base_mps + config.correction_speed_per_m * max(height_m, 0.0)
    correction = np.asarray(command_mps, dtype=float) - target_velocity_mps
    norm = float(np.hypot(*correction))
    if norm > limit:
        correction = correction * (limit / norm)
    return target_velocity_mps + correction


def reacquire_velocity_mps(config: GuidanceConfig, height_m: float) -> float:
    """Climb while the tag is lost during the descent: a higher camera sees more."""
    if height_m >= config.target_altitude_m:
        return 0.0
    return config.reacquire_climb_mps


def touchdown_ready(
    config: GuidanceConfig,
    error_m: float,
    height_m: float,
    relative_velocity_mps: np.ndarray | None = None,
    error_xy_m: np.ndarray | None = None,
) -> bool:
    """The touchdown criteria: low enough, centred enough, and not drifting off.

    The reference's are the first two. With ``relative_velocity_mps`` (drone minus pad,
    horizontal) the relative speed must also be below ``touchdown_max_relative_speed_mps``
    and, with ``error_xy_m`` (drone minus aim point) too, the error predicted at contact,
    :func:`predicted_contact_error_m`, must be inside the gate: the committed descent takes
    ``(h - h_td) / touchdown_speed`` seconds, over which a drift carries the drone on.
    """
    low = height_m <= config.touchdown_height_m + config.touchdown_height_margin_m
    if not (low and error_m < config.touchdown_max_error_m):
        return False
    if relative_velocity_mps is None:
        return True
    if float(np.hypot(*relative_velocity_mps)) >= config.touchdown_max_relative_speed_mps:
        return False
    if error_xy_m is None:
        return True
    predicted = predicted_contact_error_m(config, error_xy_m, relative_velocity_mps, height_m)
    return predicted < config.touchdown_max_error_m


def predicted_contact_error_m(
    config: GuidanceConfig,
    error_xy_m: np.ndarray,
    relative_velocity_mps: np.ndarray,
    height_m: float,
) -> float:
    """``|err + v_rel t_c|``, ``t_c = (h - h_td) / touchdown_speed``: the error at contact
    if the drift went on through the committed descent."""
    time_to_contact_s = max(height_m - config.touchdown_height_m, 0.0) / (
        config.touchdown_speed_mps)
    predicted = np.asarray(error_xy_m, dtype=float) + time_to_contact_s * np.asarray(
        relative_velocity_mps, dtype=float)
    return float(np.hypot(*predicted))


def touchdown_abort(config: GuidanceConfig, error_m: float, relative_speed_mps: float) -> bool:
    """Whether a committed touchdown has drifted: the error or the relative speed grew.

    The caller decides where an abort is still possible (clear of the pad) and climbs
    back to the gate height, where the funnel takes over again.
    """
    return (error_m > config.touchdown_abort_error_m
            or relative_speed_mps > config.touchdown_abort_relative_speed_mps)


def yaw_rate_radps(
    config: GuidanceConfig,
    drone_yaw_rad: float,
    rover_velocity_mps: np.ndarray,
    tag_yaw_rad: float | None,
) -> float:
    """Align the nose with the rover's velocity; look at the pad's heading when it stops.

    A stationary rover gives no velocity direction; the reference then used look-at
    control on the tag's bearing. Straight above the pad the bearing is undefined, so the
    drone aligns with the pad's own heading (the bundle yaw) instead, which is what a
    look-at converges to as the drone centres; without a tag it holds its heading.
    """
    if float(np.hypot(*rover_velocity_mps)) > config.yaw_moving_speed_mps:
        heading = math.atan2(float(rover_velocity_mps[1]), float(rover_velocity_mps[0]))
    elif tag_yaw_rad is not None:
        heading = tag_yaw_rad
    else:
        return 0.0
    error = wrap_angle_fast(heading - drone_yaw_rad)
    rate = config.yaw_gain * error
    return max(-config.yaw_rate_limit_radps, min(config.yaw_rate_limit_radps, rate))


def home_descent_continues(config: GuidanceConfig, home_distance_m: float,
                           descending: bool) -> bool:
    """Whether a return to launch descends now: inside ``home_landing_radius_m`` of home,
    or, once the descent has begun, inside the wider ``home_landing_exit_radius_m`` (a
    hysteresis: position noise at the edge does not stop the descent)."""
    radius = config.home_landing_exit_radius_m if descending else config.home_landing_radius_m
    return home_distance_m < radius


def home_velocity_mps(
    config: GuidanceConfig, drone_xyz_m: np.ndarray, home_xy_m: np.ndarray,
    descending: bool | None = None,
) -> np.ndarray:
    """Return to launch: fly home at the target altitude, then descend onto it.
    ``descending`` says whether to descend (:func:`home_descent_continues`); None decides by
    ``home_landing_radius_m`` alone."""
    offset = home_xy_m - drone_xyz_m[:2]
    horizontal = chase_velocity_mps(config, drone_xyz_m[:2], home_xy_m, np.zeros(2))
    if descending is None:
        descending = float(np.hypot(*offset)) < config.home_landing_radius_m
    if descending:
        vz = -config.home_descent_mps
    else:
        vz = altitude_hold_mps(config, float(drone_xyz_m[2]), config.target_altitude_m)
    return np.array([horizontal[0], horizontal[1], vz])
