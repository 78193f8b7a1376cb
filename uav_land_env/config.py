"""Typed, validated configuration of an environment, and scenario loading.

A scenario is a YAML file under ``configs/scenarios/`` (or any path) holding a nested
mapping that overrides the defaults of :class:`EnvConfig`; ``overrides`` then apply dotted
keys on top (``{"rover.speed_mps": 2.0}``). Every part of the simulation owns its
parameters as a frozen dataclass that validates itself, so a bad value fails at load time
with an error that names the field; an unknown key fails with the closest valid names.

A mapping given for a section (in ``overrides``, or a scenario's ``tag_model:``) merges key
by key into what it overrides: ``{"rover": {"speed_mps": 2.0}}`` changes the speed of the
scenario's rover, not its trajectory. Inputs are bounded: at most
:data:`MAX_NESTING_DEPTH` levels of nesting and :data:`MAX_LIST_LENGTH` elements in a list
(100 fault windows, say); a YAML file must be UTF-8 text holding a non-empty mapping without
duplicate keys, and ``1e0`` in it is a number (YAML 1.2), not a string.

Example::

    config = load_config("seed_straight", {"rover.speed_mps": 2.0})
    config.rover.speed_mps  # 2.0
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_land_env.randomization import RandomizationConfig, check_randomization_fits
from uav_land_env.sensors.camera import CameraConfig
from uav_land_env.sensors.camera_effects import CameraEffectsConfig, _check_monotonic
from uav_land_env.sensors.camera_sensor import PerceptionConfig
from uav_land_env.sensors.detector import DetectorConfig
from uav_land_env.sensors.geometric_tags import GeometricTagModelConfig
from uav_land_env.sensors.navigation import SensorsConfig, check_rates
from uav_land_env.sensors.tag_bundle import TagBundleConfig
from uav_land_env.sensors.tag_model_file import fitted_tag_model
from uav_land_env.sim.airframe import AirframeConfig
from uav_land_env.sim.autopilot import AutopilotConfig
from uav_land_env.sim.battery import BatteryConfig
from uav_land_env.sim.faults import FaultsConfig
from uav_land_env.sim.rover import RoverConfig
from uav_land_env.sim.trajectories import MAX_ROVER_SPEED_MPS
from uav_land_env.sim.wind import WindConfig
from uav_land_env.validation import (
    check_choice,
    check_int_range,
    check_range,
    check_vector,
)

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def _installed_config_dir() -> Path:
    # In a source checkout (editable install) configs/ sits next to the package; in a
    # wheel it is installed as the uav_land_env.configs package data.
    if (CONFIG_DIR / "scenarios").is_dir():
        return CONFIG_DIR
    return Path(__file__).resolve().parent / "configs"


SCENARIO_DIR = _installed_config_dir() / "scenarios"

#: Deepest nesting of mappings and lists a configuration may have (EnvConfig needs 5:
#: ``faults.gps_dropout.windows[0].start_s``); deeper input is refused before Python's
#: recursion limit turns it into a RecursionError.
MAX_NESTING_DEPTH = 32
#: Most elements of a variable-length list (fault windows, gust times, tags). Every window
#: is checked at every step: 20,000 of them took 13 s to load and made a step 6x slower.
MAX_LIST_LENGTH = 100


@dataclass(frozen=True)
class SimConfig:
    """Rates of the simulation.

    Attributes:
        physics_hz: PyBullet and autopilot inner-loop rate.
        control_hz: agent step rate (one offboard setpoint per step); must divide
            ``physics_hz``.
        solver_iterations: PyBullet constraint-solver iterations per step.
    """

    physics_hz: float = 240.0
    control_hz: float = 20.0
    solver_iterations: int = 10

    def __post_init__(self) -> None:
        check_range("sim.physics_hz", self.physics_hz, 60.0, 2000.0)
        check_range("sim.control_hz", self.control_hz, 1.0, 240.0)
        check_int_range("sim.solver_iterations", self.solver_iterations, 1, 200)
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"sim.control_hz = {self.control_hz:g} must divide sim.physics_hz = "
                f"{self.physics_hz:g} (e.g. 10, 20, 30, 40, 60, 80, 120 or 240 for 240 Hz)"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.physics_hz / self.control_hz)

    @property
    def physics_dt_s(self) -> float:
        return 1.0 / self.physics_hz

    @property
    def control_dt_s(self) -> float:
        return 1.0 / self.control_hz


@dataclass(frozen=True)
class TaskConfig:
    """Start state and episode-ending rules.

    Attributes:
        start: ``"ground"`` (disarmed at home, as the reference system) or ``"airborne"``
            (armed in OFFBOARD near the rover, for RL curricula).
        drone_start_yaw_rad: heading at the start; ``drone_start_yaw_jitter_rad`` adds a
            uniform jitter.
        drone_start_yaw_jitter_rad: half-width of the uniform jitter added to
            ``drone_start_yaw_rad`` (0: none).
        airborne_height_m: (min, max) start height above the ground for airborne starts.
        airborne_offset_m: maximum horizontal start offset from the pad (uniform disc).
        airborne_match_rover_velocity: airborne starts move with the rover.
        crash_impact_speed_mps: relative speed at first contact above which it is a crash.
        crash_tilt_rad: tilt that counts as a crash (in contact, or in flight if beyond
            90 deg).
        landed_settle_time_s: continuous contact time that makes a landing.
        landed_max_relative_speed_mps: relative speed to the surface allowed at landing.
        landed_max_tilt_rad: tilt allowed at landing.
        max_altitude_m: above this height the episode ends ``out_of_bounds``.
        max_rover_distance_m: horizontal distance to the rover that ends it likewise.
        home_radius_m: a landing on the ground within this horizontal distance of the home
            point (world origin) is ``aborted`` (returned to launch), not ``landed_off_pad``.
    """

    start: str = "ground"
    drone_start_yaw_rad: float = 0.0
    drone_start_yaw_jitter_rad: float = 0.0
    airborne_height_m: tuple[float, float] = (2.0, 6.0)
    airborne_offset_m: float = 3.0
    airborne_match_rover_velocity: bool = True
    crash_impact_speed_mps: float = 1.0
    crash_tilt_rad: float = 1.0
    landed_settle_time_s: float = 0.3
    landed_max_relative_speed_mps: float = 0.5
    landed_max_tilt_rad: float = 0.35
    max_altitude_m: float = 30.0
    max_rover_distance_m: float = 100.0
    home_radius_m: float = 2.0

    def __post_init__(self) -> None:
        check_choice("task.start", self.start, ("ground", "airborne"))
        check_range("task.drone_start_yaw_rad", self.drone_start_yaw_rad, -math.pi, math.pi)
        check_range("task.drone_start_yaw_jitter_rad", self.drone_start_yaw_jitter_rad, 0, math.pi)
        low, high = check_vector("task.airborne_height_m", self.airborne_height_m, 2, 1.0, 25.0)
        if low > high:
            raise ValueError(f"task.airborne_height_m must be (min, max), got {(low, high)}")
        check_range("task.airborne_offset_m", self.airborne_offset_m, 0.0, 50.0)
        check_range("task.crash_impact_speed_mps", self.crash_impact_speed_mps, 0.1, 20.0)
        check_range("task.crash_tilt_rad", self.crash_tilt_rad, 0.1, math.pi / 2)
        check_range("task.landed_settle_time_s", self.landed_settle_time_s, 0.0, 5.0)
        check_range("task.landed_max_relative_speed_mps",
                    self.landed_max_relative_speed_mps, 0.0, 5.0)
        check_range("task.landed_max_tilt_rad", self.landed_max_tilt_rad, 0.0, math.pi / 2)
        if self.landed_max_tilt_rad > self.crash_tilt_rad:
            raise ValueError(
                f"task.landed_max_tilt_rad ({self.landed_max_tilt_rad:g}) must not exceed "
                f"task.crash_tilt_rad ({self.crash_tilt_rad:g}): a landing at that tilt would "
                "already be a crash"
            )
        check_range("task.max_altitude_m", self.max_altitude_m, 5.0, 500.0)
        check_range("task.max_rover_distance_m", self.max_rover_distance_m, 5.0, 10000.0)
        check_range("task.home_radius_m", self.home_radius_m, 0.0, 100.0)
        if high > self.max_altitude_m:
            raise ValueError("task.airborne_height_m must stay below task.max_altitude_m")


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the dense reward's named terms (see ``uav_land_env.reward``).

    Attributes:
        progress_weight: per metre of approach to the landing point.
        tracking_weight: per step descending above the pad with the tag in view (at best).
        tracking_descent_rate_mps: descent rate relative to the pad that earns the full
            tracking term (slower descents earn proportionally less, hovering nothing).
        smoothness_weight: per squared change of the normalised action.
        time_penalty: per step.
        success_bonus: on ``landed``.
        accuracy_bonus: extra on ``landed``, times ``exp(-error / accuracy_scale_m)``.
        accuracy_scale_m: touchdown error that earns 1/e of the accuracy bonus.
        crash_penalty: on ``crashed``, ``out_of_bounds`` and ``battery_depleted``.
        off_pad_penalty: on ``landed_off_pad``.
        abort_penalty: on ``aborted`` (returned home and landed there): small, so that a
            safe abort is worth more than a crash or an off-pad landing but never more
            than a landing.
        approach_cone_slope: 0 (default) or the slope of an approach cone over the pad:
            the progress term's distance then adds the height the feet are below
            ``min(slope * horizontal error, approach_cone_cap_m)`` above the pad, so the
            shortest way "closer" is over the rover's side, not into it.
        approach_cone_cap_m: height of the cone's top (its flat part far from the pad).
    """

    # Tuned for learning (the PPO recipes in configs/ppo/ pin the same values): progress x5 so that
    # approaching outweighs the action-noise penalties; a crash costs 10 and time 0.02 per
    # step, so trying a touchdown pays more than hovering to the time limit (with a crash
    # at 50 and time at 0.01 PPO hovered for 2 M steps and never touched down).
    progress_weight: float = 5.0
    tracking_weight: float = 0.1
    tracking_descent_rate_mps: float = 0.5
    smoothness_weight: float = 0.005
    time_penalty: float = 0.02
    success_bonus: float = 50.0
    accuracy_bonus: float = 50.0
    accuracy_scale_m: float = 0.05
    crash_penalty: float = 10.0
    off_pad_penalty: float = 10.0
    abort_penalty: float = 5.0
    approach_cone_slope: float = 0.0
    approach_cone_cap_m: float = 2.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_range(f"reward.{f.name}", getattr(self, f.name), 0.0, 1e6)
        check_range("reward.approach_cone_slope", self.approach_cone_slope, 0.0, 100.0)
        check_range("reward.approach_cone_cap_m", self.approach_cone_cap_m, 0.0, 100.0)
        check_range("reward.accuracy_scale_m", self.accuracy_scale_m, 1e-4, 10.0)
        check_range("reward.tracking_descent_rate_mps", self.tracking_descent_rate_mps,
                    0.01, 10.0)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an environment instance.

    The public calibration a real robot would also know (camera intrinsics and mount,
    tag layout, autopilot limits, rates) lives here; a controller may read it through
    ``env.unwrapped.config`` but never the simulator's internal state.

    Attributes:
        name: the scenario's name (``load_config`` makes it the YAML file's stem, or
            ``"custom"`` for a mapping, unless the scenario sets one).
        description: what the scenario tests, in a sentence or two (``uav-land
            scenarios`` prints it).
    """

    name: str = "default"
    description: str = ""
    sim: SimConfig = field(default_factory=SimConfig)
    airframe: AirframeConfig = field(default_factory=AirframeConfig)
    autopilot: AutopilotConfig = field(default_factory=AutopilotConfig)
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    rover: RoverConfig = field(default_factory=RoverConfig)
    bundle: TagBundleConfig = field(default_factory=TagBundleConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    # Defaults fitted against the rendered detector (configs/perception/*.yaml).
    tag_model: GeometricTagModelConfig = field(default_factory=fitted_tag_model)
    camera_effects: CameraEffectsConfig = field(default_factory=CameraEffectsConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    # Off by default: no fault, and the env skips fault handling altogether.
    faults: FaultsConfig = field(default_factory=FaultsConfig)
    # Off by default: calm air, and every episode flies the nominal configuration.
    wind: WindConfig = field(default_factory=WindConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not isinstance(self.description, str):
            raise TypeError("name and description must be strings")
        check_rates(self.sensors, self.sim.control_hz)
        check_distortion(self.camera_effects, self.camera)
        check_randomization_fits(self.randomization, self)
        check_rover_catchable(self)
        bundle_x, bundle_y = self.bundle.pad_size_m
        roof_x, roof_y = self.rover.roof_size_m
        if bundle_x > roof_x + 1e-9 or bundle_y > roof_y + 1e-9:
            raise ValueError(
                f"bundle.pad_size_m {self.bundle.pad_size_m} must fit on rover.roof_size_m "
                f"{self.rover.roof_size_m}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (YAML-ready) of every value."""
        return _to_plain(self)


def check_rover_catchable(config: EnvConfig) -> None:
    """Raise if the rover can drive as fast as the autopilot flies horizontally: the drone
    could then never close on a pad driving away from it. The top speed counts the speed
    jitter and the randomisation's speed offset."""
    rover = config.rover
    top_mps = rover.speed_mps + rover.speed_jitter_mps
    if config.randomization.enabled:
        top_mps += config.randomization.rover_speed_mps
    top_mps = min(top_mps, MAX_ROVER_SPEED_MPS)
    limit_mps = config.autopilot.max_horizontal_speed_mps
    if top_mps >= limit_mps:
        raise ValueError(
            f"the rover can drive at {top_mps:g} m/s (rover.speed_mps + rover.speed_jitter_mps"
            " + randomization.rover_speed_mps), not below autopilot.max_horizontal_speed_mps "
            f"= {limit_mps:g} m/s: the drone could never catch it; lower the rover's speed or "
            "raise autopilot.max_horizontal_speed_mps")


def check_distortion(effects: CameraEffectsConfig, camera: CameraConfig) -> None:
    """Raise if the lens distortion folds the image of ``camera`` (the remap of an RGB or
    rendered-tag env would fail at construction; here it fails at load time, whatever the
    obs_mode, naming the fields)."""
    if not effects.has_distortion:
        return
    try:
        _check_monotonic(effects, camera)
    except ValueError as error:
        raise ValueError(
            f"camera_effects.k1 = {effects.k1:g} and camera_effects.k2 = {effects.k2:g} fold "
            f"the image of the camera (camera.hfov_rad = {camera.hfov_rad:g}): the distorted "
            "radius stops growing before the image corner; use smaller |k1|, |k2| (both in "
            "[-1, 1], and monotonic out to the corner)"
        ) from error


# ----------------------------------------------------------------------------- loading
def available_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``configs/scenarios/``."""
    return sorted(path.stem for path in SCENARIO_DIR.glob("*.yaml"))


def scenario_path(scenario: str | Path) -> Path:
    """Resolve a scenario name or a YAML path, with a clear error if neither exists."""
    return named_yaml_path("scenario", scenario, SCENARIO_DIR)


def named_yaml_path(kind: str, name: str | Path, directory: Path) -> Path:
    """Resolve ``name`` as ``directory/<name>.yaml`` or, if it looks like one, a YAML path.

    ``kind`` ("scenario", "suite") names the thing in the errors: a path that does not
    exist, or an unknown name with the close matches and every available name.
    """
    if not isinstance(name, (str, Path)):
        raise TypeError(f"{kind} must be a name or a path, got {name!r}")
    candidate = Path(name)
    if candidate.suffix in (".yaml", ".yml") or len(candidate.parts) > 1:
        if not candidate.is_file():
            raise ValueError(f"{kind} file {str(candidate)!r} does not exist")
        return candidate
    path = directory / f"{name}.yaml"
    if not path.is_file():
        names = sorted(p.stem for p in directory.glob("*.yaml"))
        close = difflib.get_close_matches(str(name), names, n=3)
        hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
        raise ValueError(
            f"unknown {kind} {str(name)!r}.{hint} Available: {', '.join(names)} "
            "(or pass a path to a YAML file)"
        )
    return path


class _ConfigLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys (a second ``rover:`` block would
    silently replace the first), bounds the nesting (the composer recurses: 2,000 levels
    raise a RecursionError) and reads ``1e0`` as a float (YAML 1.2; PyYAML's 1.1 resolver
    wants a dot and a signed exponent and reads it as a string)."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)  # a binary file: the reader names it in every error
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_NESTING_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {MAX_NESTING_DEPTH} levels",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            _check_unique_keys(self, node)
        return super().construct_mapping(node, deep=deep)


def _check_unique_keys(loader: yaml.SafeLoader, node: yaml.MappingNode) -> None:
    first_line: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":  # "<<: *anchor" may be overridden
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            seen = key in first_line
        except TypeError:  # unhashable: SafeLoader names it
            continue
        if seen:
            raise yaml.constructor.ConstructorError(
                None, None,
                f"duplicate key {key!r} (first at line {first_line[key] + 1}): the second "
                "would silently replace the first; merge them", key_node.start_mark)
        first_line[key] = key_node.start_mark.line


_ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _load_yaml(path: Path) -> Any:
    with path.open("rb") as handle:
        # The reader decodes (and may raise) already in the constructor.
        loader = _ConfigLoader(handle)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """Load a YAML file that must hold a non-empty mapping, with errors naming the file
    (and the line): not UTF-8 text, malformed, duplicate keys, too deeply nested, empty."""
    path = Path(path)
    try:
        data = _load_yaml(path)
    except yaml.reader.ReaderError as error:  # bytes that are not text
        raise ValueError(f"{path} is not a UTF-8 YAML text file: {error}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"malformed YAML in {path}: {error}") from None
    if data is None:
        raise ValueError(f"{path} is empty (or holds only comments): it must hold a mapping "
                         "of configuration sections")
    if not isinstance(data, dict):
        raise ValueError(
            f"{path} must hold a mapping of configuration sections, got {type(data).__name__}"
        )
    return data


def load_config(
    scenario: str | Path | Mapping[str, Any] = "seed_straight",
    overrides: Mapping[str, Any] | None = None,
) -> EnvConfig:
    """Build an :class:`EnvConfig` from a scenario (name, path or mapping) and overrides.

    ``overrides`` maps dotted keys to values (``{"rover.speed_mps": 2.0}``); a mapping
    given for a section merges into it key by key (``{"rover": {"speed_mps": 2.0}}`` keeps
    the scenario's trajectory).
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise TypeError(f"overrides must be a mapping of dotted keys to values "
                        f"({{'rover.speed_mps': 2.0}}), got {type(overrides).__name__}")
    if isinstance(scenario, Mapping):
        data = _deep_copy(dict(scenario))
        data.setdefault("name", "custom")
    else:
        path = scenario_path(scenario)
        data = read_yaml_mapping(path)
        data.setdefault("name", path.stem)
    for key, value in (overrides or {}).items():
        _apply_override(data, key, value)
    return build_dataclass(EnvConfig, data, "")


def _apply_override(data: dict[str, Any], dotted_key: str, value: Any) -> None:
    if not isinstance(dotted_key, str) or not dotted_key:
        raise ValueError(f"override keys must be dotted strings, got {dotted_key!r}")
    parts = dotted_key.split(".")
    cls: Any = EnvConfig
    for depth, part in enumerate(parts):
        names = {f.name: f for f in dataclasses.fields(cls) if f.init}
        if part not in names:
            prefix = ".".join(parts[:depth])
            valid = [f"{prefix}.{n}" if prefix else n for n in names]
            close = difflib.get_close_matches(dotted_key, valid, n=3, cutoff=0.5)
            hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
            raise ValueError(
                f"unknown override key {dotted_key!r}.{hint} Valid keys here: {', '.join(valid)}"
            )
        hint_type = typing.get_type_hints(cls)[part]
        last = depth == len(parts) - 1
        if not last and not dataclasses.is_dataclass(hint_type):
            raise ValueError(f"override key {dotted_key!r}: {part!r} is a value, not a section")
        if not last:
            section = data.setdefault(part, {})
            if not isinstance(section, dict):
                raise ValueError(f"override key {dotted_key!r}: {part!r} is not a section")
            data, cls = section, hint_type
        elif dataclasses.is_dataclass(hint_type) and isinstance(value, Mapping):
            # A whole section merges: replacing it would reset every key not given (a
            # circle scenario's {"rover": {"speed_mps": 2}} would drive straight).
            data[part] = _merged(data.get(part), value, hint_type)
        else:
            data[part] = value


def _merged(base: Any, update: Mapping[str, Any], cls: type) -> dict[str, Any]:
    """``update`` merged key by key into the section mapping ``base`` of dataclass ``cls``:
    nested sections merge too, every other value (lists included) replaces. New dicts
    throughout, so neither input is changed. Unknown keys pass on to build_dataclass, which
    names them."""
    merged = dict(base) if isinstance(base, dict) else {}
    hints = typing.get_type_hints(cls)
    for key, value in update.items():
        hint = hints.get(key) if isinstance(key, str) else None
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            merged[key] = _merged(merged.get(key), value, hint)
        else:
            merged[key] = value
    return merged


def build_dataclass(cls: type, data: Mapping[str, Any], path: str) -> Any:
    """Instantiate dataclass ``cls`` from a nested mapping, checking keys and types."""
    if not isinstance(data, Mapping):
        raise TypeError(f"{path or 'configuration'} must be a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{path}.{key}" if path else str(key)
        if key not in fields:
            close = difflib.get_close_matches(str(key), list(fields), n=3)
            hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
            raise ValueError(
                f"unknown configuration key {name!r}.{hint} "
                f"Valid keys: {', '.join(fields)}"
            )
        fitted = _fitted_default(fields[key], hints[key])
        if fitted is not None and isinstance(value, Mapping):
            # A section whose default is not its class's (the tag model fitted against the
            # detector): the keys given change that default, not the class's guesses.
            value = _merged(_to_plain(fitted), value, hints[key])
        kwargs[key] = _coerce(hints[key], value, name)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as error:
        # Sections validate themselves; make sure the message carries the full dotted
        # name ("rover.speed_mps ...") whichever way the section spelled it.
        message = str(error)
        if not path or message.startswith(f"{path}."):
            raise
        first_word = message.split(" ", 1)[0].split("[", 1)[0]
        message = f"{path}.{message}" if first_word in fields else f"{path}: {message}"
        raise type(error)(message) from error


def _fitted_default(field_: dataclasses.Field, hint: Any) -> Any:
    """The default of a section field made by a factory other than its class (None if the
    field is no section, or its default is the class's own)."""
    factory = field_.default_factory
    if not dataclasses.is_dataclass(hint) or factory is dataclasses.MISSING or factory is hint:
        return None
    return factory()


def _is_real(value: Any) -> bool:
    # numpy scalars (np.float32, np.int64) are numbers.Real, np.bool_ is not; bool is, but
    # is refused so that `true` never passes for 1.0.
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _coerce(hint: Any, value: Any, name: str) -> Any:
    if dataclasses.is_dataclass(hint):
        return build_dataclass(hint, value, name)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        hint = next(o for o in options if o is not type(None))
        return _coerce(hint, value, name)
    if origin is tuple:
        if isinstance(value, np.ndarray) and value.ndim == 1:
            value = value.tolist()
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise TypeError(f"{name} must be a list, got {value!r}")
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) > MAX_LIST_LENGTH:
                raise ValueError(f"{name} must have at most {MAX_LIST_LENGTH} elements, got "
                                 f"{len(value)}")
            return tuple(_coerce(args[0], v, f"{name}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ValueError(f"{name} must have {len(args)} elements, got {len(value)}")
        pairs = enumerate(zip(args, value, strict=True))
        return tuple(_coerce(a, v, f"{name}[{i}]") for i, (a, v) in pairs)
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"{name} must be true or false, got {value!r}")
        return value
    if hint is float:
        if not _is_real(value):
            raise TypeError(f"{name} must be a number, got {value!r}")
        try:
            return float(value)
        except OverflowError:  # a Python int beyond float64 (a YAML 1e400 is already inf)
            raise ValueError(f"{name} must be a finite number, got an integer of "
                             f"{value.bit_length()} bits (beyond float64)") from None
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):  # np.int64 too
            raise TypeError(f"{name} must be an integer, got {value!r}")
        return int(value)
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"{name} must be a string, got {value!r}")
        return value
    return value


def _to_plain(value: Any) -> Any:
    # Only constructor fields: derived ones (the camera's focal length, ...) are not inputs.
    if dataclasses.is_dataclass(value):
        return {f.name: _to_plain(getattr(value, f.name))
                for f in dataclasses.fields(value) if f.init}
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_plain(v) for v in value]
    return value


def _deep_copy(value: Any, depth: int = 0) -> Any:
    if isinstance(value, (dict, list)) and depth >= MAX_NESTING_DEPTH:
        raise ValueError(f"the scenario mapping is nested deeper than {MAX_NESTING_DEPTH} "
                         "levels")
    if isinstance(value, dict):
        return {k: _deep_copy(v, depth + 1) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v, depth + 1) for v in value]
    return value
