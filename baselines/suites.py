"""Evaluation suites: named lists of scenarios in ``configs/suites/*.yaml``.

A suite file holds a ``description`` and a ``scenarios`` list (names from
``configs/scenarios/`` or YAML paths)::

    description: Every scenario of the benchmark.
    scenarios: [seed_straight, straight_fast, circle]

``uav-land evaluate --suite standard`` evaluates every scenario of ``standard`` with the
same seeded episodes; :func:`load_suite` is the importable form.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from uav_land_env.config import SCENARIO_DIR, named_yaml_path, read_yaml_mapping, scenario_path

SUITE_DIR = SCENARIO_DIR.parent / "suites"
SUITE_KEYS = ("description", "scenarios")


@dataclass(frozen=True)
class Suite:
    """A named, ordered list of scenarios."""

    name: str
    description: str
    scenarios: tuple[str, ...]


def available_suites() -> list[str]:
    """Names of the suites shipped in ``configs/suites/``."""
    return sorted(path.stem for path in SUITE_DIR.glob("*.yaml"))


def suite_path(suite: str | Path) -> Path:
    """Resolve a suite name or a YAML path, with a clear error if neither exists."""
    return named_yaml_path("suite", suite, SUITE_DIR)


def load_suite(suite: str | Path) -> Suite:
    """Read and check a suite: known keys, a non-empty list of existing scenarios."""
    path = suite_path(suite)
    data = read_yaml_mapping(path)
    unknown = sorted(set(data) - set(SUITE_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                         f"{', '.join(SUITE_KEYS)}")
    scenarios = data.get("scenarios")
    if not isinstance(scenarios, list) or not scenarios:
        raise ValueError(f"{path}: 'scenarios' must be a non-empty list of scenario names")
    for index, scenario in enumerate(scenarios):
        if not isinstance(scenario, str):
            raise ValueError(f"{path}: scenarios[{index}] must be a scenario name, got "
                             f"{scenario!r}")
        try:
            scenario_path(scenario)
        except ValueError as error:
            raise ValueError(f"{path}: scenarios[{index}]: {error}") from error
    if len(set(scenarios)) != len(scenarios):
        raise ValueError(f"{path}: 'scenarios' lists a scenario twice")
    description = " ".join(str(data.get("description", "")).split())
    return Suite(name=path.stem, description=description, scenarios=tuple(scenarios))
