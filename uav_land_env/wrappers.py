"""A frame-invariant observation for learning agents.

The env's observations are in the ENU world frame, with the drone's position measured from
its home point. An MLP reading them sees a rover that starts at (-5, 5) instead of (5, 5)
as a new world. :class:`LearnerObservation` re-expresses what the wrapped observation
already carries relative to the drone and rotated into its **heading frame** (x along the
drone's estimated yaw, y to its left, z up), so translating and rotating the whole scene
about a vertical axis (home, rover, wind) leaves it unchanged. Nothing is added from the
simulator: every feature is a function of the observations seen so far in the episode.

It works on ``sensors`` observations (what the onboard stack has) and on ``state``
observations (privileged truth). ``sensors`` features (heading frame, SI units):

===============================  =====  ======================================================
key                              shape  meaning
===============================  =====  ======================================================
home_offset_m                    3      home minus the drone's estimated position (z: -height)
drone_velocity_mps               3      the drone's estimated velocity
gravity_body                     3      unit "down" vector in the body frame (FLU): the tilt
drone_angular_velocity_radps     3      body rates (FLU), as observed
autopilot_armed, autopilot_mode  1, 5   as observed
battery_soc                      1      as observed
rover_gps_offset_m               2      newest rover GPS fix minus the drone (0: never fixed)
rover_gps_fit_offset_m           2      a line fitted to the fixes of the last
                                        ``GPS_WINDOW_S``, at the current time, minus the drone
rover_gps_velocity_mps           2      that line's slope (0 until it has 3 fixes)
rover_gps_age_s, rover_gps_new   1, 1   age clipped to ``AGE_CLIP_S``; new-fix flag
rover_odom_velocity_mps          2      wheel odometry in the rover's body frame, as observed
rover_odom_age_s                 1      clipped to ``AGE_CLIP_S``
rover_imu_yaw_rate_radps         1      as observed
rover_imu_age_s                  1      clipped to ``AGE_CLIP_S``
tag_visible, tag_ids_seen        1, 3   as observed
tag_offset_m                     3      bundle minus drone (0 while the tag is not detected)
tag_heading                      2      cos, sin of the bundle yaw minus the drone yaw
tag_age_s                        1      clipped to ``AGE_CLIP_S``
tag_pixel_center_px              2      as observed (the camera is body-fixed)
tag_reprojection_error_px        1      as observed
tag_memory_offset_m              3      the last detected offset, dead-reckoned since with
                                        the drone's velocity and ``pad_velocity_mps``
pad_velocity_mps                 2      the pad's velocity from successive detections (drone
                                        velocity plus the offset's rate of change, smoothed
                                        by an EMA), held while the tag is out of view
===============================  =====  ======================================================

Optional features (``extras``), added on request and named in the model's saved space, so
a model trained without them keeps loading:

===============================  =====  ======================================================
battery_reserve                  1      the state of charge above the mission's battery guard
                                        (``BATTERY_GUARD_SOC``), in units of
                                        ``BATTERY_RESERVE_SCALE`` and clipped to [-1, 1]
last_command                     4      the command sent after the previous observation
                                        (``[v_forward, v_left, v_up, yaw_rate]`` in the
                                        current heading frame; 0 at the episode's start)
command_average                  4      an exponential average of the commands sent, time
                                        constant ``COMMAND_AVERAGE_TAU_S``, same frame
home_near                        2      the horizontal home offset (heading frame) in units of
                                        ``HOME_NEAR_SCALE_M``, its length clipped to 1
pad_near                         3      the pad offset (``tag_memory_offset_m``; ``pad_offset_m``
                                        for ``state``) in units of ``PAD_NEAR_SCALE_M``, its
                                        length clipped to 1 (0 before the first tag fix, as
                                        the memory is; ``tag_age_s`` tells the two apart)
gear_near                        2      the lowest foot's height above the pad (from that
                                        offset and the attitude, :func:`gear_near`) in units
                                        of ``GEAR_NEAR_SCALE_M``, clipped to [-1, 1] (1 before
                                        the first tag fix), and the tilt (rad)
action_reference                 2      the velocity the horizontal action is relative to:
                                        ``pad_velocity_mps`` (see below). With it, **actions
                                        are relative**: the command is the reference plus
                                        the action's horizontal part
===============================  =====  ======================================================

``battery_reserve`` exists because the mission's guard is a sharp threshold on one input:
normalised over a mixture where most flights carry a full battery, 14.8 % and 15.2 % of
charge are a hundredth of a standard deviation apart, and a learner cannot see which side
of the guard it is on. The scaled margin puts the guard at 0 with 0.2 % of charge per
0.1 unit. It is a fixed function of ``battery_soc``; nothing new is observed.

``home_near`` exists for the same reason at the end of a return to launch: the reference
begins its descent onto home only within ``home_landing_radius_m`` (0.5 m) of it, goes on
with it out to ``home_landing_exit_radius_m`` (1 m) and holds its altitude outside, while
``home_offset_m``, normalised over chases that range tens of metres, puts 0.3 m and 0.7 m a
few hundredths of a standard deviation apart. Scaled by
``HOME_NEAR_SCALE_M`` and clipped, the edge sits at 0.5 units; far from home only the
direction is left, which ``home_offset_m`` already carries.

``pad_near`` does the same for the last decimetres of a touchdown: the reference holds at
its gate 0.1 m above the feet's contact height, commits, and presses once the feet are
on the pad, three states that the normalised pad offset, spread over the metres of a
descent, puts a few hundredths of a standard deviation apart. Scaled by
``PAD_NEAR_SCALE_M``, the gate and the contact are a fifth of a unit apart.

``gear_near`` resolves the contact itself, where a leaning drone's lowest foot reaches
the pad before a level drone's would: at a 30 deg lean (the 10 m/s chase) the lowest foot
hangs about 4 cm below a level drone's, as far as the touchdown gate is above the pad's
contact margin. The reference policy presses, levels or holds by that foot's height and
the tilt; ``pad_near`` carries them only through a nonlinear function of the offset and
the attitude. The geometry is the nominal airframe's landing gear (public calibration,
which domain randomisation does not change).

``action_reference`` makes the action a correction to the pad's motion. A teacher chasing
a pad at 10 m/s commands about 10 m/s, and an MLP that fits that absolute command with a
1 % error is 0.1 m/s off the pad at contact, where the feet start to slide; relative to the
pad's estimated velocity it fits a command of tenths of a m/s, whose error is as small.
The reference is ``pad_velocity_mps``: for ``sensors`` the tag's velocity, 0 until the
first detections and then filtered up to the pad's (so the reference never jumps), held
while the tag is out of view; for ``state`` the rover's true velocity. The rover GPS slope
is not used: its noise (tenths of a m/s) would go straight into the command.
:meth:`LearnerFeatures.to_world` adds the reference and :meth:`LearnerFeatures.from_world`
(a teacher's ENU command as the student's label) subtracts it; vertical speed and yaw rate
stay absolute. A model's saved space names the feature, so whoever loads it sends relative
actions through the same features.

``last_command`` and ``command_average`` are the policy's own memory: what it has been
commanding. A teacher with internal state (the reference policy's mission phase: chasing,
descending, a touchdown called off and climbing back) acts differently in two states that
look alike; a student that flies like its teacher carries that phase in its own recent
commands. They are not observed either: whoever steps the env tells the features which
command it sent, through :meth:`LearnerFeatures.to_world` (a heading-frame action) or
:meth:`LearnerFeatures.record_command` (an ENU one). :class:`LearnerObservation`,
:class:`BatchedLearnerFeatures` and the trainers do; a stream that asks for the features
and skips a step's command gets a ``RuntimeError`` rather than a silent zero.

``state`` features: ``home_offset_m``, ``drone_velocity_mps``, ``gravity_body``,
``drone_angular_velocity_radps``, the autopilot status and battery as above, and
``pad_offset_m`` (3, landing point minus drone), ``pad_relative_velocity_mps`` (3),
``pad_velocity_mps`` (2), ``pad_heading`` (2, cos and sin of the rover yaw minus the drone
yaw) and ``rover_yaw_rate_radps`` (1).

**Actions are in the heading frame too**: ``[v_forward, v_left, v_up, yaw_rate]`` (m/s,
rad/s). A frame-invariant policy cannot know which way east is, so it cannot command an
ENU velocity; the wrapper turns its action into the env's ENU setpoint with the same yaw
its observation was expressed in (:func:`heading_action_to_world`). The action space is
the env's: its horizontal bounds are equal on x and y, so the rotation keeps their meaning
(the autopilot limits the horizontal speed norm in any case).

The memory features make the wrapper stateful: :meth:`LearnerFeatures.reset` starts an
episode. Policies that see raw observations (``uav-land evaluate --policy ppo:PATH``) keep
one :class:`LearnerFeatures` per batch slot through :class:`BatchedLearnerFeatures`::

    env = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="sensors"))
    obs, info = env.reset(seed=0)   # obs["tag_offset_m"] is in the drone's heading frame
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_land_env.frames import lowest_foot_below_m
from uav_land_env.sim.airframe import AirframeConfig

LEARNER_OBS_MODES = ("sensors", "state")
AGE_CLIP_S = 10.0  # ages are clipped here: "10 s or more" is as stale as "never"
GPS_WINDOW_S = 3.0  # rover GPS fixes fitted by a line (1.2 m fixes at 10 Hz: ~0.25 m/s slope)
PAD_VELOCITY_EMA = 0.15  # the reference system's smoothing of the tag velocity
PAD_VELOCITY_MAX_GAP_S = 0.5  # detections further apart do not make a velocity sample
_BIG = 1.0e4
#: The mission's battery guard (``controllers.mission.MissionConfig.battery_failsafe_soc``):
#: below it the mission returns home instead of landing.
BATTERY_GUARD_SOC = 0.15
BATTERY_RESERVE_SCALE = 0.02  # state of charge per unit of ``battery_reserve``
#: Time constant of ``command_average``: about the length of a touchdown call-off and the
#: climb after it, and short against a whole chase or descent.
COMMAND_AVERAGE_TAU_S = 1.0
#: Metres per unit of ``home_near``: twice the reference's home landing radius, so that
#: its edge is resolved and the feature saturates soon after.
HOME_NEAR_SCALE_M = 1.0
#: Metres per unit of ``pad_near``: the body's height over the pad at the touchdown gate
#: (0.3 m) sits inside it, so that the gate, the commit and the contact are resolved.
PAD_NEAR_SCALE_M = 0.5
#: Metres per unit of ``gear_near``'s foot height: the touchdown gate (0.1 m above the
#: contact) sits at half a unit and the press margin (3 cm) at 0.15.
GEAR_NEAR_SCALE_M = 0.2
_NOMINAL_AIRFRAME = AirframeConfig()

_COMMON = {
    "home_offset_m": 3,
    "drone_velocity_mps": 3,
    "gravity_body": 3,
    "drone_angular_velocity_radps": 3,
    "autopilot_armed": 1,
    "autopilot_mode": 5,
    "battery_soc": 1,
}
LEARNER_LAYOUTS: dict[str, dict[str, int]] = {
    "sensors": {
        **_COMMON,
        "rover_gps_offset_m": 2,
        "rover_gps_fit_offset_m": 2,
        "rover_gps_velocity_mps": 2,
        "rover_gps_age_s": 1,
        "rover_gps_new": 1,
        "rover_odom_velocity_mps": 2,
        "rover_odom_age_s": 1,
        "rover_imu_yaw_rate_radps": 1,
        "rover_imu_age_s": 1,
        "tag_visible": 1,
        "tag_ids_seen": 3,
        "tag_offset_m": 3,
        "tag_heading": 2,
        "tag_age_s": 1,
        "tag_pixel_center_px": 2,
        "tag_reprojection_error_px": 1,
        "tag_memory_offset_m": 3,
        "pad_velocity_mps": 2,
    },
    "state": {
        **_COMMON,
        "pad_offset_m": 3,
        "pad_relative_velocity_mps": 3,
        "pad_velocity_mps": 2,
        "pad_heading": 2,
        "rover_yaw_rate_radps": 1,
    },
}

#: Optional features of either mode (module docstring), appended after the layout's.
LEARNER_EXTRAS: dict[str, int] = {"battery_reserve": 1, "last_command": 4,
                                  "command_average": 4, "home_near": 2, "pad_near": 3,
                                  "gear_near": 2, "action_reference": 2}
#: The extras computed from the commands sent (they need ``record_command``).
COMMAND_EXTRAS = ("last_command", "command_average")


def _check_extras(extras: Sequence[str]) -> tuple[str, ...]:
    if isinstance(extras, str) or not all(isinstance(e, str) for e in extras):
        raise TypeError(f"extras must be a list of feature names, got {extras!r}")
    unknown = [e for e in extras if e not in LEARNER_EXTRAS]
    if unknown:
        raise ValueError(f"unknown learner feature(s) {unknown} in extras; the optional "
                         f"features are {sorted(LEARNER_EXTRAS)}")
    # Canonical order, so two spellings of one set build the same buffer.
    return tuple(e for e in LEARNER_EXTRAS if e in extras)


def learner_layout(obs_mode: str, extras: Sequence[str] = ()) -> dict[str, int]:
    """Key -> size of the learner observation of ``obs_mode`` with the optional ``extras``."""
    if obs_mode not in LEARNER_LAYOUTS:
        raise ValueError(f"the learner observation is built from obs_mode 'sensors' or "
                         f"'state'; got obs_mode={obs_mode!r}")
    return {**LEARNER_LAYOUTS[obs_mode], **{e: LEARNER_EXTRAS[e] for e in _check_extras(extras)}}


def learner_observation_space(obs_mode: str, extras: Sequence[str] = ()) -> spaces.Dict:
    """The ``Dict`` space of the learner observation built from ``obs_mode`` observations."""
    return spaces.Dict({
        key: spaces.Box(-_BIG, _BIG, (size,), dtype=np.float32)
        for key, size in learner_layout(obs_mode, extras).items()
    })


def learner_obs_mode_of(space: gym.spaces.Space) -> str | None:
    """``"sensors"`` or ``"state"`` if ``space`` is that mode's learner space (with any
    optional features), else None."""
    keys = set(getattr(space, "spaces", None) or {})
    return next((mode for mode, layout in LEARNER_LAYOUTS.items()
                 if set(layout) <= keys and keys - set(layout) <= set(LEARNER_EXTRAS)), None)


def learner_extras_of(space: gym.spaces.Space) -> tuple[str, ...]:
    """The optional features a learner space carries (a model's saved space tells which
    features its observation must be built with)."""
    keys = set(getattr(space, "spaces", None) or {})
    return tuple(e for e in LEARNER_EXTRAS if e in keys)


def battery_reserve(battery_soc: float) -> float:
    """The ``battery_reserve`` feature of one state of charge (module docstring)."""
    margin = (float(battery_soc) - BATTERY_GUARD_SOC) / BATTERY_RESERVE_SCALE
    return min(1.0, max(-1.0, margin))


def _near(offset_m: Sequence[float], scale_m: float) -> list[float]:
    """``offset_m`` in units of ``scale_m``, its length clipped to 1 (the ``*_near``
    features: resolved near the target, the direction only far from it)."""
    units = [float(v) / scale_m for v in offset_m]
    length = math.hypot(*units)
    if length > 1.0:
        units = [u / length for u in units]
    return units


def home_near(home_forward_m: float, home_left_m: float) -> list[float]:
    """The ``home_near`` feature of one heading-frame home offset (module docstring)."""
    return _near((home_forward_m, home_left_m), HOME_NEAR_SCALE_M)


def pad_near(pad_offset_m: Sequence[float]) -> list[float]:
    """The ``pad_near`` feature of one heading-frame pad offset (module docstring)."""
    return _near(pad_offset_m, PAD_NEAR_SCALE_M)


def gear_near(pad_height_offset_m: float, quaternion_xyzw: Sequence[float],
              leg_length_m: float = _NOMINAL_AIRFRAME.leg_length_m,
              leg_offset_m: Sequence[float] = _NOMINAL_AIRFRAME.leg_offset_m) -> list[float]:
    """The ``gear_near`` feature: ``[foot height / GEAR_NEAR_SCALE_M clipped to [-1, 1],
    tilt_rad]`` for the pad's vertical offset from the body centre (negative: the pad is
    below) and the attitude (FLU -> ENU quaternion).

    The lowest foot hangs :func:`uav_land_env.frames.lowest_foot_below_m` below the body
    centre, so its height above the pad is ``-offset_z`` less that: 0 when a foot touches,
    ``-offset_z - L`` for a level drone."""
    depth_m, r_zz = lowest_foot_below_m(quaternion_xyzw, leg_length_m, leg_offset_m)
    units = min(1.0, max(-1.0, (-float(pad_height_offset_m) - depth_m) / GEAR_NEAR_SCALE_M))
    return [units, math.acos(max(-1.0, min(1.0, r_zz)))]


def _gear_near_feature(obs: Mapping[str, Any], values: list[float], f: Any) -> list[float]:
    q = obs["drone_quaternion_xyzw"]
    if f.obs_mode == "sensors" and f._memory_xyz is None:  # no tag fix yet: "far above"
        return [1.0, gear_near(0.0, q)[1]]
    return gear_near(values[f._slices[_PAD_OFFSET_KEY[f.obs_mode]]][2], q)


def _action_reference_feature(obs: Mapping[str, Any], values: list[float], f: Any) -> list[float]:
    if f.obs_mode == "state":
        ref = (float(obs["rover_velocity_mps"][0]), float(obs["rover_velocity_mps"][1]))
    else:
        ref = (f._pad_velocity[0], f._pad_velocity[1])
    f._reference_world = ref
    return list(values[f._slices["pad_velocity_mps"]])  # the same, in the heading frame


#: Where ``pad_near`` reads the pad offset: the dead-reckoned tag memory (it holds the
#: last fix while the tag is out of view, as it is at contact), or the privileged offset.
_PAD_OFFSET_KEY = {"sensors": "tag_memory_offset_m", "state": "pad_offset_m"}


#: How each observation-only optional feature is computed (``LEARNER_EXTRAS`` sizes); the
#: command extras are computed by :class:`LearnerFeatures` from the commands it recorded.
#: Each takes the raw observation, the learner features so far (the layout's come first)
#: and the :class:`LearnerFeatures` computing them (its mode and where each feature sits).
_EXTRA_FEATURES: dict[str, Any] = {
    "battery_reserve": lambda obs, values, f: [battery_reserve(obs["battery_soc"][0])],
    "home_near": lambda obs, values, f: home_near(*values[f._slices["home_offset_m"]][:2]),
    "pad_near": lambda obs, values, f: pad_near(
        values[f._slices[_PAD_OFFSET_KEY[f.obs_mode]]]),
    "gear_near": _gear_near_feature,
    "action_reference": _action_reference_feature,
}


def heading_action_to_world(action: np.ndarray, yaw_rad: Any) -> np.ndarray:
    """``[v_forward, v_left, v_up, yaw_rate]`` (one action or ``(n, 4)`` with ``n`` yaws)
    as the env's ENU ``[vx, vy, vz, yaw_rate]``."""
    action = np.asarray(action)
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    out = action.astype(np.float32, copy=True)
    out[..., 0] = c * action[..., 0] - s * action[..., 1]
    out[..., 1] = s * action[..., 0] + c * action[..., 1]
    return out


def world_action_to_heading(action: np.ndarray, yaw_rad: Any) -> np.ndarray:
    """The inverse of :func:`heading_action_to_world`."""
    return heading_action_to_world(action, -np.asarray(yaw_rad))


def _heading(c: float, s: float, x: float, y: float) -> tuple[float, float]:
    """World (x, y) rotated into the heading frame of yaw (cos c, sin s)."""
    return c * x + s * y, -s * x + c * y


def _yaw_and_down(q: Sequence[float]) -> tuple[float, tuple[float, float, float]]:
    """Yaw of an FLU->ENU quaternion (x, y, z, w) and world "down" in the body frame."""
    x, y, z, w = (float(v) for v in q)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    # Third row of the body->world rotation is world-up in body coordinates.
    down = (-2.0 * (x * z - w * y), -2.0 * (y * z + w * x), -(1.0 - 2.0 * (x * x + y * y)))
    return yaw, down


def _age(value: Any) -> float:
    return min(float(value[0]), AGE_CLIP_S)


class LearnerFeatures:
    """The learner observation of one episode stream (one env, or one batch slot).

    Args:
        obs_mode: the wrapped observations' mode, ``"sensors"`` or ``"state"``.
        control_dt_s: the env's control step (``config.sim.control_dt_s``), for the memory.
        home_xy_m: the home point in the observations' world frame (the env's is the origin).
        extras: optional features to add (``LEARNER_EXTRAS``), e.g. ``["battery_reserve"]``.
    """

    def __init__(self, obs_mode: str, control_dt_s: float,
                 home_xy_m: tuple[float, float] = (0.0, 0.0),
                 extras: Sequence[str] = ()) -> None:
        self.extras = _check_extras(extras)
        self.space = learner_observation_space(obs_mode, self.extras)
        if not (isinstance(control_dt_s, int | float) and control_dt_s > 0):
            raise ValueError(f"control_dt_s must be a positive number, got {control_dt_s!r}")
        self.obs_mode = obs_mode
        self.control_dt_s = float(control_dt_s)
        self.home_xy_m = (float(home_xy_m[0]), float(home_xy_m[1]))
        # Where each feature sits in the flat buffer (the extras read the layout's too).
        self._slices: dict[str, slice] = {}
        offset = 0
        for key, size in learner_layout(obs_mode, self.extras).items():
            self._slices[key] = slice(offset, offset + size)
            offset += size
        self.size = offset
        self.heading_yaw_rad = 0.0  # the yaw the last observation was expressed in
        self._needs_commands = any(e in COMMAND_EXTRAS for e in self.extras)
        self.relative_actions = "action_reference" in self.extras
        self._command_gain = min(1.0, self.control_dt_s / COMMAND_AVERAGE_TAU_S)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: call before its first observation."""
        self._time_s = 0.0
        self._started = False
        self._gps_fixes: deque[tuple[float, float, float]] = deque()  # time, x, y
        self._last_fix_time_s: float | None = None
        self._memory_xyz: list[float] | None = None  # world-frame offset, dead-reckoned
        self._last_detection: tuple[float, float, float] | None = None  # time, x, y
        self._pad_velocity = [0.0, 0.0]  # world frame
        self._reference_world = (0.0, 0.0)  # what relative actions add (action_reference)
        self._last_command = [0.0, 0.0, 0.0, 0.0]  # ENU, as sent
        self._command_average = [0.0, 0.0, 0.0, 0.0]  # ENU
        self._command_recorded = False

    def record_command(self, world_action: Any) -> None:
        """Tell the features the ENU command ``[vx, vy, vz, yaw_rate]`` sent to the env after
        the last observation (needed by the command extras; harmless otherwise)."""
        if np.size(world_action) != 4:
            raise ValueError(f"record_command takes one [vx, vy, vz, yaw_rate] command, got "
                             f"shape {np.shape(world_action)}")
        if not self._needs_commands:  # nothing reads them: keep the per-step path lean
            return
        command = [float(v) for v in np.asarray(world_action, dtype=np.float64).reshape(-1)]
        self._last_command = command
        g = self._command_gain
        self._command_average = [a + g * (c - a)
                                 for a, c in zip(self._command_average, command, strict=True)]
        self._command_recorded = True

    def to_world(self, action: Any) -> np.ndarray:
        """A heading-frame action for the last observation as the env's ENU setpoint,
        recorded as the command sent (:meth:`record_command`). With ``action_reference``
        the action's horizontal part is relative to that reference (module docstring)."""
        world = heading_action_to_world(action, self.heading_yaw_rad)
        if self.relative_actions:
            world[0] += self._reference_world[0]
            world[1] += self._reference_world[1]
        self.record_command(world)
        return world

    def from_world(self, world_action: Any) -> np.ndarray:
        """The inverse of :meth:`to_world` (without recording): the heading-frame action
        that sends the ENU setpoint ``world_action`` after the last observation, e.g. a
        teacher's command as the student's label."""
        world = np.array(world_action, dtype=np.float64).reshape(4)
        if self.relative_actions:
            world[0] -= self._reference_world[0]
            world[1] -= self._reference_world[1]
        return world_action_to_heading(world, self.heading_yaw_rad)

    def __call__(self, obs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """The learner observation for the next raw observation of the episode."""
        if self._started:
            self._time_s += self.control_dt_s
            if self._needs_commands and not self._command_recorded:
                raise RuntimeError(
                    "the learner features include the commands sent (last_command / "
                    "command_average) but no command was recorded for the last step; turn "
                    "the policy's action into the env's setpoint with LearnerFeatures.to_world "
                    "or pass the setpoint sent to LearnerFeatures.record_command")
        self._started = True
        self._command_recorded = False
        values = self._sensors(obs) if self.obs_mode == "sensors" else self._state(obs)
        if self._needs_commands:
            c, s = math.cos(self.heading_yaw_rad), math.sin(self.heading_yaw_rad)
        for extra in self.extras:  # in LEARNER_EXTRAS order, after the layout's features
            if extra in COMMAND_EXTRAS:
                vx, vy, vz, yaw_rate = (self._last_command if extra == "last_command"
                                        else self._command_average)
                values += [*_heading(c, s, vx, vy), vz, yaw_rate]
            else:
                values += _EXTRA_FEATURES[extra](obs, values, self)
        buffer = np.asarray(values, dtype=np.float32)
        return {key: buffer[part] for key, part in self._slices.items()}

    # ------------------------------------------------------------------ parts
    def _drone(self, obs: Mapping[str, Any]) -> tuple[list[float], float, float, float]:
        """The common features, and the drone's yaw with its cosine and sine."""
        yaw, down = _yaw_and_down(obs["drone_quaternion_xyzw"])
        self.heading_yaw_rad = yaw
        c, s = math.cos(yaw), math.sin(yaw)
        px, py, pz = (float(v) for v in obs["drone_position_m"])
        vx, vy, vz = (float(v) for v in obs["drone_velocity_mps"])
        home = _heading(c, s, self.home_xy_m[0] - px, self.home_xy_m[1] - py)
        values = [*home, -pz, *_heading(c, s, vx, vy), vz, *down,
                  *(float(v) for v in obs["drone_angular_velocity_radps"]),
                  float(obs["autopilot_armed"][0]), *(float(v) for v in obs["autopilot_mode"]),
                  float(obs["battery_soc"][0])]
        return values, yaw, c, s

    def _state(self, obs: Mapping[str, Any]) -> list[float]:
        values, yaw, c, s = self._drone(obs)
        rx, ry, rz = (float(v) for v in obs["relative_position_m"])
        wx, wy, wz = (float(v) for v in obs["relative_velocity_mps"])
        ux, uy = (float(v) for v in obs["rover_velocity_mps"][:2])
        heading = float(obs["rover_yaw_rad"][0]) - yaw
        values += [*_heading(c, s, rx, ry), rz, *_heading(c, s, wx, wy), wz,
                   *_heading(c, s, ux, uy), math.cos(heading), math.sin(heading),
                   float(obs["rover_yaw_rate_radps"][0])]
        return values

    def _sensors(self, obs: Mapping[str, Any]) -> list[float]:
        values, yaw, c, s = self._drone(obs)
        t = self._time_s
        px, py = float(obs["drone_position_m"][0]), float(obs["drone_position_m"][1])
        vx, vy = float(obs["drone_velocity_mps"][0]), float(obs["drone_velocity_mps"][1])
        dt = self.control_dt_s

        # ---- rover GPS: newest fix, and a line through the fixes of the last window
        gps_age = float(obs["rover_gps_age_s"][0])
        if gps_age < AGE_CLIP_S:
            fix_time = t - gps_age
            if self._last_fix_time_s is None or fix_time > self._last_fix_time_s + 1e-6:
                gx, gy = (float(v) for v in obs["rover_gps_position_m"])
                self._gps_fixes.append((fix_time, gx, gy))
                self._last_fix_time_s = fix_time
        while self._gps_fixes and self._gps_fixes[0][0] < t - GPS_WINDOW_S:
            self._gps_fixes.popleft()
        if gps_age < AGE_CLIP_S:
            gx, gy = (float(v) for v in obs["rover_gps_position_m"])
            gps_offset = _heading(c, s, gx - px, gy - py)
        else:
            gps_offset = (0.0, 0.0)
        fit_offset, fit_velocity = self._gps_fit(t, px, py, c, s)
        values += [*gps_offset, *fit_offset, *fit_velocity, _age(obs["rover_gps_age_s"]),
                   float(obs["rover_gps_new"][0]),
                   *(float(v) for v in obs["rover_odom_velocity_mps"]),
                   _age(obs["rover_odom_age_s"]), float(obs["rover_imu_yaw_rate_radps"][0]),
                   _age(obs["rover_imu_age_s"])]

        # ---- tag: this step's detection, and the memory of the last one
        detected = float(obs["tag_visible"][0]) > 0.5 and float(obs["tag_age_s"][0]) <= 1e-6
        tx, ty, tz = (float(v) for v in obs["tag_position_m"])
        if detected:
            if self._last_detection is not None:
                gap = t - self._last_detection[0]
                if 0.0 < gap <= PAD_VELOCITY_MAX_GAP_S:
                    sample = (vx + (tx - self._last_detection[1]) / gap,
                              vy + (ty - self._last_detection[2]) / gap)
                    for i in (0, 1):
                        self._pad_velocity[i] += PAD_VELOCITY_EMA * (
                            sample[i] - self._pad_velocity[i])
            self._last_detection = (t, tx, ty)
            self._memory_xyz = [tx, ty, tz]
        elif self._memory_xyz is not None:
            self._memory_xyz[0] += (self._pad_velocity[0] - vx) * dt
            self._memory_xyz[1] += (self._pad_velocity[1] - vy) * dt
            self._memory_xyz[2] -= float(obs["drone_velocity_mps"][2]) * dt
        if detected:
            tag_yaw = float(obs["tag_yaw_rad"][0]) - yaw
            tag_heading = (math.cos(tag_yaw), math.sin(tag_yaw))
            tag_offset = (*_heading(c, s, tx, ty), tz)
        else:
            tag_heading, tag_offset = (0.0, 0.0), (0.0, 0.0, 0.0)
        memory = (0.0, 0.0, 0.0) if self._memory_xyz is None else (
            *_heading(c, s, self._memory_xyz[0], self._memory_xyz[1]), self._memory_xyz[2])
        values += [float(obs["tag_visible"][0]), *(float(v) for v in obs["tag_ids_seen"]),
                   *tag_offset, *tag_heading, _age(obs["tag_age_s"]),
                   *(float(v) for v in obs["tag_pixel_center_px"]),
                   float(obs["tag_reprojection_error_px"][0]), *memory,
                   *_heading(c, s, *self._pad_velocity)]
        return values

    def _gps_fit(self, t: float, px: float, py: float, c: float,
                 s: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Least-squares line through the windowed fixes: (offset now, velocity), heading."""
        n = len(self._gps_fixes)
        if n == 0:
            return (0.0, 0.0), (0.0, 0.0)
        times = [f[0] for f in self._gps_fixes]
        mean_t = sum(times) / n
        mean_x = sum(f[1] for f in self._gps_fixes) / n
        mean_y = sum(f[2] for f in self._gps_fixes) / n
        velocity = (0.0, 0.0)
        if n >= 3:
            spread = sum((ti - mean_t) ** 2 for ti in times)
            if spread > 1e-9:
                velocity = (
                    sum((f[0] - mean_t) * (f[1] - mean_x) for f in self._gps_fixes) / spread,
                    sum((f[0] - mean_t) * (f[2] - mean_y) for f in self._gps_fixes) / spread,
                )
        x_now = mean_x + velocity[0] * (t - mean_t)
        y_now = mean_y + velocity[1] * (t - mean_t)
        return _heading(c, s, x_now - px, y_now - py), _heading(c, s, *velocity)


class BatchedLearnerFeatures:
    """One :class:`LearnerFeatures` per batch slot, for policies fed raw observations.

    ``features(obs, episode_start)`` takes a single observation (a dict of 1-D arrays) or a
    batch (a dict of ``(n, ...)`` arrays) and returns the learner observation in the same
    form; slot ``i`` is reset where ``episode_start[i]`` is true (``None``: no reset).
    """

    def __init__(self, obs_mode: str, control_dt_s: float, n: int = 1,
                 extras: Sequence[str] = ()) -> None:
        self.obs_mode, self.control_dt_s, self.extras = obs_mode, control_dt_s, tuple(extras)
        self.slots = [LearnerFeatures(obs_mode, control_dt_s, extras=self.extras)
                      for _ in range(n)]
        self.space = self.slots[0].space

    def __call__(self, obs: Mapping[str, np.ndarray],
                 episode_start: Any = None) -> dict[str, np.ndarray]:
        batched = np.ndim(obs["battery_soc"]) == 2  # a key of both modes
        n = obs["battery_soc"].shape[0] if batched else 1
        while len(self.slots) < n:
            self.slots.append(LearnerFeatures(self.obs_mode, self.control_dt_s,
                                              extras=self.extras))
        starts = (np.zeros(n, dtype=bool) if episode_start is None
                  else np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,)))
        rows = []
        for i in range(n):
            if starts[i]:
                self.slots[i].reset()
            rows.append(self.slots[i]({k: v[i] for k, v in obs.items()} if batched else obs))
        self._batched, self._n = batched, n
        if not batched:
            return rows[0]
        return {key: np.stack([row[key] for row in rows]) for key in rows[0]}

    def to_world(self, action: np.ndarray) -> np.ndarray:
        """Heading-frame actions for the last observations as ENU setpoints (recorded as
        each slot's command sent)."""
        if np.ndim(action) == 1:
            return self.slots[0].to_world(action)
        # Row by row through each slot's own features (more slots than rows: ok), so that
        # a batch sends exactly what one env would, relative actions included.
        rows = [slot.to_world(row) for slot, row in zip(self.slots, action, strict=False)]
        return np.asarray(rows, dtype=np.float32).reshape(-1, 4)


class LearnerObservation(gym.Wrapper):
    """Gives the learner observation (module docstring) instead of the env's own, and takes
    heading-frame actions.

    The wrapped env must have ``obs_mode`` ``"sensors"`` or ``"state"``; the learner
    observation of ``state`` is for state-based RL and debugging (it reads truth).
    ``extras`` names optional features (``LEARNER_EXTRAS``).
    """

    def __init__(self, env: gym.Env, extras: Sequence[str] = ()) -> None:
        super().__init__(env)
        obs_mode = getattr(env.unwrapped, "obs_mode", None)
        if obs_mode not in LEARNER_OBS_MODES:
            raise ValueError(f"LearnerObservation wraps an env with obs_mode 'sensors' or "
                             f"'state'; this env has obs_mode={obs_mode!r}")
        self.features = LearnerFeatures(obs_mode, env.unwrapped.config.sim.control_dt_s,
                                        extras=extras)
        self.observation_space = self.features.space

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.features.reset()
        return self.features(obs), info

    def step(self, action):
        if np.shape(action) == (4,):  # anything else: the env's own error names the problem
            action = self.features.to_world(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.features(obs), reward, terminated, truncated, info
