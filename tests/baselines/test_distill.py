"""Teacher-student distillation (baselines.distill): files, DAgger schedule, the fit."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="distillation needs the [rl] extra")

import uav_land_env  # noqa: E402, F401
from baselines import distill as distill_module  # noqa: E402
from baselines import train as train_module  # noqa: E402
from baselines.action_fit import fit_action_mean  # noqa: E402
from baselines.normalization import normalized  # noqa: E402
from baselines.policy_loading import load_ppo_policy  # noqa: E402
from baselines.ppo_config import load_hyperparameters, ppo_kwargs  # noqa: E402
from baselines.training_envs import make_env, stage_env_kwargs  # noqa: E402

TINY = """\
MovingPadLanding-v0:
  n_timesteps: 64
  policy: MultiInputPolicy
  n_envs: 1
  normalize: "{{'norm_obs': True, 'norm_reward': True}}"
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16], activation_fn=nn.Tanh)"
  env_kwargs:
    obs_mode: {obs_mode}
    scenario: airborne_random
    action_scale: normalized
    max_episode_steps: 30
  eval_freq: 0
  checkpoint_freq: 0
"""


def _config(folder: Path, obs_mode: str) -> Path:
    path = folder / f"{obs_mode}.yaml"
    path.write_text(TINY.format(obs_mode=obs_mode))
    return path


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    root = tmp_path_factory.mktemp("teacher")
    model = train_module.train(_config(root, "state"), out_dir=root / "run", seed=3,
                               progress=False)
    return model, root


def test_distill_writes_a_student_that_evaluates_as_a_sensors_policy(teacher, tmp_path):
    model, root = teacher
    out = distill_module.distill(model, _config(root, "sensors"), tmp_path / "student",
                                 iterations=3, episodes_per_iteration=2, epochs=1,
                                 progress=False)
    assert out == tmp_path / "student" / "model.zip" and out.is_file()
    assert (out.parent / "vecnormalize.pkl").is_file()
    record = json.loads((out.parent / "distill.json").read_text())
    history = record["history"]
    assert [h["teacher_share"] for h in history] == [1.0, 0.5, 0.0]
    assert history[0]["student_episodes"] == 0 and history[2]["student_episodes"] == 2
    samples = [h["samples"] for h in history]
    assert samples[0] > 0 and samples == sorted(samples) and len(set(samples)) == 3
    env = gym.make("MovingPadLanding-v0", scenario="airborne_random", obs_mode="sensors")
    obs, _ = env.reset(seed=0)
    student = load_ppo_policy(out, env)
    assert student.obs_mode == "sensors"
    action, _ = student.predict(obs, deterministic=True)
    assert action.shape == (4,) and np.all(np.abs(action) <= env.action_space.high)
    env.close()


def test_the_fit_learns_the_labels(tmp_path):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    hp = load_hyperparameters(_config(tmp_path, "sensors"))
    kwargs = stage_env_kwargs(hp, hp["curriculum"][-1])
    holder = normalized(DummyVecEnv([lambda: make_env(kwargs)]), hp, training=True)
    student = PPO(hp["policy"], holder, device="cpu", seed=0, **ppo_kwargs(hp))
    env = make_env(kwargs)
    keys = list(env.observation_space.spaces)
    data_obs = {key: [] for key in keys}
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        for key in keys:
            data_obs[key].append(obs[key])
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    for key in holder.obs_rms:
        holder.obs_rms[key].update(np.stack(data_obs[key]))
    # A label the observation determines: the drone's height (normalised) on every axis.
    heights = np.stack(data_obs["drone_position_m"])[:, 2]
    labels = [np.full(4, np.tanh(h - heights.mean()), dtype=np.float32) for h in heights]
    optimizer = torch.optim.Adam(student.policy.parameters(), lr=3e-3)
    rng = np.random.default_rng(0)
    observations = holder.normalize_obs({key: np.stack(data_obs[key]) for key in keys})
    before = fit_action_mean(student.policy, optimizer, observations, np.stack(labels), 1, 64,
                             rng)
    after = fit_action_mean(student.policy, optimizer, observations, np.stack(labels), 60, 64,
                            rng)
    assert after < 0.2 * before
    holder.close()


def test_teacher_and_student_modes_are_checked(teacher, tmp_path):
    model, root = teacher
    with pytest.raises(ValueError, match="obs_mode"):
        distill_module.distill(model, _config(root, "state"), tmp_path / "x", iterations=1,
                               episodes_per_iteration=1, progress=False)
    sensors_model = train_module.train(_config(root, "sensors"), out_dir=root / "s", seed=1,
                                       progress=False)
    with pytest.raises(ValueError, match="obs_mode"):
        distill_module.distill(sensors_model, _config(root, "sensors"), tmp_path / "y",
                               iterations=1, episodes_per_iteration=1, progress=False)


def test_cli_reports_a_bad_teacher_with_exit_code_2(tmp_path, capsys):
    code = distill_module.main(["--teacher", str(tmp_path / "missing"), "--config",
                                str(_config(tmp_path, "sensors")), "--out", str(tmp_path / "o"),
                                "--iterations", "1", "--episodes", "1"])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_uav_land_distill_runs_and_reports_bad_input(teacher, tmp_path, capsys):
    from baselines.cli import main

    model, root = teacher
    assert main(["distill", "--teacher", str(model), "--config", str(_config(root, "sensors")),
                 "--out", str(tmp_path / "cli"), "--iterations", "1", "--episodes", "1",
                 "--epochs", "1"]) == 0
    assert (tmp_path / "cli" / "model.zip").is_file()
    assert "uav-land evaluate --policy ppo:" in capsys.readouterr().out
    assert main(["distill", "--teacher", str(model), "--config", str(_config(root, "state")),
                 "--out", str(tmp_path / "bad")]) == 2
    assert "obs_mode" in capsys.readouterr().err
