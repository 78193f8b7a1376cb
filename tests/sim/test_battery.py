"""Battery drained by thrust, and the battery_depleted outcome."""

import numpy as np
import pytest

from uav_land_env.env import MovingPadLandingEnv
from uav_land_env.sim.battery import Battery, BatteryConfig


def test_hover_drains_at_the_hover_power():
    config = BatteryConfig()
    battery = Battery(config, hover_thrust_n=2.0 * 9.81)
    hover = [2.0 * 9.81 / 4] * 4
    for _ in range(60 * 20):  # one minute at 20 Hz
        battery.drain(hover, 0.05)
    expected = 60.0 * (config.hover_power_w + config.avionics_power_w) / (config.capacity_wh * 3600)
    assert 1.0 - battery.soc == pytest.approx(expected, rel=1e-6)


def test_more_thrust_drains_faster_and_multiplier_scales():
    slow = Battery(BatteryConfig(), 19.62)
    fast = Battery(BatteryConfig(drain_multiplier=3.0), 19.62)
    for battery in (slow, fast):
        battery.drain([5.0] * 4, 10.0)
    strong = Battery(BatteryConfig(), 19.62)
    strong.drain([8.0] * 4, 10.0)
    assert 1 - strong.soc > 1 - slow.soc
    assert (1 - fast.soc) == pytest.approx(3 * (1 - slow.soc))


def test_an_empty_battery_ends_the_episode():
    env = MovingPadLandingEnv(overrides={"task.start": "airborne", "battery.initial_soc": 0.002,
                                         "autopilot.battery_rtl_soc": 0.0,
                                         "autopilot.battery_land_soc": 0.0})
    obs, _ = env.reset(seed=0)
    assert obs["battery_soc"][0] == pytest.approx(0.002)
    for _ in range(200):
        obs, _, terminated, _, info = env.step(np.zeros(4, np.float32))
        if terminated:
            break
    assert info["outcome"] == "battery_depleted"
    env.close()
