"""The imitation recipe: a validated, frozen view of an ``imitate`` YAML file.

An imitation file trains a ``sensors`` (or ``state``) student by DAgger from the reference
policy (:mod:`baselines.imitate`). Its sections::

    obs_mode: sensors              # the student's raw observation mode (it sees the
                                   # frame-invariant learner observation built from it)
    tag_source: geometric
    teacher: reference             # reference, reference:constant_velocity (the seed's
                                   # pad model, which the first students learned from) or
                                   # reference:fast_descent (lands sooner, less precisely)
    teacher_overrides:             # optional: settings of that teacher changed, by dotted
      mpc.position_weight: 28.0    # key (ReferencePolicyConfig.with_overrides)
    training_overrides:            # env overrides under every mixture component's own
      sensors.gps.noise_m: 0.0     # (the selection scenarios do not get them)
    student:                       # the SB3 PPO network the student is (so that
      net_arch: [256, 256]         # `uav-land train --init-model` fine-tunes it)
      activation_fn: Tanh
      log_std_init: -2.3           # the action std it is saved with
      norm_obs_keys: [...]         # learner keys normalised by VecNormalize (extras too)
      extras: [battery_reserve]    # optional learner features (default: none), from
                                   # uav_land_env.wrappers.LEARNER_EXTRAS; last_command and
                                   # command_average are the student's own commands
      gamma: 0.995                 # of the VecNormalize return statistics it is saved with
    dagger:
      iterations: 12
      episodes_per_iteration: 120
      teacher_share: [1.0, 0.5, 0.0]   # by iterations since a component became active
      epochs: 4                    # passes over all data so far, per iteration ...
      min_gradient_steps: 3000     # ... or at least this many batches
      batch_size: 1024
      learning_rate: 1.0e-3
      max_episode_steps: 2400
      near_pad_weight: 4.0         # loss weight of states whose feet are within ...
      near_pad_distance_m: 1.0     # ... this distance of the landing point (others: 1)
      input_noise: {last_command: 0.5}  # Gaussian noise (in standard deviations of the
                                   # normalised input) added to these inputs in the fit only
    curriculum:                    # levels of the scenario mixture
      advance_at_success: 0.8      # measured student success over the active levels ...
      max_iterations_per_level: 3  # ... or this many iterations, whichever comes first
      levels:
        - - {scenario: rotated_starts, weight: 1.0}
          - {scenario: rotated_starts, overrides: {rover.speed_mps: 1.0}, weight: 1.0}
        - - ...
    selection:                     # checkpoint selection, on training seeds
      scenarios: [seed_straight, ...]
      episodes_per_scenario: 2
      final_candidates: 3          # optional: after the last iteration, re-fly the best 3
      final_episodes_per_scenario: 6   # on this many fresh selection seeds each, keep the best
      final_episodes_by_scenario: {straight_10: 20}   # optional: more where students differ

Every key is checked; an unknown or malformed one is a ``ValueError`` naming the file and
the key.

The selection keeps the iteration whose student did best on ``episodes_per_scenario``
episodes of each scenario. Two episodes each is a noisy measure (one crash moves a scenario
by 50 points), so the best iteration is often a lucky one; with ``final_candidates`` the
best few iterations by that measure are flown again after the last iteration, on
``final_episodes_per_scenario`` fresh selection seeds per scenario, and the best of them
on those alone is kept. ``final_episodes_by_scenario`` gives chosen scenarios more (or
fewer) final episodes than the rest: iterations differ by failures of one in ten or twenty
in a few hard scenarios, which six episodes seldom see.

``training_overrides`` changes the worlds the training episodes fly in, not the ones the
student is selected in. Its use is a ``state`` student: it reads the truth, while the
teacher decides from noisy sensors, so in the teacher's noisy worlds the same true state
gets different labels (descend or hold, as the estimate crosses a threshold) and the
student learns their mean. With the sensor noise off, the teacher's decisions follow the
truth the student reads; the selection still flies the standard scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uav_land_env import load_config
from uav_land_env.wrappers import LEARNER_EXTRAS, LEARNER_LAYOUTS, learner_layout

#: Teachers a recipe may name: the reference policy's command-line names.
TEACHERS = ("reference", "reference:constant_velocity", "reference:fast_descent")

_SECTIONS = {"obs_mode", "tag_source", "teacher", "teacher_overrides", "student", "dagger",
             "curriculum", "selection", "description", "training_overrides"}
_STUDENT = {"net_arch", "activation_fn", "log_std_init", "norm_obs_keys", "gamma", "extras"}
_DAGGER = {"iterations", "episodes_per_iteration", "teacher_share", "epochs",
           "min_gradient_steps", "batch_size", "learning_rate", "max_episode_steps",
           "near_pad_weight", "near_pad_distance_m", "input_noise"}
_CURRICULUM = {"advance_at_success", "max_iterations_per_level", "levels"}
_SELECTION = {"scenarios", "episodes_per_scenario", "final_candidates",
              "final_episodes_per_scenario", "final_episodes_by_scenario"}
_COMPONENT = {"scenario", "overrides", "weight", "name"}
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU")


@dataclass(frozen=True)
class MixtureComponent:
    """One scenario of the training mixture, with its overrides (the recipe's
    ``training_overrides`` under the component's own) and sampling weight."""

    name: str
    scenario: str
    overrides: dict[str, Any]
    weight: float
    level: int


@dataclass(frozen=True)
class ImitationConfig:
    """Everything :func:`baselines.imitate.imitate` needs (see the module docstring)."""

    path: str
    obs_mode: str
    tag_source: str
    teacher: str
    net_arch: tuple[int, ...]
    activation_fn: str
    log_std_init: float
    norm_obs_keys: tuple[str, ...]
    gamma: float
    extras: tuple[str, ...]
    iterations: int
    episodes_per_iteration: int
    teacher_share: tuple[float, ...]
    epochs: int
    min_gradient_steps: int
    batch_size: int
    learning_rate: float
    max_episode_steps: int
    near_pad_weight: float
    near_pad_distance_m: float
    input_noise: tuple[tuple[str, float], ...]
    training_overrides: dict[str, Any]
    advance_at_success: float
    max_iterations_per_level: int
    components: tuple[MixtureComponent, ...]
    selection_scenarios: tuple[str, ...]
    selection_episodes: int
    final_candidates: int = 0
    final_episodes: int = 6
    final_episodes_by_scenario: tuple[tuple[str, int], ...] = ()
    teacher_overrides: dict[str, Any] = field(default_factory=dict)

    def teacher_config(self) -> Any:
        """The teacher's ``ReferencePolicyConfig``: the named teacher with
        ``teacher_overrides``."""
        from baselines.evaluate import reference_policy_config

        return reference_policy_config(self.teacher).with_overrides(self.teacher_overrides)

    def final_episodes_of(self, scenario: str) -> int:
        """The final stage's episodes of one selection scenario."""
        return dict(self.final_episodes_by_scenario).get(scenario, self.final_episodes)

    @property
    def levels(self) -> int:
        return 1 + max(c.level for c in self.components)


def _mapping(where: str, value: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {type(value).__name__}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return value


def _number(where: str, value: Any, low: float, high: float, integer: bool = False) -> Any:
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or not low <= value <= high:
        raise ValueError(f"{where} must be {'an integer' if integer else 'a number'} in "
                         f"[{low:g}, {high:g}], got {value!r}")
    return int(value) if integer else float(value)


def _required(where: str, section: dict[str, Any], key: str) -> Any:
    if key not in section:
        raise ValueError(f"{where}: missing key {key!r}")
    return section[key]


def _input_noise(path: str | Path, value: Any,
                 norm_obs_keys: list[str]) -> tuple[tuple[str, float], ...]:
    """``dagger.input_noise``: normalised learner keys -> noise std (in standard deviations).

    Only normalised keys may be named, so that the std has the same meaning for every
    component of the input."""
    if not isinstance(value, dict):
        raise ValueError(f"{path}: dagger.input_noise must be a mapping of normalised "
                         f"learner keys to noise standard deviations, got {value!r}")
    noise = []
    for key, std in value.items():
        if key not in norm_obs_keys:
            raise ValueError(f"{path}: dagger.input_noise names {key!r}, which is not in "
                             f"student.norm_obs_keys; noise is in standard deviations of a "
                             f"normalised input, so add the key there first")
        noise.append((str(key), _number(f"{path}: dagger.input_noise.{key}", std, 0.0, 10.0)))
    return tuple(noise)


def load_imitation_config(path: str | Path) -> ImitationConfig:
    """Read and check an imitation YAML file (module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"imitation config {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not valid YAML: {error}") from None
    top = _mapping(str(path), data, _SECTIONS)
    obs_mode = _required(str(path), top, "obs_mode")
    if obs_mode not in LEARNER_LAYOUTS:
        raise ValueError(f"{path}: obs_mode must be one of {sorted(LEARNER_LAYOUTS)}, got "
                         f"{obs_mode!r}")
    teacher = top.get("teacher", "reference")
    if teacher not in TEACHERS:
        raise ValueError(f"{path}: teacher must be one of {', '.join(TEACHERS)}, got "
                         f"{teacher!r}")
    teacher_overrides = top.get("teacher_overrides") or {}
    if not isinstance(teacher_overrides, dict):
        raise ValueError(f"{path}: teacher_overrides must be a mapping of dotted reference "
                         f"policy settings (e.g. mpc.position_weight: 28.0), got "
                         f"{teacher_overrides!r}")
    tag_source = top.get("tag_source", "geometric")
    if tag_source not in ("geometric", "render"):
        raise ValueError(f"{path}: tag_source must be 'geometric' or 'render', got "
                         f"{tag_source!r}")
    student = _mapping(f"{path}: student", _required(str(path), top, "student"), _STUDENT)
    net_arch = student.get("net_arch", [256, 256])
    if not (isinstance(net_arch, list) and net_arch
            and all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in net_arch)):
        raise ValueError(f"{path}: student.net_arch must be a list of positive layer sizes, "
                         f"got {net_arch!r}")
    activation = student.get("activation_fn", "Tanh")
    if activation not in ACTIVATIONS:
        raise ValueError(f"{path}: student.activation_fn must be one of {ACTIVATIONS}, got "
                         f"{activation!r}")
    extras = student.get("extras", [])
    if not (isinstance(extras, list) and all(e in LEARNER_EXTRAS for e in extras)):
        raise ValueError(f"{path}: student.extras must be a list of optional learner "
                         f"features from {sorted(LEARNER_EXTRAS)}, got {extras!r}")
    keys = student.get("norm_obs_keys", [])
    layout = learner_layout(obs_mode, extras)
    if not isinstance(keys, list) or any(k not in layout for k in keys):
        bad = [k for k in keys if k not in layout] if isinstance(keys, list) else keys
        raise ValueError(f"{path}: student.norm_obs_keys has keys that are not in the "
                         f"{obs_mode} learner observation (with its extras): {bad!r}")
    dagger = _mapping(f"{path}: dagger", _required(str(path), top, "dagger"), _DAGGER)
    share = dagger.get("teacher_share", [1.0, 0.5, 0.0])
    if not (isinstance(share, list) and share):
        raise ValueError(f"{path}: dagger.teacher_share must be a non-empty list")
    share = tuple(_number(f"{path}: dagger.teacher_share[{i}]", v, 0.0, 1.0)
                  for i, v in enumerate(share))
    input_noise = _input_noise(path, dagger.get("input_noise", {}), keys)
    curriculum = _mapping(f"{path}: curriculum", _required(str(path), top, "curriculum"),
                          _CURRICULUM)
    levels = _required(f"{path}: curriculum", curriculum, "levels")
    if not (isinstance(levels, list) and levels and all(isinstance(lv, list) and lv
                                                        for lv in levels)):
        raise ValueError(f"{path}: curriculum.levels must be a non-empty list of non-empty "
                         "lists of mixture components")
    training = top.get("training_overrides") or {}
    if not isinstance(training, dict):
        raise ValueError(f"{path}: training_overrides must be a mapping of dotted env keys "
                         f"(e.g. sensors.gps.noise_m: 0.0), got {training!r}")
    components = []
    for level, entries in enumerate(levels):
        for i, entry in enumerate(entries):
            where = f"{path}: curriculum.levels[{level}][{i}]"
            entry = _mapping(where, entry, _COMPONENT)
            scenario = _required(where, entry, "scenario")
            overrides = entry.get("overrides") or {}
            if not isinstance(overrides, dict):
                raise ValueError(f"{where}.overrides must be a mapping of dotted keys")
            merged = {**training, **overrides}  # the component's own keys win
            try:
                load_config(scenario, merged)
            except (ValueError, TypeError) as error:
                hint = " (with training_overrides)" if training else ""
                raise ValueError(f"{where}{hint}: {error}") from None
            name = entry.get("name") or (scenario if not overrides else
                                         f"{scenario}+" + ",".join(f"{k}={v}" for k, v
                                                                   in overrides.items()))
            components.append(MixtureComponent(
                name=str(name), scenario=str(scenario), overrides=merged,
                weight=_number(f"{where}.weight", entry.get("weight", 1.0), 1e-6, 1e6),
                level=level))
    names = [c.name for c in components]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: mixture component names must be unique (set 'name:'), "
                         f"got {names}")
    selection = _mapping(f"{path}: selection", _required(str(path), top, "selection"),
                         _SELECTION)
    scenarios = _required(f"{path}: selection", selection, "scenarios")
    if not (isinstance(scenarios, list) and scenarios):
        raise ValueError(f"{path}: selection.scenarios must be a non-empty list")
    if len(scenarios) > 50:  # each scenario owns 100 seeds of a 5,000-seed block per stage
        raise ValueError(f"{path}: selection.scenarios lists {len(scenarios)} scenarios; "
                         "at most 50 (split the selection)")
    for scenario in scenarios:
        try:
            load_config(scenario)
        except (ValueError, TypeError) as error:
            raise ValueError(f"{path}: selection.scenarios: {error}") from None
    by_scenario = _mapping(f"{path}: selection.final_episodes_by_scenario",
                           selection.get("final_episodes_by_scenario", {}), set(scenarios))
    final_by_scenario = tuple(
        (name, _number(f"{path}: selection.final_episodes_by_scenario.{name}", count, 1, 100,
                       integer=True)) for name, count in by_scenario.items())
    config = ImitationConfig(
        path=str(path), obs_mode=obs_mode, tag_source=tag_source, teacher=teacher,
        net_arch=tuple(net_arch), activation_fn=activation,
        log_std_init=_number(f"{path}: student.log_std_init",
                             student.get("log_std_init", -2.3), -10.0, 2.0),
        norm_obs_keys=tuple(keys),
        gamma=_number(f"{path}: student.gamma", student.get("gamma", 0.995), 0.0, 1.0),
        extras=tuple(e for e in LEARNER_EXTRAS if e in extras),
        iterations=_number(f"{path}: dagger.iterations", dagger.get("iterations", 10), 1,
                           10_000, integer=True),
        episodes_per_iteration=_number(f"{path}: dagger.episodes_per_iteration",
                                       dagger.get("episodes_per_iteration", 100), 1,
                                       1_000_000, integer=True),
        teacher_share=share,
        epochs=_number(f"{path}: dagger.epochs", dagger.get("epochs", 6), 1, 10_000,
                       integer=True),
        min_gradient_steps=_number(f"{path}: dagger.min_gradient_steps",
                                   dagger.get("min_gradient_steps", 0), 0, 10_000_000,
                                   integer=True),
        batch_size=_number(f"{path}: dagger.batch_size", dagger.get("batch_size", 1024), 1,
                           10_000_000, integer=True),
        learning_rate=_number(f"{path}: dagger.learning_rate",
                              dagger.get("learning_rate", 1e-3), 1e-8, 1.0),
        max_episode_steps=_number(f"{path}: dagger.max_episode_steps",
                                  dagger.get("max_episode_steps", 2400), 1, 1_000_000,
                                  integer=True),
        near_pad_weight=_number(f"{path}: dagger.near_pad_weight",
                                dagger.get("near_pad_weight", 1.0), 1e-3, 1e3),
        near_pad_distance_m=_number(f"{path}: dagger.near_pad_distance_m",
                                    dagger.get("near_pad_distance_m", 1.0), 0.0, 100.0),
        input_noise=input_noise,
        training_overrides=dict(training),
        teacher_overrides=dict(teacher_overrides),
        advance_at_success=_number(f"{path}: curriculum.advance_at_success",
                                   curriculum.get("advance_at_success", 0.8), 0.0, 1.0),
        max_iterations_per_level=_number(
            f"{path}: curriculum.max_iterations_per_level",
            curriculum.get("max_iterations_per_level", 3), 1, 10_000, integer=True),
        components=tuple(components),
        selection_scenarios=tuple(scenarios),
        # At most 100: each scenario owns 100 selection seeds (imitate's seed layout).
        selection_episodes=_number(f"{path}: selection.episodes_per_scenario",
                                   selection.get("episodes_per_scenario", 2), 1, 100,
                                   integer=True),
        final_candidates=_number(f"{path}: selection.final_candidates",
                                 selection.get("final_candidates", 0), 0, 10_000,
                                 integer=True),
        final_episodes=_number(f"{path}: selection.final_episodes_per_scenario",
                               selection.get("final_episodes_per_scenario", 6), 1, 100,
                               integer=True),
        final_episodes_by_scenario=final_by_scenario,
    )
    try:  # every teacher setting checked now, not when the first episode starts
        config.teacher_config()
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: teacher_overrides: {error}") from None
    return config
