"""The learner observation: frame invariance in closed form, memory, batching, errors."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import uav_land_env  # noqa: F401
from controllers import ReferencePolicy
from uav_land_env.wrappers import (
    BATTERY_GUARD_SOC,
    BatchedLearnerFeatures,
    LearnerFeatures,
    LearnerObservation,
    battery_reserve,
    gear_near,
    heading_action_to_world,
    home_near,
    learner_extras_of,
    learner_obs_mode_of,
    learner_observation_space,
    pad_near,
)

THETA_RAD = 1.1  # the whole scene turned about home by this ...
SHIFT_M = np.array([3.0, -7.0])  # ... and moved (home with it) by this


def _stream(obs_mode: str, steps: int = 2400, commands: list | None = None
            ) -> tuple[list[dict], float]:
    """Raw observations of the reference policy's flight: take-off, chase, tag in view
    (and its ENU commands, appended to ``commands``)."""
    env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="seed_straight")
    policy = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=3)
    stream = []
    for step in range(steps):
        raw = obs if obs_mode == "sensors" else env.unwrapped.privileged_observation()
        stream.append({k: np.array(v, dtype=np.float64) for k, v in raw.items()})
        action, _ = policy.predict(obs, episode_start=step == 0)
        if commands is not None:
            commands.append(np.array(action, dtype=np.float64))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    dt = env.unwrapped.config.sim.control_dt_s
    env.close()
    return stream, dt


def _turn(xy: np.ndarray) -> np.ndarray:
    c, s = math.cos(THETA_RAD), math.sin(THETA_RAD)
    return np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])


def _moved_scene(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The same observation of the scene turned by THETA_RAD and moved by SHIFT_M."""
    out = {k: v.copy() for k, v in obs.items()}
    for key in ("drone_position_m", "rover_position_m"):  # positions in the world frame
        if key in out:
            out[key][:2] = _turn(out[key][:2]) + SHIFT_M
    if "rover_gps_position_m" in out and obs["rover_gps_age_s"][0] < 60:
        out["rover_gps_position_m"] = _turn(out["rover_gps_position_m"]) + SHIFT_M
    for key in ("drone_velocity_mps", "rover_velocity_mps", "relative_position_m",
                "relative_velocity_mps", "tag_position_m"):  # world-frame differences
        if key in out:
            out[key][:2] = _turn(out[key][:2])
    turned = Rotation.from_euler("z", THETA_RAD) * Rotation.from_quat(obs["drone_quaternion_xyzw"])
    out["drone_quaternion_xyzw"] = turned.as_quat()
    for key in ("tag_yaw_rad", "rover_yaw_rad"):
        if key in out and (key != "tag_yaw_rad" or obs["tag_visible"][0] > 0.5):
            out[key] = np.array([(obs[key][0] + THETA_RAD + math.pi) % (2 * math.pi) - math.pi])
    return out


@pytest.mark.parametrize("obs_mode", ["sensors", "state"])
def test_turning_and_moving_the_whole_scene_leaves_the_learner_observation_unchanged(obs_mode):
    commands: list[np.ndarray] = []
    stream, dt = _stream(obs_mode, commands=commands)
    assert sum(o.get("tag_visible", [1.0])[0] for o in stream) > 50  # the memory is exercised
    extras = ["battery_reserve", "last_command", "command_average", "home_near", "pad_near",
              "gear_near", "action_reference"]
    here = LearnerFeatures(obs_mode, dt, extras=extras)
    there = LearnerFeatures(obs_mode, dt, home_xy_m=tuple(SHIFT_M), extras=extras)
    largest_raw_change = 0.0
    for obs, command in zip(stream, commands, strict=True):
        moved = _moved_scene(obs)
        largest_raw_change = max(largest_raw_change, float(np.max(np.abs(
            moved["drone_position_m"] - obs["drone_position_m"]))))
        a, b = here(obs), there(moved)
        for key in a:
            np.testing.assert_allclose(a[key], b[key], atol=2e-4, err_msg=key)
        here.record_command(command)  # the same command, turned with the scene
        there.record_command([*_turn(command[:2]), command[2], command[3]])
    assert largest_raw_change > 5.0  # the raw observation did change
    assert np.max(np.abs(a["command_average"])) > 0.05  # the command memory was exercised


def test_command_features_in_closed_form():
    """last_command is the command sent, seen in the new heading; command_average follows
    a first-order filter of gain dt / tau from zero."""
    from uav_land_env.wrappers import COMMAND_AVERAGE_TAU_S

    env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="seed_straight")
    raw, _ = env.reset(seed=1)
    dt = 0.05
    features = LearnerFeatures("sensors", dt, extras=["last_command", "command_average"])
    first = features(raw)
    np.testing.assert_array_equal(first["last_command"], np.zeros(4))
    heading_action = np.array([1.0, 0.0, 0.5, 0.2])
    world = features.to_world(heading_action)
    turned = dict(raw)  # the next observation: the drone now yawed 90 deg left
    turned["drone_quaternion_xyzw"] = Rotation.from_euler("z", math.pi / 2).as_quat()
    yaw0 = features.heading_yaw_rad
    second = features(turned)
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)  # world forward seen from yaw 90 deg
    expected_xy = [c * world[0] + s * world[1], -s * world[0] + c * world[1]]
    np.testing.assert_allclose(second["last_command"], [*expected_xy, 0.5, 0.2], atol=1e-6)
    np.testing.assert_allclose(world[:2], [math.cos(yaw0), math.sin(yaw0)], atol=1e-6)
    gain = dt / COMMAND_AVERAGE_TAU_S
    np.testing.assert_allclose(second["command_average"],
                               gain * second["last_command"], atol=1e-6)
    for _ in range(200):  # a held command: the average converges to it
        features.record_command(world)
        last = features(turned)
    np.testing.assert_allclose(last["command_average"], last["last_command"], atol=1e-4)
    features.reset()  # a new episode forgets the commands
    np.testing.assert_array_equal(features(raw)["command_average"], np.zeros(4))
    env.close()


def test_a_skipped_command_is_an_error_not_a_silent_zero():
    env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="seed_straight")
    raw, _ = env.reset(seed=1)
    features = LearnerFeatures("sensors", 0.05, extras=["last_command"])
    features(raw)
    with pytest.raises(RuntimeError, match="no command was recorded.*record_command"):
        features(raw)
    with pytest.raises(ValueError, match=r"one \[vx, vy, vz, yaw_rate\] command"):
        features.record_command(np.zeros(3))
    plain = LearnerFeatures("sensors", 0.05)  # without the command extras nothing is needed
    plain(raw)
    plain(raw)
    env.close()


def test_the_wrapper_and_the_batched_features_record_the_commands_they_send():
    env = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="sensors",
                                      scenario="seed_straight"), extras=["last_command"])
    raw_env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="seed_straight")
    batched = BatchedLearnerFeatures("sensors", 0.05, n=2, extras=["last_command"])
    obs, _ = env.reset(seed=4)
    raw, _ = raw_env.reset(seed=4)
    rows = batched({k: np.stack([v, v]) for k, v in raw.items()}, episode_start=[True, True])
    np.testing.assert_allclose(rows["last_command"][0], obs["last_command"])
    for step in range(5):
        action = np.array([0.5, -0.2 * step, 1.0, 0.1], dtype=np.float32)
        obs, *_ = env.step(action)
        world = batched.to_world(np.stack([action, 0 * action]))
        raw, *_ = raw_env.step(world[0])
        rows = batched({k: np.stack([v, v]) for k, v in raw.items()})
        np.testing.assert_allclose(obs["last_command"], action, atol=0.01)  # yawed 0.005 rad
        np.testing.assert_allclose(rows["last_command"][0], obs["last_command"], atol=1e-6)
        np.testing.assert_array_equal(rows["last_command"][1], np.zeros(4))
    env.close()
    raw_env.close()


def test_heading_frame_in_closed_form():
    """A drone yawed 90 deg left sees a rover east of it on its right (-y)."""
    space = learner_observation_space("state")
    obs = {k: np.zeros(b.shape) for k, b in
           gym.make("MovingPadLanding-v0", obs_mode="state").observation_space.items()}
    obs["drone_quaternion_xyzw"] = Rotation.from_euler("z", math.pi / 2).as_quat()
    obs["drone_position_m"] = np.array([2.0, 0.0, 3.0])
    obs["relative_position_m"] = np.array([4.0, 0.0, -3.0])
    obs["rover_yaw_rad"] = np.array([math.pi / 2])
    features = LearnerFeatures("state", 0.05)(obs)
    assert space.contains(features)
    np.testing.assert_allclose(features["pad_offset_m"], [0.0, -4.0, -3.0], atol=1e-6)
    np.testing.assert_allclose(features["home_offset_m"], [0.0, 2.0, -3.0], atol=1e-6)
    np.testing.assert_allclose(features["pad_heading"], [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(features["gravity_body"], [0.0, 0.0, -1.0], atol=1e-6)


def test_tag_memory_dead_reckons_the_drones_own_motion():
    features = LearnerFeatures("sensors", 0.1)
    env = gym.make("MovingPadLanding-v0", obs_mode="sensors")
    obs = {k: np.zeros(b.shape) for k, b in env.observation_space.items()}
    env.close()
    obs["drone_quaternion_xyzw"] = np.array([0.0, 0.0, 0.0, 1.0])
    for key in ("rover_gps_age_s", "rover_odom_age_s", "rover_imu_age_s"):
        obs[key] = np.array([60.0])
    seen = {**obs, "tag_visible": np.array([1.0]), "tag_position_m": np.array([1.0, 2.0, -3.0]),
            "tag_age_s": np.array([0.0])}
    assert features(seen)["tag_memory_offset_m"].tolist() == [1.0, 2.0, -3.0]
    lost = {**obs, "tag_age_s": np.array([0.1]), "drone_velocity_mps": np.array([1.0, 0, -0.5])}
    after = [features(lost) for _ in range(3)][-1]
    # The pad was still (one detection: no velocity), the drone flew 0.3 m east, 0.15 m down.
    np.testing.assert_allclose(after["tag_memory_offset_m"], [0.7, 2.0, -2.85], atol=1e-6)
    assert after["tag_offset_m"].tolist() == [0.0, 0.0, 0.0]
    features.reset()
    assert features(lost)["tag_memory_offset_m"].tolist() == [0.0, 0.0, 0.0]


def test_wrapper_batching_and_spaces():
    env = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="sensors"))
    assert learner_obs_mode_of(env.observation_space) == "sensors"
    assert learner_obs_mode_of(env.unwrapped.observation_space) is None
    raw_env = gym.make("MovingPadLanding-v0", obs_mode="sensors")
    batched = BatchedLearnerFeatures("sensors", 0.05, n=2)
    obs, _ = env.reset(seed=1)
    raw, _ = raw_env.reset(seed=1)
    rows = batched({k: np.stack([v, v]) for k, v in raw.items()}, np.array([True, True]))
    assert env.observation_space.contains(obs)
    for key in obs:
        np.testing.assert_array_equal(rows[key][0], obs[key])
        np.testing.assert_array_equal(rows[key][1], obs[key])
    single = batched(raw, episode_start=True)
    for key in obs:
        np.testing.assert_array_equal(single[key], obs[key])
    env.close()
    raw_env.close()


def test_wrong_modes_are_refused():
    with pytest.raises(ValueError, match="obs_mode 'sensors' or 'state'.*'rgb'"):
        learner_observation_space("rgb")
    with pytest.raises(ValueError, match="control_dt_s"):
        LearnerFeatures("sensors", 0.0)


def test_actions_are_in_the_heading_frame():
    """Forward in the heading frame is the drone's nose direction in ENU."""
    from uav_land_env.wrappers import heading_action_to_world, world_action_to_heading

    forward = np.array([2.0, 0.0, 0.5, 0.1], dtype=np.float32)
    np.testing.assert_allclose(heading_action_to_world(forward, math.pi / 2),
                               [0.0, 2.0, 0.5, 0.1], atol=1e-6)
    batch = heading_action_to_world(np.stack([forward, forward]), np.array([0.0, math.pi]))
    np.testing.assert_allclose(batch, [[2.0, 0.0, 0.5, 0.1], [-2.0, 0.0, 0.5, 0.1]], atol=1e-6)
    world = np.array([0.3, -1.2, 0.0, 0.0])
    np.testing.assert_allclose(heading_action_to_world(world_action_to_heading(world, 0.7), 0.7),
                               world, atol=1e-6)


@pytest.mark.parametrize("obs_mode", ["sensors", "state"])
def test_relative_actions_add_the_action_reference_and_invert(obs_mode):
    """With action_reference a zero action flies the reference velocity; from_world is
    to_world's inverse; the batched features add each slot's own reference."""
    stream, dt = _stream(obs_mode, steps=900)
    features = LearnerFeatures(obs_mode, dt, extras=["action_reference"])
    plain = LearnerFeatures(obs_mode, dt)
    batched = BatchedLearnerFeatures(obs_mode, dt, 2, extras=["action_reference"])
    action = np.array([0.4, -0.3, 0.5, 0.1], dtype=np.float32)
    largest_reference = 0.0
    for step, obs in enumerate(stream):
        learner = features(obs)
        plain(obs)
        reference = learner["action_reference"]
        largest_reference = max(largest_reference, float(np.hypot(*reference)))
        if obs_mode == "state":  # the rover's true velocity, in the heading frame
            np.testing.assert_allclose(reference, plain(obs)["pad_velocity_mps"], atol=1e-5)
            plain.reset()
        # Heading frame: a zero action flies the reference, anything else adds to it.
        relative = features.to_world(action)
        absolute = heading_action_to_world(action + np.r_[reference, 0.0, 0.0],
                                           features.heading_yaw_rad)
        np.testing.assert_allclose(relative, absolute, atol=1e-5)
        np.testing.assert_allclose(features.from_world(relative), action, atol=1e-5)
        batched({k: np.stack([v, v]) for k, v in obs.items()}, episode_start=[step == 0] * 2)
        if step % 100 == 0:
            pair = batched.to_world(np.stack([action, np.zeros(4, np.float32)]))
            np.testing.assert_allclose(pair[0], relative, atol=1e-5)  # same stream
            np.testing.assert_allclose(pair[1], [*batched.slots[1]._reference_world, 0, 0],
                                       atol=1e-5)
    assert largest_reference > 0.4  # the rover drove (0.5 m/s): not a constant zero
    if obs_mode == "sensors":  # the tag's velocity, in the world frame
        np.testing.assert_allclose(features._reference_world, features._pad_velocity)


def test_the_action_reference_is_the_tag_velocity_from_zero():
    """For sensors the reference is pad_velocity_mps: 0 before the first detections (the
    command is absolute in the chase), then filtered up to the pad's, never a jump."""
    stream, dt = _stream("sensors", steps=900)
    features = LearnerFeatures("sensors", dt, extras=["action_reference"])
    previous, largest_jump, before_tag, first = np.zeros(2), 0.0, 0, None
    for obs in stream:
        learner = features(obs)
        np.testing.assert_array_equal(learner["action_reference"], learner["pad_velocity_mps"])
        if features._last_detection is None:
            np.testing.assert_array_equal(learner["action_reference"], np.zeros(2))
            before_tag += 1
        elif first is None and np.any(learner["action_reference"]):
            first = float(np.hypot(*learner["action_reference"]))
        moved = np.hypot(*(learner["action_reference"] - previous))
        largest_jump = max(largest_jump, float(moved))
        previous = learner["action_reference"]
    assert before_tag > 20 and features._last_detection is not None
    assert 0.4 < float(np.hypot(*features._reference_world)) < 0.6  # the rover's 0.5 m/s
    assert first is not None and first < 0.2  # the first sample moves it a fraction ...
    assert largest_jump < 0.3  # ... and no later step jumps to the pad's speed


def test_the_wrapper_steps_the_env_with_the_world_frame_setpoint():
    """A wrapped env stepped with a heading-frame action equals the raw env stepped with its
    ENU rotation: same seed, same observations."""
    from uav_land_env.wrappers import heading_action_to_world

    overrides = {"task.drone_start_yaw_rad": 1.2}
    wrapped = LearnerObservation(gym.make("MovingPadLanding-v0", overrides=overrides))
    raw_env = gym.make("MovingPadLanding-v0", overrides=overrides)
    wrapped.reset(seed=4)
    raw_env.reset(seed=4)
    reference = LearnerFeatures("sensors", 0.05)
    action = np.array([1.0, 0.5, 1.5, 0.0], dtype=np.float32)
    for _ in range(40):
        yaw = wrapped.features.heading_yaw_rad
        obs, *_ = wrapped.step(action)
        raw, *_ = raw_env.step(heading_action_to_world(action, yaw))
    expected = reference(raw)
    np.testing.assert_allclose(obs["drone_velocity_mps"], expected["drone_velocity_mps"],
                               atol=1e-6)
    assert abs(wrapped.features.heading_yaw_rad - 1.2) < 0.3  # it was not the world frame
    with pytest.raises(ValueError, match="shape"):
        wrapped.step(np.zeros(3, np.float32))
    wrapped.close()
    raw_env.close()


def test_battery_reserve_puts_the_mission_guard_at_zero():
    from controllers.mission import MissionConfig

    # The feature's guard is the mission's: the threshold the reference's abort acts on.
    assert BATTERY_GUARD_SOC == MissionConfig().battery_failsafe_soc
    assert battery_reserve(0.152) == pytest.approx(0.1)
    assert battery_reserve(0.148) == pytest.approx(-0.1)
    assert battery_reserve(1.0) == 1.0 and battery_reserve(0.0) == -1.0


def test_home_near_resolves_the_return_to_launch_radius():
    from controllers.guidance import GuidanceConfig
    from uav_land_env.wrappers import HOME_NEAR_SCALE_M

    radius = GuidanceConfig().home_landing_radius_m
    assert radius < HOME_NEAR_SCALE_M  # the edge the teacher switches at is inside the scale
    assert home_near(0.3 * HOME_NEAR_SCALE_M, -0.4 * HOME_NEAR_SCALE_M) == pytest.approx(
        [0.3, -0.4])
    assert home_near(30.0, 40.0) == pytest.approx([0.6, 0.8])  # far: the direction only
    features = LearnerFeatures("state", 0.05, home_xy_m=(1.0, 2.0), extras=["home_near"])
    env = gym.make("MovingPadLanding-v0", obs_mode="state", scenario="seed_straight")
    raw, _ = env.reset(seed=0)
    obs = features(raw)
    env.close()
    assert obs["home_near"] == pytest.approx(home_near(*obs["home_offset_m"][:2]), abs=1e-6)


@pytest.mark.parametrize("obs_mode, offset_key", [("sensors", "tag_memory_offset_m"),
                                                  ("state", "pad_offset_m")])
def test_pad_near_resolves_the_touchdown_gate_and_contact(obs_mode, offset_key):
    from controllers.guidance import GuidanceConfig
    from uav_land_env.sim.airframe import AirframeConfig
    from uav_land_env.wrappers import PAD_NEAR_SCALE_M

    guidance = GuidanceConfig()
    contact_m = AirframeConfig().leg_length_m  # body over the pad with the feet on it
    gate_m = contact_m + guidance.touchdown_height_margin_m
    assert gate_m < PAD_NEAR_SCALE_M  # the gate is inside the scale, not clipped
    at_gate, at_contact = pad_near([0.0, 0.0, -gate_m]), pad_near([0.0, 0.0, -contact_m])
    assert at_contact[2] - at_gate[2] == pytest.approx(0.1 / PAD_NEAR_SCALE_M)
    assert pad_near([0.1, -0.05, -0.2]) == pytest.approx(
        [0.1 / PAD_NEAR_SCALE_M, -0.05 / PAD_NEAR_SCALE_M, -0.2 / PAD_NEAR_SCALE_M])
    assert pad_near([3.0, 0.0, -4.0]) == pytest.approx([0.6, 0.0, -0.8])  # far: direction
    stream, dt = _stream(obs_mode)  # the reference's flight down to its landing
    features = LearnerFeatures(obs_mode, dt, extras=["pad_near"])
    near = []
    for raw in stream:
        obs = features(raw)
        assert obs["pad_near"] == pytest.approx(pad_near(obs[offset_key]), abs=1e-6)
        near.append(float(np.linalg.norm(obs["pad_near"])))
    assert max(near) == pytest.approx(1.0, abs=1e-6)  # far from the pad: clipped
    # The flight ends landed: the feet on the pad, resolved to the centimetre.
    assert obs["pad_near"][2] == pytest.approx(-contact_m / PAD_NEAR_SCALE_M, abs=0.02)


def test_gear_near_is_the_lowest_foot_height_in_closed_form():
    from uav_land_env.sim.airframe import AirframeConfig
    from uav_land_env.wrappers import GEAR_NEAR_SCALE_M

    leg_m, (a_m, b_m) = AirframeConfig().leg_length_m, AirframeConfig().leg_offset_m
    level = (0.0, 0.0, 0.0, 1.0)
    # Level: the feet are leg_m below the body; 0.1 m above the pad is the touchdown gate.
    assert gear_near(-(leg_m + 0.1), level) == pytest.approx([0.1 / GEAR_NEAR_SCALE_M, 0.0])
    assert gear_near(-leg_m, level) == pytest.approx([0.0, 0.0])
    assert gear_near(-5.0, level)[0] == 1.0 and gear_near(0.5, level)[0] == -1.0  # clipped
    # Pitched by 30 deg (nose down, as at 10 m/s): the rear feet hang lower, by
    # leg (cos - 1) + a sin, so the same body height is closer to contact.
    tilt = math.radians(30.0)
    pitched = Rotation.from_euler("y", tilt).as_quat()
    drop = leg_m * math.cos(tilt) + a_m * math.sin(tilt)
    foot, tilt_rad = gear_near(-(leg_m + 0.05), pitched)
    assert foot == pytest.approx((leg_m + 0.05 - drop) / GEAR_NEAR_SCALE_M)
    assert tilt_rad == pytest.approx(tilt)
    assert foot < 0.05 / GEAR_NEAR_SCALE_M - 0.1  # more than 2 cm closer than level
    # Rolled as well: the lowest foot adds b |sin roll| (a yaw changes nothing).
    rolled = Rotation.from_euler("ZYX", [0.7, 0.0, 0.2]).as_quat()
    expected = leg_m * math.cos(0.2) + b_m * math.sin(0.2)
    assert gear_near(-0.3, rolled)[0] == pytest.approx((0.3 - expected) / GEAR_NEAR_SCALE_M)


@pytest.mark.parametrize("obs_mode", ["sensors", "state"])
def test_gear_near_reaches_the_contact_on_a_landing(obs_mode):
    stream, dt = _stream(obs_mode)  # the reference's flight down to its landing
    features = LearnerFeatures(obs_mode, dt, extras=["gear_near"])
    first = features(stream[0])
    if obs_mode == "sensors":  # no tag fix yet: "far above", not "on the pad"
        assert first["gear_near"][0] == 1.0
    for raw in stream[1:]:
        obs = features(raw)
    # The flight ends landed: a foot on the pad, to the centimetre.
    assert abs(obs["gear_near"][0]) < 0.05
    assert 0.0 <= obs["gear_near"][1] < 0.1


def test_optional_features_extend_the_layout_and_are_named_by_the_space():
    env = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="sensors",
                                      scenario="low_battery"), extras=["battery_reserve"])
    plain = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="sensors",
                                        scenario="low_battery"))
    obs, _ = env.reset(seed=3)
    reference, _ = plain.reset(seed=3)
    assert set(obs) == set(reference) | {"battery_reserve"}
    for key in reference:  # the layout's own features are unchanged
        np.testing.assert_array_equal(obs[key], reference[key])
    soc = float(reference["battery_soc"][0])  # as observed
    assert obs["battery_reserve"][0] == pytest.approx(battery_reserve(soc), abs=1e-6)
    assert 0.0 < obs["battery_reserve"][0] < 1.0  # the scenario starts just above the guard
    assert env.observation_space.contains(obs)
    assert learner_obs_mode_of(env.observation_space) == "sensors"
    assert learner_extras_of(env.observation_space) == ("battery_reserve",)
    assert learner_extras_of(plain.observation_space) == ()
    batched = BatchedLearnerFeatures("sensors", env.unwrapped.config.sim.control_dt_s,
                                     extras=["battery_reserve"])
    raw, _ = plain.env.reset(seed=3)
    assert batched(raw, episode_start=True)["battery_reserve"][0] == obs["battery_reserve"][0]
    env.close()
    plain.close()


def test_unknown_optional_features_are_refused():
    with pytest.raises(ValueError, match=r"unknown learner feature\(s\) \['wind'\].*battery"):
        LearnerFeatures("sensors", 0.05, extras=["wind"])
    with pytest.raises(TypeError, match="list of feature names"):
        learner_observation_space("state", extras="battery_reserve")


def test_every_optional_feature_has_its_computation_and_size():
    from uav_land_env.wrappers import _EXTRA_FEATURES, COMMAND_EXTRAS, LEARNER_EXTRAS

    assert set(_EXTRA_FEATURES) | set(COMMAND_EXTRAS) == set(LEARNER_EXTRAS)
    assert not set(_EXTRA_FEATURES) & set(COMMAND_EXTRAS)
    env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="seed_straight")
    raw, _ = env.reset(seed=1)
    features = LearnerFeatures("sensors", 0.05, extras=list(LEARNER_EXTRAS))(raw)
    for name, size in LEARNER_EXTRAS.items():
        assert features[name].shape == (size,)
    env.close()
