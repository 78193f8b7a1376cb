"""Observation and reward normalisation of PPO models: building it and finding it on disk.

Training wraps its VecEnv in :func:`normalized` (``normalize`` of a hyperparameter file).
The statistics are saved beside the model: ``vecnormalize.pkl`` next to ``model.zip`` (or
``best_model.zip``), and CheckpointCallback's ``<prefix>_vecnormalize_<n>_steps.pkl``
next to ``<prefix>_<n>_steps.zip``; :func:`vecnormalize_path` finds them and
:func:`load_statistics` reads them.
"""

from __future__ import annotations

import json
import pickle
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any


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


def vecnormalize_path(model_path: str | Path) -> Path | None:
    """The statistics file saved beside ``model_path``, or None if there is none."""
    model_path = Path(model_path)
    folder, stem = model_path.parent, model_path.stem
    candidates = []
    checkpoint = re.fullmatch(r"(.*)_(\d+)_steps", stem)
    if checkpoint:  # CheckpointCallback's naming
        candidates.append(folder / f"{checkpoint[1]}_vecnormalize_{checkpoint[2]}_steps.pkl")
    candidates += [folder / f"{stem}_vecnormalize.pkl", folder / "vecnormalize.pkl"]
    return next((c for c in candidates if c.is_file()), None)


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


def load_statistics(stats_path: str | Path):
    """The saved VecNormalize (its ``obs_rms`` / ``ret_rms``), frozen: no updates, rewards
    left raw."""
    with Path(stats_path).open("rb") as handle:
        normalizer = pickle.load(handle)
    normalizer.training = False
    normalizer.norm_reward = False
    return normalizer
