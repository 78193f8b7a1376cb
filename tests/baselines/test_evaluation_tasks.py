"""Evaluation sweeps in seed chunks and local worker processes (`uav-land evaluate --workers`)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from baselines.cli import main
from baselines.evaluate import evaluate
from baselines.evaluation_tasks import evaluate_in_processes, plan_tasks


def _comparable(record) -> dict:
    fields = dataclasses.asdict(record)
    fields.pop("compute_per_step_ms")  # a timing, not a result
    return fields


def test_tasks_are_chunks_of_consecutive_seeds_and_random_stays_whole():
    tasks = plan_tasks([("reference", "circle", 5, 10), ("random", "circle", 5, 0)], 2)
    assert tasks == [(0, "reference", "circle", 10, 2), (0, "reference", "circle", 12, 2),
                     (0, "reference", "circle", 14, 1), (1, "random", "circle", 0, 5)]
    with pytest.raises(ValueError, match="episodes_per_task must be a positive integer"):
        plan_tasks([("reference", "circle", 5, 0)], 0)


def test_worker_processes_give_the_serial_records_in_seed_order():
    jobs = [("reference", "seed_straight", 3, 4), ("random", "stop_and_go", 2, 0)]
    flown = evaluate_in_processes(jobs, workers=2, episodes_per_task=2, progress=False)
    for (policy, scenario, episodes, first), (records, seconds) in zip(jobs, flown,
                                                                        strict=True):
        serial = evaluate(policy, scenario, episodes, first, progress=False)
        assert [_comparable(r) for r in records] == [_comparable(r) for r in serial]
        assert seconds > 0.0
    assert [r.seed for r in flown[0][0]] == [4, 5, 6]


def test_a_failing_task_stops_the_sweep_with_its_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("rover:\n  speed_mps: -1.0\n")
    with pytest.raises(ValueError, match="speed_mps"):
        evaluate_in_processes([("reference", str(bad), 1, 0)], workers=2, progress=False)
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        evaluate_in_processes([("reference", "seed_straight", 1, 0)], workers=0)


def test_the_cli_flies_with_workers_and_writes_the_serial_results(tmp_path, capsys):
    argv = ["evaluate", "--scenario", "seed_straight", "--episodes", "3", "--seed", "2"]
    assert main([*argv, "--workers", "2", "--episodes-per-task", "1",
                 "--out", str(tmp_path / "pool")]) == 0
    assert main([*argv, "--out", str(tmp_path / "serial")]) == 0
    pool, serial = (json.loads((tmp_path / name / "evaluation.json").read_text())
                    for name in ("pool", "serial"))
    for episodes in (pool["episodes"], serial["episodes"]):
        for episode in episodes:
            episode.pop("compute_per_step_ms")
    assert pool["episodes"] == serial["episodes"]
    assert [e["seed"] for e in pool["episodes"]] == [2, 3, 4]
    capsys.readouterr()
    assert main(["evaluate", "--backend", "ray", "--address", "10.0.0.1:6379",
                 "--workers", "2", "--out", str(tmp_path / "ray")]) == 2
    assert "--workers sizes a local Ray" in capsys.readouterr().err
