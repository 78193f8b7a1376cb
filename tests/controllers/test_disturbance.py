"""The disturbance observer in closed form, and its place in the reference policy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.disturbance import DisturbanceObserver
from controllers.reference_policy import ReferencePolicyConfig

DT_S, TAU_S = 0.05, 0.36


def _fly(observer: DisturbanceObserver, disturbance: np.ndarray, steps: int,
         airborne: bool = True) -> list[np.ndarray]:
    """The lag plant v[k+1] = a v[k] + (1 - a)(u[k] + w) under a varying command."""
    a = math.exp(-DT_S / TAU_S)
    velocity = np.array([0.3, -0.2])
    estimates = []
    for k in range(steps):
        estimates.append(observer.update(velocity, airborne).copy())
        command = np.array([math.sin(0.3 * k), 2.0 * math.cos(0.1 * k)])
        observer.command(command)
        velocity = a * velocity + (1.0 - a) * (command + disturbance)
    return estimates


def test_a_constant_disturbance_is_learnt_at_the_filter_rate():
    gain = 2.0
    observer = DisturbanceObserver(DT_S, TAU_S, gain, max_mps=5.0)
    w = np.array([0.8, -0.5])
    estimates = _fly(observer, w, 200)
    np.testing.assert_array_equal(estimates[0], np.zeros(2))  # no previous step yet
    # Every later sample is exactly w, so the estimate is w (1 - (1 - g dt)^k).
    for k in (1, 5, 40):
        np.testing.assert_allclose(estimates[k], w * (1.0 - (1.0 - gain * DT_S) ** k),
                                   atol=1e-9)
    np.testing.assert_allclose(estimates[-1], w, atol=1e-6)


def test_no_disturbance_gives_no_estimate_whatever_the_commands():
    observer = DisturbanceObserver(DT_S, TAU_S, 2.0, max_mps=5.0)
    for estimate in _fly(observer, np.zeros(2), 100):
        np.testing.assert_allclose(estimate, np.zeros(2), atol=1e-12)


def test_on_the_pad_nothing_is_learnt_and_the_estimate_decays():
    observer = DisturbanceObserver(DT_S, TAU_S, 2.0, max_mps=5.0)
    learnt = _fly(observer, np.array([0.8, 0.0]), 100)[-1]
    on_pad = _fly(observer, np.array([0.8, 0.0]), 30, airborne=False)
    np.testing.assert_allclose(on_pad[-1], learnt * 0.9 ** 30, atol=1e-9)


def test_the_estimate_is_capped_and_off_means_zero():
    capped = _fly(DisturbanceObserver(DT_S, TAU_S, 2.0, max_mps=0.5), np.array([3.0, 4.0]), 200)
    assert float(np.hypot(*capped[-1])) == pytest.approx(0.5)
    np.testing.assert_allclose(capped[-1], [0.3, 0.4], atol=1e-9)  # the direction is kept
    off = _fly(DisturbanceObserver(DT_S, TAU_S, 0.0, max_mps=5.0), np.array([3.0, 4.0]), 50)
    np.testing.assert_array_equal(off[-1], np.zeros(2))


def test_the_dead_band_comes_off_the_estimates_length():
    observer = DisturbanceObserver(DT_S, TAU_S, 2.0, max_mps=5.0, deadband_mps=0.5)
    _fly(observer, np.array([0.3, 0.0]), 300)  # inside the band: nothing is rejected
    np.testing.assert_array_equal(observer.rejection_mps(), np.zeros(2))
    _fly(observer, np.array([0.0, 2.0]), 300)
    np.testing.assert_allclose(observer.rejection_mps(), [0.0, 1.5], atol=1e-6)


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="disturbance_gain_per_s"):
        ReferencePolicyConfig(disturbance_gain_per_s=-1.0)
    with pytest.raises(ValueError, match="disturbance_max_mps"):
        ReferencePolicyConfig(disturbance_max_mps=float("nan"))
    with pytest.raises(ValueError, match="velocity_lag_s"):
        DisturbanceObserver(DT_S, 0.0, 1.0, 1.0)


def test_the_policy_subtracts_the_estimate_from_the_mpc_command_and_nothing_else():
    """Two pilots fed the same windy observations: the wind-aware one's horizontal command
    is the other's minus its estimate (less the 0.1 m/s dead band) in the MPC's phases, and
    the same elsewhere (its MPC
    sees its own previous command without the rejection, so both solve the same QPs)."""
    import gymnasium as gym

    import uav_land_env  # noqa: F401
    from controllers import ReferencePolicy

    env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="windy")
    plain = ReferencePolicy.for_env(env, record_telemetry=True)
    aware = ReferencePolicy.for_env(env, ReferencePolicyConfig(disturbance_gain_per_s=2.0),
                                    record_telemetry=True)
    obs, _ = env.reset(seed=1003)
    compensated = 0
    for step in range(900):
        action, _ = plain.predict(obs, episode_start=np.array([step == 0]))
        other, _ = aware.predict(obs, episode_start=np.array([step == 0]))
        record = aware.history[0][-1]
        estimate, rejection = record["disturbance_mps"], record["disturbance_rejection_mps"]
        np.testing.assert_array_equal(plain.history[0][-1]["disturbance_mps"], np.zeros(2))
        if record["phase"] in ("track", "descend"):
            np.testing.assert_allclose(other[:2], action[:2] - rejection, atol=1e-5)
            size = float(np.hypot(*estimate))  # the dead band comes off its length
            np.testing.assert_allclose(float(np.hypot(*rejection)),
                                       max(0.0, size - 0.1), atol=1e-9)
            compensated += size > 0.2
        elif record["phase"] == "touchdown":
            break
        else:
            np.testing.assert_array_equal(other[:2], action[:2])
        np.testing.assert_array_equal(other[2:], action[2:])
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert compensated > 20  # the gusts were estimated and rejected
    env.close()
