"""How the scheduled faults reach the simulation and the sensors: the env's hook points.

The environment holds one :class:`FaultInjector` per episode when ``config.faults`` has
any fault enabled, and ``None`` otherwise (then none of this runs: the default episode
is bit-identical to one without faults). Per control step, in this order:

1. :meth:`FaultInjector.before_physics` (faults active at the step's start time): the
   offboard link (whether the agent's setpoint reaches the autopilot), the rover's
   hard stop and sudden turn, the battery's extra drain;
2. :meth:`FaultInjector.after_physics` (at the new time, which the observation carries):
   fires the height triggers from the new state, then sets the rover sensors' dropouts
   and GPS bias jump for the samples taken next;
3. :meth:`FaultInjector.camera_frame` while observing: covers the pad or saturates the
   image (occlusion), or withholds the frame (frame drop), and says which.

``active`` is what ``info["faults"]`` reports: the faults active at the observation's
time. The schedule itself (:mod:`uav_land_env.sim.faults`) decides when; this module only
how. It reads simulator truth, as the world does when it does something to the drone.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from uav_land_env.sensors import image_faults
from uav_land_env.sim.faults import FaultSchedule, fault_seed_sequence

if TYPE_CHECKING:
    from uav_land_env.config import EnvConfig
    from uav_land_env.sensors.navigation import RoverSensors
    from uav_land_env.sim.simulation import Simulation

#: ``camera_frame`` results: the frame is fine, the pad is hidden in it, or it never came.
FRAME_OK, FRAME_OCCLUDED, FRAME_DROPPED = "ok", "occluded", "dropped"
_ROVER_SENSOR_DROPOUTS = (("gps_dropout", "gps"), ("wheel_odometry_dropout", "wheel_odometry"))


class FaultInjector:
    """Applies one episode's :class:`FaultSchedule` to a simulation and its sensors."""

    def __init__(
        self,
        config: EnvConfig,
        schedule: FaultSchedule,
        sim: Simulation,
        rover_sensors: RoverSensors,
    ) -> None:
        self.config = config
        self.schedule = schedule
        self._sim = sim
        self._rover_sensors = rover_sensors
        self._delivered_image: np.ndarray | None = None
        self._holds_frames = config.faults.camera_frame_drop.enabled
        self.active: frozenset[str] = frozenset()

    def start(self) -> None:
        """After the simulation's reset, before the first sensor sample: the start state
        (a low battery) and the faults active at time 0."""
        if self.schedule.initial_soc is not None:
            self._sim.battery.reset(self.schedule.initial_soc)
        self.after_physics()

    def before_physics(self) -> bool:
        """Apply the faults active now to the actuators; return whether the agent's
        setpoint reaches the autopilot this step."""
        sim, active, now = self._sim, self.active, self._sim.time_s
        faults = self.config.faults
        rover = sim.rover
        rover.stop_deceleration_mps2 = (
            faults.rover_stop.deceleration_mps2 if "rover_stop" in active else None
        )
        rover.turn_rate_radps = self.schedule.rover_turn_rate_radps(now)
        sim.battery.fault_drain_multiplier = self.schedule.drain_multiplier(now)
        return "offboard_link_loss" not in active

    def after_physics(self) -> None:
        """Update the active faults from the new state; set the rover sensors' faults."""
        sim = self._sim
        x, y, z = sim.drone_position_m
        pad_origin, _ = sim.pad_pose()
        height = z - self.config.airframe.leg_length_m - float(pad_origin[2])
        distance = math.hypot(x - float(pad_origin[0]), y - float(pad_origin[1]))
        self.active = self.schedule.update(sim.time_s, height, distance)
        sensors = self._rover_sensors
        sensors.dropouts = {sensor for fault, sensor in _ROVER_SENSOR_DROPOUTS
                            if fault in self.active}
        sensors.gps_fault_offset_m = (
            self.schedule.gps_offset_m(sim.time_s) if "gps_bias_jump" in self.active else None
        )

    def camera_frame(
        self,
        image: np.ndarray | None,
        drone_position_m: np.ndarray,
        R_world_body: np.ndarray,
        pad_origin_m: np.ndarray,
        R_world_pad: np.ndarray,
    ) -> tuple[np.ndarray | None, str]:
        """The frame the onboard stack gets (``None`` without a camera) and its status.

        A dropped frame is replaced by the last delivered one (black before the first);
        an occluded one has the pad covered or is saturated (``tag_occlusion.kind``).
        """
        active = self.active
        if "camera_frame_drop" in active:
            if image is not None:
                held = self._delivered_image
                image = np.zeros_like(image) if held is None else held
            return image, FRAME_DROPPED
        status = FRAME_OK
        if "tag_occlusion" in active:
            status = FRAME_OCCLUDED
            if image is not None and self.config.faults.tag_occlusion.kind == "glare":
                image = image_faults.glare(image)
            elif image is not None:
                image = image_faults.cover_pad(
                    image, self.config.camera, self.config.bundle.pad_size_m,
                    drone_position_m, R_world_body, pad_origin_m, R_world_pad,
                )
        if image is not None and self._holds_frames:
            # Copied: a renderer may reuse its output buffer for the next frame.
            self._delivered_image = image.copy()
        return image, status


def make_fault_injector(
    config: EnvConfig,
    np_random: np.random.Generator,
    episode_index: int,
    episode_duration_s: float,
    sim: Simulation,
    rover_sensors: RoverSensors,
) -> FaultInjector | None:
    """The injector of a new episode, or ``None`` when no fault is configured.

    The schedule draws from :func:`~uav_land_env.sim.faults.fault_seed_sequence` of the
    env's generator and ``episode_index`` (episodes since the last seeded reset).
    """
    if not config.faults.enabled:
        return None
    seed_sequence = fault_seed_sequence(np_random, episode_index)
    schedule = FaultSchedule(config.faults, seed_sequence, episode_duration_s)
    return FaultInjector(config, schedule, sim, rover_sensors)
