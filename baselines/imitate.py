"""DAgger from the reference policy into a learned student with a frame-invariant view.

The teacher is :class:`~controllers.ReferencePolicy`: it acts from the same ``sensors``
observation the student has (never from truth) and lands across the whole standard suite,
so its actions are legal labels for a sensors student. DAgger (Ross et al., 2011) flies
episodes with the teacher, the student, or a mix, and labels *every visited state* with
the teacher's action, so the student learns to recover from its own mistakes:

* each mixture component (a scenario with overrides) is flown by the teacher with
  probability ``teacher_share[k]`` in the ``k``-th iteration since it became active, by the
  student otherwise; the teacher keeps observing (its estimators and mission tree run on
  every step) so its label is always what it would do from there;
* the student is an SB3 PPO actor (``MultiInputPolicy``) on the learner observation of
  :mod:`uav_land_env.wrappers`, and acts in the same heading frame (the teacher's ENU
  setpoints are rotated into it for the labels); its action mean is fitted to the labels
  by mean squared error in physical units (m/s, rad/s), on all data so far (``epochs``
  passes, at least ``min_gradient_steps`` batches); states whose feet were within
  ``near_pad_distance_m`` of the landing point can weigh ``near_pad_weight`` times more
  (the distance is simulator truth, used only as a loss weight, never as an input);
  ``input_noise`` adds Gaussian noise to named normalised inputs in the fit only (a
  student that reads its own previous command would otherwise copy it);
* the **curriculum** is a list of levels of mixture components. The next level joins the
  mixture once the student's measured success over the active components reaches
  ``advance_at_success`` (or after ``max_iterations_per_level``). Within the active ones,
  episodes go to components in proportion to ``weight * (failure rate + 0.1)``, measured on
  the student's own episodes, so practice goes where the student fails;
* after each fit the student flies ``selection.episodes_per_scenario`` episodes of each
  selection scenario (the standard suite) on selection seeds; the best iteration by mean
  success (``aborted`` counts in ``low_battery``), then by median touchdown error, is kept;
* with ``selection.final_candidates`` (k), the k best iterations by that score are kept in
  memory and, after the last iteration, flown again on
  ``selection.final_episodes_per_scenario`` fresh selection seeds per scenario (or
  ``final_episodes_by_scenario``'s count for the scenarios it names); the best of
  them by the same score on those seeds alone (not pooled with the first, which picked
  them for being lucky too) becomes ``model.zip``.

Every episode is seeded from :data:`IMITATION_SEED_BASE` or :data:`SELECTION_SEED_BASE`,
never from the protocol's 0-99. A state student (``obs_mode: state``) is trained the same
way: the teacher still flies from sensors, the student reads the privileged observation.

Writes into ``out_dir``: ``model.zip`` + ``vecnormalize.npz`` / ``.pkl`` (the selected student,
loadable by ``--policy ppo:OUT`` and ``uav-land train --init-model``), ``final/`` (the last
iteration's), with a final stage ``candidates/iteration_NN/`` (each candidate it flew),
``imitate.json`` (command, settings, per-iteration history) and
``imitation_curve.png``; with ``save_dataset`` (``--save-dataset``) also ``dataset.npz``, every
labelled sample (:func:`load_dataset`), for fitting other students offline::

    python -m baselines.imitate --config configs/ppo/ppo_sensors/imitate.yaml --out runs/x
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.action_fit import fit_action_mean
from baselines.evaluate import ABORT_SCENARIOS
from baselines.imitation_config import ImitationConfig, MixtureComponent, load_imitation_config
from baselines.imitation_flights import Flight, FlightPool
from baselines.normalization import FrozenNormalizer, save_statistics
from baselines.numpy_actor import NumpyActor
from uav_land_env import ENV_ID
from uav_land_env.wrappers import (
    LearnerFeatures,
    LearnerObservation,
)

RL_EXTRA_HINT = "imitation needs stable-baselines3 and torch: pip install -e '.[rl]'"
#: Training episodes are seeded from here on, selection episodes from the next base: both
#: far from the protocol's seeds (0, 1, ...), PPO's (1e6) and the state distillation's.
IMITATION_SEED_BASE = 2_000_000
SELECTION_SEED_BASE = 2_900_000
SAFE_END = {"landed"}
SAFE_END_LOW_BATTERY = {"landed", "aborted"}


def _safe(scenario: str, outcome: str) -> bool:
    """Success as the benchmark counts it: in ``low_battery`` an abort is right too."""
    return outcome in (SAFE_END_LOW_BATTERY if scenario in ABORT_SCENARIOS else SAFE_END)


class Student:
    """The SB3 PPO model being fitted, with its observation statistics."""

    def __init__(self, config: ImitationConfig, seed: int) -> None:
        try:
            import torch
            from stable_baselines3 import PPO
            from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
        except ImportError as error:  # pragma: no cover - depends on the extra
            raise ImportError(RL_EXTRA_HINT) from error
        self.config = config
        first = config.components[0]

        def make() -> gym.Env:
            return LearnerObservation(gym.make(
                ENV_ID, obs_mode=config.obs_mode, scenario=first.scenario,
                tag_source=config.tag_source, overrides=first.overrides or None),
                extras=config.extras)

        # The holder env only gives the model and the statistics their spaces.
        self.holder = VecNormalize(DummyVecEnv([make]), training=True, norm_obs=True,
                                   norm_reward=True, clip_obs=10.0, gamma=config.gamma,
                                   norm_obs_keys=list(config.norm_obs_keys))
        policy_kwargs = {"net_arch": dict(pi=list(config.net_arch), vf=list(config.net_arch)),
                         "activation_fn": getattr(torch.nn, config.activation_fn),
                         "log_std_init": config.log_std_init}
        self.model = PPO("MultiInputPolicy", self.holder, device="cpu", seed=seed, verbose=0,
                         policy_kwargs=policy_kwargs, gamma=config.gamma)
        self.policy = self.model.policy
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=config.learning_rate)
        self._actor: NumpyActor | None = None
        self._normalize: Any = None

    def act(self, features: dict[str, np.ndarray]) -> np.ndarray:
        """The deterministic action for one learner observation.

        Computed as evaluation computes it (:class:`~baselines.policy_loading.PPOPolicy`):
        the statistics' float32 normalisation and the float64 numpy actor, so the student
        that DAgger flies and selects is, to the bit, the one ``--policy ppo:`` evaluates.
        """
        if self._actor is None:  # a snapshot of the weights and statistics as they are now
            self._actor = NumpyActor(self.policy)
            self._normalize = FrozenNormalizer(self.holder).normalize_obs
        return self._actor(self._normalize(features), False)

    def changed(self) -> None:
        """Say that the weights or statistics changed: the next :meth:`act` re-reads them."""
        self._actor = None

    def update_statistics(self, batch: dict[str, np.ndarray]) -> None:
        for key in self.config.norm_obs_keys:
            self.holder.obs_rms[key].update(batch[key])
        self.changed()

    def fit(self, observations: dict[str, np.ndarray], labels: np.ndarray,
            rng: np.random.Generator, pad_distance_m: np.ndarray | None = None) -> float:
        """Fit the action mean to ``labels`` (physical units); the last epoch's mean loss
        (``epochs`` passes over the data, at least ``min_gradient_steps`` batches).

        With ``near_pad_weight`` other than 1, samples whose feet were within
        ``near_pad_distance_m`` of the landing point (``pad_distance_m``, one per label)
        weigh that much more: a 0.1 m/s error is a few centimetres at touchdown but nothing
        in the chase, and unweighted MSE is dominated by the chase's larger setpoints."""
        c = self.config
        weights = None
        if c.near_pad_weight != 1.0 and pad_distance_m is not None:
            weights = np.where(pad_distance_m <= c.near_pad_distance_m, c.near_pad_weight, 1.0)
        # The statistics do not change during a fit; SB3's normalize_obs would deep-copy
        # the whole dataset first.
        normalised = FrozenNormalizer(self.holder).normalize_obs(observations)
        loss = fit_action_mean(self.policy, self.optimizer, normalised, labels, c.epochs,
                               c.batch_size, rng, c.min_gradient_steps, weights=weights,
                               input_noise=dict(c.input_noise))
        self.changed()
        return loss

    def snapshot(self) -> dict[str, Any]:
        """A copy of the weights and observation statistics (:meth:`restore` puts it back)."""
        import copy

        return {"policy": copy.deepcopy(self.policy.state_dict()),
                "obs_rms": copy.deepcopy(self.holder.obs_rms)}

    def restore(self, snapshot: dict[str, Any]) -> None:
        """Make the student the one :meth:`snapshot` copied."""
        import copy

        self.policy.load_state_dict(snapshot["policy"])
        self.holder.obs_rms = copy.deepcopy(snapshot["obs_rms"])
        self.changed()

    def save(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.model.save(str(folder / "model.zip"))
        save_statistics(self.holder, folder)

    def close(self) -> None:
        self.holder.close()


class Episodes:
    """Flies seeded episodes of mixture components and selection scenarios."""

    def __init__(self, config: ImitationConfig) -> None:
        self.config = config
        self._envs: dict[tuple[str, str], gym.Env] = {}
        self.teacher = None

    def env(self, scenario: str, overrides: dict[str, Any]) -> gym.Env:
        key = (scenario, json.dumps(overrides, sort_keys=True))
        if key not in self._envs:
            # The teacher flies from sensors; a state student reads the privileged truth.
            self._envs[key] = gym.make(ENV_ID, obs_mode="sensors", scenario=scenario,
                                       tag_source=self.config.tag_source,
                                       overrides=overrides or None,
                                       max_episode_steps=self.config.max_episode_steps)
            if self.teacher is None:
                from controllers import ReferencePolicy

                # The recipe's teacher by its policy name and overrides (a recipe pins the
                # one its shipped model learned from).
                self.teacher = ReferencePolicy.for_env(self._envs[key],
                                                       self.config.teacher_config())
        return self._envs[key]

    def fly(self, scenario: str, overrides: dict[str, Any], seed: int, student: Student,
            by_teacher: bool, label: bool
            ) -> tuple[str, float | None, dict | None, np.ndarray, np.ndarray]:
        """One episode: (outcome, touchdown error, learner observations, teacher labels,
        true distance of the feet to the landing point at each labelled step, or none when
        the loss is not weighted).

        The distance is simulator truth (``env.truth()``). It only weights the imitation
        loss; the student never reads it."""
        env = self.env(scenario, overrides)
        inner = env.unwrapped
        features = LearnerFeatures(self.config.obs_mode, inner.config.sim.control_dt_s,
                                   extras=self.config.extras)
        obs, _ = env.reset(seed=seed)
        rows: dict[str, list[np.ndarray]] = defaultdict(list)
        labels: list[np.ndarray] = []
        distances: list[float] = []
        leg_m = inner.config.airframe.leg_length_m
        weighted = label and self.config.near_pad_weight != 1.0
        start = True
        while True:
            raw = obs if self.config.obs_mode == "sensors" else inner.privileged_observation()
            learner = features(raw)
            teacher_action = None
            if label or by_teacher:
                teacher_action, _ = self.teacher.predict(obs, episode_start=start)
            start = False
            if label:
                for key, value in learner.items():
                    rows[key].append(value)
                # The student's action for the teacher's command: in this observation's
                # heading frame (relative to the pad with the action_reference feature).
                labels.append(features.from_world(teacher_action))
                if weighted:  # only the loss weight reads it
                    truth = inner.truth()
                    drone, pad = truth["drone_position_m"], truth["landing_point_m"]
                    distances.append(math.hypot(pad[0] - drone[0], pad[1] - drone[1],
                                                drone[2] - leg_m - pad[2]))
            if by_teacher:
                action = teacher_action
                features.record_command(action)  # the command extras remember what was sent
            else:
                action = features.to_world(student.act(learner))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                outcome = info.get("outcome") or "timeout"
                error = info.get("touchdown_error_m")
                data = {k: np.stack(v) for k, v in rows.items()} if label else None
                return (outcome, None if error is None else float(error), data,
                        np.stack(labels) if label else np.zeros((0, 4), np.float32),
                        np.asarray(distances, dtype=np.float64))

    def close(self) -> None:
        for env in self._envs.values():
            env.close()


def _allocate(components: list[MixtureComponent], failure: dict[str, float], episodes: int,
              rng: np.random.Generator) -> list[MixtureComponent]:
    """``episodes`` components drawn in proportion to weight * (failure rate + 0.1)."""
    weights = np.array([c.weight * (failure.get(c.name, 1.0) + 0.1) for c in components])
    picks = rng.choice(len(components), size=episodes, p=weights / weights.sum())
    return [components[i] for i in picks]


def imitate(
    config_path: str | Path,
    out_dir: str | Path,
    init_model: str | Path | None = None,
    seed: int = 0,
    iterations: int | None = None,
    episodes_per_iteration: int | None = None,
    progress: bool = True,
    command: str | None = None,
    save_dataset: bool = False,
    workers: int = 1,
) -> Path:
    """Train a student by DAgger from the reference policy; returns the selected
    ``model.zip``. ``iterations`` / ``episodes_per_iteration`` override the file's.
    ``init_model`` is not supported (a DAgger run starts from a fresh network).
    ``save_dataset`` writes the aggregated data, ``dataset.npz``, after every iteration.
    ``workers`` > 1 flies the episodes in that many processes
    (:mod:`baselines.imitation_flights`); the student and its record are the same."""
    if init_model is not None:
        raise ValueError("imitate starts from a fresh student; init_model is not supported "
                         "(put the imitate part first in a recipe)")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    import torch
    from tqdm import tqdm

    config = load_imitation_config(config_path)
    n_iterations = iterations or config.iterations
    per_iteration = episodes_per_iteration or config.episodes_per_iteration
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    wall_start = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    student = Student(config, seed)
    episodes = Episodes(config)
    data: dict[str, list[np.ndarray]] = defaultdict(list)
    labels: list[np.ndarray] = []
    pad_distances: list[np.ndarray] = []
    sample_iterations: list[np.ndarray] = []  # the iteration that collected each sample
    active_since: dict[str, int] = {}
    scenario_of = {c.name: c.scenario for c in config.components}
    level, level_iterations = 0, 0
    failure: dict[str, float] = {}
    history: list[dict[str, Any]] = []
    best: tuple[float, float] | None = None
    snapshots: dict[int, dict[str, Any]] = {}  # the final stage's candidates, by iteration
    final_selection: dict[str, Any] | None = None
    episode_index = 0
    total_steps = 0
    bar = tqdm(total=n_iterations * per_iteration, desc="DAgger episodes", disable=not progress,
               dynamic_ncols=True)
    pool = (FlightPool(config_path, seed, workers, out / ".student_weights.pt")
            if workers > 1 else None)
    if pool is not None:
        pool.publish(student)  # the initial network; again after every fit

    def fly_all(flights: list[Flight]):
        """The episodes' results in order (in this process, or the pool's)."""
        if pool is None:
            return (episodes.fly(f.scenario, f.overrides, f.seed, student,
                                 by_teacher=f.by_teacher, label=f.label) for f in flights)
        return pool.fly(flights)

    try:
        for iteration in range(n_iterations):
            active = [c for c in config.components if c.level <= level]
            for c in active:
                active_since.setdefault(c.name, iteration)
            outcomes: dict[str, Counter] = defaultdict(Counter)
            student_outcomes: dict[str, Counter] = defaultdict(Counter)
            new_rows: dict[str, list[np.ndarray]] = defaultdict(list)
            plan = []
            for component in _allocate(active, failure, per_iteration, rng):
                age = iteration - active_since[component.name]
                share = config.teacher_share[min(age, len(config.teacher_share) - 1)]
                by_teacher = bool(rng.random() < share)
                plan.append((component, Flight(
                    component.scenario, component.overrides,
                    IMITATION_SEED_BASE + 100_000 * seed + episode_index, by_teacher, True)))
                episode_index += 1
            results = fly_all([flight for _, flight in plan])
            for (component, flight), result in zip(plan, results, strict=True):
                outcome, _, rows, episode_labels, episode_distances = result
                total_steps += len(episode_labels)
                for key, value in rows.items():
                    new_rows[key].append(value)
                labels.append(episode_labels)
                pad_distances.append(episode_distances)
                sample_iterations.append(np.full(len(episode_labels), iteration, np.int32))
                outcomes[component.name][outcome] += 1
                if not flight.by_teacher:
                    student_outcomes[component.name][outcome] += 1
                bar.update(1)
            batch = {k: np.concatenate(v) for k, v in new_rows.items()}
            student.update_statistics(batch)
            for key, value in batch.items():
                data[key].append(value)
            fit_start = time.perf_counter()
            loss = student.fit({k: np.concatenate(v) for k, v in data.items()},
                               np.concatenate(labels), rng, np.concatenate(pad_distances))
            fit_s = time.perf_counter() - fit_start
            if pool is not None:
                pool.publish(student)
            # Measured success of the student's own episodes drives the curriculum.
            safe_by_name = {name: sum(v for k, v in counts.items()
                                      if _safe(scenario_of[name], k))
                            for name, counts in student_outcomes.items()}
            for name, counts in student_outcomes.items():
                failure[name] = 1.0 - safe_by_name[name] / sum(counts.values())
            flown = sum(sum(c.values()) for c in student_outcomes.values())
            safe = sum(safe_by_name.values())
            student_success = safe / flown if flown else None
            level_iterations += 1
            advanced = False
            if level + 1 < config.levels and (
                    (student_success is not None
                     and student_success >= config.advance_at_success)
                    or level_iterations >= config.max_iterations_per_level):
                level, level_iterations, advanced = level + 1, 0, True
            selection = _select(fly_all, config, seed)
            score = _score(selection)
            is_best = best is None or score > best
            if is_best:
                best = score
                student.save(out)
            if config.final_candidates:
                snapshots[iteration] = student.snapshot()
                # Only the k best so far can be candidates; drop the rest (memory).
                ranked = _ranked([*history, {"iteration": iteration, "selection": selection}])
                for dropped in set(snapshots) - set(ranked[:config.final_candidates]):
                    del snapshots[dropped]
            record = {
                "iteration": iteration, "level": level - advanced, "advanced": advanced,
                "samples": int(sum(len(x) for x in labels)), "episodes": per_iteration,
                "student_success": student_success, "loss": loss, "fit_time_s": fit_s,
                "outcomes": {k: dict(v) for k, v in outcomes.items()},
                "student_outcomes": {k: dict(v) for k, v in student_outcomes.items()},
                "selection": selection, "selected": is_best,
                "wall_time_s": time.perf_counter() - wall_start,
            }
            history.append(record)
            if save_dataset:
                _save_dataset(out / "dataset.npz", data, labels, pad_distances,
                              sample_iterations)
            _write_record(out, config, command, seed, history, total_steps, wall_start,
                          n_iterations, per_iteration, final_selection)
            bar.set_postfix(level=level, loss=f"{loss:.3f}",
                            student="-" if student_success is None else f"{student_success:.0%}",
                            select=f"{selection['mean_success']:.0%}")
        student.save(out / "final")
        if config.final_candidates and history:  # none with iterations < 1 (API callers)
            final_selection = _final_selection(fly_all, config, seed, history, snapshots,
                                               student, pool, out / "candidates")
            student.restore(snapshots[final_selection["selected_iteration"]])
            student.save(out)
            _write_record(out, config, command, seed, history, total_steps, wall_start,
                          n_iterations, per_iteration, final_selection)
    finally:
        bar.close()
        if pool is not None:
            pool.close()
        episodes.close()
        student.close()
        torch.set_num_threads(threads)
    _plot(history, out / "imitation_curve.png")
    return out / "model.zip"


def _save_dataset(path: Path, data: dict[str, list[np.ndarray]], labels: list[np.ndarray],
                  pad_distances: list[np.ndarray], iterations: list[np.ndarray]) -> None:
    arrays = {f"obs.{key}": np.concatenate(value) for key, value in data.items()}
    arrays["labels"] = np.concatenate(labels).astype(np.float32)
    arrays["iteration"] = np.concatenate(iterations)
    distances = np.concatenate(pad_distances)
    if len(distances) == len(arrays["labels"]):  # recorded only when the loss is weighted
        arrays["pad_distance_m"] = distances
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)  # a reader never sees a half-written file


def load_dataset(path: str | Path) -> tuple[dict[str, np.ndarray], np.ndarray, dict[str, Any]]:
    """``dataset.npz`` of ``imitate(..., save_dataset=True)``: the learner observations
    (key -> ``(n, size)``), the teacher's labels ``(n, 4)`` in the student's heading frame
    (m/s, rad/s), and ``{"iteration": (n,), "pad_distance_m": (n,) if recorded}``."""
    with np.load(Path(path)) as archive:
        observations = {k.removeprefix("obs."): archive[k] for k in archive.files
                        if k.startswith("obs.")}
        extra = {k: archive[k] for k in ("iteration", "pad_distance_m") if k in archive.files}
        return observations, archive["labels"], extra


def _score(selection: dict[str, Any]) -> tuple[float, float]:
    """Higher is better: mean success over the scenarios, then a smaller median error."""
    return selection["mean_success"], -selection["median_touchdown_error_m"]


def _ranked(history: list[dict[str, Any]]) -> list[int]:
    """Iterations from best to worst by :func:`_score` (the earlier one first on a tie,
    as the per-iteration selection keeps the first best)."""
    order = sorted(history, key=lambda h: (_score(h["selection"]), -h["iteration"]),
                   reverse=True)
    return [h["iteration"] for h in order]


#: The final stage's seeds start this far into a seed's selection block, past the first
#: stage's (100 per scenario, at most 50 scenarios).
FINAL_SEED_OFFSET = 5_000


def _select(fly_all, config: ImitationConfig, seed: int, final: bool = False
            ) -> dict[str, Any]:
    """The student alone on every selection scenario, on selection seeds (``fly_all``
    flies a list of :class:`Flight` s and yields their results in order); ``final``: the
    final stage's episodes (``final_episodes_of`` each scenario), on seeds the
    per-iteration selection never flies."""
    episodes = {scenario: (config.final_episodes_of(scenario) if final
                           else config.selection_episodes)
                for scenario in config.selection_scenarios}
    base = SELECTION_SEED_BASE + 10_000 * seed + (FINAL_SEED_OFFSET if final else 0)
    flights = [Flight(scenario, {}, base + 100 * index + k, by_teacher=False, label=False)
               for index, scenario in enumerate(config.selection_scenarios)
               for k in range(episodes[scenario])]
    results = iter(fly_all(flights))
    per_scenario, errors = {}, []
    for scenario in config.selection_scenarios:
        outcomes = Counter()
        for _ in range(episodes[scenario]):
            outcome, error, _, _, _ = next(results)
            outcomes[outcome] += 1
            if error is not None:
                errors.append(error)
        per_scenario[scenario] = {
            "success": (sum(v for k, v in outcomes.items() if _safe(scenario, k))
                        / episodes[scenario]),
            "outcomes": dict(outcomes)}
    return {"mean_success": float(np.mean([v["success"] for v in per_scenario.values()])),
            "median_touchdown_error_m": float(np.median(errors)) if errors else float("inf"),
            "scenarios": per_scenario}


def _final_selection(fly_all, config: ImitationConfig, seed: int,
                     history: list[dict[str, Any]], snapshots: dict[int, dict[str, Any]],
                     student: Student, pool: FlightPool | None,
                     candidates_dir: Path) -> dict[str, Any]:
    """Fly the best ``final_candidates`` iterations again on the final stage's seeds;
    ``{"candidates": [{"iteration", "selection"}, ...], "selected_iteration"}``, the
    candidates in their first-stage order (the first of equals wins). Each candidate is
    saved to ``candidates_dir/iteration_NN/``, so that it can be evaluated later."""
    candidates = _ranked(history)[:config.final_candidates]
    flown = []
    for iteration in candidates:
        student.restore(snapshots[iteration])
        student.save(candidates_dir / f"iteration_{iteration:02d}")
        if pool is not None:
            pool.publish(student)
        flown.append({"iteration": iteration, "selection": _select(fly_all, config, seed,
                                                                   final=True)})
    best = max(flown, key=lambda c: _score(c["selection"]))  # max keeps the first of equals
    return {"candidates": flown,
            "episodes_per_scenario": {scenario: config.final_episodes_of(scenario)
                                      for scenario in config.selection_scenarios},
            "selected_iteration": best["iteration"]}


def _write_record(out: Path, config: ImitationConfig, command: str | None, seed: int,
                  history: list[dict[str, Any]], total_steps: int, wall_start: float,
                  iterations: int, per_iteration: int,
                  final_selection: dict[str, Any] | None = None) -> None:
    import stable_baselines3
    import torch

    wall = time.perf_counter() - wall_start
    record = {
        "command": command or f"imitate({config.path!r})", "config_path": config.path,
        # The file's bytes, so that a record names its recipe even if the file moves.
        "config_sha256": hashlib.sha256(Path(config.path).read_bytes()).hexdigest(),
        "obs_mode": config.obs_mode, "seed": seed, "iterations": iterations,
        "episodes_per_iteration": per_iteration, "labelled_env_steps": total_steps,
        "wall_time_s": wall,
        # The per-iteration selection's pick ("selected" in the history), unless the final
        # stage re-flew the best few and kept another.
        "selected_iteration": (final_selection["selected_iteration"] if final_selection
                               else next((h["iteration"] for h in reversed(history)
                                          if h["selected"]), None)),
        "final_selection": final_selection,
        "history": history,
        "versions": {"python": platform.python_version(),
                     "stable_baselines3": stable_baselines3.__version__,
                     "torch": torch.__version__, "gymnasium": gym.__version__,
                     "numpy": np.__version__},
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform()},
    }
    (out / "imitate.json").write_text(json.dumps(record, indent=2, default=str) + "\n")


def _plot(history: list[dict[str, Any]], png_path: Path) -> Path:
    """Selection success per scenario and iteration (heat map) and the student's mean."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    scenarios = list(history[0]["selection"]["scenarios"]) if history else []
    grid = np.array([[h["selection"]["scenarios"][s]["success"] for h in history]
                     for s in scenarios]) if history else np.zeros((0, 0))
    figure = Figure(figsize=(9, 7), constrained_layout=True)
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, height_ratios=[3, 1.4])
    if grid.size:
        image = top.imshow(100 * grid, aspect="auto", cmap="RdYlGn", vmin=0, vmax=100)
        top.set_yticks(range(len(scenarios)), scenarios, fontsize=8)
        top.set_xticks(range(len(history)))
        figure.colorbar(image, ax=top, label="selection success (%)")
        iterations = [h["iteration"] for h in history]
        bottom.plot(iterations, [100 * h["selection"]["mean_success"] for h in history], "o-",
                    label="selection: mean over scenarios")
        bottom.plot(iterations, [np.nan if h["student_success"] is None
                                 else 100 * h["student_success"] for h in history], "s--",
                    label="training: student-flown episodes")
        for h in history:
            if h["advanced"]:
                bottom.axvline(h["iteration"], color="grey", linestyle=":", linewidth=0.8)
        bottom.set_ylim(-2, 102)
        bottom.legend(fontsize="small")
    top.set_title("DAgger from the reference policy: student success on the selection "
                  "scenarios")
    bottom.set_xlabel("iteration (dotted: curriculum level advanced)")
    bottom.set_ylabel("success (%)")
    bottom.grid(alpha=0.3)
    figure.savefig(png_path, dpi=100)
    return png_path


def add_imitate_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-land imitate`` (and ``python -m baselines.imitate``)."""
    from baselines.arguments import positive_int

    parser.add_argument("--config", required=True,
                        help="imitation YAML, e.g. configs/ppo/ppo_sensors/imitate.yaml")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--iterations", type=positive_int, default=None,
                        help="DAgger iterations (default: the file's)")
    parser.add_argument("--episodes", type=positive_int, default=None,
                        help="episodes per iteration (default: the file's)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--save-dataset", action="store_true",
                        help="also write OUT/dataset.npz, every labelled sample (hundreds "
                        "of MB for a full recipe), to fit other students offline")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="processes that fly the episodes (default: 1, this one); the "
                        "student is the same for any number")
    return parser


def run_imitate(args: argparse.Namespace, command: str | None = None) -> int:
    """Imitate, then print where the student went; 2 on a bad config."""
    try:
        path = imitate(args.config, args.out, seed=args.seed, iterations=args.iterations,
                       episodes_per_iteration=args.episodes, progress=not args.no_progress,
                       command=command, save_dataset=args.save_dataset,
                       workers=args.workers)
    except (ValueError, ImportError) as error:
        print(f"imitate: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {path.parent}/ (model.zip, vecnormalize.pkl, imitate.json)\n"
          f"evaluate: uav-land evaluate --policy ppo:{path.parent}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = add_imitate_arguments(argparse.ArgumentParser(
        prog="python -m baselines.imitate",
        description="DAgger from the reference policy into a learned student."))
    args = parser.parse_args(argv)
    command = "python -m baselines.imitate " + " ".join(sys.argv[1:] if argv is None else argv)
    return run_imitate(args, command)


if __name__ == "__main__":
    raise SystemExit(main())
