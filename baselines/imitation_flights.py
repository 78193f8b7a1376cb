"""DAgger's episodes flown in worker processes (``uav-land imitate --workers N``).

An iteration's episodes (and the selection's) are independent once the student is fixed:
each is a seeded env, the teacher and the student's deterministic action. :class:`FlightPool`
flies them in ``N`` processes, each with its own envs, teacher and copy of the student, and
returns the results in submission order, so the aggregated data, the fits and the selected
student are the ones a single process gives (``tests/baselines/test_imitate.py`` compares
the weights). The main process publishes the student after every fit: its policy weights
and observation statistics go to one file that the workers reload when its version changes.
"""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Flight:
    """One episode to fly: mixture scenario and overrides, seed, who flies, whether to
    label it with the teacher's actions."""

    scenario: str
    overrides: dict[str, Any]
    seed: int
    by_teacher: bool
    label: bool


# Worker-process state: the config's envs, teacher and student, and the weights' version.
_WORKER: dict[str, Any] = {}


def _init_worker(config_path: str, seed: int) -> None:
    import torch

    from baselines.imitate import Episodes, Student
    from baselines.imitation_config import load_imitation_config

    torch.set_num_threads(1)
    config = load_imitation_config(config_path)
    _WORKER.update(episodes=Episodes(config), student=Student(config, seed), version=None)


def _fly(job: tuple[str, int, Flight]) -> tuple:
    weights_path, version, flight = job
    if _WORKER["version"] != version:
        load_student(_WORKER["student"], Path(weights_path))
        _WORKER["version"] = version
    return _WORKER["episodes"].fly(flight.scenario, flight.overrides, flight.seed,
                                   _WORKER["student"], by_teacher=flight.by_teacher,
                                   label=flight.label)


def publish_student(student, path: Path) -> None:
    """Write the student's policy weights and observation statistics to ``path``."""
    import torch

    rms = {key: (stats.mean, stats.var, stats.count)
           for key, stats in student.holder.obs_rms.items()}
    torch.save({"policy": student.policy.state_dict(), "obs_rms": rms}, path)


def load_student(student, path: Path) -> None:
    """Load what :func:`publish_student` wrote into ``student`` (exact copies)."""
    import torch

    saved = torch.load(path, weights_only=False)
    student.policy.load_state_dict(saved["policy"])
    for key, (mean, var, count) in saved["obs_rms"].items():
        stats = student.holder.obs_rms[key]
        stats.mean, stats.var, stats.count = np.array(mean), np.array(var), count
    student.changed()


class FlightPool:
    """``workers`` processes that fly :class:`Flight` s with the published student.

    Args:
        config_path: the imitation file (each worker loads it).
        seed: the run's seed (the workers' students are built like the main one).
        workers: number of processes, at least 2 (one process flies in place).
        weights_path: where :meth:`publish` writes the student for the workers.
    """

    def __init__(self, config_path: str | Path, seed: int, workers: int,
                 weights_path: Path) -> None:
        if workers < 2:
            raise ValueError(f"a FlightPool needs at least 2 workers, got {workers}")
        self.weights_path = Path(weights_path)
        self._version = 0
        # spawn: no PyBullet client or torch state of this process is shared by a fork.
        context = multiprocessing.get_context("spawn")
        self._pool = context.Pool(workers, initializer=_init_worker,
                                  initargs=(str(config_path), seed))

    def publish(self, student) -> None:
        """Make ``student`` (as it is now) the one the next flights use."""
        publish_student(student, self.weights_path)
        self._version += 1

    def fly(self, flights: list[Flight]):
        """Fly every flight; yields the results of ``Episodes.fly`` in the order given."""
        jobs = [(str(self.weights_path), self._version, flight) for flight in flights]
        return self._pool.imap(_fly, jobs, chunksize=1)

    def close(self) -> None:
        self._pool.close()
        self._pool.join()
        self.weights_path.unlink(missing_ok=True)
