"""The evaluation protocol and the uav-land CLI."""

import csv
import json
import subprocess
import sys

import pytest

from baselines.cli import main
from baselines.evaluate import episode_seeds, evaluate, summarize, wilson_interval


def test_wilson_interval_known_values():
    # Reference values (Wilson score interval, z = 1.96).
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(95, 100) == pytest.approx((0.8882, 0.9785), abs=1e-4)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)


def test_seed_list_and_bad_counts():
    assert episode_seeds(3, 5) == [5, 6, 7]
    with pytest.raises(ValueError, match="episodes"):
        episode_seeds(0)
    with pytest.raises(ValueError, match="seed"):
        episode_seeds(2, -1)


def test_reference_and_random_share_the_protocol():
    reference = evaluate("reference", "seed_straight", episodes=2, progress=False)
    random = evaluate("random", "seed_straight", episodes=2, progress=False)
    assert [r.seed for r in reference] == [r.seed for r in random] == [0, 1]
    assert all(r.outcome == "landed" for r in reference)
    assert all(r.outcome != "landed" for r in random)
    summary = summarize(reference)
    assert summary["success_rate"] == 1.0 and summary["touchdown_error_median_m"] < 0.05
    assert summary["success_rate_wilson95"] == pytest.approx(list(wilson_interval(2, 2)))


def test_reference_policy_names():
    import gymnasium as gym

    from baselines.evaluate import make_policy
    from controllers.reference_policy import ReferencePolicyConfig

    env = gym.make("MovingPadLanding-v0", scenario="seed_straight")
    try:
        default = make_policy("reference", env).config
        assert default.predict_pad_turn and default.touchdown_velocity_gate
        assert default.tilt_aware_gear
        # The name it had while it was opt-in is the same policy.
        assert make_policy("reference:pad_motion", env).config == default
        seed = make_policy("reference:constant_velocity", env).config
        assert not (seed.predict_pad_turn or seed.touchdown_velocity_gate or seed.tilt_aware_gear)
        assert seed.mpc.velocity_lag_s == 0.0
        fast = make_policy("reference:fast_descent", env).config
        assert fast == ReferencePolicyConfig.fast_descent_model() != default
        with pytest.raises(ValueError, match="reference:constant_velocity"):
            make_policy("reference:fast", env)
    finally:
        env.close()


def test_cli_evaluate_writes_well_formed_files(tmp_path, capsys):
    code = main(["evaluate", "--episodes", "2", "--policy", "random", "--out", str(tmp_path)])
    assert code == 0
    payload = json.loads((tmp_path / "evaluation.json").read_text())
    assert payload["summaries"][0]["episodes"] == 2
    assert len(payload["episodes"]) == 2
    with (tmp_path / "evaluation.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["seed"]) for r in rows] == [0, 1]
    assert "| random | seed_straight | 2 |" in (tmp_path / "evaluation.md").read_text()
    assert "success %" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--episodes", "0"],
        ["evaluate", "--policy", "magic"],
        ["evaluate", "--scenario", "nowhere"],
        ["evaluate", "--policy", "ppo:/no/such/model.zip"],
        ["evaluate", "--seed", "-3"],
        ["frobnicate"],
    ],
)
def test_bad_cli_input_exits_2_with_a_message(argv):
    result = subprocess.run([sys.executable, "-m", "baselines.cli", *argv],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert "error" in result.stderr


def test_every_cli_command_writes_under_runs_by_default():
    """The tracked results/ are the benchmarks' to write: a CLI run with no --out must not
    overwrite them."""
    import argparse

    from baselines.cli import build_parser
    from baselines.video import run_video  # noqa: F401  (the video default is computed)

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    defaults = {}
    for name, command in sub.choices.items():
        for action in command._actions:
            if "--out" in action.option_strings:
                defaults[name] = action.default
    assert {"evaluate", "compare", "plots", "video", "train", "imitate"} <= set(defaults)
    for name, default in defaults.items():
        assert default is None or str(default).startswith("runs/"), (name, default)
    video_help = next(a.help for a in sub.choices["video"]._actions
                      if "--out" in a.option_strings)
    assert "runs/videos/" in video_help
