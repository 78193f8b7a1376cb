"""The comparison report: every policy on every scenario of a suite -> results/benchmark.md.

Runs the evaluation protocol (:mod:`baselines.evaluate`, seeds 0..N-1 per scenario) for the
reference policy, the committed PPO agents and the random policy on the ``standard`` suite,
writes each policy's evaluation under ``results/eval/<label>/`` (JSON, CSV, Markdown) and
the table of all of them as ``results/benchmark.md`` (+ ``.csv``, ``.png``) with
:func:`baselines.compare.compare`. (policy, scenario) jobs run in parallel processes.

    python benchmarks/benchmark_report.py                 # the committed report (~20 min)
    python benchmarks/benchmark_report.py --episodes 10 --workers 2 --out /tmp/report

A PPO model that does not exist is an error (pass ``--ppo-state ''`` to leave it out).
``--only LABEL`` (repeatable: reference, ppo_state, ppo_sensors, random) evaluates just
those rows and takes the others' evaluations from ``<out>/eval/<label>/evaluation.json``
as an earlier run left them, so a long report can be built in parts.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.arguments import positive_int  # noqa: E402
from baselines.compare import compare  # noqa: E402
from baselines.evaluate import summarize, write_evaluation  # noqa: E402
from baselines.suites import load_suite  # noqa: E402
from benchmarks._common import evaluate_in_parallel, machine_facts  # noqa: E402

DEFAULT_PPO_STATE = "results/models/ppo_state/model.zip"
DEFAULT_PPO_SENSORS = "results/models/ppo_sensors/model.zip"
LABELS = ("reference", "ppo_state", "ppo_sensors", "random")


def _policies(args: argparse.Namespace) -> list[tuple[str, str, int]]:
    """(label, policy spec, episodes) per row of the report."""
    rows = [("reference", "reference", args.episodes)]
    for label, path in (("ppo_state", args.ppo_state), ("ppo_sensors", args.ppo_sensors)):
        if path:
            if not (ROOT / path).is_file() and not Path(path).is_file():
                raise SystemExit(f"benchmark_report: error: no PPO model at {path!r} "
                                 f"(train one or pass --{label.replace('_', '-')} '')")
            rows.append((label, f"ppo:{path}", args.episodes))
    rows.append(("random", "random", args.random_episodes))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="standard", help="suite name (default: standard)")
    parser.add_argument("--episodes", type=positive_int, default=100,
                        help="episodes per cell for every policy but random (default: 100)")
    parser.add_argument("--random-episodes", type=positive_int, default=20,
                        help="episodes per cell of the random policy (default: 20)")
    parser.add_argument("--ppo-state", default=DEFAULT_PPO_STATE,
                        help=f"PPO-state model ('' to leave out; default: {DEFAULT_PPO_STATE})")
    parser.add_argument("--ppo-sensors", default=DEFAULT_PPO_SENSORS,
                        help=f"PPO-sensors model ('' to leave out; default: "
                        f"{DEFAULT_PPO_SENSORS})")
    parser.add_argument("--tag-source", default="geometric", choices=["geometric", "render"])
    parser.add_argument("--workers", type=positive_int, default=2,
                        help="parallel evaluation processes (default: 2)")
    parser.add_argument("--backend", default="local", choices=["local", "ray"],
                        help="local (a process pool of --workers; default) or ray (Ray tasks "
                        "on a local Ray, or the cluster of --address / RAY_ADDRESS)")
    parser.add_argument("--address", default=None,
                        help="with --backend ray: the Ray cluster to join (default: "
                        "RAY_ADDRESS, else a local Ray with --workers CPUs)")
    parser.add_argument("--only", action="append", choices=LABELS,
                        help="evaluate only this row (repeatable); the other rows are read "
                        "from <out>/eval/<label>/evaluation.json")
    parser.add_argument("--out", default=str(ROOT / "results"),
                        help="output folder: <out>/benchmark.md and <out>/eval/<policy>/ "
                        "(default: results/)")
    args = parser.parse_args(argv)
    try:
        suite = load_suite(args.suite)
    except ValueError as error:
        parser.error(str(error))
    rows = _policies(args)
    out = Path(args.out)
    run_labels = set(args.only or LABELS)
    for label, _, _ in rows:  # fail before the hour of evaluations, not after
        earlier = out / "eval" / label / "evaluation.json"
        if label not in run_labels and not earlier.is_file():
            parser.error(f"{earlier} does not exist: run with --only {label} first (or "
                         "without --only)")
    jobs = [(label, spec, scenario, episodes) for label, spec, episodes in rows
            for scenario in suite.scenarios if label in run_labels]
    results: dict[tuple[str, str], list] = {}
    wall: dict[str, float] = {label: 0.0 for label, _, _ in rows}
    label_of = {spec: label for label, spec, _ in rows}
    start = time.perf_counter()
    if args.backend == "ray":
        from baselines.ray_backend import evaluate_on_ray

        address = args.address or os.environ.get("RAY_ADDRESS")
        finished = evaluate_on_ray([(spec, scenario, n, 0) for _, spec, scenario, n in jobs],
                                   args.tag_source, address=address,
                                   num_cpus=None if address else args.workers)
        done = {(spec, scenario): result
                for (_, spec, scenario, _), result in zip(jobs, finished, strict=True)}
    else:
        if args.address is not None:
            parser.error("--address names a Ray cluster; add --backend ray")
        done = evaluate_in_parallel([(spec, scenario, n) for _, spec, scenario, n in jobs],
                                    args.workers, args.tag_source)
    for (spec, scenario), (records, seconds) in done.items():
        results[(label_of[spec], scenario)] = records
        wall[label_of[spec]] += seconds
    elapsed = time.perf_counter() - start
    json_paths = []
    for label, spec, episodes in rows:
        if label not in run_labels:
            json_paths.append(out / "eval" / label / "evaluation.json")
            continue
        records = [r for s in suite.scenarios for r in results[(label, s)]]
        summaries = [summarize(results[(label, s)]) for s in suite.scenarios]
        command = (f"uav-land evaluate --policy {spec} --suite {suite.name} --episodes "
                   f"{episodes} --tag-source {args.tag_source}")
        paths = write_evaluation(records, summaries, out / "eval" / label, "evaluation", command)
        json_paths.append(paths["json"])
    paths = compare(json_paths, out, "benchmark")
    table = paths["md"].read_text().replace("# Comparison\n\n", "")
    facts = machine_facts()
    timing = ", ".join(f"{label} {seconds / 60:.1f} min" for label, seconds in wall.items()
                       if label in run_labels)
    reused = ""
    if args.only:
        # Rows read from earlier evaluations were measured by another run: say so.
        kept = [label for label, _, _ in rows if label not in run_labels]
        if kept:
            reused = (f"; the other rows ({', '.join(kept)}) are earlier evaluations, read "
                      "from `<out>/eval/<label>/`, whose `evaluation.md` has each one's command")
    where = f"with {args.workers} worker{'s' if args.workers != 1 else ''}"
    if args.backend == "ray":
        where = f"on Ray ({args.address or os.environ.get('RAY_ADDRESS') or where + ', local'})"
    report = (
        f"# Benchmark: every policy on the `{suite.name}` suite\n\n"
        f"`python benchmarks/benchmark_report.py {' '.join(argv or sys.argv[1:])}`"
        f" (commit {facts['commit']}, {facts['cpu_count']} cores; {elapsed / 60:.1f} min wall "
        f"{where}; evaluation time per "
        f"policy, one core each: {timing}{reused}).\n\n"
        f"Tag source: {args.tag_source}. {suite.description}\n\n{table}"
    )
    report = report.replace(f"{ROOT}/", "")  # repository-relative source paths
    paths["md"].write_text(report)
    print(report)
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
