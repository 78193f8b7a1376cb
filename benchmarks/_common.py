"""Helpers shared by the benchmark scripts: output location, machine facts, tables."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

RESULTS_DIR = Path(__file__).resolve().parent.parent / "results" / "benchmarks"


def pin_to_one_core() -> int | None:
    """Pin this process to one CPU core (the measurement is per core); return it."""
    if hasattr(os, "sched_setaffinity"):
        core = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {core})
        return core
    return None


def git_commit(tree: str | Path | None = None) -> str:
    """The short commit of the checkout at ``tree`` (default: the working directory's), or
    ``""`` where git cannot say."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tree,
                              capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return ""


def add_baseline_arguments(parser, rounds: int) -> None:
    """``--baseline`` (another checkout to compare with) and ``--rounds``, for the
    ``*_vs_commit`` scripts."""
    parser.add_argument("--baseline", required=True,
                        help="another checkout of the project to compare with")
    parser.add_argument("--rounds", type=int, default=rounds, help="alternating rounds")


def alternating_rounds(rounds: int, measure: Callable[[Path], Any], baseline: Path,
                       this: Path) -> dict[str, list[Any]]:
    """``{"this": [...], "baseline": [...]}``: ``measure`` of each checkout, ``rounds``
    times, the baseline first in every round, so that the machine's drifts hit both alike."""
    results: dict[str, list[Any]] = {"this": [], "baseline": []}
    for _ in tqdm(range(rounds), desc="rounds"):
        results["baseline"].append(measure(baseline))
        results["this"].append(measure(this))
    return results


def machine_facts() -> dict[str, Any]:
    commit = git_commit()
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "commit": commit,
    }


def write_results(name: str, payload: dict[str, Any], table_md: str,
                  out_dir: str | Path | None = None) -> tuple[Path, Path]:
    """Write ``<out_dir>/<name>.json`` and ``.md`` (default: the committed
    ``results/benchmarks/``); return both paths."""
    folder = RESULTS_DIR if out_dir is None else Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    json_path = folder / f"{name}.json"
    md_path = folder / f"{name}.md"
    json_path.write_text(json.dumps(payload, indent=2) + "\n")
    md_path.write_text(table_md)
    return json_path, md_path


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _evaluation_job(policy: str, scenario: str, episodes: int, tag_source: str):
    from baselines.evaluate import evaluate

    start = time.perf_counter()
    records = evaluate(policy, scenario, episodes, 0, tag_source=tag_source, progress=False)
    return policy, scenario, records, time.perf_counter() - start


def evaluate_in_parallel(
    jobs: list[tuple[str, str, int]], workers: int, tag_source: str = "geometric",
) -> dict[tuple[str, str], tuple[list, float]]:
    """Run the protocol's ``(policy, scenario, episodes)`` jobs in ``workers`` processes;
    ``{(policy, scenario): (records, seconds)}``, with one progress bar over the jobs."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm

    results = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_evaluation_job, policy, scenario, episodes, tag_source)
                   for policy, scenario, episodes in jobs]
        for future in tqdm(as_completed(futures), total=len(futures), desc="policy x scenario"):
            policy, scenario, records, seconds = future.result()
            results[(policy, scenario)] = (records, seconds)
    return results


def add_out_argument(parser) -> None:
    """``--out DIR``: where the JSON and Markdown go, so that a user's run does not
    overwrite the committed results (default: results/benchmarks/)."""
    parser.add_argument("--out", default=None,
                        help="output folder (default: results/benchmarks/, the committed "
                        "figures)")
