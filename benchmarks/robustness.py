"""Robustness: the reference policy (and PPO agents) in every disturbance and fault scenario.

100 seeded episodes (seeds 0..99, the evaluation protocol) per scenario; per scenario the
landings, the aborts (returned home and landed there: the failsafe's correct answer, e.g.
to a low battery), and the failures by category. Goal: in every fault scenario at least
95 % of the episodes end ``landed`` or ``aborted``, and none ``crashed``. Writes
``results/robustness.md`` and ``results/benchmarks/robustness.json``.

    python benchmarks/robustness.py                          # reference, 100 episodes
    python benchmarks/robustness.py --episodes 10 --policy ppo:results/models/ppo_sensors

``--only POLICY`` (repeatable, one of the ``--policy`` values) evaluates just those; the
other policies' rows are read from the JSON of an earlier run with the same episodes and
scenarios, and the report names each row's commit. Sections below the table that other
benchmarks wrote (``## Fuzzing``, ``## Fresh seeds``) are kept.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.arguments import positive_int  # noqa: E402
from baselines.evaluate import summarize  # noqa: E402
from benchmarks._common import (  # noqa: E402
    evaluate_in_parallel,
    machine_facts,
    markdown_table,
    write_results,
)

FAULT_SCENARIOS = ("windy", "gps_degraded", "tag_occlusion", "link_loss", "low_battery",
                   "randomized")
SAFE_GOAL = 0.95
DEFAULT_OUT = ROOT / "results" / "robustness.md"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append",
                        help="reference (default), random or ppo:PATH; repeat for several")
    parser.add_argument("--scenario", action="append",
                        help=f"scenario(s) (default: {', '.join(FAULT_SCENARIOS)})")
    parser.add_argument("--episodes", type=positive_int, default=100,
                        help="episodes per scenario (default: 100)")
    parser.add_argument("--workers", type=positive_int, default=2,
                        help="parallel evaluation processes (default: 2)")
    parser.add_argument("--only", action="append",
                        help="evaluate only this --policy (repeatable); the others' rows "
                        "come from the earlier JSON")
    parser.add_argument("--out", default=str(DEFAULT_OUT),
                        help="Markdown report (default: results/robustness.md, with the JSON "
                        "in results/benchmarks/; elsewhere the JSON goes beside it)")
    args = parser.parse_args(argv)
    policies = args.policy or ["reference"]
    scenarios = args.scenario or list(FAULT_SCENARIOS)
    out = Path(args.out)
    json_path = (ROOT / "results" / "benchmarks" / "robustness.json"
                 if out.resolve() == DEFAULT_OUT.resolve() else out.with_suffix(".json"))
    run_policies = args.only or policies
    unknown = [p for p in run_policies if p not in policies]
    if unknown:
        parser.error(f"--only {unknown[0]!r} is not one of the --policy values {policies}")
    facts = machine_facts()
    earlier = _earlier_rows(json_path, [p for p in policies if p not in run_policies],
                            scenarios, args.episodes, parser)
    start = time.perf_counter()
    try:
        done = evaluate_in_parallel(
            [(p, s, args.episodes) for p in run_policies for s in scenarios], args.workers)
    except (ValueError, TypeError) as error:
        parser.error(str(error))
    results = {key: summarize(records) for key, (records, _) in done.items()}
    for summary in results.values():
        summary["commit"] = facts["commit"]
    results.update(earlier)
    elapsed = time.perf_counter() - start
    rows, summaries = [], []
    for policy in policies:
        for scenario in scenarios:
            summary = results[(policy, scenario)]
            summaries.append(summary)
            outcomes = summary["outcomes"]
            n = summary["episodes"]
            failures = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())
                                 if k not in ("landed", "aborted")) or "-"
            low, high = summary["safe_end_rate_wilson95"]
            met = summary["safe_end_rate"] >= SAFE_GOAL and not outcomes.get("crashed")
            rows.append([
                policy, scenario, n, outcomes.get("landed", 0), outcomes.get("aborted", 0),
                f"{100 * summary['safe_end_rate']:.0f} [{100 * low:.0f}, {100 * high:.0f}]",
                failures, "yes" if met else "**no**", summary.get("commit", "-"),
            ])
    table = markdown_table(
        ["policy", "scenario", "episodes", "landed", "aborted",
         "landed or aborted % [Wilson 95 %]", "failures", "goal met", "commit"], rows)
    command = "python benchmarks/robustness.py " + " ".join(argv or sys.argv[1:])
    report = (
        "# Robustness: disturbances, faults and randomisation\n\n"
        f"`{command.strip()}` (commit {facts['commit']}, {elapsed / 60:.1f} min with "
        f"{args.workers} workers for {', '.join(run_policies)}). "
        f"Seeds 0..{args.episodes - 1} per scenario. Goal: at least "
        f"{100 * SAFE_GOAL:.0f} % of the episodes `landed` or `aborted` (returned home and "
        "landed there) and none `crashed`.\n\n" + table
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.is_file():
        # Other benchmarks (fuzz.py, fresh_seeds.py) keep sections ("## ...") below the
        # table: carry them over.
        earlier_text = out.read_text()
        kept = earlier_text.find("\n## ")
        if kept >= 0:
            report = report.rstrip("\n") + "\n" + earlier_text[kept:]
    out.write_text(report)
    payload = {"command": command.strip(), "machine": facts, "wall_time_s": elapsed,
               "summaries": summaries}
    if out.resolve() == DEFAULT_OUT.resolve():
        write_results("robustness", payload, report)
    else:  # a trial run must not overwrite the committed results
        json_path.write_text(json.dumps(payload, indent=2) + "\n")
    print(report)
    print(f"wrote {out}")
    return 0


def _earlier_rows(json_path: Path, policies: list[str], scenarios: list[str], episodes: int,
                 parser: argparse.ArgumentParser) -> dict[tuple[str, str], dict]:
    """The summaries of ``policies`` x ``scenarios`` from an earlier run's JSON."""
    if not policies:
        return {}
    if not json_path.is_file():
        parser.error(f"{json_path} does not exist: run without --only first")
    earlier = {(s["policy"], s["scenario"]): s
               for s in json.loads(json_path.read_text())["summaries"]}
    rows = {}
    for policy in policies:
        for scenario in scenarios:
            summary = earlier.get((policy, scenario))
            if summary is None or summary["episodes"] != episodes:
                parser.error(f"{json_path} has no {episodes}-episode row for {policy} on "
                             f"{scenario}: evaluate it too (--only {policy})")
            rows[(policy, scenario)] = summary
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
