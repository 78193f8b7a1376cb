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
