"""The MPC's velocity-lag default re-identified from the simulated autopilot.

``MpcConfig.velocity_lag_s`` documents a closed-loop step test through the environment;
this repeats it: hover at 5 m with no wind and a parked rover, command a 1 m/s horizontal
velocity step at the control rate, and fit ``1 - exp(-t / tau)`` to the normalised velocity
of the 3 s after the step by least squares.
"""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest
import scipy.optimize

import uav_land_env  # noqa: F401  (registers MovingPadLanding-v0)
from controllers.mpc import IDENTIFIED_VELOCITY_LAG_S

STEP_MPS = 1.0
FIT_WINDOW_S = 3.0
HOVER = {
    "task.start": "airborne",
    "task.airborne_height_m": (5.0, 5.0),
    "task.airborne_match_rover_velocity": False,
    "rover.speed_mps": 0.0,
}


@pytest.fixture(scope="module")
def env() -> Iterator[gym.Env]:
    environment = gym.make("MovingPadLanding-v0", scenario="seed_straight", overrides=HOVER)
    yield environment
    environment.close()


def step_response(env: gym.Env, direction: np.ndarray, step_mps: float = STEP_MPS
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, v / step)``: the drone's velocity along ``direction`` after a commanded step.

    The velocity is the simulator's (the test scores the airframe, it is not a policy);
    samples are at the end of each control step, ``t = dt, 2 dt, ...``.
    """
    simulation = env.unwrapped._sim
    dt = env.unwrapped.config.sim.control_dt_s
    env.reset(seed=0)
    hover = np.zeros(4, dtype=np.float32)
    for _ in range(round(2.0 / dt)):  # settle
        env.step(hover)
    assert np.hypot(*simulation.drone_velocity_mps[:2]) < 0.01
    command = np.array([*(step_mps * direction), 0.0, 0.0], dtype=np.float32)
    samples = []
    for _ in range(round(FIT_WINDOW_S / dt)):
        env.step(command)
        samples.append(float(np.dot(simulation.drone_velocity_mps[:2], direction)) / step_mps)
    return dt * np.arange(1, len(samples) + 1), np.array(samples)


def fit_lag(t: np.ndarray, response: np.ndarray) -> float:
    """Least-squares time constant of ``1 - exp(-t / tau)`` against ``response``."""
    result = scipy.optimize.minimize_scalar(
        lambda tau: float(np.sum((response - (1.0 - np.exp(-t / tau))) ** 2)),
        bounds=(0.01, 3.0), method="bounded", options={"xatol": 1e-5},
    )
    return float(result.x)


@pytest.mark.parametrize("direction", [(1.0, 0.0), (-0.6, 0.8)])
def test_default_velocity_lag_matches_the_autopilot_step_response(env, direction) -> None:
    t, response = step_response(env, np.array(direction))
    tau = fit_lag(t, response)
    assert tau == pytest.approx(IDENTIFIED_VELOCITY_LAG_S, abs=0.015)
    # What the docstring says the first-order model leaves out: an S-shaped start (the
    # attitude loop must tilt first) and a few per cent of overshoot (the PI loop).
    assert response[0] < 0.25 * (1.0 - np.exp(-t[0] / tau))
    assert 1.03 < response.max() < 1.12
    rms = float(np.sqrt(np.mean((response - (1.0 - np.exp(-t / tau))) ** 2)))
    assert rms < 0.12


def test_small_steps_are_in_the_linear_range(env) -> None:
    # Half the step gives the same time constant: 1 m/s is below the tilt and rate limits.
    t, response = step_response(env, np.array([1.0, 0.0]), step_mps=0.5 * STEP_MPS)
    assert fit_lag(t, response) == pytest.approx(IDENTIFIED_VELOCITY_LAG_S, abs=0.015)
