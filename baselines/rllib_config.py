"""RLlib PPO recipe files (``uav-land train --backend rllib --config configs/rllib/X.yaml``).

A recipe is one YAML mapping. The env part has the SB3 trainer's format
(:mod:`baselines.ppo_config`), so the same stage can be trained by either backend:

``n_timesteps``  total env steps.
``env_kwargs``   the env: ``obs_mode`` (``state`` or ``sensors``), ``scenario``,
                 ``tag_source``, ``action_scale``, ``overrides``, ``max_episode_steps``,
                 ``learner_observation`` / ``learner_extras``.
``curriculum``   optional stages ``{start_timesteps, scenario, overrides,
                 max_episode_steps}``, as the SB3 trainer's. A stage starts at the first
                 training iteration past its ``start_timesteps``, and each env switches at
                 its next episode start (RLlib keeps episodes running across iterations).
``resources``    ``num_env_runners`` (sampling processes, default 1), ``num_envs_per_env_runner``
                 (default 2), ``num_cpus_per_env_runner`` (default 1) and ``num_cpus`` (the
                 cores of a local Ray; default: the machine's; ignored on a cluster).
``ppo``          RLlib ``PPOConfig.training`` arguments: ``train_batch_size`` (per
                 learner), ``minibatch_size``, ``num_epochs``, ``lr``, ``gamma``,
                 ``lambda``, ``clip_param``, ``vf_clip_param``, ``vf_loss_coeff``,
                 ``entropy_coeff``, ``grad_clip``, ``use_kl_loss``, ``kl_coeff``,
                 ``kl_target``.
``model``        ``fcnet_hiddens`` (list of layer sizes), ``fcnet_activation`` (``tanh``,
                 ``relu``, ``swish``, ``elu``, ``linear``), ``vf_share_layers`` and
                 ``initial_log_std`` (a state-independent action log-std, as SB3's
                 ``log_std_init``: the touchdown tolerates about 1 m/s of relative speed,
                 and RLlib's default std of 1 in the normalised action range crashes every
                 touchdown) and ``ortho_init`` (SB3's orthogonal initialisation: the
                 untrained policy's mean action is about zero instead of a random push).
``normalize``    ``observations`` (RLlib's MeanStdFilter on the flattened observation,
                 clipped at ``clip_obs``; default on) and ``rewards`` (Gymnasium's
                 ``NormalizeReward`` per env, by the discounted return's running std,
                 clipped at ``clip_reward``; default off: on the landing task it learnt
                 slower than raw rewards with the value loss unclipped).
``checkpoint_freq``  env steps between checkpoints (0: only the final one).
``description``  free text.

``base: other.yaml`` inherits another recipe (a path relative to the file), merged key by
key as in the SB3 files. :func:`load_rllib_config` checks every key and value and names
the file, the key and what is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from baselines.ppo_config import (
    _env_kwargs,
    _unknown_keys,
    check_int,
    curriculum_stages,
    read_with_base,
)

TOP_LEVEL_KEYS = ("description", "n_timesteps", "env_kwargs", "curriculum",
                  "resources", "ppo", "model", "normalize", "checkpoint_freq")
RESOURCE_KEYS = ("num_env_runners", "num_envs_per_env_runner", "num_cpus_per_env_runner",
                 "num_cpus")
#: PPOConfig.training arguments: (type, low, high).
PPO_KEYS: dict[str, tuple[type, float, float]] = {
    "train_batch_size": (int, 2, math.inf), "minibatch_size": (int, 2, math.inf),
    "num_epochs": (int, 1, 1000), "lr": (float, 1e-12, 1.0), "gamma": (float, 0.0, 1.0),
    "lambda": (float, 0.0, 1.0), "clip_param": (float, 1e-6, 10.0),
    "vf_clip_param": (float, 1e-6, math.inf), "vf_loss_coeff": (float, 0.0, 100.0),
    "entropy_coeff": (float, 0.0, 10.0), "grad_clip": (float, 1e-6, math.inf),
    "use_kl_loss": (bool, 0, 1), "kl_coeff": (float, 0.0, 100.0),
    "kl_target": (float, 1e-9, 10.0),
}
MODEL_KEYS = ("fcnet_hiddens", "fcnet_activation", "vf_share_layers", "initial_log_std",
              "ortho_init")
ACTIVATIONS = ("tanh", "relu", "swish", "elu", "linear")
NORMALIZE_KEYS = ("observations", "rewards", "clip_obs", "clip_reward")

DEFAULT_RESOURCES = {"num_env_runners": 1, "num_envs_per_env_runner": 2,
                     "num_cpus_per_env_runner": 1, "num_cpus": None}
DEFAULT_MODEL = {"fcnet_hiddens": [256, 256], "fcnet_activation": "tanh",
                 "vf_share_layers": False, "initial_log_std": None, "ortho_init": False}
DEFAULT_NORMALIZE = {"observations": True, "rewards": False, "clip_obs": 10.0,
                     "clip_reward": 10.0}


def _number(where: str, value: Any, kind: type, low: float, high: float) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if kind is int:
        value = check_int(where, value, int(low))
        if value > high:
            raise ValueError(f"{where} must be at most {high}, got {value}")
        return value
    if isinstance(value, str) and value.strip().lower() in ("inf", ".inf") and high == math.inf:
        return math.inf
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and (math.isfinite(value) or (value == math.inf and high == math.inf))
          and low <= value <= high)
    if not ok:
        raise ValueError(f"{where} must be a number in [{low}, {high}], got {value!r}")
    return float(value)


def _block(where: str, value: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    _unknown_keys(where, value, allowed)
    return dict(value)


def _recipe_block(path: Path, data: Any) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{path}: an RLlib recipe is a mapping of keys "
                         f"({', '.join(TOP_LEVEL_KEYS)}), got {type(data).__name__}")
    return data


def load_rllib_config(path: str | Path) -> dict[str, Any]:
    """Read and validate an RLlib recipe; returns it with every default filled in."""
    path = Path(path)
    raw = read_with_base(path, (), "RLlib recipe", _recipe_block)
    where = str(path)
    if "MovingPadLanding-v0" in raw:
        raise ValueError(f"{where} is an SB3 hyperparameter file (RL Zoo layout, one env-id "
                         "key): train it with --backend sb3, or give an RLlib recipe such as "
                         "configs/rllib/air.yaml")
    _unknown_keys(where, raw, TOP_LEVEL_KEYS)
    if "n_timesteps" not in raw:
        raise ValueError(f"{where}: missing required key 'n_timesteps'")
    if "env_kwargs" not in raw:
        raise ValueError(f"{where}: missing required key 'env_kwargs' (at least obs_mode)")
    env_kwargs = _env_kwargs(f"{where}.env_kwargs", raw["env_kwargs"])
    config: dict[str, Any] = {
        "description": str(raw.get("description") or "").strip(),
        "n_timesteps": check_int(f"{where}.n_timesteps", raw["n_timesteps"], 1),
        "env_kwargs": env_kwargs,
        "checkpoint_freq": check_int(f"{where}.checkpoint_freq",
                                     raw.get("checkpoint_freq", 0), 0),
    }
    config["curriculum"] = curriculum_stages(f"{where}.curriculum", raw.get("curriculum"),
                                             env_kwargs)

    resources = {**DEFAULT_RESOURCES,
                 **_block(f"{where}.resources", raw.get("resources"), RESOURCE_KEYS)}
    for key in ("num_envs_per_env_runner", "num_cpus_per_env_runner"):
        resources[key] = check_int(f"{where}.resources.{key}", resources[key], 1)
    resources["num_env_runners"] = check_int(f"{where}.resources.num_env_runners",
                                             resources["num_env_runners"], 0)
    if resources["num_cpus"] is not None:
        resources["num_cpus"] = check_int(f"{where}.resources.num_cpus",
                                          resources["num_cpus"], 1)
    config["resources"] = resources

    ppo = _block(f"{where}.ppo", raw.get("ppo"), tuple(PPO_KEYS))
    config["ppo"] = {key: _number(f"{where}.ppo.{key}", value, *PPO_KEYS[key])
                     for key, value in ppo.items()}
    if config["ppo"].get("minibatch_size", 0) > config["ppo"].get("train_batch_size", math.inf):
        raise ValueError(f"{where}.ppo.minibatch_size ({config['ppo']['minibatch_size']}) must "
                         f"not exceed train_batch_size ({config['ppo']['train_batch_size']})")

    model = {**DEFAULT_MODEL, **_block(f"{where}.model", raw.get("model"), MODEL_KEYS)}
    hidden = model["fcnet_hiddens"]
    if not (isinstance(hidden, list) and hidden and all(
            isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden)):
        raise ValueError(f"{where}.model.fcnet_hiddens must be a list of positive layer "
                         f"sizes, e.g. [128, 128], got {hidden!r}")
    if model["fcnet_activation"] not in ACTIVATIONS:
        raise ValueError(f"{where}.model.fcnet_activation must be one of {ACTIVATIONS}, got "
                         f"{model['fcnet_activation']!r}")
    for key in ("vf_share_layers", "ortho_init"):
        model[key] = _number(f"{where}.model.{key}", model[key], bool, 0, 1)
    if model["initial_log_std"] is not None:
        model["initial_log_std"] = _number(f"{where}.model.initial_log_std",
                                           model["initial_log_std"], float, -10.0, 2.0)
    config["model"] = model

    normalize = {**DEFAULT_NORMALIZE,
                 **_block(f"{where}.normalize", raw.get("normalize"), NORMALIZE_KEYS)}
    for key in ("observations", "rewards"):
        normalize[key] = _number(f"{where}.normalize.{key}", normalize[key], bool, 0, 1)
    for key in ("clip_obs", "clip_reward"):
        normalize[key] = _number(f"{where}.normalize.{key}", normalize[key], float, 1e-6,
                                 math.inf)
    config["normalize"] = normalize
    return config
