"""Agent recipes: the chain of trainings that makes a shipped agent (``uav-land reproduce``).

A recipe is a folder ``configs/ppo/<agent>/`` holding ``recipe.yaml`` and one
hyperparameter file per part (:mod:`baselines.ppo_config`; parts inherit each other with
``base:``)::

    description: A student of the reference policy, then PPO.
    model_dir: results/models/my_agent     # where the shipped model lives
    parts:                                 # run in this order
      - {name: imitate, kind: imitate, config: imitate.yaml}
      - {name: finetune, kind: train, config: finetune.yaml, n_envs: 2, output: best}

Every part has ``name`` (its output folder), ``kind`` and ``config`` (a file in the
recipe folder), and optionally ``output``: the model it hands on, ``final``
(``model.zip``, the default) or ``best`` (the evaluation callback's
``best/best_model.zip``). Each kind adds its own arguments:

- ``train`` (:func:`baselines.train.train`): ``timesteps`` (default: the file's
  ``n_timesteps``), ``n_envs``, ``vec_env``, ``seed``.
- ``distill`` (:func:`baselines.distill.distill`): ``teacher`` (required: a model path,
  relative to the working directory as on the command line), ``iterations``, ``episodes``
  (per iteration), ``epochs``, ``batch_size``, ``learning_rate``, ``seed``.
- ``imitate`` (:func:`baselines.imitate.imitate`, ``config`` an imitation file):
  ``iterations``, ``episodes`` (per iteration; both default to the file's), ``seed``.

``distill`` and ``imitate`` start a new student, so they can only be the first part.

:func:`run_recipe` runs the parts in order, each into ``<out>/<name>/``, and starts each
part after the first from the previous part's output (``--init-model``). The last part's
output is copied to ``<out>/model.zip`` with its ``vecnormalize.pkl`` and run record,
where ``--policy ppo:<out>`` finds it, and ``<out>/reproduce.json`` lists each part's
command, wall time and steps. ``timesteps_scale`` multiplies every part's budget (train
``timesteps``, distill and imitate ``episodes`` per iteration): a quick run of the chain.
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import shlex
import shutil
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from baselines.normalization import vecnormalize_path
from baselines.ppo_config import check_int, check_vec_env, load_hyperparameters
from uav_land_env.config import SCENARIO_DIR, read_yaml_mapping

RECIPE_DIR = SCENARIO_DIR.parent / "ppo"
RECIPE_FILE = "recipe.yaml"
RECIPE_KEYS = ("description", "model_dir", "parts")
PART_KINDS = ("train", "distill", "imitate")
OUTPUTS = ("final", "best")
COMMON_PART_KEYS = ("name", "kind", "config", "output")
KIND_KEYS = {
    "train": ("timesteps", "n_envs", "vec_env", "seed"),
    "distill": ("teacher", "iterations", "episodes", "epochs", "batch_size", "learning_rate",
                "seed"),
    "imitate": ("iterations", "episodes", "seed"),
}
#: Kinds that start a new student (no --init-model): only as the first part.
FRESH_KINDS = ("distill", "imitate")
#: The argument of each kind that ``timesteps_scale`` multiplies.
BUDGET_KEYS = {"train": "timesteps", "distill": "episodes", "imitate": "episodes"}
#: The record each kind writes into its output folder.
RECORD_FILES = {"train": "training.json", "distill": "distill.json", "imitate": "imitate.json"}
DEFAULT_OUT = Path("runs") / "reproduce"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")


@dataclass(frozen=True)
class RecipePart:
    """One part of a recipe: what to run (``kind``, ``config``) and which model it hands on."""

    name: str
    kind: str
    config: Path
    output: str = "final"
    arguments: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Recipe:
    """An agent's recipe, validated; ``path`` is its ``recipe.yaml``."""

    name: str
    path: Path
    description: str
    model_dir: str
    parts: tuple[RecipePart, ...]


@dataclass(frozen=True)
class PlannedPart:
    """A part with its paths in one run: where it writes, what it starts from, its call."""

    part: RecipePart
    out_dir: Path
    init_model: Path | None
    kwargs: dict[str, Any]
    command: str

    @property
    def output_model(self) -> Path:
        """The model this part hands on (to the next part, or as the recipe's result)."""
        if self.part.output == "best":
            return self.out_dir / "best" / "best_model.zip"
        return self.out_dir / "model.zip"


# ----------------------------------------------------------------------------- loading
def available_recipes() -> list[str]:
    """Names of the recipes shipped in ``configs/ppo/`` (folders holding ``recipe.yaml``)."""
    return sorted(p.parent.name for p in RECIPE_DIR.glob(f"*/{RECIPE_FILE}"))


def recipe_path(agent: str | Path) -> Path:
    """The ``recipe.yaml`` of a shipped agent's name, a recipe folder or a ``recipe.yaml``."""
    candidate = Path(agent)
    if candidate.is_dir() and (candidate / RECIPE_FILE).is_file():
        return candidate / RECIPE_FILE
    if candidate.is_file() and candidate.suffix in (".yaml", ".yml"):
        return candidate
    if len(candidate.parts) == 1 and (RECIPE_DIR / str(agent) / RECIPE_FILE).is_file():
        return RECIPE_DIR / str(agent) / RECIPE_FILE
    names = available_recipes()
    close = difflib.get_close_matches(str(agent), names, n=2)
    hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
    raise ValueError(f"unknown agent {str(agent)!r}.{hint} Available: "
                     f"{', '.join(names) or '(none)'} (or give a recipe folder holding "
                     f"{RECIPE_FILE})")


def _unknown(where: str, keys, allowed) -> None:
    unknown = [str(k) for k in keys if k not in allowed]
    if unknown:
        hints = []
        for key in unknown:
            close = difflib.get_close_matches(key, allowed, n=1)
            hints.append(repr(key) + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ValueError(f"{where}: unknown key(s) {', '.join(hints)}; allowed: "
                         f"{', '.join(allowed)}")


def _positive_float(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"{where} must be a positive number, got {value!r}")
    return float(value)


def _check_arguments(where: str, kind: str, arguments: dict[str, Any]) -> dict[str, Any]:
    _unknown(where, arguments, (*COMMON_PART_KEYS, *KIND_KEYS[kind]))
    out = dict(arguments)
    for key in ("timesteps", "iterations", "episodes", "epochs", "batch_size"):
        if key in out:
            out[key] = check_int(f"{where}.{key}", out[key], 1)
    if "seed" in out:
        out["seed"] = check_int(f"{where}.seed", out["seed"], 0)
    if "n_envs" in out and out["n_envs"] != "auto":
        out["n_envs"] = check_int(f"{where}.n_envs (or 'auto')", out["n_envs"], 1)
    if "vec_env" in out:
        check_vec_env(f"{where}.vec_env", out["vec_env"])
    if "learning_rate" in out:
        out["learning_rate"] = _positive_float(f"{where}.learning_rate", out["learning_rate"])
    if kind == "distill" and not (isinstance(out.get("teacher"), str) and out["teacher"]):
        raise ValueError(f"{where}: a distill part needs teacher: the path of the state PPO "
                         "model to imitate (e.g. results/models/ppo_state)")
    return out


def _part(where: str, raw: Any, folder: Path, index: int) -> RecipePart:
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where} must be a mapping with name, kind and config, got {raw!r}")
    for key in ("name", "kind", "config"):
        if key not in raw:
            raise ValueError(f"{where} needs {key!r}")
    name, kind, config = raw["name"], raw["kind"], raw["config"]
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(f"{where}.name must be a folder name (letters, digits, _ and -), "
                         f"got {name!r}")
    where = f"{where} ({name})"
    if kind not in PART_KINDS:
        raise ValueError(f"{where}.kind must be one of {', '.join(PART_KINDS)}, got {kind!r}")
    if not isinstance(config, str) or not (folder / config).is_file():
        raise ValueError(f"{where}.config: {config!r} is not a file in the recipe folder "
                         f"{folder}")
    output = raw.get("output", "final")
    if output not in OUTPUTS:
        raise ValueError(f"{where}.output must be one of {', '.join(OUTPUTS)}, got {output!r}")
    if kind in FRESH_KINDS:
        if output != "final":
            raise ValueError(f"{where}.output: kind {kind} hands on its student "
                             "(model.zip): use output: final")
        if index > 0:
            raise ValueError(f"{where}: kind {kind} starts a new student (it takes no "
                             "--init-model), so it must be the first part")
    _check_config(kind, folder / config)  # its errors name the file and the key
    arguments = {k: v for k, v in raw.items() if k not in COMMON_PART_KEYS}
    return RecipePart(name, kind, folder / config, output,
                      _check_arguments(where, kind, arguments))


def _check_config(kind: str, path: Path) -> None:
    if kind == "imitate":
        from baselines.imitation_config import load_imitation_config

        load_imitation_config(path)
    else:
        load_hyperparameters(path)


def load_recipe(agent: str | Path) -> Recipe:
    """Read and validate a recipe (:func:`recipe_path` finds it); bad keys, kinds, missing
    configs or invalid hyperparameter files: ``ValueError`` naming the file and the part."""
    path = recipe_path(agent)
    data = read_yaml_mapping(path)
    _unknown(str(path), data, RECIPE_KEYS)
    for key in RECIPE_KEYS:
        if key not in data:
            raise ValueError(f"{path}: missing required key {key!r}")
    if not isinstance(data["description"], str) or not data["description"].strip():
        raise ValueError(f"{path}: description must be a non-empty string")
    if not isinstance(data["model_dir"], str) or not data["model_dir"].strip():
        raise ValueError(f"{path}: model_dir must be the shipped model's folder, e.g. "
                         f"results/models/{path.parent.name}")
    raw_parts = data["parts"]
    if not isinstance(raw_parts, list) or not raw_parts:
        raise ValueError(f"{path}: parts must be a non-empty list of parts")
    parts = tuple(_part(f"{path}: parts[{i}]", raw, path.parent, i)
                  for i, raw in enumerate(raw_parts))
    names = [p.name for p in parts]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{path}: part names must be unique (they are output folders); "
                         f"repeated: {', '.join(repeated)}")
    return Recipe(path.parent.name, path, " ".join(data["description"].split()),
                  data["model_dir"].strip(), parts)


# ----------------------------------------------------------------------------- planning
def _shown(path: Path) -> str:
    """A path as a command line shows it: relative to the working directory if inside it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _budget(part: RecipePart, scale: float) -> dict[str, Any]:
    """The part's arguments with its budget multiplied by ``scale`` (at least 1)."""
    arguments = dict(part.arguments)
    key = BUDGET_KEYS[part.kind]
    if scale == 1.0:
        return arguments
    if part.kind == "train" and key not in arguments:
        arguments[key] = load_hyperparameters(part.config)["n_timesteps"]
    if part.kind == "distill" and key not in arguments:
        arguments[key] = 40  # distill()'s default episodes per iteration
    if part.kind == "imitate" and key not in arguments:
        from baselines.imitation_config import load_imitation_config

        arguments[key] = load_imitation_config(part.config).episodes_per_iteration
    if key in arguments:
        arguments[key] = max(1, round(arguments[key] * scale))
    return arguments


def _command(part: RecipePart, out_dir: Path, init_model: Path | None,
             arguments: dict[str, Any]) -> str:
    """The command line that runs the part by hand."""
    words = ["uav-land", part.kind]
    if part.kind == "distill":
        words += ["--teacher", arguments["teacher"]]
    words += ["--config", _shown(part.config)]
    if init_model is not None:
        words += ["--init-model", _shown(init_model)]
    flags = {"timesteps": "--timesteps", "n_envs": "--n-envs", "vec_env": "--vec-env",
             "iterations": "--iterations", "episodes": "--episodes", "epochs": "--epochs",
             "seed": "--seed", "workers": "--workers"}
    for key, flag in flags.items():
        if key in arguments:
            words += [flag, str(arguments[key])]
    words += ["--out", _shown(out_dir)]
    # batch_size and learning_rate of distill have no command-line flag.
    extra = {k: arguments[k] for k in ("batch_size", "learning_rate") if k in arguments}
    suffix = f"  # with {', '.join(f'{k}={v}' for k, v in extra.items())}" if extra else ""
    return shlex.join(words) + suffix


def plan_recipe(recipe: Recipe, out_dir: str | Path,
                timesteps_scale: float = 1.0, workers: int = 1) -> list[PlannedPart]:
    """Each part's output folder, initial model (the previous part's output) and call;
    ``workers`` > 1 flies the imitation parts' episodes in that many processes (the same
    students)."""
    timesteps_scale = _positive_float("timesteps_scale", timesteps_scale)
    workers = check_int("workers", workers, 1)
    out = Path(out_dir)
    planned: list[PlannedPart] = []
    for part in recipe.parts:
        init_model = planned[-1].output_model if planned else None
        arguments = _budget(part, timesteps_scale)
        if part.kind == "imitate" and workers > 1:
            arguments["workers"] = workers
        part_out = out / part.name
        planned.append(PlannedPart(part, part_out, init_model, arguments,
                                   _command(part, part_out, init_model, arguments)))
    return planned


def describe_plan(recipe: Recipe, planned: list[PlannedPart], out_dir: str | Path) -> str:
    """The dry run's text: the recipe, then each part's command, then the final copy."""
    out = Path(out_dir)
    lines = [f"{recipe.name}: {recipe.description}",
             f"recipe {_shown(recipe.path)}, shipped model {recipe.model_dir}"]
    for i, step in enumerate(planned, 1):
        lines.append(f"{i}. {step.part.name} ({step.part.kind}): {step.command}")
    lines.append(f"then: {_shown(planned[-1].output_model)} (+ vecnormalize.pkl) -> "
                 f"{_shown(out / 'model.zip')}; evaluate with "
                 f"uav-land evaluate --policy ppo:{_shown(out)}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- running
def _run_part(step: PlannedPart, progress: bool) -> Path:
    """Run one part; returns the model it wrote (``model.zip`` of its folder)."""
    part, args = step.part, step.kwargs
    if part.kind == "train":
        from baselines.train import train

        return train(part.config, timesteps=args.get("timesteps"), n_envs=args.get("n_envs"),
                     out_dir=step.out_dir, seed=args.get("seed", 0), progress=progress,
                     command=step.command, init_model=step.init_model,
                     vec_env=args.get("vec_env"))
    if part.kind == "distill":
        from baselines.distill import distill

        options = {"iterations": "iterations", "episodes": "episodes_per_iteration",
                   "epochs": "epochs", "batch_size": "batch_size",
                   "learning_rate": "learning_rate", "seed": "seed"}
        return distill(args["teacher"], part.config, step.out_dir, progress=progress,
                       command=step.command,
                       **{options[k]: v for k, v in args.items() if k in options})
    from baselines.imitate import imitate

    return imitate(part.config, step.out_dir, init_model=step.init_model,
                   seed=args.get("seed", 0), iterations=args.get("iterations"),
                   episodes_per_iteration=args.get("episodes"), progress=progress,
                   command=step.command, workers=args.get("workers", 1))


def _steps(step: PlannedPart) -> int | None:
    """Env steps the part ran, from its record (PPO steps; labelled steps of distill and
    imitate)."""
    record_path = step.out_dir / RECORD_FILES[step.part.kind]
    if not record_path.is_file():
        return None
    record = json.loads(record_path.read_text())
    if "steps" in record:
        return int(record["steps"])
    if "labelled_env_steps" in record:
        return int(record["labelled_env_steps"])
    history = record.get("history") or []
    return int(history[-1]["samples"]) if history else None


def _handed_on(step: PlannedPart, log: Callable[[str], None]) -> Path:
    """The part's output model; ``best`` falls back to ``model.zip`` (with a note) when the
    evaluation callback never ran, as in a run with a small ``timesteps_scale``."""
    model = step.output_model
    if model.is_file():
        return model
    final = step.out_dir / "model.zip"
    if step.part.output == "best" and final.is_file():
        log(f"note: part {step.part.name!r} has no best model (its evaluation callback never "
            f"ran in this budget); handing on {final}")
        return final
    raise ValueError(f"part {step.part.name!r} wrote no model at {model}")


def run_recipe(recipe: Recipe, out_dir: str | Path, timesteps_scale: float = 1.0,
               progress: bool = True, log: Callable[[str], None] = print,
               workers: int = 1) -> Path:
    """Run the recipe's parts in order (see the module docstring); returns
    ``<out>/model.zip``. ``<out>/reproduce.json`` is rewritten after every part."""
    out = Path(out_dir)
    planned = plan_recipe(recipe, out, timesteps_scale, workers)
    out.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {
        "agent": recipe.name, "recipe": str(recipe.path), "description": recipe.description,
        "model_dir": recipe.model_dir, "out": str(out), "timesteps_scale": timesteps_scale,
        "parts": [], "model": None,
    }
    wall_start = time.perf_counter()
    handed_on: Path | None = None
    for i, step in enumerate(planned, 1):
        if handed_on is not None and handed_on != step.init_model:  # a `best` fallback
            step = PlannedPart(step.part, step.out_dir, handed_on, step.kwargs,
                               _command(step.part, step.out_dir, handed_on, step.kwargs))
        log(f"[{i}/{len(planned)}] {step.part.name}: {step.command}")
        start = time.perf_counter()
        _run_part(step, progress)
        handed_on = _handed_on(step, log)
        record["parts"].append({
            "name": step.part.name, "kind": step.part.kind, "command": step.command,
            "config": str(step.part.config), "out": str(step.out_dir),
            "init_model": None if step.init_model is None else str(step.init_model),
            "output_model": str(handed_on), "wall_time_s": time.perf_counter() - start,
            "steps": _steps(step),
        })
        record["wall_time_s"] = time.perf_counter() - wall_start
        (out / "reproduce.json").write_text(json.dumps(record, indent=2) + "\n")
    model = out / "model.zip"
    shutil.copyfile(handed_on, model)
    stats = vecnormalize_path(handed_on)
    if stats is not None:
        shutil.copyfile(stats, out / "vecnormalize.pkl")
        if stats.with_suffix(".npz").is_file():  # the pickle-free copy of the statistics
            shutil.copyfile(stats.with_suffix(".npz"), out / "vecnormalize.npz")
    last_record = planned[-1].out_dir / RECORD_FILES[planned[-1].part.kind]
    if last_record.is_file():
        shutil.copyfile(last_record, out / last_record.name)
    record["model"] = str(model)
    record["wall_time_s"] = time.perf_counter() - wall_start
    (out / "reproduce.json").write_text(json.dumps(record, indent=2) + "\n")
    return model


# ----------------------------------------------------------------------------- command line
def _positive_scale(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def add_reproduce_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Arguments of ``uav-land reproduce``."""
    from baselines.arguments import positive_int

    parser.add_argument("agent", nargs="?",
                        help="a shipped agent (--list shows them) or a recipe folder")
    parser.add_argument("--list", action="store_true", help="list the shipped recipes")
    parser.add_argument("--out", default=None,
                        help=f"output folder (default: {DEFAULT_OUT}/AGENT; "
                        "results/models/AGENT regenerates the shipped model)")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the chained commands without running them")
    parser.add_argument("--timesteps-scale", type=_positive_scale, default=1.0,
                        help="multiply every part's budget (train steps, distill episodes) "
                        "by this, e.g. 0.01 for a quick run of the whole chain (default: 1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="processes that fly the imitation parts' episodes (default: 1); "
                        "the model is the same for any number")
    return parser


def run_reproduce(args: argparse.Namespace) -> int:
    """``uav-land reproduce``: list, dry-run or run a recipe; 2 on an unknown agent or a bad
    recipe."""
    if args.list:
        for name in available_recipes():
            recipe = load_recipe(name)
            print(f"{name:14s} {recipe.model_dir}: {recipe.description}")
        return 0
    try:
        if args.agent is None:
            raise ValueError("name an agent to reproduce (uav-land reproduce --list shows "
                             f"them: {', '.join(available_recipes())})")
        recipe = load_recipe(args.agent)
        out = Path(args.out) if args.out else DEFAULT_OUT / recipe.name
        planned = plan_recipe(recipe, out, args.timesteps_scale, args.workers)
        if args.dry_run:
            print(describe_plan(recipe, planned, out))
            return 0
        model = run_recipe(recipe, out, args.timesteps_scale, progress=not args.no_progress,
                           workers=args.workers)
    except (ValueError, ImportError) as error:
        print(f"uav-land reproduce: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {model.parent}/ (model.zip, vecnormalize.pkl, reproduce.json, one folder "
          f"per part)\nevaluate: uav-land evaluate --policy ppo:{model.parent}")
    return 0

