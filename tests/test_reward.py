"""The dense reward's terms: what pays and what does not."""

from __future__ import annotations

import numpy as np
import pytest

from uav_land_env.config import RewardConfig
from uav_land_env.reward import reward_terms

NO_CHANGE = np.zeros(4)


def _terms(config=None, **kwargs):
    args = dict(previous_distance_m=2.0, distance_m=2.0, horizontal_error_m=0.0,
                height_above_pad_m=2.0, tag_visible=True, descent_rate_mps=0.0,
                action_change_normalised=NO_CHANGE, outcome=None, touchdown_error_m=None)
    args.update(kwargs)
    return reward_terms(config or RewardConfig(), **args)


def test_hovering_over_the_pad_earns_no_tracking_reward():
    assert _terms(descent_rate_mps=0.0)["reward_tracking"] == 0.0
    assert _terms(descent_rate_mps=-0.5)["reward_tracking"] == 0.0  # climbing


def test_descending_inside_the_funnel_earns_tracking_reward():
    config = RewardConfig()
    full = _terms(descent_rate_mps=config.tracking_descent_rate_mps)["reward_tracking"]
    half = _terms(descent_rate_mps=config.tracking_descent_rate_mps / 2)["reward_tracking"]
    assert full == pytest.approx(config.tracking_weight)
    assert half == pytest.approx(config.tracking_weight / 2)
    # Faster than the reference rate earns no more (the crash penalty bounds the speed).
    assert _terms(descent_rate_mps=5.0)["reward_tracking"] == pytest.approx(full)


def test_tracking_reward_needs_the_tag_and_the_funnel():
    assert _terms(descent_rate_mps=0.5, tag_visible=False)["reward_tracking"] == 0.0
    # Allowed error at 2 m is 0.8 m: at 0.4 m half the closeness, beyond 0.8 m nothing.
    assert _terms(descent_rate_mps=0.5, horizontal_error_m=0.4)["reward_tracking"] == (
        pytest.approx(0.5 * RewardConfig().tracking_weight))
    assert _terms(descent_rate_mps=0.5, horizontal_error_m=1.0)["reward_tracking"] == 0.0


def test_progress_is_potential_based_and_outcomes_pay_once():
    config = RewardConfig()
    weight = config.progress_weight
    assert _terms(previous_distance_m=2.0, distance_m=1.5)["reward_progress"] == 0.5 * weight
    assert _terms(previous_distance_m=1.5, distance_m=2.0)["reward_progress"] == -0.5 * weight
    landed = _terms(outcome="landed", touchdown_error_m=0.0)["reward_success"]
    assert landed == pytest.approx(config.success_bonus + config.accuracy_bonus)
    assert _terms(outcome="crashed")["reward_crash"] == -config.crash_penalty
    assert _terms(outcome="landed_off_pad")["reward_crash"] == -config.off_pad_penalty
    assert _terms(outcome="aborted")["reward_crash"] == -config.abort_penalty
    assert _terms(outcome="aborted")["reward_success"] == 0.0


def test_a_touchdown_attempt_pays_more_than_hovering_to_the_time_limit():
    # The defaults' purpose: descending 2 m inside the funnel and crashing at the end must
    # beat hovering for a 30 s (600-step) episode, else PPO learns never to touch down.
    config = RewardConfig()
    hover = 600 * _terms(config, descent_rate_mps=0.0)["reward_time"]
    steps = round(2.0 / config.tracking_descent_rate_mps * 20)
    descend = sum(_terms(config, previous_distance_m=2.0, distance_m=2.0 - 2.0 / steps,
                         descent_rate_mps=config.tracking_descent_rate_mps)[k]
                  for k in ("reward_progress", "reward_tracking", "reward_time")) * steps
    assert descend - config.crash_penalty > hover
    assert config.abort_penalty < min(config.crash_penalty, config.off_pad_penalty)


def _distance_with(overrides, drone_xyz):
    import gymnasium as gym

    import uav_land_env  # noqa: F401

    env = gym.make("MovingPadLanding-v0", scenario="airborne_random", obs_mode="state",
                   overrides={"rover.speed_mps": 0.0, "rover.start_position_jitter_m": 0.0,
                              **overrides})
    env.reset(seed=0)
    inner = env.unwrapped
    sim = inner._sim
    pad, _ = sim.pad_pose()
    leg = inner.config.airframe.leg_length_m
    sim.reset_drone((pad[0] + drone_xyz[0], pad[1] + drone_xyz[1], pad[2] + leg + drone_xyz[2]),
                    0.0, (0.0, 0.0, 0.0), airborne=True)
    distance = inner._distance_to_landing_point()
    env.close()
    return distance


def test_approach_cone_adds_the_height_missing_below_it():
    # Feet 3 m east of the pad and 0.5 m above it: plain distance hypot(3, 0.5).
    plain = _distance_with({}, (3.0, 0.0, 0.5))
    assert plain == pytest.approx(np.hypot(3.0, 0.5), abs=1e-6)
    # A slope-1 cone capped at 2 m wants 2 m there: 1.5 m missing.
    cone = {"reward.approach_cone_slope": 1.0, "reward.approach_cone_cap_m": 2.0}
    assert _distance_with(cone, (3.0, 0.0, 0.5)) == pytest.approx(plain + 1.5, abs=1e-6)
    # Above the cone, or over the pad's centre, nothing is added.
    assert _distance_with(cone, (1.0, 0.0, 1.5)) == pytest.approx(np.hypot(1.0, 1.5), abs=1e-6)
    assert _distance_with(cone, (0.0, 0.0, 0.5)) == pytest.approx(0.5, abs=1e-6)


def test_approach_cone_settings_are_validated():
    with pytest.raises(ValueError, match="approach_cone_slope"):
        RewardConfig(approach_cone_slope=-1.0)
