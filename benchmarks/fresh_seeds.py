"""Crash check on fresh seeds: many episodes of the hard scenarios, far from the protocol.

The protocol's seeds 0..99 are the ones every figure is measured on, so a rare failure
mode can hide outside them. This script flies ``--episodes`` episodes per scenario from
seed ``--first-seed`` (default 10,000) and checks the goal: no ``crashed`` episode and at
least 99 % ``landed``. It writes ``results/benchmarks/fresh_seeds.{json,md}`` and puts the
table in the "Fresh seeds" section of ``results/robustness.md``.

    python benchmarks/fresh_seeds.py                     # windy and randomized, 1,000 each
    python benchmarks/fresh_seeds.py --scenario windy --episodes 100 --out /tmp/fresh

Episodes run in chunks of ``--chunk`` seeds over ``--workers`` processes; the records do
not depend on either (each episode is seeded by its own seed).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.arguments import positive_int  # noqa: E402
from baselines.evaluate import summarize  # noqa: E402
from benchmarks._common import machine_facts, markdown_table, write_results  # noqa: E402

LANDED_GOAL = 0.99
ROBUSTNESS_MD = ROOT / "results" / "robustness.md"
SECTION = "## Fresh seeds"


def _chunk(policy: str, scenario: str, episodes: int, first_seed: int) -> tuple:
    from baselines.evaluate import evaluate

    records = evaluate(policy, scenario, episodes, first_seed, progress=False)
    return scenario, first_seed, records


def run(policy: str, scenarios: list[str], episodes: int, first_seed: int, chunk: int,
        workers: int) -> dict[str, list]:
    """Every scenario's records, in seed order."""
    from tqdm import tqdm

    jobs = [(policy, s, min(chunk, episodes - offset), first_seed + offset)
            for s in scenarios for offset in range(0, episodes, chunk)]
    parts: dict[tuple[str, int], list] = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_chunk, *job) for job in jobs]
        for future in tqdm(as_completed(futures), total=len(futures), desc="chunks"):
            scenario, seed, records = future.result()
            parts[(scenario, seed)] = records
    return {s: [r for key in sorted(k for k in parts if k[0] == s) for r in parts[key]]
            for s in scenarios}


def _replace_section(text: str, section: str) -> str:
    """``text`` with its ``## Fresh seeds`` section replaced by ``section`` (or added)."""
    pattern = re.compile(rf"^{re.escape(SECTION)}.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        return pattern.sub(lambda _: section, text)
    return text.rstrip("\n") + "\n\n" + section


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="reference",
                        help="reference (default), reference:constant_velocity or ppo:PATH")
    parser.add_argument("--scenario", action="append",
                        help="scenario to fly (repeatable; default: windy and randomized)")
    parser.add_argument("--episodes", type=positive_int, default=1000,
                        help="episodes per scenario (default: 1000)")
    parser.add_argument("--first-seed", type=int, default=10_000,
                        help="first seed (default: 10000, far from the protocol's 0..99)")
    parser.add_argument("--chunk", type=positive_int, default=50,
                        help="episodes per worker task (default: 50)")
    parser.add_argument("--workers", type=positive_int, default=2)
    parser.add_argument("--out", default=None,
                        help="output folder (default: results/benchmarks/, and the section "
                        "in results/robustness.md)")
    args = parser.parse_args(argv)
    if args.first_seed < 100:
        parser.error("--first-seed must be at least 100: seeds 0..99 are the protocol's")
    scenarios = args.scenario or ["windy", "randomized"]
    start = time.perf_counter()
    try:
        by_scenario = run(args.policy, scenarios, args.episodes, args.first_seed, args.chunk,
                          args.workers)
    except (ValueError, TypeError) as error:
        parser.error(str(error))
    elapsed = time.perf_counter() - start
    facts = machine_facts()
    rows, summaries = [], []
    for scenario in scenarios:
        records = by_scenario[scenario]
        summary = summarize(records)
        summary["first_seed"] = args.first_seed
        crashed = [r.seed for r in records if r.outcome == "crashed"]
        summary["crashed_seeds"] = crashed
        summaries.append(summary)
        outcomes = summary["outcomes"]
        low, high = summary["success_rate_wilson95"]
        met = summary["success_rate"] >= LANDED_GOAL and not crashed
        failures = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())
                             if k != "landed") or "-"
        median = summary["touchdown_error_median_m"]
        rows.append([
            args.policy, scenario, f"{args.first_seed}..{args.first_seed + args.episodes - 1}",
            summary["episodes"],
            f"{100 * summary['success_rate']:.1f} [{100 * low:.1f}, {100 * high:.1f}]",
            "-" if median is None else f"{100 * median:.1f}", failures,
            ", ".join(map(str, crashed)) or "-", "yes" if met else "**no**",
        ])
    table = markdown_table(
        ["policy", "scenario", "seeds", "episodes", "landed % [Wilson 95 %]",
         "median error (cm)", "other outcomes", "crashed seeds", "goal met"], rows)
    command = "python benchmarks/fresh_seeds.py " + " ".join(argv or sys.argv[1:])
    section = (
        f"{SECTION}\n\n`{command.strip()}` (commit {facts['commit']}, {elapsed / 60:.1f} min "
        f"with {args.workers} worker{'s' if args.workers != 1 else ''}). Goal: no `crashed` "
        "episode and at least "
        f"{100 * LANDED_GOAL:.0f} % `landed`, on seeds far from the protocol's.\n\n" + table
    )
    payload = {"command": command.strip(), "machine": facts, "wall_time_s": elapsed,
               "summaries": summaries}
    write_results("fresh_seeds", payload, f"# Fresh seeds\n\n{section[len(SECTION):].lstrip()}",
                  args.out)
    if args.out is None and ROBUSTNESS_MD.is_file():
        ROBUSTNESS_MD.write_text(_replace_section(ROBUSTNESS_MD.read_text(), section))
    print(section)
    print(json.dumps({s["scenario"]: s["outcomes"] for s in summaries}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
