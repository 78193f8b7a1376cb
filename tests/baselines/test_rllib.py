"""RLlib training: recipe validation, the staged env, a smoke run evaluated from its checkpoint."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines.rllib_config import load_rllib_config
from baselines.rllib_train import StagedEnv

REPO = Path(__file__).resolve().parents[2]
AIR = REPO / "configs" / "rllib" / "air.yaml"


def _recipe(tmp_path: Path, **changes) -> Path:
    data = yaml.safe_load(AIR.read_text())
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_shipped_recipe_loads_with_its_values():
    config = load_rllib_config(AIR)
    assert config["n_timesteps"] == 1_000_000
    assert config["env_kwargs"]["obs_mode"] == "state"
    assert config["ppo"]["vf_clip_param"] == math.inf
    assert config["model"]["initial_log_std"] == -2.3
    assert config["curriculum"][0]["overrides"]["rover.speed_mps"] == 0.0


@pytest.mark.parametrize(("changes", "message"), [
    ({"ppo": {"train_batch": 10}},
     r"unknown key\(s\) 'train_batch' \(did you mean 'train_batch_size'"),
    ({"ppo": {"minibatch_size": 512, "train_batch_size": 256}}, "must not exceed train_batch_size"),
    ({"ppo": {"lr": -1.0}}, r"ppo.lr must be a number"),
    ({"model": {"fcnet_hiddens": [128, 0]}}, "fcnet_hiddens must be a list of positive"),
    ({"model": {"fcnet_activation": "sigmoid"}}, "fcnet_activation must be one of"),
    ({"resources": {"num_env_runners": -1}}, r"num_env_runners must be an integer >= 0"),
    ({"n_timesteps": 0}, r"n_timesteps must be an integer >= 1"),
    ({"env_kwargs": None}, "missing required key 'env_kwargs'"),
    ({"env_kwargs": {"obs_mode": "rgb"}}, "obs_mode must be 'state' or 'sensors'"),
    ({"curriculum": [{"start_timesteps": 5, "scenario": "seed_straight"}]},
     "start_timesteps must begin at 0"),
    ({"curriculum": [{"start_timesteps": 0, "scenario": "no_such_scenario"}]},
     "no_such_scenario"),
    ({"normalize": {"observations": "yes"}}, "normalize.observations must be true or false"),
])
def test_bad_recipes_name_the_key(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        load_rllib_config(_recipe(tmp_path, **changes))


def test_an_sb3_file_is_named_as_one():
    with pytest.raises(ValueError, match="is an SB3 hyperparameter file"):
        load_rllib_config(REPO / "configs" / "examples" / "ppo_state.yaml")


def test_malformed_yaml_and_missing_files_are_clear(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("n_timesteps: [1, 2\n")
    with pytest.raises(ValueError, match="malformed YAML"):
        load_rllib_config(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_rllib_config(tmp_path / "missing.yaml")


def test_a_recipe_inherits_its_base_and_lists_only_changes(tmp_path):
    child = tmp_path / "child.yaml"
    child.write_text(yaml.safe_dump({"base": str(AIR), "n_timesteps": 5000,
                                     "ppo": {"num_epochs": 2}}))
    config = load_rllib_config(child)
    assert config["n_timesteps"] == 5000
    assert config["ppo"]["num_epochs"] == 2
    assert config["ppo"]["minibatch_size"] == 256  # inherited


def test_a_stage_change_waits_for_the_next_episode_start():
    stages = [{"obs_mode": "state", "scenario": "airborne_random", "max_episode_steps": 50,
               "overrides": {"rover.speed_mps": 0.0, "rover.speed_jitter_mps": 0.0}},
              {"obs_mode": "state", "scenario": "airborne_random", "max_episode_steps": 50,
               "overrides": {"rover.speed_mps": 2.0, "rover.speed_jitter_mps": 0.0}}]
    env = StagedEnv(stages)
    try:
        obs, _ = env.reset(seed=1)
        env.set_stage(1)
        assert env.stage == 0  # the running episode keeps its stage
        obs, *_ = env.step(np.zeros(4, np.float32))
        assert np.linalg.norm(obs["rover_velocity_mps"][:2]) < 0.05
        env.reset(seed=2)
        assert env.stage == 1
        for _ in range(20):  # 1 s: the rover has accelerated
            obs, *_ = env.step(np.zeros(4, np.float32))
        assert np.linalg.norm(obs["rover_velocity_mps"][:2]) > 1.0
        with pytest.raises(ValueError, match="stage must be in"):
            env.set_stage(2)
    finally:
        env.close()


def test_stages_that_change_the_spaces_are_refused():
    env = StagedEnv([{"obs_mode": "state", "scenario": "seed_straight"},
                     {"obs_mode": "sensors", "scenario": "seed_straight"}])
    try:
        env.set_stage(1)
        with pytest.raises(ValueError, match="changes the observation or action space"):
            env.reset(seed=0)
    finally:
        env.close()


def test_the_cli_refuses_sb3_only_flags_with_rllib_and_an_address_without_it(capsys):
    from baselines.cli import main

    assert main(["train", "--backend", "rllib", "--config", str(AIR), "--n-envs", "4"]) == 2
    assert "--n-envs is for --backend sb3" in capsys.readouterr().err
    assert main(["train", "--config", "ppo_state", "--address", "1.2.3.4:6379"]) == 2
    assert "add --backend rllib" in capsys.readouterr().err


# ----------------------------------------------------------------------------- with RLlib
def _rllib():
    return pytest.importorskip("ray.rllib", reason="the rllib extra is not installed")


def test_the_policy_normalises_as_rllibs_mean_std_filter():
    _rllib()
    from ray.rllib.utils.filter import MeanStdFilter

    from baselines.rllib_policy import RLlibPolicy
    from baselines.rllib_train import _filter_arrays

    rng = np.random.default_rng(0)
    space_env = StagedEnv([{"obs_mode": "state", "scenario": "seed_straight"}])
    space = space_env.observation_space
    space_env.close()
    size = sum(int(np.prod(s.shape)) for s in space.spaces.values())
    rllib_filter = MeanStdFilter((size,), clip=10.0)
    for _ in range(50):
        rllib_filter(rng.normal(3.0, 2.0, size).astype(np.float32), update=True)
    rllib_filter.running_stats.mean_array[5] = 0.0  # a constant feature: std 0
    rllib_filter.running_stats.sum_sq_diff_array[5] = 0.0
    stats = _filter_arrays(rllib_filter.running_stats, 10.0)
    policy = RLlibPolicy(None, {"obs_mode": "state"}, stats, space, space_env.action_space,
                         space_env.action_space, Path("."))
    observation = {k: rng.normal(0.0, 5.0, s.shape).astype(np.float32)
                   for k, s in space.spaces.items()}
    flat, single = policy._features(observation)
    from ray.rllib.utils.numpy import flatten_inputs_to_1d_tensor
    from ray.rllib.utils.spaces.space_utils import get_base_struct_from_space

    expected_flat = flatten_inputs_to_1d_tensor(
        {k: v[None] for k, v in observation.items()},
        spaces_struct=get_base_struct_from_space(space), batch_axis=True)[0]
    assert single
    np.testing.assert_allclose(flat[0], rllib_filter(expected_flat.astype(np.float32),
                                                    update=False), rtol=1e-5, atol=1e-5)


def test_a_smoke_run_trains_checkpoints_and_evaluates_from_its_checkpoint(tmp_path):
    _rllib()
    from baselines.evaluate import evaluate
    from baselines.rllib_policy import load_rllib_policy, resolve_checkpoint
    from baselines.rllib_train import train_rllib

    recipe = _recipe(
        tmp_path, n_timesteps=1200, checkpoint_freq=800,
        ppo={"train_batch_size": 400, "minibatch_size": 200, "num_epochs": 1, "gamma": 0.99},
        model={"fcnet_hiddens": [16], "initial_log_std": -1.0, "ortho_init": True},
        normalize={"observations": True, "rewards": True, "clip_reward": 5.0},
        resources={"num_env_runners": 1, "num_envs_per_env_runner": 2, "num_cpus": 2},
        curriculum=[{"start_timesteps": 0, "scenario": "airborne_random",
                     "max_episode_steps": 60},
                    {"start_timesteps": 400, "scenario": "airborne_random",
                     "overrides": {"rover.speed_mps": 1.0}, "max_episode_steps": 60}])
    out = tmp_path / "run"
    final = train_rllib(recipe, out, progress=False)
    record = json.loads((out / "training.json").read_text())
    assert record["backend"] == "rllib"
    assert record["steps"] >= 1200 and record["iterations"] >= 3
    assert record["stages"][1]["started_at_step"] is not None
    assert record["episodes"] == sum(record["outcomes"].values()) > 0
    assert (out / "learning_curve.png").is_file()
    with (out / "progress.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert rows[0]["env_stages"] == "0"
    assert rows[-1]["env_stages"] == "1"  # the runner's envs switched at their next episode
    assert resolve_checkpoint(out) == final.resolve()
    periodic = sorted((out / "checkpoints").iterdir())
    assert periodic and (periodic[0] / "observation_filter.npz").is_file()
    with np.load(final / "observation_filter.npz") as stats:
        assert int(stats["count"]) >= 1200  # the runner's statistics, not the driver's empty ones
    records = evaluate(f"rllib:{out}", "airborne_random", episodes=2, progress=False)
    assert [r.seed for r in records] == [0, 1]
    assert all(r.outcome in ("landed", "crashed", "timeout", "landed_off_pad",
                             "out_of_bounds") for r in records)
    import gymnasium as gym

    env = gym.make("MovingPadLanding-v0", scenario="airborne_random", obs_mode="state")
    try:
        policy = load_rllib_policy(out, env)
        obs, _ = env.reset(seed=3)
        first, _ = policy.predict(obs, deterministic=True)
        again, _ = policy.predict(obs, deterministic=True)
        np.testing.assert_array_equal(first, again)
        assert env.action_space.contains(first)
        batch = {k: np.stack([v, v]) for k, v in obs.items()}
        both, _ = policy.predict(batch, deterministic=True)
        np.testing.assert_allclose(both, np.stack([first, first]), rtol=1e-6, atol=1e-6)
    finally:
        env.close()
    sensors = gym.make("MovingPadLanding-v0", obs_mode="sensors")
    try:
        with pytest.raises(ValueError, match="trained on obs_mode='state'"):
            load_rllib_policy(out, sensors)
    finally:
        sensors.close()
    with pytest.raises(ValueError, match="is not a checkpoint"):
        load_rllib_policy(tmp_path, sensors)
