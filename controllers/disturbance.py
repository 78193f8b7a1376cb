"""Horizontal disturbance estimate for wind-aware tracking.

The pad-motion MPC models the autopilot's closed velocity loop as a first-order lag,
``v[k+1] = a v[k] + (1 - a) u[k]`` with ``a = exp(-dt / tau)``. A gust pushes the drone off
that response until the loop's integrator catches up, and the MPC, which sees only the
drone's position and velocity, treats every such push as a fresh error to correct after the
fact. :class:`DisturbanceObserver` estimates the push instead, as an input-equivalent
disturbance ``w`` in ``v[k+1] = a v[k] + (1 - a) (u[k] + w)``: the command offset that
explains the velocity the drone actually reached. The caller subtracts it from the next
command, so that the drone's velocity is the one planned.

Each step gives a sample ``(v[k+1] - a v[k] - (1 - a) u[k]) / (1 - a)``. The division
amplifies the velocity estimate's noise (by about 8 at 20 Hz and tau = 0.36 s), so the
estimate follows the samples through a first-order filter of rate ``gain_per_s``; it is
capped at ``max_mps``. Steady wind leaves no estimate behind: the autopilot's integrator
rejects it, the drone follows its commands, and the samples are zero. With the feet on the
pad (``airborne`` false) the contact, not the air, stops the drone, so nothing is learnt and
the estimate decays toward zero at the same rate.

What the caller rejects is the estimate shrunk by a dead band, ``deadband_mps`` off its
length (:meth:`DisturbanceObserver.rejection_mps`). The lag is a model: in still air the
drone's response to a turning command departs from it by a few centimetres per second, and
rejecting that steady mismatch moves the drone off the point the MPC regulates it onto (a
circle's touchdown error doubled). A gust's estimate is ten times larger.
"""

from __future__ import annotations

import math

import numpy as np

from uav_land_env.validation import check_non_negative, check_positive


class DisturbanceObserver:
    """Input-equivalent horizontal disturbance of a first-order velocity lag.

    Args:
        dt_s: the control step (s).
        velocity_lag_s: tau, the time constant of the velocity response (s, > 0).
        gain_per_s: the rate at which the estimate follows its samples (1/s; 0: off, the
            estimate stays zero).
        max_mps: the largest estimate (m/s).
        deadband_mps: the length taken off the estimate in :meth:`rejection_mps` (m/s).
    """

    def __init__(self, dt_s: float, velocity_lag_s: float, gain_per_s: float,
                 max_mps: float, deadband_mps: float = 0.0) -> None:
        check_positive("dt_s", dt_s)
        check_positive("velocity_lag_s", velocity_lag_s)
        self.gain_per_s = check_non_negative("disturbance_gain_per_s", gain_per_s)
        self.max_mps = check_non_negative("disturbance_max_mps", max_mps)
        self.deadband_mps = check_non_negative("disturbance_deadband_mps", deadband_mps)
        self._a = math.exp(-dt_s / velocity_lag_s)
        self._blend = min(1.0, gain_per_s * dt_s)
        self.reset()

    def reset(self) -> None:
        """Forget the estimate and the last step (a new episode)."""
        self.estimate_mps = np.zeros(2)
        self._velocity: np.ndarray | None = None
        self._command: np.ndarray | None = None

    def update(self, velocity_mps: np.ndarray, airborne: bool) -> np.ndarray:
        """This step's horizontal velocity (after the last :meth:`command`): the estimate."""
        if self._blend <= 0.0:
            return self.estimate_mps
        velocity = np.asarray(velocity_mps, dtype=float)[:2]
        sample = np.zeros(2)
        if airborne and self._velocity is not None and self._command is not None:
            a = self._a
            sample = (velocity - a * self._velocity - (1.0 - a) * self._command) / (1.0 - a)
        estimate = self.estimate_mps + self._blend * (sample - self.estimate_mps)
        size = float(math.hypot(estimate[0], estimate[1]))
        if size > self.max_mps:
            estimate = estimate * (self.max_mps / size)
        self.estimate_mps = estimate
        self._velocity = velocity.copy()
        return estimate

    def rejection_mps(self) -> np.ndarray:
        """The estimate shortened by the dead band (zero inside it): what to subtract."""
        size = float(math.hypot(self.estimate_mps[0], self.estimate_mps[1]))
        if size <= self.deadband_mps:
            return np.zeros(2)
        return self.estimate_mps * ((size - self.deadband_mps) / size)

    def command(self, command_mps: np.ndarray) -> None:
        """The horizontal velocity command sent this step (after :meth:`update`)."""
        if self._blend > 0.0:  # off: nothing to learn, no per-step copy
            self._command = np.asarray(command_mps, dtype=float)[:2].copy()
