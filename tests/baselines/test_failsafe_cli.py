"""The CLI fails before the work, never after it (issue 14, item 4): every user error exits
2 with one line, ``uav-land <cmd>: error: ...``, before any episode is flown."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import pytest

import baselines.evaluate
import baselines.plots
import baselines.video
from baselines.cli import main
from baselines.evaluate import write_evaluation


@pytest.fixture
def no_episode(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a subcommand starts flying: its errors must come first."""
    def flown(*args, **kwargs):
        raise AssertionError("an episode ran before the error")

    monkeypatch.setattr(gymnasium, "make", flown)  # smoke, video
    monkeypatch.setattr(baselines.evaluate, "evaluate", flown)
    monkeypatch.setattr(baselines.plots, "record_episode", flown)
    monkeypatch.setattr(baselines.video, "run_logged_episode", flown)


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "afile"
    path.write_text("not a folder\n")
    return path


def exit_code(argv: list[str]) -> int:
    """``main``'s exit status, whether it returns it or argparse raises SystemExit."""
    try:
        return main(argv)
    except SystemExit as stop:
        return stop.code


def one_error_line(capsys: pytest.CaptureFixture, command: str) -> str:
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"uav-land {command}: error: ")
    return lines[0]


@pytest.mark.parametrize(("command", "argv", "message"), [
    ("evaluate", ["--policy", "random", "--out", "{file}/sub"],
     "--out '{file}/sub' cannot be created: '{file}' is a file, not a folder"),
    ("evaluate", ["--policy", "random", "--out", "{file}"],
     "--out '{file}' exists and is not a folder"),
    ("plots", ["--out", "{file}/sub"], "--out '{file}/sub' cannot be created"),
    ("video", ["--out", "{file}/sub/v.mp4"], "'{file}/sub' cannot be created"),
])
def test_an_output_path_that_cannot_be_written_fails_before_any_episode(
        command: str, argv: list[str], message: str, a_file: Path, no_episode: None,
        capsys: pytest.CaptureFixture) -> None:
    argv = [a.format(file=a_file) for a in argv]
    assert exit_code([command, *argv]) == 2
    assert message.format(file=a_file) in one_error_line(capsys, command)


def test_an_output_file_that_is_a_folder_fails_before_any_episode(
        tmp_path: Path, no_episode: None, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "evaluation.csv").mkdir()
    assert exit_code(["evaluate", "--out", str(tmp_path)]) == 2
    assert "evaluation.csv' is a folder" in one_error_line(capsys, "evaluate")


@pytest.mark.parametrize("name", ["../../x", "sub/x", "..", ".", "", "a\\b"])
def test_a_name_with_a_folder_is_refused(name: str, tmp_path: Path, no_episode: None,
                                         capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "a" / "b"
    assert exit_code(["evaluate", "--out", str(out), "--name", name]) == 2
    assert "argument --name" in one_error_line(capsys, "evaluate")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="name must be a file name without a folder"):
        write_evaluation([], [], out, name)


@pytest.mark.parametrize(("command", "argv", "message"), [
    ("evaluate", ["--episodes", "1e100"], "argument --episodes: expected a number of "
                                          "episodes in [1, 1,000,000], got 1e100"),
    ("evaluate", ["--episodes", "1" + "0" * 400], "argument --episodes"),
    ("evaluate", ["--episodes", "1e400"], "argument --episodes"),
    ("smoke", ["--episodes", "1e100"], "argument --episodes"),
    ("smoke", ["--seed", "-1"], "argument --seed: expected an integer >= 0, got -1"),
    ("evaluate", ["--seed", "-3"], "argument --seed"),
])
def test_bad_numbers_exit_2_with_one_line(command: str, argv: list[str], message: str,
                                          no_episode: None,
                                          capsys: pytest.CaptureFixture) -> None:
    assert exit_code([command, *argv]) == 2
    assert message in one_error_line(capsys, command)


def test_every_scenario_is_checked_before_the_first(tmp_path: Path, no_episode: None,
                                                    capsys: pytest.CaptureFixture) -> None:
    argv = ["evaluate", "--scenario", "seed_straight", "--scenario", "nowhere",
            "--out", str(tmp_path)]
    assert exit_code(argv) == 2
    assert "unknown scenario 'nowhere'" in one_error_line(capsys, "evaluate")


def test_a_multi_line_yaml_error_is_one_line(tmp_path: Path, no_episode: None,
                                             capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "twice.yaml"
    bad.write_text("rover: {}\nrover: {}\n")
    assert exit_code(["evaluate", "--scenario", str(bad), "--out", str(tmp_path)]) == 2
    assert "duplicate key 'rover'" in one_error_line(capsys, "evaluate")


def test_good_outputs_are_not_created_by_the_check(tmp_path: Path, monkeypatch,
                                                   capsys: pytest.CaptureFixture) -> None:
    # The check creates nothing: a run that fails on its scenario leaves no empty folder.
    out = tmp_path / "new" / "eval"
    assert exit_code(["evaluate", "--scenario", "nowhere", "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()
    capsys.readouterr()
    assert exit_code(["evaluate", "--policy", "random", "--episodes", "1",
                      "--out", str(out), "--name", "run1"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["run1.csv", "run1.json", "run1.md"]
