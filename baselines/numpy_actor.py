"""A PPO actor's deterministic action in float64 numpy, the same on every machine.

SB3 computes the action mean in float32 torch, whose CPU kernels are picked by the
processor's instruction set and the thread count: the same model and observation give
actions that differ in the last bits from one machine to another, and over an episode
those bits grow into a different step count and touchdown error. :class:`NumpyActor`
copies the actor's weights once and evaluates the same network (SB3's
``CombinedExtractor`` flattening and concatenating the observation keys in order, the
``policy_net`` MLP, ``action_net``) in float64 numpy. Its float64 result differs from
machine to machine by at most a few units in the 16th digit, which survives the cast to
the float32 action only when it lands exactly on a rounding boundary: evaluation records
reproduce across machines. It differs from torch's float32 action by about 1e-6 (m/s).
"""

from __future__ import annotations

from typing import Any

import numpy as np

_ACTIVATIONS = {
    "Tanh": np.tanh,
    "ReLU": lambda x: np.maximum(x, 0.0),
    "LeakyReLU": lambda x: np.where(x > 0.0, x, 0.01 * x),
    "ELU": lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0))),
    "SiLU": lambda x: x / (1.0 + np.exp(-x)),
}


class NumpyActor:
    """The deterministic action of an SB3 ``MultiInputPolicy`` (or ``MlpPolicy``) in numpy.

    Raises ``ValueError`` for a network it cannot copy exactly (a CNN extractor, an
    activation it does not know); callers then keep SB3's own ``predict``.
    """

    def __init__(self, policy: Any) -> None:
        import torch

        extractor = policy.pi_features_extractor
        extractors = getattr(extractor, "extractors", None)
        if extractors is not None:
            if not all(isinstance(m, torch.nn.Flatten) for m in extractors.values()):
                raise ValueError("only flattening feature extractors can be copied")
            self.keys: tuple[str, ...] | None = tuple(extractors.keys())
        elif isinstance(getattr(extractor, "flatten", None), torch.nn.Flatten):
            self.keys = None
        else:
            raise ValueError(f"cannot copy the feature extractor {type(extractor).__name__}")
        self.layers: list[tuple[str, Any]] = []
        for module in policy.mlp_extractor.policy_net:
            self.layers.append(self._layer(module))
        self.layers.append(self._layer(policy.action_net))
        space = policy.action_space
        self.low = np.asarray(space.low, dtype=np.float32)
        self.high = np.asarray(space.high, dtype=np.float32)

    @staticmethod
    def _layer(module: Any) -> tuple[str, Any]:
        import torch

        if isinstance(module, torch.nn.Linear):
            weight = module.weight.detach().cpu().numpy().astype(np.float64)
            bias = module.bias.detach().cpu().numpy().astype(np.float64)
            return "linear", (weight.T.copy(), bias)
        name = type(module).__name__
        if name not in _ACTIVATIONS:
            raise ValueError(f"cannot copy the activation {name}")
        return "activation", _ACTIVATIONS[name]

    def __call__(self, observation: Any, vectorized: bool) -> np.ndarray:
        """The action means for a (normalised) observation, clipped to the action space
        as SB3 clips them: float32, ``(n, action_dim)`` for a batch (``vectorized``), else
        ``(action_dim,)``. The input is rounded to float32 first, as SB3's tensors are."""
        def as_rows(value: Any) -> np.ndarray:
            rows = np.asarray(value, dtype=np.float32).astype(np.float64)
            return rows.reshape(rows.shape[0], -1) if vectorized else rows.reshape(1, -1)

        if self.keys is None:
            x = as_rows(observation)
        else:
            x = np.concatenate([as_rows(observation[k]) for k in self.keys], axis=1)
        for kind, value in self.layers:
            if kind == "linear":
                weight, bias = value
                x = x @ weight + bias
            else:
                x = value(x)
        action = np.clip(x.astype(np.float32), self.low, self.high)
        return action if vectorized else action[0]
