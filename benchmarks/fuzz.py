"""Fuzz: random valid configurations, every observation mode, extreme actions.

Each episode draws, from a generator seeded with ``(seed, episode)``, a scenario and 1 to
6 overrides on random keys of the configuration reference (numbers scaled from their
default by a log-uniform factor in [1/4, 4], sometimes negated or zeroed, some as numpy
scalars; booleans flipped; tuples perturbed element by element; strings drawn from the
choices their documentation lists). ``load_config`` refusing a draw with a ValueError or
TypeError is a valid rejection (counted per key named in the error; up to 20 draws an
episode). The accepted configuration is flown with a random observation mode (``rgb`` 5 %)
and tag source (``render`` 5 %) under a mix of actions: uniform within the bounds,
bang-bang at the bounds, 10x beyond them, and zeros. Every step checks that each
observation key is finite and inside ``observation_space``, the reward is finite, the
numbers in ``info`` are finite and ``terminated``/``truncated`` are bools; now and then
``privileged_observation()`` is checked too.

A failure (any other exception, or a failed check) writes a reproducer JSON that
``--replay`` runs again, exactly.

Run:  python benchmarks/fuzz.py [--episodes 1000] [--seed 0] [--max-steps 200]
      python benchmarks/fuzz.py --replay results/benchmarks/fuzz_failures/fuzz_0_17.json
Writes results/benchmarks/fuzz.{json,md} and one reproducer per failure in
results/benchmarks/fuzz_failures/.
"""

from __future__ import annotations

import argparse
import json
import math
import numbers
import os
import re
import sys
import time
import traceback
import warnings
from collections import Counter
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import uav_land_env  # noqa: E402,F401  (registers the id)
from baselines.config_reference import ConfigKey, config_keys  # noqa: E402
from benchmarks._common import (  # noqa: E402
    RESULTS_DIR,
    machine_facts,
    markdown_table,
    write_results,
)
from uav_land_env.config import available_scenarios, load_config  # noqa: E402
from uav_land_env.observations import ObservationPacker  # noqa: E402

OBS_MODES = ("state", "sensors", "rgb")
OBS_MODE_SHARES = (0.475, 0.475, 0.05)
TAG_SOURCES = ("geometric", "render")
TAG_SOURCE_SHARES = (0.95, 0.05)
#: Action kinds and their shares; a kind holds for a segment of 1 to 20 steps.
ACTION_KINDS = ("uniform", "bang_bang", "beyond_10x", "zeros")
ACTION_SHARES = (0.4, 0.3, 0.15, 0.15)
BEYOND_FACTOR = 10.0
PRIVILEGED_SHARE = 0.1  # steps that also check privileged_observation()
MAX_DRAWS = 20  # override draws per episode before falling back to none
NUMPY_SCALARS = {"float32": np.float32, "float64": np.float64, "int64": np.int64,
                 "int32": np.int32}


@dataclass
class EpisodeSpec:
    """Everything one fuzz episode depends on; ``numpy_types`` names the overrides given
    as numpy scalars (``{"rover.speed_mps": "float32"}``), which JSON cannot carry."""

    scenario: str
    overrides: dict[str, Any]
    obs_mode: str
    tag_source: str
    reset_seed: int
    action_seed: int
    max_steps: int
    numpy_types: dict[str, str] = field(default_factory=dict)

    def typed_overrides(self) -> dict[str, Any]:
        """The overrides as the harness passes them, numpy scalars restored."""
        return {key: NUMPY_SCALARS[self.numpy_types[key]](value)
                if key in self.numpy_types else value
                for key, value in self.overrides.items()}


@dataclass
class EpisodeResult:
    """What one episode did: steps flown, load-time rejections per key, the outcome
    (``info["outcome"]``, ``"truncated"`` or ``None`` on a failure), warnings seen, and
    the failure (``{"stage", "step", "error"}``) with its reproducer path, if any."""

    spec: EpisodeSpec
    steps: int = 0
    rejections: Counter = field(default_factory=Counter)
    exhausted: bool = False  # MAX_DRAWS draws all rejected: flown without overrides
    outcome: str | None = None
    warnings: Counter = field(default_factory=Counter)
    failure: dict[str, Any] | None = None
    reproducer: str | None = None


# ----------------------------------------------------------------------------- drawing
def _choices(item: ConfigKey) -> list[str]:
    """The valid values of a string key, if its documentation lists them (``"a"`` or
    ``"b"``; one of ``a``, ``b``) and the default is among them; else ``[]``."""
    quoted = re.findall(r'``"([a-z0-9_]+)"``', item.meaning)
    words = quoted or re.findall(r"``([a-z0-9_]+)``", item.meaning)
    return sorted(set(words)) if len(set(words)) > 1 and item.default in words else []


@cache
def fuzz_keys() -> tuple[ConfigKey, ...]:
    """The configuration keys the fuzzer draws: every leaf key but strings whose valid
    values the reference does not list."""
    return tuple(k for k in config_keys()
                 if k.type.removesuffix(" | None") != "str" or _choices(k))


@cache
def _all_key_names() -> tuple[str, ...]:
    return tuple(k.key for k in config_keys())


def _split_args(inner: str) -> list[str]:
    """Top-level comma-separated parts of a type's brackets: ``float, tuple[a, b]``."""
    parts, depth, start = [], 0, 0
    for i, char in enumerate(inner):
        depth += {"[": 1, "]": -1}.get(char, 0)
        if char == "," and depth == 0:
            parts.append(inner[start:i].strip())
            start = i + 1
    return [*parts, inner[start:].strip()]


def _number(rng: np.random.Generator, value: float, integer: bool) -> float | int:
    """``value`` scaled by a log-uniform factor in [1/4, 4], or negated (10 %), or 0
    (10 %); a zero default becomes a magnitude in [0.01, 10], negative one time in five."""
    draw = rng.random()
    if value == 0:
        out = 10 ** rng.uniform(-2, 1) * (-1 if rng.random() < 0.2 else 1)
    elif draw < 0.1:
        out = -value
    elif draw < 0.2:
        out = 0
    else:
        out = value * 4 ** rng.uniform(-1, 1)
    return int(round(out)) if integer else float(out)


def _fresh(rng: np.random.Generator, type_: str) -> Any:
    """A value of ``type_`` for a key whose default is None (or a new tuple element)."""
    if type_ == "float":
        return float(10 ** rng.uniform(-2, 1))
    if type_ == "int":
        return int(rng.integers(0, 10))
    if type_ == "bool":
        return bool(rng.random() < 0.5)
    if type_ == "FaultWindow":
        return {"start_s": float(rng.uniform(0, 8)), "duration_s": float(rng.uniform(0.1, 4))}
    if type_.startswith("tuple["):
        args = _split_args(type_[6:-1])
        if args[-1] == "...":
            return [_fresh(rng, args[0]) for _ in range(rng.integers(1, 4))]
        return [_fresh(rng, arg) for arg in args]
    raise ValueError(f"no fresh value for type {type_!r}")


def _perturb(rng: np.random.Generator, type_: str, value: Any, choices: list[str]) -> Any:
    """``value`` (of annotation ``type_``, JSON-like) perturbed; plain Python data."""
    if value is None:
        return _fresh(rng, type_)
    if type_ == "bool":
        return not value
    if type_ in ("float", "int"):
        return _number(rng, value, type_ == "int")
    if type_ == "str":
        return str(rng.choice(choices))
    if type_ == "FaultWindow":
        return {k: _number(rng, v, False) for k, v in value.items()}
    if type_.startswith("tuple["):
        args = _split_args(type_[6:-1])
        if args[-1] == "...":
            if not value:
                return _fresh(rng, type_)
            args = [args[0]] * len(value)
        return [_perturb(rng, arg, v, []) for arg, v in zip(args, value, strict=True)]
    raise ValueError(f"cannot perturb type {type_!r}")


def draw_overrides(rng: np.random.Generator,
                   keys: tuple[ConfigKey, ...]) -> tuple[dict[str, Any], dict[str, str]]:
    """1 to 6 overrides on distinct random ``keys``, and which of them are numpy scalars
    (a quarter of the scalar numbers: np.float32/float64, np.int64/int32)."""
    overrides, numpy_types = {}, {}
    for index in rng.choice(len(keys), size=int(rng.integers(1, 7)), replace=False):
        item = keys[int(index)]
        type_ = item.type.removesuffix(" | None")
        value = _perturb(rng, type_, item.default, _choices(item))
        overrides[item.key] = value
        if type_ in ("float", "int") and rng.random() < 0.25:
            numpy_types[item.key] = str(rng.choice(
                ["float32", "float64"] if type_ == "float" else ["int64", "int32"]))
            # What JSON will hold: the numpy scalar's exact value.
            overrides[item.key] = NUMPY_SCALARS[numpy_types[item.key]](value).item()
    return overrides, numpy_types


def _named_key(message: str, names: tuple[str, ...]) -> str:
    """The longest configuration key that ``message`` names (the rejected field); for a
    section's own check (``bundle: tag 23 ... leaves the pad``) the section, ``bundle.*``."""
    found = [name for name in names if name in message]
    if found:
        return max(found, key=len)
    section = message.split(":", 1)[0].strip()
    return f"{section}.*" if any(n.startswith(f"{section}.") for n in names) else "(unnamed)"


def draw_episode(seed: int, episode: int, max_steps: int,
                 obs_modes: tuple[str, ...] | None = None) -> tuple[EpisodeSpec, Counter, bool]:
    """Episode ``episode``'s spec, drawn from a generator seeded with ``(seed, episode)``;
    with the load-time rejections per key and whether every draw was rejected.

    ``obs_modes`` restricts the observation mode to a uniform choice among those (the
    default draws ``state``/``sensors``/``rgb`` at 47.5/47.5/5 %). A draw that makes
    ``load_config`` raise anything but ValueError/TypeError is kept: flying it fails.
    """
    rng = np.random.default_rng([seed, episode])
    scenarios = available_scenarios()
    keys = fuzz_keys()
    names = _all_key_names()
    scenario = str(rng.choice(scenarios))
    rejections: Counter = Counter()
    overrides, numpy_types, exhausted = {}, {}, True
    for _ in range(MAX_DRAWS):
        candidate, types_ = draw_overrides(rng, keys)
        spec = EpisodeSpec(scenario, candidate, "", "", 0, 0, max_steps, types_)
        try:
            load_config(scenario, spec.typed_overrides())
        except (ValueError, TypeError) as error:
            rejections[_named_key(str(error), names)] += 1
            continue
        except Exception:  # noqa: BLE001 - a failure; run_episode meets it again
            pass
        overrides, numpy_types, exhausted = candidate, types_, False
        break
    if obs_modes is None:
        obs_mode = str(rng.choice(OBS_MODES, p=OBS_MODE_SHARES))
    else:
        obs_mode = str(rng.choice(obs_modes))
    tag_source = str(rng.choice(TAG_SOURCES, p=TAG_SOURCE_SHARES))
    reset_seed, action_seed = (int(s) for s in rng.integers(0, 2**31, size=2))
    spec = EpisodeSpec(scenario, overrides, obs_mode, tag_source, reset_seed, action_seed,
                       max_steps, numpy_types)
    return spec, rejections, exhausted


# ----------------------------------------------------------------------------- checks
def _bad_numbers(value: Any, path: str) -> list[str]:
    """Paths of the non-finite numbers in ``value`` (numbers, arrays, nested containers)."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        return []
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _bad_numbers(v, f"{path}[{k!r}]")]
    if isinstance(value, (list, tuple)):
        return [p for i, v in enumerate(value) for p in _bad_numbers(v, f"{path}[{i}]")]
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.isfinite(value).all():
            return [path]
        return []
    if isinstance(value, numbers.Number) and not np.isfinite(value):
        return [path]
    return []


def check_observation(space: gym.spaces.Dict, obs: Any, name: str = "obs") -> str | None:
    """Why ``obs`` is no finite member of ``space``, or None."""
    if not isinstance(obs, dict) or set(obs) != set(space.spaces):
        keys = sorted(obs) if isinstance(obs, dict) else type(obs).__name__
        return f"{name} keys {keys} are not the space's {sorted(space.spaces)}"
    for key, box in space.spaces.items():
        value = obs[key]
        if _bad_numbers(value, key):
            return f"{name}[{key!r}] is not finite: {np.asarray(value).tolist()}"
        if not box.contains(value):
            array = np.asarray(value)
            return (f"{name}[{key!r}] is outside its space {box}: dtype {array.dtype}, shape "
                    f"{array.shape}, range [{array.min()}, {array.max()}]")
    if not space.contains(obs):
        return f"{name} is not in the observation space"
    return None


def check_step(space: gym.spaces.Dict, obs: Any, reward: Any, terminated: Any,
               truncated: Any, info: dict[str, Any]) -> str | None:
    """Why one ``step()`` result breaks the env's contract, or None."""
    problem = check_observation(space, obs)
    if problem:
        return problem
    if not isinstance(reward, numbers.Real) or not math.isfinite(reward):
        return f"reward {reward!r} is not a finite number"
    for name, flag in (("terminated", terminated), ("truncated", truncated)):
        if not isinstance(flag, (bool, np.bool_)):
            return f"{name} {flag!r} is a {type(flag).__name__}, not a bool"
    bad = _bad_numbers(info, "info")
    return f"non-finite numbers in {', '.join(bad)}" if bad else None


class CheckFailed(Exception):
    """A contract check failed (not an exception of the env)."""


def _error_text(error: BaseException) -> str:
    """``Type: message [file:line in function]`` of the innermost frame raising it."""
    text = f"{type(error).__name__}: {' '.join(str(error).split())}"[:600]
    frames = traceback.extract_tb(error.__traceback__)
    if frames and not isinstance(error, CheckFailed):
        frame = frames[-1]
        try:
            where = Path(frame.filename).resolve().relative_to(ROOT)
        except ValueError:
            where = Path(frame.filename)
        text += f" [{where}:{frame.lineno} in {frame.name}]"
    return text


# ----------------------------------------------------------------------------- episodes
def _actions(rng: np.random.Generator, high: np.ndarray):
    """Endless extreme actions: segments of 1-20 steps of one kind of ACTION_KINDS."""
    while True:
        kind = ACTION_KINDS[int(rng.choice(len(ACTION_KINDS), p=ACTION_SHARES))]
        signs = rng.choice([-1.0, 1.0], size=4)
        for _ in range(int(rng.integers(1, 21))):
            if kind == "uniform":
                action = rng.uniform(-high, high)
            elif kind == "bang_bang":
                signs = np.where(rng.random(4) < 0.2, -signs, signs)
                action = signs * high
            elif kind == "beyond_10x":
                action = signs * BEYOND_FACTOR * high
            else:
                action = np.zeros(4)
            yield action.astype(np.float32)


def run_episode(spec: EpisodeSpec) -> EpisodeResult:
    """Fly ``spec`` once with every check; the result names the first failure, if any.

    Stages: ``load`` (``load_config``: any exception fails here, since the spec's
    overrides were accepted), ``make``, ``reset``, ``step`` (the env's exceptions and the
    checks, ``privileged_observation()`` included), ``close``.
    """
    result = EpisodeResult(spec)
    stage, env = "load", None
    state_space = ObservationPacker("state").space
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            overrides = spec.typed_overrides()
            load_config(spec.scenario, overrides)
            stage = "make"
            env = gym.make("MovingPadLanding-v0", scenario=spec.scenario, overrides=overrides,
                           obs_mode=spec.obs_mode, tag_source=spec.tag_source,
                           max_episode_steps=spec.max_steps)
            stage = "reset"
            obs, info = env.reset(seed=spec.reset_seed)
            problem = check_observation(env.observation_space, obs) or (
                "non-finite numbers in reset info" if _bad_numbers(info, "info") else None)
            if problem:
                raise CheckFailed(problem)
            stage = "step"
            rng = np.random.default_rng(spec.action_seed)
            actions = _actions(rng, env.action_space.high.astype(np.float64))
            for step in range(1, spec.max_steps + 1):
                obs, reward, terminated, truncated, info = env.step(next(actions))
                result.steps = step
                problem = check_step(env.observation_space, obs, reward, terminated,
                                     truncated, info)
                if problem is None and rng.random() < PRIVILEGED_SHARE:
                    problem = check_observation(
                        state_space, env.unwrapped.privileged_observation(), "privileged")
                if problem:
                    raise CheckFailed(problem)
                if terminated or truncated:
                    result.outcome = str(info.get("outcome", "truncated"))
                    break
            stage = "close"
            env, closing = None, env
            closing.close()
        except Exception as error:  # noqa: BLE001 - every exception is a finding
            result.failure = {"stage": stage, "step": result.steps if stage == "step" else None,
                              "error": _error_text(error)}
            result.outcome = None
        finally:
            if env is not None:
                try:
                    env.close()
                except Exception:  # noqa: BLE001 - the first failure is the one reported
                    pass
        for w in caught:
            result.warnings[f"{w.category.__name__}: {' '.join(str(w.message).split())}"
                            [:200]] += 1
    return result


def write_reproducer(result: EpisodeResult, folder: Path, name: str) -> Path:
    """Write ``result``'s failure as ``folder/<name>.json`` (spec, step, error and the
    command that replays it); return the path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    spec = asdict(result.spec)
    record = {**spec, **(result.failure or {}),
              "replay": f"python benchmarks/fuzz.py --replay {_shown(path)}"}
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def fuzz_episode(seed: int, episode: int, max_steps: int, reproducers: str | Path | None,
                 obs_modes: tuple[str, ...] | None = None) -> EpisodeResult:
    """Draw and fly episode ``episode`` of run ``seed`` (see :func:`draw_episode`); a
    failure writes ``fuzz_<seed>_<episode>.json`` into ``reproducers`` (if given)."""
    spec, rejections, exhausted = draw_episode(seed, episode, max_steps, obs_modes)
    result = run_episode(spec)
    result.rejections, result.exhausted = rejections, exhausted
    if result.failure is not None and reproducers is not None:
        path = write_reproducer(result, Path(reproducers), f"fuzz_{seed}_{episode}")
        result.reproducer = _shown(path)
    return result


def replay(path: str | Path) -> EpisodeResult:
    """Fly the episode of a reproducer JSON again, exactly."""
    record = json.loads(Path(path).read_text())
    names = [f.name for f in EpisodeSpec.__dataclass_fields__.values()]
    return run_episode(EpisodeSpec(**{k: record[k] for k in names if k in record}))


# ----------------------------------------------------------------------------- the run
def _report(args: argparse.Namespace, results: list[EpisodeResult], wall_s: float,
            reproducers: Path) -> tuple[dict[str, Any], str]:
    """The JSON payload and the Markdown table of a run."""
    command = (f"python benchmarks/fuzz.py --episodes {args.episodes} --seed {args.seed} "
               f"--max-steps {args.max_steps}")
    rejections: Counter = sum((r.rejections for r in results), Counter())
    warned: Counter = sum((r.warnings for r in results), Counter())
    failures = [{"episode": i, "scenario": r.spec.scenario, "obs_mode": r.spec.obs_mode,
                 "tag_source": r.spec.tag_source, "overrides": r.spec.overrides,
                 **(r.failure or {}), "reproducer": r.reproducer}
                for i, r in enumerate(results) if r.failure is not None]
    by_mode = {mode: {"episodes": sum(r.spec.obs_mode == mode for r in results),
                      "steps": sum(r.steps for r in results if r.spec.obs_mode == mode),
                      "failures": sum(r.failure is not None for r in results
                                      if r.spec.obs_mode == mode)}
               for mode in OBS_MODES}
    steps = sum(r.steps for r in results)
    payload = {
        "benchmark": "fuzz",
        "command": command,
        "settings": {"episodes": args.episodes, "seed": args.seed,
                     "max_steps": args.max_steps, "max_draws": MAX_DRAWS,
                     "obs_mode_shares": dict(zip(OBS_MODES, OBS_MODE_SHARES, strict=True)),
                     "tag_source_shares": dict(zip(TAG_SOURCES, TAG_SOURCE_SHARES,
                                                   strict=True)),
                     "action_shares": dict(zip(ACTION_KINDS, ACTION_SHARES, strict=True)),
                     "privileged_share": PRIVILEGED_SHARE,
                     "reproducers": _shown(reproducers)},
        "counts": {
            "episodes": len(results), "steps": steps,
            "configs_rejected_at_load": sum(rejections.values()),
            "episodes_all_draws_rejected": sum(r.exhausted for r in results),
            "failures": len(failures),
            "obs_modes": by_mode,
            "tag_sources": dict(Counter(r.spec.tag_source for r in results)),
            "scenarios": dict(sorted(Counter(r.spec.scenario for r in results).items())),
            "outcomes": dict(Counter(r.outcome or "failure" for r in results).most_common()),
        },
        "rejections_per_key": dict(rejections.most_common()),
        "warnings": dict(warned.most_common(20)),
        "wall_time_s": round(wall_s, 1),
        "machine": machine_facts(),
        "failures": failures,
    }
    rows = [["episodes", len(results)], ["steps", f"{steps:,}"],
            ["configs rejected at load (valid rejections)", sum(rejections.values())],
            ["failures", len(failures)],
            ["obs modes (episodes)", ", ".join(f"{m} {by_mode[m]['episodes']}"
                                               for m in OBS_MODES)],
            ["tag_source render (episodes)", payload["counts"]["tag_sources"].get("render", 0)],
            ["wall time", f"{wall_s:.0f} s"]]
    table = ("# fuzz\n\n" + markdown_table(["", "count"], rows)
             + f"\n`{command}`: random valid configurations (1-6 perturbed keys), extreme "
             "actions, every step checked (finite, inside the observation space).\n")
    if failures:
        table += "\n" + markdown_table(
            ["episode", "stage", "step", "error", "reproducer"],
            [[f["episode"], f["stage"], f["step"], f["error"][:160].replace("|", "\\|"),
              f"`{f['reproducer']}`"] for f in failures])
    return payload, table


def main(argv: list[str] | None = None) -> int:
    """The command line; 1 if any episode failed (or a replay fails again)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="seeds every draw of the run")
    parser.add_argument("--max-steps", type=int, default=200, help="steps per episode")
    parser.add_argument("--out", default=None,
                        help="output folder (default: results/benchmarks/)")
    parser.add_argument("--reproducers", default=None,
                        help="folder of the failures' reproducers (default: <out>/fuzz_failures/)")
    parser.add_argument("--replay", metavar="FILE", help="fly one reproducer again and say "
                        "whether it fails again")
    args = parser.parse_args(argv)
    if args.replay:
        result = replay(args.replay)
        if result.failure is None:
            print(f"{args.replay}: passes now ({result.steps} steps, {result.outcome})")
            return 0
        print(f"{args.replay}: fails again at stage {result.failure['stage']}, step "
              f"{result.failure['step']}: {result.failure['error']}")
        return 1
    if args.episodes < 1 or args.max_steps < 1:
        parser.error("--episodes and --max-steps must be positive")
    from tqdm import tqdm

    out = RESULTS_DIR if args.out is None else Path(args.out)
    reproducers = out / "fuzz_failures" if args.reproducers is None else Path(args.reproducers)
    start = time.perf_counter()
    results: list[EpisodeResult] = []
    bar = tqdm(range(args.episodes), desc="fuzz episodes")
    for episode in bar:
        results.append(fuzz_episode(args.seed, episode, args.max_steps, reproducers))
        if results[-1].failure is not None:
            bar.set_postfix(failures=sum(r.failure is not None for r in results))
    payload, table = _report(args, results, time.perf_counter() - start, reproducers)
    json_path, md_path = write_results("fuzz", payload, table, out)
    print(table)
    print(f"wrote {json_path} and {md_path}")
    return 1 if payload["failures"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
