"""Saved PPO models as policies for the evaluation protocol (``--policy ppo:PATH``).

:func:`load_ppo_policy` wraps a ``model.zip`` and the VecNormalize statistics saved beside
it into a :class:`PPOPolicy` with SB3's ``predict`` signature that takes the env's raw
observations: it normalises them with the training statistics and maps the model's action
bounds onto the env's (a model trained with ``action_scale="normalized"`` drives an env
with physical actions). A model trained on the learner observation
(``env_kwargs.learner_observation``) drives an env of its raw ``obs_mode``: the policy
computes the learner features itself, one stream per batch slot.

The statistics come from ``vecnormalize.npz`` without pickle where it exists; an older
model's ``vecnormalize.pkl`` is unpickled with a warning. A model folder is code all the
same (SB3's ``model.zip`` holds pickled objects): load only models you trust.

Example::

    env = gym.make("MovingPadLanding-v0", obs_mode=ppo_observation_mode("runs/mine"))
    policy = load_ppo_policy("runs/mine", env)
    action, _ = policy.predict(obs, episode_start=np.array([True]), deterministic=True)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.normalization import (
    FrozenNormalizer,
    load_statistics,
    trained_with_normalization,
    vecnormalize_path,
)
from baselines.numpy_actor import NumpyActor
from baselines.ppo_config import TRAINABLE_OBS_MODES
from baselines.training_envs import RL_EXTRA_HINT
from uav_land_env import ENV_ID
from uav_land_env.observations import OBSERVATION_LAYOUTS
from uav_land_env.wrappers import (
    BatchedLearnerFeatures,
    learner_extras_of,
    learner_obs_mode_of,
)

#: The key the camera image adds to ``sensors`` in ``obs_mode="rgb"``.
_RGB_EXTRA_KEYS = {"camera_image"}


def resolve_model_path(path: str | Path) -> Path:
    """A ``model.zip`` path from a file, a path without ``.zip``, or a run folder."""
    p = Path(path)
    if p.is_dir():
        p = p / "model.zip"
    elif not p.is_file() and Path(f"{p}.zip").is_file():
        p = Path(f"{p}.zip")
    if not p.is_file():
        raise ValueError(f"PPO model file {str(path)!r} does not exist (give a model .zip or a "
                         "training output folder holding model.zip)")
    return p


def obs_mode_of(space: gym.spaces.Space) -> str | None:
    """``"state"``, ``"sensors"`` or ``"rgb"`` if ``space`` is that raw observation space
    of the env (by its keys), else None."""
    keys = set(getattr(space, "spaces", {}) or {})
    mode = next((mode for mode, layout in OBSERVATION_LAYOUTS.items() if set(layout) == keys),
                None)
    if mode is None and keys == set(OBSERVATION_LAYOUTS["sensors"]) | _RGB_EXTRA_KEYS:
        return "rgb"
    return mode


def _model_modes(space: gym.spaces.Space) -> tuple[str | None, bool]:
    """(raw obs_mode, learner?) of a model's observation space."""
    learner_mode = learner_obs_mode_of(space)
    if learner_mode is not None:
        return learner_mode, True
    mode = obs_mode_of(space)
    return (mode if mode in TRAINABLE_OBS_MODES else None), False


def ppo_observation_mode(path: str | Path) -> str:
    """The env ``obs_mode`` ("state" or "sensors") to evaluate a saved PPO model with: the
    mode it was trained on, or, for a learner-observation model, the mode its features are
    built from."""
    try:
        from stable_baselines3.common.save_util import load_from_zip_file
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError(RL_EXTRA_HINT) from error

    model_path = resolve_model_path(path)
    data, _, _ = load_from_zip_file(str(model_path), device="cpu")
    mode, _ = _model_modes(data["observation_space"])
    if mode is None:
        raise ValueError(f"{model_path}: its observation space matches no obs_mode of "
                         f"{ENV_ID} ({', '.join(TRAINABLE_OBS_MODES)}) nor their learner "
                         "observations")
    return mode


def _control_dt_s(env) -> float:
    """The control step of a gymnasium env or a VecEnv (its first env's configuration)."""
    try:
        config = env.get_attr("config")[0] if hasattr(env, "get_attr") else env.unwrapped.config
        return float(config.sim.control_dt_s)
    except (AttributeError, IndexError, TypeError):
        raise ValueError("a model trained on the learner observation needs the env's control "
                         "step: pass an env made by gym.make (env.unwrapped.config) or a VecEnv "
                         "of them") from None


class PPOPolicy:
    """A saved PPO model with its VecNormalize statistics, as an SB3-style policy.

    ``predict`` takes the env's raw observation (single or batched), turns it into the
    learner observation if the model was trained on one (``learner_features``; slot ``i``
    restarts where ``episode_start[i]`` is true, and on the first call when
    ``episode_start`` is None), normalises it with the statistics saved at training time
    (never updating them) and maps the model's action bounds onto the env's, so a model
    trained with ``action_scale="normalized"`` can drive the evaluation env's physical
    setpoints. ``obs_mode`` is the env's observation mode the policy expects. The
    deterministic action is computed by :class:`~baselines.numpy_actor.NumpyActor` (float64
    numpy, the same on every machine), the stochastic one by SB3.
    """

    def __init__(self, model, normalizer, env_action_space: gym.spaces.Box, obs_mode: str,
                 path: Path, learner_features: Any = None) -> None:
        self.model = model
        self.normalizer = normalizer
        # The statistics are frozen at evaluation: normalise without SB3's deep copies.
        self._normalize = (None if normalizer is None
                           else FrozenNormalizer(normalizer).normalize_obs)
        self.obs_mode = obs_mode
        self.path = path
        self.learner_features = learner_features
        self._first_call = True
        from stable_baselines3.common.utils import is_vectorized_observation

        self._is_vectorized = is_vectorized_observation
        try:
            self._actor: NumpyActor | None = NumpyActor(model.policy)
        except ValueError:  # a network it cannot copy: SB3's own predict
            self._actor = None
        model_low, model_high = model.action_space.low, model.action_space.high
        env_low, env_high = env_action_space.low, env_action_space.high
        self._rescale = not (np.array_equal(model_low, env_low)
                             and np.array_equal(model_high, env_high))
        # Centre-based, so symmetric bounds map exactly: a * (env_high / model_high).
        self._scale = ((env_high - env_low) / (model_high - model_low)).astype(np.float32)
        self._model_mid = ((model_high + model_low) / 2).astype(np.float32)
        self._env_mid = ((env_high + env_low) / 2).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        if self.learner_features is not None:
            starts = True if episode_start is None and self._first_call else episode_start
            observation = self.learner_features(observation, starts)
        self._first_call = False
        if self._normalize is not None:
            observation = self._normalize(observation)
        if deterministic and state is None and self._actor is not None:
            # float64 numpy: the same action on every machine (baselines/numpy_actor.py).
            vectorized = self._is_vectorized(observation, self.model.observation_space)
            action = self._actor(observation, vectorized)
        else:
            action, state = self.model.predict(observation, state=state,
                                               episode_start=episode_start,
                                               deterministic=deterministic)
        if self._rescale:
            action = (self._env_mid + (action - self._model_mid) * self._scale).astype(np.float32)
        if self.learner_features is not None:  # the model acts in its heading frame
            action = self.learner_features.to_world(action)
        return action, state


def load_ppo_policy(path: str | Path, env) -> PPOPolicy:
    """Load ``model.zip`` (file, path without ``.zip``, or run folder) and the VecNormalize
    statistics saved beside it, checked against ``env`` (a gymnasium env or a VecEnv).

    A model of ``state`` / ``sensors`` observations needs an env of that ``obs_mode``. A
    learner-observation model accepts an env of its raw mode (``rgb`` too, for ``sensors``),
    whose observations the policy turns into learner features, or an env that already gives
    the learner observation (wrapped in ``LearnerObservation``).
    """
    try:
        from stable_baselines3 import PPO
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError(RL_EXTRA_HINT) from error
    model_path = resolve_model_path(path)
    # Schedules are only needed to train on; skipping them avoids unpickling closures.
    model = PPO.load(str(model_path), device="cpu",
                     custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0,
                                     "clip_range": lambda _: 0.0})
    model_mode, learner = _model_modes(model.observation_space)
    env_space = env.observation_space
    features = None
    if learner and learner_extras_of(env_space) != learner_extras_of(model.observation_space) \
            and learner_obs_mode_of(env_space):
        raise ValueError(
            f"the PPO model {str(model_path)!r} reads the optional learner features "
            f"{list(learner_extras_of(model.observation_space))} but the env's learner "
            f"observation has {list(learner_extras_of(env_space))}; give the policy the raw "
            f"observation, or wrap the env in LearnerObservation(env, extras=...) to match")
    if learner and learner_obs_mode_of(env_space) != model_mode:
        env_mode = obs_mode_of(env_space)
        accepted = ("sensors", "rgb") if model_mode == "sensors" else ("state",)
        if env_mode not in accepted:
            raise ValueError(
                f"the PPO model {str(model_path)!r} was trained on the learner observation of "
                f"obs_mode={model_mode!r} observations but the env gives obs_mode={env_mode!r}; "
                f"make the env with obs_mode={model_mode!r}")
        features = BatchedLearnerFeatures(model_mode, _control_dt_s(env),
                                          getattr(env, "num_envs", 1),
                                          extras=learner_extras_of(model.observation_space))
    elif not learner:
        env_mode = obs_mode_of(env_space)
        if model_mode != env_mode:
            hint = (" (the env gives the learner observation: give it the raw one)"
                    if learner_obs_mode_of(env_space) else "")
            raise ValueError(
                f"the PPO model {str(model_path)!r} was trained on obs_mode={model_mode!r} "
                f"observations but the env gives obs_mode={env_mode!r}{hint}; make the env "
                f"with obs_mode={model_mode!r}"
            )
    action_space = env.action_space
    if not isinstance(action_space, gym.spaces.Box) or action_space.shape != (4,):
        raise ValueError(f"expected the env's Box(4,) action space, got {action_space}")
    stats_path = vecnormalize_path(model_path)
    normalizer = None
    if stats_path is not None:
        normalizer = load_statistics(stats_path)
    elif trained_with_normalization(model_path):
        raise ValueError(f"{model_path} was trained with VecNormalize but no statistics file "
                         f"was found beside it (vecnormalize.npz, vecnormalize.pkl or the "
                         f"checkpoint's *_vecnormalize_*_steps.pkl)")
    return PPOPolicy(model, normalizer, action_space, model_mode, model_path,
                     learner_features=features)
