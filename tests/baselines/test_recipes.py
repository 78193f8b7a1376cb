"""Hyperparameter inheritance (base:), agent recipes and uav-land reproduce, and PPO policies
on the learner observation."""

from __future__ import annotations

import hashlib
import json
import sys
import types
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401
from baselines.cli import main
from baselines.ppo_config import load_hyperparameters, read_hyperparameter_file
from baselines.recipes import available_recipes, load_recipe, plan_recipe, run_recipe

REPO = Path(__file__).resolve().parents[2]

TINY = """\
MovingPadLanding-v0:
  n_timesteps: 128
  policy: MultiInputPolicy
  n_envs: 1
  normalize: {{norm_obs: true, norm_reward: true, clip_obs: 10.0}}
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16], activation_fn=nn.Tanh)"
  env_kwargs:
    obs_mode: {obs_mode}
    scenario: airborne_random
    action_scale: normalized
    overrides: {{reward.crash_penalty: 10.0, reward.time_penalty: 0.02}}
    max_episode_steps: 30
  curriculum:
    - {{start_timesteps: 0, scenario: airborne_random}}
    - {{start_timesteps: 64, scenario: random}}
  eval_freq: {eval_freq}
  n_eval_episodes: 1
  checkpoint_freq: 0
  init_log_std: -2.0
"""

CHILD = """\
MovingPadLanding-v0:
  base: {base}
  learning_rate: !!float 1e-4
  init_log_std: null
  normalize: {clip_obs: 5.0}
  env_kwargs:
    overrides: {reward.time_penalty: 0.05, reward.smoothness_weight: 0.01}
  curriculum:
    - {start_timesteps: 0, scenario: seed_straight}
"""


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _tiny(folder: Path, name: str = "tiny.yaml", obs_mode: str = "state",
          eval_freq: int = 0) -> Path:
    return _write(folder / name, TINY.format(obs_mode=obs_mode, eval_freq=eval_freq))


# ----------------------------------------------------------------------------- base:
def test_base_merges_mappings_and_replaces_lists_and_scalars(tmp_path):
    _tiny(tmp_path / "parts")
    child = _write(tmp_path / "parts" / "child.yaml", CHILD.replace("{base}", "tiny.yaml"))
    base, hp = load_hyperparameters(tmp_path / "parts" / "tiny.yaml"), load_hyperparameters(child)
    assert hp["learning_rate"] == 1e-4 and "learning_rate" not in base  # added
    assert base["init_log_std"] == -2.0 and "init_log_std" not in hp  # null removes it
    # Mappings merge key by key, recursively ...
    assert hp["normalize"]["clip_obs"] == 5.0 and hp["normalize"]["norm_reward"] is True
    assert hp["env_kwargs"]["overrides"] == {"reward.crash_penalty": 10.0,
                                             "reward.time_penalty": 0.05,
                                             "reward.smoothness_weight": 0.01}
    assert hp["env_kwargs"]["max_episode_steps"] == 30
    # ... lists are replaced (one stage, not two), so are scalars.
    assert [s["scenario"] for s in hp["curriculum"]] == ["seed_straight"]
    assert hp["curriculum"][0]["overrides"]["reward.time_penalty"] == 0.05
    assert hp["policy_kwargs"] == base["policy_kwargs"] == {"net_arch": [16],
                                                             "activation_fn": "Tanh"}
    # The resolved document is a plain file (no base key) that loads the same.
    plain = _write(tmp_path / "elsewhere" / "plain.yaml",
                   json.dumps(read_hyperparameter_file(child)))
    assert load_hyperparameters(plain) == hp


def test_base_chains_resolve_through_several_files(tmp_path):
    _tiny(tmp_path)
    _write(tmp_path / "b.yaml", "MovingPadLanding-v0:\n  base: tiny.yaml\n  n_epochs: 3\n")
    _write(tmp_path / "sub" / "c.yaml", "MovingPadLanding-v0:\n  base: ../b.yaml\n"
                                        "  n_timesteps: 256\n")
    hp = load_hyperparameters(tmp_path / "sub" / "c.yaml")
    assert (hp["n_epochs"], hp["n_timesteps"], hp["n_steps"]) == (3, 256, 64)


def test_a_base_cycle_names_the_files(tmp_path):
    _write(tmp_path / "a.yaml", "MovingPadLanding-v0:\n  base: b.yaml\n  n_epochs: 2\n")
    _write(tmp_path / "b.yaml", "MovingPadLanding-v0:\n  base: a.yaml\n  n_epochs: 3\n")
    with pytest.raises(ValueError, match=r"cycle: \S*a\.yaml -> \S*b\.yaml -> \S*a\.yaml"):
        load_hyperparameters(tmp_path / "a.yaml")


@pytest.mark.parametrize(("text", "match"), [
    ("MovingPadLanding-v0:\n  base: missing.yaml\n",
     r"child\.yaml: its base '\S*missing\.yaml' does not exist"),
    ("MovingPadLanding-v0:\n  base: 3\n", r"base must be the path of the file to inherit"),
    ("MovingPadLanding-v0:\n  base: tiny.yaml\n  n_step: 3\n",
     r"unknown key\(s\) 'n_step' \(did you mean 'n_steps'"),
])
def test_bad_bases_are_named(tmp_path, text, match):
    _tiny(tmp_path)
    with pytest.raises(ValueError, match=match):
        load_hyperparameters(_write(tmp_path / "child.yaml", text))


# ----------------------------------------------------------------------------- shipped recipes
#: Standard-suite scenarios a shipped student's recipe does not train or select on yet.
NOT_YET_IN_THE_STUDENTS = {
    "ppo_state": set(),
    "ppo_sensors": set(),
}

@pytest.mark.parametrize("agent", ["ppo_state", "ppo_sensors"])
def test_shipped_recipes_are_one_imitation_over_the_whole_suite(agent):
    from baselines.imitation_config import load_imitation_config
    from baselines.suites import load_suite

    recipe = load_recipe(agent)
    assert agent in available_recipes()
    assert recipe.model_dir == f"results/models/{agent}"
    assert [(p.name, p.kind) for p in recipe.parts] == [("imitate", "imitate")]
    config = load_imitation_config(recipe.parts[0].config)
    assert config.obs_mode == agent.removeprefix("ppo_")
    # The mixture covers every scenario of the standard suite, and the checkpoint is
    # selected on all of them (NOT_YET_IN_THE_STUDENTS names any a shipped agent lacks).
    suite = set(load_suite("standard").scenarios) - NOT_YET_IN_THE_STUDENTS[agent]
    assert suite <= {c.scenario for c in config.components}
    assert set(config.selection_scenarios) == suite
    # The shipped model is this recipe's: its record names the recipe's config, or (a
    # run that read a copy of it) the recipe config's bytes.
    record = json.loads((REPO / recipe.model_dir / "imitate.json").read_text())
    recipe_config = f"configs/ppo/{agent}/imitate.yaml"
    if record["config_path"] != recipe_config:
        shipped = record["shipped_as"]
        assert shipped["config_path"] == recipe_config
        digest = hashlib.sha256((REPO / recipe_config).read_bytes()).hexdigest()
        assert shipped["config_sha256"] == digest == record.get("config_sha256", digest)
    assert record["obs_mode"] == config.obs_mode


def test_dry_run_prints_the_command(capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["reproduce", "ppo_sensors", "--dry-run", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    steps = [line for line in lines if line[:2] == "1."]
    assert len(steps) == 1 and steps[0].startswith("1. imitate")
    assert "uav-land imitate --config configs/ppo/ppo_sensors/imitate.yaml" in steps[0]
    assert not out.exists()  # a dry run writes nothing
    assert main(["reproduce", "ppo_state", "--dry-run", "--timesteps-scale", "0.01"]) == 0
    assert "--episodes 1 " in capsys.readouterr().out


def test_reproduce_lists_the_recipes_and_rejects_unknown_agents(capsys):
    assert main(["reproduce", "--list"]) == 0
    listed = capsys.readouterr().out
    assert "ppo_state " in listed and "results/models/ppo_sensors" in listed
    assert main(["reproduce", "ppo_stat"]) == 2
    err = capsys.readouterr().err
    assert "unknown agent 'ppo_stat'" in err and "Did you mean 'ppo_state'" in err
    assert "Available: ppo_sensors, ppo_state" in err
    assert main(["reproduce"]) == 2
    assert "name an agent" in capsys.readouterr().err


# ----------------------------------------------------------------------------- validation
RECIPE = """\
description: A test recipe.
model_dir: results/models/test
parts:
  - {name: first, kind: train, config: tiny.yaml, output: best}
  - {name: second, kind: train, config: second.yaml, n_envs: 1, vec_env: dummy, seed: 2}
"""


def _recipe(folder: Path, text: str = RECIPE, eval_freq: int = 64) -> Path:
    _tiny(folder, eval_freq=eval_freq)
    _write(folder / "second.yaml", "MovingPadLanding-v0:\n  base: tiny.yaml\n"
                                   "  learning_rate: !!float 1e-4\n  init_log_std: null\n"
                                   "  eval_freq: 0\n")
    _write(folder / "recipe.yaml", text)
    return folder


def test_dry_run_of_a_chain_starts_each_part_from_the_one_before(tmp_path, capsys):
    folder = _recipe(tmp_path / "r")
    out = tmp_path / "out"
    assert main(["reproduce", str(folder), "--dry-run", "--out", str(out)]) == 0
    steps = [line for line in capsys.readouterr().out.splitlines() if line[:2] in ("1.", "2.")]
    assert [s.split(" (")[0] for s in steps] == ["1. first", "2. second"]
    assert "--init-model" not in steps[0]
    assert f"--init-model {out}/first/best/best_model.zip" in steps[1]
    assert not out.exists()  # a dry run writes nothing


@pytest.mark.parametrize(("old", "new", "match"), [
    ("kind: train, config: second", "kind: fly, config: second",
     r"parts\[1\] \(second\)\.kind must be one of train, distill, imitate, got 'fly'"),
    ("config: second.yaml", "config: third.yaml",
     r"parts\[1\] \(second\)\.config: 'third.yaml' is not a file in the recipe folder"),
    ("{name: second, kind: train, ", "{kind: train, ", r"parts\[1\] needs 'name'"),
    ("n_envs: 1,", "n_env: 1,", r"unknown key\(s\) 'n_env' \(did you mean 'n_envs'"),
    ("output: best", "output: last", r"output must be one of final, best, got 'last'"),
    ("name: second", "name: first", r"part names must be unique .*repeated: first"),
    ("name: second", "name: ../up", r"\.name must be a folder name"),
    ("kind: train, config: second.yaml",
     "kind: distill, teacher: results/models/ppo_state, config: second.yaml",
     r"kind distill starts a new student .* must be the first part"),
    ("{name: first, kind: train, config: tiny.yaml, output: best}",
     "{name: first, kind: distill, config: tiny.yaml}", r"a distill part needs teacher"),
    ("vec_env: dummy", "vec_env: threads", r"vec_env must be one of 'subprocess', 'dummy'"),
    ("seed: 2", "seed: -1", r"seed must be an integer >= 0, got -1"),
    ("model_dir: results/models/test\n", "", r"missing required key 'model_dir'"),
    ("description: A test recipe.", "descripton: A test recipe.",
     r"unknown key\(s\) 'descripton' \(did you mean 'description'"),
    ("parts:\n", "parts: []\nold_parts:\n", r"unknown key\(s\) 'old_parts'"),
])
def test_recipe_errors_name_the_part_and_the_key(tmp_path, old, new, match):
    assert old in RECIPE
    folder = _recipe(tmp_path / "r", RECIPE.replace(old, new, 1))
    with pytest.raises(ValueError, match=match):
        load_recipe(folder)


def test_a_bad_part_config_is_named_through_the_recipe(tmp_path, capsys):
    folder = _recipe(tmp_path / "r")
    _write(folder / "second.yaml", "MovingPadLanding-v0:\n  base: tiny.yaml\n  gamma: 2.0\n")
    assert main(["reproduce", str(folder), "--dry-run"]) == 2
    assert "second.yaml: MovingPadLanding-v0.gamma must be a number in (0.0, 1.0]" in (
        capsys.readouterr().err)


def test_imitate_parts_are_dispatched_to_baselines_imitate(tmp_path, monkeypatch):
    """The imitate path without a real imitation: a stand-in module records the call."""
    calls = []

    def fake_imitate(config_path, out_dir, init_model=None, seed=0, iterations=None,
                     episodes_per_iteration=None, progress=True, command=None, workers=1):
        calls.append(dict(config=Path(config_path).name, init_model=init_model, seed=seed,
                          iterations=iterations, episodes=episodes_per_iteration,
                          command=command, workers=workers))
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "model.zip").write_bytes(b"student")
        (Path(out_dir) / "vecnormalize.pkl").write_bytes(b"stats")
        (Path(out_dir) / "imitate.json").write_text(json.dumps({"labelled_env_steps": 77}))
        return Path(out_dir) / "model.zip"

    monkeypatch.setitem(sys.modules, "baselines.imitate",
                        types.SimpleNamespace(imitate=fake_imitate))
    folder = tmp_path / "r"
    _write(folder / "imitate.yaml", (REPO / "configs/ppo/ppo_state/imitate.yaml").read_text())
    _write(folder / "recipe.yaml", "description: imitation only\nmodel_dir: results/models/x\n"
                                   "parts:\n  - {name: student, kind: imitate, "
                                   "config: imitate.yaml, iterations: 2, seed: 4}\n")
    recipe = load_recipe(folder)
    planned = plan_recipe(recipe, tmp_path / "out", timesteps_scale=0.05)
    assert planned[0].kwargs == {"iterations": 2, "seed": 4, "episodes": 5}  # 100 x 0.05
    assert planned[0].command.startswith("uav-land imitate --config ")
    model = run_recipe(recipe, tmp_path / "out", timesteps_scale=0.05, progress=False,
                       log=lambda _: None)
    assert calls == [dict(config="imitate.yaml", init_model=None, seed=4, iterations=2,
                          episodes=5, command=planned[0].command, workers=1)]
    assert model.read_bytes() == b"student"
    # --workers reaches the imitation part and its shown command.
    calls.clear()
    planned = plan_recipe(recipe, tmp_path / "out2", timesteps_scale=0.05, workers=2)
    assert planned[0].command.endswith("--workers 2 --out " + planned[0].command.split()[-1])
    run_recipe(recipe, tmp_path / "out2", timesteps_scale=0.05, progress=False,
               log=lambda _: None, workers=2)
    assert calls[0]["workers"] == 2
    assert (model.parent / "vecnormalize.pkl").read_bytes() == b"stats"
    record = json.loads((model.parent / "reproduce.json").read_text())
    assert record["parts"][0]["steps"] == 77 and (model.parent / "imitate.json").is_file()
    # An imitate part after another part is refused: it takes no --init-model.
    (folder / "recipe.yaml").write_text(
        (folder / "recipe.yaml").read_text() + "  - {name: again, kind: imitate, "
                                               "config: imitate.yaml}\n")
    with pytest.raises(ValueError, match=r"kind imitate starts a new student"):
        load_recipe(folder)


# ----------------------------------------------------------------------------- end to end
def test_reproduce_runs_a_two_part_recipe_and_chains_the_models(tmp_path, capsys):
    pytest.importorskip("stable_baselines3", reason="PPO training needs the [rl] extra")
    from baselines.policy_loading import load_ppo_policy

    folder = _recipe(tmp_path / "recipe")
    out = tmp_path / "out"
    assert main(["reproduce", str(folder), "--out", str(out), "--no-progress"]) == 0
    assert f"evaluate: uav-land evaluate --policy ppo:{out}" in capsys.readouterr().out
    record = json.loads((out / "reproduce.json").read_text())
    first, second = record["parts"]
    assert first["init_model"] is None
    assert first["output_model"] == str(out / "first" / "best" / "best_model.zip")
    # The second part started from the first part's hand-on model.
    assert second["init_model"] == first["output_model"]
    training = json.loads((out / "second" / "training.json").read_text())
    assert training["init_model"] == first["output_model"]
    assert training["seed"] == 2 and training["vec_env"] == "DummyVecEnv"
    assert training["command"] == second["command"]
    assert f"--init-model {out}/first/best/best_model.zip" in second["command"]
    assert training["config"]["learning_rate"] == 1e-4  # through base:
    assert [p["steps"] for p in record["parts"]] == [128, 128]
    assert all(p["wall_time_s"] > 0 for p in record["parts"])
    # The final model sits where --policy ppo:OUT finds it, with its statistics.
    for name in ("model.zip", "vecnormalize.pkl", "training.json"):
        assert (out / name).is_file(), name
    assert (out / "model.zip").read_bytes() == (out / "second" / "model.zip").read_bytes()
    env = gym.make("MovingPadLanding-v0", obs_mode="state", scenario="airborne_random")
    policy = load_ppo_policy(out, env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert policy.normalizer is not None and env.action_space.contains(action)
    env.close()


def test_a_best_part_without_evaluations_hands_on_its_final_model(tmp_path):
    pytest.importorskip("stable_baselines3", reason="PPO training needs the [rl] extra")
    folder = _recipe(tmp_path / "recipe", eval_freq=0)  # no evaluation: no best model
    notes = []
    run_recipe(load_recipe(folder), tmp_path / "out", timesteps_scale=0.5, progress=False,
               log=notes.append)
    record = json.loads((tmp_path / "out" / "reproduce.json").read_text())
    assert record["parts"][1]["init_model"] == str(tmp_path / "out" / "first" / "model.zip")
    assert [p["steps"] for p in record["parts"]] == [64, 64]  # 128 x 0.5
    assert any("has no best model" in note for note in notes)


# ----------------------------------------------------------------------------- learner models
LEARNER_KEYS = "[home_offset_m, drone_velocity_mps, tag_offset_m, pad_velocity_mps]"


def test_learner_observation_configs_check_keys_against_the_learner_space(tmp_path):
    pytest.importorskip("uav_land_env.wrappers")
    text = TINY.format(obs_mode="sensors", eval_freq=0).replace(
        "    max_episode_steps: 30", "    max_episode_steps: 30\n    learner_observation: true")
    hp = load_hyperparameters(_write(tmp_path / "a.yaml", text))
    assert hp["env_kwargs"]["learner_observation"] is True
    assert "tag_memory_offset_m" in hp["normalize"]["norm_obs_keys"]  # default: every key
    chosen = text.replace("clip_obs: 10.0", f"norm_obs_keys: {LEARNER_KEYS}")
    hp = load_hyperparameters(_write(tmp_path / "b.yaml", chosen))
    assert hp["normalize"]["norm_obs_keys"][0] == "home_offset_m"
    raw_key = text.replace("clip_obs: 10.0", "norm_obs_keys: [tag_position_m]")
    with pytest.raises(ValueError, match=r"norm_obs_keys \(learner observation of obs_mode "
                                         r"'sensors'\): unknown key\(s\) 'tag_position_m'"):
        load_hyperparameters(_write(tmp_path / "c.yaml", raw_key))
    with pytest.raises(ValueError, match=r"learner_observation must be true or false"):
        load_hyperparameters(_write(tmp_path / "d.yaml", text.replace(
            "learner_observation: true", "learner_observation: 1")))


@pytest.fixture(scope="module")
def learner_model(tmp_path_factory):
    pytest.importorskip("uav_land_env.wrappers")
    pytest.importorskip("stable_baselines3", reason="PPO training needs the [rl] extra")
    from baselines.train import train

    root = tmp_path_factory.mktemp("learner")
    text = TINY.format(obs_mode="sensors", eval_freq=0).replace(
        "    max_episode_steps: 30", "    max_episode_steps: 30\n    learner_observation: true")
    return train(_write(root / "learner.yaml", text), timesteps=64, out_dir=root / "run",
                 seed=0, progress=False)


def test_ppo_policy_turns_raw_observations_into_learner_features(learner_model):
    from baselines.policy_loading import load_ppo_policy, ppo_observation_mode
    from baselines.training_envs import make_vec_env
    from uav_land_env.wrappers import (
        LearnerObservation,
        heading_action_to_world,
        learner_obs_mode_of,
    )

    assert ppo_observation_mode(learner_model) == "sensors"
    raw_env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="airborne_random")
    wrapped = LearnerObservation(gym.make("MovingPadLanding-v0", obs_mode="sensors",
                                          scenario="airborne_random"))
    policy = load_ppo_policy(learner_model, raw_env)
    assert learner_obs_mode_of(policy.model.observation_space) == "sensors"
    assert policy.obs_mode == "sensors" and policy.learner_features is not None
    # Fed raw observations, the policy acts as the model does on the wrapper's features.
    for episode in range(2):
        raw, _ = raw_env.reset(seed=10 + episode)
        features, _ = wrapped.reset(seed=10 + episode)
        for step in range(12):
            start = np.array([step == 0]) if episode else None  # None: the first call starts
            action, _ = policy.predict(raw, episode_start=start, deterministic=True)
            expected, _ = policy.model.predict(policy.normalizer.normalize_obs(features),
                                               deterministic=True)
            heading = expected * raw_env.action_space.high  # the model acts in its heading
            world = heading_action_to_world(heading, wrapped.features.heading_yaw_rad)  # frame
            np.testing.assert_allclose(action, world, rtol=1e-5, atol=1e-6)
            raw, *_ = raw_env.step(action)
            features, *_ = wrapped.step(heading)
    # Batched: slot i restarts where episode_start[i] is true.
    first, _ = raw_env.reset(seed=10)
    batch = {k: np.stack([v, v]) for k, v in first.items()}
    fresh = load_ppo_policy(learner_model, raw_env)
    single, _ = fresh.predict(first, episode_start=np.array([True]), deterministic=True)
    actions, _ = policy.predict(batch, episode_start=np.array([True, True]),
                                deterministic=True)
    assert actions.shape == (2, 4)
    np.testing.assert_allclose(actions, np.stack([single, single]), rtol=1e-5)
    # An env that already gives the learner observation is used as it is.
    assert load_ppo_policy(learner_model, wrapped).learner_features is None
    # A VecEnv of raw envs: one feature stream per env, the control step from its config.
    venv = make_vec_env({"obs_mode": "sensors", "scenario": "airborne_random"}, 2, seed=0,
                        subprocess=False)
    on_venv = load_ppo_policy(learner_model, venv)
    assert len(on_venv.learner_features.slots) == 2
    assert on_venv.learner_features.control_dt_s == raw_env.unwrapped.config.sim.control_dt_s
    actions, _ = on_venv.predict(venv.reset(), episode_start=np.ones(2, dtype=bool),
                                 deterministic=True)
    assert actions.shape == (2, 4) and np.all(np.abs(actions) <= raw_env.action_space.high)
    venv.close()
    state_env = gym.make("MovingPadLanding-v0", obs_mode="state")
    with pytest.raises(ValueError, match=r"learner observation of obs_mode='sensors'.*"
                                         r"obs_mode='state'"):
        load_ppo_policy(learner_model, state_env)
    for env in (raw_env, wrapped, state_env):
        env.close()
