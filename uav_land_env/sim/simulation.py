"""The physics side of the environment: world, airframe, autopilot, rover and battery.

:class:`Simulation` steps them together and answers named questions about the physical
state (``drone_position_m``, ``drone_velocity_mps``, ``drone_rotation()``,
``pad_pose()``, ``pad_offset_xy()``, ``contact``), in the dm_control manner: the task
(``env.py``) reads these queries to build observations, rewards and terminations, and
never touches PyBullet itself. Code outside the environment reads the truth through
``MovingPadLandingEnv.truth()``.

The inner loop runs at the physics rate and is written with plain floats: it is the
hot path of the whole benchmark (12 iterations per agent step at 240/20 Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uav_land_env.frames import quat_to_rotation_matrix_fast, rotation_z
from uav_land_env.sim.airframe import Airframe, AirframeConfig
from uav_land_env.sim.autopilot import GRAVITY_MPS2, Autopilot, FlightMode
from uav_land_env.sim.battery import Battery
from uav_land_env.sim.rover import Rover
from uav_land_env.sim.wind import WindField
from uav_land_env.sim.world import RoverGeometry, World

if TYPE_CHECKING:  # config imports the sim's parameter classes; avoid the cycle at runtime
    from uav_land_env.config import EnvConfig
    from uav_land_env.sim.rover import RoverConfig

# Within this height of the highest surface the drone can touch, contacts are checked at
# every physics step (first-contact speed matters); higher up, never.
_CONTACT_CHECK_HEIGHT_M = 0.3
# Within this box around the rover its body is moved at every physics step (a landing
# drone must feel the moving roof); farther away once per control step is enough.
_ROVER_SYNC_HORIZONTAL_M = 3.0
_ROVER_SYNC_VERTICAL_M = 1.0


@dataclass
class ContactState:
    """What the drone is touching, updated at every physics step near a surface.

    Attributes:
        surface: ``"none"``, ``"pad"``, ``"roof"`` (rover outside the pad) or ``"ground"``.
        duration_s: time in continuous contact with that surface.
        impact_speed_mps: relative speed at the first instant of the current contact.
        body_contact: a part other than the landing feet touched something this episode.
        max_impact_speed_mps: largest first-contact speed this episode.
    """

    surface: str = "none"
    duration_s: float = 0.0
    impact_speed_mps: float = 0.0
    body_contact: bool = False
    max_impact_speed_mps: float = 0.0


class Simulation:
    """One drone and one rover in their own PyBullet world."""

    def __init__(self, config: EnvConfig, gui: bool = False) -> None:
        self.config = config
        sim = config.sim
        self.physics_dt_s = sim.physics_dt_s
        self.control_dt_s = sim.control_dt_s
        self.substeps = sim.substeps
        self.geometry = RoverGeometry(
            roof_size_m=config.rover.roof_size_m,
            roof_height_m=config.rover.roof_height_m,
            pad_size_m=config.bundle.pad_size_m,
        )
        self.world = World(config.airframe, self.geometry, self.physics_dt_s,
                           sim.solver_iterations, gui=gui)
        self.airframe_config = config.airframe
        self.airframe = Airframe(config.airframe, self.physics_dt_s)
        self.autopilot = Autopilot(config.autopilot, config.airframe, self.physics_dt_s)
        self.battery = Battery(config.battery, config.airframe.hover_thrust_n)
        self.rover = Rover()
        self.wind = WindField(config.wind)
        # Calm configurations never touch the wind model: the hot loop stays as it was.
        self._wind_active = not config.wind.is_calm
        self.wind_velocity_enu_mps = (0.0, 0.0, 0.0)
        a = config.airframe
        self._mass = a.mass_kg
        self._drag_lin = a.drag_linear_ns_per_m
        self._drag_quad = a.drag_quadratic_ns2_per_m2
        self._angular_drag = a.angular_drag_nms_per_rad
        self._foot_threshold_body_z = -(a.leg_length_m - 2.0 * a.foot_radius_m) - 0.005
        self._leg_length = a.leg_length_m
        self._landing_height = self.geometry.landing_height_m
        self._pad_half = (config.bundle.pad_size_m[0] / 2, config.bundle.pad_size_m[1] / 2)
        self.time_s = 0.0
        self.contact = ContactState()

    # ------------------------------------------------------------------ episode
    def reset_rover(self, rng: np.random.Generator, episode_duration_s: float,
                    rover_config: RoverConfig | None = None) -> None:
        """First half of a reset: draw the rover's trajectory for the new episode."""
        self.time_s = 0.0
        self.rover.reset(rover_config or self.config.rover, rng, episode_duration_s)

    def reset_drone(
        self,
        drone_position_m: tuple[float, float, float],
        drone_yaw_rad: float,
        drone_velocity_mps: tuple[float, float, float],
        airborne: bool,
    ) -> None:
        """Second half of a reset: restore the world and place the drone (and rover)."""
        half = 0.5 * drone_yaw_rad
        quat = (0.0, 0.0, math.sin(half), math.cos(half))
        self.world.reset(
            drone_position_m, quat, drone_velocity_mps,
            self.rover.position_m, self.rover.yaw_rad, self.rover.velocity_mps,
            self.rover.yaw_rate_radps,
        )
        self.battery.reset()
        hover_per_motor = self.airframe_config.hover_thrust_n / 4.0
        self.airframe.reset(hover_per_motor if airborne else 0.0)
        self.autopilot.reset(
            FlightMode.OFFBOARD if airborne else FlightMode.DISARMED,
            home_position_enu_m=(0.0, 0.0, 0.0),
            yaw_enu_rad=drone_yaw_rad,
            time_s=0.0,
        )
        self.contact = ContactState()
        self._read_drone_state()

    def reset_wind(self, rng: np.random.Generator) -> None:
        """After :meth:`reset_drone`: draw the episode's wind from its own generator."""
        if self._wind_active:
            self.wind.reset(rng, self.drone_position_m[2])
            self.wind_velocity_enu_mps = self.wind.velocity_enu_mps
        else:
            self.wind_velocity_enu_mps = (0.0, 0.0, 0.0)

    def set_airframe(self, airframe: AirframeConfig) -> None:
        """Fly ``airframe`` (a domain-randomised one) from the next :meth:`reset_drone` on.

        Mass and inertia go to the existing PyBullet body (``changeDynamics``); motors and
        drag are cheap Python objects and are rebuilt. The autopilot keeps the nominal
        airframe it was built with, as a PX4 parameter file would.
        """
        self.airframe_config = airframe
        self.airframe = Airframe(airframe, self.physics_dt_s)
        self._mass = airframe.mass_kg
        self._drag_lin = airframe.drag_linear_ns_per_m
        self._drag_quad = airframe.drag_quadratic_ns2_per_m2
        world = self.world
        world.client.changeDynamics(world.drone_id, -1, mass=airframe.mass_kg,
                                    localInertiaDiagonal=list(airframe.inertia_kgm2))

    # ------------------------------------------------------------------ stepping
    def advance(self) -> None:
        """Advance one control step (``substeps`` physics steps)."""
        w = self.world
        get_pose, get_vel = w.get_drone_pose, w.get_drone_velocity
        apply_wrench, step = w.apply_drone_wrench, w.step_simulation
        ap, af, rover = self.autopilot, self.airframe, self.rover
        dt = self.physics_dt_s
        mass = self._mass
        cl, cq, ca = self._drag_lin, self._drag_quad, self._angular_drag
        wind_x, wind_y, wind_z = self.wind_velocity_enu_mps
        weight = mass * GRAVITY_MPS2
        contact_height = self._landing_height + _CONTACT_CHECK_HEIGHT_M
        for _ in range(self.substeps):
            pos, quat = get_pose()
            vel, omega = get_vel()
            r = quat_to_rotation_matrix_fast(*quat)
            commands = ap.motor_commands(pos, r, vel, omega)
            af.step_motors(commands)
            thrust, tx, ty, tz = af.body_wrench_flu()
            # Air-relative velocity in body axes -> drag (linear + quadratic per axis).
            ax, ay, az = vel[0] - wind_x, vel[1] - wind_y, vel[2] - wind_z
            bx = r[0] * ax + r[3] * ay + r[6] * az
            by = r[1] * ax + r[4] * ay + r[7] * az
            bz = r[2] * ax + r[5] * ay + r[8] * az
            fbx = -(cl[0] + cq[0] * abs(bx)) * bx
            fby = -(cl[1] + cq[1] * abs(by)) * by
            fbz = thrust - (cl[2] + cq[2] * abs(bz)) * bz
            force = (
                r[0] * fbx + r[1] * fby + r[2] * fbz,
                r[3] * fbx + r[4] * fby + r[5] * fbz,
                r[6] * fbx + r[7] * fby + r[8] * fbz - weight,
            )
            torque = (
                r[0] * tx + r[1] * ty + r[2] * tz - ca * omega[0],
                r[3] * tx + r[4] * ty + r[5] * tz - ca * omega[1],
                r[6] * tx + r[7] * ty + r[8] * tz - ca * omega[2],
            )
            apply_wrench(force, torque, pos)
            rover.step(dt)
            feet_z = pos[2] - self._leg_length
            near_rover = (
                feet_z < self._landing_height + _ROVER_SYNC_VERTICAL_M
                and abs(pos[0] - rover.position_m[0]) < _ROVER_SYNC_HORIZONTAL_M
                and abs(pos[1] - rover.position_m[1]) < _ROVER_SYNC_HORIZONTAL_M
            )
            if near_rover:
                w.set_rover(rover.position_m, rover.yaw_rad, rover.velocity_mps,
                            rover.yaw_rate_radps)
            step()
            self.time_s += dt
            if feet_z < contact_height:
                self._update_contact(pos, r, vel, dt)
            elif self.contact.surface != "none":
                self.contact.surface = "none"
                self.contact.duration_s = 0.0
        w.set_rover(rover.position_m, rover.yaw_rad, rover.velocity_mps, rover.yaw_rate_radps)
        self.battery.drain(af.motor_thrusts_n, self.control_dt_s)
        self._read_drone_state()
        if self._wind_active:
            # Held over the next control step's substeps (the wind model's own rate).
            self.wind_velocity_enu_mps = self.wind.step(self.control_dt_s,
                                                        self.drone_position_m[2])

    def _update_contact(self, pos, r, vel_before, dt: float) -> None:
        points = self.world.drone_contacts()
        c = self.contact
        if not points:
            c.surface = "none"
            c.duration_s = 0.0
            return
        rover_id, ground_id = self.world.rover_id, self.world.ground_id
        surface = "none"
        for point in points:
            body_b, contact_pos = point[2], point[5]
            dx, dy, dz = (contact_pos[0] - pos[0], contact_pos[1] - pos[1],
                          contact_pos[2] - pos[2])
            body_z = r[2] * dx + r[5] * dy + r[8] * dz
            if body_z > self._foot_threshold_body_z:
                c.body_contact = True
            if body_b == rover_id:
                surface = "pad" if self._over_pad(pos) else "roof"
            elif body_b == ground_id and surface == "none":
                surface = "ground"
        if surface == "none":
            return
        if c.surface == "none":
            vx, vy, vz = vel_before
            if surface in ("pad", "roof"):
                rvx, rvy = self.rover.velocity_mps
                vx, vy = vx - rvx, vy - rvy
            c.impact_speed_mps = math.sqrt(vx * vx + vy * vy + vz * vz)
            c.max_impact_speed_mps = max(c.max_impact_speed_mps, c.impact_speed_mps)
            c.duration_s = 0.0
        c.surface = surface
        c.duration_s += dt

    def _over_pad(self, drone_pos) -> bool:
        x, y = self.pad_offset_xy(drone_pos)
        return abs(x) <= self._pad_half[0] and abs(y) <= self._pad_half[1]

    # ------------------------------------------------------------------ queries
    def _read_drone_state(self) -> None:
        pos, quat = self.world.get_drone_pose()
        vel, omega = self.world.get_drone_velocity()
        self.drone_position_m = pos
        self.drone_quaternion_xyzw = quat
        self.drone_velocity_mps = vel
        self.drone_angular_velocity_world_radps = omega

    def drone_rotation(self) -> np.ndarray:
        """Attitude matrix body FLU -> world ENU."""
        return np.array(quat_to_rotation_matrix_fast(*self.drone_quaternion_xyzw)).reshape(3, 3)

    def drone_body_rates_radps(self) -> np.ndarray:
        """Angular velocity in body FLU axes."""
        return self.drone_rotation().T @ np.asarray(self.drone_angular_velocity_world_radps)

    def pad_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(origin_world_m, R_world_pad)`` of the pad frame (landing point, x forward)."""
        x, y = self.rover.position_m
        return np.array([x, y, self._landing_height]), rotation_z(self.rover.yaw_rad)

    def pad_offset_xy(self, point_world) -> tuple[float, float]:
        """Horizontal offset of a world point from the landing point, in pad axes."""
        x, y = self.rover.position_m
        yaw = self.rover.yaw_rad
        dx, dy = point_world[0] - x, point_world[1] - y
        c, s = math.cos(yaw), math.sin(yaw)
        return (c * dx + s * dy, -s * dx + c * dy)

    def tilt_rad(self) -> float:
        """Angle between body up and world up."""
        qx, qy = self.drone_quaternion_xyzw[0], self.drone_quaternion_xyzw[1]
        return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))

    def close(self) -> None:
        self.world.close()
