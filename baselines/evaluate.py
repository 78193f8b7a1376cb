"""The evaluation protocol: the same seeded episodes for every policy.

A policy is anything with stable-baselines3's ``predict(obs, state, episode_start,
deterministic)``: the reference policy, an SB3 model, or :class:`RandomPolicy`. Each
episode ``i`` of a scenario is reset with seed ``first_seed + i`` (``first_seed`` = 0 by
default: episode seeds are 0, 1, 2, ...), so two policies evaluated with the same
arguments meet exactly the same rover trajectories, start jitters and sensor noise.

Per episode (:class:`EpisodeRecord`): seed, outcome, touchdown error, impact speed, time
to land, fraction of steps with the tag in view, policy compute per step. Per scenario
(:func:`summarize`): success rate with its Wilson 95 % interval, touchdown-error median
and p95, outcome counts, and the safe-end rate (``landed`` or ``aborted``: an abort that
returned home and landed there is not a success, but it is not a failure either; the
fault scenarios are judged by it). :func:`write_evaluation` stores JSON, CSV and a Markdown table.

Example::

    from baselines.evaluate import evaluate, summarize
    records = evaluate("reference", "seed_straight", episodes=5)
    print(summarize(records)["success_rate"])
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import uav_land_env  # noqa: F401  (registers the env id)
from baselines.arguments import check_file_stem

POLICY_CHOICES = ("reference | reference:constant_velocity | reference:fast_descent | random | "
                  "ppo:PATH | rllib:PATH")
SAFE_OUTCOMES = ("landed", "aborted")
#: Scenarios whose right end is an abort (the battery cannot last the mission): tables show
#: their safe-end rate (landed or aborted), marked ``safe``, where others show landings.
ABORT_SCENARIOS = frozenset({"low_battery"})


def headline_rate(summary: dict[str, Any]) -> tuple[str, float, list[float]]:
    """``(prefix, rate, [low, high])`` a table shows for a summary: the safe-end rate with
    the prefix ``"safe "`` on an abort scenario, the success rate with no prefix otherwise.
    Summaries written before the safe-end rate existed fall back to the success rate."""
    if summary.get("scenario") in ABORT_SCENARIOS and "safe_end_rate" in summary:
        return "safe ", summary["safe_end_rate"], summary["safe_end_rate_wilson95"]
    return "", summary["success_rate"], summary["success_rate_wilson95"]
Z_95 = 1.959963984540054


@dataclass(frozen=True)
class EpisodeRecord:
    """One evaluated episode."""

    policy: str
    scenario: str
    seed: int
    # landed, aborted (returned home and landed there), crashed, landed_off_pad,
    # out_of_bounds, battery_depleted, timeout
    outcome: str
    success: bool
    touchdown_error_m: float | None
    impact_speed_mps: float | None
    time_to_land_s: float | None
    episode_time_s: float
    steps: int
    tag_in_view_fraction: float
    compute_per_step_ms: float


class RandomPolicy:
    """Uniformly random actions from the action space, seeded (a lower bound)."""

    def __init__(self, action_space: gym.spaces.Box, seed: int = 0) -> None:
        self.action_space = action_space
        self.action_space.seed(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.action_space.sample(), None


#: The reference policy's command-line names and the ``ReferencePolicyConfig`` constructor
#: each one builds (None: the default configuration).
_REFERENCE_MODELS = {"reference": None, "reference:pad_motion": None,
                     "reference:constant_velocity": "constant_velocity_model",
                     "reference:fast_descent": "fast_descent_model"}


def reference_policy_config(spec: str) -> Any:
    """The :class:`~controllers.reference_policy.ReferencePolicyConfig` of a reference
    policy's command-line name (``reference``, ``reference:constant_velocity``, ...)."""
    from controllers.reference_policy import ReferencePolicyConfig

    if spec not in _REFERENCE_MODELS:
        raise ValueError(f"{spec!r} is not a reference policy; expected one of "
                         f"{', '.join(_REFERENCE_MODELS)}")
    model = _REFERENCE_MODELS[spec]
    return ReferencePolicyConfig() if model is None else getattr(ReferencePolicyConfig, model)()


def make_policy(spec: str, env: gym.Env, seed: int = 0) -> Any:
    """Build a policy from its command-line name: ``reference`` (the MPC pipeline with its
    pad-motion model; ``reference:pad_motion`` is the same policy), ``reference:constant_velocity``
    (the seed's constant-velocity pad model), ``reference:fast_descent`` (the same policy
    descending faster high up: a teacher for agents that land sooner), ``random``,
    ``ppo:PATH`` (an SB3 model) or ``rllib:PATH`` (a checkpoint of
    ``uav-land train --backend rllib``)."""
    if not isinstance(spec, str):
        raise TypeError(f"policy must be a string ({POLICY_CHOICES}), got {spec!r}")
    if spec in _REFERENCE_MODELS:
        from controllers import ReferencePolicy

        return ReferencePolicy.for_env(env, reference_policy_config(spec))
    if spec == "random":
        return RandomPolicy(env.action_space, seed)
    if spec.startswith("ppo:"):
        from baselines.policy_loading import load_ppo_policy

        # The model with its saved VecNormalize statistics and action rescaling.
        return load_ppo_policy(spec[4:], env)
    if spec.startswith("rllib:"):
        from baselines.rllib_policy import load_rllib_policy

        return load_rllib_policy(spec[6:], env)
    raise ValueError(f"unknown policy {spec!r}; expected {POLICY_CHOICES}")


def learned_observation_mode(spec: Any) -> str | None:
    """The env ``obs_mode`` a ``ppo:PATH`` or ``rllib:PATH`` policy needs (``state`` or
    ``sensors``); None for the other policies (they fly on ``sensors``)."""
    if isinstance(spec, str) and spec.startswith("ppo:"):
        from baselines.policy_loading import ppo_observation_mode

        return ppo_observation_mode(spec[4:])
    if isinstance(spec, str) and spec.startswith("rllib:"):
        from baselines.rllib_policy import rllib_observation_mode

        return rllib_observation_mode(spec[6:])
    return None


def episode_seeds(episodes: int, first_seed: int = 0) -> list[int]:
    """The protocol's seed list: ``first_seed, first_seed + 1, ...``."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if isinstance(first_seed, bool) or not isinstance(first_seed, int) or first_seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {first_seed!r}")
    return list(range(first_seed, first_seed + episodes))


def run_episode(
    env: gym.Env, policy: Any, seed: int, policy_name: str, scenario: str,
    on_step: Callable[[dict, np.ndarray, dict], None] | None = None,
) -> EpisodeRecord:
    """Run one seeded episode to its end; optionally call ``on_step(obs, action, info)``."""
    obs, info = env.reset(seed=seed)
    episode_start = True
    steps = in_view = 0
    compute_s = 0.0
    while True:
        start = time.perf_counter()
        action, _ = policy.predict(obs, state=None, episode_start=np.array([episode_start]),
                                   deterministic=True)
        compute_s += time.perf_counter() - start
        episode_start = False
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        in_view += bool(info.get("tag_visible", False))
        if on_step is not None:
            on_step(obs, action, info)
        if terminated or truncated:
            break
    outcome = info.get("outcome") or "timeout"
    success = outcome == "landed"
    return EpisodeRecord(
        policy=policy_name,
        scenario=scenario,
        seed=seed,
        outcome=outcome,
        success=success,
        touchdown_error_m=info.get("touchdown_error_m"),
        impact_speed_mps=info.get("impact_speed_mps"),
        time_to_land_s=info["time_s"] if success else None,
        episode_time_s=info["time_s"],
        steps=steps,
        tag_in_view_fraction=in_view / steps,
        compute_per_step_ms=1000.0 * compute_s / steps,
    )


def evaluate(
    policy: str,
    scenario: str,
    episodes: int = 5,
    first_seed: int = 0,
    tag_source: str = "geometric",
    progress: bool = True,
    policy_object: Any = None,
) -> list[EpisodeRecord]:
    """Evaluate ``policy`` on ``episodes`` seeded episodes of ``scenario``."""
    seeds = episode_seeds(episodes, first_seed)
    obs_mode = getattr(policy_object, "obs_mode", "sensors")
    if policy_object is None:
        obs_mode = learned_observation_mode(policy) or obs_mode  # a state agent gets truth
    env = gym.make("MovingPadLanding-v0", scenario=scenario, obs_mode=obs_mode,
                   tag_source=tag_source)
    try:
        agent = policy_object if policy_object is not None else make_policy(policy, env,
                                                                            first_seed)
        records = []
        for seed in tqdm(seeds, desc=f"{policy} on {scenario}", disable=not progress,
                         leave=False):
            records.append(run_episode(env, agent, seed, policy, scenario))
    finally:
        env.close()
    return records


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if trials <= 0:
        raise ValueError(f"trials must be positive, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be in [0, {trials}], got {successes}")
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def summarize(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """Success rate with its Wilson interval, error statistics, failure categories."""
    if not records:
        raise ValueError("no episodes to summarize")
    n = len(records)
    successes = sum(r.success for r in records)
    low, high = wilson_interval(successes, n)
    errors = np.array([r.touchdown_error_m for r in records if r.touchdown_error_m is not None])
    times = [r.time_to_land_s for r in records if r.time_to_land_s is not None]
    safe = sum(r.outcome in SAFE_OUTCOMES for r in records)
    return {
        "policy": records[0].policy,
        "scenario": records[0].scenario,
        "episodes": n,
        "successes": successes,
        "success_rate": successes / n,
        "success_rate_wilson95": [low, high],
        "aborts": sum(r.outcome == "aborted" for r in records),
        "safe_end_rate": safe / n,
        "safe_end_rate_wilson95": list(wilson_interval(safe, n)),
        "touchdown_error_median_m": float(np.median(errors)) if errors.size else None,
        "touchdown_error_p95_m": float(np.percentile(errors, 95)) if errors.size else None,
        "touchdown_error_max_m": float(errors.max()) if errors.size else None,
        "time_to_land_median_s": float(np.median(times)) if times else None,
        "tag_in_view_fraction_mean": float(np.mean([r.tag_in_view_fraction for r in records])),
        "compute_per_step_ms_mean": float(np.mean([r.compute_per_step_ms for r in records])),
        "outcomes": dict(Counter(r.outcome for r in records)),
    }


def _fmt(value: float | None, scale: float = 1.0, digits: int = 1) -> str:
    return "-" if value is None else f"{value * scale:.{digits}f}"


def summary_table(summaries: Sequence[dict[str, Any]]) -> str:
    """Markdown table, one row per (policy, scenario)."""
    lines = [
        "| policy | scenario | episodes | success % [Wilson 95 %] | error median / p95 (cm) "
        "| time to land (s) | tag in view | aborted | failures |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        prefix, rate, (low, high) = headline_rate(s)
        failures = ", ".join(f"{k} {v}" for k, v in sorted(s["outcomes"].items())
                             if k not in SAFE_OUTCOMES) or "-"
        lines.append(
            f"| {s['policy']} | {s['scenario']} | {s['episodes']} | "
            f"{prefix}{100 * rate:.0f} [{100 * low:.0f}, {100 * high:.0f}] | "
            f"{_fmt(s['touchdown_error_median_m'], 100)} / "
            f"{_fmt(s['touchdown_error_p95_m'], 100)} | {_fmt(s['time_to_land_median_s'])} | "
            f"{100 * s['tag_in_view_fraction_mean']:.0f} % | {s['outcomes'].get('aborted', 0)} "
            f"| {failures} |"
        )
    return "\n".join(lines) + "\n"


def write_evaluation(
    records: Sequence[EpisodeRecord], summaries: Sequence[dict[str, Any]], out_dir: Path,
    name: str = "evaluation", command: str | None = None,
) -> dict[str, Path]:
    """Write ``<name>.json`` (summaries + episodes), ``<name>.csv`` (episodes), ``<name>.md``
    into ``out_dir``; ``name`` is a file name stem (a path in it would write elsewhere)."""
    check_file_stem(name)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {ext: out_dir / f"{name}.{ext}" for ext in ("json", "csv", "md")}
    payload = {"command": command, "summaries": list(summaries),
               "episodes": [asdict(r) for r in records]}
    paths["json"].write_text(json.dumps(payload, indent=2) + "\n")
    with paths["csv"].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(asdict(records[0])))
        writer.writeheader()
        for record in records:
            writer.writerow(asdict(record))
    header = f"# {name}\n\n" + (f"`{command}`\n\n" if command else "")
    paths["md"].write_text(header + summary_table(summaries))
    return paths
