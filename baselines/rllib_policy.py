"""RLlib checkpoints as policies for the evaluation protocol (``--policy rllib:PATH``).

``PATH`` is a run folder of ``uav-land train --backend rllib`` (its final ``checkpoint/``
is used) or one checkpoint folder (``checkpoint/`` or ``checkpoints/<steps>/``). The policy
rebuilds what the training env runners did to an observation, with RLlib's own functions
where it matters:

1. the learner observation, if the recipe trained on one
   (:class:`~uav_land_env.wrappers.BatchedLearnerFeatures`);
2. RLlib's flattening of the Dict (``flatten_inputs_to_1d_tensor``, keys sorted);
3. the observation filter's saved mean and std, ``(x - mean) / (std + 1e-6)`` clipped at
   the recipe's ``clip_obs`` (RLlib's ``MeanStdFilter``, never updated here);
4. the RLModule restored from the checkpoint (``RLModule.from_checkpoint``); the
   deterministic action is the Gaussian's mean;
5. RLlib's action unsquashing (``normalize_actions``: [-1, 1] onto the training env's
   action bounds, clipped), then the training bounds mapped onto the evaluation env's, as
   ``ppo:PATH`` does, so an agent trained with ``action_scale: normalized`` flies the
   protocol's physical setpoints.

Loading needs RLlib (the ``rllib`` extra) but no running Ray. A checkpoint holds Python
pickles: load only checkpoints you trust.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.rllib_train import FINAL_CHECKPOINT, POLICY_FILE, RLLIB_EXTRA_HINT

#: RLlib's MeanStdFilter divides by std + this (``ray.rllib.utils.numpy.SMALL_NUMBER``).
FILTER_EPSILON = 1e-6


def resolve_checkpoint(path: str | Path) -> Path:
    """The checkpoint folder of ``path`` (a run folder or a checkpoint), or ``ValueError``."""
    path = Path(path)
    for candidate in (path, path / FINAL_CHECKPOINT):
        if (candidate / POLICY_FILE).is_file():
            return candidate.resolve()
    if not path.exists():
        raise ValueError(f"RLlib checkpoint {str(path)!r} does not exist")
    raise ValueError(f"{str(path)!r} is not a checkpoint of uav-land train --backend rllib "
                     f"(no {POLICY_FILE} in it or in its {FINAL_CHECKPOINT}/)")


def read_policy_record(path: str | Path) -> dict[str, Any]:
    """The checkpoint's ``uav_land_policy.json`` (how the policy sees the env)."""
    return json.loads((resolve_checkpoint(path) / POLICY_FILE).read_text())


def rllib_observation_mode(path: str | Path) -> str:
    """The env ``obs_mode`` the checkpoint's policy needs (``state`` or ``sensors``)."""
    return read_policy_record(path)["obs_mode"]


class RLlibPolicy:
    """An RLlib PPO module with its observation pipeline, as an SB3-style policy:
    ``predict(observation, state, episode_start, deterministic)`` -> ``(action, None)``
    for one observation or a batch."""

    def __init__(self, module, record: dict[str, Any], filter_stats: dict[str, np.ndarray] | None,
                 model_obs_space: gym.spaces.Dict, model_action_space: gym.spaces.Box,
                 env_action_space: gym.spaces.Box, path: Path,
                 learner_features: Any = None) -> None:
        from ray.rllib.utils.numpy import flatten_inputs_to_1d_tensor
        from ray.rllib.utils.spaces.space_utils import get_base_struct_from_space, unsquash_action

        self.module = module
        self.obs_mode = record["obs_mode"]
        self.path = path
        self.learner_features = learner_features
        self._flatten = flatten_inputs_to_1d_tensor
        self._unsquash = unsquash_action
        self._obs_struct = get_base_struct_from_space(model_obs_space)
        self._obs_space = model_obs_space
        self._model_action_space = model_action_space
        self._filter = filter_stats
        self._first_call = True
        low, high = model_action_space.low, model_action_space.high
        env_low, env_high = env_action_space.low, env_action_space.high
        self._rescale = not (np.array_equal(low, env_low) and np.array_equal(high, env_high))
        self._scale = ((env_high - env_low) / (high - low)).astype(np.float32)
        self._model_mid = ((high + low) / 2).astype(np.float32)
        self._env_mid = ((env_high + env_low) / 2).astype(np.float32)

    def _features(self, observation: dict[str, Any]) -> tuple[np.ndarray, bool]:
        """The flattened, filtered batch, and whether the input was a single observation."""
        first = next(iter(self._obs_space.spaces))
        single = np.asarray(observation[first]).shape == self._obs_space[first].shape
        batch = {k: np.asarray(observation[k], np.float32).reshape(
            (1 if single else -1, *self._obs_space[k].shape)) for k in self._obs_space.spaces}
        flat = np.asarray(self._flatten(batch, spaces_struct=self._obs_struct, batch_axis=True),
                          np.float32)
        if self._filter is not None:
            flat = (flat - self._filter["mean"]) / (self._filter["std"] + FILTER_EPSILON)
            clip = float(self._filter["clip"])
            if clip:
                flat = np.clip(flat, -clip, clip)
        return flat.astype(np.float32), single

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import torch

        if self.learner_features is not None:
            starts = True if episode_start is None and self._first_call else episode_start
            observation = self.learner_features(observation, starts)
        self._first_call = False
        flat, single = self._features(observation)
        with torch.no_grad():
            inputs = self.module.forward_inference({"obs": torch.from_numpy(flat)})
            logits = inputs["action_dist_inputs"]
            dist = self.module.get_inference_action_dist_cls().from_logits(logits)
            action = (dist.to_deterministic() if deterministic else dist).sample().numpy()
        action = np.stack([self._unsquash(a, self._model_action_space) for a in action])
        action = action.astype(np.float32)
        if self._rescale:
            action = (self._env_mid + (action - self._model_mid) * self._scale).astype(np.float32)
        if self.learner_features is not None:
            action = self.learner_features.to_world(action)
        return (action[0] if single else action), state


def load_rllib_policy(path: str | Path, env: gym.Env) -> RLlibPolicy:
    """Load an RLlib checkpoint (:func:`resolve_checkpoint`) as a policy for ``env``, a
    gymnasium env of the ``obs_mode`` it was trained on (``rgb`` too, for ``sensors``)."""
    checkpoint = resolve_checkpoint(path)
    record = read_policy_record(checkpoint)
    if record.get("format") != 1:
        raise ValueError(f"{checkpoint}/{POLICY_FILE}: unknown format {record.get('format')!r}")
    try:
        import torch  # noqa: F401
        from ray.rllib.core.rl_module.rl_module import RLModule
    except ImportError as error:
        raise ImportError(RLLIB_EXTRA_HINT) from error
    from baselines.policy_loading import _control_dt_s, obs_mode_of

    mode = record["obs_mode"]
    env_mode = obs_mode_of(env.observation_space)
    accepted = ("sensors", "rgb") if mode == "sensors" and record["learner_observation"] \
        else (mode,)
    if env_mode not in accepted:
        raise ValueError(f"the RLlib policy {str(checkpoint)!r} was trained on obs_mode={mode!r} "
                         f"observations but the env gives obs_mode={env_mode!r}; make the env "
                         f"with obs_mode={mode!r}")
    action_space = env.action_space
    if not isinstance(action_space, gym.spaces.Box) or action_space.shape != (4,):
        raise ValueError(f"expected the env's Box(4,) action space, got {action_space}")
    module = RLModule.from_checkpoint(os.fspath(checkpoint / record["module"]))
    module.eval()
    features = None
    if record["learner_observation"]:
        from uav_land_env.wrappers import BatchedLearnerFeatures, learner_observation_space

        extras = tuple(record.get("learner_extras") or ())
        model_space = learner_observation_space(mode, extras)
        features = BatchedLearnerFeatures(mode, _control_dt_s(env), 1, extras=extras)
    else:
        model_space = env.observation_space
    filter_stats = None
    if record.get("observation_filter"):
        with np.load(checkpoint / record["observation_filter"]) as data:
            filter_stats = {k: data[k] for k in data.files}
    model_action_space = _training_action_space(env, record["action_scale"])
    return RLlibPolicy(module, record, filter_stats, model_space, model_action_space,
                       action_space, checkpoint, learner_features=features)


def _training_action_space(env: gym.Env, action_scale: str) -> gym.spaces.Box:
    """The action space of the training env: the evaluation env's own when the scales
    match, else a fresh env's of the training scale (only its bounds are read)."""
    if getattr(env.unwrapped, "action_scale", None) == action_scale:
        return env.action_space
    if action_scale == "normalized":
        return gym.spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
    probe = gym.make(env.spec.id if env.spec else "MovingPadLanding-v0",
                     obs_mode="state", action_scale=action_scale)
    try:
        return probe.action_space
    finally:
        probe.close()
