"""Evaluation sweeps cut into tasks of consecutive seeds, flown in local worker processes.

A sweep is a list of ``(policy, scenario, episodes, first_seed)`` jobs. :func:`plan_tasks`
cuts each job into chunks of consecutive seeds, and :func:`fly_chunk` flies one chunk
exactly as the serial evaluation would (a fresh env and policy, the protocol's seeds). The
reference policy and PPO agents reset at every episode start, so an episode's record does
not depend on which chunk flew it: the records equal the serial evaluation's, field for
field, except ``compute_per_step_ms``, which is a timing. The ``random`` policy seeds its
action stream once per sweep of a scenario, so its jobs stay one task each.

:func:`evaluate_in_processes` flies the tasks in a pool of worker processes on this
machine (``uav-land evaluate --workers N``); :mod:`baselines.ray_backend` flies the same
tasks on Ray. Both return each job's records in seed order, whatever order the tasks
finished in.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from baselines.evaluate import EpisodeRecord, episode_seeds

#: Seeds per task unless the caller chooses: small enough to spread a 100-episode scenario
#: over 10 workers, large enough that the per-task start-up (an env and a policy) is a few
#: per cent of the task.
DEFAULT_EPISODES_PER_TASK = 10


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def plan_tasks(jobs: Sequence[tuple[str, str, int, int]], episodes_per_task: int
               ) -> list[tuple[int, str, str, int, int]]:
    """``(job index, policy, scenario, first seed, episodes)`` chunks of the
    ``(policy, scenario, episodes, first_seed)`` jobs; ``random`` keeps one chunk a job."""
    _positive_int("episodes_per_task", episodes_per_task)
    tasks = []
    for index, (policy, scenario, episodes, first_seed) in enumerate(jobs):
        seeds = episode_seeds(episodes, first_seed)
        size = len(seeds) if policy == "random" else episodes_per_task
        for start in range(0, len(seeds), size):
            chunk = seeds[start:start + size]
            tasks.append((index, policy, scenario, chunk[0], len(chunk)))
    return tasks


def fly_chunk(policy: str, scenario: str, first_seed: int, episodes: int,
              tag_source: str) -> tuple[list[EpisodeRecord], float]:
    """One task: the serial evaluation of these seeds, and the seconds it took."""
    from baselines.evaluate import evaluate

    start = time.perf_counter()
    records = evaluate(policy, scenario, episodes, first_seed, tag_source=tag_source,
                       progress=False)
    return records, time.perf_counter() - start


def gather(jobs: Sequence[tuple[str, str, int, int]],
           tasks: Sequence[tuple[int, str, str, int, int]],
           chunks: dict[int, tuple[list[EpisodeRecord], float]],
           ) -> list[tuple[list[EpisodeRecord], float]]:
    """Each job's records in seed order and the seconds its tasks took, summed, from the
    finished ``chunks`` (task index -> records, seconds)."""
    out: list[tuple[list[EpisodeRecord], float]] = [([], 0.0) for _ in jobs]
    for i, (job, *_rest) in enumerate(tasks):  # tasks are in job and seed order
        records, seconds = chunks[i]
        if len(records) != tasks[i][4]:
            raise RuntimeError(f"task {tasks[i]} returned {len(records)} records")
        out[job] = (out[job][0] + records, out[job][1] + seconds)
    return out


def evaluate_in_processes(
    jobs: Sequence[tuple[str, str, int, int]],
    workers: int,
    tag_source: str = "geometric",
    episodes_per_task: int = DEFAULT_EPISODES_PER_TASK,
    progress: bool = True,
) -> list[tuple[list[EpisodeRecord], float]]:
    """Fly the ``(policy, scenario, episodes, first_seed)`` jobs in ``workers`` local
    processes: per job, its records in seed order and the seconds its tasks took, summed.

    The workers are started fresh (``spawn``), so nothing of this process's state (an open
    physics client, a loaded model) is shared. A failing task (a bad scenario file) stops
    the sweep with its own error."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm

    _positive_int("workers", workers)
    tasks = plan_tasks(jobs, episodes_per_task)
    chunks: dict[int, tuple[list[EpisodeRecord], float]] = {}
    total = sum(task[4] for task in tasks)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, max(1, len(tasks))),
                             mp_context=context) as pool, \
            tqdm(total=total, desc=f"episodes ({workers} workers)",
                 disable=not progress) as bar:
        futures = {pool.submit(fly_chunk, policy, scenario, first, n, tag_source): i
                   for i, (_, policy, scenario, first, n) in enumerate(tasks)}
        for future in as_completed(futures):
            i = futures[future]
            chunks[i] = future.result()  # raises the task's own error, if any
            bar.update(tasks[i][4])
    return gather(jobs, tasks, chunks)
