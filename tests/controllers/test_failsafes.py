"""The reference policy through the fault scenarios (``slow``: full episodes).

Each test flies one seeded episode of a ``configs/scenarios`` fault scenario with the
reference policy (sensor observations only) and checks both the end and how it got there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from controllers.reference_policy import ReferencePolicy
from uav_land_env.env import MovingPadLandingEnv

pytestmark = pytest.mark.slow


def fly(scenario: str, seed: int = 0, overrides: dict[str, Any] | None = None,
        max_steps: int = 2400) -> tuple[MovingPadLandingEnv, list[dict[str, Any]]]:
    """One episode; per step the info, the policy phase, truth heights and the action."""
    env = MovingPadLandingEnv(scenario, overrides=overrides)
    policy = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=seed)
    leg_m = env.config.airframe.leg_length_m
    log = []
    for step in range(max_steps):
        action, _ = policy.predict(obs, episode_start=step == 0)
        obs, _, terminated, truncated, info = env.step(action)
        sim = env._sim
        pad, _ = sim.pad_pose()
        log.append({**info, "phase": policy.pilots[0].telemetry["phase"],
                    "height_m": sim.drone_position_m[2] - leg_m - float(pad[2]),
                    "position_m": tuple(sim.drone_position_m), "action": action.copy(),
                    "tag_visible_obs": bool(obs["tag_visible"][0] > 0.5)})
        if terminated or truncated:
            break
    return env, log


def test_tag_covered_during_the_descent_stops_it_then_reacquires_and_lands():
    env, log = fly("tag_occlusion")
    covered = [row for row in log if "tag_occlusion" in row["faults"]]
    assert len(covered) == 60  # 3 s, triggered once
    assert covered[0]["phase"] == "descend" and covered[0]["height_m"] < 1.5
    # The descent goes on only while the last detection is recent (the mission's 0.5 s
    # vision timeout); then it climbs to re-acquire, and searches once the track is lost.
    vision_timeout_steps = round(0.5 / 0.05) + 1
    assert all(row["action"][2] >= 0.0 for row in covered[vision_timeout_steps:])
    assert min(row["height_m"] for row in covered) > covered[0]["height_m"] - 0.2
    assert covered[-1]["height_m"] > covered[0]["height_m"]
    assert not any(row["tag_visible_obs"] for row in covered)
    after = log[log.index(covered[-1]) + 1:]
    assert any(row["tag_visible_obs"] for row in after)
    assert log[-1]["outcome"] == "landed" and log[-1]["touchdown_error_m"] < 0.05
    env.close()


def test_gps_out_for_ten_seconds_during_the_chase_still_lands():
    # The scenario's random bias jumps off: this test is about the dropout.
    env, log = fly("gps_degraded", overrides={"faults.gps_bias_jump.rate_per_min": 0.0})
    dropout = [row for row in log if "gps_dropout" in row["faults"]]
    assert len(dropout) == 200
    # For more than 5 s of the dropout there was neither a GPS fix nor the tag: the chase
    # and the track were flown on the dead-reckoned rover (odometry and IMU), with no
    # abort.
    blind = [row for row in dropout if not row["tag_visible_obs"]]
    assert len(blind) > 100
    assert {row["phase"] for row in blind} <= {"chase", "track", "descend"}
    assert "chase" in {row["phase"] for row in blind}
    assert log[-1]["outcome"] == "landed" and log[-1]["touchdown_error_m"] < 0.05
    env.close()


def test_low_battery_aborts_returns_home_and_lands_there():
    env, log = fly("low_battery")
    phases = [row["phase"] for row in log]
    assert "abort" in phases and phases[-1] == "abort"
    assert max(row["position_m"][2] for row in log) > 3.0  # it had flown toward the rover
    end = log[-1]
    assert end["outcome"] == "aborted" and not end["is_success"]
    x, y, _ = end["position_m"]
    assert math.hypot(x, y) < 1.0
    # The mission's guard, not the autopilot's failsafe, brought it home.
    assert {row["mode"] for row in log} <= {"DISARMED", "OFFBOARD"}
    assert env._sim.battery.soc > env.config.autopilot.battery_rtl_soc
    env.close()


def test_link_loss_holds_and_the_policy_resumes_when_the_link_returns():
    env, log = fly("link_loss")
    modes = [row["mode"] for row in log]
    losses = [i for i, row in enumerate(log) if "offboard_link_loss" in row["faults"]]
    assert len(losses) == 100  # twice 2.5 s
    # Two HOLD spells (one per loss), each followed by OFFBOARD again.
    starts = [i for i in range(1, len(modes)) if modes[i] == "HOLD" and modes[i - 1] != "HOLD"]
    ends = [i for i in range(1, len(modes)) if modes[i] == "OFFBOARD" and modes[i - 1] == "HOLD"]
    assert len(starts) == 2 and len(ends) == 2
    assert log[starts[1]]["height_m"] < 2.0  # the second one came during the descent
    assert log[-1]["outcome"] == "landed" and log[-1]["touchdown_error_m"] < 0.05
    assert np.all(np.isfinite([row["action"] for row in log]))
    env.close()


# Episodes that once crashed, each for its own reason; none may crash again.
@pytest.mark.parametrize("scenario, seed", [
    # A gust peaked just as the touchdown committed: the drone slid back across the roof
    # and, never called off, over its edge (1.45 m/s into the ground).
    ("windy", 5009),
    # A committed touchdown slid across the roof in a gust; the touchdown went on blind
    # past the roof's edge.
    ("figure8_windy", 27),
    # Pressed onto the pad in a gust, the drone slid off it.
    ("figure8_windy", 55),
    # A 30 deg lean on a fast circle: the lowest foot touched while the MPC still
    # corrected, and the drone tipped over that foot.
    ("circle_fast", 16),
    # Leaning 30 deg into the wind, the descent overshot the gate height and a foot caught.
    ("figure8_windy", 20),
    # A nearly level drone on a braking rover (fresh seeds of the randomized scenario):
    # the press waited for the body's height, a centimetre behind the lowest foot's, the
    # rover braked first and the drone slid off; much later, the rover drove off from a
    # stop under a committed touchdown and the drone touched the roof with its body.
    ("randomized", 10011),
    # On the pad at 3.4 m/s, leaning 0.3 rad into its drag, as the rover braked: the feet
    # stopped with the pad, the setpoint (the lagging pad-velocity estimate) kept the
    # autopilot accelerating, and the drone tipped over its front feet.
    ("randomized", 10260),
])
def test_once_crashed_episodes_do_not_crash(scenario: str, seed: int):
    env, log = fly(scenario, seed)
    assert log[-1].get("outcome") != "crashed"
    assert log[-1].get("outcome") in ("landed", None)  # landed, or still trying
    env.close()
