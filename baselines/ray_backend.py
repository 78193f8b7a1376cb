"""Evaluation sweeps on Ray: the protocol's episodes as Ray tasks, on one machine or a cluster.

The local backend flies each scenario's seeds in order with one policy and one env. Here a
sweep's ``(policy, scenario)`` jobs are cut into chunks of consecutive seeds
(:mod:`baselines.evaluation_tasks`, which also flies them in local processes) and each
chunk is one Ray task, which flies it exactly as the local backend would. The records
equal the local backend's, field for field, except ``compute_per_step_ms``, which is a
timing.

* **Where it runs.** Without an address, :func:`connect` starts a local Ray with the
  machine's cores (``num_cpus`` to limit them). With ``address`` (``--address``) or the
  ``RAY_ADDRESS`` environment variable it joins that cluster; every node needs this
  project installed in the same Python environment (``pip install -e '.[ray]'``).
* **Failures.** A task whose worker process dies (killed, out of memory, a lost node) is
  retried by Ray up to ``max_retries`` times; its chunk is flown again from its first seed
  and its records are taken once, from the attempt that finished. An exception raised by
  the evaluation itself (a bad scenario file) is not retried: it stops the sweep with
  that error.
* **Results.** The driver collects the chunks as they finish, with a progress bar over
  episodes, and returns the records in protocol order; the caller writes them once.

Use it from the command line::

    uav-land evaluate --policy reference --suite standard --episodes 100 --backend ray
    uav-land evaluate ... --backend ray --address 10.0.0.1:6379
    python benchmarks/benchmark_report.py --backend ray [--address ADDR]
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from baselines.evaluate import EpisodeRecord
from baselines.evaluation_tasks import (
    DEFAULT_EPISODES_PER_TASK,
    fly_chunk,
    gather,
    plan_tasks,
)

RAY_EXTRA_HINT = "the Ray backend needs Ray: pip install -e '.[ray]'"
DEFAULT_MAX_RETRIES = 3


def _ray():
    try:
        import ray
    except ImportError as error:
        raise ImportError(RAY_EXTRA_HINT) from error
    return ray


def connect(address: str | None = None, num_cpus: int | None = None) -> str:
    """Join the Ray cluster at ``address`` (or ``RAY_ADDRESS``), or start a local one;
    returns where it runs. A Ray already initialised in this process is used as it is."""
    ray = _ray()
    if ray.is_initialized():
        return "the Ray already running in this process"
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address is not None:
        if num_cpus is not None:
            raise ValueError("num_cpus is for a local Ray; a cluster has its own resources")
        ray.init(address=address, log_to_driver=False)
        return f"the Ray cluster at {address}"
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int)
                                 or num_cpus < 1):
        raise ValueError(f"num_cpus must be a positive integer, got {num_cpus!r}")
    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    return "a local Ray"


def evaluate_on_ray(
    jobs: Sequence[tuple[str, str, int, int]],
    tag_source: str = "geometric",
    address: str | None = None,
    num_cpus: int | None = None,
    episodes_per_task: int = DEFAULT_EPISODES_PER_TASK,
    max_retries: int = DEFAULT_MAX_RETRIES,
    progress: bool = True,
) -> list[tuple[list[EpisodeRecord], float]]:
    """Fly the ``(policy, scenario, episodes, first_seed)`` jobs as Ray tasks: per job, its
    records in seed order (module docstring) and the seconds its tasks took, summed."""
    from tqdm import tqdm

    ray = _ray()
    tasks = plan_tasks(jobs, episodes_per_task)
    connect(address, num_cpus)
    remote = ray.remote(max_retries=max_retries, retry_exceptions=False)(fly_chunk)
    pending = {remote.remote(policy, scenario, first, n, tag_source): i
               for i, (_, policy, scenario, first, n) in enumerate(tasks)}
    chunks: dict[int, tuple[list[EpisodeRecord], float]] = {}
    total = sum(task[4] for task in tasks)
    with tqdm(total=total, desc="episodes (ray)", disable=not progress) as bar:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                records, seconds = ray.get(ref)  # raises the task's own error, if any
                chunks[i] = (records, seconds)
                bar.update(len(records))
    return gather(jobs, tasks, chunks)

