"""Every example runs as written (short settings), and says what it did."""

from __future__ import annotations

from pathlib import Path

import pytest

from baselines.examples import custom_scenario, evaluate_own_policy, record_video


def test_custom_scenario_lands(capsys: pytest.CaptureFixture) -> None:
    assert custom_scenario.main(["--seed", "0"]) == 0
    assert capsys.readouterr().out.startswith("landed after")


def test_evaluate_own_policy(capsys: pytest.CaptureFixture) -> None:
    assert evaluate_own_policy.main(["--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("seed_straight: success") and "landed" in out


def test_train_sb3_then_the_protocol(capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("stable_baselines3")
    from baselines.examples import train_sb3

    assert train_sb3.main(["--timesteps", "1024", "--episodes", "1"]) == 0
    assert capsys.readouterr().out.startswith("after 1024 steps: success")


def test_record_video(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "example.mp4"
    assert record_video.main(["--out", str(out), "--max-steps", "10"]) == 0
    assert out.stat().st_size > 0 and "wrote" in capsys.readouterr().out
