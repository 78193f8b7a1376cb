"""Start-up time: ``import uav_land_env``, ``import controllers`` and ``uav-land --help``.

Each command runs ``--runs`` times in a fresh Python process, interleaved with a bare
interpreter (``python -c pass``) so that the machine's load shows in both; the median wall
time of each, and its excess over the bare interpreter.

Run:  python benchmarks/startup.py [--runs 15]
Writes results/benchmarks/startup.{json,md}.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from baselines.arguments import positive_int  # noqa: E402
from benchmarks._common import (  # noqa: E402
    add_out_argument,
    machine_facts,
    markdown_table,
    write_results,
)


def _commands() -> dict[str, list[str]]:
    cli = shutil.which("uav-land")
    help_command = [cli, "--help"] if cli else [sys.executable, "-m", "baselines.cli", "--help"]
    return {
        "python -c pass": [sys.executable, "-c", "pass"],
        "import uav_land_env": [sys.executable, "-c", "import uav_land_env"],
        "import controllers": [sys.executable, "-c", "import controllers"],
        "uav-land --help": help_command,
    }


def _wall_s(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=positive_int, default=15)
    add_out_argument(parser)
    args = parser.parse_args(argv)
    commands = _commands()
    times: dict[str, list[float]] = {name: [] for name in commands}
    for command in commands.values():  # warm the file cache
        _wall_s(command)
    for _ in range(args.runs):
        for name, command in commands.items():
            times[name].append(_wall_s(command))
    bare = statistics.median(times["python -c pass"])
    rows, medians = [], {}
    for name, values in times.items():
        median = statistics.median(values)
        medians[name] = median
        rows.append([f"`{name}`", f"{median:.3f}", f"{median - bare:.3f}"])
    facts = machine_facts()
    command = "python benchmarks/startup.py " + " ".join(argv or sys.argv[1:])
    payload = {"command": command, "machine": facts, "runs": args.runs,
               "median_s": medians, "samples_s": times}
    md = (f"# Start-up time (commit {facts['commit']})\n\n"
          + markdown_table(["command", "median wall (s)", "beyond a bare interpreter (s)"],
                           rows)
          + f"\n`{command.strip()}`: each a fresh process, {args.runs} interleaved runs.\n")
    write_results("startup", payload, md, args.out)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
