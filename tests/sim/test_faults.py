"""Scheduled faults: each starts and ends when scheduled and does what it says; the
schedule's seeded randomness; configuration errors; and the ``aborted`` outcome."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from uav_land_env.config import load_config
from uav_land_env.env import MovingPadLandingEnv
from uav_land_env.sim.autopilot import FlightMode
from uav_land_env.sim.faults import FaultSchedule, FaultsConfig, FaultTiming

DT_S = 0.05
AIRBORNE_OVER_PAD = {
    "task.start": "airborne",
    "task.airborne_offset_m": 0.0,
    "task.airborne_height_m": [2.5, 2.5],
    "sensors.drone_odometry.position_drift_m": 0.0,
}


def window(start_s: float, duration_s: float) -> list[dict[str, float]]:
    return [{"start_s": start_s, "duration_s": duration_s}]


def in_window(time_s: float, start_s: float, end_s: float) -> bool:
    return start_s - 1e-6 <= time_s < end_s - 1e-6


def make_env(faults: dict[str, Any], scenario: str = "seed_straight", **kwargs: Any
             ) -> MovingPadLandingEnv:
    overrides = {**kwargs.pop("overrides", {}), **{f"faults.{k}": v for k, v in faults.items()}}
    return MovingPadLandingEnv(scenario, overrides=overrides, **kwargs)


def hold_over_pad(env: MovingPadLandingEnv, _obs: dict, vz_mps: float = 0.0) -> np.ndarray:
    """Follow the pad with truth (a test may look at the simulator; a policy may not)."""
    sim = env.unwrapped._sim
    pad, _ = sim.pad_pose()
    x, y, _ = sim.drone_position_m
    vx, vy = sim.rover.velocity_mps
    return np.array([vx + 1.5 * (pad[0] - x), vy + 1.5 * (pad[1] - y), vz_mps, 0.0], np.float32)


def run(env: MovingPadLandingEnv, steps: int, act: Callable[..., np.ndarray] | None = None,
        seed: int = 0) -> list[tuple[dict, dict]]:
    """(obs, info) of the reset and of every step (copies)."""
    obs, info = env.reset(seed=seed)
    records = [({k: np.array(v) for k, v in obs.items()}, info)]
    for _ in range(steps):
        action = np.zeros(4, np.float32) if act is None else act(env, obs)
        obs, _, terminated, truncated, info = env.step(action)
        records.append(({k: np.array(v) for k, v in obs.items()}, info))
        if terminated or truncated:
            break
    return records


def fault_times(records: list[tuple[dict, dict]], name: str) -> list[float]:
    return [info["time_s"] for _, info in records if name in info["faults"]]


def assert_active_exactly(records: list[tuple[dict, dict]], name: str, start_s: float,
                          end_s: float) -> None:
    for _, info in records:
        assert (name in info["faults"]) == in_window(info["time_s"], start_s, end_s), (
            info["time_s"], info["faults"])


# -- defaults -----------------------------------------------------------------------------
def test_no_fault_is_configured_by_default_and_none_is_reported():
    assert not FaultsConfig().enabled
    env = MovingPadLandingEnv("seed_straight")
    records = run(env, 5)
    assert env._faults is None
    assert all(info["faults"] == () for _, info in records)
    env.close()


# -- navigation sensors -------------------------------------------------------------------
def test_gps_dropout_stops_new_fixes_and_the_age_grows():
    env = make_env({"gps_dropout.windows": window(1.0, 2.0)})
    records = run(env, 80)
    assert_active_exactly(records, "gps_dropout", 1.0, 3.0)
    during = [(obs, info) for obs, info in records if in_window(info["time_s"], 1.0, 3.0)]
    assert len(during) == 40
    assert all(obs["rover_gps_new"][0] == 0.0 for obs, _ in during)
    ages = [float(obs["rover_gps_age_s"][0]) for obs, _ in during]
    assert np.all(np.diff(ages) > 0.0) and ages[-1] > 1.9
    after = [obs for obs, info in records if in_window(info["time_s"], 3.0, 3.15)]
    assert any(obs["rover_gps_new"][0] == 1.0 for obs in after)  # 10 Hz fixes again
    env.close()


def test_gps_bias_jump_adds_a_constant_offset_to_the_fix():
    base = MovingPadLandingEnv("seed_straight")
    jumped = make_env({"gps_bias_jump.windows": window(1.0, 1.0),
                       "gps_bias_jump.magnitude_m": 4.0})
    base_records, jumped_records = run(base, 60), run(jumped, 60)
    offsets = []
    for (obs_b, info_b), (obs_j, info_j) in zip(base_records, jumped_records, strict=True):
        assert info_j["time_s"] == info_b["time_s"]
        if obs_j["rover_gps_new"][0] != 1.0:
            continue
        offset = obs_j["rover_gps_position_m"] - obs_b["rover_gps_position_m"]
        if in_window(info_j["time_s"], 1.0, 2.0):
            offsets.append(offset)
        else:
            # Outside the window the fixes are the same: the fault draws nothing of theirs.
            np.testing.assert_array_equal(offset, 0.0)
    assert len(offsets) == 10
    np.testing.assert_allclose(np.linalg.norm(offsets, axis=1), 4.0, atol=1e-4)
    np.testing.assert_allclose(offsets, [offsets[0]] * 10, atol=1e-4)  # constant
    assert_active_exactly(jumped_records, "gps_bias_jump", 1.0, 2.0)
    base.close()
    jumped.close()


def test_wheel_odometry_dropout_stops_odometry_only():
    env = make_env({"wheel_odometry_dropout.windows": window(0.5, 1.0)})
    records = run(env, 40)
    assert_active_exactly(records, "wheel_odometry_dropout", 0.5, 1.5)
    during = [obs for obs, info in records if in_window(info["time_s"], 0.5, 1.5)]
    assert all(obs["rover_odom_new"][0] == 0.0 for obs in during)
    assert np.all(np.diff([float(obs["rover_odom_age_s"][0]) for obs in during]) > 0.0)
    assert sum(obs["rover_gps_new"][0] for obs in during) == 10  # GPS untouched
    assert records[-1][0]["rover_odom_new"][0] == 1.0
    env.close()


# -- camera and tags ----------------------------------------------------------------------
@pytest.mark.parametrize(("tag_source", "kind"),
                         [("geometric", "cover"), ("render", "cover"), ("render", "glare")])
def test_tag_occlusion_hides_the_tag_for_its_window(tag_source, kind):
    env = make_env({"tag_occlusion.windows": window(1.0, 1.0), "tag_occlusion.kind": kind},
                   tag_source=tag_source, overrides=AIRBORNE_OVER_PAD)
    records = run(env, 50, hold_over_pad)
    assert_active_exactly(records, "tag_occlusion", 1.0, 2.0)
    before = [obs for obs, info in records if in_window(info["time_s"], 0.5, 1.0)]
    assert all(obs["tag_visible"][0] == 1.0 for obs in before)
    during = [(obs, info) for obs, info in records if in_window(info["time_s"], 1.0, 2.0)]
    assert all(obs["tag_visible"][0] == 0.0 for obs, _ in during)
    for obs, info in during:  # the age counts from the last detection, just before
        assert obs["tag_age_s"][0] == pytest.approx(info["time_s"] - 0.95, abs=1e-3)
    assert records[-1][0]["tag_visible"][0] == 1.0
    env.close()


def test_camera_frame_drop_repeats_the_last_frame_and_no_tag_is_detected():
    env = make_env({"camera_frame_drop.windows": window(1.0, 0.5)}, obs_mode="rgb",
                   overrides=AIRBORNE_OVER_PAD)
    records = run(env, 40, hold_over_pad)
    assert_active_exactly(records, "camera_frame_drop", 1.0, 1.5)
    last_delivered = next(obs for obs, info in records if in_window(info["time_s"], 0.95, 1.0))
    during = [obs for obs, info in records if in_window(info["time_s"], 1.0, 1.5)]
    assert len(during) == 10
    for obs in during:
        np.testing.assert_array_equal(obs["camera_image"], last_delivered["camera_image"])
        assert obs["tag_visible"][0] == 0.0
    assert np.all(np.diff([float(obs["tag_age_s"][0]) for obs in during]) > 0.0)
    after = records[-1][0]
    assert after["tag_visible"][0] == 1.0
    assert not np.array_equal(after["camera_image"], last_delivered["camera_image"])
    env.close()


@pytest.mark.parametrize("away_m", [0.0, 3.0])
def test_height_trigger_starts_once_when_descending_over_the_pad(away_m):
    env = make_env({"tag_occlusion.below_height_m": 1.5, "tag_occlusion.duration_s": [2.0, 2.0]},
                   obs_mode="state", overrides=AIRBORNE_OVER_PAD)
    leg_m = env.config.airframe.leg_length_m

    def descend_to_one_metre(env, obs):
        height = float(obs["drone_position_m"][2] - leg_m - obs["rover_position_m"][2])
        error = obs["relative_position_m"][:2] + (away_m, 0.0)
        velocity = obs["rover_velocity_mps"][:2] + 1.5 * error
        return np.array([*velocity, -0.4 if height > 1.0 else 0.0, 0.0], np.float32)

    records = run(env, 200, descend_to_one_metre)
    times = fault_times(records, "tag_occlusion")
    if away_m:
        assert times == []  # never over the pad
        env.close()
        return
    heights = [float(obs["drone_position_m"][2] - leg_m - obs["rover_position_m"][2])
               for obs, _ in records]
    first = next(i for i, (_, info) in enumerate(records) if info["faults"])
    assert heights[first] < 1.5 <= heights[first - 1]  # the first step below 1.5 m
    assert len(times) == 40  # 2 s, once
    assert times[-1] == pytest.approx(times[0] + 2.0 - DT_S, abs=1e-6)
    env.close()


# -- offboard link ------------------------------------------------------------------------
def test_link_loss_ignores_setpoints_autopilot_holds_then_offboard_again():
    env = make_env({"offboard_link_loss.windows": window(1.0, 2.5)}, obs_mode="state",
                   overrides=AIRBORNE_OVER_PAD)
    entry_s = env.config.autopilot.offboard_entry_s
    timeout_s = env.config.autopilot.offboard_loss_timeout_s
    forward = np.array([1.0, 0.0, 0.0, 0.0], np.float32)
    obs, info = env.reset(seed=0)
    modes, speeds = {}, {}
    for _ in range(140):
        obs, _, terminated, _, info = env.step(forward)
        assert not terminated
        t = round(info["time_s"], 2)
        modes[t], speeds[t] = info["mode"], float(obs["drone_velocity_mps"][0])
        assert ("offboard_link_loss" in info["faults"]) == in_window(t, 1.0, 3.5)
        assert obs["autopilot_mode"][FlightMode[info["mode"]]] == 1.0  # visible to a policy
    # The last setpoint is flown until the loss timeout, then the failsafe holds position.
    assert {modes[t] for t in modes if t <= 1.0 + timeout_s} == {"OFFBOARD"}
    hold = [t for t in modes if modes[t] == "HOLD"]
    assert min(hold) == pytest.approx(1.0 + timeout_s + DT_S, abs=1e-6)
    # Setpoints stream again from 3.5 s: OFFBOARD after the entry time.
    assert max(hold) == pytest.approx(3.5 + entry_s, abs=1e-6)
    assert abs(speeds[3.5]) < 0.3  # held in place while commanded 1 m/s
    assert speeds[7.0] == pytest.approx(1.0, abs=0.1)
    env.close()


# -- battery ------------------------------------------------------------------------------
def test_low_battery_sets_the_starting_charge():
    env = make_env({"low_battery.initial_soc": [0.2, 0.3]})
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        assert 0.2 <= obs["battery_soc"][0] <= 0.3
        assert info["faults"] == ("low_battery",)
    env.close()


def test_fast_drain_multiplies_the_drain_for_its_window():
    base = MovingPadLandingEnv("seed_straight", overrides=AIRBORNE_OVER_PAD)
    fast = make_env({"fast_drain.windows": window(0.0, 2.0), "fast_drain.drain_multiplier": 4.0},
                    overrides=AIRBORNE_OVER_PAD)
    socs = {}
    for name, env in (("base", base), ("fast", fast)):
        records = run(env, 80)
        socs[name] = {round(info["time_s"], 2): float(obs["battery_soc"][0])
                      for obs, info in records}
    drained = {name: 1.0 - soc[1.0] for name, soc in socs.items()}
    assert drained["fast"] == pytest.approx(4.0 * drained["base"], rel=1e-3)
    later = {name: soc[3.0] - soc[4.0] for name, soc in socs.items()}
    assert later["fast"] == pytest.approx(later["base"], rel=1e-3)
    base.close()
    fast.close()


# -- rover --------------------------------------------------------------------------------
def test_rover_stop_brakes_to_a_standstill_for_its_window():
    env = make_env({"rover_stop.windows": window(3.0, 2.0)}, scenario="straight_fast",
                   obs_mode="state")
    records = run(env, 140)
    assert_active_exactly(records, "rover_stop", 3.0, 5.0)
    speed = {round(info["time_s"], 2): float(np.linalg.norm(obs["rover_velocity_mps"]))
             for obs, info in records}
    assert speed[3.0] == pytest.approx(env.config.rover.speed_mps, abs=0.05)
    assert all(speed[t] < 0.01 for t in speed if in_window(t, 3.5, 5.0))
    assert speed[7.0] == pytest.approx(env.config.rover.speed_mps, abs=0.05)  # drives on
    env.close()


def test_rover_turn_changes_the_heading_then_drives_the_turned_path():
    env = make_env({"rover_turn.windows": window(3.0, 1.0), "rover_turn.direction": "left",
                    "rover_turn.heading_change_rad": 0.8}, scenario="straight_fast",
                   obs_mode="state")
    records = run(env, 140)
    assert_active_exactly(records, "rover_turn", 3.0, 4.0)
    yaw = {round(info["time_s"], 2): float(obs["rover_yaw_rad"][0]) for obs, info in records}
    rate = {round(info["time_s"], 2): float(obs["rover_yaw_rate_radps"][0])
            for obs, info in records}
    assert yaw[4.05] - yaw[3.0] == pytest.approx(0.8, abs=1e-3)
    assert rate[3.5] == pytest.approx(0.8, abs=1e-6)
    assert yaw[7.0] == pytest.approx(yaw[4.05], abs=1e-9)  # a straight line again
    positions = np.array([obs["rover_position_m"][:2] for obs, _ in records])
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    assert steps.max() < env.config.rover.speed_mps * DT_S + 1e-3  # no jump
    env.close()


# -- the schedule's randomness --------------------------------------------------------------
def _events(env: MovingPadLandingEnv, seed: int | None) -> list[tuple[str, float, float]]:
    env.reset(seed=seed)
    return [(e.name, e.start_s, e.end_s) for e in env._faults.schedule.events]


def test_random_faults_are_seeded_and_draw_nothing_from_the_env():
    faults = {"gps_dropout.rate_per_min": 6.0, "gps_dropout.duration_s": [1.0, 3.0],
              "rover_stop.rate_per_min": 2.0}
    env = make_env(faults)
    first = _events(env, 7)
    assert len(first) > 5
    assert _events(env, 7) == first
    assert _events(env, 8) != first
    assert _events(env, None) != first  # the next episode of seed 7's stream
    again = make_env(faults)
    assert _events(again, 7) == first
    # The env's own draws (rover start, sensor noise) are those of a fault-free env.
    plain = MovingPadLandingEnv("seed_straight")
    obs_plain, _ = plain.reset(seed=7)
    obs_faulty, _ = again.reset(seed=7)
    for key in obs_plain:
        np.testing.assert_array_equal(obs_plain[key], obs_faulty[key])
    for environment in (env, again, plain):
        environment.close()


def test_random_events_fall_in_the_time_range_with_drawn_durations():
    config = FaultsConfig(gps_dropout=FaultTiming(rate_per_min=30.0, duration_s=(1.0, 2.0),
                                                  time_range_s=(10.0, 40.0)))
    schedule = FaultSchedule(config, np.random.SeedSequence(3), episode_duration_s=120.0)
    events = schedule.events
    assert 5 < len(events) < 30  # 15 expected
    assert all(10.0 <= e.start_s <= 40.0 and 1.0 <= e.end_s - e.start_s <= 2.0 for e in events)
    assert schedule.active(events[0].start_s) == {"gps_dropout"}
    assert schedule.active(5.0) == frozenset()


# -- configuration ----------------------------------------------------------------------------
@pytest.mark.parametrize(("key", "value", "field"), [
    ("faults.gps_dropout.windows", [{"start_s": -1.0, "duration_s": 2.0}],
     "faults.gps_dropout.windows[0].start_s"),
    ("faults.gps_dropout.windows", [{"start_s": 1.0, "duration_s": 0.0}],
     "faults.gps_dropout.windows[0].duration_s"),
    ("faults.camera_frame_drop.rate_per_min", -1.0, "faults.camera_frame_drop.rate_per_min"),
    ("faults.tag_occlusion.duration_s", [3.0, 1.0], "faults.tag_occlusion.duration_s"),
    ("faults.tag_occlusion.kind", "fog", "faults.tag_occlusion.kind"),
    ("faults.offboard_link_loss.below_height_m", 0.0, "faults.offboard_link_loss.below_height_m"),
    ("faults.rover_stop.time_range_s", [20.0, 10.0], "faults.rover_stop.time_range_s"),
    ("faults.gps_bias_jump.magnitude_m", -3.0, "faults.gps_bias_jump.magnitude_m"),
    ("faults.low_battery.initial_soc", [0.5, 1.5], "faults.low_battery.initial_soc[1]"),
    ("faults.trigger_radius_m", 0.0, "faults.trigger_radius_m"),
    ("task.home_radius_m", -1.0, "task.home_radius_m"),
    ("reward.abort_penalty", -1.0, "reward.abort_penalty"),
])
def test_bad_fault_configuration_names_the_field(key, value, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        load_config("seed_straight", {key: value})


def test_unknown_fault_is_rejected_with_the_valid_names():
    with pytest.raises(ValueError, match="gps_dropout"):
        load_config("seed_straight", {"faults.gps_drop.windows": []})


# -- the aborted outcome ----------------------------------------------------------------------
def fly_to_and_land(target_xy_m: tuple[float, float]) -> Callable[..., np.ndarray]:
    def act(env, obs):
        error = np.asarray(target_xy_m) - obs["drone_position_m"][:2]
        velocity = np.clip(1.0 * error, -2.0, 2.0)
        vz = -0.5 if np.linalg.norm(error) < 0.2 else 0.0
        return np.array([*velocity, vz, 0.0], np.float32)
    return act


@pytest.mark.parametrize(("target_xy_m", "home_radius_m", "outcome"), [
    ((0.3, -0.2), 2.0, "aborted"),
    ((-3.0, -3.0), 2.0, "landed_off_pad"),
    ((-3.0, -3.0), 5.0, "aborted"),
])
def test_landing_at_home_after_flying_is_aborted(target_xy_m, home_radius_m, outcome):
    env = MovingPadLandingEnv("seed_straight", obs_mode="state", overrides={
        **AIRBORNE_OVER_PAD, "rover.start_position_m": [4.0, 0.0],
        "rover.start_position_jitter_m": 0.0, "task.home_radius_m": home_radius_m,
    })
    records = run(env, 600, fly_to_and_land(target_xy_m))
    info = records[-1][1]
    assert info["outcome"] == outcome
    assert not info["is_success"] and "touchdown_error_m" not in info
    assert info["reward_success"] == 0.0
    penalty = (env.config.reward.abort_penalty if outcome == "aborted"
               else env.config.reward.off_pad_penalty)
    assert info["reward_crash"] == -penalty
    env.close()


def test_sitting_at_home_without_flying_never_ends_the_episode():
    env = MovingPadLandingEnv("seed_straight")
    records = run(env, 60)
    assert all("outcome" not in info for _, info in records)
    env.close()
