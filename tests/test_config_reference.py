"""The generated configuration reference and ``uav-land config``."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import yaml

from baselines.cli import main
from baselines.config_reference import (
    REFERENCE_PATH,
    config_keys,
    config_reference_markdown,
    resolved_config_yaml,
)
from uav_land_env import EnvConfig

ROOT = Path(__file__).resolve().parent.parent


def _leaf_keys(cls: type, prefix: str = "") -> list[str]:
    """Every leaf key of ``cls``, walked independently of the module under test."""
    keys = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if dataclasses.is_dataclass(hints[f.name]):
            keys += _leaf_keys(hints[f.name], f"{prefix}{f.name}.")
        else:
            keys.append(f"{prefix}{f.name}")
    return keys


def test_the_committed_reference_is_the_generated_one() -> None:
    committed = (ROOT / REFERENCE_PATH).read_text(encoding="utf-8")
    assert committed == config_reference_markdown(), (
        "configs/REFERENCE.md is stale: run `uav-land config --write configs/REFERENCE.md`"
    )


def test_every_leaf_key_is_in_the_reference_with_a_meaning() -> None:
    leaves = _leaf_keys(EnvConfig)
    items = {item.key: item for item in config_keys()}
    assert list(items) == leaves
    undocumented = [key for key in leaves if not items[key].meaning.strip()]
    assert not undocumented, (
        f"document these fields (an Attributes: entry or an inline # comment): {undocumented}"
    )
    rows = {line.split("|")[1].strip(): line for line in config_reference_markdown().splitlines()
            if line.startswith("| `")}
    for key in leaves:
        row = rows[f"`{key}`"]
        assert row.rstrip(" |").split("|")[-1].strip(), key


def test_the_reference_reports_types_defaults_and_sections() -> None:
    items = {item.key: item for item in config_keys()}
    assert items["rover.speed_mps"].type == "float"
    assert items["rover.speed_mps"].default == EnvConfig().rover.speed_mps
    assert items["task.airborne_height_m"].type == "tuple[float, float]"
    assert items["rover.start_distance_range_m"].type == "tuple[float, float] | None"
    assert items["sensors.gps.noise_m"].section == "sensors.gps"
    # The tag model's default is the fitted one, not its class's own.
    assert items["tag_model.min_edge_px"].default == list(EnvConfig().tag_model.min_edge_px)
    # An inherited field takes its base class's documentation.
    assert items["faults.gps_bias_jump.rate_per_min"].meaning.startswith("random events")
    markdown = config_reference_markdown()
    assert "### `sensors.gps`" in markdown and "### `faults.gps_bias_jump`" in markdown
    assert "| key | type | default | meaning |" in markdown


def test_resolved_yaml_parses_back_with_the_scenario_and_overrides() -> None:
    text = resolved_config_yaml("circle")
    assert text.startswith("#") and "circle" in text.splitlines()[0]
    data = yaml.safe_load(text)
    assert data["rover"]["trajectory"] == "circle"
    overridden = yaml.safe_load(resolved_config_yaml("circle", {"rover.speed_mps": 2.0}))
    assert overridden["rover"]["speed_mps"] == 2.0
    assert overridden["rover"]["trajectory"] == "circle"


def test_cli_prints_a_scenario_and_refuses_an_unknown_one(capsys) -> None:
    assert main(["config", "circle"]) == 0
    out = capsys.readouterr().out
    assert yaml.safe_load(out)["rover"]["trajectory"] == "circle"

    assert main(["config", "nope"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("uav-land config: error: unknown scenario 'nope'")


def test_cli_prints_and_writes_the_reference(capsys, tmp_path) -> None:
    assert main(["config"]) == 0
    assert capsys.readouterr().out == config_reference_markdown()
    target = tmp_path / "REFERENCE.md"
    assert main(["config", "--write", str(target)]) == 0
    assert target.read_text(encoding="utf-8") == config_reference_markdown()
    assert str(target) in capsys.readouterr().out
