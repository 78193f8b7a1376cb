"""Robustness (issue 6): random episodes in every scenario, extreme actions and
configurations (hypothesis), create/close cycles, and replay in another process.

Every random draw comes from a seeded generator, and every assertion message names the
scenario, the modes and the seed, so a failure replays with ``_random_episode``.
"""

import gc
import hashlib
import json
import math
import subprocess
import sys
import typing
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import uav_land_env  # noqa: F401  (registers the id)
from baselines.config_reference import config_keys
from uav_land_env.config import EnvConfig, available_scenarios, load_config
from uav_land_env.env import MovingPadLandingEnv
from uav_land_env.sim.rover import TRAJECTORY_CHOICES

SCENARIOS = available_scenarios()
CHEAP_OBS_MODES = ("state", "sensors")
ACTION_SCALES = ("physical", "normalized")
COMBINATIONS = [(s, m, a) for s in SCENARIOS for m in CHEAP_OBS_MODES for a in ACTION_SCALES]
EPISODE_STEPS = 30  # 1.5 s at 20 Hz: arming, take-off or an airborne start's first moves
#: Random actions reach 1.5x the bounds, so the clipping path is exercised too.
ACTION_OVERSHOOT = 1.5
DEFAULT_EPISODES = 256
SLOW_EPISODES = 10_000
REPO_ROOT = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------- checks
def _has_non_finite(value) -> bool:
    """Whether a numeric part of an info value (nested dicts and sequences too) is NaN/inf."""
    if isinstance(value, dict):
        return any(map(_has_non_finite, value.values()))
    if isinstance(value, (list, tuple)):
        return any(map(_has_non_finite, value))
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, (int, float, complex, np.number, np.ndarray)):
        array = np.asarray(value)
        return np.issubdtype(array.dtype, np.number) and not np.all(np.isfinite(array))
    return False


def _check_step(env, obs, reward, info, where: str) -> None:
    bad = {k: v for k, v in obs.items() if not np.all(np.isfinite(v))}
    assert not bad, f"{where}: non-finite observation entries {bad}"
    outside = {k: v for k, v in obs.items() if not env.observation_space[k].contains(v)}
    assert not outside, f"{where}: observation outside its space {outside}"
    assert math.isfinite(reward), f"{where}: reward {reward!r}"
    bad_info = {k: v for k, v in info.items() if _has_non_finite(v)}
    assert not bad_info, f"{where}: non-finite info entries {bad_info}"


def _random_episode(env, seed: int, n_steps: int = EPISODE_STEPS) -> None:
    """One short episode fully set by ``seed`` (reset seed and action generator)."""
    rng = np.random.default_rng(seed)
    where = f"seed={seed}"
    obs, info = env.reset(seed=seed)
    _check_step(env, obs, 0.0, info, f"{where} reset")
    high = env.action_space.high
    for step in range(n_steps):
        action = (rng.uniform(-ACTION_OVERSHOOT, ACTION_OVERSHOOT, 4) * high).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        _check_step(env, obs, reward, info, f"{where} step={step} action={action.tolist()}")
        if terminated or truncated:
            return


def _run_random_episodes(scenario: str, obs_mode: str, action_scale: str, n: int) -> None:
    label = f"scenario={scenario!r} obs_mode={obs_mode!r} action_scale={action_scale!r}"
    # Seeds depend on the combination, so no two combinations replay the same draws.
    index = COMBINATIONS.index((scenario, obs_mode, action_scale))
    seeds = np.random.default_rng([6, index]).integers(0, 2**31, n)
    env = MovingPadLandingEnv(scenario, obs_mode=obs_mode, tag_source="geometric",
                              action_scale=action_scale)
    try:
        for seed in seeds:
            try:
                _random_episode(env, int(seed))
            except Exception as error:
                raise AssertionError(f"{label} seed={int(seed)}: {error!r}") from error
    finally:
        env.close()


# ----------------------------------------------------------------------------- 1. episodes
@pytest.mark.parametrize("scenario, obs_mode, action_scale", COMBINATIONS)
def test_short_random_episodes_stay_finite(scenario, obs_mode, action_scale):
    n = math.ceil(DEFAULT_EPISODES / len(COMBINATIONS))
    _run_random_episodes(scenario, obs_mode, action_scale, n)


@pytest.mark.slow
@pytest.mark.parametrize("scenario, obs_mode, action_scale", COMBINATIONS)
def test_ten_thousand_short_random_episodes_stay_finite(scenario, obs_mode, action_scale):
    _run_random_episodes(scenario, obs_mode, action_scale,
                         math.ceil(SLOW_EPISODES / len(COMBINATIONS)))


# ----------------------------------------------------------------------------- 2. actions
_numbers = st.one_of(
    st.floats(),  # huge, subnormal, +-inf, NaN
    st.integers(-(10**400), 10**400),  # beyond int64 and float64 too: clipped like 1e39
    st.booleans(),
)
_dtypes = st.sampled_from(
    [np.float16, np.float32, np.float64, np.int8, np.int64, np.uint8, np.bool_, np.complex128]
)
_arrays = hnp.arrays(_dtypes, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5))
# Each dtype's own extremes: its largest finite values, subnormals, +-inf, NaN.
_four_floats = hnp.arrays(st.sampled_from([np.float16, np.float32, np.float64]), 4)
_junk = st.one_of(
    _numbers,
    st.none(),
    st.text(max_size=6),
    st.binary(max_size=6),
    st.lists(_numbers, max_size=6),
    st.lists(st.one_of(_numbers, st.text(max_size=2), st.none()), min_size=4, max_size=4),
    st.lists(st.lists(_numbers, max_size=4), max_size=3),
    st.dictionaries(st.text(max_size=3), _numbers, max_size=4),
    st.tuples(_numbers, _numbers, _numbers, _numbers),
    _arrays,
)


@pytest.fixture(scope="module")
def action_envs():
    envs = {scale: MovingPadLandingEnv("random", obs_mode="sensors", action_scale=scale)
            for scale in ACTION_SCALES}
    yield envs
    for env in envs.values():
        env.close()


def _step_or_clear_error(env, action) -> tuple | None:
    """A valid step (checked) or a ValueError/TypeError that says what is wrong."""
    env.reset(seed=0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no overflow in a cast, no complex part dropped
            obs, reward, _, _, info = env.step(action)
    except (ValueError, TypeError) as error:
        message = str(error)
        assert message.startswith("action must"), message
        assert any(word in message for word in ("shape", "finite", "numbers")), message
        return None
    _check_step(env, obs, reward, info, f"action={action!r}")
    return obs, reward, info


# No filterwarnings: an action beyond float32 or a complex one must not warn either.
@pytest.mark.parametrize("action_scale", ACTION_SCALES)
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(action=_junk)
def test_any_action_steps_or_raises_a_clear_error(action_envs, action_scale, action):
    _step_or_clear_error(action_envs[action_scale], action)


@pytest.mark.parametrize("action_scale", ACTION_SCALES)
@settings(max_examples=100, deadline=None)
@given(action=_four_floats)
def test_extreme_float_actions_are_clipped_or_rejected(action_envs, action_scale, action):
    env = action_envs[action_scale]
    result = _step_or_clear_error(env, action)
    finite = bool(np.all(np.isfinite(action)))
    assert (result is not None) == finite, f"action={action!r}"
    if result is not None:
        with np.errstate(over="ignore"):  # beyond float32 is inf here, clipped all the same
            as_float32 = action.astype(np.float64).astype(np.float32)
        beyond = int(np.count_nonzero(np.abs(as_float32) > env.action_space.high))
        assert result[2]["action_clipped"] == beyond, f"action={action!r}"


@pytest.mark.parametrize(
    "action",
    [
        pytest.param([10**400, 0, 0, 0], id="int-beyond-float64"),
        pytest.param([0, -(10**400), 0, 0], id="negative-int-beyond-float64"),
        pytest.param([2**70, 0.5, 0, 0], id="int-beyond-int64-beside-floats"),
        pytest.param([1e39, 0.0, 0.0, 0.0], id="float64-beyond-float32"),
        pytest.param(np.array([0.0, 0.0, -1e300, 0.0]), id="float64-array-beyond-float32"),
    ],
)
def test_out_of_range_actions_fail_cleanly(action):
    env = MovingPadLandingEnv("seed_straight", obs_mode="state")
    env.reset(seed=0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # Finite but beyond every bound: clipped like any other large action.
            _, _, _, _, info = env.step(action)
        assert info["action_clipped"] == 1
    finally:
        env.close()


# ----------------------------------------------------------------------------- 2. configs
_HINTS = typing.get_type_hints(EnvConfig)
#: Whole sections, so fields added later are generated too (the render-only sections, which
#: the cheap observation modes never use, are left out).
FUZZED_SECTIONS = [s for s in ("task", "sim", "reward", "rover", "airframe", "autopilot",
                                 "battery", "camera", "sensors", "wind", "faults",
                                 "randomization") if s in _HINTS]
FUZZED_KEYS = [k.key for k in config_keys() if k.key.split(".")[0] in FUZZED_SECTIONS]

_junk_values = st.one_of(
    st.floats(),
    st.integers(-(10**400), 10**400),  # beyond float64 too: test_huge_int_override_...
    st.sampled_from([0, 1, -1, 1e-9, 1e9, "ground", "airborne", "circle", "random"]),
    st.text(max_size=5),
    st.booleans(),
    st.none(),
    st.lists(st.floats(-1e3, 1e3) | st.floats(), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
_DEFAULTS = EnvConfig().to_dict()
_CHOICES = {"task.start": ("ground", "airborne"), "rover.trajectory": TRAJECTORY_CHOICES}


def _near(default):
    """Values around a default: mostly accepted, sometimes at or past the edges of the range."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(0, 2 * abs(default) + 1) | st.sampled_from([-1, 4 * default])
    if isinstance(default, float):
        scale = max(abs(default), 1.0)
        return st.floats(0.0, 2.0 * scale) | st.sampled_from(
            [-default, 0.0, default / 10, default * 10, 1e-9, 1e9]
        )
    if isinstance(default, list):
        return st.tuples(*map(_near, default)).map(list)
    return st.just(default)


def _near_value(key: str):
    default = _DEFAULTS
    for part in key.split("."):
        default = default[part]
    return st.sampled_from(_CHOICES[key]) if key in _CHOICES else _near(default)


@st.composite
def _overrides(draw) -> dict:
    keys = draw(st.lists(st.sampled_from(FUZZED_KEYS), min_size=1, max_size=3, unique=True))
    overrides = {key: draw(_near_value(key)) for key in keys}
    if draw(st.booleans()):  # half the examples carry one value of the wrong kind
        overrides[keys[-1]] = draw(_junk_values)
    return overrides


def _names_a_key(message: str, keys) -> bool:
    """Whether ``message`` names one of ``keys``: in full, or by its section's dotted name
    and its field (a section's own cross-field check: "rover.a must be at least 2 * b")."""
    def named(key: str) -> bool:
        section, _, leaf = key.rpartition(".")
        return key in message or (f"{section}." in message and leaf in message)

    return any(map(named, keys))


@settings(max_examples=150, deadline=None)
@given(
    scenario=st.sampled_from(SCENARIOS),
    overrides=_overrides(),
    obs_mode=st.sampled_from(CHEAP_OBS_MODES),
)
def test_extreme_overrides_work_or_name_the_field(scenario, overrides, obs_mode):
    where = f"scenario={scenario!r} overrides={overrides!r}"
    try:
        config = load_config(scenario, overrides)
    except (ValueError, TypeError) as error:
        assert _names_a_key(str(error), overrides), f"{where}: {error}"
        event(f"rejected: {type(error).__name__}")
        return
    event("accepted: reset and stepped")
    env = MovingPadLandingEnv(config=config, obs_mode=obs_mode)
    try:
        obs, info = env.reset(seed=0)
        _check_step(env, obs, 0.0, info, f"{where} reset")
        for step in range(3):
            obs, reward, terminated, _, info = env.step(env.action_space.high * 0.3)
            _check_step(env, obs, reward, info, f"{where} step={step}")
            if terminated:
                break
    finally:
        env.close()


@pytest.mark.parametrize(
    "overrides",
    [
        # A -0.0 passes every ">= 0" check; rng.uniform(-x, x) then reads its sign.
        {"rover.speed_jitter_mps": -0.0},
        {"rover.start_yaw_jitter_rad": -0.0},
        {"rover.start_position_jitter_m": -0.0, "task.drone_start_yaw_jitter_rad": -0.0},
        {"faults.low_battery.initial_soc": [0.0, -0.0]},
        {"wind.mean_speed_mps": 1.0, "wind.mean_speed_jitter_mps": -0.0,
         "wind.direction_jitter_rad": -0.0},
    ],
    ids=lambda overrides: ",".join(overrides),
)
def test_negative_zero_jitter_is_no_jitter(overrides):
    env = MovingPadLandingEnv("seed_straight", overrides=overrides)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(np.zeros(4, np.float32))
        assert env.observation_space.contains(obs)
    finally:
        env.close()


@pytest.mark.parametrize(
    "key, value",
    [
        ("rover.speed_mps", 10**400),
        ("rover.speed_mps", -(10**400)),
        ("task.max_altitude_m", 10**309),
        ("rover.start_position_m", [10**400, 0]),
        ("sim.solver_iterations", 10**400),
    ],
    ids=["speed", "negative-speed", "altitude", "start-position", "int-field"],
)
def test_huge_int_override_is_a_clear_error(key, value):
    with pytest.raises((ValueError, TypeError), match=key.replace(".", r"\.")):
        load_config("seed_straight", {key: value})


@pytest.mark.parametrize(
    "scenario, overrides",
    [
        # Each of these used to fail deep in sim/rover.py or sim/trajectories.py at reset
        # (MemoryError, OverflowError, ZeroDivisionError, "s_m must be strictly
        # increasing") or make a reset take seconds; now the config names the field.
        pytest.param("seed_straight", {"rover.max_accel_mps2": 1e-12},
                     id="max_accel-tiny-MemoryError"),
        pytest.param("seed_straight", {"rover.max_accel_mps2": 1e-6}, id="max_accel-slow-reset"),
        pytest.param("seed_straight", {"rover.max_yaw_rate_radps": 1e300},
                     id="max_yaw_rate-huge-OverflowError"),
        pytest.param("seed_straight", {"rover.start_position_m": [1e20, 1e20]},
                     id="start_position-huge-ValueError-s_m"),
        pytest.param("seed_straight", {"rover.start_position_jitter_m": 1e20},
                     id="start_jitter-huge-ValueError-s_m"),
        pytest.param("seed_straight", {"rover.trajectory": "random_waypoints",
                                       "rover.start_position_m": [1e20, 1e20]},
                     id="waypoints-start-huge-ZeroDivisionError"),
        pytest.param("seed_straight", {"rover.roof_height_m": 1e300},
                     id="roof_height-huge-FloatingPointError"),
        pytest.param("seed_straight", {"rover.roof_height_m": 0.1},
                     id="roof_height-below-the-chassis"),
        pytest.param("circle", {"rover.circle_radius_m": 1e-3},
                     id="circle_radius-tiny-ValueError-s_m"),
        pytest.param("circle", {"rover.circle_radius_m": 1e9}, id="circle_radius-huge-MemoryError"),
        pytest.param("circle", {"rover.circle_radius_m": 1e6}, id="circle_radius-slow-reset"),
        pytest.param("figure8", {"rover.figure8_half_width_m": 1e20},
                     id="figure8_width-huge-ValueError-size"),
        pytest.param("figure8", {"rover.figure8_half_width_m": 1e6}, id="figure8_width-slow-reset"),
        pytest.param("lane_change", {"rover.lane_width_m": 1e9}, id="lane_width-huge-MemoryError"),
        pytest.param("seed_straight", {"autopilot.max_yaw_rate_radps": 0.0},
                     id="autopilot_yaw_rate-zero-NaN-reward"),
        pytest.param("seed_straight", {"autopilot.max_yaw_rate_radps": 1e-40},
                     id="autopilot_yaw_rate-zero-in-float32"),
        pytest.param("seed_straight", {"battery.capacity_wh": 5e-324},
                     id="battery_capacity-zero-in-joules"),
        pytest.param("seed_straight", {"airframe.angular_drag_nms_per_rad": 1e300},
                     id="angular_drag-huge"),
        pytest.param("seed_straight", {"autopilot.velocity_p_xy": 1e300},
                     id="autopilot_gain-huge"),
        # A randomised shape beyond its range would fail only at the reset that draws it.
        pytest.param("randomized", {"rover.circle_radius_m": 190.0},
                     id="randomized-circle-beyond-range"),
        pytest.param("randomized", {"randomization.rover_trajectory_fraction": 0.5,
                                    "rover.stop_and_go_stop_s": 0.15},
                     id="randomized-stop-below-range"),
        pytest.param("randomized", {"sensors.gps.noise_m": 45.0},
                     id="randomized-gps-noise-beyond-range"),
    ],
)
def test_unbounded_values_fail_cleanly(scenario, overrides):
    try:
        config = load_config(scenario, overrides)
    except (ValueError, TypeError) as error:
        assert _names_a_key(str(error), overrides), str(error)
        return
    env = MovingPadLandingEnv(config=config, obs_mode="state")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            obs, info = env.reset(seed=1)
            for step in range(3):
                obs, reward, *_, info = env.step(np.array([1.0, -1.0, 2.0, 0.3], np.float32))
                _check_step(env, obs, reward, info, f"{overrides} step={step}")
    finally:
        env.close()


# ----------------------------------------------------------------------------- 3. cycles
def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def _probe_free_client_id() -> int:
    # PyBullet hands out the lowest free client slot, so a leaked client raises this.
    client = p.connect(p.DIRECT)
    p.disconnect(physicsClientId=client)
    return client


def _create_close_cycles(n: int) -> None:
    if not Path("/proc/self/status").is_file():
        pytest.skip("RSS is read from /proc/self/status (Linux)")

    def cycle(index: int) -> None:
        env = gym.make("MovingPadLanding-v0", scenario=SCENARIOS[index % len(SCENARIOS)],
                       obs_mode="sensors")
        env.reset(seed=index)
        env.step(np.zeros(4, np.float32))
        client = env.unwrapped._sim.world.client_id
        env.close()
        assert not p.isConnected(physicsClientId=client), f"cycle {index}: client {client}"

    for index in range(20):  # warm-up: caches, imports, allocator pools
        cycle(index)
    gc.collect()
    free_before, rss_before = _probe_free_client_id(), _rss_mb()
    for index in range(n):
        cycle(index)
    gc.collect()
    growth_mb = _rss_mb() - rss_before
    assert growth_mb < 50.0, f"RSS grew {growth_mb:.1f} MB over {n} create/close cycles"
    assert _probe_free_client_id() <= free_before


def test_fifty_create_close_cycles_release_memory_and_clients():
    _create_close_cycles(50)


@pytest.mark.slow
def test_five_hundred_create_close_cycles_release_memory_and_clients():
    _create_close_cycles(500)


# ----------------------------------------------------------------------------- 4. replay
#: Scenarios whose episodes differ per seed; every one of them that exists is replayed.
REPLAY_SCENARIOS = [s for s in ("random", "randomized", "airborne_random") if s in SCENARIOS]


def episode_digests(cases: list[tuple[str, int]], n_steps: int = 60) -> list[str]:
    """sha256 of each scripted episode's observations and rewards (sensors obs)."""
    digests = []
    for scenario, seed in cases:
        env = MovingPadLandingEnv(scenario, obs_mode="sensors")
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        digest = hashlib.sha256()
        for _ in range(n_steps):
            for key in sorted(obs):
                digest.update(np.ascontiguousarray(obs[key]).tobytes())
            action = (rng.uniform(-1, 1, 4) * env.action_space.high).astype(np.float32)
            obs, reward, terminated, _, _ = env.step(action)
            digest.update(np.float64(reward).tobytes())
            if terminated:
                break
        env.close()
        digests.append(digest.hexdigest())
    return digests


def test_same_seed_replays_every_random_scenario_in_another_process():
    # test_env.py replays one fixed action sequence of "random"; this covers every
    # randomised scenario, generated actions and the rewards.
    assert len(REPLAY_SCENARIOS) >= 2
    cases = [(scenario, seed) for scenario in REPLAY_SCENARIOS for seed in (21, 22)]
    code = ("import json, sys; sys.path.insert(0, 'tests'); import test_robustness as t; "
            f"print(json.dumps(t.episode_digests({cases!r})))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=REPO_ROOT, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    other_process = json.loads(result.stdout.strip().splitlines()[-1])
    here = episode_digests(cases)
    for case, a, b in zip(cases, here, other_process, strict=True):
        assert a == b, f"{case}: digest {a} here, {b} in a fresh process"
    for index in range(0, len(cases), 2):  # seeds 21 and 22 of one scenario
        assert here[index] != here[index + 1], f"{cases[index]} and seed 22 replay the same"

