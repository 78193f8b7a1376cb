"""The x500-class quadrotor airframe: motors, rotor torques, drag, geometry.

The airframe turns four motor thrust commands into the body wrench that the world applies
to the PyBullet body. Motor thrust follows its command through a first-order lag (the
rotor's spin-up), each rotor adds a reaction yaw torque proportional to its thrust, and
the body feels linear plus quadratic drag on its air-relative velocity.

Motor layout follows PX4's ``quad_x`` airframe in the body FRD frame (x forward,
y right, z down): motor 1 front-right (CCW), 2 rear-left (CCW), 3 front-left (CW),
4 rear-right (CW). The same table feeds the autopilot's mixer, so the two can never
disagree about signs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uav_land_env.validation import (
    check_range,
    check_vector,
)

# (x_sign, y_sign, spin) per motor in FRD; spin +1 = CCW seen from above, whose reaction
# torque on the body is clockwise from above, i.e. positive about the FRD z (down) axis.
QUAD_X_LAYOUT: tuple[tuple[float, float, float], ...] = (
    (1.0, 1.0, 1.0),
    (-1.0, -1.0, 1.0),
    (1.0, -1.0, -1.0),
    (-1.0, 1.0, -1.0),
)


@dataclass(frozen=True)
class AirframeConfig:
    """Physical parameters of the quadrotor (defaults: a Holybro x500-class frame).

    Attributes:
        mass_kg: take-off mass.
        arm_length_m: distance from the centre to each motor (X layout, 45 deg arms).
        inertia_kgm2: principal moments of inertia about body x, y, z.
        max_thrust_per_motor_n: thrust of one motor at full command.
        idle_thrust_fraction: thrust fraction an armed motor never goes below.
        motor_time_constant_s: first-order lag of thrust behind its command.
        yaw_torque_per_thrust_m: rotor drag torque per newton of thrust.
        drag_linear_ns_per_m: linear drag coefficients along body x, y, z.
        drag_quadratic_ns2_per_m2: quadratic drag coefficients along body x, y, z.
        angular_drag_nms_per_rad: rotational damping about each body axis.
        body_half_extents_m: collision box of the central body (FLU half sizes).
        leg_offset_m: (x, y) of the four landing-foot contacts from the centre.
        leg_length_m: height of the body centre above the feet when landed.
        foot_radius_m: radius of each landing-foot sphere.
    """

    mass_kg: float = 2.0
    arm_length_m: float = 0.25
    inertia_kgm2: tuple[float, float, float] = (0.022, 0.022, 0.040)
    max_thrust_per_motor_n: float = 10.0
    idle_thrust_fraction: float = 0.03
    motor_time_constant_s: float = 0.03
    yaw_torque_per_thrust_m: float = 0.016
    drag_linear_ns_per_m: tuple[float, float, float] = (0.25, 0.25, 0.35)
    drag_quadratic_ns2_per_m2: tuple[float, float, float] = (0.08, 0.08, 0.12)
    angular_drag_nms_per_rad: float = 0.002
    body_half_extents_m: tuple[float, float, float] = (0.12, 0.12, 0.05)
    leg_offset_m: tuple[float, float] = (0.14, 0.14)
    leg_length_m: float = 0.20
    foot_radius_m: float = 0.02

    def __post_init__(self) -> None:
        check_range("airframe.mass_kg", self.mass_kg, 0.2, 50.0)
        check_range("airframe.arm_length_m", self.arm_length_m, 0.05, 2.0)
        check_vector("airframe.inertia_kgm2", self.inertia_kgm2, 3, 1e-5, 10.0)
        check_range("airframe.max_thrust_per_motor_n", self.max_thrust_per_motor_n, 0.5, 500.0)
        check_range("airframe.idle_thrust_fraction", self.idle_thrust_fraction, 0.0, 0.2)
        check_range("airframe.motor_time_constant_s", self.motor_time_constant_s, 0.0, 0.5)
        check_range("airframe.yaw_torque_per_thrust_m", self.yaw_torque_per_thrust_m, 0.0, 0.2)
        check_vector("airframe.drag_linear_ns_per_m", self.drag_linear_ns_per_m, 3, 0.0, 100.0)
        check_vector(
            "airframe.drag_quadratic_ns2_per_m2", self.drag_quadratic_ns2_per_m2, 3, 0.0, 100.0
        )
        check_range("airframe.angular_drag_nms_per_rad", self.angular_drag_nms_per_rad, 0.0, 1.0)
        check_vector("airframe.body_half_extents_m", self.body_half_extents_m, 3, 0.01, 2.0)
        check_vector("airframe.leg_offset_m", self.leg_offset_m, 2, 0.0, 2.0)
        check_range("airframe.leg_length_m", self.leg_length_m, 0.05, 1.0)
        check_range("airframe.foot_radius_m", self.foot_radius_m, 0.001, 0.2)
        if self.leg_length_m <= self.body_half_extents_m[2] + self.foot_radius_m:
            raise ValueError(
                "airframe.leg_length_m must exceed airframe.body_half_extents_m[2] + "
                "airframe.foot_radius_m so that the feet reach below the body; got "
                f"{self.leg_length_m:g} <= {self.body_half_extents_m[2]:g} + "
                f"{self.foot_radius_m:g}"
            )
        weight_n = self.mass_kg * 9.81
        if 4.0 * self.max_thrust_per_motor_n < 1.2 * weight_n:
            raise ValueError(
                "airframe.max_thrust_per_motor_n is too small to fly airframe.mass_kg = "
                f"{self.mass_kg:g} kg: 4 motors give {4 * self.max_thrust_per_motor_n:g} N for "
                f"a weight of {weight_n:.1f} N (need a thrust-to-weight ratio of at least 1.2)"
            )

    @property
    def motor_positions_frd_m(self) -> tuple[tuple[float, float], ...]:
        """(x, y) of each motor in FRD, in PX4 order."""
        d = self.arm_length_m / math.sqrt(2.0)
        return tuple((sx * d, sy * d) for sx, sy, _ in QUAD_X_LAYOUT)

    @property
    def motor_spins(self) -> tuple[float, ...]:
        """+1 for CCW motors, -1 for CW motors, PX4 order."""
        return tuple(spin for _, _, spin in QUAD_X_LAYOUT)

    @property
    def hover_thrust_n(self) -> float:
        """Total thrust that balances the weight."""
        return self.mass_kg * 9.81


class Airframe:
    """Motor states and the body wrench they produce.

    Call :meth:`step_motors` once per physics step with the mixer's thrust commands; read
    :meth:`body_wrench_flu` for the force and torque to apply.
    """

    def __init__(self, config: AirframeConfig, physics_dt_s: float) -> None:
        self.config = config
        self._max_n = config.max_thrust_per_motor_n
        tau = config.motor_time_constant_s
        # Exact discretisation of the first-order lag, so that the response does not
        # depend on the physics rate.
        self._alpha = 1.0 if tau <= 0.0 else 1.0 - math.exp(-physics_dt_s / tau)
        positions = config.motor_positions_frd_m
        spins = config.motor_spins
        km = config.yaw_torque_per_thrust_m
        # Torque per newton of each motor, FRD: thrust along -z gives tau = r x (0, 0, -T).
        self._roll_arm = tuple(-y for _, y in positions)
        self._pitch_arm = tuple(x for x, _ in positions)
        self._yaw_arm = tuple(km * s for s in spins)
        self.motor_thrusts_n = [0.0, 0.0, 0.0, 0.0]

    def reset(self, thrust_per_motor_n: float = 0.0) -> None:
        """Set every motor to ``thrust_per_motor_n`` (e.g. hover for an airborne start)."""
        self.motor_thrusts_n = [thrust_per_motor_n] * 4

    def step_motors(self, commands_n: tuple[float, float, float, float] | list[float]) -> None:
        """Advance the motor lag by one physics step towards the (saturated) commands."""
        a, m = self._alpha, self._max_n
        t = self.motor_thrusts_n
        c0, c1, c2, c3 = commands_n
        # Unrolled over the four motors (240 times per simulated second).
        c0 = 0.0 if c0 < 0.0 else (m if c0 > m else c0)
        c1 = 0.0 if c1 < 0.0 else (m if c1 > m else c1)
        c2 = 0.0 if c2 < 0.0 else (m if c2 > m else c2)
        c3 = 0.0 if c3 < 0.0 else (m if c3 > m else c3)
        t[0] += a * (c0 - t[0])
        t[1] += a * (c1 - t[1])
        t[2] += a * (c2 - t[2])
        t[3] += a * (c3 - t[3])

    def body_wrench_flu(self) -> tuple[float, float, float, float]:
        """``(thrust_n, torque_x, torque_y, torque_z)`` in body FLU from the motor thrusts.

        The thrust acts along body +z (FLU up); torques are about the centre of mass.
        """
        t0, t1, t2, t3 = self.motor_thrusts_n
        r, p, y = self._roll_arm, self._pitch_arm, self._yaw_arm
        tx_frd = r[0] * t0 + r[1] * t1 + r[2] * t2 + r[3] * t3
        ty_frd = p[0] * t0 + p[1] * t1 + p[2] * t2 + p[3] * t3
        tz_frd = y[0] * t0 + y[1] * t1 + y[2] * t2 + y[3] * t3
        # FRD -> FLU flips y and z (frames.flu_to_frd_fast), inlined for the hot loop.
        return (t0 + t1 + t2 + t3, tx_frd, -ty_frd, -tz_frd)

    def total_thrust_n(self) -> float:
        """Sum of the four motor thrusts."""
        t = self.motor_thrusts_n
        return t[0] + t[1] + t[2] + t[3]
