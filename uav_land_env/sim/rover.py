"""The ground rover: where its roof is, how fast it moves, and where it goes next.

The rover is kinematic and non-holonomic: it moves along a :class:`~.trajectories.Path`
at its heading (no side slip), its speed follows a profile under an acceleration limit and
the path's curve-and-stop :class:`~.trajectories.SpeedLimit`, and its yaw rate is
``speed * curvature``. No physics engine is involved; the PyBullet side only places the
rover's body at the pose this class reports.

Each episode :meth:`Rover.reset` draws, from the generator it is given and in this order:
the trajectory kind (for ``"random"``), the start position (uniform in a disc of radius
``start_position_jitter_m``), the start heading (uniform within ``start_yaw_jitter_rad``),
the cruise speed (uniform within ``speed_jitter_mps``, clipped to ``[0, 12]`` m/s) and, for
``random_waypoints``, the waypoints. Every draw happens whatever the jitters are, so one
seed gives one episode.

The rover starts at rest and accelerates to its cruise speed. ``stop_and_go`` cruises for
``stop_and_go_drive_s`` (counted from the moment it starts moving, its acceleration
included), brakes at ``max_accel_mps2`` to a standstill, waits ``stop_and_go_stop_s`` and
starts again. Every other kind keeps its cruise speed except where a curve (yaw-rate
limit) asks for less. The path is built long enough for ``duration_s`` at cruise speed;
an episode that lasts longer (a raised or removed time limit) gets the path continued,
twice as long each time, before the rover would reach its braking zone, so episodes of
any length drive on.

Faults (``sim/faults.py``) act through two attributes the environment sets each control
step: ``stop_deceleration_mps2`` (brake to a standstill while set) and
``turn_rate_radps`` (an extra yaw rate that turns the rover, and its path with it).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from uav_land_env.frames import wrap_angle_fast
from uav_land_env.sim.trajectories import (
    MAX_ROVER_SPEED_MPS,
    TRAJECTORY_KINDS,
    Path,
    SpeedLimit,
    make_path,
    make_speed_limit,
)
from uav_land_env.validation import (
    check_choice,
    check_positive,
    check_range,
    check_vector,
)

TRAJECTORY_CHOICES = (*TRAJECTORY_KINDS, "random")
"""Values accepted by ``RoverConfig.trajectory``: the concrete kinds, or one drawn per episode."""

_PATH_MARGIN_M = 1.0  # path beyond the planned drive, so the rover never runs off it early
#: Seconds of cruising left before the path's braking zone at which the path is extended,
#: so that an episode longer than the one it was built for never sees the rover park.
_EXTEND_LOOKAHEAD_S = 2.0

#: ``(low, high)`` of every number of :class:`RoverConfig`, inclusive: what a real ground
#: vehicle does, in a world the drone chases it across (``task.max_rover_distance_m`` is
#: 100 m by default). The bounds also keep a reset cheap and exact: the path is sampled
#: every 5 cm and its periodic shapes are measured a whole loop at a time, so the slowest
#: braking (0.1 m/s^2 from 12 m/s: 720 m) and the longest loop (a 200 m circle or figure
#: eight, about 1.3 km) keep a 2 min episode's path to a few 10^4 samples, built in tens
#: of ms; and 1 km from the origin, positions keep 10^-13 m of resolution.
ROVER_RANGES: dict[str, tuple[float, float]] = {
    "speed_mps": (0.0, MAX_ROVER_SPEED_MPS),
    "speed_jitter_mps": (0.0, MAX_ROVER_SPEED_MPS),
    "start_position_m": (-1000.0, 1000.0),  # each coordinate
    "start_position_jitter_m": (0.0, 100.0),
    "start_yaw_rad": (-math.pi, math.pi),
    "start_yaw_jitter_rad": (0.0, math.pi),
    "max_accel_mps2": (0.1, 20.0),  # a gentle cart to an emergency stop
    "max_yaw_rate_radps": (0.05, 10.0),  # a skid-steer robot spins at a few rad/s
    "circle_radius_m": (1.0, 200.0),
    "figure8_half_width_m": (3.0, 200.0),  # its tightest turn, a third of it: 1 m at least
    "lane_width_m": (0.1, 20.0),
    "lane_change_length_m": (1.0, 500.0),
    "lane_change_period_m": (2.0, 1000.0),
    "stop_and_go_drive_s": (0.1, 600.0),
    "stop_and_go_stop_s": (0.1, 600.0),
    "waypoint_area_m": (1.0, 1000.0),
    "waypoint_min_turn_radius_m": (0.5, 200.0),
    "roof_size_m": (0.1, 5.0),  # each side
    # The chassis box starts 0.15 m up (pad_geometry.ROVER_CHASSIS_CLEARANCE_M).
    "roof_height_m": (0.2, 3.0),
}
_DRIVE, _BRAKE, _STOP = "drive", "brake", "stop"  # stop_and_go phases


@dataclass(frozen=True)
class RoverConfig:
    """How the rover drives: trajectory shape, speed, start pose and roof geometry.

    All lengths in metres, angles in radians (ENU, yaw 0 = east, counter-clockwise). Every
    number has a physical range, listed in :data:`ROVER_RANGES` (a value outside fails
    with the field's name and the range).

    Attributes:
        trajectory: one of ``straight``, ``circle``, ``figure8``, ``lane_change``,
            ``stop_and_go``, ``random_waypoints``, or ``random`` (one of those six, drawn
            per episode).
        speed_mps: cruise speed, in ``[0, 12]``, below ``autopilot.max_horizontal_speed_mps``.
        speed_jitter_mps: half-width of the uniform per-episode speed jitter.
        start_position_m: nominal start ``(x, y)``.
        start_position_jitter_m: radius of the disc the start position is drawn in.
        start_distance_range_m: ``(min, max)`` distance from home (the world origin), or
            None. When given, the start is drawn at a uniform bearing around home and a
            distance uniform in that range, in place of ``start_position_m`` and its jitter
            (the same random draws, so every other draw of the episode is unchanged).
        start_yaw_rad: nominal start heading, in ``[-pi, pi]``.
        start_yaw_jitter_rad: half-width of the uniform start-heading jitter, in ``[0, pi]``.
        max_accel_mps2: longitudinal acceleration and braking limit.
        max_yaw_rate_radps: yaw-rate limit; curves are driven slower if needed.
        circle_radius_m: radius of ``circle`` (counter-clockwise, centre on the left).
        figure8_half_width_m: half the tip-to-tip width of ``figure8``; its tightest
            turning radius is a third of this.
        lane_width_m: lateral shift of ``lane_change`` (to the left, then back).
        lane_change_length_m: distance along the road over which one shift happens.
        lane_change_period_m: road distance of one out-and-back cycle; at least twice
            ``lane_change_length_m``.
        stop_and_go_drive_s: driving time between stops of ``stop_and_go``.
        stop_and_go_stop_s: standstill time of ``stop_and_go``.
        waypoint_area_m: side of the square, centred on the start, that
            ``random_waypoints`` draws its waypoints in.
        waypoint_min_turn_radius_m: tightest turn of ``random_waypoints``; it turns wider
            when the yaw-rate limit at the fastest drawable speed asks for it.
        roof_size_m: ``(length, width)`` of the landing roof, along and across the heading.
        roof_height_m: height of the roof top above the ground.
    """

    trajectory: str = "straight"
    speed_mps: float = 0.5
    speed_jitter_mps: float = 0.0
    start_position_m: tuple[float, float] = (5.0, 5.0)
    start_position_jitter_m: float = 0.5
    start_distance_range_m: tuple[float, float] | None = None
    start_yaw_rad: float = 0.0
    start_yaw_jitter_rad: float = 0.2
    max_accel_mps2: float = 2.0
    max_yaw_rate_radps: float = 1.0
    circle_radius_m: float = 12.0
    figure8_half_width_m: float = 15.0
    lane_width_m: float = 3.5
    lane_change_length_m: float = 15.0
    lane_change_period_m: float = 40.0
    stop_and_go_drive_s: float = 8.0
    stop_and_go_stop_s: float = 3.0
    waypoint_area_m: float = 40.0
    waypoint_min_turn_radius_m: float = 5.0
    roof_size_m: tuple[float, float] = (1.2, 0.8)
    roof_height_m: float = 0.45

    def __post_init__(self) -> None:
        check_choice("trajectory", self.trajectory, TRAJECTORY_CHOICES)
        for name, (low, high) in ROVER_RANGES.items():
            value = getattr(self, name)
            if name in ("start_position_m", "roof_size_m"):
                value = check_vector(name, value, 2, low, high)
            else:
                value = check_range(name, value, low, high)
            # The checked value: a float, and -0.0 (which rng.uniform(-x, x) refuses) as 0.0.
            object.__setattr__(self, name, value)
        if self.start_distance_range_m is not None:
            near, far = check_vector("start_distance_range_m", self.start_distance_range_m, 2,
                                     0.0, 1000.0)
            if near > far:
                raise ValueError(f"start_distance_range_m must be (min, max) with min <= max, "
                                 f"got {list(self.start_distance_range_m)}")
            object.__setattr__(self, "start_distance_range_m", (near, far))
        if self.lane_change_period_m < 2.0 * self.lane_change_length_m:
            raise ValueError(
                f"lane_change_period_m must be at least 2 * lane_change_length_m "
                f"({2.0 * self.lane_change_length_m:g}) to fit a change out and back, "
                f"got {self.lane_change_period_m:g}"
            )


class Rover:
    """Kinematic rover following a path; call :meth:`reset` before anything else.

    State is read through properties (plain Python floats, world ENU):
    ``position_m`` (x, y), ``yaw_rad``, ``speed_mps``, ``velocity_mps`` (vx, vy),
    ``yaw_rate_radps``, ``acceleration_mps2`` (longitudinal, over the last step),
    ``distance_m`` (arc length driven), ``time_s`` and ``kind`` (the trajectory drawn).
    """

    def __init__(self) -> None:
        self._config: RoverConfig | None = None
        self._path: Path | None = None
        self._path_replay: tuple | None = None  # kind, start, yaw, generator copy
        self._extend_at_m = math.inf
        self._braking_m = 0.0
        self._speed_limit: SpeedLimit | None = None
        self._kind = ""
        self._cruise_speed_mps = 0.0
        self._stop_and_go = False
        self._phase = _DRIVE
        self._phase_time_s = 0.0
        self._time_s = 0.0
        self._distance_m = 0.0
        self._speed_mps = 0.0
        self._acceleration_mps2 = 0.0
        self._pose = (0.0, 0.0, 0.0, 0.0)  # x_m, y_m, yaw_rad, curvature_1pm
        self._clear_faults()

    def _clear_faults(self) -> None:
        # Set by the environment from its fault schedule (``sim/faults.py``) each control
        # step: brake hard to a standstill while set, and an extra yaw rate that turns the
        # rover off its path. The path frame stays rotated after a turn (None: untouched).
        self.stop_deceleration_mps2: float | None = None
        self.turn_rate_radps = 0.0
        self._path_turn: tuple[float, float, float] | None = None  # yaw_rad, dx_m, dy_m

    def reset(self, config: RoverConfig, rng: np.random.Generator, duration_s: float) -> None:
        """Start a new episode at rest, with the start, speed and kind drawn from ``rng``.

        Args:
            config: the rover configuration.
            rng: the episode's generator (pass the env's ``np_random``).
            duration_s: how long the episode is expected to last; the path is built long
                enough to cruise that long, and continued if the episode lasts longer.
        """
        if not isinstance(config, RoverConfig):
            raise TypeError(f"config must be a RoverConfig, got {type(config).__name__}")
        duration_s = check_positive("duration_s", duration_s)
        kind = config.trajectory
        if kind == "random":
            kind = TRAJECTORY_KINDS[int(rng.integers(len(TRAJECTORY_KINDS)))]
        unit = rng.random()
        bearing_rad = rng.uniform(-math.pi, math.pi)
        if config.start_distance_range_m is None:
            # Square root of a uniform draw makes the start uniform over the disc's area.
            radius_m = config.start_position_jitter_m * math.sqrt(unit)
            start_x = config.start_position_m[0] + radius_m * math.cos(bearing_rad)
            start_y = config.start_position_m[1] + radius_m * math.sin(bearing_rad)
        else:  # around home: bearing and distance each uniform
            near, far = config.start_distance_range_m
            distance_m = near + (far - near) * unit
            start_x = distance_m * math.cos(bearing_rad)
            start_y = distance_m * math.sin(bearing_rad)
        yaw_jitter = config.start_yaw_jitter_rad
        start_yaw = wrap_angle_fast(config.start_yaw_rad + rng.uniform(-yaw_jitter, yaw_jitter))
        speed_jitter = config.speed_jitter_mps
        cruise = config.speed_mps + rng.uniform(-speed_jitter, speed_jitter)
        cruise = min(MAX_ROVER_SPEED_MPS, max(0.0, cruise))

        braking_m = cruise**2 / (2.0 * config.max_accel_mps2)
        length_m = cruise * duration_s + braking_m + _PATH_MARGIN_M
        # A copy of the generator as make_path meets it: rebuilding a longer path from it
        # draws the same waypoints in the same order, so the longer path starts as this
        # one does, and the episode's own generator is not touched again.
        self._path_replay = (kind, (start_x, start_y), start_yaw, copy.deepcopy(rng))
        self._extend_at_m = length_m - braking_m - _PATH_MARGIN_M - _EXTEND_LOOKAHEAD_S * cruise
        path = make_path(kind, config, (start_x, start_y), start_yaw, length_m, rng)
        self._speed_limit = make_speed_limit(
            path, MAX_ROVER_SPEED_MPS, config.max_yaw_rate_radps, config.max_accel_mps2
        )
        self._braking_m = braking_m
        self._path = path
        self._config = config
        self._kind = kind
        self._cruise_speed_mps = cruise
        self._stop_and_go = kind == "stop_and_go"
        self._phase, self._phase_time_s = _DRIVE, 0.0
        self._time_s = self._distance_m = self._speed_mps = self._acceleration_mps2 = 0.0
        self._pose = path.at(0.0)
        self._clear_faults()

    def step(self, dt_s: float) -> None:
        """Advance the rover by ``dt_s`` seconds."""
        if self._path is None:
            raise RuntimeError(
                "Rover.step() called before reset(); call reset(config, rng, duration_s)"
            )
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        speed = self._speed_mps
        if self._distance_m > self._extend_at_m:
            self._extend_path()
        target = self._stop_and_go_target(dt_s) if self._stop_and_go else self._cruise_speed_mps
        # The limit one step ahead, so that braking into a curve or the path's end starts
        # in time instead of overshooting the limit by a step.
        limit = self._speed_limit.at(self._distance_m + speed * dt_s)
        if limit < target:
            target = limit
        max_change = self._config.max_accel_mps2 * dt_s
        if self.stop_deceleration_mps2 is not None:
            target, max_change = 0.0, self.stop_deceleration_mps2 * dt_s
        new_speed = speed + max(-max_change, min(max_change, target - speed))
        distance = self._distance_m + 0.5 * (speed + new_speed) * dt_s
        length = self._path.length_m
        if distance >= length:
            distance, new_speed = length, 0.0
        if self._stop_and_go and self._phase == _BRAKE and new_speed == 0.0:
            self._phase, self._phase_time_s = _STOP, 0.0
        self._acceleration_mps2 = (new_speed - speed) / dt_s
        self._speed_mps = new_speed
        self._distance_m = distance
        self._time_s += dt_s
        pose = self._path.at(distance)
        if self._path_turn is not None or self.turn_rate_radps != 0.0:
            pose = self._turned(pose, self.turn_rate_radps * dt_s)
        self._pose = pose

    def _extend_path(self) -> None:
        """Rebuild the path twice as long, from the generator state the first build met.

        The episode outlasted the duration the path was built for (a raised or removed
        time limit): without this the rover would brake to a stop at the path's end. The
        new path is the old one continued (the same shape and waypoints; periodic shapes
        are resampled, which moves a point by ~1e-12 m), and the speed limit is rebuilt
        for its new end.
        """
        kind, start_xy, start_yaw, replay = self._path_replay
        config = self._config
        length_m = 2.0 * self._path.length_m
        path = make_path(kind, config, start_xy, start_yaw, length_m,
                         copy.deepcopy(replay))
        self._speed_limit = make_speed_limit(
            path, MAX_ROVER_SPEED_MPS, config.max_yaw_rate_radps, config.max_accel_mps2
        )
        self._path = path
        self._extend_at_m = (path.length_m - self._braking_m - _PATH_MARGIN_M
                             - _EXTEND_LOOKAHEAD_S * self._cruise_speed_mps)

    def _turned(
        self, pose: tuple[float, float, float, float], turn_rad: float
    ) -> tuple[float, float, float, float]:
        """The path pose in the world once the path frame has been turned by faults, then
        turned by ``turn_rad`` more about the rover's current position."""
        yaw, dx, dy = self._path_turn or (0.0, 0.0, 0.0)
        c, s = math.cos(yaw), math.sin(yaw)
        x = c * pose[0] - s * pose[1] + dx
        y = s * pose[0] + c * pose[1] + dy
        if turn_rad != 0.0:
            # Rotating the frame about (x, y) leaves the rover where it is, heading changed.
            c, s = math.cos(turn_rad), math.sin(turn_rad)
            ox, oy = dx - x, dy - y
            dx, dy = c * ox - s * oy + x, s * ox + c * oy + y
            yaw += turn_rad
        self._path_turn = (yaw, dx, dy)
        return x, y, wrap_angle_fast(pose[2] + yaw), pose[3]

    def _stop_and_go_target(self, dt_s: float) -> float:
        """Advance the drive/brake/stop cycle by ``dt_s`` and return the speed it asks for."""
        if self._phase == _DRIVE:
            self._phase_time_s += dt_s
            if self._phase_time_s < self._config.stop_and_go_drive_s:
                return self._cruise_speed_mps
            self._phase = _BRAKE
        elif self._phase == _STOP:
            self._phase_time_s += dt_s
            if self._phase_time_s >= self._config.stop_and_go_stop_s:
                self._phase, self._phase_time_s = _DRIVE, 0.0
                return self._cruise_speed_mps
        return 0.0

    @property
    def config(self) -> RoverConfig | None:
        """The configuration of the current episode (``None`` before the first reset)."""
        return self._config

    @property
    def path(self) -> Path | None:
        """The path of the current episode (in the path frame: a ``rover_turn`` fault
        rotates the rover off it)."""
        return self._path

    @property
    def speed_limit(self) -> SpeedLimit | None:
        """The curve-and-stop speed limit along :attr:`path`."""
        return self._speed_limit

    @property
    def kind(self) -> str:
        """The trajectory kind driven this episode (``"random"`` resolved)."""
        return self._kind

    @property
    def cruise_speed_mps(self) -> float:
        """This episode's drawn cruise speed."""
        return self._cruise_speed_mps

    @property
    def time_s(self) -> float:
        """Time since reset."""
        return self._time_s

    @property
    def distance_m(self) -> float:
        """Arc length driven since reset."""
        return self._distance_m

    @property
    def position_m(self) -> tuple[float, float]:
        """Roof-centre ground position ``(x, y)``, world ENU."""
        return self._pose[0], self._pose[1]

    @property
    def yaw_rad(self) -> float:
        """Heading, from east counter-clockwise, in ``[-pi, pi)``."""
        return self._pose[2]

    @property
    def speed_mps(self) -> float:
        """Forward speed (never negative: the rover does not reverse)."""
        return self._speed_mps

    @property
    def velocity_mps(self) -> tuple[float, float]:
        """Ground velocity ``(vx, vy)``, world ENU."""
        yaw = self._pose[2]
        return self._speed_mps * math.cos(yaw), self._speed_mps * math.sin(yaw)

    @property
    def yaw_rate_radps(self) -> float:
        """Yaw rate, counter-clockwise positive: speed times path curvature, plus the turn
        of a ``rover_turn`` fault."""
        return self._speed_mps * self._pose[3] + self.turn_rate_radps

    @property
    def acceleration_mps2(self) -> float:
        """Longitudinal acceleration over the last step."""
        return self._acceleration_mps2

    def body_velocity_mps(self) -> tuple[float, float]:
        """Velocity in the rover's body frame, ``(forward, left)``; left is 0 (no side slip)."""
        return self._speed_mps, 0.0
