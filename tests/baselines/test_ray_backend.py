"""Evaluation on Ray: the same records as the local backend, retried chunks, clear errors."""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from baselines.evaluate import evaluate  # noqa: E402
from baselines.ray_backend import evaluate_on_ray  # noqa: E402


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _comparable(record) -> dict:
    fields = dataclasses.asdict(record)
    fields.pop("compute_per_step_ms")  # a timing, not a result
    return fields


def test_records_equal_the_local_backends(local_ray):
    jobs = [("reference", "seed_straight", 3, 0), ("reference", "stop_and_go", 2, 5),
            ("random", "seed_straight", 2, 0)]
    on_ray = evaluate_on_ray(jobs, episodes_per_task=2, progress=False)
    for (policy, scenario, episodes, first), (records, seconds) in zip(jobs, on_ray,
                                                                        strict=True):
        local = evaluate(policy, scenario, episodes, first, progress=False)
        assert [_comparable(r) for r in records] == [_comparable(r) for r in local]
        assert seconds > 0.0


def _task_workers() -> list[int]:
    """PIDs of Ray workers now running an evaluation task (Ray titles them by the task)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if cmdline.startswith(b"ray::fly_chunk"):
                pids.append(int(entry.name))
    return pids


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds Ray's workers through /proc")
def test_a_killed_worker_loses_nothing_and_counts_nothing_twice(local_ray):
    jobs = [("reference", "seed_straight", 6, 0)]
    result: dict = {}

    def sweep() -> None:
        result["out"] = evaluate_on_ray(jobs, episodes_per_task=3, progress=False)

    thread = threading.Thread(target=sweep)
    thread.start()
    killed = None
    deadline = time.monotonic() + 60.0
    while killed is None and time.monotonic() < deadline and thread.is_alive():
        pids = _task_workers()
        if pids:
            killed = pids[0]
            os.kill(killed, signal.SIGKILL)  # mid-chunk: its episodes must be flown again
        time.sleep(0.02)
    thread.join(timeout=300)
    assert killed is not None, "no Ray worker was seen running a task"
    (records, _), = result["out"]
    assert [r.seed for r in records] == list(range(6))  # each seed once, in order
    local = evaluate("reference", "seed_straight", 6, 0, progress=False)
    assert [_comparable(r) for r in records] == [_comparable(r) for r in local]


def test_an_evaluation_error_is_raised_not_retried(local_ray, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("rover:\n  speed_mps: -1.0\n")
    with pytest.raises(ValueError, match="speed_mps"):
        evaluate_on_ray([("reference", str(bad), 1, 0)], progress=False)


def test_the_cli_runs_on_ray_and_refuses_an_address_without_it(local_ray, tmp_path, capsys):
    from baselines.cli import main

    assert main(["evaluate", "--policy", "reference", "--scenario", "seed_straight",
                 "--episodes", "2", "--backend", "ray", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "evaluation.json").is_file()
    assert main(["evaluate", "--policy", "reference", "--address", "10.0.0.1:6379",
                 "--out", str(tmp_path)]) == 2
    assert "--address names a Ray cluster; add --backend ray" in capsys.readouterr().err
