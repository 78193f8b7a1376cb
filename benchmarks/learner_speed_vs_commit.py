"""The learned side's per-step speed against another checkout, side by side.

Two loops, each timed in fresh processes that alternate between this checkout and
``--baseline`` (another checkout of the project, e.g. ``git worktree add /tmp/base
98df34a``; it is put first on ``PYTHONPATH``), so that machine noise hits both alike:

* **DAgger rollout**: the shipped PPO-sensors student flies labelled episodes as
  ``uav-land imitate`` flies them (``baselines.imitate.Episodes.fly``: the student acts,
  the reference policy labels every step); steps per second of the whole loop.
* **Evaluation**: ``uav-land evaluate --policy ppo:results/models/ppo_sensors``
  (``baselines.evaluate.evaluate``); env steps per second.

Both fly the same seeds of ``seed_straight`` and ``circle`` with the same model and recipe
(this checkout's), on one core each. The timings include what the loops build once per
scenario (an env, and for evaluation the loaded model), as the CLI does; use a few
episodes per scenario so that the steps dominate.

Run:  python benchmarks/learner_speed_vs_commit.py --baseline /tmp/base [--rounds 5]
Writes results/benchmarks/learner_speed_vs_commit.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(__file__))
from _common import (  # noqa: E402
    add_baseline_arguments,
    add_out_argument,
    alternating_rounds,
    git_commit,
    machine_facts,
    markdown_table,
    write_results,
)

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "results" / "models" / "ppo_sensors"
RECIPE = ROOT / "configs" / "ppo" / "ppo_sensors" / "imitate.yaml"
SCENARIOS = ("seed_straight", "circle")

# One process: both loops over `episodes` seeds per scenario; prints one JSON line.
_PROGRAM = """
import json, sys, time
import numpy as np, torch
torch.set_num_threads(1)
from stable_baselines3 import PPO
from baselines.evaluate import evaluate
from baselines.imitate import Episodes, Student
from baselines.imitation_config import load_imitation_config
from baselines.normalization import load_statistics, vecnormalize_path
recipe, model, episodes = sys.argv[1], sys.argv[2], int(sys.argv[3])
scenarios = sys.argv[4].split(",")
config = load_imitation_config(recipe)
student = Student(config, 0)
trained = PPO.load(model + "/model.zip", device="cpu")
student.policy.load_state_dict(trained.policy.state_dict())
for key, rms in load_statistics(vecnormalize_path(model + "/model.zip")).obs_rms.items():
    student.holder.obs_rms[key] = rms
getattr(student, "changed", lambda: None)()  # absent in older checkouts (no cache there)
flights = Episodes(config)
flights.fly(scenarios[0], {}, 10, student, by_teacher=False, label=True)  # warm-up
steps, start = 0, time.perf_counter()
for scenario in scenarios:
    for seed in range(episodes):
        steps += len(flights.fly(scenario, {}, 100 + seed, student, by_teacher=False,
                                 label=True)[3])
dagger = steps / (time.perf_counter() - start)
steps, start = 0, time.perf_counter()
for scenario in scenarios:
    records = evaluate("ppo:" + model, scenario, episodes=episodes, first_seed=100,
                       progress=False)
    steps += sum(r.steps for r in records)
print(json.dumps({"dagger": dagger, "evaluate": steps / (time.perf_counter() - start)}))
"""

LOOPS = {"dagger": "DAgger rollout (student flies, teacher labels)",
         "evaluate": "evaluation (`--policy ppo:`)"}


def _rates(tree: Path, episodes: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _PROGRAM, str(RECIPE), str(MODEL),
                          str(episodes), ",".join(SCENARIOS)], env=env, cwd=tree,
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"the measurement in {tree} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_baseline_arguments(parser, rounds=3)
    parser.add_argument("--episodes", type=int, default=2,
                        help="episodes per scenario and loop in each process")
    add_out_argument(parser)
    args = parser.parse_args()
    baseline = Path(args.baseline).resolve()
    if not (baseline / "baselines" / "imitate.py").is_file():
        parser.error(f"--baseline {baseline} is not a checkout of this project with DAgger "
                     "(no baselines/imitate.py there)")
    if args.rounds < 1 or args.episodes < 1:
        parser.error("--rounds and --episodes must be positive")
    rates = alternating_rounds(args.rounds, lambda tree: _rates(tree, args.episodes),
                               baseline, ROOT)
    commits = {"this": git_commit(ROOT) or "unknown",
               "baseline": git_commit(baseline) or "unknown"}
    summary: dict[str, dict[str, float | list[float]]] = {}
    rows = []
    for loop, label in LOOPS.items():
        this = statistics.median(r[loop] for r in rates["this"])
        base = statistics.median(r[loop] for r in rates["baseline"])
        # Each round's pair ran back to back: its ratio cancels the machine's slow drifts.
        paired = [a[loop] / b[loop] for a, b in zip(rates["this"], rates["baseline"],
                                                    strict=True)]
        ratio = statistics.median(paired)
        summary[loop] = {"this_steps_per_s": this, "baseline_steps_per_s": base,
                         "paired_ratios": paired, "paired_ratio_median": ratio}
        rows.append([label, f"{base:,.0f}", f"{this:,.0f}",
                     f"{ratio:.2f}x ({min(paired):.2f}-{max(paired):.2f})"])
    payload = {"benchmark": "learner_speed_vs_commit", "rounds": args.rounds,
               "episodes_per_scenario": args.episodes, "scenarios": list(SCENARIOS),
               "commits": commits, "steps_per_s_all": rates, "loops": summary,
               "machine": machine_facts()}
    table = (
        "# The learned side's per-step speed against another commit\n\n"
        + markdown_table(["loop", f"baseline {commits['baseline']} (steps/s, median)",
                          f"this {commits['this']} (steps/s, median)",
                          "ratio, median of the rounds' pairs (range)"], rows)
        + f"\n`python benchmarks/learner_speed_vs_commit.py --baseline <checkout of "
        f"{commits['baseline']}> --rounds {args.rounds} --episodes {args.episodes}`: "
        f"{args.rounds} alternating rounds of fresh processes, one core each; the shipped "
        f"PPO-sensors student on {', '.join(SCENARIOS)}, {args.episodes} seeds each.\n"
    )
    json_path, md_path = write_results("learner_speed_vs_commit", payload, table, args.out)
    print(table)
    print(f"wrote {json_path} and {md_path}")


if __name__ == "__main__":
    main()
