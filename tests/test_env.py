"""MovingPadLanding-v0 against the Gymnasium and SB3 contracts."""

import gc
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from gymnasium.utils.env_checker import check_env

import uav_land_env  # noqa: F401  (registers the id)
from uav_land_env.env import MovingPadLandingEnv
from uav_land_env.reward import REWARD_TERMS

OBS_MODES = ("state", "sensors")
NORMALISATION_HINT = "recommend using a symmetric and normalized"


def make(obs_mode="sensors", **kwargs):
    return gym.make("MovingPadLanding-v0", obs_mode=obs_mode, **kwargs)


@pytest.mark.parametrize("obs_mode, tag_source", [(m, "geometric") for m in OBS_MODES]
                         + [("rgb", "geometric"), ("sensors", "render"), ("rgb", "render")])
def test_gymnasium_check_env_without_warnings(obs_mode, tag_source):
    env = MovingPadLandingEnv(obs_mode=obs_mode, tag_source=tag_source, action_scale="normalized")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    env.close()
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("obs_mode", OBS_MODES)
def test_physical_action_space_only_draws_the_normalisation_hint(obs_mode):
    # The contract's action space is in m/s and rad/s; Gymnasium merely recommends [-1, 1].
    env = MovingPadLandingEnv(obs_mode=obs_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    env.close()
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and NORMALISATION_HINT in messages[0]


@pytest.mark.parametrize("obs_mode, tag_source", [(m, "geometric") for m in OBS_MODES]
                         + [("rgb", "render")])
def test_stable_baselines3_check_env(obs_mode, tag_source):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = MovingPadLandingEnv(obs_mode=obs_mode, tag_source=tag_source,
                              action_scale="normalized")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(env, warn=True)
    env.close()
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("obs_mode", OBS_MODES)
def test_same_seed_same_episode_other_seed_differs(obs_mode):
    envs = [make(obs_mode, scenario="random") for _ in range(3)]
    observations = [[], [], []]
    for env, seed, record in zip(envs, (7, 7, 8), observations, strict=True):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(123)
        record.append(obs)
        for _ in range(200):
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.2)
            record.append(obs)
            if terminated or truncated:
                break
    for env in envs:
        env.close()
    assert len(observations[0]) == len(observations[1])
    for a, b in zip(observations[0], observations[1], strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    differs = any(
        not np.array_equal(a[key], b[key])
        for a, b in zip(observations[0], observations[2], strict=False)
        for key in a
    )
    assert differs


def test_reset_in_place_replays_the_episode():
    env = make("sensors", scenario="random")
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        trace = [obs["drone_position_m"].copy()]
        for _ in range(60):
            obs, *_ = env.step(np.array([1.0, 0.5, 1.0, 0.2], np.float32))
            trace.append(obs["drone_position_m"].copy())
        runs.append(np.array(trace))
    env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("obs_mode", OBS_MODES)
def test_random_steps_stay_inside_the_observation_space(obs_mode):
    env = make(obs_mode, scenario="random")
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    outcomes = []
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs), {k: v for k, v in obs.items()}
        assert np.isfinite(reward)
        if terminated or truncated:
            outcomes.append(info.get("outcome"))
            obs, _ = env.reset()
    env.close()
    assert outcomes  # random flight ends episodes (crashes, out of bounds)


def test_reward_terms_sum_to_the_reward():
    env = make("state", scenario="seed_straight", overrides={"task.start": "airborne"})
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(300):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.3)
        terms = [info[f"reward_{name}"] for name in REWARD_TERMS]
        assert reward == pytest.approx(sum(terms), abs=1e-9)
        if terminated or truncated:
            env.reset()
    env.close()


def test_outcome_and_success_only_on_termination():
    env = make("state")
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert not terminated and "outcome" not in info
    assert info["mode"] == "DISARMED"
    env.close()


def test_ground_start_arms_after_streaming_and_takes_off():
    env = make("sensors")
    obs, _ = env.reset(seed=0)
    assert obs["autopilot_armed"][0] == 0.0
    # Setpoints at t = 0, 0.05, ..., 0.45 s: 0.45 s of stream, not yet the 0.5 s needed.
    for _ in range(10):
        obs, *_ = env.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32))
    assert obs["autopilot_armed"][0] == 0.0
    obs, *_ = env.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32))
    assert obs["autopilot_armed"][0] == 1.0
    assert obs["autopilot_mode"].tolist() == [0.0, 1.0, 0.0, 0.0, 0.0]  # OFFBOARD
    for _ in range(40):
        obs, *_ = env.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32))
    assert obs["drone_position_m"][2] > 1.2
    env.close()


def test_action_clipping_is_counted():
    env = make("state", overrides={"task.start": "airborne"})
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([50.0, 0.0, -9.0, 0.0], np.float32))
    assert info["action_clipped"] == 2 and info["action_clipped_total"] == 2
    env.close()


@pytest.mark.parametrize(
    "action, error, match",
    [
        (np.array([np.nan, 0, 0, 0]), ValueError, "finite"),
        (np.array([np.inf, 0, 0, 0]), ValueError, "finite"),
        ([10**400, np.nan, 0, 0], ValueError, "finite"),
        (np.zeros(3), ValueError, r"shape \(4,\)"),
        (np.zeros((2, 4)), ValueError, r"shape \(4,\)"),
        ([[1, 2], [3]], ValueError, "4 numbers"),
        ("fast", TypeError, "4 numbers"),
        (["1", "2", "3", "4"], TypeError, "4 numbers"),
        ([None, 0, 0, 0], TypeError, "4 numbers"),
        ([10**400, "a", 0, 0], TypeError, "4 numbers"),
        (np.array([1, 0, 0, 0], np.complex128), TypeError, "dtype complex128"),
        (np.array([True, False, True, False]), TypeError, "dtype bool"),
        (np.zeros(4, "datetime64[s]"), TypeError, "dtype datetime64"),
    ],
)
def test_bad_actions_raise_clear_errors(action, error, match):
    env = make("state")
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(action)
    env.close()


@pytest.mark.filterwarnings("error")
def test_any_integer_or_float_action_is_clipped_to_the_bounds():
    env = make("state")
    env.reset(seed=0)
    actions_and_clipped = [
        ([1, 2, 0, 0], 0),  # Python ints
        (np.array([0.5, -0.5, 1.0, 0.1], np.float16), 0),
        (np.array([3, 0, 0, 200], np.uint8), 1),
        ([1e39, -1e300, 0.0, 0.0], 2),  # beyond float32: no overflow warning
        ([10**400, -(10**400), 2**70, 0], 3),  # beyond float64 and int64
    ]
    for action, clipped in actions_and_clipped:
        _, _, _, _, info = env.step(action)
        assert info["action_clipped"] == clipped, action
    env.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"obs_mode": "pixels"}, "obs_mode"),
        ({"tag_source": "lidar"}, "tag_source"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"action_scale": "percent"}, "action_scale"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MovingPadLandingEnv(**kwargs)


def test_many_envs_in_one_process_do_not_interfere():
    solo = make("state", scenario="circle")
    solo.reset(seed=5)
    a = [solo.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32))[0] for _ in range(40)]
    solo.close()
    crowd = [make("state", scenario=s) for s in ("circle", "figure8", "random")]
    for env, seed in zip(crowd, (5, 6, 7), strict=True):
        env.reset(seed=seed)
    b = []
    for _ in range(40):
        for index, env in enumerate(crowd):
            obs = env.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32) / (index + 1))[0]
            if index == 0:
                b.append(obs)
    for env in crowd:
        env.close()
    for obs_a, obs_b in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a["drone_position_m"], obs_b["drone_position_m"])


def test_close_releases_the_physics_client():
    env = MovingPadLandingEnv()
    client = env._sim.world.client_id
    assert p.getConnectionInfo(client)["isConnected"] == 1
    env.close()
    env.close()  # idempotent
    assert p.getConnectionInfo(client)["isConnected"] == 0
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros(4))
    gc.collect()


def test_step_after_termination_needs_reset():
    env = MovingPadLandingEnv(
        overrides={"task.start": "airborne", "task.max_altitude_m": 6.5,
                   "task.airborne_height_m": [6.0, 6.0]}
    )
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0, 3.0, 0.0], np.float32))
        if terminated:
            break
    assert info["outcome"] == "out_of_bounds"
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))
    env.close()


def test_rgb_array_render_gives_a_chase_frame():
    env = make("state", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0  # not a blank image


def test_public_calibration_is_exposed():
    env = make("sensors")
    config = env.unwrapped.config
    assert config.camera.hfov_rad == pytest.approx(1.74)
    assert config.bundle.tag_ids == (23, 11, 19)
    assert env.spec.max_episode_steps == 2400
    env.close()


def _episode_digest(seed: int) -> str:
    import hashlib

    env = make("sensors", scenario="random")
    obs, _ = env.reset(seed=seed)
    digest = hashlib.sha256()
    for step in range(80):
        action = np.array([np.sin(step / 10), np.cos(step / 7), 1.0, 0.1], np.float32)
        obs, *_ = env.step(action)
        for key in sorted(obs):
            digest.update(obs[key].tobytes())
    env.close()
    return digest.hexdigest()


def test_same_seed_same_episode_in_another_process():
    import subprocess
    import sys

    code = ("import sys; sys.path.insert(0, 'tests'); import test_env; "
            "print(test_env._episode_digest(11))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True, cwd=Path(__file__).resolve().parent.parent)
    assert result.stdout.strip().splitlines()[-1] == _episode_digest(11)


def test_privileged_observation_is_the_state_observation_in_lockstep():
    state = gym.make("MovingPadLanding-v0", scenario="seed_straight", obs_mode="state")
    sensors = gym.make("MovingPadLanding-v0", scenario="seed_straight", obs_mode="sensors")
    with pytest.raises(RuntimeError, match="reset"):
        sensors.unwrapped.privileged_observation()
    obs_state, _ = state.reset(seed=4)
    sensors.reset(seed=4)
    assert all(np.array_equal(obs_state[k], v)
               for k, v in sensors.unwrapped.privileged_observation().items())
    action = np.array([0.5, 0.2, 1.0, 0.1], dtype=np.float32)
    for _ in range(40):
        obs_state, *_ = state.step(action)
        sensors.step(action)
    privileged = sensors.unwrapped.privileged_observation()
    assert privileged.keys() == obs_state.keys()
    assert all(np.array_equal(obs_state[k], privileged[k]) for k in obs_state)
    state.close()
    sensors.close()


def test_reading_the_privileged_observation_changes_nothing():
    def run(read: bool):
        env = gym.make("MovingPadLanding-v0", scenario="seed_straight", obs_mode="sensors")
        env.reset(seed=2)
        out = []
        for _ in range(30):
            if read:
                env.unwrapped.privileged_observation()
            obs, *_ = env.step(np.array([1.0, 0.0, 1.0, 0.0], dtype=np.float32))
            out.append(np.concatenate([np.ravel(v) for v in obs.values()]))
        env.close()
        return np.array(out)

    assert np.array_equal(run(False), run(True))


def test_is_success_is_on_every_step_and_numbers_are_numpy_scalars():
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", max_episode_steps=30)
    _, info = env.reset(seed=0)
    infos = [info]
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        infos.append(info)
        if terminated or truncated:
            break
    assert truncated and not terminated
    for info in infos:
        assert type(info["is_success"]) is np.bool_ and not info["is_success"]
        for key, value in info.items():
            if isinstance(value, int | float | bool) and not isinstance(value, np.generic):
                raise AssertionError(f"info[{key!r}] is a Python {type(value).__name__}")
    env.close()


def test_sb3_monitor_and_success_rate_see_timeouts_as_failures():
    monitor = pytest.importorskip("stable_baselines3.common.monitor")
    env = monitor.Monitor(gym.make("MovingPadLanding-v0", scenario="seed_straight",
                                   max_episode_steps=10), info_keywords=("is_success",))
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        if terminated or truncated:
            break
    assert info["episode"]["is_success"] == np.False_
    env.close()


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_step_and_render_before_reset_say_call_reset_first(render_mode):
    # The raw class, without gym.make's OrderEnforcing: it used to raise AttributeError.
    env = MovingPadLandingEnv(render_mode=render_mode)
    with pytest.raises(RuntimeError, match=r"step\(\) called before reset\(\); call reset"):
        env.step(np.zeros(4, np.float32))
    if render_mode is not None:
        with pytest.raises(RuntimeError, match=r"render\(\) called before reset\(\)"):
            env.render()
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    if render_mode is not None:
        assert env.render().shape == (480, 640, 3)
    env.close()


def test_human_render_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(RuntimeError, match="needs a display.*rgb_array"):
        MovingPadLandingEnv(render_mode="human")


def test_reset_after_close_is_the_same_clear_error_as_step():
    env = MovingPadLandingEnv()
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match=r"reset\(\) called on a closed environment"):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"step\(\) called on a closed environment"):
        env.step(np.zeros(4, np.float32))


def test_copies_of_the_env_are_refused_clearly():
    import copy
    import pickle

    cloudpickle = pytest.importorskip("cloudpickle")
    env = gym.make("MovingPadLanding-v0")
    env.reset(seed=0)
    for make_copy in (copy.deepcopy, copy.copy, pickle.dumps, cloudpickle.dumps):
        with pytest.raises(TypeError, match="cannot be copied or pickled.*gym.make"):
            make_copy(env.unwrapped)
    with pytest.raises(TypeError, match="cannot be copied"):
        copy.deepcopy(env)  # through gym.make's wrappers too
    env.step(np.zeros(4, np.float32))  # the original is untouched
    env.close()
