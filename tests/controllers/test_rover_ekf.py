"""Tests of the rover EKF: convergence on synthetic tracks, chi-square consistency, yaw
wrapping, course-over-ground initialisation and the once-only fusion of measurements."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import stats

from controllers.rover_ekf import (
    NEVER_RECEIVED_AGE_S,
    RoverEkf,
    RoverEkfConfig,
    wrap_angle,
)

DT_S = 0.05  # 20 Hz control step
GPS_SIGMA_M = 1.2
ODOMETRY_SIGMA_MPS = 0.3
IMU_SIGMA_RADPS = 0.02


@dataclass(frozen=True)
class TrackPoint:
    """Truth of a rover driving along its heading (non-holonomic)."""

    position_m: np.ndarray
    velocity_mps: np.ndarray
    yaw_rad: float
    yaw_rate_radps: float
    speed_mps: float


def rover_track(
    speed_mps: float,
    turn_radius_m: float | None,
    steps: int,
    yaw0_rad: float = 0.3,
    start_m: tuple[float, float] = (5.0, 5.0),
) -> list[TrackPoint]:
    """A straight (``turn_radius_m=None``) or circular track sampled at 20 Hz."""
    yaw_rate = 0.0 if turn_radius_m is None else speed_mps / turn_radius_m
    position = np.array(start_m, dtype=float)
    yaw = yaw0_rad
    points = []
    for _ in range(steps + 1):
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        points.append(TrackPoint(position.copy(), speed_mps * heading, yaw, yaw_rate, speed_mps))
        mid = yaw + 0.5 * yaw_rate * DT_S
        position = position + speed_mps * DT_S * np.array([math.cos(mid), math.sin(mid)])
        yaw = float(wrap_angle(yaw + yaw_rate * DT_S))
    return points


def drive(
    ekf: RoverEkf,
    track: list[TrackPoint],
    rng: np.random.Generator,
    *,
    gps: bool = True,
    odometry: bool = True,
    vision=None,
) -> np.ndarray:
    """Run the filter along ``track``; rows of ``[position error, velocity error, yaw error]``.

    GPS at 10 Hz (sigma 1.2 m), odometry at 20 Hz (sigma 0.3 m/s), IMU yaw rate every step
    (sigma 0.02 rad/s), vision (sigma matching the filter's R) on steps where
    ``vision(step)`` is true.
    """
    vision_sigma_m = math.sqrt(ekf.config.vision_position_variance_m2)
    vision_yaw_sigma_rad = math.sqrt(ekf.config.vision_yaw_variance_rad2)
    errors = []
    for step, truth in enumerate(track[1:], start=1):
        ekf.predict(DT_S, truth.yaw_rate_radps + rng.normal(0.0, IMU_SIGMA_RADPS))
        if gps and step % 2 == 0:
            ekf.update_gps(truth.position_m + rng.normal(0.0, GPS_SIGMA_M, 2))
        if odometry:
            ekf.update_odometry(
                np.array([truth.speed_mps, 0.0]) + rng.normal(0.0, ODOMETRY_SIGMA_MPS, 2)
            )
        if vision is not None and vision(step):
            ekf.update_vision(
                truth.position_m + rng.normal(0.0, vision_sigma_m, 2),
                truth.yaw_rad + rng.normal(0.0, vision_yaw_sigma_rad),
            )
        errors.append(
            (
                np.linalg.norm(ekf.position_m - truth.position_m),
                np.linalg.norm(ekf.velocity_mps - truth.velocity_mps),
                abs(wrap_angle(ekf.yaw_rad - truth.yaw_rad)),
            )
        )
    return np.array(errors)


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


TRACKS = [
    pytest.param(0.5, None, id="straight-0.5mps"),
    pytest.param(8.0, None, id="straight-8mps"),
    pytest.param(2.0, 10.0, id="circle-2mps"),
    pytest.param(8.0, 20.0, id="circle-8mps"),
]


def sensor_observation(**overrides: float | list[float]) -> dict[str, np.ndarray]:
    """A sensors-mode rover block with nothing new (defaults), values overridable."""
    values: dict[str, float | list[float]] = {
        "rover_gps_position_m": [0.0, 0.0],
        "rover_gps_age_s": NEVER_RECEIVED_AGE_S,
        "rover_gps_new": 0.0,
        "rover_odom_velocity_mps": [0.0, 0.0],
        "rover_odom_age_s": NEVER_RECEIVED_AGE_S,
        "rover_odom_new": 0.0,
        "rover_imu_yaw_rate_radps": 0.0,
        "rover_imu_age_s": NEVER_RECEIVED_AGE_S,
        "rover_imu_new": 0.0,
    }
    values.update(overrides)
    return {key: np.atleast_1d(np.asarray(v, dtype=np.float32)) for key, v in values.items()}


# ---------------------------------------------------------------- configuration, inputs
def test_defaults_reproduce_reference_noise_model():
    config = RoverEkfConfig()
    np.testing.assert_allclose(np.diag(config.process_noise(0.05)), [0.05, 0.05, 0.2, 0.2, 0.05])
    np.testing.assert_allclose(np.diag(config.process_noise(0.1)), [0.1, 0.1, 0.4, 0.4, 0.1])
    np.testing.assert_allclose(np.diag(config.initial_covariance()), [10, 10, 1, 1, 0.5])
    ekf = RoverEkf(config)
    np.testing.assert_array_equal(ekf.state, np.zeros(5))
    assert not ekf.yaw_initialised


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("gps_variance_m2", -1.0, "gps_variance_m2 must be in"),
        ("process_noise_step_s", 0.0, "process_noise_step_s must be in"),
        ("cog_max_turn_rad", 4.0, "cog_max_turn_rad must be in"),
        ("vision_yaw_variance_rad2", math.nan, "vision_yaw_variance_rad2 must be finite"),
    ],
)
def test_config_rejects_bad_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        RoverEkfConfig(**{field: value})


def test_config_rejects_non_bool_switch():
    with pytest.raises(TypeError, match="coordinated_turn must be a bool"):
        RoverEkfConfig(coordinated_turn=1)


def test_inputs_are_validated():
    ekf = RoverEkf()
    with pytest.raises(ValueError, match=r"xy_m must have shape \(2,\)"):
        ekf.update_gps([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="body_velocity_mps must be finite"):
        ekf.update_odometry([math.nan, 0.0])
    with pytest.raises(ValueError, match="yaw_rad must be finite"):
        ekf.update_vision([0.0, 0.0], math.inf)
    with pytest.raises(ValueError, match="dt_s must be in"):
        ekf.predict(-0.05)
    with pytest.raises(ValueError, match="state must have shape"):
        ekf.reset(state=np.zeros(4))
    with pytest.raises(ValueError, match="positive definite"):
        ekf.reset(state=np.zeros(5), covariance=-np.eye(5))
    observation = sensor_observation()
    del observation["rover_odom_new"]
    with pytest.raises(ValueError, match="observation lacks 'rover_odom_new'"):
        ekf.step(observation, DT_S)
    observation = sensor_observation(rover_gps_position_m=[1.0, 2.0, 3.0], rover_gps_new=1.0)
    observation["rover_gps_age_s"] = np.zeros(1, dtype=np.float32)
    with pytest.raises(ValueError, match="rover_gps_position_m.*shape"):
        ekf.step(observation, DT_S)


def test_straight_prediction_is_the_reference_model():
    ekf = RoverEkf()
    ekf.reset(state=[1.0, 2.0, 3.0, -4.0, 0.5])
    p_before = ekf.covariance
    ekf.predict(0.1, yaw_rate_radps=0.2)
    # With zero yaw rate the coordinated-turn F is the reference F; a small rate barely turns.
    np.testing.assert_allclose(ekf.position_m, [1.3, 1.6], atol=0.02)
    np.testing.assert_allclose(ekf.yaw_rad, 0.52)
    ekf.reset(state=[1.0, 2.0, 3.0, -4.0, 0.5], covariance=p_before)
    ekf.predict(0.1, yaw_rate_radps=0.0)
    np.testing.assert_allclose(ekf.state, [1.3, 1.6, 3.0, -4.0, 0.5])
    f = np.eye(5)
    f[0, 2] = f[1, 3] = 0.1
    q = RoverEkfConfig().process_noise(0.1)
    np.testing.assert_allclose(ekf.covariance, f @ p_before @ f.T + q)


def test_predict_position_follows_the_turn():
    truth = rover_track(8.0, 20.0, steps=20)
    ekf = RoverEkf()
    start = truth[0]
    ekf.reset(state=[*start.position_m, *start.velocity_mps, start.yaw_rad])
    ekf.predict(0.0, start.yaw_rate_radps)
    np.testing.assert_allclose(ekf.predict_position(1.0), truth[20].position_m, atol=1e-3)
    straight = RoverEkf()
    straight.reset(state=[0.0, 0.0, 2.0, 1.0, 0.0])
    np.testing.assert_allclose(straight.predict_position(0.5), [1.0, 0.5])


# ---------------------------------------------------------------- convergence
@pytest.mark.parametrize(("speed_mps", "turn_radius_m"), TRACKS)
def test_gps_only_converges(speed_mps, turn_radius_m):
    rng = np.random.default_rng(1)
    ekf = RoverEkf()
    errors = drive(ekf, rover_track(speed_mps, turn_radius_m, 600), rng, odometry=False)
    settled = errors[200:]
    # Raw GPS has a 2-D RMS error of 1.2 * sqrt(2) = 1.7 m; the filter must beat it clearly.
    assert rms(settled[:, 0]) < 1.1
    assert rms(settled[:, 1]) < 1.3


def test_turning_prediction_tracks_a_circle_the_reference_model_lags():
    track = rover_track(8.0, 20.0, 600)
    velocity_rms = {}
    for coordinated_turn in (True, False):
        ekf = RoverEkf(RoverEkfConfig(coordinated_turn=coordinated_turn))
        errors = drive(ekf, track, np.random.default_rng(6), odometry=False)
        velocity_rms[coordinated_turn] = rms(errors[200:, 1])
    assert velocity_rms[True] < 1.3
    assert velocity_rms[False] > 2.0  # constant velocity while the yaw turns: it lags


@pytest.mark.parametrize(("speed_mps", "turn_radius_m"), TRACKS)
def test_odometry_and_imu_recover_velocity_from_known_pose(speed_mps, turn_radius_m):
    # Without GPS the heading is known only by integrating the IMU, so the filter is told
    # the IMU's real quality: the reference's 0.05 rad^2 per step would let it wander.
    config = RoverEkfConfig(process_yaw_variance_rad2=(IMU_SIGMA_RADPS * DT_S) ** 2 * 4)
    track = rover_track(speed_mps, turn_radius_m, 400)
    start = track[0]
    ekf = RoverEkf(config)
    # Known position and yaw, velocity unknown (starts at zero with a wide variance).
    ekf.reset(
        state=[*start.position_m, 0.0, 0.0, start.yaw_rad],
        covariance=np.diag([0.01, 0.01, 100.0, 100.0, 1e-4]),
    )
    rng = np.random.default_rng(2)
    errors = drive(ekf, track, rng, gps=False)
    settled = errors[40:]
    assert rms(settled[:, 1]) < 0.6
    assert np.max(settled[:, 2]) < 0.1
    distance_m = speed_mps * DT_S * len(errors)
    assert np.max(errors[:, 0]) < 1.0 + 0.05 * distance_m  # dead reckoning drifts slowly


@pytest.mark.parametrize(("speed_mps", "turn_radius_m"), TRACKS)
def test_vision_dropout_stays_bounded_and_recovers(speed_mps, turn_radius_m):
    dropout = range(200, 400)  # 10 s of vision, 10 s without, 10 s with

    def vision_seen(step: int) -> bool:
        return step not in dropout

    rng = np.random.default_rng(3)
    errors = drive(RoverEkf(), rover_track(speed_mps, turn_radius_m, 600), rng, vision=vision_seen)
    with_vision = errors[100:199, 0]
    without_vision = errors[200:399, 0]
    recovered = errors[420:, 0]
    assert rms(with_vision) < 0.35
    assert np.max(without_vision) < 3.0
    assert rms(without_vision) > rms(with_vision)  # the dropout did matter
    assert rms(recovered) < 0.35


# ---------------------------------------------------------------- statistical consistency
def _turn_model(yaw_rate_radps: float, dt_s: float) -> np.ndarray:
    """The filter's coordinated-turn state transition, written out independently."""
    w = yaw_rate_radps
    s, c = math.sin(w * dt_s), math.cos(w * dt_s)
    f = np.eye(5)
    f[0:2, 2:4] = np.array([[s, c - 1.0], [1.0 - c, s]]) / w
    f[2:4, 2:4] = [[c, -s], [s, c]]
    return f


def _monte_carlo(config, initial_covariance, runs, steps, vision_every, rng, odometry=True):
    """NEES per run and step, and the NIS histories, on truth drawn from the filter model."""
    x0 = np.array([5.0, 5.0, 3.0, 1.0, 0.3])
    yaw_rate = 0.2
    f = _turn_model(yaw_rate, DT_S)
    q = config.process_noise(DT_S)
    errors = np.zeros((runs, steps, 5))
    covariances = np.zeros((runs, steps, 5, 5))
    nis: dict[str, list[float]] = {}
    for run in range(runs):
        ekf = RoverEkf(config)
        ekf.reset(state=x0, covariance=initial_covariance)
        truth = rng.multivariate_normal(x0, initial_covariance)
        for k in range(steps):
            truth = f @ truth + rng.multivariate_normal(np.zeros(5), q)
            truth[4] += yaw_rate * DT_S
            ekf.predict(DT_S, yaw_rate)
            if k % 2 == 1:
                noise = rng.normal(0.0, math.sqrt(config.gps_variance_m2), 2)
                ekf.update_gps(truth[:2] + noise)
            if odometry:
                c, s = math.cos(truth[4]), math.sin(truth[4])
                body = np.array([[c, s], [-s, c]]) @ truth[2:4]
                noise = rng.normal(0.0, math.sqrt(config.odometry_variance_m2ps2), 2)
                ekf.update_odometry(body + noise)
            if vision_every and k % vision_every == 0:
                ekf.update_vision(
                    truth[:2] + rng.normal(0.0, math.sqrt(config.vision_position_variance_m2), 2),
                    truth[4] + rng.normal(0.0, math.sqrt(config.vision_yaw_variance_rad2)),
                )
            error = ekf.state - truth
            error[4] = wrap_angle(error[4])
            errors[run, k] = error
            covariances[run, k] = ekf.covariance
        for sensor, stats_ in ekf.nis.items():
            nis.setdefault(sensor, []).extend(stats_.history)
    return errors, covariances, nis


def _assert_nees_consistent(errors, covariances, states):
    """Average NEES over independent runs within the chi-square 95 % band.

    ``runs * mean_k`` is chi-square with ``runs * n`` degrees of freedom at each step ``k``.
    Consecutive steps are strongly correlated, so the share of steps inside the band
    scatters widely around 95 %; the test asks for 75 %, and for the average over all steps
    (which scatters less than any single step) to lie inside the band too.
    """
    runs = errors.shape[0]
    e = errors[..., states]
    p = covariances[..., states, :][..., states]
    nees = np.einsum("rki,rki->rk", e, np.linalg.solve(p, e[..., None])[..., 0])
    average = nees.mean(axis=0)
    low, high = stats.chi2.ppf([0.025, 0.975], runs * len(states)) / runs
    inside = np.mean((average > low) & (average < high))
    assert low < average.mean() < high, f"mean NEES {average.mean():.2f} not in [{low}, {high}]"
    assert inside >= 0.75, f"average NEES inside [{low:.2f}, {high:.2f}] on only {inside:.0%}"


def _assert_nis_consistent(nis, sensor, dim):
    values = np.asarray(nis[sensor])
    # Innovations of a consistent filter are white, so all samples are independent.
    low, high = stats.chi2.ppf([0.025, 0.975], values.size * dim) / values.size
    assert low < values.mean() < high, f"{sensor} NIS {values.mean():.3f} not in [{low}, {high}]"


def test_gps_only_filter_is_consistent_with_reference_noise():
    # GPS is linear in the state, so the reference Q and P0 are tested as they are.
    config = RoverEkfConfig(course_over_ground=False)
    rng = np.random.default_rng(10)
    errors, covariances, nis = _monte_carlo(
        config, config.initial_covariance(), 50, 200, 0, rng, odometry=False
    )
    # Position and velocity; the yaw is only propagated (its variance outgrows the circle).
    _assert_nees_consistent(errors, covariances, [0, 1, 2, 3])
    _assert_nis_consistent(nis, "gps", 2)


@pytest.mark.parametrize("vision_every", [0, 5], ids=["gps-odometry", "gps-odometry-vision"])
def test_nonlinear_filter_is_consistent_on_model_truth(vision_every):
    # Truth drawn from the filter's own model: coordinated turn at the IMU rate, white
    # process noise Q, measurement noise R; course over ground is off because this truth
    # slides sideways. The odometry model is nonlinear in yaw, so the process is one whose
    # heading the EKF's linearisation can follow: a yaw random walk of 0.01 rad per step
    # (the reference's 0.05 rad^2 per step, 0.22 rad, breaks the linearisation: NEES ~ 40).
    config = RoverEkfConfig(
        course_over_ground=False,
        process_yaw_variance_rad2=1e-4,
        process_velocity_variance_m2ps2=0.01,
    )
    initial_covariance = np.diag([1.0, 1.0, 0.1, 0.1, 0.01])
    rng = np.random.default_rng(11)
    errors, covariances, nis = _monte_carlo(config, initial_covariance, 50, 200, vision_every, rng)
    _assert_nees_consistent(errors, covariances, [0, 1, 2, 3, 4])
    _assert_nis_consistent(nis, "gps", 2)
    _assert_nis_consistent(nis, "odometry", 2)
    if vision_every:
        _assert_nis_consistent(nis, "vision_position", 2)
        _assert_nis_consistent(nis, "vision_yaw", 1)


def test_nis_statistics_are_recorded():
    ekf = RoverEkf()
    assert math.isnan(ekf.nis["gps"].last) and math.isnan(ekf.nis["gps"].mean)
    ekf.update_gps([1.0, 0.0])
    ekf.update_gps([1.0, 0.0])
    gps = ekf.nis["gps"]
    assert gps.dim == 2 and gps.count == 2 and len(gps.history) == 2
    assert gps.mean == pytest.approx(sum(gps.history) / 2)
    assert gps.last == gps.history[-1]
    # First fix: innovation 1 m against S = 10 + 1.5 m^2.
    assert gps.history[0] == pytest.approx(1.0 / 11.5)
    ekf.reset()
    assert ekf.nis["gps"].count == 0


# ---------------------------------------------------------------- yaw wrapping and COG
def test_wrap_angle_range():
    angles = np.linspace(-20.0, 20.0, 4001)
    wrapped = wrap_angle(angles)
    assert np.all(wrapped >= -math.pi) and np.all(wrapped < math.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert isinstance(wrap_angle(1.0), float)


def test_vision_yaw_across_pi_does_not_jump():
    ekf = RoverEkf()
    ekf.reset(state=[0.0, 0.0, -2.0, 0.0, math.pi - 0.05])
    ekf.update_vision([0.0, 0.0], -math.pi + 0.05)  # 0.1 rad away, across the wrap
    assert abs(wrap_angle(ekf.yaw_rad - math.pi)) < 0.05
    assert abs(ekf.yaw_rad) > 3.0  # an unwrapped residual would have pulled it towards 0
    assert ekf.nis["vision_yaw"].last < 1.0
    # Driving west across the wrap, with the IMU turning it through pi.
    for _ in range(20):
        ekf.predict(DT_S, yaw_rate_radps=0.2)
        ekf.update_vision(ekf.position_m, ekf.yaw_rad)
        assert -math.pi <= ekf.yaw_rad < math.pi
    # 0.041 rad past pi after the first update, then 20 steps of 0.01 rad.
    assert ekf.yaw_rad == pytest.approx(-math.pi + 0.041 + 0.2, abs=0.01)


def test_course_over_ground_across_pi_does_not_jump():
    config = RoverEkfConfig(cog_min_displacement_gps_sigmas=0.0, gps_variance_m2=0.01)
    ekf = RoverEkf(config)
    ekf.reset(state=[0.0, 0.0, -2.0, 0.0, -math.pi + 0.02])
    for k in range(1, 6):  # due west, yaw = +-pi, GPS slightly north of the track
        ekf.predict(0.1, 0.0)
        ekf.update_gps([-0.2 * k, 0.001 * k])
    assert ekf.nis["cog_yaw"].count >= 1
    assert max(ekf.nis["cog_yaw"].history) < 1.0
    assert abs(abs(ekf.yaw_rad) - math.pi) < 0.03


def reference_cog_config(**overrides: float) -> RoverEkfConfig:
    """The reference's course-over-ground rule: fixed R = 0.1 beyond 0.15 m."""
    return RoverEkfConfig(
        cog_min_displacement_gps_sigmas=0.0, cog_variance_from_baseline=False, **overrides
    )


def test_first_course_over_ground_initialises_yaw_after_threshold():
    ekf = RoverEkf(reference_cog_config())
    ekf.reset(covariance=np.diag([10.0, 10.0, 1.0, 1.0, 0.5]) + 0.01)
    heading = 2.5
    direction = np.array([math.cos(heading), math.sin(heading)])
    origin = np.array([3.0, -1.0])
    for distance_m in (0.0, 0.05, 0.10, 0.14):
        ekf.update_gps(origin + distance_m * direction)
        assert not ekf.yaw_initialised
    ekf.update_gps(origin + 0.16 * direction)
    assert ekf.yaw_initialised
    assert ekf.yaw_rad == pytest.approx(heading)
    p = ekf.covariance
    assert p[4, 4] == pytest.approx(0.1)
    np.testing.assert_array_equal(p[4, :4], 0.0)  # the guess it replaced carried no information
    np.testing.assert_array_equal(p[:4, 4], 0.0)
    assert ekf.nis["cog_yaw"].count == 0  # an initialisation, not an update
    # The next anchor is the 0.16 m fix: another 0.15 m gives an update, not a re-initialisation.
    ekf.update_gps(origin + 0.32 * direction)
    assert ekf.nis["cog_yaw"].count == 1


def _park(config: RoverEkfConfig, odometry: bool, seed: int) -> RoverEkf:
    """100 s of a parked rover: GPS noise 1.2 m at 10 Hz, odometry (if any) near zero."""
    rng = np.random.default_rng(seed)
    ekf = RoverEkf(config)
    for step in range(2000):
        ekf.predict(DT_S, rng.normal(0.0, IMU_SIGMA_RADPS))
        if odometry:
            ekf.update_odometry(rng.normal(0.0, 0.01, 2))
        if step % 2 == 0:
            ekf.update_gps(rng.normal(0.0, GPS_SIGMA_M, 2))
    return ekf


def test_course_over_ground_ignores_gps_noise_on_a_parked_rover():
    # The reference rule fuses a random heading at nearly every one of the 1000 fixes.
    assert _park(reference_cog_config(), odometry=False, seed=4).nis["cog_yaw"].count > 900
    # With odometry the baseline is the distance driven: none, so no course at all.
    parked = _park(RoverEkfConfig(), odometry=True, seed=4)
    assert not parked.yaw_initialised
    assert parked.nis["cog_yaw"].count == 0
    assert parked.nis["odometry"].count == 2000  # zero-velocity updates, yaw unknown
    # GPS alone: a 3-sigma baseline still passes on about 1 % of fixes (a documented limit).
    gps_only = [_park(RoverEkfConfig(), odometry=False, seed=seed) for seed in range(8)]
    assert sum(ekf.nis["cog_yaw"].count for ekf in gps_only) < 0.02 * 8 * 1000


def test_default_course_over_ground_waits_for_a_baseline_above_gps_noise():
    rng = np.random.default_rng(5)
    track = rover_track(2.0, None, 200, yaw0_rad=-2.0)
    ekf = RoverEkf()
    initialised_at = None
    for step, truth in enumerate(track[1:], start=1):
        ekf.predict(DT_S, 0.0)
        ekf.update_odometry(np.array([truth.speed_mps, 0.0]) + rng.normal(0, 0.3, 2))
        if step % 2 == 0:
            ekf.update_gps(truth.position_m + rng.normal(0.0, GPS_SIGMA_M, 2))
        if ekf.yaw_initialised and initialised_at is None:
            distance_m = float(np.linalg.norm(truth.position_m - track[0].position_m))
            initialised_at = (distance_m, wrap_angle(ekf.yaw_rad + 2.0), ekf.covariance[4, 4])
    assert initialised_at is not None
    distance_m, yaw_error_rad, yaw_variance_rad2 = initialised_at
    # Odometry must report 3 sigma of GPS-difference noise (5.2 m) past the first fix (0.2 m).
    threshold_m = 3.0 * math.sqrt(2.0 * RoverEkfConfig().gps_variance_m2)
    assert threshold_m + 0.2 < distance_m < threshold_m + 0.7
    assert yaw_variance_rad2 == pytest.approx(0.1, rel=0.15)  # the floor, about 2 sigma^2 / d^2
    assert abs(yaw_error_rad) < 3.0 * math.sqrt(yaw_variance_rad2)
    assert abs(wrap_angle(ekf.yaw_rad + 2.0)) < 0.8  # still near -2 rad 15 m later


def test_course_over_ground_of_a_reversing_rover_points_backwards():
    ekf = RoverEkf(reference_cog_config())
    ekf.update_gps([0.0, 0.0])
    for k in range(1, 5):
        ekf.predict(0.1, 0.0)
        ekf.update_odometry([-1.0, 0.0])  # reversing at 1 m/s
        ekf.update_gps([0.1 * k, 0.0])  # ... towards +x
    assert ekf.yaw_initialised
    assert abs(wrap_angle(ekf.yaw_rad - math.pi)) < 1e-6


def test_moving_odometry_waits_for_the_yaw():
    ekf = RoverEkf()
    ekf.update_odometry([2.0, 0.0])
    assert ekf.nis["odometry"].count == 0
    np.testing.assert_array_equal(ekf.velocity_mps, [0.0, 0.0])
    ekf.update_vision([0.0, 0.0], yaw_rad=math.pi / 2)  # first vision yaw initialises
    assert ekf.yaw_initialised and ekf.yaw_rad == pytest.approx(math.pi / 2)
    ekf.update_odometry([2.0, 0.0])
    assert ekf.nis["odometry"].count == 1
    assert ekf.velocity_mps[1] > 1.0 and abs(ekf.velocity_mps[0]) < 0.2  # north


# ---------------------------------------------------------------- freshness via step()
def test_stale_gps_is_not_fused():
    ekf = RoverEkf()
    fresh = sensor_observation(
        rover_gps_position_m=[3.0, 4.0], rover_gps_age_s=0.0, rover_gps_new=1
    )
    ekf.step(fresh, DT_S)
    assert ekf.nis["gps"].count == 1
    position_variance = np.trace(ekf.covariance[:2, :2])
    state = ekf.state
    stale = sensor_observation(rover_gps_position_m=[3.0, 4.0], rover_gps_age_s=0.05)
    for _ in range(10):
        ekf.step(stale, DT_S)
        assert np.trace(ekf.covariance[:2, :2]) > position_variance  # only grows
        position_variance = np.trace(ekf.covariance[:2, :2])
    assert ekf.nis["gps"].count == 1
    np.testing.assert_allclose(ekf.position_m, state[:2] + 10 * DT_S * state[2:4])


def test_step_fuses_fresh_odometry_once_and_uses_the_imu_as_input():
    ekf = RoverEkf()
    ekf.reset(state=[0.0, 0.0, 0.0, 0.0, 0.0])
    observation = sensor_observation(
        rover_odom_velocity_mps=[1.0, 0.0],
        rover_odom_age_s=0.0,
        rover_odom_new=1,
        rover_imu_yaw_rate_radps=0.5,
        rover_imu_age_s=0.0,
        rover_imu_new=1,
    )
    ekf.step(observation, DT_S)
    assert ekf.nis["odometry"].count == 1
    assert ekf.yaw_rad == pytest.approx(0.5 * DT_S, abs=1e-3)
    stale = sensor_observation(
        rover_odom_velocity_mps=[1.0, 0.0],
        rover_odom_age_s=0.05,
        rover_imu_yaw_rate_radps=0.5,
        rover_imu_age_s=0.05,  # held rate is still the rate over this step
    )
    ekf.step(stale, DT_S)
    assert ekf.nis["odometry"].count == 1
    assert ekf.yaw_rad == pytest.approx(2 * 0.5 * DT_S, abs=2e-3)
    timed_out = sensor_observation(rover_imu_yaw_rate_radps=0.5, rover_imu_age_s=1.0)
    yaw = ekf.yaw_rad
    ekf.step(timed_out, DT_S)
    assert ekf.yaw_rad == pytest.approx(yaw, abs=1e-3)  # an old rate is not integrated


def test_step_ignores_a_flagged_measurement_that_was_never_received():
    ekf = RoverEkf()
    ekf.step(sensor_observation(rover_gps_new=1), DT_S)  # age 60 s: never received
    assert ekf.nis["gps"].count == 0


def test_gps_latency_is_compensated():
    ekf = RoverEkf()
    ekf.reset(state=[10.0, 0.0, 4.0, 0.0, 0.0], covariance=np.diag([1.0, 1.0, 1e-6, 1e-6, 1e-3]))
    ekf.update_gps([9.6, 0.0], age_s=0.1)  # where it was 0.1 s ago at 4 m/s
    assert ekf.nis["gps"].last == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(ekf.position_m, [10.0, 0.0], atol=1e-9)
