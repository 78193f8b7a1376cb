"""A one-entry cache for matrices that depend only on a frozen config and the time step.

The filters rebuild their process noise ``Q(dt)`` at every control step, and the control
step is the same every time: caching the last ``(dt, Q)`` on the config saves the rebuild
and returns the identical array. The array is made read-only so that no caller can change
the cached value by accident.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def cached_by_step(config: Any, name: str, dt_s: float,
                   build: Callable[[float], np.ndarray]) -> np.ndarray:
    """``build(dt_s)``, remembered on ``config`` (a frozen dataclass) under ``name`` for the
    last ``dt_s`` it was asked for; read-only."""
    cached = config.__dict__.get(name)
    if cached is not None and cached[0] == dt_s:
        return cached[1]
    value = build(dt_s)
    value.flags.writeable = False
    object.__setattr__(config, name, (dt_s, value))  # frozen: not a field, not compared
    return value
