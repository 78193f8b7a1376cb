"""Relative velocity of the drone over the pad, from the latest vision fixes.

The touchdown gate (:func:`controllers.guidance.touchdown_ready`) needs to know whether the
drone drifts over the pad. The difference of the drone's velocity and the tag filter's is
a poor measure of that near the pad: the filter's velocity is smoothed over about 0.3 s
and, without vision, dead-reckoned on wheel odometry, and errs by a tenth of a metre per
second just when the rover turns or brakes. The vision fixes themselves are millimetre-
precise there; the least-squares slope of the last few (``window_s``) is the relative
velocity without the filter's lag. Fewer than ``min_fixes`` recent fixes give no estimate
and the caller falls back on the velocity difference.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from uav_land_env.validation import check_int_range, check_positive


@dataclass(frozen=True)
class RelativeVelocityConfig:
    """Window of :class:`RelativeVelocityEstimator`.

    Attributes:
        window_s: fixes older than this are not used (4 fixes at 20 Hz for 0.2 s).
        min_fixes: the fewest fixes in the window that give an estimate (at least 2).
    """

    window_s: float = 0.2
    min_fixes: int = 3

    def __post_init__(self) -> None:
        check_positive("relative_velocity.window_s", self.window_s)
        check_int_range("relative_velocity.min_fixes", self.min_fixes, 2, 1000)


class RelativeVelocityEstimator:
    """Least-squares slope of the recent fixes of ``p_drone - p_pad``; one per drone."""

    def __init__(self, config: RelativeVelocityConfig | None = None) -> None:
        self.config = RelativeVelocityConfig() if config is None else config
        self._fixes: deque[tuple[float, float, float]] = deque()

    def reset(self) -> None:
        """Forget every fix (a new episode)."""
        self._fixes.clear()

    def update(self, time_s: float, relative_m: np.ndarray) -> None:
        """Add a fresh vision fix of ``p_drone - p_pad`` (world, m) taken at ``time_s``."""
        x, y = (float(v) for v in relative_m)
        if self._fixes and time_s <= self._fixes[-1][0]:
            raise ValueError(f"fix times must increase, got {time_s} after {self._fixes[-1][0]}")
        self._fixes.append((float(time_s), x, y))

    def estimate(self, time_s: float) -> np.ndarray | None:
        """``d(p_drone - p_pad)/dt`` (m/s) from the fixes of the last ``window_s``, or None."""
        oldest = time_s - self.config.window_s - 1e-9
        while self._fixes and self._fixes[0][0] < oldest:
            self._fixes.popleft()
        if len(self._fixes) < self.config.min_fixes:
            return None
        samples = np.array(self._fixes)
        times = samples[:, 0] - samples[:, 0].mean()
        # The normal equation of a line through the centred times: slope = sum(t x) / sum(t^2).
        return times @ (samples[:, 1:] - samples[:, 1:].mean(axis=0)) / float(times @ times)
