"""A PX4-like multicopter flight controller, in NED/FRD, running at the physics rate.

The cascade is PX4's (``mc_pos_control`` -> ``mc_att_control`` -> ``mc_rate_control`` ->
control allocation):

1. velocity PID in NED -> acceleration setpoint;
2. acceleration -> thrust vector with a tilt limit (vertical thrust has priority), and
   the attitude that points the body z axis along it at the desired yaw;
3. attitude P on the quaternion error -> body-rate setpoint (plus yaw-rate feed-forward);
4. body-rate PID -> torque setpoint;
5. mixer: torques and collective thrust -> four motor thrusts, with saturation handled
   by giving roll/pitch priority over collective thrust and yaw (yaw gets what is left).

Modes follow PX4's commander: ``DISARMED`` -> ``OFFBOARD`` once offboard setpoints have
streamed for ``offboard_entry_s`` (the offboard manager then arms and switches, as the
PX4 ROS 2 examples do); a stream that stops for ``offboard_loss_timeout_s`` triggers the
offboard-loss failsafe (``HOLD`` by default, like ``COM_OBL_RC_ACT``); a stream that comes
back re-enters ``OFFBOARD`` after the same entry time. Like PX4's takeoff state machine
(``mc_pos_control``: "we are not flying yet and need to avoid any corrections"), a vehicle
armed on the ground ignores horizontal and yaw setpoints until it has climbed
``takeoff_clearance_m``: thrust stays vertical and the horizontal integrators stay at zero,
so a horizontal command on the ground cannot tip it over its legs. ``LAND`` descends at
``land_speed_mps`` and disarms when the land detector fires; ``RTL`` climbs to
``rtl_altitude_m``, flies home and lands. Low battery triggers ``RTL`` then ``LAND``.

Inputs are ENU/FLU (what PyBullet gives); every conversion goes through
:mod:`uav_land_env.frames`. The controller flies on its estimator's position, modelled as
truth plus the odometry drift that the published odometry also carries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from uav_land_env.frames import (
    enu_to_ned_fast,
    rotation_enu_flu_to_ned_frd_fast,
    rotation_matrix_to_quat_fast,
    wrap_angle_fast,
    yaw_rate_enu_to_ned,
)
from uav_land_env.sim.airframe import AirframeConfig
from uav_land_env.validation import (
    check_choice,
    check_range,
)

GRAVITY_MPS2 = 9.81


class FlightMode(IntEnum):
    """Autopilot navigation state (observable as a one-hot vector in this order)."""

    DISARMED = 0
    OFFBOARD = 1
    HOLD = 2
    LAND = 3
    RTL = 4


@dataclass(frozen=True)
class AutopilotConfig:
    """Gains and limits of the flight controller (PX4 defaults where PX4 has one).

    Velocity and position gains are in 1/s (acceleration per velocity error, velocity per
    position error); attitude gains in 1/s; rate gains scale the inertia, i.e. they are
    angular accelerations per rate error (1/s), per integrated error (1/s^2) and per
    rate-error derivative (dimensionless).

    Attributes:
        max_horizontal_speed_mps: limit of the horizontal velocity setpoint, and the
            agent's horizontal action bound (PX4 ``MPC_XY_VEL_MAX``).
        max_up_speed_mps: limit of the climb-rate setpoint, and the agent's vertical
            action bound (``MPC_Z_VEL_MAX_UP``).
        max_down_speed_mps: limit of the descent-rate setpoint (``MPC_Z_VEL_MAX_DN``).
        max_tilt_rad: tilt limit of the thrust vector (``MPC_TILTMAX_AIR``).
        max_yaw_rate_radps: limit of the yaw-rate setpoint, and the agent's yaw-rate
            action bound.
        velocity_p_xy: horizontal velocity-loop proportional gain.
        velocity_i_xy: horizontal velocity-loop integral gain.
        velocity_p_z: vertical velocity-loop proportional gain (``MPC_Z_VEL_P_ACC``).
        velocity_i_z: vertical velocity-loop integral gain (``MPC_Z_VEL_I_ACC``).
        position_p_xy: horizontal position gain of HOLD, LAND and RTL (``MPC_XY_P``).
        position_p_z: vertical position gain of HOLD and RTL (``MPC_Z_P``).
        attitude_p_roll_pitch: roll and pitch attitude gain (``MC_ROLL_P`` /
            ``MC_PITCH_P``).
        attitude_p_yaw: yaw attitude gain (``MC_YAW_P``).
        rate_p_roll_pitch: roll and pitch rate-loop proportional gain.
        rate_i_roll_pitch: roll and pitch rate-loop integral gain.
        rate_d_roll_pitch: roll and pitch rate-loop derivative gain.
        rate_p_yaw: yaw rate-loop proportional gain.
        rate_i_yaw: yaw rate-loop integral gain.
        max_rate_roll_pitch_radps: limit of the roll and pitch rate setpoints
            (``MC_ROLLRATE_MAX``).
        max_rate_yaw_radps: limit of the yaw-rate setpoint of the attitude loop
            (``MC_YAWRATE_MAX``).
        offboard_entry_s: how long offboard setpoints must stream before the autopilot
            arms and enters OFFBOARD (and before it leaves the link-loss HOLD for it).
        offboard_loss_timeout_s: a gap in the setpoint stream this long triggers the
            offboard-loss failsafe (``COM_OF_LOSS_T``).
        offboard_loss_action: the failsafe's mode: ``"hold"``, ``"land"`` or ``"rtl"``
            (``COM_OBL_RC_ACT``).
        land_speed_mps: descent rate of LAND and of RTL's final landing
            (``MPC_LAND_SPEED``).
        takeoff_clearance_m: estimated height above the arming point after which a
            ground start is flying; below it horizontal and yaw setpoints are ignored.
        land_detect_time_s: time at low thrust without vertical motion, while landing,
            after which the land detector disarms.
        rtl_altitude_m: height above home that RTL climbs to (if lower) before flying
            home.
        rtl_speed_mps: horizontal speed of RTL's flight home.
        battery_rtl_soc: state of charge at or below which the autopilot returns to
            launch, and does not arm (``BAT_CRIT_THR``).
        battery_land_soc: state of charge at or below which it lands where it is
            (``BAT_EMERGEN_THR``).
    """

    max_horizontal_speed_mps: float = 12.0  # MPC_XY_VEL_MAX
    max_up_speed_mps: float = 3.0  # MPC_Z_VEL_MAX_UP
    max_down_speed_mps: float = 1.5  # MPC_Z_VEL_MAX_DN
    max_tilt_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    max_yaw_rate_radps: float = 1.0
    velocity_p_xy: float = 2.6
    velocity_i_xy: float = 1.0
    velocity_p_z: float = 4.0  # MPC_Z_VEL_P_ACC
    velocity_i_z: float = 2.0  # MPC_Z_VEL_I_ACC
    position_p_xy: float = 0.95  # MPC_XY_P
    position_p_z: float = 1.0  # MPC_Z_P
    attitude_p_roll_pitch: float = 6.5  # MC_ROLL_P / MC_PITCH_P
    attitude_p_yaw: float = 2.8  # MC_YAW_P
    rate_p_roll_pitch: float = 18.0
    rate_i_roll_pitch: float = 10.0
    rate_d_roll_pitch: float = 0.25
    rate_p_yaw: float = 8.0
    rate_i_yaw: float = 2.0
    max_rate_roll_pitch_radps: float = math.radians(220.0)  # MC_ROLLRATE_MAX
    max_rate_yaw_radps: float = math.radians(200.0)  # MC_YAWRATE_MAX
    offboard_entry_s: float = 0.5
    offboard_loss_timeout_s: float = 1.0  # COM_OF_LOSS_T
    offboard_loss_action: str = "hold"  # COM_OBL_RC_ACT: hold, land or rtl
    land_speed_mps: float = 0.7  # MPC_LAND_SPEED
    # Estimated height above the arming point after which a ground start is flying (PX4
    # declares flight once the land detector clears ground contact). Small: the feet are
    # clear at once, and the estimator's vertical drift must not hold a hovering drone
    # in the take-off state.
    takeoff_clearance_m: float = 0.15
    land_detect_time_s: float = 1.0
    rtl_altitude_m: float = 10.0
    rtl_speed_mps: float = 5.0
    battery_rtl_soc: float = 0.07  # BAT_CRIT_THR
    battery_land_soc: float = 0.03  # BAT_EMERGEN_THR

    def __post_init__(self) -> None:
        check_range("autopilot.max_horizontal_speed_mps", self.max_horizontal_speed_mps, 0.5, 30)
        check_range("autopilot.max_up_speed_mps", self.max_up_speed_mps, 0.1, 10.0)
        check_range("autopilot.max_down_speed_mps", self.max_down_speed_mps, 0.1, 10.0)
        check_range("autopilot.max_tilt_rad", self.max_tilt_rad, 0.05, math.radians(80.0))
        # The four action bounds are positive: the env divides by them (action smoothness).
        check_range("autopilot.max_yaw_rate_radps", self.max_yaw_rate_radps, 0.05, 6.0)
        for name in (
            "velocity_p_xy", "velocity_p_z", "position_p_xy", "position_p_z",
            "attitude_p_roll_pitch", "attitude_p_yaw", "rate_p_roll_pitch", "rate_p_yaw",
        ):  # fmt: skip
            check_range(f"autopilot.{name}", getattr(self, name), 0.0, 1000.0,
                        low_inclusive=False)
        # PX4 caps MC_*RATE_MAX at 1800 deg/s (31.4 rad/s).
        for name in ("max_rate_roll_pitch_radps", "max_rate_yaw_radps"):
            check_range(f"autopilot.{name}", getattr(self, name), 0.0, 31.5, low_inclusive=False)
        check_range("autopilot.land_speed_mps", self.land_speed_mps, 0.0, 10.0,
                    low_inclusive=False)
        check_range("autopilot.takeoff_clearance_m", self.takeoff_clearance_m, 0.0, 5.0)
        check_range("autopilot.rtl_speed_mps", self.rtl_speed_mps, 0.0, 30.0, low_inclusive=False)
        for name in ("offboard_loss_timeout_s", "land_detect_time_s"):
            check_range(f"autopilot.{name}", getattr(self, name), 0.0, 1000.0,
                        low_inclusive=False)
        for name in ("velocity_i_xy", "velocity_i_z", "rate_i_roll_pitch", "rate_i_yaw",
                     "rate_d_roll_pitch", "offboard_entry_s"):
            check_range(f"autopilot.{name}", getattr(self, name), 0.0, 1000.0)
        check_choice("autopilot.offboard_loss_action", self.offboard_loss_action,
                     ("hold", "land", "rtl"))
        check_range("autopilot.rtl_altitude_m", self.rtl_altitude_m, 1.0, 120.0)
        check_range("autopilot.battery_rtl_soc", self.battery_rtl_soc, 0.0, 1.0)
        check_range("autopilot.battery_land_soc", self.battery_land_soc, 0.0, 1.0)
        if self.battery_land_soc > self.battery_rtl_soc:
            raise ValueError(
                "autopilot.battery_land_soc must not exceed autopilot.battery_rtl_soc "
                f"({self.battery_land_soc:g} > {self.battery_rtl_soc:g})"
            )


def _limit(value: float, limit: float) -> float:
    return -limit if value < -limit else (limit if value > limit else value)


class Autopilot:
    """The flight controller of one drone.

    Per control step the environment calls :meth:`receive_setpoint` (unless the link is
    down) and :meth:`update_mode`; per physics step it calls :meth:`motor_commands`.
    """

    def __init__(
        self, config: AutopilotConfig, airframe: AirframeConfig, physics_dt_s: float
    ) -> None:
        self.config = config
        self._dt = physics_dt_s
        # The controller knows the nominal airframe (what a PX4 parameter file holds),
        # not the simulated one, which randomisation may change.
        self._mass_kg = airframe.mass_kg
        self._inertia = airframe.inertia_kgm2
        self._max_motor_n = airframe.max_thrust_per_motor_n
        self._min_motor_n = airframe.idle_thrust_fraction * airframe.max_thrust_per_motor_n
        self._build_allocation(airframe)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _build_allocation(self, airframe: AirframeConfig) -> None:
        d_rows = [
            [1.0] * 4,
            [-y for _, y in airframe.motor_positions_frd_m],
            [x for x, _ in airframe.motor_positions_frd_m],
            [airframe.yaw_torque_per_thrust_m * s for s in airframe.motor_spins],
        ]
        alloc = np.linalg.pinv(np.array(d_rows))  # (4 motors, [T, tx, ty, tz])
        self._alloc_thrust = tuple(float(v) for v in alloc[:, 0])
        self._alloc_roll = tuple(float(v) for v in alloc[:, 1])
        self._alloc_pitch = tuple(float(v) for v in alloc[:, 2])
        self._alloc_yaw = tuple(float(v) for v in alloc[:, 3])

    def reset(
        self,
        mode: FlightMode = FlightMode.DISARMED,
        home_position_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw_enu_rad: float = 0.0,
        time_s: float = 0.0,
    ) -> None:
        """Start an episode in ``mode`` (``OFFBOARD`` for an airborne start)."""
        self.mode = FlightMode(mode)
        self.armed = self.mode != FlightMode.DISARMED
        self.home_ned_m = enu_to_ned_fast(*home_position_enu_m)
        self.position_drift_ned_m = (0.0, 0.0, 0.0)
        self._velocity_sp_ned = (0.0, 0.0, 0.0)
        self._yaw_rate_sp_ned = 0.0
        self._yaw_sp_ned = wrap_angle_fast(math.pi / 2.0 - yaw_enu_rad)
        self._last_setpoint_s = time_s if self.armed else -math.inf
        self._stream_start_s = time_s if self.armed else math.inf
        self._vel_int = [0.0, 0.0, 0.0]
        self._rate_int = [0.0, 0.0, 0.0]
        self._last_rate_err = [0.0, 0.0, 0.0]
        self._hold_ned: tuple[float, float, float] | None = None
        self._rtl_phase = "climb"
        self._land_detect_s = 0.0
        self.collective_thrust_n = 0.0
        self.failsafe_reason = ""
        self._auto_arm_allowed = True
        # Ground start: no horizontal or yaw control until clear of the ground.
        self._on_ground = not self.armed
        self._takeoff_down_m: float | None = None

    # ------------------------------------------------------------------ offboard link
    def receive_setpoint(
        self, time_s: float, velocity_enu_mps: tuple[float, float, float], yaw_rate_enu_radps: float
    ) -> None:
        """An offboard velocity setpoint arrived (ENU, m/s; yaw rate CCW-positive)."""
        if time_s - self._last_setpoint_s > self.config.offboard_loss_timeout_s:
            self._stream_start_s = time_s  # a new stream starts after a gap
        self._last_setpoint_s = time_s
        self._velocity_sp_ned = enu_to_ned_fast(*velocity_enu_mps)
        self._yaw_rate_sp_ned = yaw_rate_enu_to_ned(yaw_rate_enu_radps)

    def update_mode(self, time_s: float, battery_soc: float) -> None:
        """Commander logic: arming, offboard entry/loss, battery failsafes."""
        cfg = self.config
        streaming = time_s - self._last_setpoint_s <= cfg.offboard_loss_timeout_s
        stream_ready = streaming and time_s - self._stream_start_s >= cfg.offboard_entry_s - 1e-9
        mode = self.mode
        if mode == FlightMode.DISARMED:
            if stream_ready and self._auto_arm_allowed and battery_soc > cfg.battery_rtl_soc:
                self._enter(FlightMode.OFFBOARD)
                self.armed = True
            return
        if battery_soc <= cfg.battery_land_soc and mode != FlightMode.LAND:
            self.failsafe_reason = "battery_emergency"
            self._enter(FlightMode.LAND)
            return
        if battery_soc <= cfg.battery_rtl_soc and mode not in (FlightMode.RTL, FlightMode.LAND):
            self.failsafe_reason = "battery_critical"
            self._enter(FlightMode.RTL)
            return
        if mode == FlightMode.OFFBOARD and not streaming:
            self.failsafe_reason = "offboard_loss"
            action = cfg.offboard_loss_action
            self._enter({"hold": FlightMode.HOLD, "land": FlightMode.LAND,
                         "rtl": FlightMode.RTL}[action])
        elif mode == FlightMode.HOLD and self.failsafe_reason == "offboard_loss" and stream_ready:
            self.failsafe_reason = ""
            self._enter(FlightMode.OFFBOARD)

    def command(self, mode: FlightMode) -> None:
        """Switch mode on request (what a ground station or mission command does)."""
        if mode == FlightMode.DISARMED:
            self._disarm()
        elif self.armed:
            self._enter(FlightMode(mode))

    def _enter(self, mode: FlightMode) -> None:
        self.mode = mode
        self._hold_ned = None
        self._rtl_phase = "climb"
        self._land_detect_s = 0.0

    def _disarm(self) -> None:
        self.mode = FlightMode.DISARMED
        self.armed = False
        # Like PX4's auto-disarm after landing: no silent re-arm by the offboard stream.
        self._auto_arm_allowed = False
        self._on_ground = True
        self._takeoff_down_m = None
        self._vel_int = [0.0, 0.0, 0.0]
        self._rate_int = [0.0, 0.0, 0.0]

    # ------------------------------------------------------------------ inner loops
    def motor_commands(
        self,
        position_enu_m: tuple[float, float, float],
        rotation_enu_flu: tuple[float, ...],
        velocity_enu_mps: tuple[float, float, float],
        angular_velocity_world_enu_radps: tuple[float, float, float],
    ) -> tuple[float, float, float, float]:
        """One physics step of the cascade; returns the four motor thrust commands (N).

        ``rotation_enu_flu`` is the attitude matrix (row-major 9-tuple, body FLU -> world
        ENU); the angular velocity is in world axes, as PyBullet reports it.
        """
        if not self.armed:
            self.collective_thrust_n = 0.0
            return (0.0, 0.0, 0.0, 0.0)
        cfg = self.config
        dt = self._dt
        r_enu = rotation_enu_flu
        r = rotation_enu_flu_to_ned_frd_fast(r_enu)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        pn, pe, pd = enu_to_ned_fast(*position_enu_m)
        dn, de, dd = self.position_drift_ned_m
        pn, pe, pd = pn + dn, pe + de, pd + dd
        vn, ve, vd = enu_to_ned_fast(*velocity_enu_mps)
        # World-frame rates from PyBullet -> body FLU (R^T w) -> FRD.
        wx, wy, wz = angular_velocity_world_enu_radps
        p_flu = r_enu[0] * wx + r_enu[3] * wy + r_enu[6] * wz
        q_flu = r_enu[1] * wx + r_enu[4] * wy + r_enu[7] * wz
        r_flu = r_enu[2] * wx + r_enu[5] * wy + r_enu[8] * wz
        rate_p, rate_q, rate_r = p_flu, -q_flu, -r_flu
        yaw = math.atan2(r10, r00)

        # ---- outer loop: velocity setpoint for the current mode
        if self.mode == FlightMode.OFFBOARD:  # _velocity_setpoint's offboard case, inline
            vsn, vse, vsd = self._velocity_sp_ned
            yaw_rate_sp = self._yaw_rate_sp_ned
        else:
            vsn, vse, vsd, yaw_rate_sp = self._velocity_setpoint(pn, pe, pd, vn, ve, vd)
        h_speed = math.hypot(vsn, vse)
        if h_speed > cfg.max_horizontal_speed_mps:
            k = cfg.max_horizontal_speed_mps / h_speed
            vsn, vse = vsn * k, vse * k
        vsd = -cfg.max_up_speed_mps if vsd < -cfg.max_up_speed_mps else vsd
        vsd = cfg.max_down_speed_mps if vsd > cfg.max_down_speed_mps else vsd
        lim = cfg.max_yaw_rate_radps
        yaw_rate_sp = -lim if yaw_rate_sp < -lim else (lim if yaw_rate_sp > lim else yaw_rate_sp)

        # ---- velocity PID -> acceleration setpoint (NED)
        en, ee, ed = vsn - vn, vse - ve, vsd - vd
        vi = self._vel_int
        on_ground = self._on_ground
        if on_ground:
            if self._takeoff_down_m is None:
                self._takeoff_down_m = pd
            if self._takeoff_down_m - pd >= cfg.takeoff_clearance_m:
                on_ground = self._on_ground = False
        if on_ground:
            # PX4 before takeoff: no horizontal correction (a tilt on the legs would tip
            # the vehicle over) and no yaw; only the vertical loop runs.
            en = ee = 0.0
            vi[0] = vi[1] = 0.0
            an = ae = 0.0
            yaw_rate_sp = 0.0
            self._yaw_sp_ned = yaw
        else:
            an = cfg.velocity_p_xy * en + vi[0]
            ae = cfg.velocity_p_xy * ee + vi[1]
        ad = cfg.velocity_p_z * ed + vi[2]

        # ---- acceleration -> thrust direction with tilt limit (PX4 _accelerationControl)
        bzn, bze, bzd = -an, -ae, GRAVITY_MPS2
        norm = math.sqrt(bzn * bzn + bze * bze + bzd * bzd)
        bzn, bze, bzd = bzn / norm, bze / norm, bzd / norm
        tilt_limited = False
        cos_max = math.cos(cfg.max_tilt_rad)
        if bzd < cos_max:
            tilt_limited = True
            horiz = math.hypot(bzn, bze)
            sin_max = math.sin(cfg.max_tilt_rad)
            bzn, bze, bzd = bzn / horiz * sin_max, bze / horiz * sin_max, cos_max
        # Vertical thrust from the vertical acceleration, divided by the tilt.
        thrust_n = self._mass_kg * (GRAVITY_MPS2 - ad) / bzd
        t_min, t_max = 4.0 * self._min_motor_n, 4.0 * self._max_motor_n
        thrust_saturated = thrust_n <= t_min or thrust_n >= t_max
        thrust_n = t_min if thrust_n < t_min else (t_max if thrust_n > t_max else thrust_n)
        self.collective_thrust_n = thrust_n

        # Integrate only when not saturated (PX4's anti-reset-windup).
        if not tilt_limited:
            lim = cfg.max_horizontal_speed_mps
            v = vi[0] + cfg.velocity_i_xy * en * dt
            vi[0] = -lim if v < -lim else (lim if v > lim else v)
            v = vi[1] + cfg.velocity_i_xy * ee * dt
            vi[1] = -lim if v < -lim else (lim if v > lim else v)
        if not thrust_saturated:
            v, g = vi[2] + cfg.velocity_i_z * ed * dt, GRAVITY_MPS2
            vi[2] = -g if v < -g else (g if v > g else v)

        # ---- attitude setpoint from body z and yaw (PX4 bodyzToAttitude)
        yaw_sp = wrap_angle_fast(self._yaw_sp_ned + yaw_rate_sp * dt)
        # Keep the setpoint within reach so a saturated yaw does not wind up.
        yaw_err = wrap_angle_fast(yaw_sp - yaw)
        if yaw_err > 0.5 or yaw_err < -0.5:
            yaw_sp = wrap_angle_fast(yaw + _limit(yaw_err, 0.5))
        self._yaw_sp_ned = yaw_sp
        ycn, yce = -math.sin(yaw_sp), math.cos(yaw_sp)
        # x_b = y_c x z_b
        bxn = yce * bzd
        bxe = -ycn * bzd
        bxd = ycn * bze - yce * bzn
        n = math.sqrt(bxn * bxn + bxe * bxe + bxd * bxd)
        bxn, bxe, bxd = bxn / n, bxe / n, bxd / n
        # y_b = z_b x x_b
        byn = bze * bxd - bzd * bxe
        bye = bzd * bxn - bzn * bxd
        byd = bzn * bxe - bze * bxn
        qsx, qsy, qsz, qsw = rotation_matrix_to_quat_fast(
            (bxn, byn, bzn, bxe, bye, bze, bxd, byd, bzd)
        )
        qx, qy, qz, qw = rotation_matrix_to_quat_fast(r)

        # ---- attitude P on the quaternion error q_e = q^-1 * q_sp (body frame)
        ex = qw * qsx - qx * qsw - qy * qsz + qz * qsy
        ey = qw * qsy + qx * qsz - qy * qsw - qz * qsx
        ez = qw * qsz - qx * qsy + qy * qsx - qz * qsw
        ew = qw * qsw + qx * qsx + qy * qsy + qz * qsz
        s = 2.0 if ew >= 0.0 else -2.0
        kp_rp, kp_y = cfg.attitude_p_roll_pitch, cfg.attitude_p_yaw
        # Yaw-rate feed-forward about the world down axis, expressed in the body frame.
        p_sp = s * kp_rp * ex + r20 * yaw_rate_sp
        q_sp = s * kp_rp * ey + r21 * yaw_rate_sp
        r_sp = s * kp_y * ez + r22 * yaw_rate_sp
        lim = cfg.max_rate_roll_pitch_radps
        p_sp = -lim if p_sp < -lim else (lim if p_sp > lim else p_sp)
        q_sp = -lim if q_sp < -lim else (lim if q_sp > lim else q_sp)
        lim = cfg.max_rate_yaw_radps
        r_sp = -lim if r_sp < -lim else (lim if r_sp > lim else r_sp)

        # ---- body-rate PID -> torque (FRD)
        e0, e1, e2 = p_sp - rate_p, q_sp - rate_q, r_sp - rate_r
        ri, le = self._rate_int, self._last_rate_err
        kd = cfg.rate_d_roll_pitch / dt
        jx, jy, jz = self._inertia
        tx = jx * (cfg.rate_p_roll_pitch * e0 + ri[0] + kd * (e0 - le[0]))
        ty = jy * (cfg.rate_p_roll_pitch * e1 + ri[1] + kd * (e1 - le[1]))
        tz = jz * (cfg.rate_p_yaw * e2 + ri[2])
        le[0], le[1], le[2] = e0, e1, e2
        v = ri[0] + cfg.rate_i_roll_pitch * e0 * dt
        ri[0] = -5.0 if v < -5.0 else (5.0 if v > 5.0 else v)
        v = ri[1] + cfg.rate_i_roll_pitch * e1 * dt
        ri[1] = -5.0 if v < -5.0 else (5.0 if v > 5.0 else v)
        v = ri[2] + cfg.rate_i_yaw * e2 * dt
        ri[2] = -5.0 if v < -5.0 else (5.0 if v > 5.0 else v)

        if self.mode == FlightMode.OFFBOARD:  # _update_land_detector's offboard case
            self._land_detect_s = 0.0
        else:
            self._update_land_detector(vd)
        return self._mix(thrust_n, tx, ty, tz)

    def _velocity_setpoint(
        self, pn: float, pe: float, pd: float, vn: float, ve: float, vd: float
    ) -> tuple[float, float, float, float]:
        cfg = self.config
        mode = self.mode
        if mode == FlightMode.OFFBOARD:
            vsn, vse, vsd = self._velocity_sp_ned
            return vsn, vse, vsd, self._yaw_rate_sp_ned
        if self._hold_ned is None:
            self._hold_ned = (pn, pe, pd)
        hn, he, hd = self._hold_ned
        if mode == FlightMode.HOLD:
            return (cfg.position_p_xy * (hn - pn), cfg.position_p_xy * (he - pe),
                    cfg.position_p_z * (hd - pd), 0.0)
        if mode == FlightMode.LAND:
            return (cfg.position_p_xy * (hn - pn), cfg.position_p_xy * (he - pe),
                    cfg.land_speed_mps, 0.0)
        # RTL: climb to the return altitude, fly home, then land there.
        home_n, home_e, home_d = self.home_ned_m
        rtl_d = min(hd, home_d - cfg.rtl_altitude_m)
        if self._rtl_phase == "climb":
            if pd - rtl_d < 0.5:
                self._rtl_phase = "return"
            return (cfg.position_p_xy * (hn - pn), cfg.position_p_xy * (he - pe),
                    cfg.position_p_z * (rtl_d - pd), 0.0)
        dn, de = home_n - pn, home_e - pe
        dist = math.hypot(dn, de)
        if self._rtl_phase == "return" and dist < 0.5:
            self._rtl_phase = "land"
        if self._rtl_phase == "return":
            speed = min(cfg.rtl_speed_mps, cfg.position_p_xy * dist)
            return (speed * dn / dist, speed * de / dist,
                    cfg.position_p_z * (rtl_d - pd), 0.0)
        return (cfg.position_p_xy * dn, cfg.position_p_xy * de, cfg.land_speed_mps, 0.0)

    def _update_land_detector(self, vd: float) -> None:
        # PX4's land detector, reduced to its core: commanded thrust near idle and no
        # vertical motion for a while means the ground is holding the vehicle.
        landing = self.mode == FlightMode.LAND or (
            self.mode == FlightMode.RTL and self._rtl_phase == "land"
        )
        low_thrust = self.collective_thrust_n < 0.35 * self._mass_kg * GRAVITY_MPS2
        if landing and low_thrust and abs(vd) < 0.2:
            self._land_detect_s += self._dt
            if self._land_detect_s >= self.config.land_detect_time_s:
                self._disarm()
        else:
            self._land_detect_s = 0.0

    def _mix(
        self, thrust_n: float, tx: float, ty: float, tz: float
    ) -> tuple[float, float, float, float]:
        # Unrolled over the four motors (this runs 240 times per simulated second); the
        # arithmetic is the loop's, term for term.
        t_min, t_max = self._min_motor_n, self._max_motor_n
        at, ar, ap, ay = self._alloc_thrust, self._alloc_roll, self._alloc_pitch, self._alloc_yaw
        rp0 = ar[0] * tx + ap[0] * ty
        rp1 = ar[1] * tx + ap[1] * ty
        rp2 = ar[2] * tx + ap[2] * ty
        rp3 = ar[3] * tx + ap[3] * ty
        lo = min(rp0, rp1, rp2, rp3)
        hi = max(rp0, rp1, rp2, rp3)
        span = t_max - t_min
        if hi - lo > span:
            # Not even roll/pitch fit: scale them down and centre them in the range.
            k = span / (hi - lo)
            rp0, rp1, rp2, rp3 = rp0 * k, rp1 * k, rp2 * k, rp3 * k
        # Attitude before collective thrust: shift thrust so roll/pitch fit.
        s0 = at[0] * thrust_n + rp0
        s1 = at[1] * thrust_n + rp1
        s2 = at[2] * thrust_n + rp2
        s3 = at[3] * thrust_n + rp3
        top = max(s0, s1, s2, s3)
        bottom = min(s0, s1, s2, s3)
        shift = 0.0
        if top > t_max:
            shift = t_max - top
        elif bottom < t_min:
            shift = t_min - bottom
        out = (s0 + shift, s1 + shift, s2 + shift, s3 + shift)
        # Yaw gets the headroom that is left.
        k = 1.0
        for i in range(4):
            y = ay[i] * tz
            if y > 0.0 and out[i] + y > t_max:
                k = min(k, max(0.0, (t_max - out[i]) / y))
            elif y < 0.0 and out[i] + y < t_min:
                k = min(k, max(0.0, (t_min - out[i]) / y))
        return (
            out[0] + k * ay[0] * tz,
            out[1] + k * ay[1] * tz,
            out[2] + k * ay[2] * tz,
            out[3] + k * ay[3] * tz,
        )
