"""``MovingPadLanding-v0``: land a quadrotor on a moving rover's tag-marked pad."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_land_env.chase_view import render_chase_frame
from uav_land_env.config import EnvConfig, load_config
from uav_land_env.fault_injection import FRAME_DROPPED, FRAME_OK, make_fault_injector
from uav_land_env.frames import enu_to_ned_fast, quat_normalize, rotation_matrix_to_quat
from uav_land_env.observations import OBS_MODES, ObservationPacker
from uav_land_env.randomization import draw_randomization, episode_config
from uav_land_env.reward import REWARD_TERMS, reward_terms
from uav_land_env.sensors.camera_sensor import CameraSensor
from uav_land_env.sensors.geometric_tags import GeometricTagSensor
from uav_land_env.sensors.navigation import DroneOdometry, RoverSensors
from uav_land_env.sim.autopilot import FlightMode
from uav_land_env.sim.simulation import Simulation

#: Registered episode length: 2400 steps = 120 s at the default 20 Hz.
DEFAULT_MAX_EPISODE_STEPS = 2400
TAG_SOURCES = ("geometric", "render")
ACTION_SCALES = ("physical", "normalized")
OUTCOMES = ("landed", "crashed", "landed_off_pad", "out_of_bounds", "battery_depleted",
            "aborted")
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_FLOAT32_MAX_INT = int(_FLOAT32_MAX)


def _check_display() -> None:
    """PyBullet's GUI ends the interpreter (exit 1, no exception) when it cannot open a
    window: refuse ``render_mode="human"`` first where there is clearly no display."""
    import os
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise RuntimeError(
            "render_mode='human' opens PyBullet's GUI, which needs a display, and neither "
            "DISPLAY nor WAYLAND_DISPLAY is set; use render_mode='rgb_array' (frames as "
            "arrays) or run under a display (e.g. xvfb-run)"
        )


class MovingPadLandingEnv(gym.Env):
    """Land a PX4-like quadrotor on the AprilTag pad of a moving ground rover.

    ## Description
    A re-creation of a PX4 SITL + ROS 2 + Gazebo thesis system in PyBullet. An x500-class
    quadrotor starts on the ground at its home point (or in the air, for RL curricula)
    while a rover drives a scripted trajectory carrying a pad with a multi-scale
    AprilTag bundle (tag36h11 ids 23/11/19, 0.40/0.15/0.05 m). The agent streams offboard
    velocity setpoints to a simulated PX4 autopilot (NED inside, ENU outside), sees the
    pad through a body-fixed downward camera, and must touch down on the pad's landing
    point (the centre of tag 19). Physics runs at 240 Hz, the agent at 20 Hz.

    ## Action Space
    ``Box(4,)`` float32: the offboard setpoint ``[vx, vy, vz, yaw_rate]`` in the ENU world
    frame, m/s and rad/s (CCW positive). Bounds are symmetric and physical:
    ``±autopilot.max_horizontal_speed_mps`` (12), ``±autopilot.max_up_speed_mps`` (3),
    ``±autopilot.max_yaw_rate_radps`` (1). Values beyond the bounds are clipped and counted
    in ``info["action_clipped"]``; the autopilot further limits the horizontal speed norm
    and the descent rate (1.5 m/s), as PX4 does. An action is 4 integers or floats (a list,
    or an integer or floating-point array; values beyond float32 are clipped like any
    other); NaN/inf or a wrong shape raise ``ValueError``, strings, bools, complex numbers
    or other objects ``TypeError``. The autopilot arms and enters OFFBOARD once setpoints
    have streamed for ``autopilot.offboard_entry_s`` (0.5 s); until then the drone sits
    disarmed. As in PX4, horizontal and yaw setpoints are ignored on the ground until the
    drone has climbed ``autopilot.takeoff_clearance_m`` (0.15 m): take off by commanding
    ``vz > 0``.

    ## Observation Space
    A ``Dict`` of float32 ``Box`` entries; ``obs_mode="sensors"`` (default) has only what
    the onboard stack has (autopilot odometry, status, battery, rover GPS/odometry/IMU
    with their ages, the tag block); ``obs_mode="state"`` has privileged truth;
    ``obs_mode="rgb"`` is ``sensors`` plus ``camera_image``, the downward camera's frame
    (uint8, ``H x W x 1`` grey by default, ``perception.image_channels: 3`` for RGB). The full
    tables with units and frames are in :mod:`uav_land_env.observations` and
    :mod:`uav_land_env.sensors.tag_block`.

    ## Rewards
    Dense, the sum of named terms reported in ``info`` as ``reward_*``: progress toward
    the landing point (potential-based; optionally through an approach cone over the pad,
    ``reward.approach_cone_slope``), descending inside the reference funnel with the tag
    in view, command smoothness, a small time penalty, a success
    bonus that grows with touchdown accuracy, and a crash penalty. Formulas in
    :mod:`uav_land_env.reward`; weights in ``config.reward``.

    ## Starting State
    ``task.start="ground"``: disarmed on the ground at the home point (world origin),
    heading ``task.drone_start_yaw_rad``; the rover starts around
    ``rover.start_position_m`` (jittered by the seed) at rest and accelerates along its
    trajectory. ``"airborne"``: armed in OFFBOARD at a random height and offset above the
    pad, moving with the rover. Everything random is drawn from the seed.

    ## Episode End
    Termination (``info["outcome"]``): ``landed`` (stable contact on the pad, upright,
    low relative speed; ``info["is_success"]`` and ``info["touchdown_error_m"]``),
    ``crashed`` (hard impact, body contact, excessive tilt), ``landed_off_pad`` (came to
    rest on the ground or on the roof outside the pad), ``aborted`` (came to rest on the
    ground within ``task.home_radius_m``, 2 m, of the home point after having flown: a
    return to launch, a safe end that is neither a success nor a failure;
    ``info["is_success"]`` is False), ``out_of_bounds`` (too high or too far from the
    rover), ``battery_depleted``. "Came to rest" is the same rule for every surface:
    ``task.landed_settle_time_s`` of contact, relative speed and tilt within
    ``task.landed_max_*``. Truncation only by the registered time limit (2400 steps,
    120 s).

    ``info["is_success"]`` is on every step's info (``np.bool_``, False until the landing
    step), so SB3's success rate counts timeouts as failures and Monitor's
    ``info_keywords=("is_success",)`` works; every numeric info value is a numpy scalar.

    ## Faults
    ``config.faults`` schedules sensor, link, battery and rover faults (off by default;
    :mod:`uav_land_env.sim.faults` lists them and how they are timed, and
    :mod:`uav_land_env.fault_injection` how each is injected). Their draws come from a
    seed sequence of their own, so enabling one changes no other random draw. The faults
    active at an observation's time are in ``info["faults"]`` (a sorted tuple of names,
    empty when none), never in the observation: a policy sees only their effects (stale
    measurements, a missing tag, the autopilot's mode after a link loss).

    ## Wind and Domain Randomisation
    ``config.wind`` (off by default; :mod:`uav_land_env.sim.wind`) adds a mean wind,
    low-altitude Dryden-type turbulence and 1-cosine gusts. It acts only through the drag
    on the air-relative velocity; the autopilot is not told it, and ``info["wind_mps"]``
    reports the ENU wind at the drone. ``config.randomization`` (off by default;
    :mod:`uav_land_env.randomization`) draws per episode the mass, inertia, motor constant
    and lag, drag, the true camera intrinsics and mount, sensor noise levels and the
    rover's speed and path shape, reported in ``info["randomization"]`` on reset.
    ``env.unwrapped.config`` stays the nominal, public calibration (the camera the
    onboard tag chain believes in, the autopilot's airframe). Both draw from child
    generators of ``np_random``, so enabling them shifts no other random draw.

    ## Arguments
    ```python
    import gymnasium as gym
    import uav_land_env
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", obs_mode="sensors",
                   tag_source="geometric", render_mode=None,
                   overrides={"rover.speed_mps": 2.0})
    ```
    ``scenario``: a name in ``configs/scenarios/`` (``seed_straight``, ``straight_fast``,
    ``circle``, ``figure8``, ``lane_change``, ``stop_and_go``, ``random``; the fault
    scenarios ``gps_degraded``, ``tag_occlusion``, ``link_loss``, ``low_battery``) or a
    YAML path.
    ``tag_source``: ``"geometric"`` (analytic projection with a detectability and noise
    model fitted to the real detector; fast, for RL) or ``"render"`` (the camera image is
    rendered and OpenCV's AprilTag detector and PnP run on it).
    ``overrides``: dotted keys into :class:`~uav_land_env.config.EnvConfig`.
    ``config``: a ready :class:`EnvConfig` instead of a scenario.
    ``render_mode``: ``"rgb_array"`` (chase camera) or ``"human"`` (PyBullet GUI).
    ``action_scale``: ``"physical"`` (default, the contract above) or ``"normalized"``
    (``Box(-1, 1)`` scaled by the physical bounds, what RL libraries prefer).

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        scenario: str | Path | Mapping[str, Any] = "seed_straight",
        obs_mode: str = "sensors",
        tag_source: str = "geometric",
        render_mode: str | None = None,
        overrides: Mapping[str, Any] | None = None,
        config: EnvConfig | None = None,
        action_scale: str = "physical",
    ) -> None:
        if obs_mode not in OBS_MODES:
            raise ValueError(
                f"obs_mode must be one of {', '.join(map(repr, OBS_MODES))}, got {obs_mode!r}"
            )
        if tag_source not in TAG_SOURCES:
            raise ValueError(
                f"tag_source must be one of {', '.join(map(repr, TAG_SOURCES))}, got "
                f"{tag_source!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        if action_scale not in ACTION_SCALES:
            raise ValueError(
                f"action_scale must be 'physical' (m/s, rad/s) or 'normalized' ([-1, 1] times "
                f"the bounds), got {action_scale!r}"
            )
        if config is not None and not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        self.config = config if config is not None else load_config(scenario, overrides)
        # What this episode flies: the nominal config, or its domain-randomised draw.
        self._episode_config = self.config
        self.obs_mode = obs_mode
        self.tag_source = tag_source
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.config.sim.control_hz}

        if render_mode == "human":
            _check_display()
        self._sim = Simulation(self.config, gui=render_mode == "human")
        self._odometry = DroneOdometry(self.config.sensors.drone_odometry)
        self._rover_sensors = RoverSensors(self.config.sensors)
        self._tag_sensor = GeometricTagSensor(
            self.config.camera, self.config.bundle, self.config.tag_model
        )
        self._packer = ObservationPacker("sensors" if obs_mode == "rgb" else obs_mode)
        self._state_packer = (self._packer if obs_mode == "state"
                              else ObservationPacker("state"))
        self.observation_space = self._packer.space
        self._camera: CameraSensor | None = None
        if tag_source == "render" or obs_mode == "rgb":
            self._camera = CameraSensor(self.config, self._sim.world.client_id)
        if obs_mode == "rgb":
            self.observation_space = spaces.Dict({
                **self._packer.space.spaces,
                "camera_image": spaces.Box(0, 255, self._camera.shape, dtype=np.uint8),
            })
        ap = self.config.autopilot
        self._action_high = np.array(
            [ap.max_horizontal_speed_mps, ap.max_horizontal_speed_mps, ap.max_up_speed_mps,
             ap.max_yaw_rate_radps], dtype=np.float32
        )  # fmt: skip
        self.action_scale = action_scale
        if action_scale == "physical":
            self.action_space = spaces.Box(-self._action_high, self._action_high, dtype=np.float32)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self._previous_action = np.zeros(4, dtype=np.float32)
        self._steps = 0
        self._outcome: str | None = None
        self._closed = False
        self._has_reset = False
        self._faults = None  # a FaultInjector while the episode has faults configured
        self._episode_index = 0  # episodes since the last seeded reset (faults' stream)

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if self._closed:
            raise RuntimeError("reset() called on a closed environment; create a new one")
        super().reset(seed=seed)
        self._episode_index = 0 if seed is not None else self._episode_index + 1
        rng = self.np_random
        cfg = self.config
        task = cfg.task
        max_steps = (self.spec.max_episode_steps if self.spec is not None else None) or (
            DEFAULT_MAX_EPISODE_STEPS
        )
        duration_s = max_steps * cfg.sim.control_dt_s + 5.0
        sim = self._sim
        # Wind, randomisation, the camera and the geometric tag sensor draw from child
        # generators of their own: switching one on, or choosing another observation mode
        # or tag source, does not shift any other random draw of the episode (an rgb or a
        # render-tag episode meets the same GPS, odometry and wind as a sensors one).
        wind_rng, randomization_rng, self._camera_rng, self._tag_rng = _child_generators(rng, 4)
        randomization = self._randomize(randomization_rng)
        sim.reset_rover(rng, duration_s, self._episode_config.rover)
        yaw = task.drone_start_yaw_rad + task.drone_start_yaw_jitter_rad * rng.uniform(-1, 1)
        airborne = task.start == "airborne"
        # Both branches draw the same numbers, so the rest of the episode's randomness
        # does not depend on the start mode.
        radius = task.airborne_offset_m * math.sqrt(rng.uniform())
        bearing = rng.uniform(-math.pi, math.pi)
        height = rng.uniform(*task.airborne_height_m)
        if airborne:
            rx, ry = sim.rover.position_m
            position = (rx + radius * math.cos(bearing), ry + radius * math.sin(bearing), height)
            vx, vy = sim.rover.velocity_mps if task.airborne_match_rover_velocity else (0, 0)
            velocity = (vx, vy, 0.0)
        else:
            position = (0.0, 0.0, cfg.airframe.leg_length_m + 0.002)
            velocity = (0.0, 0.0, 0.0)
        sim.reset_drone(position, yaw, velocity, airborne)
        sim.reset_wind(wind_rng)
        self._odometry.reset(rng)
        sim.autopilot.position_drift_ned_m = _enu_to_ned_tuple(self._odometry.drift_enu_m)
        self._rover_sensors.reset(rng, 0.0)
        self._tag_sensor.reset()
        if self._camera is not None:
            self._camera.reset(self._camera_rng)
        self._previous_action = np.zeros(4, dtype=np.float32)
        if airborne:
            self._previous_action[:2] = velocity[:2]
        self._steps = 0
        self._outcome = None
        self._has_reset = True
        self._action_clipped_total = 0
        self._airborne_seen = airborne
        # The episode's (possibly randomised) truth: the cover is drawn with the true camera.
        self._faults = make_fault_injector(self._episode_config, rng, self._episode_index,
                                           duration_s, sim, self._rover_sensors)
        if self._faults is not None:
            self._faults.start()
        self._rover_sensors.sample(
            0.0, cfg.sim.control_dt_s, rng, sim.rover.position_m,
            sim.rover.body_velocity_mps(), sim.rover.yaw_rate_radps,
        )
        obs = self._observe()
        self._previous_distance_m = self._distance_to_landing_point()
        info = self._info({}, 0)
        if randomization is not None:
            info["randomization"] = randomization
        return obs, info

    def step(
        self, action: Any
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._closed:
            raise RuntimeError("step() called on a closed environment; create a new one")
        # gym.make's OrderEnforcing catches this; without it, an AttributeError deep inside.
        if not self._has_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        if self._outcome is not None:
            raise RuntimeError(
                f"the episode has ended ({self._outcome}); call reset() before step()"
            )
        clipped, n_clipped = self._begin_step(self._validate_action(action))
        self._sim.advance()
        return self._end_step(clipped, n_clipped)

    def _begin_step(self, action: np.ndarray) -> tuple[np.ndarray, int]:
        """The part of :meth:`step` before the physics, for an action that
        :meth:`_validate_action` returned: the setpoint reaches the autopilot.

        The vector env (:mod:`uav_land_env.vector_env`) checks every episode's action
        first, then runs this, the physics and :meth:`_end_step` per episode.
        """
        low, high = self.action_space.low, self.action_space.high
        clipped = np.clip(action, low, high)
        n_clipped = int(np.count_nonzero(clipped != action))
        if self.action_scale == "normalized":
            clipped = clipped * self._action_high
        self._action_clipped_total += n_clipped
        sim = self._sim
        ap = sim.autopilot
        now = sim.time_s
        # A lost offboard link drops the setpoint; the autopilot's failsafe takes over.
        if self._faults is None or self._faults.before_physics():
            ap.receive_setpoint(now, (float(clipped[0]), float(clipped[1]),
                                      float(clipped[2])), float(clipped[3]))
        ap.update_mode(now, sim.battery.soc)
        return clipped, n_clipped

    def _end_step(
        self, clipped: np.ndarray, n_clipped: int
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """The part of :meth:`step` after the physics: sensors, observation, reward, outcome."""
        cfg = self.config
        sim = self._sim
        ap = sim.autopilot
        self._steps += 1
        rng = self.np_random
        dt = cfg.sim.control_dt_s
        self._odometry.advance(dt, rng)
        ap.position_drift_ned_m = _enu_to_ned_tuple(self._odometry.drift_enu_m)
        if self._faults is not None:
            self._faults.after_physics()
        self._rover_sensors.sample(
            sim.time_s, dt, rng, sim.rover.position_m, sim.rover.body_velocity_mps(),
            sim.rover.yaw_rate_radps,
        )
        obs = self._observe()

        outcome, touchdown_error = self._check_outcome()
        distance = self._distance_to_landing_point()
        pad_origin, _ = sim.pad_pose()
        pos = sim.drone_position_m
        horizontal_error = math.hypot(pos[0] - pad_origin[0], pos[1] - pad_origin[1])
        height = pos[2] - cfg.airframe.leg_length_m - pad_origin[2]
        change = (clipped - self._previous_action) / self._action_high
        # The pad moves in the plane only, so the drone's downward speed is the relative one.
        descent_rate = -float(sim.drone_velocity_mps[2])
        terms = reward_terms(
            cfg.reward, self._previous_distance_m, distance, horizontal_error, height,
            bool(self._last_tag_block["tag_visible"][0] > 0.5), descent_rate, change, outcome,
            touchdown_error,
        )
        self._previous_distance_m = distance
        self._previous_action = clipped
        reward = float(sum(terms.values()))
        self._outcome = outcome
        info = self._info(terms, n_clipped)
        if outcome is not None:
            info["outcome"] = outcome
            info["is_success"] = np.bool_(outcome == "landed")
            info["impact_speed_mps"] = np.float64(sim.contact.max_impact_speed_mps)
            if touchdown_error is not None:
                info["touchdown_error_m"] = np.float64(touchdown_error)
        if self.render_mode == "human":
            self._follow_camera()
        return obs, reward, outcome is not None, False, info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: a 480x640 chase-camera frame; ``human``: the GUI follows the drone."""
        if self.render_mode is not None and not self._has_reset:
            raise RuntimeError("render() called before reset(); call reset() first (there is "
                               "no drone to show yet)")
        if self.render_mode == "rgb_array":
            return self._chase_frame()
        if self.render_mode == "human":
            self._follow_camera()
        return None

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sim.close()

    # A copy would share this env's PyBullet connection: stepping it would move the
    # original, and deleting it would disconnect the original. Refuse copies clearly.
    _NO_COPY = ("MovingPadLandingEnv cannot be copied or pickled: it owns a live PyBullet "
                "connection that a copy would share. Make another env instead, e.g. "
                "gym.make(env.spec) (or gym.make('MovingPadLanding-v0', **kwargs)), and "
                "reset it with the same seed; a vector env pickles env factories, not envs")

    def __deepcopy__(self, memo: dict) -> MovingPadLandingEnv:
        raise TypeError(self._NO_COPY)

    def __copy__(self) -> MovingPadLandingEnv:
        raise TypeError(self._NO_COPY)

    def __reduce_ex__(self, protocol: Any) -> Any:
        raise TypeError(self._NO_COPY)

    # ------------------------------------------------------------------ internals
    def _randomize(self, rng: np.random.Generator) -> dict[str, float] | None:
        """Draw this episode's domain randomisation and hand it to the parts it changes.

        The per-episode configuration goes to the airframe, the sensors, the tag sensor
        (which keeps the nominal camera as its calibration) and the rover; ``self.config``
        stays the public, nominal one.
        """
        cfg = self.config
        if not cfg.randomization.enabled:
            return None
        values = draw_randomization(cfg.randomization, rng)
        episode = episode_config(cfg, values)
        self._episode_config = episode
        self._sim.set_airframe(episode.airframe)
        self._odometry.config = episode.sensors.drone_odometry
        self._rover_sensors.config = episode.sensors
        self._tag_sensor = GeometricTagSensor(
            episode.camera, episode.bundle, episode.tag_model, calibration=cfg.camera
        )
        if self._camera is not None and cfg.randomization.randomizes_camera:
            # Costs a renderer rebuild (about 0.1 s) per reset, only in render/rgb modes.
            self._camera = CameraSensor(episode, self._sim.world.client_id,
                                        calibration=cfg.camera)
        return values

    def _validate_action(self, action: Any) -> np.ndarray:
        """The action as float32, or a ValueError/TypeError that says what is wrong.

        Accepted: 4 real numbers, as a sequence of Python ints/floats or an integer or
        floating-point array. Strings, bools, complex numbers, dates or other objects are
        refused rather than converted. Values beyond float32 (a finite 1e39, a Python int
        of any size) become the largest float32 of their sign, so that the clipping to
        the bounds counts them instead of a cast overflowing to inf with a warning.
        """
        try:
            array = np.asarray(action)
        except (TypeError, ValueError) as error:  # ragged nesting, a failing __array__
            raise ValueError(
                f"action must be 4 numbers [vx, vy, vz, yaw_rate], got {action!r}"
            ) from error
        kind = array.dtype.kind
        if kind not in "fiu":
            if kind != "O" or array.shape != (4,):
                raise TypeError(
                    f"action must be 4 numbers [vx, vy, vz, yaw_rate] (integers or floats), "
                    f"got {action!r} (dtype {array.dtype})"
                )
            array, kind = _object_action_as_float64(array, action), "f"
        if array.shape != (4,):
            raise ValueError(
                f"action must have shape (4,) = [vx, vy, vz, yaw_rate] (ENU m/s, rad/s), got "
                f"shape {array.shape}"
            )
        # Four Python comparisons beat any numpy reduction on four values; NaN fails them.
        if all(-_FLOAT32_MAX <= value <= _FLOAT32_MAX for value in array.tolist()):
            if kind != "f":  # integers through float64, as they always went
                array = array.astype(np.float64)
            return array.astype(np.float32)
        if not np.isfinite(array).all():
            raise ValueError(f"action must be finite, got {array.tolist()}")
        return np.clip(array, -_FLOAT32_MAX, _FLOAT32_MAX).astype(np.float32)

    def _observe(self) -> dict[str, np.ndarray]:
        sim = self._sim
        rng = self.np_random
        rotation_true = sim.drone_rotation()
        position = np.asarray(sim.drone_position_m)
        velocity = np.asarray(sim.drone_velocity_mps)
        rates = rotation_true.T @ np.asarray(sim.drone_angular_velocity_world_radps)
        est_position, est_velocity, est_rotation, est_rates = self._odometry.measure(
            rng, position, velocity, rotation_true, rates
        )
        pad_origin, pad_rotation = sim.pad_pose()
        image = None
        if self._camera is not None:
            image = self._camera.capture(
                self._camera_rng, position, rotation_true, velocity, rates, sim.rover.position_m,
                sim.rover.yaw_rad, sim.rover.velocity_mps, float(pad_origin[2]),
            )
        frame = FRAME_OK
        if self._faults is not None:
            image, frame = self._faults.camera_frame(image, position, rotation_true, pad_origin,
                                                     pad_rotation)
        # The tag sensor runs in every mode: the reward's "tag in view" term needs it.
        if self.tag_source == "render" and frame == FRAME_DROPPED:
            tag_block = self._camera.no_detection(sim.time_s)
        elif self.tag_source == "render":
            tag_block = self._camera.measure(sim.time_s, image, est_position, est_rotation)
        else:
            tag_block = self._tag_sensor.measure(
                sim.time_s, self._tag_rng, position, rotation_true, est_rotation, pad_origin,
                pad_rotation, occluded=frame != FRAME_OK,
            )
        self._last_tag_block = tag_block
        status = self._status()
        if self.obs_mode == "state":
            values = self._state_values(position, velocity, rates, pad_origin, status)
        else:
            values = {
                "drone_position_m": est_position,
                "drone_velocity_mps": est_velocity,
                "drone_quaternion_xyzw": rotation_matrix_to_quat(est_rotation),
                "drone_angular_velocity_radps": est_rates,
                **status,
                **self._rover_sensors.observation(sim.time_s),
                **tag_block,
            }
        obs = self._packer.pack(values)
        if self.obs_mode == "rgb":
            obs["camera_image"] = image
        return obs

    def _status(self) -> dict:
        sim = self._sim
        ap = sim.autopilot
        mode_one_hot = np.zeros(5)
        mode_one_hot[int(ap.mode)] = 1.0
        return {
            "autopilot_armed": (1.0 if ap.armed else 0.0,),
            "autopilot_mode": mode_one_hot,
            "battery_soc": (sim.battery.soc,),
        }

    def _state_values(self, position, velocity, rates, pad_origin, status) -> dict:
        sim = self._sim
        rover_v = sim.rover.velocity_mps
        return {
            "drone_position_m": position,
            "drone_velocity_mps": velocity,
            "drone_quaternion_xyzw": quat_normalize(sim.drone_quaternion_xyzw),
            "drone_angular_velocity_radps": rates,
            "rover_position_m": pad_origin,
            "rover_velocity_mps": (rover_v[0], rover_v[1], 0.0),
            "rover_yaw_rad": (sim.rover.yaw_rad,),
            "rover_yaw_rate_radps": (sim.rover.yaw_rate_radps,),
            "relative_position_m": pad_origin - position,
            "relative_velocity_mps": (rover_v[0] - velocity[0], rover_v[1] - velocity[1],
                                      -velocity[2]),
            **status,
        }

    def privileged_observation(self) -> dict[str, np.ndarray]:
        """The ``obs_mode="state"`` observation (simulator truth) at this step, in any mode.

        For teacher-student training: a policy trained on truth labels the actions that a
        sensor-only student learns to imitate (:mod:`baselines.distill`). It is never the
        input of a deployable policy; the reference policy does not call it. Reading it
        draws no random number, so it changes nothing in the episode.
        """
        if self._closed or not self._has_reset:
            raise RuntimeError("privileged_observation() needs an episode: call reset() first "
                               "(on an open environment)")
        sim = self._sim
        rotation_true = sim.drone_rotation()
        position = np.asarray(sim.drone_position_m)
        velocity = np.asarray(sim.drone_velocity_mps)
        rates = rotation_true.T @ np.asarray(sim.drone_angular_velocity_world_radps)
        pad_origin, _ = sim.pad_pose()
        status = self._status()
        return self._state_packer.pack(
            self._state_values(position, velocity, rates, pad_origin, status))

    def truth(self) -> dict[str, Any]:
        """The simulator's truth at this step, for logging, plots and scoring (never a
        policy input; it draws no random number): ``time_s``, ``drone_position_m``,
        ``drone_velocity_mps`` (ENU, body centre), ``rover_position_m`` and
        ``rover_velocity_mps`` (x, y), ``rover_yaw_rad`` and ``landing_point_m`` (the pad
        top's centre, x, y, z). Arrays are fresh float64 copies."""
        if self._closed or not self._has_reset:
            raise RuntimeError("truth() needs an episode: call reset() first (on an open "
                               "environment)")
        sim = self._sim
        pad_origin, _ = sim.pad_pose()
        return {
            "time_s": float(sim.time_s),
            "drone_position_m": np.array(sim.drone_position_m, dtype=np.float64),
            "drone_velocity_mps": np.array(sim.drone_velocity_mps, dtype=np.float64),
            "rover_position_m": np.array(sim.rover.position_m, dtype=np.float64),
            "rover_velocity_mps": np.array(sim.rover.velocity_mps, dtype=np.float64),
            "rover_yaw_rad": float(sim.rover.yaw_rad),
            "landing_point_m": np.array(pad_origin, dtype=np.float64),
        }

    def _distance_to_landing_point(self) -> float:
        sim = self._sim
        pad_origin, _ = sim.pad_pose()
        x, y, z = sim.drone_position_m
        feet_z = z - self.config.airframe.leg_length_m
        horizontal_sq = (x - pad_origin[0]) ** 2 + (y - pad_origin[1]) ** 2
        distance = math.sqrt(horizontal_sq + (feet_z - pad_origin[2]) ** 2)
        reward = self.config.reward
        if reward.approach_cone_slope > 0.0:
            # Below the approach cone, the height missing counts as distance still to go.
            cone_m = min(reward.approach_cone_slope * math.sqrt(horizontal_sq),
                         reward.approach_cone_cap_m)
            distance += max(0.0, cone_m - (feet_z - pad_origin[2]))
        return distance

    def _check_outcome(self) -> tuple[str | None, float | None]:
        sim = self._sim
        task = self.config.task
        contact = sim.contact
        pos = sim.drone_position_m
        feet_height = pos[2] - self.config.airframe.leg_length_m
        if not self._airborne_seen and feet_height > 0.3:
            self._airborne_seen = True
        tilt = sim.tilt_rad()
        if tilt > math.pi / 2:
            return "crashed", None
        if self._airborne_seen and (contact.surface != "none" or contact.body_contact):
            if (contact.body_contact or contact.impact_speed_mps > task.crash_impact_speed_mps
                    or tilt > task.crash_tilt_rad):
                return "crashed", None
            if contact.duration_s >= task.landed_settle_time_s - 1e-9:
                vel = sim.drone_velocity_mps
                if contact.surface == "ground":
                    rvx = rvy = 0.0
                else:
                    rvx, rvy = sim.rover.velocity_mps
                relative_speed = math.sqrt((vel[0] - rvx) ** 2 + (vel[1] - rvy) ** 2 + vel[2] ** 2)
                if relative_speed <= task.landed_max_relative_speed_mps and (
                    tilt <= task.landed_max_tilt_rad
                ):
                    if contact.surface == "pad":
                        dx, dy = sim.pad_offset_xy(pos)
                        return "landed", math.hypot(dx, dy)
                    # Home is the world origin; a return to launch ends there.
                    if contact.surface == "ground" and (
                        math.hypot(pos[0], pos[1]) <= task.home_radius_m
                    ):
                        return "aborted", None
                    return "landed_off_pad", None
        if pos[2] > task.max_altitude_m:
            return "out_of_bounds", None
        rx, ry = sim.rover.position_m
        if math.hypot(pos[0] - rx, pos[1] - ry) > task.max_rover_distance_m:
            return "out_of_bounds", None
        if sim.battery.soc <= 0.0:
            return "battery_depleted", None
        return None, None

    def _info(self, terms: dict[str, float], n_clipped: int) -> dict[str, Any]:
        sim = self._sim
        ap = sim.autopilot
        # Numbers as numpy scalars and is_success on every step (False until the landing
        # step): SB3's success rate, Monitor's info_keywords, EvalCallback's logs and
        # TorchRL's info readers all need a key present with one dtype on every step.
        info: dict[str, Any] = {
            "is_success": np.False_,
            "time_s": np.float64(sim.time_s),
            "step": np.int64(self._steps),
            "mode": FlightMode(ap.mode).name,
            "armed": np.bool_(ap.armed),
            "action_clipped": np.int64(n_clipped),
            "action_clipped_total": np.int64(self._action_clipped_total),
            "tag_visible": np.bool_(self._last_tag_block["tag_visible"][0] > 0.5),
            "rover_trajectory": sim.rover.kind,
            "wind_mps": sim.wind_velocity_enu_mps,
            "faults": () if self._faults is None else tuple(sorted(self._faults.active)),
        }
        for name in REWARD_TERMS:
            info[f"reward_{name}"] = np.float64(terms.get(f"reward_{name}", 0.0))
        return info

    def _chase_frame(self, width: int = 640, height: int = 480) -> np.ndarray:
        return render_chase_frame(self._sim.world.client, self._sim.world.ground_id,
                                  *self._chase_camera(), width, height)

    def _chase_camera(self) -> tuple[list[float], float, float, float]:
        """Target, distance, yaw and pitch (deg) of the chase camera at this step."""
        sim = self._sim
        target = list(sim.drone_position_m)
        rover_x, rover_y = sim.rover.position_m
        # Look at the midpoint of drone and rover from behind the rover's heading.
        target = [(target[0] + rover_x) / 2, (target[1] + rover_y) / 2, max(target[2] / 2, 0.5)]
        # Back off with the separation and the height so both vehicles stay in frame.
        distance = 3.0 + 0.6 * math.hypot(sim.drone_position_m[0] - rover_x,
                                          sim.drone_position_m[1] - rover_y)
        distance += 1.2 * sim.drone_position_m[2]
        yaw_deg = math.degrees(sim.rover.yaw_rad) - 90.0
        return target, distance, yaw_deg, -30.0

    def _follow_camera(self) -> None:
        sim = self._sim
        sim.world.client.resetDebugVisualizerCamera(
            6.0, math.degrees(sim.rover.yaw_rad) - 90.0, -30.0, list(sim.drone_position_m)
        )


def _object_action_as_float64(array: np.ndarray, action: Any) -> np.ndarray:
    """Four Python numbers numpy could not type (an int beyond int64 next to floats, say)
    as float64; an int beyond float64 is clamped to the float32 range (it is clipped to
    the bounds anyway)."""
    values = []
    for value in array.tolist():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError(
                f"action must be 4 numbers [vx, vy, vz, yaw_rate] (integers or floats), got "
                f"{action!r}"
            )
        if isinstance(value, int) and abs(value) > _FLOAT32_MAX_INT:
            value = _FLOAT32_MAX if value > 0 else -_FLOAT32_MAX
        values.append(float(value))
    return np.array(values, dtype=np.float64)


def _child_generators(rng: np.random.Generator, n: int) -> list[np.random.Generator]:
    """``n`` independent generators derived from ``rng`` without drawing from it."""
    try:
        return rng.spawn(n)
    except (TypeError, ValueError):
        # A generator built without a seed sequence cannot spawn: seed children from it.
        return [np.random.default_rng(int(seed)) for seed in rng.integers(0, 2**63, size=n)]


def _enu_to_ned_tuple(v: np.ndarray) -> tuple[float, float, float]:
    return enu_to_ned_fast(float(v[0]), float(v[1]), float(v[2]))


__all__ = ["MovingPadLandingEnv", "OUTCOMES"]
