"""PPO hyperparameter files: reading (with ``base:`` inheritance) and validation.

A hyperparameter file has RL Zoo's layout: one top-level key, the env id, holding
``n_timesteps``, ``policy``, ``n_envs``, ``normalize``, ``policy_kwargs``, PPO's keyword
arguments and ``env_kwargs``. This benchmark adds ``vec_env`` (``subprocess``,
``dummy`` or ``batched``), ``curriculum`` (stages of scenarios by start timestep), ``eval_freq`` /
``n_eval_episodes`` / ``eval_scenario``, ``checkpoint_freq``, ``init_log_std`` (with
``--init-model``: reset the loaded policy's action log-std, so that a converged model
explores a changed task again) and, in ``env_kwargs``, ``learner_observation`` (``true``:
the policy sees :class:`uav_land_env.wrappers.LearnerObservation`'s frame-invariant
features of the ``obs_mode`` observation; ``normalize.norm_obs_keys`` then names keys of
that space; ``learner_extras``, a list such as ``[battery_reserve]``, adds the wrapper's
optional features, as a model trained with them needs). RL Zoo's
``env_wrapper: uav_land_env.wrappers.LearnerObservation`` means the same as
``learner_observation: true``, and a file without ``env_kwargs`` trains the registered
env's defaults (``sensors``, physical setpoints), as the zoo does: a zoo file
such as ``configs/zoo/ppo.yml`` is read by both.

``base: other.yaml`` inside the env-id block (a path relative to the file) inherits that
file's block: mappings are merged key by key, recursively; lists and scalars are replaced.
So a file that continues another lists only what it changes (``key: null`` removes an
optional key such as ``init_log_std``). :func:`read_hyperparameter_file` returns the file
with its bases resolved (a plain RL Zoo file); :func:`load_hyperparameters` also checks
every key and value, naming the file, the key and what would be accepted, and fills in
the defaults, so the training code only ever sees validated settings. :func:`ppo_kwargs`
turns them into ``stable_baselines3.PPO`` keyword arguments.
"""

from __future__ import annotations

import ast
import difflib
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from uav_land_env import ENV_ID, load_config
from uav_land_env.env import ACTION_SCALES, TAG_SOURCES
from uav_land_env.observations import OBSERVATION_LAYOUTS

ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "SiLU", "GELU")
TRAINABLE_OBS_MODES = ("state", "sensors")
VEC_ENVS = ("subprocess", "dummy", "batched")
# ----------------------------------------------------------------------------- validation
_PPO_INT_KEYS = {"n_steps": 2, "batch_size": 2, "n_epochs": 1, "sde_sample_freq": -1}
_PPO_FLOAT_KEYS = {  # key: (low, high, low inclusive)
    "gamma": (0.0, 1.0, False), "gae_lambda": (0.0, 1.0, True), "ent_coef": (0.0, 1.0, True),
    "vf_coef": (0.0, 10.0, True), "max_grad_norm": (0.0, 1e3, False),
}
_PPO_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_PPO_BOOL_KEYS = ("normalize_advantage", "use_sde")
PPO_KEYS = (*_PPO_INT_KEYS, *_PPO_FLOAT_KEYS, *_PPO_SCHEDULE_KEYS, *_PPO_BOOL_KEYS, "target_kl")
TOP_LEVEL_KEYS = (
    "n_timesteps", "policy", "n_envs", "vec_env", "normalize", "policy_kwargs", *PPO_KEYS,
    "env_kwargs",
    "curriculum", "eval_freq", "n_eval_episodes", "eval_scenario", "checkpoint_freq",
    "init_log_std", "env_wrapper",
)
#: The one ``env_wrapper`` (RL Zoo's key) the trainer knows: the same as
#: ``env_kwargs.learner_observation: true``.
LEARNER_WRAPPER = "uav_land_env.wrappers.LearnerObservation"
#: ``env_kwargs`` of a file without any (an RL Zoo file): the registered env's defaults, as
#: ``gym.make("MovingPadLanding-v0")`` builds it for the zoo.
ZOO_ENV_KWARGS = {"obs_mode": "sensors", "action_scale": "physical"}
ENV_KWARGS_KEYS = ("obs_mode", "scenario", "tag_source", "action_scale", "overrides",
                   "max_episode_steps", "learner_observation", "learner_extras")
BASE_KEY = "base"
STAGE_KEYS = ("start_timesteps", "scenario", "overrides", "max_episode_steps")
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "norm_obs_keys",
                  "epsilon")
POLICY_KWARGS_KEYS = ("net_arch", "activation_fn", "log_std_init", "ortho_init",
                      "share_features_extractor", "full_std")


def check_vec_env(where: str, value: Any) -> str:
    """``subprocess`` (SubprocVecEnv: one process per env), ``dummy`` (DummyVecEnv: all
    envs in the training process, no pipes; faster when an env step costs less than the
    inter-process round trip, as here with 2 envs on 2 cores) or ``batched`` (the native
    vector env, ``uav_land_env.vector_env``, through its SB3 adapter: the same episodes as
    ``dummy``, without a Gymnasium wrapper stack per env)."""
    if value not in VEC_ENVS:
        raise ValueError(f"{where} must be one of {', '.join(map(repr, VEC_ENVS))}, got "
                         f"{value!r}")
    return value


def _unknown_keys(where: str, keys, allowed) -> None:
    unknown = [k for k in keys if k not in allowed]
    if unknown:
        hints = []
        for key in unknown:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hints.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ValueError(f"{where}: unknown key(s) {', '.join(hints)}; allowed: "
                         f"{', '.join(allowed)}")


def check_int(where: str, value: Any, low: int) -> int:
    """``value`` as an integer >= ``low`` (integral floats such as ``1.0e6`` accepted)."""
    # YAML reads 1e6 as a string and 1.0e6 as a float: accept integral floats.
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{where} must be an integer >= {low}, got {value!r}")
    return value


def _float(where: str, value: Any, low: float, high: float, low_inclusive: bool = True) -> float:
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
          and (value >= low if low_inclusive else value > low) and value <= high)
    if not ok:
        bracket = "[" if low_inclusive else "("
        raise ValueError(f"{where} must be a number in {bracket}{low}, {high}], got {value!r}")
    return float(value)


def _bool(where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{where} must be true or false, got {value!r}")
    return value


def _schedule(where: str, value: Any) -> float | str:
    """A positive number, or RL Zoo's ``"lin_<start>"`` (linear decay to 0)."""
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            start = float(value[4:])
        except ValueError:
            start = -1.0
        if not (math.isfinite(start) and start > 0):
            raise ValueError(f"{where}: {value!r} must be 'lin_<positive number>', e.g. lin_3e-4")
        return value
    return _float(where, value, 0.0, 10.0, low_inclusive=False)


def _literal_call(node: ast.AST) -> Any:
    """``ast.literal_eval`` that also reads ``dict(a=1)`` and ``nn.Tanh`` (as its name)."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(k.arg is None for k in node.keywords):
            raise ValueError("dict(...) must use keyword arguments only")
        return {k.arg: _literal_call(k.value) for k in node.keywords}
    if isinstance(node, ast.Dict):
        pairs = zip(node.keys, node.values, strict=True)
        return {_literal_call(k): _literal_call(v) for k, v in pairs}
    if isinstance(node, ast.List):
        return [_literal_call(e) for e in node.elts]
    if isinstance(node, ast.Attribute):  # nn.Tanh, th.nn.ReLU, torch.nn.ELU
        return node.attr
    return ast.literal_eval(node)


def _parse_mapping_text(where: str, text: str) -> dict[str, Any]:
    try:
        value = _literal_call(ast.parse(text.strip(), mode="eval").body)
    except (SyntaxError, ValueError) as error:
        raise ValueError(f"{where}: cannot read {text!r} as a dict ({error})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping or a dict(...) string, got {text!r}")
    return value


def _net_arch(where: str, value: Any) -> list[int] | dict[str, list[int]]:
    def layers(name: str, sizes: Any) -> list[int]:
        if not isinstance(sizes, list):
            raise ValueError(f"{name} must be a list of layer sizes, got {sizes!r}")
        return [check_int(f"{name}[{i}]", size, 1) for i, size in enumerate(sizes)]

    if isinstance(value, dict):
        _unknown_keys(where, value, ("pi", "vf"))
        return {key: layers(f"{where}.{key}", value.get(key, [])) for key in ("pi", "vf")}
    return layers(where, value)


def _policy_kwargs(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, str):
        value = _parse_mapping_text(where, value)
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a mapping or a dict(...) string, got {value!r}")
    _unknown_keys(where, value, POLICY_KWARGS_KEYS)
    out: dict[str, Any] = {}
    for key, item in value.items():
        if key == "net_arch":
            out[key] = _net_arch(f"{where}.net_arch", item)
        elif key == "activation_fn":
            name = str(item).rsplit(".", 1)[-1]
            match = {a.lower(): a for a in ACTIVATIONS}.get(name.lower())
            if match is None:
                raise ValueError(f"{where}.activation_fn must be one of {', '.join(ACTIVATIONS)} "
                                 f"(torch.nn), got {item!r}")
            out[key] = match
        elif key == "log_std_init":
            out[key] = _float(f"{where}.log_std_init", item, -10.0, 5.0)
        else:
            out[key] = _bool(f"{where}.{key}", item)
    return out


def _normalize(where: str, value: Any, obs_keys: tuple[str, ...],
               obs_name: str) -> dict[str, Any] | bool:
    """RL Zoo's ``normalize``: true / false, or VecNormalize keyword arguments."""
    if value is None or value is False:
        return False
    if value is True:
        value = {}
    if isinstance(value, str):
        value = _parse_mapping_text(where, value)
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be true, false or a mapping of VecNormalize arguments, "
                         f"got {value!r}")
    _unknown_keys(where, value, NORMALIZE_KEYS)
    out: dict[str, Any] = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0,
                           "clip_reward": 10.0, "epsilon": 1e-8}
    for key in ("norm_obs", "norm_reward"):
        if key in value:
            out[key] = _bool(f"{where}.{key}", value[key])
    for key in ("clip_obs", "clip_reward"):
        if key in value:
            out[key] = _float(f"{where}.{key}", value[key], 0.0, 1e6, low_inclusive=False)
    if "epsilon" in value:
        out["epsilon"] = _float(f"{where}.epsilon", value["epsilon"], 0.0, 1.0, False)
    chosen = value.get("norm_obs_keys")
    if chosen is not None:
        if not isinstance(chosen, list) or not chosen:
            raise ValueError(f"{where}.norm_obs_keys must be a non-empty list, got {chosen!r}")
        _unknown_keys(f"{where}.norm_obs_keys ({obs_name})", chosen, obs_keys)
    out["norm_obs_keys"] = list(chosen) if chosen is not None else list(obs_keys)
    return out


def _env_kwargs(where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a mapping with at least obs_mode, got {value!r}")
    _unknown_keys(where, value, ENV_KWARGS_KEYS)
    out = {"obs_mode": value.get("obs_mode"), "scenario": value.get("scenario", "seed_straight"),
           "tag_source": value.get("tag_source", "geometric"),
           "action_scale": value.get("action_scale", "normalized"),
           "overrides": dict(value.get("overrides") or {}),
           "max_episode_steps": value.get("max_episode_steps"),
           "learner_observation": _bool(f"{where}.learner_observation",
                                        value.get("learner_observation", False)),
           "learner_extras": value.get("learner_extras") or []}
    extras = out["learner_extras"]
    if extras:
        from uav_land_env.wrappers import LEARNER_EXTRAS

        if not (isinstance(extras, list) and all(e in LEARNER_EXTRAS for e in extras)):
            raise ValueError(f"{where}.learner_extras must be a list of optional learner "
                             f"features from {sorted(LEARNER_EXTRAS)}, got {extras!r}")
        if not out["learner_observation"]:
            raise ValueError(f"{where}.learner_extras needs learner_observation: true (they "
                             "are features of the learner observation)")
    if out["obs_mode"] not in TRAINABLE_OBS_MODES:
        raise ValueError(f"{where}.obs_mode must be 'state' or 'sensors' (an MLP policy; 'rgb' "
                         f"needs a CNN), got {out['obs_mode']!r}")
    if out["tag_source"] not in TAG_SOURCES:
        raise ValueError(f"{where}.tag_source must be one of {TAG_SOURCES}, got "
                         f"{out['tag_source']!r}")
    if out["action_scale"] not in ACTION_SCALES:
        raise ValueError(f"{where}.action_scale must be one of {ACTION_SCALES}, got "
                         f"{out['action_scale']!r}")
    if not isinstance(value.get("overrides") or {}, Mapping):
        raise ValueError(f"{where}.overrides must be a mapping of dotted keys")
    if out["max_episode_steps"] is not None:
        out["max_episode_steps"] = check_int(f"{where}.max_episode_steps",
                                             out["max_episode_steps"], 1)
    return out


def _stage(where: str, value: Any, base: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a mapping with start_timesteps and scenario")
    _unknown_keys(where, value, STAGE_KEYS)
    for key in ("start_timesteps", "scenario"):
        if key not in value:
            raise ValueError(f"{where} needs {key!r}")
    if not isinstance(value.get("overrides") or {}, Mapping):
        raise ValueError(f"{where}.overrides must be a mapping of dotted keys")
    stage = {"start_timesteps": check_int(f"{where}.start_timesteps", value["start_timesteps"], 0),
             "scenario": value["scenario"],
             "overrides": {**base["overrides"], **(value.get("overrides") or {})},
             "max_episode_steps": base["max_episode_steps"]}
    if value.get("max_episode_steps") is not None:
        stage["max_episode_steps"] = check_int(f"{where}.max_episode_steps",
                                               value["max_episode_steps"], 1)
    return stage


def curriculum_stages(where: str, value: Any, env_kwargs: dict[str, Any]) -> list[dict[str, Any]]:
    """A validated ``curriculum`` list (one stage of ``env_kwargs`` when ``value`` is None):
    each stage with its overrides merged over ``env_kwargs``'s, start steps from 0 upward,
    every scenario loadable."""
    if value is None:
        value = [{"start_timesteps": 0, "scenario": env_kwargs["scenario"]}]
    if not isinstance(value, list) or not value:
        raise ValueError(f"{where} must be a non-empty list of stages")
    stages = [_stage(f"{where}[{i}]", s, env_kwargs) for i, s in enumerate(value)]
    starts = [s["start_timesteps"] for s in stages]
    if starts[0] != 0 or any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
        raise ValueError(f"{where}: start_timesteps must begin at 0 and increase, got {starts}")
    for i, stage in enumerate(stages):
        _check_scenario(f"{where}[{i}]", stage["scenario"], stage["overrides"])
    return stages


def _observation_keys(where: str, env_kwargs: dict[str, Any]) -> tuple[tuple[str, ...], str]:
    """The keys of the observation the policy sees, and how to name that space in errors."""
    obs_mode = env_kwargs["obs_mode"]
    if not env_kwargs["learner_observation"]:
        return tuple(OBSERVATION_LAYOUTS[obs_mode]), f"obs_mode {obs_mode!r}"
    try:
        from uav_land_env.wrappers import learner_observation_space
    except ImportError as error:  # pragma: no cover - the wrapper ships with the env
        raise ValueError(f"{where}.learner_observation needs uav_land_env.wrappers, which "
                         f"does not import here ({error})") from None
    keys = tuple(learner_observation_space(obs_mode, env_kwargs["learner_extras"]).spaces)
    return keys, f"learner observation of obs_mode {obs_mode!r}"


def _check_scenario(where: str, scenario: Any, overrides: dict[str, Any]) -> None:
    try:
        load_config(scenario, overrides)
    except (ValueError, TypeError) as error:
        raise ValueError(f"{where}: {error}") from None


def _deep_merge(base: Mapping[str, Any], child: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``child``: mappings merged recursively, anything else replaced,
    a ``None`` in ``child`` removing the key."""
    out = dict(base)
    for key, value in child.items():
        if value is None:
            out.pop(key, None)
        elif isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def read_with_base(path: Path, chain: tuple[Path, ...], what: str,
                   block_of: Callable[[Path, Any], dict[str, Any]],
                   key_prefix: str = "") -> dict[str, Any]:
    """The block of the YAML file ``path`` (``block_of(path, document)`` checks the layout
    and returns it) with its ``base:`` chain merged in; ``chain``: the files that inherit
    from ``path``, nearest last, for the errors; ``what`` names the file in them."""
    import yaml

    if not path.is_file():
        if chain:
            raise ValueError(f"{chain[-1]}: its {BASE_KEY} {str(path)!r} does not exist (a path "
                             f"relative to {chain[-1].parent})")
        raise ValueError(f"{what} {str(path)!r} does not exist")
    if path.resolve() in {p.resolve() for p in chain}:
        cycle = " -> ".join(str(p) for p in (*chain, path))
        raise ValueError(f"{BASE_KEY} files form a cycle: {cycle}; remove one of the "
                         f"{BASE_KEY} keys")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"malformed YAML in {path}: {error}") from None
    block = block_of(path, data)
    if BASE_KEY not in block:
        return block
    base = block.pop(BASE_KEY)
    if not isinstance(base, str) or not base.strip():
        raise ValueError(f"{path}: {key_prefix}{BASE_KEY} must be the path of the file to "
                         f"inherit, relative to {path.parent}; got {base!r}")
    return _deep_merge(read_with_base(path.parent / base, (*chain, path), what, block_of,
                                      key_prefix), block)


def _env_id_block(path: Path, data: Any) -> dict[str, Any]:
    """The env-id block of an RL Zoo layout document."""
    if not isinstance(data, dict) or list(data) != [ENV_ID]:
        found = list(data) if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"{path}: the file must hold one top-level key, the env id {ENV_ID!r} "
                         f"(RL Zoo layout), got {found!r}")
    block = data[ENV_ID]
    if not isinstance(block, dict):
        raise ValueError(f"{path}: {ENV_ID} must be a mapping of hyperparameters")
    return block


def _read_block(path: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    """The env-id block of ``path`` with its ``base:`` chain merged in."""
    return read_with_base(path, chain, "hyperparameter file", _env_id_block, f"{ENV_ID}.")


def hyperparameter_path(name: str | Path) -> Path:
    """``name`` as a hyperparameter file: a path (with a ``.yaml`` suffix or a folder in it)
    as given, or a bare name looked up among the packaged PPO example files
    (``configs/examples/<name>.yaml``, installed with the package, so ``uav-land train
    --config ppo_state`` works from any install); an unknown name is a ``ValueError``
    listing the packaged ones."""
    from uav_land_env.config import SCENARIO_DIR, named_yaml_path

    candidate = Path(name)
    if candidate.suffix in (".yaml", ".yml") or len(candidate.parts) > 1:
        return candidate  # a path: _read_block names it if it does not exist
    return named_yaml_path("hyperparameter file", name, SCENARIO_DIR.parent / "examples")


def read_hyperparameter_file(path: str | Path) -> dict[str, Any]:
    """The file (a path or a packaged name, :func:`hyperparameter_path`) as a plain RL Zoo
    document ``{env id: block}``, its ``base:`` chain merged in (not yet validated:
    :func:`load_hyperparameters` does that)."""
    return {ENV_ID: _read_block(hyperparameter_path(path), ())}


def load_hyperparameters(path: str | Path) -> dict[str, Any]:
    """Read and validate a PPO hyperparameter file; unknown keys or bad values: ``ValueError``.

    Returns the env id's mapping (``base:`` chain merged in) with defaults filled in:
    ``normalize`` as VecNormalize keyword arguments (or ``False``), ``policy_kwargs`` as a
    mapping (activation by name), ``curriculum`` as a list of stages (one stage from
    ``env_kwargs`` if there is none).
    """
    path = Path(path)
    raw = read_hyperparameter_file(path)[ENV_ID]
    where = f"{path}: {ENV_ID}"
    _unknown_keys(where, raw, TOP_LEVEL_KEYS)
    for key in ("n_timesteps", "policy"):
        if key not in raw:
            raise ValueError(f"{where}: missing required key {key!r}")
    if raw["policy"] != "MultiInputPolicy":
        raise ValueError(f"{where}.policy must be 'MultiInputPolicy' (Dict observations), "
                         f"got {raw['policy']!r}")
    raw_env_kwargs = raw.get("env_kwargs", ZOO_ENV_KWARGS)
    wrapper = raw.get("env_wrapper")
    if wrapper is not None:
        if wrapper != LEARNER_WRAPPER:
            raise ValueError(f"{where}.env_wrapper must be {LEARNER_WRAPPER!r} (the learner "
                             f"observation; the only wrapper the trainer applies), got "
                             f"{wrapper!r}")
        if isinstance(raw_env_kwargs, Mapping):
            raw_env_kwargs = {**raw_env_kwargs, "learner_observation": True}
    env_kwargs = _env_kwargs(f"{where}.env_kwargs", raw_env_kwargs)
    obs_keys, obs_name = _observation_keys(f"{where}.env_kwargs", env_kwargs)
    hp: dict[str, Any] = {
        "n_timesteps": check_int(f"{where}.n_timesteps", raw["n_timesteps"], 1),
        "policy": raw["policy"],
        "n_envs": raw.get("n_envs", "auto"),
        "normalize": _normalize(f"{where}.normalize", raw.get("normalize"), obs_keys,
                                obs_name),
        "policy_kwargs": _policy_kwargs(f"{where}.policy_kwargs", raw.get("policy_kwargs")),
        "env_kwargs": env_kwargs,
    }
    if hp["n_envs"] != "auto":
        hp["n_envs"] = check_int(f"{where}.n_envs (or 'auto' = one per core)", hp["n_envs"], 1)
    hp["vec_env"] = check_vec_env(f"{where}.vec_env", raw.get("vec_env", "subprocess"))
    for key, low in _PPO_INT_KEYS.items():
        if key in raw:
            hp[key] = check_int(f"{where}.{key}", raw[key], low)
    for key, (low, high, inclusive) in _PPO_FLOAT_KEYS.items():
        if key in raw:
            hp[key] = _float(f"{where}.{key}", raw[key], low, high, inclusive)
    for key in _PPO_SCHEDULE_KEYS:
        if key in raw and not (key == "clip_range_vf" and raw[key] is None):
            hp[key] = _schedule(f"{where}.{key}", raw[key])
    for key in _PPO_BOOL_KEYS:
        if key in raw:
            hp[key] = _bool(f"{where}.{key}", raw[key])
    if raw.get("target_kl") is not None:
        hp["target_kl"] = _float(f"{where}.target_kl", raw["target_kl"], 0.0, 10.0, False)
    hp["curriculum"] = curriculum_stages(f"{where}.curriculum", raw.get("curriculum"),
                                         env_kwargs)
    hp["eval_freq"] = check_int(f"{where}.eval_freq", raw.get("eval_freq", 50_000), 0)
    hp["n_eval_episodes"] = check_int(f"{where}.n_eval_episodes", raw.get("n_eval_episodes", 10), 1)
    hp["checkpoint_freq"] = check_int(f"{where}.checkpoint_freq",
                                      raw.get("checkpoint_freq", 500_000), 0)
    # With --init-model: the loaded policy's action log-std is reset to this (a converged
    # model's std is too small to explore a changed task); ignored without --init-model.
    if raw.get("init_log_std") is not None:
        hp["init_log_std"] = _float(f"{where}.init_log_std", raw["init_log_std"], -10.0, 2.0,
                                    True)
    if raw.get("eval_scenario") is not None:
        _check_scenario(f"{where}.eval_scenario", raw["eval_scenario"], env_kwargs["overrides"])
        hp["eval_scenario"] = raw["eval_scenario"]
    return hp



def _schedule_value(value: float | str):
    if isinstance(value, str):  # "lin_3e-4": linear from 3e-4 at the start to 0 at the end
        from stable_baselines3.common.utils import LinearSchedule

        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    return value


def ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """``stable_baselines3.PPO`` keyword arguments of validated hyperparameters: PPO's keys,
    ``lin_<x>`` schedules as SB3 schedules and ``policy_kwargs`` with the torch activation
    class (imports torch and stable-baselines3)."""
    import torch

    kwargs = {key: hp[key] for key in PPO_KEYS if key in hp}
    for key in _PPO_SCHEDULE_KEYS:
        if key in kwargs:
            kwargs[key] = _schedule_value(kwargs[key])
    policy_kwargs = dict(hp["policy_kwargs"])
    if "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = getattr(torch.nn, policy_kwargs["activation_fn"])
    if isinstance(policy_kwargs.get("net_arch"), dict):
        policy_kwargs["net_arch"] = dict(policy_kwargs["net_arch"])
    kwargs["policy_kwargs"] = policy_kwargs
    return kwargs
