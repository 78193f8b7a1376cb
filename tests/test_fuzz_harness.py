"""The fuzz benchmark's harness (benchmarks/fuzz.py): a few short episodes pass, the draw
is reproducible, and a broken step is reported with a reproducer that replays."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import fuzz  # noqa: E402
from uav_land_env.env import MovingPadLandingEnv  # noqa: E402

CHEAP_MODES = ("state", "sensors")
REPRODUCER_KEYS = {"scenario", "overrides", "obs_mode", "tag_source", "reset_seed",
                   "action_seed", "max_steps", "step", "error", "replay"}


@pytest.mark.parametrize("episode", range(3))
def test_short_episodes_report_no_failure(episode, tmp_path):
    result = fuzz.fuzz_episode(0, episode, 20, tmp_path, obs_modes=CHEAP_MODES)
    assert result.failure is None, result.failure
    assert result.spec.obs_mode in CHEAP_MODES
    assert 1 <= result.steps <= 20
    assert not list(tmp_path.iterdir())


def test_the_draw_depends_only_on_seed_and_episode():
    first, rejections, _ = fuzz.draw_episode(3, 7, 20)
    again, rejections_again, _ = fuzz.draw_episode(3, 7, 20)
    assert first == again and rejections == rejections_again
    assert fuzz.draw_episode(3, 8, 20)[0] != first


def test_numpy_scalar_overrides_survive_the_reproducer():
    spec = fuzz.EpisodeSpec("circle", {"rover.speed_mps": float(np.float32(1.3))}, "state",
                            "geometric", 1, 2, 20, {"rover.speed_mps": "float32"})
    value = spec.typed_overrides()["rover.speed_mps"]
    assert type(value) is np.float32 and value == np.float32(1.3)


def test_a_nan_observation_is_a_failure_with_a_reproducer_that_replays(tmp_path, monkeypatch):
    original_step = MovingPadLandingEnv.step

    def step_with_nan(self, action):
        obs, reward, terminated, truncated, info = original_step(self, action)
        if self._steps == 3:
            obs = {k: v.copy() for k, v in obs.items()}
            obs[next(iter(obs))][0] = np.nan
        return obs, reward, terminated, truncated, info

    monkeypatch.setattr(MovingPadLandingEnv, "step", step_with_nan)
    result = fuzz.fuzz_episode(0, 0, 20, tmp_path, obs_modes=CHEAP_MODES)
    assert result.failure is not None
    assert result.failure["stage"] == "step" and result.failure["step"] == 3
    assert "not finite" in result.failure["error"]
    path = tmp_path / "fuzz_0_0.json"
    record = json.loads(path.read_text())
    assert REPRODUCER_KEYS <= set(record) and record["step"] == 3
    assert "--replay" in record["replay"]

    again = fuzz.replay(path)
    assert again.failure == result.failure
    assert fuzz.main(["--replay", str(path)]) == 1

    monkeypatch.setattr(MovingPadLandingEnv, "step", original_step)
    fixed = fuzz.replay(path)
    assert fixed.failure is None and fixed.steps >= 3
    assert fuzz.main(["--replay", str(path)]) == 0
