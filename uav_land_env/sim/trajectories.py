"""Ground paths the rover drives, and the speed it may drive them at.

A :class:`Path` is a dense polyline in the world ENU frame (metres, yaw from east,
counter-clockwise, wrapped to ``[-pi, pi)``), sampled every :data:`PATH_STEP_M` of arc
length, with the heading and signed curvature (positive = turning left) at every sample.
:func:`make_path` builds one for each trajectory kind, starting at the rover's start
position with its start heading. :func:`make_speed_limit` turns a path into the highest
speed the rover may have at each point so that its yaw rate ``speed * |curvature|`` stays
under the limit, braking ahead of curves (and to a stop at the end of the path) at no more
than the longitudinal acceleration limit.

Shapes, in the rover's start frame (x forward, y left):

* ``straight`` / ``stop_and_go``: the line along the start heading.
* ``circle``: a counter-clockwise circle of ``circle_radius_m`` whose centre is on the left.
* ``figure8``: a lemniscate of Bernoulli ``r**2 = a**2 cos 2theta`` with
  ``a = figure8_half_width_m``, entered at its crossing point (first lobe turns right),
  turned so that it starts along the start heading. Its tightest radius is ``a / 3``, at
  the tips; one loop is about ``5.244 a`` long.
* ``lane_change``: straight, then a quintic-smoothstep shift of ``lane_width_m`` to the
  left over ``lane_change_length_m``, straight, and back, every ``lane_change_period_m``.
* ``random_waypoints``: a curvature-limited pure pursuit of random waypoints drawn in a
  ``waypoint_area_m`` square centred on the start (see :func:`_pursue_random_waypoints`).

Periodic shapes repeat until the path is as long as asked.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uav_land_env.frames import TWO_PI, wrap_angle
from uav_land_env.validation import check_choice, check_finite, check_positive, check_vector

if TYPE_CHECKING:
    from uav_land_env.sim.rover import RoverConfig

TRAJECTORY_KINDS = (
    "straight",
    "circle",
    "figure8",
    "lane_change",
    "stop_and_go",
    "random_waypoints",
)
"""The concrete path shapes; ``RoverConfig.trajectory`` also accepts ``"random"``."""

PATH_STEP_M = 0.05
"""Arc length between path samples: fine enough that linear interpolation of a 12 m circle
is off the true arc by under 0.03 mm."""

MAX_ROVER_SPEED_MPS = 12.0
"""Fastest speed a rover config may ask for: 43 km/h, the fastest published landings on
a moving car are at 30-50 km/h. The environment also requires it below the autopilot's
horizontal limit (``autopilot.max_horizontal_speed_mps``, 12 m/s like PX4's
``MPC_XY_VEL_MAX``), so that a drone can always close on the pad."""

# A parametric curve maps parameter values t to positions (x, y) in the start frame.
Curve = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]

_WAYPOINT_CANDIDATES = 16  # drawn at once per waypoint; the first far enough is kept
_WAYPOINT_REACHED_M = 1.0
_WAYPOINT_YAW_RATE_MARGIN = 0.95  # keeps the yaw-rate limit from binding on discretisation


@dataclass(frozen=True, eq=False)
class Path:
    """A planar path sampled as a dense polyline, queried by arc length.

    Attributes:
        s_m: cumulative arc length of each sample, starting at 0, strictly increasing.
        xy_m: ``(N, 2)`` sample positions in the world ENU frame.
        yaw_rad: heading at each sample, wrapped to ``[-pi, pi)`` (given unwrapped or not).
        curvature_1pm: signed curvature at each sample, 1/m, positive turning left.

    The arrays are stored read-only. :meth:`at` interpolates position and curvature
    linearly between samples, and heading quadratically so that its rate along the path is
    the interpolated curvature (a rover's heading then turns at exactly the yaw rate it
    reports). It works on plain Python lists: a scalar query costs about 0.5 us, a third of
    a numpy ``searchsorted`` one and a fortieth of four ``np.interp`` calls, which matters
    because the rover queries its path 240 times per simulated second.
    """

    s_m: NDArray[np.float64]
    xy_m: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    curvature_1pm: NDArray[np.float64]
    _lookup: tuple[list[float], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s_m = _as_readonly("s_m", self.s_m, 1)
        count = s_m.shape[0]
        if count < 2:
            raise ValueError(f"s_m must have at least 2 samples, got {count}")
        if s_m[0] != 0.0 or not np.all(np.diff(s_m) > 0.0):
            raise ValueError("s_m must start at 0 and be strictly increasing")
        xy_m = _as_readonly("xy_m", self.xy_m, 2, (count, 2))
        yaw_unwrapped = np.unwrap(_as_readonly("yaw_rad", self.yaw_rad, 1, (count,)))
        curvature = _as_readonly("curvature_1pm", self.curvature_1pm, 1, (count,))
        yaw_wrapped = wrap_angle(yaw_unwrapped)
        yaw_wrapped.flags.writeable = False
        object.__setattr__(self, "s_m", s_m)
        object.__setattr__(self, "xy_m", xy_m)
        object.__setattr__(self, "yaw_rad", yaw_wrapped)
        object.__setattr__(self, "curvature_1pm", curvature)
        # Per-segment start values and increments, so a query is one bisect and a few
        # multiply-adds. Yaw is interpolated unwrapped and wrapped afterwards, so a segment
        # crossing +-pi turns the short way. Its quadratic term f (1 - f) q, with
        # q = ds (k0 - k1) / 2, bends the linear ramp so the slope is k0 at the segment's
        # start and k1 at its end while both end values stay the sampled ones.
        ds = np.diff(s_m)
        lookup = (
            s_m.tolist(),
            (1.0 / ds).tolist(),
            xy_m[:, 0].tolist(),
            np.diff(xy_m[:, 0]).tolist(),
            xy_m[:, 1].tolist(),
            np.diff(xy_m[:, 1]).tolist(),
            yaw_unwrapped.tolist(),
            np.diff(yaw_unwrapped).tolist(),
            (0.5 * ds * (curvature[:-1] - curvature[1:])).tolist(),
            curvature.tolist(),
            np.diff(curvature).tolist(),
        )
        object.__setattr__(self, "_lookup", lookup)

    @property
    def length_m(self) -> float:
        """Total arc length of the path."""
        return self._lookup[0][-1]

    def at(self, s_m: float) -> tuple[float, float, float, float]:
        """Return ``(x_m, y_m, yaw_rad, curvature_1pm)`` at arc length ``s_m``.

        ``s_m`` is clamped to ``[0, length_m]``: beyond the end the path stays at its
        last sample.
        """
        s, inv_ds, x, dx, y, dy, yaw, dyaw, yaw_bend, kappa, dkappa = self._lookup
        i = bisect_right(s, s_m) - 1
        if i < 0:
            i, fraction = 0, 0.0
        elif i >= len(inv_ds):
            i, fraction = len(inv_ds) - 1, 1.0
        else:
            fraction = (s_m - s[i]) * inv_ds[i]
        heading = yaw[i] + fraction * (dyaw[i] + (1.0 - fraction) * yaw_bend[i])
        return (
            x[i] + fraction * dx[i],
            y[i] + fraction * dy[i],
            (heading + math.pi) % TWO_PI - math.pi,
            kappa[i] + fraction * dkappa[i],
        )


@dataclass(frozen=True, eq=False)
class SpeedLimit:
    """The highest speed allowed at each sample of a path.

    Attributes:
        s_m: arc length of each sample (the path's ``s_m``).
        speed_limit_mps: allowed speed at each sample.

    :meth:`at` interpolates the *square* of the limit linearly: a braking ramp at constant
    deceleration ``a`` is ``v**2 = 2 a d``, linear in the distance ``d``, so the
    interpolated limit is exact on it instead of overshooting near the stop.
    """

    s_m: NDArray[np.float64]
    speed_limit_mps: NDArray[np.float64]
    _lookup: tuple[list[float], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s_m = _as_readonly("s_m", self.s_m, 1)
        limit = _as_readonly("speed_limit_mps", self.speed_limit_mps, 1, s_m.shape)
        if s_m.shape[0] < 2 or not np.all(np.diff(s_m) > 0.0):
            raise ValueError("s_m must have at least 2 strictly increasing samples")
        if np.any(limit < 0.0):
            raise ValueError("speed_limit_mps must be non-negative")
        object.__setattr__(self, "s_m", s_m)
        object.__setattr__(self, "speed_limit_mps", limit)
        limit_sq = limit**2
        lookup = (
            s_m.tolist(),
            (1.0 / np.diff(s_m)).tolist(),
            limit_sq.tolist(),
            np.diff(limit_sq).tolist(),
        )
        object.__setattr__(self, "_lookup", lookup)

    def at(self, s_m: float) -> float:
        """Return the speed limit in m/s at arc length ``s_m`` (clamped to the path)."""
        s, inv_ds, limit_sq, dlimit_sq = self._lookup
        i = bisect_right(s, s_m) - 1
        if i < 0:
            return math.sqrt(limit_sq[0])
        if i >= len(inv_ds):
            return math.sqrt(limit_sq[-1])
        return math.sqrt(max(0.0, limit_sq[i] + (s_m - s[i]) * inv_ds[i] * dlimit_sq[i]))


def make_speed_limit(
    path: Path,
    max_speed_mps: float,
    max_yaw_rate_radps: float,
    max_accel_mps2: float,
    stop_at_end: bool = True,
) -> SpeedLimit:
    """Speed limit along ``path`` so that ``speed * |curvature| <= max_yaw_rate_radps``.

    The yaw-rate bound uses the largest curvature of each sample and its neighbours, so that
    it also holds between samples. A backward pass then lowers the limit ahead of every
    curve (and, with ``stop_at_end``, ahead of the path's end, where it is 0) so that
    slowing down to it never needs more than ``max_accel_mps2``. Speeding up is left to the
    rover, which is accel-limited itself.
    """
    max_speed_mps = check_positive("max_speed_mps", max_speed_mps)
    max_yaw_rate_radps = check_positive("max_yaw_rate_radps", max_yaw_rate_radps)
    max_accel_mps2 = check_positive("max_accel_mps2", max_accel_mps2)
    abs_curvature = np.abs(path.curvature_1pm)
    worst_curvature = abs_curvature.copy()
    worst_curvature[1:] = np.maximum(worst_curvature[1:], abs_curvature[:-1])
    worst_curvature[:-1] = np.maximum(worst_curvature[:-1], abs_curvature[1:])
    max_speed_sq = max_speed_mps**2
    with np.errstate(divide="ignore"):
        limit_sq = np.minimum(max_speed_sq, max_yaw_rate_radps**2 / worst_curvature**2)
    if stop_at_end:
        limit_sq[-1] = 0.0
    # v_i^2 <= v_j^2 + 2 a (s_j - s_i) for every later j is a reversed running minimum of
    # (v_j^2 + 2 a s_j), shifted back by 2 a s_i: one vectorised pass, no Python loop.
    two_a_s = 2.0 * max_accel_mps2 * path.s_m
    reachable = np.minimum.accumulate((limit_sq + two_a_s)[::-1])[::-1] - two_a_s
    limit_sq = np.clip(np.minimum(limit_sq, reachable), 0.0, None)
    return SpeedLimit(s_m=path.s_m, speed_limit_mps=np.sqrt(limit_sq))


def make_path(
    kind: str,
    config: RoverConfig,
    start_xy_m: ArrayLike,
    start_yaw_rad: float,
    length_m: float,
    rng: np.random.Generator,
) -> Path:
    """Build a path of the given ``kind`` at least ``length_m`` long.

    Args:
        kind: one of :data:`TRAJECTORY_KINDS` (``"random"`` is resolved by the rover).
        config: shape parameters (``circle_radius_m``, ``figure8_half_width_m``, ...).
        start_xy_m: where the path starts, world ENU.
        start_yaw_rad: heading of the path at its start.
        length_m: minimum arc length; periodic shapes repeat to reach it.
        rng: used by ``random_waypoints`` only, so other kinds leave it untouched.
    """
    check_choice("kind", kind, TRAJECTORY_KINDS)
    if isinstance(start_xy_m, np.ndarray):
        start_xy_m = start_xy_m.tolist()
    start_xy = np.array(check_vector("start_xy_m", start_xy_m, 2))
    start_yaw_rad = check_finite("start_yaw_rad", start_yaw_rad)
    length_m = check_positive("length_m", length_m)
    if kind == "random_waypoints":
        xy, yaw, curvature = _pursue_random_waypoints(
            config, start_xy, start_yaw_rad, length_m, rng
        )
        return _path_from_samples(xy, yaw, curvature)
    curve, period, start_heading_rad = _curve(kind, config)
    xy, yaw, curvature = _sample_curve(curve, period, length_m)
    # Rotate and translate the locally built shape so it starts at the start pose. The
    # exact local start heading is used, not the sampled one, whose 1e-9 rad error would
    # grow into a sideways drift along a long straight.
    turn = start_yaw_rad - start_heading_rad
    rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    xy_world = start_xy + (xy - xy[0]) @ rotation.T
    return _path_from_samples(xy_world, yaw + turn, curvature)


def _curve(kind: str, config: RoverConfig) -> tuple[Curve, float, float]:
    """Return the local curve for ``kind``, its parameter period and its start heading."""
    if kind in ("straight", "stop_and_go"):
        return _line, 10.0, 0.0
    if kind == "circle":
        return _circle(config.circle_radius_m), TWO_PI, 0.0
    if kind == "figure8":
        return _bernoulli(config.figure8_half_width_m), TWO_PI, -0.75 * math.pi
    return (
        _lane_change(config.lane_width_m, config.lane_change_length_m, config.lane_change_period_m),
        config.lane_change_period_m,
        0.0,
    )


def _line(t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return t, np.zeros_like(t)


def _circle(radius_m: float) -> Curve:
    def curve(t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return radius_m * np.sin(t), radius_m * (1.0 - np.cos(t))

    return curve


def _bernoulli(half_width_m: float) -> Curve:
    """Lemniscate of Bernoulli, parametrised from its crossing point (t = pi/2)."""

    def curve(t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        angle = t + 0.5 * math.pi
        sin_a, cos_a = np.sin(angle), np.cos(angle)
        scale = half_width_m / (1.0 + sin_a**2)
        return scale * cos_a, scale * sin_a * cos_a

    return curve


def _lane_change(width_m: float, change_length_m: float, period_m: float) -> Curve:
    """Lateral offset along x: straight, smoothstep out, straight, smoothstep back."""
    half_period = 0.5 * period_m

    def curve(t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        phase = np.mod(t, period_m)
        going_out = phase < half_period
        since_half = np.where(going_out, phase, phase - half_period)
        u = np.clip((since_half - (half_period - change_length_m)) / change_length_m, 0.0, 1.0)
        # Quintic smoothstep: zero slope and zero curvature at both ends of the change, so
        # the rover's yaw rate ramps in continuously instead of jumping.
        step = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        return t, width_m * np.where(going_out, step, 1.0 - step)

    return curve


def _sample_curve(curve: Curve, period: float, length_m: float) -> tuple[NDArray[np.float64], ...]:
    """Sample ``curve`` every :data:`PATH_STEP_M` of arc length for at least ``length_m``.

    Arc length is measured on a chord sum eight times denser than the output; the parameter
    at each output arc length is interpolated and the curve evaluated there, so positions
    lie exactly on the curve. Heading and curvature come from central differences in the
    parameter, with a step of ``1e-5`` period: small enough that the jump in the third
    derivative where a lane change ends costs under 1e-9 rad of heading, large enough
    that round-off in the second difference stays under 1e-7 of the curvature.
    """
    probe_x, probe_y = curve(np.linspace(0.0, period, 4097))
    period_length_m = float(np.sum(np.hypot(np.diff(probe_x), np.diff(probe_y))))
    periods = math.ceil((length_m + 2.0 * PATH_STEP_M) / period_length_m)
    dense_t = np.linspace(
        0.0, periods * period, 8 * math.ceil(periods * period_length_m / PATH_STEP_M) + 1
    )
    dense_x, dense_y = curve(dense_t)
    dense_s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(dense_x), np.diff(dense_y)))])
    sample_s = np.arange(math.ceil(length_m / PATH_STEP_M) + 2) * PATH_STEP_M
    t = np.interp(sample_s, dense_s, dense_t)
    h = 1e-5 * period
    (x_minus, y_minus), (x, y), (x_plus, y_plus) = curve(t - h), curve(t), curve(t + h)
    dx, dy = (x_plus - x_minus) / (2.0 * h), (y_plus - y_minus) / (2.0 * h)
    ddx, ddy = (x_plus - 2.0 * x + x_minus) / h**2, (y_plus - 2.0 * y + y_minus) / h**2
    yaw = np.unwrap(np.arctan2(dy, dx))
    curvature = (dx * ddy - dy * ddx) / np.hypot(dx, dy) ** 3
    return np.column_stack([x, y]), yaw, curvature


def _pursue_random_waypoints(
    config: RoverConfig,
    start_xy_m: NDArray[np.float64],
    start_yaw_rad: float,
    length_m: float,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], ...]:
    """Drive a curvature-limited pure pursuit through random waypoints; return its samples.

    Waypoints are uniform in a ``waypoint_area_m`` square centred on the start, at least
    three turning radii from the rover so that it can always turn onto them. The curvature
    is capped so that even the fastest speed the config can draw stays under the yaw-rate
    limit (the path never forces a slowdown) and at ``1 / waypoint_min_turn_radius_m``; it
    changes by at most ``kappa_max**2`` per metre, so heading and curvature are continuous.
    """
    top_speed_mps = min(MAX_ROVER_SPEED_MPS, config.speed_mps + config.speed_jitter_mps)
    kappa_max = 1.0 / config.waypoint_min_turn_radius_m
    if top_speed_mps > 0.0:
        kappa_max = min(
            kappa_max, _WAYPOINT_YAW_RATE_MARGIN * config.max_yaw_rate_radps / top_speed_mps
        )
    turn_radius_m = 1.0 / kappa_max
    kappa_step = kappa_max**2 * PATH_STEP_M
    half_area_m = 0.5 * config.waypoint_area_m
    centre_x, centre_y = float(start_xy_m[0]), float(start_xy_m[1])

    def draw_waypoint(x: float, y: float) -> tuple[float, float, float]:
        candidates = rng.uniform(-half_area_m, half_area_m, size=(_WAYPOINT_CANDIDATES, 2))
        candidates += (centre_x, centre_y)
        distance = np.hypot(candidates[:, 0] - x, candidates[:, 1] - y)
        far_enough = np.flatnonzero(distance >= 3.0 * turn_radius_m)
        pick = int(far_enough[0]) if far_enough.size else int(np.argmax(distance))
        return float(candidates[pick, 0]), float(candidates[pick, 1]), float(distance[pick])

    count = math.ceil(length_m / PATH_STEP_M) + 2
    xs, ys, yaws, kappas = [0.0] * count, [0.0] * count, [0.0] * count, [0.0] * count
    x, y, yaw, kappa = centre_x, centre_y, float(start_yaw_rad), 0.0
    target_x, target_y, distance = draw_waypoint(x, y)
    # A waypoint the pursuit cannot reach within this distance is given up for a new one.
    budget_m, travelled_m = 1.5 * distance + TWO_PI * turn_radius_m, 0.0
    for i in range(count):
        xs[i], ys[i], yaws[i], kappas[i] = x, y, yaw, kappa
        distance = math.hypot(target_x - x, target_y - y)
        if distance < _WAYPOINT_REACHED_M or travelled_m > budget_m:
            target_x, target_y, distance = draw_waypoint(x, y)
            budget_m, travelled_m = 1.5 * distance + TWO_PI * turn_radius_m, 0.0
        bearing = (math.atan2(target_y - y, target_x - x) - yaw + math.pi) % TWO_PI - math.pi
        if abs(bearing) > 0.5 * math.pi:
            # Pure pursuit's 2 sin(a)/d vanishes for a waypoint behind: turn hard instead.
            command = math.copysign(kappa_max, bearing)
        else:
            command = max(-kappa_max, min(kappa_max, 2.0 * math.sin(bearing) / distance))
        new_kappa = kappa + max(-kappa_step, min(kappa_step, command - kappa))
        segment_kappa = 0.5 * (kappa + new_kappa)
        x += PATH_STEP_M * math.cos(yaw + 0.5 * segment_kappa * PATH_STEP_M)
        y += PATH_STEP_M * math.sin(yaw + 0.5 * segment_kappa * PATH_STEP_M)
        yaw += segment_kappa * PATH_STEP_M
        kappa = new_kappa
        travelled_m += PATH_STEP_M
    return np.column_stack([xs, ys]), np.array(yaws), np.array(kappas)


def _path_from_samples(
    xy: NDArray[np.float64], yaw: NDArray[np.float64], curvature: NDArray[np.float64]
) -> Path:
    # Arc length is the chord sum of the samples themselves, so that interpolating
    # positions linearly in s moves at exactly the speed the rover integrates.
    s_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    return Path(s_m=s_m, xy_m=xy, yaw_rad=yaw, curvature_1pm=curvature)


def _as_readonly(
    name: str, value: ArrayLike, ndim: int, shape: tuple[int, ...] | None = None
) -> NDArray[np.float64]:
    array = np.array(value, dtype=float)
    if array.ndim != ndim or (shape is not None and array.shape != shape):
        expected = shape if shape is not None else f"{ndim}-D"
        raise ValueError(f"{name} must have shape {expected}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    array.flags.writeable = False
    return array
