"""Tests of the relative-velocity estimate from the latest vision fixes."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.relative_motion import RelativeVelocityConfig, RelativeVelocityEstimator

DT_S = 0.05


def test_slope_of_a_straight_drift_and_the_window() -> None:
    estimator = RelativeVelocityEstimator()
    velocity = np.array([0.3, -0.1])
    assert estimator.estimate(0.0) is None
    for k in range(10):
        estimator.update(k * DT_S, np.array([0.5, 0.2]) + velocity * k * DT_S)
    np.testing.assert_allclose(estimator.estimate(9 * DT_S), velocity, atol=1e-12)
    # 0.2 s later than the last fix only it is left in the window: no estimate.
    assert estimator.estimate(9 * DT_S + 0.2) is None


def test_the_window_drops_old_fixes_of_another_motion() -> None:
    estimator = RelativeVelocityEstimator(RelativeVelocityConfig(window_s=0.15, min_fixes=3))
    for k in range(5):  # standing still, then drifting at 0.2 m/s
        estimator.update(k * DT_S, np.zeros(2))
    for k in range(5, 9):
        estimator.update(k * DT_S, np.array([0.2 * (k - 4) * DT_S, 0.0]))
    np.testing.assert_allclose(estimator.estimate(8 * DT_S), [0.2, 0.0], atol=1e-12)


def test_noise_averages_over_the_window() -> None:
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(200):
        estimator = RelativeVelocityEstimator()
        for k in range(5):
            estimator.update(k * DT_S, rng.normal(0.0, 0.003, 2))  # 3 mm fixes near the pad
        errors.append(estimator.estimate(4 * DT_S))
    # sigma / sqrt(sum (t - mean t)^2) = 0.003 / sqrt(0.025) = 0.019 m/s per axis.
    assert np.std(errors) == pytest.approx(0.003 / np.sqrt(0.025), rel=0.15)


def test_reset_and_bad_inputs() -> None:
    estimator = RelativeVelocityEstimator()
    for k in range(4):
        estimator.update(k * DT_S, np.zeros(2))
    estimator.reset()
    assert estimator.estimate(3 * DT_S) is None
    estimator.update(1.0, np.zeros(2))
    with pytest.raises(ValueError, match="fix times must increase"):
        estimator.update(1.0, np.zeros(2))
    with pytest.raises(ValueError, match="relative_velocity.window_s"):
        RelativeVelocityConfig(window_s=0.0)
    with pytest.raises(ValueError, match="relative_velocity.min_fixes"):
        RelativeVelocityConfig(min_fixes=1)
