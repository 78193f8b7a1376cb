"""PPO hyperparameter files, tiny PPO trainings, loading for evaluation, and comparisons.

Training uses SB3's test habits (n_steps=64, batch 32, net_arch [16], 128 steps, one
DummyVecEnv env), so the whole file runs in well under a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import re
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401
from baselines.compare import add_compare_arguments, compare, format_cell, run_compare
from baselines.evaluate import (
    EpisodeRecord,
    evaluate,
    run_episode,
    summarize,
    wilson_interval,
    write_evaluation,
)
from baselines.ppo_config import load_hyperparameters
from baselines.train import add_train_arguments, run_train

REPO = Path(__file__).resolve().parents[2]
#: The example PPO hyperparameter files (configs/examples/ppo_<obs_mode>.yaml).
SHIPPED = sorted((REPO / "configs/examples").glob("ppo_*.yaml"))
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

TINY = """\
MovingPadLanding-v0:
  n_timesteps: 128
  policy: MultiInputPolicy
  n_envs: 1
  normalize: "{{'norm_obs': True, 'norm_reward': True}}"
  n_steps: 64
  batch_size: 32
  n_epochs: 2
  learning_rate: lin_3e-4
  policy_kwargs: "dict(net_arch=[16], activation_fn=nn.Tanh)"
  env_kwargs:
    obs_mode: {obs_mode}
    scenario: airborne_random
    action_scale: normalized
    max_episode_steps: 40
  curriculum:
    - {{start_timesteps: 0, scenario: airborne_random}}
    - {{start_timesteps: 64, scenario: random, max_episode_steps: 30}}
  eval_freq: 64
  n_eval_episodes: 1
  checkpoint_freq: 64
"""


def write(tmp_path: Path, text: str, name: str = "ppo.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ----------------------------------------------------------------------------- hyperparameters
def test_both_example_configs_exist():
    assert [p.name for p in SHIPPED] == ["ppo_sensors.yaml", "ppo_state.yaml"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_configs_load(path):
    hp = load_hyperparameters(path)
    obs_mode = path.stem.removeprefix("ppo_")
    assert hp["policy"] == "MultiInputPolicy"
    assert hp["env_kwargs"]["obs_mode"] == obs_mode
    assert hp["env_kwargs"]["action_scale"] == "normalized"
    assert hp["env_kwargs"]["tag_source"] == "geometric"
    assert hp["n_timesteps"] >= 500_000 and hp["n_envs"] == "auto"
    # The rollout (n_steps x n_envs) splits into whole minibatches for any n_envs.
    assert hp["n_steps"] % hp["batch_size"] == 0
    assert 0.99 <= hp["gamma"] < 1.0
    stages = hp["curriculum"]
    # The env-wide reward overrides reach every stage.
    assert all(s["overrides"]["reward.crash_penalty"] == 10.0 for s in stages)
    assert [s["start_timesteps"] for s in stages] == sorted(s["start_timesteps"] for s in stages)
    assert stages[-1]["start_timesteps"] < hp["n_timesteps"]
    # Flags stay raw, continuous entries are normalised.
    keys = hp["normalize"]["norm_obs_keys"]
    assert "autopilot_mode" not in keys and "drone_velocity_mps" in keys
    assert hp["policy_kwargs"]["activation_fn"] == "Tanh"


def test_the_from_scratch_curriculum_starts_above_a_stopped_rover():
    hp = load_hyperparameters(REPO / "configs/examples/ppo_state.yaml")
    stages = hp["curriculum"]
    first = stages[0]
    assert (first["start_timesteps"], first["scenario"]) == (0, "airborne_random")
    assert first["overrides"]["rover.speed_mps"] == 0.0
    assert stages[-1]["scenario"] == "random"  # ends on the evaluation's ground start
    assert hp["n_timesteps"] >= 1_000_000
    assert hp["policy_kwargs"]["net_arch"] == {"pi": [128, 128], "vf": [128, 128]}


def test_policy_kwargs_string_and_mapping_agree(tmp_path):
    text = TINY.format(obs_mode="state")
    as_string = load_hyperparameters(write(tmp_path, text, "a.yaml"))
    as_mapping = load_hyperparameters(write(tmp_path, text.replace(
        '"dict(net_arch=[16], activation_fn=nn.Tanh)"', "{net_arch: [16], activation_fn: tanh}"
    ), "b.yaml"))
    assert as_string["policy_kwargs"] == as_mapping["policy_kwargs"] == {
        "net_arch": [16], "activation_fn": "Tanh"}
    assert as_string["learning_rate"] == "lin_3e-4"
    assert as_string["normalize"]["norm_reward"] is True


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("  n_steps: 64", "  n_step: 64", r"unknown key\(s\) 'n_step' \(did you mean 'n_steps'"),
        ("  n_steps: 64", "  n_steps: 0", r"n_steps must be an integer >= 2, got 0"),
        ("  n_epochs: 2", "  gamma: 1.5", r"gamma must be a number in \(0.0, 1.0\], got 1.5"),
        ("obs_mode: state", "obs_mode: rgb", r"obs_mode must be 'state' or 'sensors'"),
        ("policy: MultiInputPolicy", "policy: MlpPolicy", r"policy must be 'MultiInputPolicy'"),
        ("nn.Tanh", "nn.Sigmoid", r"activation_fn must be one of Tanh, ReLU"),
        ("learning_rate: lin_3e-4", "learning_rate: lin_fast",
         r"'lin_fast' must be 'lin_<positive number>'"),
        ("{start_timesteps: 0, scenario: airborne_random}",
         "{start_timesteps: 10, scenario: airborne_random}", r"must begin at 0 and increase"),
        ("scenario: random, max", "scenario: randm, max", r"unknown scenario 'randm'"),
        ("    max_episode_steps: 40", "    overrides: {task.no_such_field: 1}",
         r"env_kwargs|no_such_field"),
        ("'norm_reward': True", "'norm_reward': True, 'norm_obs_keys': ['tag_visible']",
         r"norm_obs_keys \(obs_mode 'state'\): unknown key\(s\) 'tag_visible'"),
        ("MovingPadLanding-v0:", "MovingPadLanding-v1:", r"one top-level key, the env id"),
        ("  n_epochs: 2", "  n_epochs: [2", r"malformed YAML"),
        ("  n_envs: 1", "  n_envs: 1\n  vec_env: threads",
         r"vec_env must be one of 'subprocess', 'dummy', 'batched', got 'threads'"),
        ("    max_episode_steps: 40", "    learner_extras: [battery_reserve]",
         r"learner_extras needs learner_observation: true"),
        ("    max_episode_steps: 40", "    learner_observation: true\n    learner_extras: [x]",
         r"learner_extras must be a list of optional learner features from \[.*'battery_reserve'"),
    ],
)
def test_bad_hyperparameters_are_named(tmp_path, old, new, match):
    text = TINY.format(obs_mode="state")
    assert old in text
    with pytest.raises(ValueError, match=match):
        load_hyperparameters(write(tmp_path, text.replace(old, new, 1)))


def test_learner_extras_reach_the_training_env(tmp_path):
    from baselines.training_envs import make_env, stage_env_kwargs

    text = TINY.format(obs_mode="sensors").replace(
        "    max_episode_steps: 40",
        "    learner_observation: true\n    learner_extras: [battery_reserve]")
    hp = load_hyperparameters(write(tmp_path, text))
    assert "battery_reserve" in hp["normalize"]["norm_obs_keys"]  # a key of the space
    env = make_env(stage_env_kwargs(hp, hp["curriculum"][0]))
    assert "battery_reserve" in env.observation_space.spaces
    env.close()


def test_missing_file_and_train_cli_errors(tmp_path, capsys):
    with pytest.raises(ValueError, match="does not exist"):
        load_hyperparameters(tmp_path / "nope.yaml")
    parser = add_train_arguments(argparse.ArgumentParser())
    args = parser.parse_args(["--config", str(write(tmp_path, "MovingPadLanding-v0: 3\n")),
                              "--timesteps", "2e5", "--out", str(tmp_path / "run")])
    assert args.timesteps == 200_000 and args.n_envs is None and args.seed == 0
    assert run_train(args) == 2
    assert "must be a mapping of hyperparameters" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["--config", "x.yaml", "--timesteps", "1.5"])


# ----------------------------------------------------------------------------- training
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny training per observation mode; the sensors one as if tensorboard were absent."""
    pytest.importorskip("stable_baselines3", reason="PPO training needs the [rl] extra")
    from baselines import train as train_module

    root = tmp_path_factory.mktemp("ppo")
    out = {}
    for obs_mode in ("state", "sensors"):
        config = write(root, TINY.format(obs_mode=obs_mode), f"{obs_mode}.yaml")
        stderr = io.StringIO()
        with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stderr(stderr):
            if obs_mode == "sensors":
                patch.setattr(train_module, "_tensorboard_available", lambda: False)
            model_path = train_module.train(config, out_dir=root / obs_mode, seed=1,
                                            progress=False)
        out[obs_mode] = (model_path, stderr.getvalue())
    return out


@pytest.mark.parametrize("obs_mode", ["state", "sensors"])
def test_tiny_training_writes_its_outputs(runs, obs_mode):
    model_path, stderr = runs[obs_mode]
    run = model_path.parent
    assert model_path == run / "model.zip" and model_path.is_file()
    for name in ("vecnormalize.pkl", "training.json", "learning_curve.png", "logs/progress.csv",
                 "best/best_model.zip", "best/vecnormalize.pkl", "eval/evaluations.npz",
                 "checkpoints/ppo_64_steps.zip", "checkpoints/ppo_vecnormalize_64_steps.pkl"):
        assert (run / name).is_file(), name
    assert (run / "learning_curve.png").read_bytes()[:8] == PNG_MAGIC
    record = json.loads((run / "training.json").read_text())
    assert record["steps"] == 128 and record["n_envs"] == 1
    assert record["vec_env"] == "DummyVecEnv"
    assert record["steps_per_s"] > 0 and record["wall_time_s"] >= record["learn_time_s"] > 0
    assert record["config"]["env_kwargs"]["obs_mode"] == obs_mode
    # The curriculum moved to stage 1 at the first rollout end past its start (64 steps).
    assert [s["started_at_step"] for s in record["stages"]] == [0, 64]
    monitor_rows = [(run / f"monitor/stage{i}.monitor.csv").read_text().splitlines()
                    for i in (0, 1)]
    assert all(rows[1] == "r,l,t,is_success" for rows in monitor_rows)
    # Stage 0 episodes end at 40 steps at the latest, stage 1 episodes at 30.
    assert all(int(float(r.split(",")[1])) <= 40 for r in monitor_rows[0][2:])
    assert all(int(float(r.split(",")[1])) <= 30 for r in monitor_rows[1][2:])
    assert record["episodes"] >= 2
    has_events = any((run / "logs").glob("events.out.tfevents.*"))
    if obs_mode == "sensors":
        assert "TensorBoard logs are off" in stderr and not has_events
        assert record["tensorboard"] is False
    else:
        assert has_events == record["tensorboard"]


def test_ppo_policy_normalises_and_rescales(runs):
    from baselines.policy_loading import load_ppo_policy

    env = gym.make("MovingPadLanding-v0", scenario="airborne_random", obs_mode="state",
                   max_episode_steps=30)  # physical actions, as in the evaluation
    policy = load_ppo_policy(runs["state"][0].parent, env)  # a run folder is accepted
    assert policy.obs_mode == "state" and policy.normalizer is not None
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    raw, _ = policy.model.predict(policy.normalizer.normalize_obs(obs), deterministic=True)
    high = env.action_space.high
    # Box(-1, 1) -> physical; the deterministic action is the float64 numpy copy of the
    # actor (baselines/numpy_actor.py), within float32 rounding of SB3's torch action.
    np.testing.assert_allclose(action, raw * high, rtol=1e-5, atol=1e-6)
    assert action.dtype == np.float32 and env.action_space.contains(action)
    # The statistics are applied, not the raw observation.
    unnormalised, _ = policy.model.predict(obs, deterministic=True)
    assert not np.allclose(raw, unnormalised)
    record = run_episode(env, policy, seed=0, policy_name="ppo", scenario="airborne_random")
    assert record.steps <= 30 and record.outcome
    env.close()


def test_ppo_policy_in_the_evaluation_protocol(runs):
    from baselines.policy_loading import load_ppo_policy, ppo_observation_mode

    model_path = runs["sensors"][0]
    assert ppo_observation_mode(model_path) == "sensors"
    assert ppo_observation_mode(runs["state"][0]) == "state"
    env = gym.make("MovingPadLanding-v0", obs_mode="sensors")
    policy = load_ppo_policy(model_path, env)
    env.close()
    records = evaluate(f"ppo:{model_path}", "airborne_random", episodes=1, progress=False,
                       policy_object=policy)
    assert len(records) == 1 and records[0].steps >= 1
    assert summarize(records)["episodes"] == 1


def test_ppo_policy_errors(runs, tmp_path):
    from baselines.policy_loading import load_ppo_policy

    sensors_env = gym.make("MovingPadLanding-v0", obs_mode="sensors")
    with pytest.raises(ValueError, match=r"trained on obs_mode='state'.*obs_mode='sensors'"):
        load_ppo_policy(runs["state"][0], sensors_env)
    with pytest.raises(ValueError, match="does not exist"):
        load_ppo_policy(tmp_path / "missing.zip", sensors_env)
    # Normalised training without its statistics must not silently run unnormalised.
    shutil.copy(runs["sensors"][0], tmp_path / "model.zip")
    shutil.copy(runs["sensors"][0].parent / "training.json", tmp_path / "training.json")
    with pytest.raises(ValueError, match="no statistics file"):
        load_ppo_policy(tmp_path / "model.zip", sensors_env)
    # A checkpoint finds its own statistics file.
    checkpoint = runs["sensors"][0].parent / "checkpoints" / "ppo_64_steps.zip"
    policy = load_ppo_policy(checkpoint, sensors_env)
    assert policy.normalizer.obs_rms["drone_position_m"].count < 128
    sensors_env.close()


# ----------------------------------------------------------------------------- compare
def records_for(policy, scenario, outcomes, errors_m):
    return [
        EpisodeRecord(policy=policy, scenario=scenario, seed=i, outcome=outcome,
                      success=outcome == "landed", touchdown_error_m=error,
                      impact_speed_mps=0.3, time_to_land_s=20.0 if outcome == "landed" else None,
                      episode_time_s=20.0, steps=400, tag_in_view_fraction=0.7,
                      compute_per_step_ms=1.0)
        for i, (outcome, error) in enumerate(zip(outcomes, errors_m, strict=True))
    ]


@pytest.fixture
def evaluation_files(tmp_path):
    reference = {
        "seed_straight": records_for("reference", "seed_straight",
                                     ["landed"] * 3 + ["crashed"], [0.01, 0.02, 0.03, None]),
        "circle": records_for("reference", "circle", ["landed"] * 4, [0.04, 0.05, 0.05, 0.06]),
    }
    ppo = {"seed_straight": records_for("ppo:runs/a", "seed_straight",
                                        ["crashed", "timeout"], [None, None])}
    paths = []
    for name, groups in (("reference", reference), ("ppo", ppo)):
        records = [r for group in groups.values() for r in group]
        summaries = [summarize(group) for group in groups.values()]
        paths.append(write_evaluation(records, summaries, tmp_path / name)["json"])
    return paths


def test_compare_table_cells_and_chart(evaluation_files, tmp_path):
    paths = compare(evaluation_files, tmp_path / "cmp")
    assert set(paths) == {"md", "csv", "png"}
    low, high = wilson_interval(3, 4)
    seed_ref = f"75 [{100 * low:.0f}, {100 * high:.0f}] / 2.0"
    assert seed_ref == "75 [30, 95] / 2.0"
    low0, high0 = wilson_interval(0, 2)
    with paths["csv"].open() as handle:
        rows = list(csv.reader(handle))
    assert rows == [
        ["policy", "seed_straight", "circle"],
        ["reference", seed_ref, f"100 [{100 * wilson_interval(4, 4)[0]:.0f}, 100] / 5.0"],
        ["ppo:runs/a", f"0 [0, {100 * high0:.0f}] / -", "-"],
    ]
    assert low0 == 0.0
    markdown = paths["md"].read_text()
    assert "| policy | seed_straight | circle |" in markdown
    assert f"| reference | {seed_ref} | 100 [51, 100] / 5.0 |" in markdown
    assert "| ppo:runs/a | 0 [0, 66] / - | - |" in markdown
    assert "episodes per cell: 2, 4" in markdown
    assert paths["png"].read_bytes()[:8] == PNG_MAGIC
    assert format_cell(None) == "-"


def test_an_abort_scenario_shows_its_safe_end_rate(tmp_path):
    """A perfect abort record must not read "0 [0, 4]": low_battery's right end is an abort."""
    from baselines.evaluate import summarize, summary_table

    records = records_for("reference", "low_battery", ["aborted"] * 3 + ["crashed"],
                          [None] * 4)
    summary = summarize(records)
    low, high = wilson_interval(3, 4)
    expected = f"safe 75 [{100 * low:.0f}, {100 * high:.0f}]"
    assert format_cell(summary) == f"{expected} / -"
    assert f"| 4 | {expected} |" in summary_table([summary])
    # Every other scenario keeps its landing rate.
    other = summarize(records_for("reference", "seed_straight", ["aborted"] * 4, [None] * 4))
    assert format_cell(other).startswith("0 [")
    path = write_evaluation(records, [summary], tmp_path / "e")["json"]
    assert f"| reference | {expected} / - |" in compare([path], tmp_path / "c")["md"].read_text()


def test_compare_chart_with_rounded_intervals(tmp_path):
    # 0/10 and 9/10: the float interval ends sit 1e-17 beyond the rate (negative error bars).
    groups = [records_for("random", "seed_straight", ["crashed"] * 10, [None] * 10),
              records_for("random", "circle", ["landed"] * 9 + ["crashed"], [0.02] * 9 + [None])]
    path = write_evaluation([r for g in groups for r in g], [summarize(g) for g in groups],
                            tmp_path / "e")["json"]
    paths = compare([path], tmp_path / "cmp")
    assert "| random | 0 [0, 28] / - | 90 [60, 98] / 2.0 |" in paths["md"].read_text()
    assert paths["png"].read_bytes()[:8] == PNG_MAGIC


def test_the_chart_of_a_whole_suite_is_readable(tmp_path):
    """14 scenarios x 4 policies: a grid about 1.5k px wide with every cell labelled (the
    grouped bars were 2540x500 px with 7-pt text)."""
    import struct

    scenarios = [f"scenario_{i}" for i in range(14)]
    groups = [records_for(p, s, ["landed", "crashed"], [0.02, None])
              for p in ("reference", "ppo:a", "ppo:b", "random") for s in scenarios]
    path = write_evaluation([r for g in groups for r in g], [summarize(g) for g in groups],
                            tmp_path / "e")["json"]
    png = compare([path], tmp_path / "cmp")["png"].read_bytes()
    width, height = struct.unpack(">II", png[16:24])
    assert 1000 <= width <= 1700 and height >= 400
    assert width / height < 4.5


def compare_args(*argv):
    return add_compare_arguments(argparse.ArgumentParser()).parse_args(list(argv))


def test_compare_cli(evaluation_files, tmp_path, capsys):
    out = tmp_path / "cli"
    assert run_compare(compare_args(*map(str, evaluation_files), "--out", str(out))) == 0
    assert "| reference | 75 [30, 95] / 2.0 |" in capsys.readouterr().out
    assert (out / "comparison.png").is_file()


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, r"does not exist"),
        ("{not json", r"is not valid JSON"),
        ('{"episodes": []}', r"has no 'summaries' list"),
        ('{"summaries": [{"policy": "x"}]}', r"summaries\[0\] lacks 'scenario'"),
        ('{"summaries": [{"policy": "x", "scenario": "s", "episodes": 4, "success_rate": 1.5, '
         '"success_rate_wilson95": [0, 1], "touchdown_error_median_m": null}]}',
         r"success_rate 1.5 .* out of range"),
    ],
)
def test_compare_bad_inputs_exit_2(tmp_path, capsys, content, match):
    path = tmp_path / "bad.json"
    if content is not None:
        path.write_text(content)
    assert run_compare(compare_args(str(path), "--out", str(tmp_path / "out"))) == 2
    err = capsys.readouterr().err
    assert err.startswith("uav-land compare: error:")
    assert re.search(match, err), err
    assert not (tmp_path / "out").exists()


def test_compare_rejects_the_same_pair_twice(evaluation_files, tmp_path, capsys):
    twice = [str(evaluation_files[0]), str(evaluation_files[0])]
    assert run_compare(compare_args(*twice, "--out", str(tmp_path / "o"))) == 2
    assert "appears in both" in capsys.readouterr().err


@pytest.mark.parametrize("obs_mode", ["state", "sensors"])
def test_ppo_episode_logs_for_plots(runs, obs_mode, tmp_path):
    from baselines.episode_log import record_episode
    from baselines.plots import make_reference_plots

    log = record_episode("seed_straight", 0, policy=f"ppo:{runs[obs_mode][0]}", max_steps=40)
    assert len(log) == 40 and log.policy.startswith("ppo:")
    # A state agent's log has truth but no sensor readings; a sensors agent's has both.
    assert np.isnan(log.gps_fix_m).all() == (obs_mode == "state")
    assert len(make_reference_plots(log, tmp_path)) == 5


def test_dummy_vec_env_trains_two_envs_in_process(tmp_path):
    import baselines.train as train_module

    config = write(tmp_path, TINY.format(obs_mode="state").replace("  n_envs: 1",
                                                                  "  n_envs: 2"))
    model_path = train_module.train(config, out_dir=tmp_path / "run", seed=1, progress=False,
                                    vec_env="dummy")
    record = json.loads((model_path.parent / "training.json").read_text())
    assert (record["n_envs"], record["vec_env"]) == (2, "DummyVecEnv")
    assert record["steps"] >= 128


def test_init_model_continues_from_a_checkpoint(runs, tmp_path, monkeypatch):
    import pickle

    import torch

    import baselines.train as train_module

    checkpoint = runs["state"][0].parent / "checkpoints" / "ppo_64_steps.zip"
    with (checkpoint.parent / "ppo_vecnormalize_64_steps.pkl").open("rb") as handle:
        saved_stats = pickle.load(handle)
    started = {}

    def learn_nothing(model, *args, **kwargs):  # look at the model as learning starts
        started["weights"] = {k: v.clone() for k, v in model.policy.state_dict().items()}
        started["obs_mean"] = model.get_env().obs_rms["drone_position_m"].mean.copy()
        return model

    from stable_baselines3 import PPO

    monkeypatch.setattr(PPO, "learn", learn_nothing)
    config = write(tmp_path, TINY.format(obs_mode="state"))
    train_module.train(config, out_dir=tmp_path / "part2", seed=2, progress=False,
                       init_model=checkpoint)
    monkeypatch.undo()
    expected = PPO.load(str(checkpoint), device="cpu").policy.state_dict()
    assert all(torch.equal(started["weights"][k], v) for k, v in expected.items())
    assert np.array_equal(started["obs_mean"], saved_stats.obs_rms["drone_position_m"].mean)
    record = json.loads((tmp_path / "part2" / "training.json").read_text())
    assert record["init_model"] == str(checkpoint)


def test_init_log_std_resets_the_loaded_action_std(runs, tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    import baselines.train as train_module

    started = {}

    def learn_nothing(model, *args, **kwargs):
        started["log_std"] = model.policy.log_std.detach().clone()
        started["mean_net"] = model.policy.action_net.weight.detach().clone()
        return model

    monkeypatch.setattr(PPO, "learn", learn_nothing)
    config = write(tmp_path, TINY.format(obs_mode="state") + "  init_log_std: -1.25\n")
    train_module.train(config, out_dir=tmp_path / "part2", seed=2, progress=False,
                       init_model=runs["state"][0])
    monkeypatch.undo()
    saved = PPO.load(str(runs["state"][0]), device="cpu").policy
    assert np.allclose(started["log_std"].numpy(), -1.25)
    assert not np.allclose(saved.log_std.detach().numpy(), -1.25)
    assert np.array_equal(started["mean_net"].numpy(), saved.action_net.weight.detach().numpy())


def test_init_log_std_out_of_range_names_the_key(tmp_path):
    config = write(tmp_path, TINY.format(obs_mode="state") + "  init_log_std: 5.0\n")
    with pytest.raises(ValueError, match="init_log_std"):
        load_hyperparameters(config)


def test_init_model_with_other_spaces_is_an_error(runs, tmp_path):
    import baselines.train as train_module

    config = write(tmp_path, TINY.format(obs_mode="sensors"))
    with pytest.raises(ValueError, match="other observation or action spaces"):
        train_module.train(config, out_dir=tmp_path / "x", progress=False,
                           init_model=runs["state"][0])


def test_train_finds_the_packaged_hyperparameter_files_by_name():
    """``uav-land train --config ppo_state`` from any install: the name resolves among the
    packaged configs (installed with uav_land_env), not against the working directory."""
    from baselines.ppo_config import hyperparameter_path, load_hyperparameters
    from uav_land_env.config import SCENARIO_DIR

    path = hyperparameter_path("ppo_state")
    assert path == SCENARIO_DIR.parent / "examples" / "ppo_state.yaml" and path.is_file()
    assert load_hyperparameters("ppo_state") == load_hyperparameters(path)
    with pytest.raises(ValueError, match=r"unknown hyperparameter file 'ppo_stat'.*ppo_state"):
        hyperparameter_path("ppo_stat")
    with pytest.raises(ValueError, match="does not exist"):
        load_hyperparameters("nowhere/ppo_state.yaml")


def test_batched_vec_env_trains_the_same_model_as_dummy(tmp_path):
    # The native vector env's adapter feeds PPO the same episodes as a DummyVecEnv, so the
    # same seed gives the same weights.
    pytest.importorskip("stable_baselines3", reason="PPO training needs the [rl] extra")
    import torch

    from baselines import train as train_module

    config = write(tmp_path, TINY.format(obs_mode="state"), "state.yaml")
    for vec_env in ("dummy", "batched"):
        with contextlib.redirect_stderr(io.StringIO()):
            path = train_module.train(config, out_dir=tmp_path / vec_env, seed=3, n_envs=2,
                                      vec_env=vec_env, progress=False)
        record = json.loads((path.parent / "training.json").read_text())
        assert record["vec_env"] == {"dummy": "DummyVecEnv", "batched": "BatchedVecEnv"}[vec_env]
    from stable_baselines3 import PPO

    a = PPO.load(tmp_path / "dummy" / "model.zip", device="cpu").policy.state_dict()
    b = PPO.load(tmp_path / "batched" / "model.zip", device="cpu").policy.state_dict()
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key
