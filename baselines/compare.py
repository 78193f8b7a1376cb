"""Compare evaluations: one table (policy x scenario) and a chart of success rates.

Reads the JSON files that :func:`baselines.evaluate.write_evaluation` writes (``uav-land
evaluate --out DIR`` leaves ``DIR/evaluation.json``) and writes ``<name>.md``,
``<name>.csv`` and ``<name>.png`` (a colour grid). Each cell is ``success % [Wilson 95 %] /
median touchdown error cm``, e.g. ``97 [92, 99] / 2.3``; ``-`` where a policy was not evaluated on
a scenario (or never landed, for the error).

Example::

    from baselines.compare import compare
    compare(["results/eval_ref/evaluation.json", "results/eval_ppo/evaluation.json"], "out")
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.evaluate import headline_rate

CELL_FORMAT = "success % [Wilson 95 %] / median touchdown error (cm)"
_REQUIRED = {"policy": str, "scenario": str, "episodes": int, "success_rate": (int, float),
             "success_rate_wilson95": list, "touchdown_error_median_m": (int, float, type(None))}


def _check_summary(path: Path, index: int, summary: Any) -> dict[str, Any]:
    where = f"{path}: summaries[{index}]"
    if not isinstance(summary, dict):
        raise ValueError(f"{where} must be an object, got {type(summary).__name__}")
    for key, kind in _REQUIRED.items():
        if key not in summary:
            raise ValueError(f"{where} lacks {key!r}; is this a file written by "
                             "baselines.evaluate.write_evaluation (uav-land evaluate)?")
        value = summary[key]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ValueError(f"{where}.{key} has the wrong type: {value!r}")
    rate = summary["success_rate"]
    interval = summary["success_rate_wilson95"]
    if not 0.0 <= rate <= 1.0 or summary["episodes"] < 1:
        raise ValueError(f"{where}: success_rate {rate!r} / episodes {summary['episodes']!r} "
                         "out of range")
    if (len(interval) != 2 or not all(isinstance(v, (int, float)) for v in interval)
            or not 0.0 <= interval[0] <= rate + 1e-9
            or not rate - 1e-9 <= interval[1] <= 1.0):
        raise ValueError(f"{where}.success_rate_wilson95 must be [low, high] around the "
                         f"success rate, got {interval!r}")
    error = summary["touchdown_error_median_m"]
    if error is not None and not (math.isfinite(error) and error >= 0):
        raise ValueError(f"{where}.touchdown_error_median_m must be >= 0, got {error!r}")
    return summary


def read_summaries(path: str | Path) -> list[dict[str, Any]]:
    """The per-scenario summaries of one evaluation JSON file, checked."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"evaluation file {str(path)!r} does not exist")
    try:
        payload = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not valid JSON ({error})") from None
    summaries = payload.get("summaries") if isinstance(payload, dict) else None
    if not isinstance(summaries, list) or not summaries:
        raise ValueError(f"{path} has no 'summaries' list; expected a file written by "
                         "baselines.evaluate.write_evaluation (uav-land evaluate)")
    return [_check_summary(path, i, s) for i, s in enumerate(summaries)]


def format_cell(summary: dict[str, Any] | None) -> str:
    """``"97 [92, 99] / 2.3"``: success %, its Wilson 95 % interval, median error in cm
    (``"safe 100 [96, 100] / -"``, the safe-end rate, on an abort scenario)."""
    if summary is None:
        return "-"
    prefix, rate, (low, high) = headline_rate(summary)
    error = summary["touchdown_error_median_m"]
    error_text = "-" if error is None else f"{100 * error:.1f}"
    return f"{prefix}{100 * rate:.0f} [{100 * low:.0f}, {100 * high:.0f}] / {error_text}"


def collect(paths: Sequence[str | Path]) -> tuple[list[str], list[str], dict]:
    """Policies and scenarios in order of first appearance, and the (policy, scenario)
    summaries; the same pair in two files is an error (which one would be meant?)."""
    if not paths:
        raise ValueError("give at least one evaluation JSON file")
    policies: list[str] = []
    scenarios: list[str] = []
    cells: dict[tuple[str, str], dict[str, Any]] = {}
    origin: dict[tuple[str, str], Path] = {}
    for path in map(Path, paths):
        for summary in read_summaries(path):
            key = (summary["policy"], summary["scenario"])
            if key in cells:
                raise ValueError(f"policy {key[0]!r} on scenario {key[1]!r} appears in both "
                                 f"{origin[key]} and {path}; compare one of them")
            cells[key], origin[key] = summary, path
            if key[0] not in policies:
                policies.append(key[0])
            if key[1] not in scenarios:
                scenarios.append(key[1])
    return policies, scenarios, cells


def _markdown(policies, scenarios, cells, sources) -> str:
    lines = [f"| policy | {' | '.join(scenarios)} |", "|---|" + "---|" * len(scenarios)]
    for policy in policies:
        row = [format_cell(cells.get((policy, s))) for s in scenarios]
        lines.append(f"| {policy} | {' | '.join(row)} |")
    counts = sorted({s["episodes"] for s in cells.values()})
    episodes = (f"{counts[0]} episodes per cell" if len(counts) == 1
                else f"episodes per cell: {', '.join(map(str, counts))}")
    return ("# Comparison\n\n" + "\n".join(lines) + "\n\n"
            f"Cells: {CELL_FORMAT}; {episodes}; `-`: not evaluated (or no landing, for the "
            "error); `safe`: the safe-end rate (landed or aborted) of a scenario whose right "
            "end is an abort.\n\nSources: " + ", ".join(f"`{p}`" for p in sources) + "\n")


def _short_policy(policy: str) -> str:
    """``ppo:results/models/ppo_sensors/model.zip`` -> ``ppo:ppo_sensors``, for axis labels."""
    if policy.startswith("ppo:"):
        path = Path(policy[4:])
        return f"ppo:{(path.parent if path.suffix == '.zip' else path).name}"
    return policy


def success_chart(policies, scenarios, cells, png_path: Path) -> None:
    """A policy x scenario grid coloured by success rate (the safe-end rate on an abort
    scenario), each cell printing the rate and the median touchdown error: readable at a
    glance for a whole suite, where grouped bars of 14+ scenarios were not."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rates = np.full((len(policies), len(scenarios)), np.nan)
    for i, policy in enumerate(policies):
        for j, scenario in enumerate(scenarios):
            if (policy, scenario) in cells:
                rates[i, j] = 100 * headline_rate(cells[(policy, scenario)])[1]
    figure = Figure(figsize=(2.5 + 0.95 * len(scenarios), 1.6 + 0.75 * len(policies)),
                    constrained_layout=True)
    FigureCanvasAgg(figure)
    axis = figure.subplots()
    image = axis.imshow(np.ma.masked_invalid(rates), cmap="RdYlGn", vmin=0, vmax=100,
                        aspect="auto")
    for i, policy in enumerate(policies):
        for j, scenario in enumerate(scenarios):
            summary = cells.get((policy, scenario))
            if summary is None:
                axis.text(j, i, "-", ha="center", va="center", fontsize=10, color="0.4")
                continue
            prefix, rate, _ = headline_rate(summary)
            error = summary["touchdown_error_median_m"]
            text = f"{prefix}{100 * rate:.0f} %"
            if error is not None:
                text += f"\n{100 * error:.1f} cm"
            dark = 25 <= 100 * rate <= 75  # the colour map's light middle
            axis.text(j, i, text, ha="center", va="center", fontsize=9,
                      color="black" if dark or rate > 0.75 else "white")
    axis.set_xticks(range(len(scenarios)), scenarios, rotation=35, ha="right",
                    fontsize=10)
    axis.set_yticks(range(len(policies)), [_short_policy(p) for p in policies], fontsize=10)
    colorbar = figure.colorbar(image, ax=axis, fraction=0.025, pad=0.01)
    colorbar.set_label("success % (safe end on an abort scenario)", fontsize=9)
    axis.set_title("Success per scenario, and median touchdown error", fontsize=12)
    figure.savefig(png_path, dpi=100)


def compare(
    evaluation_json_paths: Sequence[str | Path], out_dir: str | Path, name: str = "comparison",
) -> dict[str, Path]:
    """Write ``<name>.md``, ``<name>.csv`` (rows: policies, columns: scenarios) and
    ``<name>.png`` (:func:`success_chart`); returns the paths."""
    policies, scenarios, cells = collect(evaluation_json_paths)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {ext: out / f"{name}.{ext}" for ext in ("md", "csv", "png")}
    paths["md"].write_text(_markdown(policies, scenarios, cells, evaluation_json_paths))
    with paths["csv"].open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["policy", *scenarios])
        for policy in policies:
            writer.writerow([policy, *(format_cell(cells.get((policy, s))) for s in scenarios)])
    success_chart(policies, scenarios, cells, paths["png"])
    return paths


def add_compare_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-land compare``."""
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="evaluation JSON files written by uav-land evaluate "
                        "(DIR/evaluation.json)")
    parser.add_argument("--out", default="runs/compare",
                        help="output folder (default: runs/compare)")
    parser.add_argument("--name", default="comparison",
                        help="file name stem of the outputs (default: comparison)")
    return parser


def run_compare(args: argparse.Namespace) -> int:
    """``uav-land compare``: print the table, write it; 2 for missing or malformed files."""
    try:
        paths = compare(args.files, args.out, args.name)
    except ValueError as error:
        print(f"uav-land compare: error: {error}", file=sys.stderr)
        return 2
    print(paths["md"].read_text())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
