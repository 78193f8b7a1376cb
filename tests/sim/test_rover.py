"""Rover trajectories and kinematics, checked against each shape's closed-form geometry."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from uav_land_env.sim.rover import ROVER_RANGES, Rover, RoverConfig
from uav_land_env.sim.trajectories import (
    TRAJECTORY_KINDS,
    Path,
    make_path,
    make_speed_limit,
)

DT_S = 1.0 / 240.0
SHAPE_TOLERANCE = 0.02  # the brief's 2 %


@dataclass(frozen=True)
class Run:
    """One simulated episode, sample 0 being the state right after reset."""

    kind: str
    time_s: np.ndarray
    xy_m: np.ndarray
    yaw_rad: np.ndarray
    speed_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    accel_mps2: np.ndarray
    distance_m: np.ndarray

    def in_start_frame(self) -> np.ndarray:
        """Positions as (forward, left) of the start pose."""
        c, s = math.cos(self.yaw_rad[0]), math.sin(self.yaw_rad[0])
        d = self.xy_m - self.xy_m[0]
        return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def simulate(config: RoverConfig, seed: int, sim_s: float, duration_s: float | None = None) -> Run:
    rover = Rover()
    rover.reset(config, np.random.default_rng(seed), sim_s if duration_s is None else duration_s)
    rows = []
    for i in range(round(sim_s / DT_S) + 1):
        if i:
            rover.step(DT_S)
        rows.append(
            (
                rover.time_s,
                *rover.position_m,
                rover.yaw_rad,
                rover.speed_mps,
                rover.yaw_rate_radps,
                rover.acceleration_mps2,
                rover.distance_m,
            )
        )
    a = np.array(rows)
    return Run(rover.kind, a[:, 0], a[:, 1:3], a[:, 3], a[:, 4], a[:, 5], a[:, 6], a[:, 7])


def cruising(run: Run, config: RoverConfig) -> np.ndarray:
    """Mask of the samples after the initial acceleration to cruise speed."""
    return run.time_s > config.speed_mps / config.max_accel_mps2 + 0.1


def assert_within_limits(run: Run, config: RoverConfig) -> None:
    assert np.all(run.speed_mps >= 0.0)
    assert np.max(np.abs(run.accel_mps2)) <= config.max_accel_mps2 * (1 + 1e-9)
    assert np.max(np.abs(run.yaw_rate_radps)) <= config.max_yaw_rate_radps * (1 + 1e-3)


@pytest.mark.parametrize("kind", TRAJECTORY_KINDS)
def test_every_kind_cruises_at_set_speed_within_limits(kind: str) -> None:
    config = RoverConfig(trajectory=kind, speed_mps=2.0)
    run = simulate(config, seed=1, sim_s=30.0)
    assert run.kind == kind
    assert_within_limits(run, config)
    assert run.speed_mps[0] == 0.0  # starts at rest
    # No default shape is curved enough to limit 2 m/s, so outside stop_and_go's stops the
    # rover is at its set speed once it has accelerated.
    moving = cruising(run, config) & (run.speed_mps > 0.0)
    if kind == "stop_and_go":
        moving &= run.accel_mps2 == 0.0
    assert np.allclose(run.speed_mps[moving], config.speed_mps, rtol=SHAPE_TOLERANCE)
    # Kinematic consistency: the positions move at the reported speed and heading.
    velocity = np.diff(run.xy_m, axis=0) / DT_S
    mean_speed = 0.5 * (run.speed_mps[1:] + run.speed_mps[:-1])
    assert np.allclose(np.hypot(*velocity.T), mean_speed, atol=1e-3)
    # ... and the heading turns at the reported yaw rate (to 0.1 deg/s: the largest
    # mismatch is where a lane change starts between two samples).
    heading_rate = np.diff(np.unwrap(run.yaw_rad)) / DT_S
    mean_yaw_rate = 0.5 * (run.yaw_rate_radps[1:] + run.yaw_rate_radps[:-1])
    assert np.allclose(heading_rate, mean_yaw_rate, atol=2e-3)


@pytest.mark.parametrize("kind", TRAJECTORY_KINDS)
def test_every_kind_starts_at_the_start_pose(kind: str) -> None:
    config = RoverConfig(
        trajectory=kind,
        start_position_m=(2.0, -4.0),
        start_position_jitter_m=0.0,
        start_yaw_rad=3.0,
        start_yaw_jitter_rad=0.0,
    )
    rover = Rover()
    rover.reset(config, np.random.default_rng(0), 10.0)
    assert rover.position_m == pytest.approx((2.0, -4.0), abs=1e-9)
    assert rover.yaw_rad == pytest.approx(3.0, abs=1e-6)
    rover.step(1.0)
    x, y = rover.position_m
    assert math.atan2(y + 4.0, x - 2.0) == pytest.approx(3.0, abs=0.05)


@settings(max_examples=15, deadline=None)
@given(
    kind=st.sampled_from(TRAJECTORY_KINDS),
    speed_mps=st.floats(0.0, 12.0),
    max_accel_mps2=st.floats(0.2, 5.0),
    max_yaw_rate_radps=st.floats(0.1, 2.0),
    seed=st.integers(0, 2**16),
)
def test_limits_hold_for_any_config(
    kind: str, speed_mps: float, max_accel_mps2: float, max_yaw_rate_radps: float, seed: int
) -> None:
    config = RoverConfig(
        trajectory=kind,
        speed_mps=speed_mps,
        max_accel_mps2=max_accel_mps2,
        max_yaw_rate_radps=max_yaw_rate_radps,
    )
    run = simulate(config, seed=seed, sim_s=6.0, duration_s=4.0)
    assert_within_limits(run, config)
    assert run.speed_mps.max() <= speed_mps + 1e-9


def test_straight_is_a_line_along_the_start_heading() -> None:
    config = RoverConfig(trajectory="straight", speed_mps=3.0, start_yaw_rad=2.5)
    run = simulate(config, seed=2, sim_s=20.0)
    local = run.in_start_frame()
    assert np.max(np.abs(local[:, 1])) < 1e-6
    assert np.all(np.diff(local[:, 0]) >= 0.0)
    assert np.allclose(run.yaw_rad, run.yaw_rad[0], atol=1e-9)
    assert abs(run.yaw_rad[0] - 2.5) <= config.start_yaw_jitter_rad
    assert np.all(run.yaw_rate_radps == 0.0)


def test_circle_keeps_its_radius() -> None:
    config = RoverConfig(trajectory="circle", speed_mps=2.0, circle_radius_m=12.0)
    run = simulate(config, seed=3, sim_s=45.0)  # more than one lap (75 m)
    yaw0 = run.yaw_rad[0]
    centre = run.xy_m[0] + config.circle_radius_m * np.array([-math.sin(yaw0), math.cos(yaw0)])
    radius = np.hypot(*(run.xy_m - centre).T)
    assert np.allclose(radius, config.circle_radius_m, rtol=SHAPE_TOLERANCE)
    assert np.max(np.abs(radius - config.circle_radius_m)) < 1e-3
    moving = cruising(run, config)
    assert np.allclose(run.yaw_rate_radps[moving], 2.0 / 12.0, rtol=SHAPE_TOLERANCE)


def test_tight_circle_is_driven_at_the_yaw_rate_limit() -> None:
    config = RoverConfig(trajectory="circle", speed_mps=8.0, max_yaw_rate_radps=0.3)
    run = simulate(config, seed=4, sim_s=20.0)
    assert_within_limits(run, config)
    limited_speed_mps = config.max_yaw_rate_radps * config.circle_radius_m  # 3.6 m/s
    steady = run.time_s > 3.0
    assert np.allclose(run.speed_mps[steady], limited_speed_mps, rtol=SHAPE_TOLERANCE)


def test_figure8_returns_to_its_crossing_every_half_period() -> None:
    half_width_m = 15.0
    config = RoverConfig(trajectory="figure8", speed_mps=2.0, figure8_half_width_m=half_width_m)
    # Lemniscate of Bernoulli: one loop is 4 a * integral_0^1 du / sqrt(1 - u^4).
    period_m = 4.0 * half_width_m * quad(lambda u: 1.0 / math.sqrt(1.0 - u**4), 0.0, 1.0)[0]
    run = simulate(config, seed=5, sim_s=period_m / 2.0 + 3.0)
    assert_within_limits(run, config)
    for fraction in (0.5, 1.0):
        i = int(np.searchsorted(run.distance_m, fraction * period_m))
        gap_m = np.hypot(*(run.xy_m[i] - run.xy_m[0]))
        assert gap_m < SHAPE_TOLERANCE * half_width_m
    local = run.in_start_frame()
    reach_m = np.max(np.hypot(*local.T))
    assert reach_m == pytest.approx(half_width_m, rel=SHAPE_TOLERANCE)
    # The first lobe turns right, the second left: the yaw rate changes sign.
    assert run.yaw_rate_radps.min() < -0.1 and run.yaw_rate_radps.max() > 0.1


def test_lane_change_shifts_by_one_lane_and_back() -> None:
    config = RoverConfig(trajectory="lane_change", speed_mps=2.0, lane_width_m=3.5)
    run = simulate(config, seed=6, sim_s=45.0)  # two periods of 40 m
    local = run.in_start_frame()
    lateral = local[:, 1]
    assert lateral.max() == pytest.approx(config.lane_width_m, rel=SHAPE_TOLERANCE)
    assert np.all(lateral >= -1e-6)
    back = local[:, 0] > config.lane_change_period_m
    assert np.min(np.abs(lateral[back])) < 1e-6
    # In the middle of each lane the heading is the start heading again.
    in_new_lane = np.abs(lateral - config.lane_width_m) < 1e-6
    assert in_new_lane.any()
    assert np.allclose(run.yaw_rad[in_new_lane], run.yaw_rad[0], atol=1e-4)


def test_stop_and_go_stops_for_the_stop_time_and_cruises_between() -> None:
    config = RoverConfig(
        trajectory="stop_and_go", speed_mps=2.0, stop_and_go_drive_s=5.0, stop_and_go_stop_s=2.0
    )
    run = simulate(config, seed=7, sim_s=30.0)
    assert_within_limits(run, config)
    stopped = run.speed_mps == 0.0
    stopped[0] = False  # the start from rest is not a stop
    edges = np.flatnonzero(np.diff(stopped.astype(int)))
    starts, ends = edges[::2] + 1, edges[1::2] + 1
    assert len(ends) >= 3
    stop_durations_s = (ends - starts[: len(ends)]) * DT_S
    assert np.allclose(stop_durations_s, config.stop_and_go_stop_s, rtol=SHAPE_TOLERANCE)
    # Braking starts stop_and_go_drive_s after each start (the first start is at t = 0).
    drive_starts_s = np.concatenate([[0.0], run.time_s[ends - 1]])
    brake_starts_s = run.time_s[np.flatnonzero(np.diff(np.sign(run.accel_mps2)) < 0) + 1]
    brake_starts_s = brake_starts_s[run.accel_mps2[np.searchsorted(run.time_s, brake_starts_s)] < 0]
    drive_durations_s = brake_starts_s[: len(ends)] - drive_starts_s[: len(ends)]
    assert np.allclose(drive_durations_s, config.stop_and_go_drive_s, rtol=SHAPE_TOLERANCE)
    assert run.speed_mps.max() == pytest.approx(config.speed_mps, rel=SHAPE_TOLERANCE)
    assert np.max(np.abs(run.in_start_frame()[:, 1])) < 1e-6


def test_random_waypoints_turn_within_the_yaw_rate_limit_without_slowing() -> None:
    config = RoverConfig(trajectory="random_waypoints", speed_mps=4.0, max_yaw_rate_radps=0.5)
    run = simulate(config, seed=8, sim_s=60.0)
    assert_within_limits(run, config)
    assert np.ptp(np.unwrap(run.yaw_rad)) > math.pi  # it really turns
    assert np.max(np.abs(run.yaw_rate_radps)) > 0.3
    assert np.allclose(run.speed_mps[cruising(run, config)], config.speed_mps, rtol=SHAPE_TOLERANCE)
    # Waypoints lie in the area; the path overshoots them by at most a turn.
    offset_m = np.abs(run.xy_m - np.array(config.start_position_m))
    assert offset_m.max() < config.waypoint_area_m


def test_a_path_outlived_stays_within_limits() -> None:
    # A path built for 5 s, driven for 12 s: continued, never braked to a stop at its end.
    config = RoverConfig(trajectory="circle", speed_mps=3.0)
    run = simulate(config, seed=9, sim_s=12.0, duration_s=5.0)
    assert_within_limits(run, config)
    assert run.speed_mps[-1] == pytest.approx(3.0)
    assert np.all(np.diff(run.distance_m) >= 0.0)


def test_same_seed_same_episode_other_seed_differs() -> None:
    config = RoverConfig(trajectory="random", speed_jitter_mps=0.3)
    first, again = simulate(config, 11, 5.0), simulate(config, 11, 5.0)
    other = simulate(config, 12, 5.0)
    assert first.kind == again.kind
    assert np.array_equal(first.xy_m, again.xy_m)
    assert np.array_equal(first.speed_mps, again.speed_mps)
    assert not np.allclose(first.xy_m[0], other.xy_m[0])


def test_random_draws_every_kind_and_jitter_stays_in_bounds() -> None:
    config = RoverConfig(trajectory="random", speed_mps=1.0, speed_jitter_mps=0.4)
    rover, kinds = Rover(), set()
    for seed in range(60):
        rover.reset(config, np.random.default_rng(seed), 1.0)
        kinds.add(rover.kind)
        offset_m = np.hypot(*(np.array(rover.position_m) - config.start_position_m))
        assert offset_m <= config.start_position_jitter_m
        assert abs(rover.yaw_rad - config.start_yaw_rad) <= config.start_yaw_jitter_rad
        assert 0.6 <= rover.cruise_speed_mps <= 1.4
    assert kinds == set(TRAJECTORY_KINDS)


def test_zero_jitter_starts_exactly_at_the_configured_pose() -> None:
    config = RoverConfig(
        start_position_m=(-3.0, 7.0),
        start_position_jitter_m=0.0,
        start_yaw_rad=-1.0,
        start_yaw_jitter_rad=0.0,
    )
    rover = Rover()
    rover.reset(config, np.random.default_rng(0), 1.0)
    assert rover.position_m == pytest.approx((-3.0, 7.0), abs=1e-12)
    assert rover.yaw_rad == pytest.approx(-1.0, abs=1e-12)
    rover.step(0.5)
    assert rover.velocity_mps == pytest.approx(
        (rover.speed_mps * math.cos(-1.0), rover.speed_mps * math.sin(-1.0))
    )
    assert rover.body_velocity_mps() == (rover.speed_mps, 0.0)


def test_path_interpolates_yaw_the_short_way_across_pi() -> None:
    path = Path(
        s_m=np.array([0.0, 1.0]),
        xy_m=np.array([[0.0, 0.0], [1.0, 0.0]]),
        yaw_rad=np.array([3.1, -3.1]),
        curvature_1pm=np.array([2.0 * math.pi - 6.2, 2.0 * math.pi - 6.2]),
    )
    x, y, yaw, curvature = path.at(0.5)
    assert (x, y, curvature) == pytest.approx((0.5, 0.0, 2.0 * math.pi - 6.2))
    assert abs(yaw) == pytest.approx(math.pi, abs=1e-9)
    assert path.at(-1.0)[0] == 0.0 and path.at(5.0)[0] == 1.0
    assert path.length_m == 1.0


def test_speed_limit_brakes_ahead_of_the_end_at_max_accel() -> None:
    path = make_path("straight", RoverConfig(), (0.0, 0.0), 0.0, 50.0, np.random.default_rng(0))
    limit = make_speed_limit(path, 8.0, 1.0, 2.0)
    to_end_m = path.length_m - path.s_m
    expected = np.minimum(8.0, np.sqrt(2.0 * 2.0 * to_end_m))
    assert np.allclose(limit.speed_limit_mps, expected, atol=1e-9)
    assert limit.at(path.length_m - 1.0) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("changes", "error", "field"),
    [
        ({"speed_mps": -0.1}, ValueError, "speed_mps"),
        ({"speed_mps": 12.5}, ValueError, "speed_mps"),
        ({"speed_mps": "fast"}, TypeError, "speed_mps"),
        ({"trajectory": "zigzag"}, ValueError, "trajectory"),
        ({"start_position_m": (1.0, 2.0, 3.0)}, ValueError, "start_position_m"),
        ({"start_position_m": "here"}, TypeError, "start_position_m"),
        ({"max_accel_mps2": 0.0}, ValueError, "max_accel_mps2"),
        ({"roof_size_m": (1.2, -0.8)}, ValueError, r"roof_size_m\[1\]"),
        ({"lane_change_period_m": 20.0}, ValueError, "lane_change_period_m"),
        # Physical ranges: each of these used to fail only at reset, deep in the path code
        # (MemoryError, OverflowError, ZeroDivisionError) or to make a reset take seconds.
        ({"max_accel_mps2": 1e-6}, ValueError, r"max_accel_mps2 must be in \[0.1, 20\]"),
        ({"max_yaw_rate_radps": 1e300}, ValueError, "max_yaw_rate_radps"),
        ({"circle_radius_m": 1e-3}, ValueError, "circle_radius_m"),
        ({"circle_radius_m": 1e6}, ValueError, "circle_radius_m"),
        ({"figure8_half_width_m": 1e6}, ValueError, "figure8_half_width_m"),
        ({"lane_width_m": 1e9}, ValueError, "lane_width_m"),
        ({"start_position_m": (0.0, 1e20)}, ValueError, r"start_position_m\[1\]"),
        ({"start_position_jitter_m": 1e20}, ValueError, "start_position_jitter_m"),
        ({"roof_height_m": 0.1}, ValueError, "roof_height_m"),  # below the chassis
        ({"roof_size_m": (1.2, 50.0)}, ValueError, r"roof_size_m\[1\]"),
        ({"speed_jitter_mps": 10**400}, ValueError, "speed_jitter_mps"),
    ],
)
def test_bad_config_names_the_field(changes: dict, error: type, field: str) -> None:
    with pytest.raises(error, match=field):
        RoverConfig(**changes)


def test_negative_zero_jitters_are_stored_as_zero() -> None:
    # -0.0 passes ">= 0", but rng.uniform(-x, x) reads its sign: uniform(0.0, -0.0) raises.
    config = RoverConfig(speed_jitter_mps=-0.0, start_yaw_jitter_rad=-0.0,
                         start_position_jitter_m=-0.0)
    for name in ("speed_jitter_mps", "start_yaw_jitter_rad", "start_position_jitter_m"):
        assert math.copysign(1.0, getattr(config, name)) == 1.0, name
    Rover().reset(config, np.random.default_rng(0), 1.0)


def _edge_configs() -> dict[str, dict[str, object]]:
    low = {name: (lo, lo) if name in ("start_position_m", "roof_size_m") else lo
           for name, (lo, _) in ROVER_RANGES.items()}
    high = {name: (hi, hi) if name in ("start_position_m", "roof_size_m") else hi
            for name, (_, hi) in ROVER_RANGES.items()}
    smallest_shapes = {name: low[name] for name in (
        "circle_radius_m", "figure8_half_width_m", "lane_change_length_m",
        "lane_change_period_m", "waypoint_area_m", "waypoint_min_turn_radius_m")}
    largest_shapes = {name: high[name] for name in smallest_shapes}
    return {
        "all-low": low,
        "all-high": high,
        "fast-sluggish-tight": {**smallest_shapes, "speed_mps": 8.0, "max_accel_mps2": 0.1,
                                "max_yaw_rate_radps": 0.05, "lane_width_m": 20.0},
        "fast-agile-wide": {**largest_shapes, "speed_mps": 8.0, "max_accel_mps2": 20.0,
                            "max_yaw_rate_radps": 10.0},
    }


@pytest.mark.parametrize("edge", sorted(_edge_configs()))
@pytest.mark.parametrize("kind", TRAJECTORY_KINDS)
def test_every_range_edge_resets_and_drives_within_limits(kind: str, edge: str) -> None:
    # A path as long as the env's: the registered 2400 steps at 20 Hz plus 5 s.
    config = RoverConfig(trajectory=kind, **_edge_configs()[edge])
    run = simulate(config, seed=3, sim_s=3.0, duration_s=125.0)
    assert np.all(np.isfinite(np.column_stack([run.xy_m, run.yaw_rad, run.speed_mps])))
    assert_within_limits(run, config)


def test_config_accepts_lists_from_yaml_and_stores_tuples() -> None:
    config = RoverConfig(start_position_m=[1, 2], roof_size_m=[1.0, 0.5])
    assert config.start_position_m == (1.0, 2.0)
    assert config.roof_size_m == (1.0, 0.5)


def test_step_before_reset_or_with_bad_dt_raises() -> None:
    rover = Rover()
    with pytest.raises(RuntimeError, match="reset"):
        rover.step(DT_S)
    rover.reset(RoverConfig(), np.random.default_rng(0), 1.0)
    with pytest.raises(ValueError, match="dt_s"):
        rover.step(0.0)


def test_start_around_home_is_uniform_in_bearing_and_distance() -> None:
    config = RoverConfig(start_distance_range_m=(3.0, 10.0), start_yaw_jitter_rad=math.pi)
    distances, bearings = [], []
    rover = Rover()
    for seed in range(400):
        rover.reset(config, np.random.default_rng(seed), 30.0)
        x, y = rover.position_m
        distances.append(math.hypot(x, y))
        bearings.append(math.atan2(y, x))
    assert 3.0 <= min(distances) < 3.2 and 9.8 < max(distances) <= 10.0
    assert abs(np.mean(distances) - 6.5) < 0.3  # uniform in distance, mean (3 + 10) / 2
    counts, _ = np.histogram(bearings, bins=4, range=(-math.pi, math.pi))
    assert counts.min() > 70  # every quadrant around home (100 expected each)


def test_start_around_home_keeps_every_other_draw() -> None:
    around = RoverConfig(start_distance_range_m=(3.0, 10.0), speed_jitter_mps=0.5)
    nominal = RoverConfig(speed_jitter_mps=0.5)
    a, b = Rover(), Rover()
    a.reset(around, np.random.default_rng(7), 30.0)
    b.reset(nominal, np.random.default_rng(7), 30.0)
    assert a.yaw_rad == b.yaw_rad
    for _ in range(100):
        a.step(0.05)
        b.step(0.05)
    assert a.speed_mps == b.speed_mps


def test_start_distance_range_is_checked() -> None:
    with pytest.raises(ValueError, match="start_distance_range_m must be .min, max."):
        RoverConfig(start_distance_range_m=(5.0, 3.0))
    with pytest.raises(ValueError, match=r"start_distance_range_m\[1\]"):
        RoverConfig(start_distance_range_m=(5.0, 3000.0))


@pytest.mark.parametrize("kind", ["straight", "circle", "figure8", "lane_change",
                                  "random_waypoints"])
def test_an_episode_longer_than_planned_keeps_driving(kind: str) -> None:
    """A path built for 4 s is continued, not braked at: the rover cruises on for 40 s,
    smoothly, and its first seconds are those of a rover whose path was built long."""
    config = RoverConfig(trajectory=kind, speed_mps=2.0)
    short = simulate(config, seed=3, sim_s=40.0, duration_s=4.0)
    long = simulate(config, seed=3, sim_s=40.0, duration_s=60.0)
    moving = cruising(short, config)
    if kind == "straight":  # no curve limit: cruise speed throughout
        assert np.allclose(short.speed_mps[moving], config.speed_mps)
    assert short.speed_mps[-1] > 0.5 * config.speed_mps
    assert short.distance_m[-1] > 0.8 * config.speed_mps * 40.0
    steps = np.hypot(*np.diff(short.xy_m, axis=0).T)
    assert steps.max() <= config.speed_mps * DT_S * 1.001
    # The same episode as with a long path, up to the periodic shapes' resampling.
    np.testing.assert_allclose(short.xy_m, long.xy_m, atol=1e-6)
