"""RL Baselines3 Zoo trains on the env from the shipped hyperparameter file, as it is."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.ppo_config import LEARNER_WRAPPER, load_hyperparameters

ROOT = Path(__file__).resolve().parents[2]
ZOO_FILE = ROOT / "configs" / "zoo" / "ppo.yml"


def test_the_project_reads_the_zoo_file_too(tmp_path: Path) -> None:
    hp = load_hyperparameters(ZOO_FILE)
    # No env_kwargs: the registered env's defaults, as the zoo builds it.
    assert hp["env_kwargs"]["obs_mode"] == "sensors"
    assert hp["env_kwargs"]["action_scale"] == "physical"
    assert hp["env_kwargs"]["learner_observation"]  # from env_wrapper
    other = tmp_path / "other.yml"
    other.write_text(ZOO_FILE.read_text().replace(LEARNER_WRAPPER, "gymnasium.wrappers.X"))
    with pytest.raises(ValueError, match="env_wrapper must be 'uav_land_env.wrappers"):
        load_hyperparameters(other)


def test_rl_zoo_trains_and_evaluates_from_the_shipped_file(tmp_path: Path) -> None:
    # Not imported here: importing rl_zoo3 patches gymnasium's TimeLimit for the whole
    # process (it adds info["TimeLimit.truncated"]), which would leak into later tests.
    if importlib.util.find_spec("rl_zoo3") is None:
        pytest.skip("RL Zoo is in the dev extra: pip install -e '.[dev]'")
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo",
               "--env", "MovingPadLanding-v0", "--gym-packages", "uav_land_env",
               "-conf", str(ZOO_FILE), "-n", "2048", "--eval-freq", "1024",
               "--eval-episodes", "1", "-f", str(tmp_path), "--seed", "0",
               "--n-eval-envs", "1"]
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    # It trained, evaluated (the eval env is the same env: no KeyError) and saved.
    assert "total_timesteps | 2048" in result.stdout
    assert "eval/" in result.stdout
    run = tmp_path / "ppo" / "MovingPadLanding-v0_1"
    assert (run / "MovingPadLanding-v0.zip").is_file()
    assert (run / "MovingPadLanding-v0" / "vecnormalize.pkl").is_file()
