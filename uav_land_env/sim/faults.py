"""Scheduled faults: what goes wrong in an episode, and when.

The ``faults`` block of :class:`~uav_land_env.config.EnvConfig` configures them (every
fault off by default, and then the environment skips all fault handling, so an episode
is bit-identical to one without this module). At reset the environment draws a
:class:`FaultSchedule` from its own seed sequence (:func:`fault_seed_sequence`, derived
from, never drawn from, the env's generator, so enabling a fault changes no other random
draw) and queries it once per control step.

Faults (the names reported in ``info["faults"]``)

==========================  ==============================================================
``tag_occlusion``           the pad is covered (``kind: cover``) or the camera is blinded
                            by glare (``kind: glare``): no detection, ``tag_age_s`` grows.
                            With ``tag_source="render"`` the image itself is changed (the
                            pad's image area painted flat grey, or the whole frame
                            saturated) and the real detector runs on it.
``camera_frame_drop``       no new camera frame: the tag block reports no detection and a
                            growing age; in ``obs_mode="rgb"`` the image is the last frame
                            delivered before the drop (black if none was).
``gps_dropout``             no new rover GPS fix (``rover_gps_new = 0``, the age grows).
``gps_bias_jump``           a constant offset of ``magnitude_m`` (direction drawn per event)
                            added to every rover GPS fix of the window.
``wheel_odometry_dropout``  no new rover wheel odometry.
``offboard_link_loss``      the agent's setpoints do not reach the autopilot. After
                            ``autopilot.offboard_loss_timeout_s`` (1 s) the autopilot's
                            failsafe switches to HOLD (``autopilot_mode`` shows it); when
                            setpoints arrive again it re-enters OFFBOARD after
                            ``autopilot.offboard_entry_s`` (0.5 s) of stream (PX4 needs a
                            new mode request: the companion computer is assumed to re-send
                            it, as the PX4 ROS 2 offboard examples do on every tick).
``low_battery``             the episode starts with a state of charge drawn in
                            ``initial_soc`` (reported for the whole episode).
``fast_drain``              the battery drains ``drain_multiplier`` times faster.
``rover_stop``              the rover brakes at ``deceleration_mps2`` to a standstill and
                            stays stopped for the window, then drives on.
``rover_turn``              the rover leaves its path with a sudden heading change of
                            ``heading_change_rad`` spread over the window, and follows the
                            rotated path afterwards.
==========================  ==============================================================

When a timed fault is active (:class:`FaultTiming`) is the union of

* ``windows``: fixed windows ``{start_s, duration_s}`` in episode time;
* random events, a Poisson process of ``rate_per_min`` events per minute whose starts
  fall inside ``time_range_s``, each lasting a duration drawn uniformly in ``duration_s``
  (``[min, max]``; equal values for a fixed duration);
* one event triggered by the mission: with ``below_height_m`` set, it starts at the first
  control step (inside ``time_range_s``) at which the drone's landing gear is less than
  ``below_height_m`` above the pad surface while the drone is within
  ``trigger_radius_m`` of the landing point horizontally (over the pad, descending), and
  lasts a duration drawn in ``duration_s``.

Overlapping events simply keep the fault active. Every fault draws from its own child of
the fault seed sequence, so configuring one fault never changes another's events.

Example (YAML)::

    faults:
      gps_dropout:
        windows: [{start_s: 4.0, duration_s: 10.0}]
      gps_bias_jump: {rate_per_min: 2.0, duration_s: [5.0, 10.0], magnitude_m: 3.0}
      tag_occlusion: {below_height_m: 1.5, duration_s: [3.0, 3.0]}
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uav_land_env.validation import (
    check_choice,
    check_range,
    check_vector,
)

#: Every fault, in the order their generators are spawned (append new ones at the end).
FAULT_NAMES = (
    "tag_occlusion",
    "camera_frame_drop",
    "gps_dropout",
    "gps_bias_jump",
    "wheel_odometry_dropout",
    "offboard_link_loss",
    "low_battery",
    "fast_drain",
    "rover_stop",
    "rover_turn",
)
OCCLUSION_KINDS = ("cover", "glare")
TURN_DIRECTIONS = ("random", "left", "right")
#: Longest episode time a fault may be scheduled at (about 28 h: far past any time limit).
MAX_FAULT_TIME_S = 1.0e5
# Spawn-key entry that marks the faults' stream (any constant unlikely to be used by a
# plain ``SeedSequence.spawn``, whose children count up from 0).
_FAULTS_STREAM = 0xFA017
_TIME_TOLERANCE_S = 1e-6


@dataclass(frozen=True)
class FaultWindow:
    """One fixed window of a fault: active from ``start_s`` for ``duration_s`` seconds."""

    start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        check_range("start_s", self.start_s, 0.0, MAX_FAULT_TIME_S)
        check_range("duration_s", self.duration_s, 0.0, MAX_FAULT_TIME_S, low_inclusive=False)


def _as_window(value: Any, index: int) -> FaultWindow:
    # Python callers may write a window as a pair; YAML goes through the loader's mapping.
    if isinstance(value, FaultWindow):
        return value
    if isinstance(value, Mapping):
        return FaultWindow(**value)
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return FaultWindow(*value)
    raise TypeError(
        f"windows[{index}] must be {{start_s: ..., duration_s: ...}}, got {value!r}"
    )


@dataclass(frozen=True)
class FaultTiming:
    """When one fault is active (see the module docstring).

    Attributes:
        windows: fixed windows, each ``{start_s, duration_s}``.
        rate_per_min: random events per minute (Poisson), 0 for none.
        duration_s: ``[min, max]`` duration of a random or triggered event, drawn uniformly.
        time_range_s: ``[earliest, latest]`` start of a random or triggered event.
        below_height_m: start one event when the landing gear first comes this close to
            the pad surface over the pad (``None``: no triggered event).
    """

    windows: tuple[FaultWindow, ...] = ()
    rate_per_min: float = 0.0
    duration_s: tuple[float, float] = (1.0, 1.0)
    time_range_s: tuple[float, float] = (0.0, MAX_FAULT_TIME_S)
    below_height_m: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.windows, (str, bytes)) or not isinstance(self.windows, (list, tuple)):
            raise TypeError(f"windows must be a list of {{start_s, duration_s}}, got "
                            f"{self.windows!r}")
        object.__setattr__(
            self, "windows", tuple(_as_window(w, i) for i, w in enumerate(self.windows))
        )
        check_range("rate_per_min", self.rate_per_min, 0.0, 60.0)
        shortest, longest = check_vector("duration_s", self.duration_s, 2, 0.0, MAX_FAULT_TIME_S)
        if not 0.0 < shortest <= longest:
            raise ValueError(
                f"duration_s must be [min, max] with 0 < min <= max, got {[shortest, longest]}"
            )
        object.__setattr__(self, "duration_s", (shortest, longest))
        earliest, latest = check_vector("time_range_s", self.time_range_s, 2, 0.0,
                                        MAX_FAULT_TIME_S)
        if earliest > latest:
            raise ValueError(
                f"time_range_s must be [earliest, latest] with earliest <= latest, got "
                f"{[earliest, latest]}"
            )
        object.__setattr__(self, "time_range_s", (earliest, latest))
        if self.below_height_m is not None:
            check_range("below_height_m", self.below_height_m, 0.0, 100.0, low_inclusive=False)

    @property
    def enabled(self) -> bool:
        """Whether this fault can happen at all."""
        return bool(self.windows) or self.rate_per_min > 0.0 or self.below_height_m is not None


@dataclass(frozen=True)
class TagOcclusionConfig(FaultTiming):
    """Tag occlusion; ``kind``: ``"cover"`` (the pad is covered) or ``"glare"`` (the frame
    is saturated). Both make every tag source report no detection.

    Attributes:
        kind: ``"cover"`` (the pad is covered) or ``"glare"`` (the frame is saturated).
    """

    kind: str = "cover"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice("kind", self.kind, OCCLUSION_KINDS)


@dataclass(frozen=True)
class GpsBiasJumpConfig(FaultTiming):
    """A GPS bias jump: ``magnitude_m`` added to the fix, in a direction drawn per event.

    Attributes:
        magnitude_m: size of the offset added to every rover GPS fix of an event.
    """

    magnitude_m: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("magnitude_m", self.magnitude_m, 0.0, 1000.0)


@dataclass(frozen=True)
class FastDrainConfig(FaultTiming):
    """Faster battery drain while active: ``drain_multiplier`` times the normal draw.

    Attributes:
        drain_multiplier: factor on the battery's draw while the fault is active.
    """

    drain_multiplier: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("drain_multiplier", self.drain_multiplier, 0.0, 1000.0)


@dataclass(frozen=True)
class RoverStopConfig(FaultTiming):
    """A sudden rover stop: brake at ``deceleration_mps2`` and stay stopped while active.

    Attributes:
        deceleration_mps2: braking deceleration to the standstill.
    """

    deceleration_mps2: float = 5.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("deceleration_mps2", self.deceleration_mps2, 0.0, 50.0, low_inclusive=False)


@dataclass(frozen=True)
class RoverTurnConfig(FaultTiming):
    """A sudden rover turn of ``heading_change_rad``, spread evenly over the event.

    ``direction``: ``"left"`` (counter-clockwise), ``"right"`` or ``"random"`` (drawn per
    event).

    Attributes:
        heading_change_rad: total heading change of one event, spread evenly over it.
        direction: ``"left"`` (counter-clockwise), ``"right"`` or ``"random"`` (drawn per
            event).
    """

    heading_change_rad: float = 0.8
    direction: str = "random"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("heading_change_rad", self.heading_change_rad, 0.0, 2.0 * math.pi)
        check_choice("direction", self.direction, TURN_DIRECTIONS)


@dataclass(frozen=True)
class LowBatteryConfig:
    """A low battery at the start: the state of charge is drawn uniformly in
    ``initial_soc = [min, max]`` (``None``: off, the battery starts at
    ``battery.initial_soc``).

    Attributes:
        initial_soc: ``[min, max]`` of the state of charge at the start, drawn uniformly
            (``None``: off).
    """

    initial_soc: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.initial_soc is not None:
            low, high = check_vector("initial_soc", self.initial_soc, 2, 0.0, 1.0)
            if low > high:
                raise ValueError(f"initial_soc must be [min, max], got {[low, high]}")
            object.__setattr__(self, "initial_soc", (low, high))

    @property
    def enabled(self) -> bool:
        return self.initial_soc is not None


@dataclass(frozen=True)
class FaultsConfig:
    """Every fault of an episode (all off by default); see the module docstring.

    Attributes:
        trigger_radius_m: horizontal distance from the landing point within which a
            ``below_height_m`` trigger counts the drone as over the pad.
    """

    tag_occlusion: TagOcclusionConfig = field(default_factory=TagOcclusionConfig)
    camera_frame_drop: FaultTiming = field(default_factory=FaultTiming)
    gps_dropout: FaultTiming = field(default_factory=FaultTiming)
    gps_bias_jump: GpsBiasJumpConfig = field(default_factory=GpsBiasJumpConfig)
    wheel_odometry_dropout: FaultTiming = field(default_factory=FaultTiming)
    offboard_link_loss: FaultTiming = field(default_factory=FaultTiming)
    low_battery: LowBatteryConfig = field(default_factory=LowBatteryConfig)
    fast_drain: FastDrainConfig = field(default_factory=FastDrainConfig)
    rover_stop: RoverStopConfig = field(default_factory=RoverStopConfig)
    rover_turn: RoverTurnConfig = field(default_factory=RoverTurnConfig)
    trigger_radius_m: float = 1.0

    def __post_init__(self) -> None:
        check_range("trigger_radius_m", self.trigger_radius_m, 0.0, 100.0, low_inclusive=False)

    @property
    def enabled(self) -> bool:
        """Whether any fault is configured (if not, the env skips fault handling)."""
        return any(getattr(self, name).enabled for name in FAULT_NAMES)


@dataclass(frozen=True)
class FaultEvent:
    """One scheduled occurrence of a fault, active for ``start_s <= t < end_s``.

    ``value`` is the event's parameter where the fault has one: the GPS offset ``(dx, dy)``
    in metres, the rover's extra yaw rate in rad/s, the drain multiplier.
    """

    name: str
    start_s: float
    end_s: float
    source: str  # "window", "random", "trigger" or "start" (a low battery)
    value: Any = None


def _is_active(event: FaultEvent, time_s: float) -> bool:
    # The simulation clock accumulates float error: a window [1.0, 3.0) must cover the
    # control steps at 1.0 ... 2.95 s, not start a step late.
    return event.start_s - _TIME_TOLERANCE_S <= time_s < event.end_s - _TIME_TOLERANCE_S


def fault_seed_sequence(
    np_random: np.random.Generator, episode_index: int
) -> np.random.SeedSequence:
    """The faults' own seed sequence for an episode, derived from the env's generator.

    It is a child of the seed sequence that seeded ``np_random`` (gymnasium seeds its
    generator through one), keyed by ``episode_index`` (episodes since the last seeded
    reset), so the same seed gives the same faults and the env's own stream of draws is
    untouched. A generator built without a seed sequence gives one draw instead.
    """
    parent = getattr(np_random.bit_generator, "seed_seq", None)
    if not isinstance(parent, np.random.SeedSequence):
        return np.random.SeedSequence(int(np_random.integers(2**63)))
    return np.random.SeedSequence(
        parent.entropy, spawn_key=(*parent.spawn_key, _FAULTS_STREAM, int(episode_index))
    )


class FaultSchedule:
    """The faults of one episode: fixed and random events drawn at construction, triggered
    events added by :meth:`update`, and what is active at a time."""

    def __init__(
        self,
        config: FaultsConfig,
        seed_sequence: np.random.SeedSequence,
        episode_duration_s: float,
    ) -> None:
        self.config = config
        self.events: list[FaultEvent] = []
        # Armed height triggers: (name, timing, duration_s, value), drawn up front.
        self._pending: list[tuple[str, FaultTiming, float, Any]] = []
        self.initial_soc: float | None = None
        generators = {
            name: np.random.default_rng(child)
            for name, child in zip(FAULT_NAMES, seed_sequence.spawn(len(FAULT_NAMES)),
                                   strict=True)
        }
        for name in FAULT_NAMES:
            spec = getattr(config, name)
            rng = generators[name]
            if name == "low_battery":
                if spec.enabled:
                    self.initial_soc = float(rng.uniform(*spec.initial_soc))
                    self.events.append(FaultEvent(name, 0.0, math.inf, "start"))
                continue
            if spec.enabled:
                self._schedule(name, spec, rng, episode_duration_s)
        self.events.sort(key=lambda event: (event.start_s, event.name))

    # ------------------------------------------------------------------ drawing
    def _schedule(
        self, name: str, spec: FaultTiming, rng: np.random.Generator, episode_duration_s: float
    ) -> None:
        for window in spec.windows:
            duration = window.duration_s
            self.events.append(FaultEvent(name, window.start_s, window.start_s + duration,
                                          "window", self._draw_value(name, spec, rng, duration)))
        if spec.rate_per_min > 0.0:
            earliest, latest = spec.time_range_s
            latest = min(latest, episode_duration_s)
            mean_gap_s = 60.0 / spec.rate_per_min
            start = earliest + rng.exponential(mean_gap_s)
            while start <= latest:
                duration = float(rng.uniform(*spec.duration_s))
                self.events.append(FaultEvent(name, float(start), float(start) + duration,
                                              "random",
                                              self._draw_value(name, spec, rng, duration)))
                start += rng.exponential(mean_gap_s)
        if spec.below_height_m is not None:
            # Drawn now, so the draws do not depend on when (or whether) it fires.
            duration = float(rng.uniform(*spec.duration_s))
            self._pending.append((name, spec, duration,
                                  self._draw_value(name, spec, rng, duration)))

    @staticmethod
    def _draw_value(name: str, spec: FaultTiming, rng: np.random.Generator,
                    duration_s: float) -> Any:
        if name == "gps_bias_jump":
            bearing = rng.uniform(-math.pi, math.pi)
            return (spec.magnitude_m * math.cos(bearing), spec.magnitude_m * math.sin(bearing))
        if name == "rover_turn":
            sign = {"left": 1.0, "right": -1.0}.get(spec.direction)
            draw = rng.uniform(-1.0, 1.0)  # drawn whatever the direction, for stable draws
            if sign is None:
                sign = 1.0 if draw >= 0.0 else -1.0
            return sign * spec.heading_change_rad / duration_s
        if name == "fast_drain":
            return spec.drain_multiplier
        return None

    # ------------------------------------------------------------------ queries
    def update(
        self, time_s: float, height_above_pad_m: float, distance_to_pad_m: float
    ) -> frozenset[str]:
        """Fire the triggers that the drone's state meets now; return the active faults.

        ``height_above_pad_m`` is the landing gear's height above the pad surface and
        ``distance_to_pad_m`` the drone's horizontal distance to the landing point (truth:
        the simulator decides when the world does something to the drone).
        """
        if self._pending and distance_to_pad_m <= self.config.trigger_radius_m:
            still_pending = []
            for trigger in self._pending:
                name, spec, duration, value = trigger
                earliest, latest = spec.time_range_s
                if earliest <= time_s <= latest and height_above_pad_m < spec.below_height_m:
                    self.events.append(FaultEvent(name, time_s, time_s + duration, "trigger",
                                                  value))
                else:
                    still_pending.append(trigger)
            if len(still_pending) != len(self._pending):
                self._pending = still_pending
                self.events.sort(key=lambda event: (event.start_s, event.name))
        return self.active(time_s)

    def active(self, time_s: float) -> frozenset[str]:
        """Names of the faults active at ``time_s`` (among the events scheduled so far)."""
        return frozenset(e.name for e in self.events if _is_active(e, time_s))

    def value(self, name: str, time_s: float) -> Any:
        """The parameter of the (first) active event of ``name``, or ``None``."""
        for event in self.events:
            if event.name == name and _is_active(event, time_s):
                return event.value
        return None

    def gps_offset_m(self, time_s: float) -> tuple[float, float]:
        """Sum of the active GPS bias jumps, ENU metres."""
        dx = dy = 0.0
        for event in self.events:
            if event.name == "gps_bias_jump" and _is_active(event, time_s):
                dx += event.value[0]
                dy += event.value[1]
        return dx, dy

    def rover_turn_rate_radps(self, time_s: float) -> float:
        """Extra rover yaw rate of the active turns, rad/s (CCW positive)."""
        return sum((e.value for e in self.events
                    if e.name == "rover_turn" and _is_active(e, time_s)), 0.0)

    def drain_multiplier(self, time_s: float) -> float:
        """Battery drain multiplier of the active fast-drain events (1 when none)."""
        multiplier = self.value("fast_drain", time_s)
        return 1.0 if multiplier is None else float(multiplier)
