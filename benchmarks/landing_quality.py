"""Landing quality of the reference policy: seeded episodes per scenario.

Runs the evaluation protocol (``baselines.evaluate``) for the reference policy on every
scenario of the environment issue and checks the goals: ``seed_straight`` 100 % landings
with a median touchdown error of at most 3 cm and a p95 of at most 8 cm; ``straight_fast``,
``circle``, ``figure8``, ``lane_change``, ``stop_and_go`` at least 95 % landings each; the
envelope scenarios ``circle_fast``, ``figure8_fast``, ``straight_10`` and ``gusty_touchdown``
at least 95 % landings, a median touchdown error of at most 5 cm and no crash; in wind
(``windy``, ``figure8_windy``) at least 95 % landings and a median error of at most 4 cm.

Run:  python benchmarks/landing_quality.py [--episodes 100] [--tag-source geometric]
      [--workers 2]
Writes results/benchmarks/landing_quality.{json,csv,md}; the records do not depend on the
number of workers (each scenario's episodes run in one process, seeded as the protocol's).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))
from _common import RESULTS_DIR, evaluate_in_parallel, machine_facts  # noqa: E402

from baselines.evaluate import evaluate, summarize, summary_table, write_evaluation  # noqa: E402

SCENARIOS = ("seed_straight", "straight_fast", "circle", "figure8", "lane_change",
             "stop_and_go", "random", "circle_fast", "figure8_fast", "straight_10",
             "gusty_touchdown", "windy", "figure8_windy")
ENVELOPE = ("circle_fast", "figure8_fast", "straight_10", "gusty_touchdown")
WIND = ("windy", "figure8_windy")
GOAL_RATE = {"seed_straight": 1.0, "straight_fast": 0.95, "circle": 0.95, "figure8": 0.95,
             "lane_change": 0.95, "stop_and_go": 0.95, **{s: 0.95 for s in ENVELOPE + WIND}}
GOAL_ENVELOPE_MEDIAN_M = 0.05
GOAL_WIND_MEDIAN_M = 0.04
GOAL_SEED_MEDIAN_M = 0.03
GOAL_SEED_P95_M = 0.08


def goals_met(summary: dict) -> dict[str, bool]:
    scenario = summary["scenario"]
    checks = {}
    if scenario in GOAL_RATE:
        checks["success_rate"] = summary["success_rate"] >= GOAL_RATE[scenario]
    if scenario == "seed_straight":
        median, p95 = summary["touchdown_error_median_m"], summary["touchdown_error_p95_m"]
        checks["median_error"] = median is not None and median <= GOAL_SEED_MEDIAN_M
        checks["p95_error"] = p95 is not None and p95 <= GOAL_SEED_P95_M
    if scenario in ENVELOPE:
        median = summary["touchdown_error_median_m"]
        checks["median_error"] = median is not None and median <= GOAL_ENVELOPE_MEDIAN_M
        checks["no_crash"] = summary["outcomes"].get("crashed", 0) == 0
    if scenario in WIND:
        median = summary["touchdown_error_median_m"]
        checks["median_error"] = median is not None and median <= GOAL_WIND_MEDIAN_M
    return checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="episodes per scenario")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS),
                        help="comma-separated scenario names")
    parser.add_argument("--tag-source", default="geometric", choices=["geometric", "render"])
    parser.add_argument("--policy", default="reference",
                        choices=["reference", "reference:constant_velocity"],
                        help="the reference policy (default), or the seed's constant-velocity "
                        "pad model that the shipped PPO-state agent was distilled from")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes, one scenario each at a time (default: 1)")
    parser.add_argument("--name", default=None,
                        help="output file stem (default: landing_quality, or "
                        "landing_quality_render for the rendered detector)")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be positive")
    if args.workers < 1:
        parser.error("--workers must be positive")
    scenarios = args.scenarios.split(",")
    start = time.perf_counter()
    if args.workers == 1:
        by_scenario = {s: evaluate(args.policy, s, args.episodes, tag_source=args.tag_source)
                       for s in scenarios}
    else:
        jobs = [(args.policy, s, args.episodes) for s in scenarios]
        results = evaluate_in_parallel(jobs, args.workers, args.tag_source)
        by_scenario = {s: results[(args.policy, s)][0] for s in scenarios}
    records, summaries = [], []
    for scenario in scenarios:
        scenario_records = by_scenario[scenario]
        summary = summarize(scenario_records)
        summary["goals_met"] = goals_met(summary)
        records += scenario_records
        summaries.append(summary)
        print(summary_table([summary]).splitlines()[-1], flush=True)
    elapsed = time.perf_counter() - start
    command = (f"python benchmarks/landing_quality.py --episodes {args.episodes} "
               f"--tag-source {args.tag_source}"
               + (f" --policy {args.policy}" if args.policy != "reference" else "")
               + (f" --workers {args.workers}" if args.workers != 1 else "")
               + (f" --scenarios {args.scenarios}" if tuple(scenarios) != SCENARIOS else "")
               + (f" --name {args.name}" if args.name else ""))
    stem = "landing_quality" + ("_constant_velocity" if args.policy != "reference" else "")
    name = args.name or (stem if args.tag_source == "geometric"
                         else f"{stem}_{args.tag_source}")
    paths = write_evaluation(records, summaries, RESULTS_DIR, name, command)
    goals = [
        f"- {s['scenario']}: " + ", ".join(f"{k} {'met' if v else 'NOT met'}"
                                           for k, v in s["goals_met"].items())
        for s in summaries if s["goals_met"]
    ]
    facts = machine_facts()
    with paths["md"].open("a") as handle:
        handle.write(
            "\nGoals: seed_straight 100 % landed, median error <= 3 cm, p95 <= 8 cm; the "
            "other named scenarios >= 95 % landed (`random` is reported, without a goal); "
            "the envelope scenarios (circle_fast, figure8_fast, straight_10, gusty_touchdown)"
            " also a median error <= 5 cm and no crash; in wind (windy, figure8_windy) "
            ">= 95 % landed and a median error <= 4 cm.\n\n"
            + "\n".join(goals)
            + f"\n\nTag source: {args.tag_source}. Wall time {elapsed / 60:.1f} min on "
            f"{facts['cpu_count']} cores ({args.workers} worker"
            f"{'s' if args.workers != 1 else ''}), commit {facts['commit']}.\n"
        )
    print(paths["md"].read_text())


if __name__ == "__main__":
    main()
