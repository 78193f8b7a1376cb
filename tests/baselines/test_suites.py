"""Evaluation suites: shipped files load, bad files fail with the file and key named."""

from __future__ import annotations

import re

import pytest

from baselines.cli import main
from baselines.suites import available_suites, load_suite
from uav_land_env import available_scenarios


def test_standard_suite_lists_every_shipped_mission_scenario():
    suite = load_suite("standard")
    # Every scenario but the RL-curriculum start (airborne_random is not an evaluation task).
    expected = set(available_scenarios()) - {"airborne_random"}
    assert set(suite.scenarios) == expected
    assert suite.description


def test_every_shipped_suite_loads():
    assert {"standard", "smoke"} <= set(available_suites())
    for name in available_suites():
        assert load_suite(name).scenarios


@pytest.mark.parametrize(("text", "message"), [
    ("scenarios: []\n", "non-empty list"),
    ("scenarios: [seed_straight, nowhere]\n", "scenarios[1]: unknown scenario 'nowhere'"),
    ("scenarios: [seed_straight, seed_straight]\n", "twice"),
    ("scenario: [seed_straight]\n", "unknown key(s) 'scenario'"),
    ("scenarios: [1]\n", "scenarios[0] must be a scenario name"),
    ("scenarios: [a\n", "malformed YAML"),
])
def test_bad_suite_files_name_the_problem(tmp_path, text, message):
    path = tmp_path / "suite.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(message)):
        load_suite(path)


def test_unknown_suite_suggests_a_name():
    with pytest.raises(ValueError, match="Did you mean 'standard'"):
        load_suite("standrd")


def test_cli_suite_and_scenario_are_exclusive_and_bad_names_exit_2(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--suite", "smoke", "--scenario", "seed_straight"])
    assert exit_info.value.code == 2
    assert main(["evaluate", "--suite", "nope"]) == 2
    assert "unknown suite 'nope'" in capsys.readouterr().err


def test_cli_evaluates_a_suite(tmp_path, capsys):
    assert main(["evaluate", "--suite", "smoke", "--policy", "random", "--episodes", "1",
                 "--out", str(tmp_path)]) == 0
    table = capsys.readouterr().out
    assert "seed_straight" in table and "| random | random |" in table
