"""Tests of the tag-relative Kalman filter: convergence, EMA smoothing, clamp, lifecycle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from controllers.tag_filter import TagFilter, TagFilterConfig

DT_S = 0.05
MODELS = ["reference", "white_noise_acceleration"]


def track_constant_velocity(
    tag_filter: TagFilter,
    velocity_mps: tuple[float, float],
    steps: int,
    rng: np.random.Generator,
    noise_sigma_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Detections every step of a target moving at ``velocity_mps``; velocity errors."""
    velocity = np.asarray(velocity_mps)
    position = np.array([2.0, -3.0])
    raw, smoothed = [], []
    for _ in range(steps):
        tag_filter.predict(DT_S)
        position = position + velocity * DT_S
        tag_filter.update(position + rng.normal(0.0, noise_sigma_m, 2))
        raw.append(tag_filter.velocity_mps - velocity)
        smoothed.append(tag_filter.smoothed_velocity_mps - velocity)
    return np.array(raw), np.array(smoothed)


def test_defaults_reproduce_reference():
    config = TagFilterConfig()
    assert config.process_model == "reference"
    np.testing.assert_allclose(np.diag(config.process_noise(0.05)), [0.05, 0.05, 0.005, 0.005])
    np.testing.assert_allclose(config.process_noise(0.1), 2.0 * config.process_noise(0.05))
    assert config.measurement_variance_m2 == 0.4
    assert config.velocity_smoothing == 0.15
    assert config.max_velocity_mps >= 8.0  # the fastest rover


def test_white_noise_acceleration_q():
    config = TagFilterConfig(process_model="white_noise_acceleration", acceleration_psd_m2ps3=2.0)
    q = config.process_noise(0.1)
    assert q[0, 0] == pytest.approx(2.0 * 0.1**3 / 3)
    assert q[0, 2] == pytest.approx(2.0 * 0.1**2 / 2)
    assert q[2, 2] == pytest.approx(2.0 * 0.1)
    assert q[0, 1] == q[0, 3] == 0.0  # axes independent
    np.testing.assert_allclose(q, q.T)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("process_model", "constant_acceleration", "process_model must be one of"),
        ("velocity_smoothing", 0.0, r"velocity_smoothing must be in \(0, 1\]"),
        ("velocity_smoothing", 1.5, r"velocity_smoothing must be in \(0, 1\]"),
        ("max_velocity_mps", -1.0, "max_velocity_mps must be in"),
        ("measurement_variance_m2", math.inf, "measurement_variance_m2 must be finite"),
    ],
)
def test_config_rejects_bad_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        TagFilterConfig(**{field: value})


def test_lifecycle():
    tag_filter = TagFilter()
    assert not tag_filter.initialised
    assert tag_filter.time_since_update_s == math.inf
    with pytest.raises(RuntimeError, match="call update"):
        _ = tag_filter.position_m
    tag_filter.predict(DT_S)  # nothing to predict yet
    assert not tag_filter.initialised
    tag_filter.update([1.0, 2.0])
    assert tag_filter.initialised and tag_filter.time_since_update_s == 0.0
    np.testing.assert_array_equal(tag_filter.position_m, [1.0, 2.0])
    np.testing.assert_array_equal(tag_filter.velocity_mps, [0.0, 0.0])
    np.testing.assert_array_equal(tag_filter.smoothed_velocity_mps, [0.0, 0.0])
    np.testing.assert_allclose(np.diag(tag_filter.covariance), [0.4, 0.4, 16.0, 16.0])
    for _ in range(3):
        tag_filter.predict(DT_S)
    assert tag_filter.time_since_update_s == pytest.approx(3 * DT_S)
    tag_filter.reset()
    assert not tag_filter.initialised and tag_filter.time_since_update_s == math.inf


def test_rejects_bad_detections():
    tag_filter = TagFilter()
    with pytest.raises(ValueError, match=r"tag_position_m must be 2 finite numbers"):
        tag_filter.update([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"tag_position_m must be 2 finite numbers"):
        tag_filter.update([1.0, math.nan])
    with pytest.raises(ValueError, match="dt_s must be in"):
        tag_filter.predict(-DT_S)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("velocity_mps", [(0.5, 0.0), (3.0, -2.0), (-8.0, 0.0)])
def test_converges_to_constant_velocity(model, velocity_mps):
    tag_filter = TagFilter(TagFilterConfig(process_model=model))
    rng = np.random.default_rng(0)
    raw, smoothed = track_constant_velocity(tag_filter, velocity_mps, 400, rng, math.sqrt(0.4))
    settled_raw = np.linalg.norm(raw[200:], axis=1)
    settled_smoothed = np.linalg.norm(smoothed[200:], axis=1)
    # From zero initial velocity to within a fraction of the measurement noise's velocity.
    bound = 0.2 if model == "reference" else 0.7
    assert np.sqrt(np.mean(settled_raw**2)) < bound
    assert np.sqrt(np.mean(settled_smoothed**2)) < bound
    assert np.linalg.norm(raw[:200].mean(axis=0)) < np.linalg.norm(velocity_mps)  # converging
    assert np.linalg.norm(np.mean(smoothed[200:], axis=0)) < 0.1  # no bias left


def test_innovations_are_consistent_on_model_truth():
    # Truth drawn from the reference model and from the filter's prior at the first
    # detection (velocity ~ N(0, 16 I)): the NIS must be chi-square with 2 dof.
    config = TagFilterConfig()
    rng = np.random.default_rng(1)
    q = config.process_noise(DT_S)
    f = np.eye(4)
    f[0, 2] = f[1, 3] = DT_S
    r_sigma_m = math.sqrt(config.measurement_variance_m2)
    nis = []
    for _ in range(20):
        tag_filter = TagFilter(config)
        velocity = rng.normal(0.0, math.sqrt(config.initial_velocity_variance_m2ps2), 2)
        truth = np.array([0.0, 0.0, *velocity])
        tag_filter.update(truth[:2] + rng.normal(0.0, r_sigma_m, 2))
        for _ in range(200):
            truth = f @ truth + rng.multivariate_normal(np.zeros(4), q)
            tag_filter.predict(DT_S)
            tag_filter.update(truth[:2] + rng.normal(0.0, r_sigma_m, 2))
            nis.append(tag_filter.last_nis)
    low, high = stats.chi2.ppf([0.025, 0.975], 2 * len(nis)) / len(nis)
    assert low < np.mean(nis) < high


def test_ema_follows_the_specified_recursion():
    tag_filter = TagFilter()
    rng = np.random.default_rng(2)
    tag_filter.update([0.0, 0.0])
    expected = np.zeros(2)
    for k in range(1, 30):
        tag_filter.predict(DT_S)
        tag_filter.update(np.array([1.0, -0.5]) * k * DT_S + rng.normal(0.0, 0.3, 2))
        expected = 0.15 * tag_filter.velocity_mps + 0.85 * expected
        np.testing.assert_allclose(tag_filter.smoothed_velocity_mps, expected, rtol=1e-12)
    held = tag_filter.smoothed_velocity_mps
    for _ in range(10):  # tag lost: the smoothed velocity is held
        tag_filter.predict(DT_S)
    np.testing.assert_array_equal(tag_filter.smoothed_velocity_mps, held)


def test_smoothing_weight_is_configurable():
    tag_filter = TagFilter(TagFilterConfig(velocity_smoothing=1.0))
    tag_filter.update([0.0, 0.0])
    tag_filter.predict(DT_S)
    tag_filter.update([0.2, 0.1])
    np.testing.assert_array_equal(tag_filter.smoothed_velocity_mps, tag_filter.velocity_mps)


def test_smoothed_velocity_is_clamped_per_axis():
    config = TagFilterConfig(max_velocity_mps=3.0, velocity_smoothing=0.5)
    tag_filter = TagFilter(config)
    rng = np.random.default_rng(3)
    raw, _ = track_constant_velocity(tag_filter, (6.0, -1.0), 300, rng, 0.1)
    np.testing.assert_allclose(tag_filter.velocity_mps, [6.0, -1.0], atol=0.2)  # not clamped
    smoothed = tag_filter.smoothed_velocity_mps
    assert smoothed[0] == 3.0  # x clamped
    assert smoothed[1] == pytest.approx(-1.0, abs=0.2)  # y inside the limit, untouched
    # The EMA recursion continues from the clamped value, so it stays at the limit.
    tag_filter.predict(DT_S)
    tag_filter.update(tag_filter.position_m + [0.3, -0.05])
    assert tag_filter.smoothed_velocity_mps[0] == 3.0


def test_coordinated_turn_follows_a_circling_target():
    """With the target's yaw rate as input, the velocity turns with it: no lag on a circle."""
    speed, radius = 4.0, 10.0
    yaw_rate = speed / radius
    rng = np.random.default_rng(7)
    lags = {}
    for label, rate_input in (("constant velocity", 0.0), ("coordinated turn", yaw_rate)):
        tag_filter = TagFilter(TagFilterConfig(process_model="white_noise_acceleration"))
        errors = []
        for k in range(400):
            angle = yaw_rate * k * DT_S
            truth_position = radius * np.array([np.sin(angle), 1.0 - np.cos(angle)])
            truth_velocity = speed * np.array([np.cos(angle), np.sin(angle)])
            if k:
                tag_filter.predict(DT_S, rate_input)
            tag_filter.update(truth_position + rng.normal(0.0, 0.05, 2))
            if k > 200:
                errors.append(np.linalg.norm(tag_filter.velocity_mps - truth_velocity))
        lags[label] = float(np.mean(errors))
    assert lags["coordinated turn"] < 0.5 * lags["constant velocity"]
    assert lags["coordinated turn"] < 0.15


def test_zero_yaw_rate_is_the_constant_velocity_model():
    a, b = TagFilter(), TagFilter()
    for tag_filter in (a, b):
        tag_filter.update([1.0, 2.0])
    a.predict(DT_S)
    b.predict(DT_S, 0.0)
    np.testing.assert_array_equal(a.position_m, b.position_m)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    with pytest.raises(ValueError, match="yaw_rate_radps"):
        a.predict(DT_S, float("nan"))


def test_velocity_measurement_pulls_the_velocity_and_is_ignored_before_a_fix():
    tag_filter = TagFilter()
    tag_filter.update_velocity(np.array([2.0, 0.0]), 0.1)  # no fix yet: ignored
    assert not tag_filter.initialised
    tag_filter.update([0.0, 0.0])
    for _ in range(40):
        tag_filter.predict(DT_S)
        tag_filter.update_velocity(np.array([2.0, -1.0]), 0.1)
    np.testing.assert_allclose(tag_filter.velocity_mps, [2.0, -1.0], atol=0.05)
    with pytest.raises(ValueError, match="velocity_mps"):
        tag_filter.update_velocity(np.array([np.nan, 0.0]), 0.1)
    with pytest.raises(ValueError, match="variance"):
        tag_filter.update_velocity(np.array([0.0, 0.0]), 0.0)
