"""Observation and reward normalisation of PPO models: building it and finding it on disk.

Training wraps its VecEnv in :func:`normalized` (``normalize`` of a hyperparameter file).
The statistics are saved beside the model: ``vecnormalize.pkl`` next to ``model.zip`` (or
``best_model.zip``), and CheckpointCallback's ``<prefix>_vecnormalize_<n>_steps.pkl``
next to ``<prefix>_<n>_steps.zip``; :func:`vecnormalize_path` finds them and
:func:`load_statistics` reads them.

A pickle runs any code it holds when loaded, so a model folder from elsewhere is code.
:func:`save_statistics` therefore writes, beside SB3's ``vecnormalize.pkl`` (what SB3's own
``VecNormalize.load`` reads), the same statistics as plain arrays in ``vecnormalize.npz``
(:func:`write_statistics_npz`). :func:`load_statistics` reads the ``.npz`` when there is
one, without pickle, and falls back to the pickle only for models saved before it, with a
``UserWarning`` that names the file. (SB3's ``model.zip`` holds pickled objects too.)

:class:`FrozenNormalizer` normalises with a snapshot of the statistics, for policies that
act one observation at a time: SB3's ``normalize_obs`` deep-copies the observation dict on
every call, which costs more than the actor network itself.
"""

from __future__ import annotations

import json
import pickle
import re
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Version of the ``vecnormalize.npz`` layout (its ``meta`` entry says which).
STATISTICS_FORMAT = 1
_SCALARS = ("clip_obs", "clip_reward", "gamma", "epsilon")


def normalized(venv, hp: Mapping[str, Any], training: bool):
    """``venv`` in VecNormalize with the file's ``normalize`` arguments (``venv`` itself if
    ``normalize`` is off); ``training=False`` freezes the statistics and leaves rewards
    raw (an evaluation env). Saves as a plain SB3 VecNormalize."""
    # SB3's VecNormalize with batched statistics updates.
    from baselines.lean_vec_env import LeanVecNormalize as VecNormalize

    if not hp["normalize"]:
        return venv
    kwargs = dict(hp["normalize"])
    if not training:
        kwargs["norm_reward"] = False
    return VecNormalize(venv, training=training, gamma=hp.get("gamma", 0.99), **kwargs)


class FrozenNormalizer:
    """``VecNormalize.normalize_obs`` with the statistics of one moment, bit for bit.

    The result is the float32 array SB3 computes, ``clip((obs - mean) / sqrt(var + eps),
    -clip_obs, clip_obs)``, per normalised key; the other keys are passed through as the
    same array objects (SB3 returns copies; nothing downstream writes into them). Later
    changes to ``normalizer``'s statistics are not seen: build a new one after updating
    them.

    Args:
        normalizer: an SB3 ``VecNormalize`` (or what :func:`load_statistics` returns).
    """

    def __init__(self, normalizer: Any) -> None:
        self.norm_obs = bool(normalizer.norm_obs)
        self.clip_obs = float(normalizer.clip_obs)
        obs_rms = getattr(normalizer, "obs_rms", None)
        self._dict = isinstance(obs_rms, dict)
        if not self.norm_obs or obs_rms is None:
            self._stats: Any = None
        elif self._dict:
            keys = (list(obs_rms) if normalizer.norm_obs_keys is None
                    else list(normalizer.norm_obs_keys))
            self._stats = {key: (obs_rms[key].mean.copy(),
                                 np.sqrt(obs_rms[key].var + normalizer.epsilon))
                           for key in keys}
        else:
            self._stats = (obs_rms.mean.copy(), np.sqrt(obs_rms.var + normalizer.epsilon))

    def normalize_obs(self, obs: Any) -> Any:
        """The normalised observation (a dict of arrays, or one array)."""
        if self._stats is None:
            return {key: value for key, value in obs.items()} if isinstance(obs, dict) else obs
        if not self._dict:
            mean, std = self._stats
            return np.clip((obs - mean) / std, -self.clip_obs, self.clip_obs).astype(np.float32)
        out = dict(obs)
        for key, (mean, std) in self._stats.items():
            out[key] = np.clip((obs[key] - mean) / std, -self.clip_obs,
                               self.clip_obs).astype(np.float32)
        return out


def vecnormalize_path(model_path: str | Path) -> Path | None:
    """The statistics file saved beside ``model_path``, or None if there is none: the
    ``.pkl`` where there is one (the name older tools copy; :func:`load_statistics` still
    prefers the ``.npz`` beside it), else a lone ``.npz``."""
    model_path = Path(model_path)
    folder, stem = model_path.parent, model_path.stem
    candidates = []
    checkpoint = re.fullmatch(r"(.*)_(\d+)_steps", stem)
    if checkpoint:  # CheckpointCallback's naming
        candidates.append(folder / f"{checkpoint[1]}_vecnormalize_{checkpoint[2]}_steps.pkl")
    candidates += [folder / f"{stem}_vecnormalize.pkl", folder / "vecnormalize.pkl"]
    for candidate in candidates:
        for path in (candidate, candidate.with_suffix(".npz")):
            if path.is_file():
                return path
    return None


def trained_with_normalization(model_path: str | Path) -> bool:
    """Whether the ``training.json`` of the model's run (its folder or the one above, for
    ``best/`` and ``checkpoints/``) says it was trained with VecNormalize."""
    model_path = Path(model_path)
    for folder in (model_path.parent, model_path.parent.parent):
        record = folder / "training.json"
        if record.is_file():
            try:
                return bool(json.loads(record.read_text())["config"]["normalize"])
            except (ValueError, KeyError, TypeError):
                return False
    return False


def save_statistics(normalizer: Any, folder_or_path: str | Path) -> tuple[Path, Path]:
    """Save a VecNormalize's statistics twice: SB3's pickle (``vecnormalize.pkl``) and the
    pickle-free ``vecnormalize.npz`` beside it. ``folder_or_path``: a folder (which gets
    both, created if need be) or the ``.pkl`` path. Returns ``(pkl, npz)``."""
    path = Path(folder_or_path)
    if path.suffix not in (".pkl", ".npz"):
        path = path / "vecnormalize.pkl"
    pkl, npz = path.with_suffix(".pkl"), path.with_suffix(".npz")
    pkl.parent.mkdir(parents=True, exist_ok=True)
    normalizer.save(str(pkl))
    write_statistics_npz(normalizer, npz)
    return pkl, npz


def write_statistics_npz(normalizer: Any, path: str | Path) -> Path:
    """Write what normalising needs (``obs_rms`` per key, ``ret_rms``, ``clip_obs``,
    ``epsilon``, ``norm_obs_keys``, ...) as plain arrays: loading it runs no code. Also
    converts an old model: ``write_statistics_npz(pickle.load(f), "vecnormalize.npz")``."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"statistics path {str(path)!r} must end in .npz")
    obs_rms = getattr(normalizer, "obs_rms", None)  # absent with norm_obs=False
    if obs_rms is None:
        stats = []
    else:
        stats = list(obs_rms.values()) if isinstance(obs_rms, dict) else [obs_rms]
    arrays: dict[str, np.ndarray] = {}
    for index, rms in enumerate(stats):
        arrays.update(_rms_arrays(f"obs{index}", rms))
    arrays.update(_rms_arrays("ret", normalizer.ret_rms))
    norm_obs_keys = getattr(normalizer, "norm_obs_keys", None)
    meta = {
        "format": STATISTICS_FORMAT,
        "norm_obs": bool(normalizer.norm_obs),
        "norm_reward": bool(normalizer.norm_reward),
        "norm_obs_keys": None if norm_obs_keys is None else [str(k) for k in norm_obs_keys],
        # null: no observation statistics; [null]: one array (a Box space); else the keys.
        "obs_keys": (None if obs_rms is None
                     else [str(k) for k in obs_rms] if isinstance(obs_rms, dict) else [None]),
        **{name: float(getattr(normalizer, name)) for name in _SCALARS},
    }
    arrays["meta"] = np.array(json.dumps(meta))
    with path.open("wb") as handle:
        np.savez(handle, **arrays)
    return path


def _rms_arrays(prefix: str, rms: Any) -> dict[str, np.ndarray]:
    return {f"{prefix}_mean": np.asarray(rms.mean, dtype=np.float64),
            f"{prefix}_var": np.asarray(rms.var, dtype=np.float64),
            f"{prefix}_count": np.asarray(rms.count, dtype=np.float64)}


def load_statistics(stats_path: str | Path):
    """The saved VecNormalize (its ``obs_rms`` / ``ret_rms``), frozen: no updates, rewards
    left raw. Read from the ``.npz`` beside ``stats_path`` when there is one (no code runs),
    else from the pickle, with a ``UserWarning``: unpickling runs any code the file holds."""
    stats_path = Path(stats_path)
    npz = stats_path.with_suffix(".npz")
    if npz.is_file():
        normalizer = read_statistics_npz(npz)
    else:
        if stats_path.suffix == ".npz":
            raise ValueError(f"VecNormalize statistics {str(stats_path)!r} do not exist")
        warnings.warn(
            f"{stats_path}: loading VecNormalize statistics from a pickle, which runs any "
            "code the file holds; load only models you trust (models saved with "
            "baselines.normalization.save_statistics have a vecnormalize.npz beside it, "
            "which loads without pickle)", UserWarning, stacklevel=2)
        with stats_path.open("rb") as handle:
            normalizer = pickle.load(handle)
    normalizer.training = False
    normalizer.norm_reward = False
    return normalizer


def read_statistics_npz(path: str | Path):
    """An SB3 ``VecNormalize`` (without a VecEnv: it normalises, it wraps nothing) built
    from :func:`write_statistics_npz`'s arrays, with ``allow_pickle=False``."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
        meta = json.loads(str(arrays["meta"]))
        state = _normalizer_state(meta, arrays)
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as error:
        raise ValueError(f"{path} is not a readable VecNormalize statistics file "
                         f"({type(error).__name__}: {error})") from None
    normalizer = VecNormalize.__new__(VecNormalize)
    normalizer.__setstate__(state)
    # What VecEnvWrapper's attribute lookup reads: without it a missing attribute would
    # recurse instead of raising AttributeError (a pickled one lacks it as well).
    normalizer.class_attributes = {}
    return normalizer


def _normalizer_state(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """The ``__setstate__`` mapping of a VecNormalize from the file's meta and arrays."""
    if meta.get("format") != STATISTICS_FORMAT:
        raise ValueError(f"format {meta.get('format')!r}, expected {STATISTICS_FORMAT}")
    obs_keys = meta["obs_keys"]
    obs_rms: Any = None
    if obs_keys is not None:
        stats = [_rms(arrays, f"obs{i}") for i in range(len(obs_keys))]
        obs_rms = stats[0] if obs_keys == [None] else dict(zip(obs_keys, stats, strict=True))
    norm_obs_keys = meta["norm_obs_keys"]
    if norm_obs_keys is not None and not set(norm_obs_keys) <= set(obs_keys or ()):
        raise ValueError(f"norm_obs_keys {norm_obs_keys} are not all in {obs_keys}")
    state = {"norm_obs": bool(meta["norm_obs"]), "norm_reward": bool(meta["norm_reward"]),
             "norm_obs_keys": norm_obs_keys, "ret_rms": _rms(arrays, "ret"),
             "training": False, "old_reward": np.array([]),
             **{name: float(meta[name]) for name in _SCALARS}}
    if obs_rms is not None:
        state["obs_rms"] = obs_rms
    return state


def _rms(arrays: dict[str, np.ndarray], prefix: str):
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    mean, var = arrays[f"{prefix}_mean"], arrays[f"{prefix}_var"]
    count = arrays[f"{prefix}_count"]
    if mean.dtype != np.float64 or var.shape != mean.shape or count.shape != ():
        raise ValueError(f"{prefix}: mean {mean.shape} {mean.dtype}, var {var.shape}, count "
                         f"{count.shape} do not make running statistics")
    rms = RunningMeanStd(shape=mean.shape)
    rms.mean, rms.var, rms.count = mean, var, float(count)
    return rms
