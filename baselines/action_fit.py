"""Behaviour cloning of an SB3 actor: fit its action mean to labelled observations.

Both distillations use it: :mod:`baselines.distill` (a state PPO teacher's actions) and
:mod:`baselines.imitate` (the reference policy's setpoints). Only the actor's mean is
fitted (mean squared error, optionally weighted per sample); the action std and the critic
are left as they are.
"""

from __future__ import annotations

import math

import numpy as np


def fit_action_mean(policy, optimizer, observations: dict[str, np.ndarray],
                    labels: np.ndarray, epochs: int, batch_size: int,
                    rng: np.random.Generator, min_gradient_steps: int = 0,
                    weights: np.ndarray | None = None,
                    input_noise: dict[str, float] | None = None) -> float:
    """Fit ``policy``'s action mean to ``labels`` on ``observations`` (already normalised,
    one ``(n, ...)`` array per key) by minibatch MSE; returns the last epoch's mean loss.

    ``epochs`` passes over the data, or more when that is fewer than ``min_gradient_steps``
    minibatches (little data early in a DAgger run). ``weights`` (one per sample) makes each
    minibatch's loss the weighted mean of its samples' squared errors, so that states where
    small errors matter (near touchdown) count more than the chase; the returned loss is
    then the weighted mean too.

    ``input_noise`` maps observation keys to the std of Gaussian noise added to them, drawn
    afresh for every minibatch (from ``rng``), in the fit only. Noise on an input that is
    almost the label (the student's own previous command) stops the fit from copying it, so
    that the student still reads the rest of its observation, while the coarse information
    the input carries (is the drone climbing or descending) survives the noise.
    """
    import torch

    obs_t = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in observations.items()}
    act_t = torch.as_tensor(labels, dtype=torch.float32)
    n = len(act_t)
    weight_t = None
    if weights is not None:
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (n,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
            raise ValueError(f"weights must be {n} finite non-negative numbers, one per "
                             f"label; got shape {weights.shape}")
        weight_t = torch.as_tensor(weights, dtype=torch.float32)
    noise = {}
    for key, std in (input_noise or {}).items():
        if key not in obs_t:
            raise ValueError(f"input_noise names {key!r}, which is not an observation key "
                             f"({sorted(obs_t)})")
        if not (math.isfinite(std) and std >= 0):
            raise ValueError(f"input_noise[{key!r}] must be a finite std >= 0, got {std!r}")
        if std > 0:
            noise[key] = float(std)
    epochs = max(epochs, math.ceil(min_gradient_steps / math.ceil(n / batch_size)))
    policy.set_training_mode(True)
    mean_loss = 0.0
    for _ in range(epochs):
        order = torch.as_tensor(rng.permutation(n))
        total, weight_sum = 0.0, 0.0
        for start in range(0, n, batch_size):
            index = order[start:start + batch_size]
            batch = {k: v[index] for k, v in obs_t.items()}
            for key, std in noise.items():
                draw = rng.standard_normal(tuple(batch[key].shape)).astype(np.float32)
                batch[key] = batch[key] + std * torch.as_tensor(draw)
            features = policy.extract_features(batch, policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            if weight_t is None:
                loss = torch.mean((mean - act_t[index]) ** 2)
                batch_weight = float(len(index))
            else:
                w = weight_t[index]
                batch_weight = float(w.sum())
                per_sample = torch.mean((mean - act_t[index]) ** 2, dim=1)
                loss = torch.sum(w * per_sample) / max(batch_weight, 1e-12)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * batch_weight
            weight_sum += batch_weight
        mean_loss = total / max(weight_sum, 1e-12)
    policy.set_training_mode(False)
    return mean_loss
