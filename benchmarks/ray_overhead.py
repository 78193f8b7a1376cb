"""Ray backend overhead against the process pool, and the suite's wall time on a cluster.

1. **Overhead, side by side.** The same ``seed_straight`` sweep of the reference policy
   (``--episodes`` seeds in chunks of ``--episodes-per-task``) is flown ``--rounds`` times
   by each backend, interleaved, on ``--workers`` cores: a process pool of that many
   workers, and a local Ray with that many CPUs. Ray's time is given with and without its
   start-up (``ray.init``), the pool's with its start-up. The median of the rounds.
2. **Per-task cost.** The round trip of an empty Ray task and of an empty pool job.
3. **Scaling, on paper.** The work of the full suite for every policy of the benchmark is
   read from its committed evaluations (``results/eval/<policy>/evaluation.json``: steps
   per episode and policy compute per step) plus this run's env step cost, calibrated by
   the sweep's measured seconds per episode. The expected wall time on ``C`` cores is
   ``max(work / C + tasks x per-task cost / C, the longest task)``.

Run:  python benchmarks/ray_overhead.py [--episodes 200 --rounds 2 --workers 2]
Writes results/benchmarks/ray_overhead.{json,md} and results/benchmarks/ray_scaling.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from baselines.arguments import positive_int  # noqa: E402
from baselines.evaluation_tasks import fly_chunk, plan_tasks  # noqa: E402
from baselines.ray_backend import evaluate_on_ray  # noqa: E402
from benchmarks._common import (  # noqa: E402
    RESULTS_DIR,
    add_out_argument,
    machine_facts,
    markdown_table,
    write_results,
)

ROOT = Path(__file__).resolve().parent.parent
CORES = (16, 64, 256)
POLICIES = ("reference", "ppo_sensors", "ppo_state", "random")


def _noop(_: int = 0) -> int:
    return os.getpid()


def _pool_sweep(tasks, workers: int) -> float:
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(fly_chunk, policy, scenario, first, n, "geometric")
                   for _, policy, scenario, first, n in tasks]
        records = [r for f in futures for r in f.result()[0]]
    assert len(records) == sum(t[4] for t in tasks)
    return time.perf_counter() - start


def _ray_sweep(jobs, episodes_per_task: int, workers: int) -> tuple[float, float]:
    """The backend itself (``evaluate_on_ray``) on a local Ray started here, so that its
    start-up can be timed apart."""
    import ray

    start = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    ready = time.perf_counter()
    try:
        ((records, _),) = evaluate_on_ray(jobs, episodes_per_task=episodes_per_task,
                                          progress=False)
        assert len(records) == sum(job[2] for job in jobs)
        end = time.perf_counter()
        return end - start, end - ready
    finally:
        ray.shutdown()


def _per_task_cost_s(workers: int, n: int = 400) -> tuple[float, float]:
    import ray

    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    try:
        noop = ray.remote(_noop)
        ray.get([noop.remote() for _ in range(20)])  # workers started
        start = time.perf_counter()
        ray.get([noop.remote() for _ in range(n)])
        ray_s = (time.perf_counter() - start) * workers / n  # per task, per core
    finally:
        ray.shutdown()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(_noop, range(20)))
        start = time.perf_counter()
        list(pool.map(_noop, range(n)))
        pool_s = (time.perf_counter() - start) * workers / n
    return ray_s, pool_s


def _suite_work(env_step_s: float) -> dict[str, dict[str, list[float]]]:
    """Estimated single-core seconds of each episode of the committed evaluations, by
    policy and scenario."""
    work: dict[str, dict[str, list[float]]] = {}
    for label in POLICIES:
        path = ROOT / "results" / "eval" / label / "evaluation.json"
        if not path.is_file():
            continue
        per_scenario: dict[str, list[float]] = {}
        for episode in json.loads(path.read_text())["episodes"]:
            seconds = episode["steps"] * (env_step_s + episode["compute_per_step_ms"] / 1000.0)
            per_scenario.setdefault(episode["scenario"], []).append(seconds)
        work[label] = per_scenario
    return work


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=200)
    parser.add_argument("--episodes-per-task", type=positive_int, default=10)
    parser.add_argument("--rounds", type=positive_int, default=2)
    parser.add_argument("--workers", type=positive_int, default=2)
    add_out_argument(parser)
    args = parser.parse_args(argv)
    jobs = [("reference", "seed_straight", args.episodes, 0)]
    tasks = plan_tasks(jobs, args.episodes_per_task)  # the pool flies the same chunks
    pool_s, ray_s, ray_warm_s = [], [], []
    for _ in range(args.rounds):
        pool_s.append(_pool_sweep(tasks, args.workers))
        total, warm = _ray_sweep(jobs, args.episodes_per_task, args.workers)
        ray_s.append(total)
        ray_warm_s.append(warm)
    pool, ray_total, ray_warm = (statistics.median(x) for x in (pool_s, ray_s, ray_warm_s))
    ray_task_s, pool_task_s = _per_task_cost_s(args.workers)

    # Env step cost in this run, for the work model; calibrated by the measured sweep.
    import gymnasium as gym

    import uav_land_env  # noqa: F401

    env = gym.make("MovingPadLanding-v0")
    env.reset(seed=0)
    start, steps = time.perf_counter(), 2000
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample() * 0.0)
        if terminated or truncated:
            env.reset()
    env_step_s = (time.perf_counter() - start) / steps
    env.close()
    work = _suite_work(env_step_s)
    reference_sweep = work.get("reference", {}).get("seed_straight")
    measured_per_episode = pool * args.workers / args.episodes
    calibration = 1.0
    if reference_sweep:
        calibration = measured_per_episode / statistics.fmean(reference_sweep)

    facts = machine_facts()
    payload = {
        "command": "python benchmarks/ray_overhead.py " + " ".join(argv or sys.argv[1:]),
        "machine": facts, "episodes": args.episodes, "episodes_per_task": args.episodes_per_task,
        "workers": args.workers, "rounds": args.rounds,
        "pool_s": pool_s, "ray_s": ray_s, "ray_without_start_s": ray_warm_s,
        "ratio_ray_to_pool": ray_total / pool, "ratio_ray_without_start_to_pool": ray_warm / pool,
        "ray_task_cost_s": ray_task_s, "pool_task_cost_s": pool_task_s,
        "env_step_s": env_step_s, "calibration": calibration,
    }
    table = markdown_table(
        ["backend", f"{args.episodes}-episode sweep (s, median)", "ratio to the pool"],
        [["process pool", f"{pool:.1f}", "1.00"],
         ["local Ray, start-up included", f"{ray_total:.1f}", f"{ray_total / pool:.2f}"],
         ["local Ray, after start-up", f"{ray_warm:.1f}", f"{ray_warm / pool:.2f}"]])
    md = (f"# Ray backend overhead (commit {facts['commit']}, {args.workers} workers)\n\n"
          f"{table}\n`{payload['command']}`: reference policy, `seed_straight`, "
          f"{args.episodes_per_task} episodes per task, {args.rounds} interleaved rounds. "
          f"An empty task costs {1000 * ray_task_s:.2f} ms per core on Ray and "
          f"{1000 * pool_task_s:.2f} ms in the pool.\n")
    write_results("ray_overhead", payload, md, args.out)

    # ---- scaling on paper
    rows = []
    chunks = []  # the estimated seconds of every task of the sweep
    for label, per in work.items():
        for episodes in per.values():
            size = len(episodes) if label == "random" else args.episodes_per_task
            chunks += [sum(episodes[i:i + size]) * calibration
                       for i in range(0, len(episodes), size)]
    total_work, n_tasks, longest = sum(chunks), len(chunks), max(chunks, default=0.0)
    n_episodes = sum(len(e) for per in work.values() for e in per.values())
    for cores in CORES:
        wall = max(total_work / cores + n_tasks * ray_task_s / cores, longest)
        rows.append([cores, f"{wall / 60:.1f}", f"{total_work / cores / 60:.1f}",
                     f"{longest / 60:.1f}"])
    scaling = (
        "# Expected wall time of the full standard suite on a Ray cluster\n\n"
        f"Every policy of the benchmark ({', '.join(work)}) on the scenarios and seeds of "
        f"its committed evaluation: {n_episodes} episodes, {args.episodes_per_task} per "
        f"task (`random`: one task per scenario), {n_tasks} tasks; "
        f"{total_work / 3600:.1f} core-hours of work.\n\n"
        + markdown_table(["cores", "expected wall (min)", "work / cores (min)",
                          "longest task (min)"], rows)
        + f"\nFrom measurements (commit {facts['commit']}): the work is each committed "
        "evaluation's steps times (this run's env step, "
        f"{1000 * env_step_s:.2f} ms, + the episode's recorded policy compute per step), "
        f"scaled by {calibration:.2f} so that the reference's `seed_straight` matches the "
        f"sweep measured here ({measured_per_episode:.2f} s per episode per core); the "
        f"per-task cost is the empty-task round trip above ({1000 * ray_task_s:.2f} ms). "
        "Wall = max(work / cores + tasks x per-task cost / cores, longest task): it assumes "
        "every core of the cluster is as fast as this machine's and the driver keeps up.\n"
    )
    folder = RESULTS_DIR if args.out is None else Path(args.out)
    (folder / "ray_scaling.md").write_text(scaling)
    print(md + "\n" + scaling)
    return 0


if __name__ == "__main__":
    sys.exit(main())
