"""The PyBullet world of one environment: ground, drone and rover bodies.

Each :class:`World` owns its own physics client (``DIRECT``, or the GUI for
``render_mode="human"``), so many environments in one process never share state. Bodies
are created once; :meth:`World.reset` restores the saved initial state (which also clears
cached contacts, so an episode replays exactly) and then places the bodies in place.

World gravity is zero on purpose: the drone's weight is applied with its other forces,
and the rover is a heavy kinematic body whose pose and velocity are imposed every step
(so that the pad carries a landed drone along through friction, as a real roof does).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def _quiet_native_output() -> Iterator[None]:
    """Silence what PyBullet's C code prints on import and connect ("argv[0]=", the build
    time): it lands in the middle of progress bars and CLI tables."""
    streams = []
    for stream in (sys.stdout, sys.stderr):
        try:
            streams.append(stream.fileno())
            stream.flush()
        except (AttributeError, OSError, ValueError):  # no real file behind it
            pass
    saved = [os.dup(fd) for fd in streams]
    try:
        with open(os.devnull, "w") as devnull:
            for fd in streams:
                os.dup2(devnull.fileno(), fd)
            yield
    finally:
        # C stdio buffers what it printed; flush it into /dev/null before restoring.
        with contextlib.suppress(Exception):
            ctypes.CDLL(None).fflush(None)
        for fd, copy in zip(streams, saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


with _quiet_native_output():
    import pybullet as p  # noqa: E402
    from pybullet_utils.bullet_client import BulletClient  # noqa: E402

from uav_land_env.pad_geometry import (  # noqa: E402
    DEFAULT_ASSET_DIR,
    PAD_OBJ_FILE,
    PAD_TEXTURE_FILE,
    PAD_THICKNESS_M,
    ROVER_CHASSIS_CLEARANCE_M,
    RoverGeometry,
)
from uav_land_env.sim.airframe import AirframeConfig  # noqa: E402

__all__ = ["FRICTION", "PAD_THICKNESS_M", "ROVER_CHASSIS_CLEARANCE_M", "ROVER_MASS_KG",
           "RoverGeometry", "World"]

ROVER_MASS_KG = 400.0
FRICTION = 1.0


class World:
    """PyBullet bodies and the handful of calls the simulation makes every physics step."""

    def __init__(
        self,
        airframe: AirframeConfig,
        rover: RoverGeometry,
        physics_dt_s: float,
        solver_iterations: int = 10,
        gui: bool = False,
    ) -> None:
        self.gui = gui
        # The GUI's messages (a missing display, say) must stay visible.
        quiet = contextlib.nullcontext() if gui else _quiet_native_output()
        with quiet:
            self.client = BulletClient(connection_mode=p.GUI if gui else p.DIRECT)
        cid = self.client._client
        self.client_id = cid
        self.airframe = airframe
        self.rover_geometry = rover
        self.client.setGravity(0.0, 0.0, 0.0)
        self.client.setTimeStep(physics_dt_s)
        self.client.setPhysicsEngineParameter(
            numSolverIterations=solver_iterations, deterministicOverlappingPairs=1
        )
        if gui:
            self.client.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
        self.ground_id = self._make_ground()
        self.drone_id = self._make_drone(airframe)
        self.rover_id = self._make_rover(rover)
        # The rover flies over the ground in the physics (zero gravity); it must not
        # collide with it, only with the drone.
        for link in (-1, 0):
            self.client.setCollisionFilterPair(self.rover_id, self.ground_id, link, -1, 0)
        self._initial_state = self.client.saveState()
        # Hot-path calls bound once: BulletClient's attribute lookup builds a partial on
        # every call, which costs more than the call itself at 240 Hz.
        kw = {"physicsClientId": cid}
        self.get_drone_pose = functools.partial(
            p.getBasePositionAndOrientation, self.drone_id, **kw
        )
        self.get_drone_velocity = functools.partial(p.getBaseVelocity, self.drone_id, **kw)
        self._apply_force = functools.partial(p.applyExternalForce, self.drone_id, -1, **kw)
        self._apply_torque = functools.partial(p.applyExternalTorque, self.drone_id, -1, **kw)
        self._reset_rover_pose = functools.partial(
            p.resetBasePositionAndOrientation, self.rover_id, **kw
        )
        self._reset_rover_velocity = functools.partial(p.resetBaseVelocity, self.rover_id, **kw)
        self.step_simulation = functools.partial(p.stepSimulation, **kw)
        self.drone_contacts = functools.partial(p.getContactPoints, self.drone_id, **kw)
        self._closed = False

    # ------------------------------------------------------------------ bodies
    def _make_ground(self) -> int:
        c = self.client
        shape = c.createCollisionShape(p.GEOM_PLANE)
        # A thin box rather than a visual plane, which PyBullet cannot draw.
        visual = c.createVisualShape(
            p.GEOM_BOX, halfExtents=[1000.0, 1000.0, 0.005], visualFramePosition=[0, 0, -0.005],
            rgbaColor=[0.45, 0.55, 0.4, 1.0],
        )
        ground = c.createMultiBody(0.0, shape, visual)
        c.changeDynamics(ground, -1, lateralFriction=FRICTION)
        return ground

    def _make_drone(self, a: AirframeConfig) -> int:
        c = self.client
        hx, hy, hz = a.body_half_extents_m
        lx, ly = a.leg_offset_m
        foot_z = -(a.leg_length_m - a.foot_radius_m)
        feet = [(sx * lx, sy * ly, foot_z) for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
        collision = c.createCollisionShapeArray(
            [p.GEOM_BOX] + [p.GEOM_SPHERE] * 4,
            halfExtents=[[hx, hy, hz]] + [[0.0, 0.0, 0.0]] * 4,
            radii=[0.0] + [a.foot_radius_m] * 4,
            collisionFramePositions=[[0.0, 0.0, 0.0]] + feet,
        )
        arm = a.arm_length_m
        arm_visuals = []
        for angle in (math.pi / 4, -math.pi / 4):
            arm_visuals.append(((arm, 0.015, 0.01), (0.0, 0.0, 0.0), (0.0, 0.0, angle)))
        shapes, extents, radii, lengths, positions, orientations, colours = (
            [], [], [], [], [], [], []
        )
        def add(shape, pos, orn=(0.0, 0.0, 0.0), ext=(0, 0, 0), r=0.0, length=0.0,
                rgba=(0.15, 0.15, 0.15, 1.0)):  # fmt: skip
            shapes.append(shape)
            extents.append(list(ext))
            radii.append(r)
            lengths.append(length)
            positions.append(list(pos))
            orientations.append(list(p.getQuaternionFromEuler(orn)))
            colours.append(list(rgba))

        add(p.GEOM_BOX, (0, 0, 0), ext=(hx, hy, hz), rgba=(0.2, 0.2, 0.25, 1))
        for ext, pos, orn in arm_visuals:
            add(p.GEOM_BOX, pos, orn, ext=ext)
        d = arm / math.sqrt(2.0)
        for sx, sy in ((1, 1), (-1, -1), (1, -1), (-1, 1)):
            add(p.GEOM_CYLINDER, (sx * d, sy * d, hz + 0.01), r=0.12, length=0.005,
                rgba=(0.7, 0.7, 0.75, 0.6))
        for fx, fy, fz in feet:
            leg_h = a.leg_length_m - hz
            add(p.GEOM_CYLINDER, (fx, fy, -hz - leg_h / 2), r=0.008, length=leg_h)
            add(p.GEOM_SPHERE, (fx, fy, fz), r=a.foot_radius_m, rgba=(0.9, 0.4, 0.1, 1))
        visual = c.createVisualShapeArray(
            shapeTypes=shapes, halfExtents=extents, radii=radii, lengths=lengths,
            visualFramePositions=positions, visualFrameOrientations=orientations,
            rgbaColors=colours,
        )
        drone = c.createMultiBody(a.mass_kg, collision, visual, basePosition=[0, 0, 1])
        c.changeDynamics(
            drone, -1,
            localInertiaDiagonal=list(a.inertia_kgm2),
            lateralFriction=FRICTION,
            linearDamping=0.0,
            angularDamping=0.0,
        )
        return drone

    def _make_rover(self, g: RoverGeometry) -> int:
        c = self.client
        rx, ry = g.roof_size_m[0] / 2, g.roof_size_m[1] / 2
        chassis_h = (g.roof_height_m - ROVER_CHASSIS_CLEARANCE_M) / 2
        chassis_z = ROVER_CHASSIS_CLEARANCE_M + chassis_h
        chassis_col = c.createCollisionShape(
            p.GEOM_BOX, halfExtents=[rx, ry, chassis_h], collisionFramePosition=[0, 0, chassis_z]
        )
        shapes, extents, radii, lengths, positions, orientations, colours = (
            [p.GEOM_BOX], [[rx, ry, chassis_h]], [0.0], [0.0], [[0, 0, chassis_z]],
            [[0, 0, 0, 1]], [[0.75, 0.15, 0.1, 1]]
        )  # fmt: skip
        wheel_r = 0.15
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            shapes.append(p.GEOM_CYLINDER)
            extents.append([0, 0, 0])
            radii.append(wheel_r)
            lengths.append(0.12)
            positions.append([sx * (rx - 0.2), sy * (ry + 0.06), wheel_r])
            orientations.append(list(p.getQuaternionFromEuler((math.pi / 2, 0, 0))))
            colours.append([0.05, 0.05, 0.05, 1])
        chassis_vis = c.createVisualShapeArray(
            shapeTypes=shapes, halfExtents=extents, radii=radii, lengths=lengths,
            visualFramePositions=positions, visualFrameOrientations=orientations,
            rgbaColors=colours,
        )
        px, py = g.pad_size_m[0] / 2, g.pad_size_m[1] / 2
        half_t = PAD_THICKNESS_M / 2
        pad_col = c.createCollisionShape(
            p.GEOM_BOX, halfExtents=[px, py, half_t], collisionFramePosition=[0, 0, -half_t]
        )
        # The pad link's frame is the pad frame: origin on the top surface at the landing
        # point. Its visual is the textured quad of the tag bundle, a hair above the top.
        pad_vis = c.createVisualShape(
            p.GEOM_MESH,
            fileName=str(DEFAULT_ASSET_DIR / PAD_OBJ_FILE),
            visualFramePosition=[0, 0, 0.0005],
        )
        rover = c.createMultiBody(
            baseMass=ROVER_MASS_KG,
            baseCollisionShapeIndex=chassis_col,
            baseVisualShapeIndex=chassis_vis,
            basePosition=[0, 0, 0],
            linkMasses=[1.0],
            linkCollisionShapeIndices=[pad_col],
            linkVisualShapeIndices=[pad_vis],
            linkPositions=[[0, 0, g.landing_height_m]],
            linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0],
            linkJointTypes=[p.JOINT_FIXED],
            linkJointAxis=[[0, 0, 1]],
        )
        texture = c.loadTexture(str(DEFAULT_ASSET_DIR / PAD_TEXTURE_FILE))
        c.changeVisualShape(rover, 0, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1])
        for link in (-1, 0):
            c.changeDynamics(rover, link, lateralFriction=FRICTION)
        return rover

    # ------------------------------------------------------------------ per step
    def reset(
        self,
        drone_position_m: tuple[float, float, float],
        drone_quaternion_xyzw: tuple[float, float, float, float],
        drone_velocity_mps: tuple[float, float, float],
        rover_xy_m: tuple[float, float],
        rover_yaw_rad: float,
        rover_velocity_xy_mps: tuple[float, float],
        rover_yaw_rate_radps: float,
    ) -> None:
        """Restore the initial state and place both bodies for a new episode."""
        self.client.restoreState(self._initial_state)
        self.client.resetBasePositionAndOrientation(
            self.drone_id, drone_position_m, drone_quaternion_xyzw
        )
        self.client.resetBaseVelocity(self.drone_id, drone_velocity_mps, (0.0, 0.0, 0.0))
        self.set_rover(rover_xy_m, rover_yaw_rad, rover_velocity_xy_mps, rover_yaw_rate_radps)

    def apply_drone_wrench(
        self,
        force_world_n: tuple[float, float, float],
        torque_world_nm: tuple[float, float, float],
        position_world_m: tuple[float, float, float],
    ) -> None:
        """Apply a force at the centre of mass and a torque, both in world axes."""
        self._apply_force(force_world_n, position_world_m, p.WORLD_FRAME)
        self._apply_torque(torque_world_nm, p.WORLD_FRAME)

    def set_rover(
        self,
        xy_m: tuple[float, float],
        yaw_rad: float,
        velocity_xy_mps: tuple[float, float],
        yaw_rate_radps: float,
    ) -> None:
        """Impose the rover's kinematic pose and velocity on its body."""
        half = 0.5 * yaw_rad
        self._reset_rover_pose((xy_m[0], xy_m[1], 0.0), (0.0, 0.0, math.sin(half), math.cos(half)))
        self._reset_rover_velocity(
            (velocity_xy_mps[0], velocity_xy_mps[1], 0.0), (0.0, 0.0, yaw_rate_radps)
        )

    def close(self) -> None:
        """Release the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                self.client.disconnect()
            except p.error:
                pass
