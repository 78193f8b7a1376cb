"""Tests of the reference policy as a whole: construction, batching, resets, telemetry,
sensor-only inputs, and (``slow``) full landings on ``seed_straight``."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401  (registers MovingPadLanding-v0)
from controllers.mpc import IDENTIFIED_VELOCITY_LAG_S
from controllers.reference_policy import (
    Calibration,
    ReferencePilot,
    ReferencePolicy,
    ReferencePolicyConfig,
)
from uav_land_env.observations import OBSERVATION_LAYOUTS

ENV_ID = "MovingPadLanding-v0"
CONTROLLERS_DIR = Path(__file__).resolve().parents[2] / "controllers"
SENSOR_KEYS = frozenset(OBSERVATION_LAYOUTS["sensors"])
TRUTH_ONLY_KEYS = sorted(set(OBSERVATION_LAYOUTS["state"]) - SENSOR_KEYS)
TELEMETRY_KEYS = ("phase", "ekf_state", "mpc_predicted_relative_m", "allowed_error_m",
                  "mpc_solve_time_s", "compute_time_s")


@pytest.fixture
def env() -> Iterator[gym.Env]:
    environment = gym.make(ENV_ID, scenario="seed_straight")
    yield environment
    environment.close()


def make_vec_env(n_envs: int, seed: int, monitor: bool = False) -> Any:
    vec_env_module = pytest.importorskip(
        "stable_baselines3.common.vec_env",
        reason="needs stable-baselines3 (pip install 'uav-land-bench[rl]')",
    )

    def factory() -> gym.Env:
        environment = gym.make(ENV_ID, scenario="seed_straight")
        if monitor:
            from stable_baselines3.common.monitor import Monitor

            environment = Monitor(environment)
        return environment

    vec_env = vec_env_module.DummyVecEnv([factory] * n_envs)
    vec_env.seed(seed)  # slot i is reset with seed + i
    return vec_env


def slot(observation: dict[str, np.ndarray], index: int) -> dict[str, np.ndarray]:
    return {key: value[index] for key, value in observation.items()}


def run_episode(env: gym.Env, policy: ReferencePolicy, seed: int, max_steps: int
                ) -> tuple[int, dict[str, Any], float]:
    """Run up to ``max_steps``; return (steps taken, last info, return)."""
    obs, info = env.reset(seed=seed)
    steps, total, done = 0, 0.0, False
    while steps < max_steps and not done:
        action, _ = policy.predict(obs, episode_start=steps == 0)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        total += reward
        done = terminated or truncated
    return steps, info, total


# -- construction and input checks ---------------------------------------------------------
def test_for_env_on_a_sensors_env(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env)
    config = env.unwrapped.config
    assert policy.calibration.control_dt_s == config.sim.control_dt_s
    assert policy.calibration.landing_gear_height_m == config.airframe.leg_length_m
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, episode_start=True)
    assert state is None
    assert action.shape == (4,)
    assert action.dtype == np.float32
    assert env.action_space.contains(action)


def test_for_env_rejects_a_state_env() -> None:
    state_env = gym.make(ENV_ID, obs_mode="state")
    try:
        with pytest.raises(ValueError, match=r"needs obs_mode='sensors'.*obs_mode='state'"):
            ReferencePolicy.for_env(state_env)
    finally:
        state_env.close()


def test_predict_rejects_a_non_sensors_observation(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env)
    state_env = gym.make(ENV_ID, obs_mode="state")
    try:
        state_obs, _ = state_env.reset(seed=0)
    finally:
        state_env.close()
    with pytest.raises(ValueError, match=r"needs the 'sensors' observation dict.*got keys"):
        policy.predict(state_obs, episode_start=True)
    with pytest.raises(ValueError, match=r"'sensors' observation dict.*got ndarray"):
        policy.predict(np.zeros(40, dtype=np.float32))


def test_for_env_rejects_a_state_vec_env() -> None:
    vec_env_module = pytest.importorskip("stable_baselines3.common.vec_env")
    vec_env = vec_env_module.DummyVecEnv([lambda: gym.make(ENV_ID, obs_mode="state")])
    try:
        with pytest.raises(ValueError, match=r"needs obs_mode='sensors'"):
            ReferencePolicy.for_env(vec_env)
    finally:
        vec_env.close()


def test_predict_rejects_a_state_vec_env_observation() -> None:
    vec_env_module = pytest.importorskip("stable_baselines3.common.vec_env")
    vec_env = vec_env_module.DummyVecEnv([lambda: gym.make(ENV_ID, obs_mode="state")])
    try:
        policy = ReferencePolicy(Calibration.from_config(vec_env.get_attr("config")[0]))
        with pytest.raises(ValueError, match=r"'sensors' observation dict.*relative_position_m"):
            policy.predict(vec_env.reset(), episode_start=np.ones(1, dtype=bool))
    finally:
        vec_env.close()


# -- single and batched observations -------------------------------------------------------
def test_batched_predict_shapes_and_bounds() -> None:
    vec_env = make_vec_env(2, seed=3)
    try:
        obs = vec_env.reset()
        assert obs["battery_soc"].shape == (2, 1)
        assert not np.array_equal(obs["rover_gps_position_m"][0], obs["rover_gps_position_m"][1])
        policy = ReferencePolicy.for_env(vec_env)
        space = vec_env.action_space
        actions, _ = policy.predict(obs, episode_start=np.ones(2, dtype=bool))
        for _ in range(150):  # into the takeoff and chase, where the commands are non-zero
            assert actions.shape == (2, 4)
            assert actions.dtype == np.float32
            assert all(space.contains(action) for action in actions)
            obs, _, dones, _ = vec_env.step(actions)
            assert not dones.any()
            actions, _ = policy.predict(obs, episode_start=dones)
        assert len(policy.pilots) == 2
        assert np.abs(actions).max() > 0.1
        single, _ = policy.predict(slot(obs, 0))
        assert single.shape == (4,)
    finally:
        vec_env.close()


def test_batch_slots_match_independent_single_policies() -> None:
    vec_env = make_vec_env(2, seed=3)
    try:
        obs = vec_env.reset()
        batched = ReferencePolicy.for_env(vec_env, record_telemetry=True)
        singles = [ReferencePolicy.for_env(vec_env), ReferencePolicy.for_env(vec_env)]
        starts = np.ones(2, dtype=bool)
        for _ in range(250):  # through setup, takeoff, chase and into track/descend
            actions, _ = batched.predict(obs, episode_start=starts)
            for index, single in enumerate(singles):
                alone, _ = single.predict(slot(obs, index), episode_start=bool(starts[index]))
                np.testing.assert_allclose(actions[index], alone, rtol=0, atol=1e-6)
            obs, _, starts, _ = vec_env.step(actions)
        phases = [batched.history[index][-1]["phase"] for index in range(2)]
        assert set(phases) <= {"track", "descend"}
        # The two slots saw different episodes and so commanded different actions.
        assert not np.allclose(actions[0], actions[1])
    finally:
        vec_env.close()


# -- episode_start resets a slot -----------------------------------------------------------
def test_episode_start_resets_the_slot_like_a_new_policy(env: gym.Env) -> None:
    used = ReferencePolicy.for_env(env)
    steps, info, _ = run_episode(env, used, seed=1, max_steps=100)
    assert steps == 100 and "outcome" not in info
    assert used.pilots[0].context.phase in {"chase", "track", "descend"}
    fresh = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    for step in range(250):  # long enough for the MPC (track) to run after the reset
        action, _ = used.predict(obs, episode_start=step == 0)
        expected, _ = fresh.predict(obs, episode_start=step == 0)
        np.testing.assert_allclose(action, expected, rtol=0, atol=1e-6)
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    assert fresh.pilots[0].context.phase in {"track", "descend"}
    assert used.pilots[0].context.phase == fresh.pilots[0].context.phase


def test_reset_method_clears_a_slot(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env)
    run_episode(env, policy, seed=0, max_steps=120)
    assert policy.pilots[0].context.took_off
    policy.reset(0)
    context = policy.pilots[0].context
    assert (context.phase, context.took_off, context.vision_active) == ("setup", False, False)
    assert policy.pilots[0].relative_m is None


# -- telemetry and the phase sequence ------------------------------------------------------
def test_telemetry_and_phase_sequence(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env, record_telemetry=True)
    run_episode(env, policy, seed=0, max_steps=400)  # 20 s at 20 Hz (or until it ends)
    history = policy.history[0]
    assert len(history) > 100
    for record in history:
        assert set(TELEMETRY_KEYS) <= set(record)
        assert record["allowed_error_m"] >= 0.2
        assert np.asarray(record["ekf_state"]).ndim == 1
        uses_mpc = record["phase"] in {"track", "descend", "touchdown"}
        assert (record["mpc_predicted_relative_m"] is not None) is uses_mpc
        assert (record["mpc_solve_time_s"] is not None) is uses_mpc
        if uses_mpc:
            assert np.asarray(record["mpc_predicted_relative_m"]).shape[-1] == 2
    phases = [record["phase"] for record in history]
    sequence = [phase for i, phase in enumerate(phases) if i == 0 or phase != phases[i - 1]]
    assert sequence[:4] == ["setup", "takeoff", "chase", "track"]
    assert sequence[4:] in ([], ["descend"], ["descend", "touchdown"])
    assert "abort" not in phases


def test_sixty_steps_arm_and_climb(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    assert obs["autopilot_armed"][0] == 0.0
    sim = env.unwrapped._sim  # the test may read truth; the policy never does
    heights = []
    for step in range(60):
        action, _ = policy.predict(obs, episode_start=step == 0)
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
        heights.append(sim.drone_position_m[2])
    assert obs["autopilot_armed"][0] == 1.0
    assert obs["autopilot_mode"][1] == 1.0  # OFFBOARD
    assert heights[-1] > 2.0
    assert heights[-1] > heights[40] > heights[20] > heights[0]
    assert obs["drone_velocity_mps"][2] > 0.2  # still climbing toward 4 m


# -- the policy never reads truth ----------------------------------------------------------
def test_controllers_source_never_touches_the_simulator_or_truth_keys() -> None:
    sources = {path.name: path.read_text() for path in sorted(CONTROLLERS_DIR.glob("*.py"))}
    assert "reference_policy.py" in sources and len(sources) >= 6
    forbidden = [r"\b_sim\b", r"\bSimulation\b", r"\bpybullet\b", r"uav_land_env\.sim\b",
                 r"uav_land_env\.env\b", r"uav_land_env\.sensors\b",
                 r"obs_mode\s*=\s*['\"]state['\"]"]
    for key in TRUTH_ONLY_KEYS:  # indexing an observation by a truth-only key
        forbidden.append(rf"\[\s*['\"]{key}['\"]\s*\]")
        forbidden.append(rf"\.get\(\s*['\"]{key}['\"]")
    assert "relative_position_m" in TRUTH_ONLY_KEYS
    hits = [(name, pattern) for name, text in sources.items() for pattern in forbidden
            if re.search(pattern, text)]
    assert hits == []


class _KeyRecorder(dict):
    """An observation dict that remembers which keys were read."""

    read: set[str] = set()

    def __getitem__(self, key: str) -> Any:
        _KeyRecorder.read.add(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:
        _KeyRecorder.read.add(key)
        return super().get(key, default)


def _reachable(root: object) -> Iterator[object]:
    """Objects reachable from ``root`` through attributes and containers (no classes)."""
    seen: set[int] = set()
    stack = [root]
    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, (type, str, bytes, int, float, np.ndarray)):
            continue
        seen.add(id(obj))
        yield obj
        if isinstance(obj, dict):
            stack.extend(obj.keys())
            stack.extend(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        elif hasattr(obj, "__dict__") and not callable(obj):
            stack.extend(vars(obj).values())


def test_policy_reads_only_sensor_keys_and_holds_no_env(env: gym.Env) -> None:
    from uav_land_env.sim.simulation import Simulation

    policy = ReferencePolicy.for_env(env, record_telemetry=True)
    obs, _ = env.reset(seed=0)
    _KeyRecorder.read = set()
    for step in range(200):
        action, _ = policy.predict(_KeyRecorder(obs), episode_start=step == 0)
        obs, *_ = env.step(action)
    assert policy.history[0][-1]["phase"] in {"track", "descend"}
    assert _KeyRecorder.read <= SENSOR_KEYS
    assert {"tag_position_m", "tag_age_s", "rover_gps_position_m"} <= _KeyRecorder.read
    held = [type(obj).__name__ for obj in _reachable(policy)
            if isinstance(obj, (gym.Env, Simulation))]
    assert held == []


def test_mpc_predicts_the_turn_and_the_lag_from_the_observation() -> None:
    # The MPC is given the rover's IMU yaw rate and the drone's velocity, and the
    # correction cap is centred on its feed-forward (which leads the pad on a curve).
    env = gym.make(ENV_ID, scenario="circle_fast")
    policy = ReferencePolicy.for_env(env, ReferencePolicyConfig.with_pad_motion_model())
    obs, _ = env.reset(seed=0)
    policy.predict(obs, episode_start=True)
    pilot = policy.pilots[0]
    calls: list[tuple[dict[str, Any], Any, str]] = []

    def recording(mpc: Any, which: str) -> Any:
        solve = mpc.solve

        def recording_solve(*args: Any, **kwargs: Any) -> Any:
            solution = solve(*args, **kwargs)
            calls.append((kwargs, solution, which))
            return solution
        return recording_solve

    # The lag model runs only while the rover turns; the lag-free twin otherwise.
    assert pilot.straight_mpc is not None and pilot.straight_mpc.config.velocity_lag_s == 0.0
    assert pilot.mpc.config.velocity_lag_s == IDENTIFIED_VELOCITY_LAG_S
    pilot.mpc.solve = recording(pilot.mpc, "lag")  # type: ignore[method-assign]
    pilot.straight_mpc.solve = recording(pilot.straight_mpc, "straight")  # type: ignore
    threshold = pilot.config.lag_model_min_turn_rate_radps
    checked = 0
    for _ in range(400):
        obs, *_ = env.step(policy.predict(obs)[0])
        before = len(calls)
        action, _ = policy.predict(obs)
        if len(calls) == before:
            continue
        kwargs, solution, which = calls[-1]
        fresh = obs["rover_imu_age_s"][0] <= pilot.config.mission.vision_timeout_s
        expected_rate = float(obs["rover_imu_yaw_rate_radps"][0]) if fresh else 0.0
        assert kwargs["target_yaw_rate_radps"] == expected_rate
        assert which == ("lag" if abs(expected_rate) >= threshold else "straight")
        np.testing.assert_array_equal(kwargs["drone_velocity_mps"], obs["drone_velocity_mps"][:2])
        height = pilot.telemetry["height_above_pad_m"]
        cap = pilot.guidance.correction_speed_base_mps + pilot.guidance.correction_speed_per_m * (
            max(height, 0.0))
        assert np.hypot(*(action[:2] - solution.feedforward_mps)) <= cap + 1e-5
        checked += 1
    env.close()
    assert checked > 20
    assert "lag" in {which for *_, which in calls}


def test_the_lag_model_is_left_out_on_a_straight_drive(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env, ReferencePolicyConfig.with_pad_motion_model())
    obs, _ = env.reset(seed=0)
    policy.predict(obs, episode_start=True)
    pilot = policy.pilots[0]
    used: list[str] = []
    for mpc, which in ((pilot.mpc, "lag"), (pilot.straight_mpc, "straight")):
        def recording_solve(*args: Any, _solve=mpc.solve, _which=which, **kwargs: Any) -> Any:
            used.append(_which)
            return _solve(*args, **kwargs)
        mpc.solve = recording_solve  # type: ignore[method-assign]
    for _ in range(300):
        obs, *_ = env.step(policy.predict(obs)[0])
    assert used and set(used) == {"straight"}
    with pytest.raises(ValueError, match="lag_model_min_turn_rate_radps"):
        ReferencePolicyConfig(lag_model_min_turn_rate_radps=-1.0)
    # Gate at 0: one MPC, the lag model everywhere.
    assert ReferencePilot(pilot.calibration, ReferencePolicyConfig.with_pad_motion_model(
        lag_model_min_turn_rate_radps=0.0)).straight_mpc is None


def test_the_fast_descent_model_lands_sooner_and_changes_only_the_descent(
        env: gym.Env) -> None:
    fast = ReferencePolicyConfig.fast_descent_model()
    assert fast.guidance.descent_rate_per_m == 0.3
    assert replace(fast, guidance=replace(fast.guidance, descent_rate_per_m=0.0)) \
        == ReferencePolicyConfig()
    times = {}
    for name, config in (("default", ReferencePolicyConfig()), ("fast", fast)):
        steps, info, _ = run_episode(env, ReferencePolicy.for_env(env, config), 0, 1000)
        assert info["outcome"] == "landed", name
        times[name] = info["time_s"]
    # seed_straight seed 0: 17.8 s against about 12.5 s (the descent is two thirds of it).
    assert times["fast"] < 0.8 * times["default"]


def test_the_constant_velocity_model_gives_the_mpc_a_straight_line(env: gym.Env) -> None:
    assert ReferencePolicyConfig().predict_pad_turn
    assert not ReferencePolicyConfig.constant_velocity_model().predict_pad_turn
    policy = ReferencePolicy.for_env(env, ReferencePolicyConfig.constant_velocity_model())
    obs, _ = env.reset(seed=0)
    policy.predict(obs, episode_start=True)
    rates: list[float] = []
    solve = policy.pilots[0].mpc.solve

    def recording_solve(*args: Any, **kwargs: Any) -> Any:
        rates.append(kwargs["target_yaw_rate_radps"])
        return solve(*args, **kwargs)

    policy.pilots[0].mpc.solve = recording_solve  # type: ignore[method-assign]
    for _ in range(200):
        obs, *_ = env.step(policy.predict(obs)[0])
    assert rates and set(rates) == {0.0}
    with pytest.raises(TypeError, match="predict_pad_turn"):
        ReferencePolicyConfig(predict_pad_turn=1)  # type: ignore[arg-type]


def test_the_landing_gear_under_tilt_in_closed_form(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    policy.predict(obs, episode_start=True)
    pilot = policy.pilots[0]
    length = pilot.calibration.landing_gear_height_m
    a, b = pilot.calibration.landing_gear_offset_m
    centre, drop, tilt = pilot._gear_under_tilt_m(np.array([0.0, 0.0, 0.0, 1.0]))
    np.testing.assert_allclose(centre, 0.0, atol=1e-15)
    assert drop == 0.0 and tilt == 0.0
    # Nose down by theta about the body y axis (ENU/FLU): the body z axis leans to +x by
    # sin(theta), so the gear's centre sits -L sin(theta) behind the body centre, and the
    # front feet hang a sin(theta) lower while the whole gear rises L (1 - cos(theta)).
    theta = 0.3
    q = np.array([0.0, np.sin(theta / 2), 0.0, np.cos(theta / 2)])
    centre, drop, tilt = pilot._gear_under_tilt_m(q)
    assert tilt == pytest.approx(theta)
    np.testing.assert_allclose(centre, [-length * np.sin(theta), 0.0], atol=1e-12)
    assert drop == pytest.approx(length * np.cos(theta) + a * np.sin(theta) - length)
    # Yawed by 90 deg as well: the same lean turns with the body.
    yaw = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    x1, y1, z1, w1 = yaw
    x2, y2, z2, w2 = q
    yawed = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                      w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
    centre, drop_yawed, _ = pilot._gear_under_tilt_m(yawed)
    np.testing.assert_allclose(centre, [0.0, -length * np.sin(theta)], atol=1e-12)
    assert drop_yawed == pytest.approx(length * np.cos(theta) + b * np.sin(theta) - length)


# -- slow: full landings -------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("seed", [5000, 5001])
def test_circle_at_1_5_mps2_lands_on_the_tag(seed: int) -> None:
    # 3.5 m/s on an 8 m circle with the pad-motion model: the straight-line,
    # instant-velocity MPC (the default) settled 0.3 m
    # outside the turn there and never met the touchdown gate (0 of 6 seeds landed). The
    # bound is loose: a swing at the gate can carry a committed touchdown ~10 cm on.
    environment = gym.make(ENV_ID, scenario="circle", tag_source="geometric",
                           overrides={"rover.speed_mps": 3.5, "rover.circle_radius_m": 8.0})
    try:
        policy = ReferencePolicy.for_env(environment,
                                         ReferencePolicyConfig.with_pad_motion_model())
        steps, info, _ = run_episode(environment, policy, seed=seed, max_steps=2400)
    finally:
        environment.close()
    assert info["outcome"] == "landed"
    assert info["touchdown_error_m"] < 0.15


@pytest.mark.slow
def test_seed_straight_episode_lands_on_the_tag(env: gym.Env) -> None:
    policy = ReferencePolicy.for_env(env)
    steps, info, _ = run_episode(env, policy, seed=0, max_steps=2400)
    assert info["outcome"] == "landed"
    assert info["is_success"]
    assert info["touchdown_error_m"] < 0.05
    assert steps < 2400


@pytest.mark.slow
def test_evaluate_policy_drives_the_reference_policy(env: gym.Env) -> None:
    evaluation = pytest.importorskip(
        "stable_baselines3.common.evaluation",
        reason="needs stable-baselines3 (pip install 'uav-land-bench[rl]')",
    )
    # The same episode run by hand, for the numbers evaluate_policy must reproduce.
    expected_steps, expected_info, expected_return = run_episode(
        env, ReferencePolicy.for_env(env), seed=0, max_steps=2400
    )
    assert expected_info["outcome"] == "landed"

    vec_env = make_vec_env(1, seed=0, monitor=True)
    policy = ReferencePolicy.for_env(vec_env)
    # Dirty the slot first (100 steps of another episode): episode_start must reset it.
    run_episode(env, policy, seed=1, max_steps=100)
    assert policy.pilots[0].context.took_off
    starts: list[np.ndarray] = []
    outcomes: list[str] = []
    original_predict = policy.predict

    def recording_predict(observation: Any, state: Any = None, episode_start: Any = None,
                          deterministic: bool = True) -> tuple[np.ndarray, None]:
        starts.append(np.array(episode_start, dtype=bool))
        return original_predict(observation, state, episode_start, deterministic)

    def collect(local_vars: dict[str, Any], _globals: dict[str, Any]) -> None:
        if local_vars["done"]:
            outcomes.append(local_vars["info"].get("outcome"))

    policy.predict = recording_predict  # type: ignore[method-assign]
    try:
        rewards, lengths = evaluation.evaluate_policy(
            policy, vec_env, n_eval_episodes=1, deterministic=True,
            return_episode_rewards=True, callback=collect,
        )
    finally:
        vec_env.close()
    assert starts[0].tolist() == [True]
    assert not any(start.any() for start in starts[1:])
    assert outcomes == ["landed"]
    assert lengths == [expected_steps]
    assert rewards[0] == pytest.approx(expected_return, rel=1e-5)


def test_a_normalized_env_gets_normalized_actions_and_the_same_flight() -> None:
    physical = gym.make(ENV_ID, scenario="seed_straight")
    normalized = gym.make(ENV_ID, scenario="seed_straight", action_scale="normalized")
    try:
        a_policy, b_policy = ReferencePolicy.for_env(physical), ReferencePolicy.for_env(normalized)
        assert b_policy.action_scale == "normalized"
        obs_a, _ = physical.reset(seed=1)
        obs_b, _ = normalized.reset(seed=1)
        high = physical.action_space.high
        for step in range(400):
            a, _ = a_policy.predict(obs_a, episode_start=step == 0)
            b, _ = b_policy.predict(obs_b, episode_start=step == 0)
            np.testing.assert_allclose(b * high, a, rtol=1e-6, atol=1e-6)
            assert np.all(np.abs(b) <= 1.0)
            obs_a, _, done_a, _, info_a = physical.step(a)
            obs_b, _, done_b, _, info_b = normalized.step(b)
            if done_a or done_b:
                break
        assert done_a and done_b and info_a["outcome"] == info_b["outcome"] == "landed"
    finally:
        physical.close()
        normalized.close()
    with pytest.raises(ValueError, match="action_scale must be"):
        ReferencePolicy(a_policy.calibration, action_scale="unit")


def test_the_touchdown_tilt_limits_are_checked() -> None:
    with pytest.raises(ValueError, match="press_by_gear_max_tilt_rad"):
        ReferencePolicyConfig(press_by_gear_max_tilt_rad=-0.1)
    with pytest.raises(ValueError, match="contact_correction_max_tilt_rad"):
        ReferencePolicyConfig(contact_correction_max_tilt_rad=0.0)
    with pytest.raises(ValueError, match="tipping_tilt_rise_rad"):
        ReferencePolicyConfig(tipping_tilt_rise_rad=float("nan"))
    with pytest.raises(ValueError, match="tipping_level_gain_mps"):
        ReferencePolicyConfig(tipping_level_gain_mps=-1.0)


def test_dotted_overrides_change_one_setting_and_name_bad_keys():
    from controllers.reference_policy import ReferencePolicyConfig

    base = ReferencePolicyConfig()
    changed = base.with_overrides({"mpc.position_weight": 28.0, "tilt_aware_gear": False,
                                   "guidance.descent_rate_per_m": 0.3})
    assert changed.mpc.position_weight == 28.0 and changed.tilt_aware_gear is False
    assert changed.guidance.descent_rate_per_m == 0.3
    # Everything else is the base's, the MPC's own non-default lag included.
    assert changed.mpc.velocity_lag_s == base.mpc.velocity_lag_s
    assert changed.guidance.target_altitude_m == base.guidance.target_altitude_m
    assert base.with_overrides({}) == base
    for bad, message in [({"mpc.nope": 1.0}, "mpc has"), ({"nope": 1.0}, "top-level names"),
                         ({"mpc": 1.0}, "is a section"),
                         ({"mpc.position_weight": -1.0}, "reference policy mpc: position_weight"),
                         ({"footprint_fraction.x": 1.0}, "is a value, not a section")]:
        with pytest.raises(ValueError, match=message):
            base.with_overrides(bad)
    with pytest.raises(TypeError, match="tilt_aware_gear must be a bool"):
        base.with_overrides({"tilt_aware_gear": "yes"})
