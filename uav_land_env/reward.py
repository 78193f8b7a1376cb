"""The dense reward, as named terms that add up to the reward.

=====================  ==========================================================================
term                   value per step
=====================  ==========================================================================
``reward_progress``    ``progress_weight * (d_prev - d)``, d = distance from the feet to the
                       landing point (potential-based: it cannot be farmed by hovering);
                       with ``approach_cone_slope`` s > 0, plus the height the feet are
                       below ``min(s * e, approach_cone_cap_m)`` above the pad (e: the
                       horizontal error), so that approaching means coming in from above
``reward_tracking``    ``tracking_weight * max(0, 1 - e / e_max) * min(1, max(0, w) / w_ref)``
                       while the tag is in view: e = horizontal error to the landing point,
                       e_max = max(0.2, 0.4 h) the reference funnel's allowed error at height
                       h above the pad, w = descent rate relative to the pad (m/s, down
                       positive), w_ref = ``tracking_descent_rate_mps``. It pays for
                       descending inside the funnel, never for hovering: a per-step reward
                       for merely staying over the pad made PPO hover until the time limit
                       (0 landings in 2 M steps)
``reward_smoothness``  ``-smoothness_weight * |(a - a_prev) / a_max|^2``
``reward_time``        ``-time_penalty``
``reward_success``     on ``landed``: ``success_bonus + accuracy_bonus * exp(-err / scale)``
``reward_crash``       ``-crash_penalty`` on ``crashed``, ``out_of_bounds``,
                       ``battery_depleted``; ``-off_pad_penalty`` on ``landed_off_pad``;
                       ``-abort_penalty`` on ``aborted``
=====================  ==========================================================================

``aborted`` (returned to launch and landed at home) earns no success bonus and no crash
penalty: it is the right end when a fault (a low battery) rules the landing out. Its small
``abort_penalty`` (5, against 10 off the pad or for a crash) keeps it from being a free
way out of an episode where a landing was possible; flying home also loses the progress
term's approach, so an abort never pays more than trying.
"""

from __future__ import annotations

import math

import numpy as np

REWARD_TERMS = ("progress", "tracking", "smoothness", "time", "success", "crash")
FAILURE_OUTCOMES = ("crashed", "out_of_bounds", "battery_depleted")


def reward_terms(
    config,  # RewardConfig
    previous_distance_m: float,
    distance_m: float,
    horizontal_error_m: float,
    height_above_pad_m: float,
    tag_visible: bool,
    descent_rate_mps: float,
    action_change_normalised: np.ndarray,
    outcome: str | None,
    touchdown_error_m: float | None,
) -> dict[str, float]:
    """Every term of the reward for one step, keyed ``reward_<term>``."""
    allowed_error = max(0.2, 0.4 * max(height_above_pad_m, 0.0))
    tracking = 0.0
    if tag_visible:
        closeness = max(0.0, 1.0 - horizontal_error_m / allowed_error)
        descending = min(1.0, max(0.0, descent_rate_mps) / config.tracking_descent_rate_mps)
        tracking = closeness * descending
    success = 0.0
    if outcome == "landed" and touchdown_error_m is not None:
        success = config.success_bonus + config.accuracy_bonus * math.exp(
            -touchdown_error_m / config.accuracy_scale_m
        )
    crash = 0.0
    if outcome in FAILURE_OUTCOMES:
        crash = -config.crash_penalty
    elif outcome == "landed_off_pad":
        crash = -config.off_pad_penalty
    elif outcome == "aborted":
        crash = -config.abort_penalty
    return {
        "reward_progress": config.progress_weight * (previous_distance_m - distance_m),
        "reward_tracking": config.tracking_weight * tracking,
        "reward_smoothness": -config.smoothness_weight
        * float(np.dot(action_change_normalised, action_change_normalised)),
        "reward_time": -config.time_penalty,
        "reward_success": success,
        "reward_crash": crash,
    }
