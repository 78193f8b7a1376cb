"""Wind: the mean, turbulence and gust models, and their effect through the drag."""

import math

import gymnasium as gym
import numpy as np
import pytest

import uav_land_env  # noqa: F401  (registers the env)
from uav_land_env.config import EnvConfig, load_config
from uav_land_env.sim.wind import WindConfig, WindField, dryden_low_altitude

HOVER_IN_WIND = {
    "task.start": "airborne",
    "task.airborne_height_m": [5.0, 5.0],
    "rover.speed_mps": 0.0,
    "wind.mean_speed_mps": 5.0,
    "wind.direction_rad": 0.0,
}


def hover(overrides, seconds, hold_gain_per_s=0.0, seed=0):
    """Fly an airborne start on state observations; return positions and velocities.

    ``hold_gain_per_s`` 0 streams a zero velocity setpoint; above 0 the setpoint is a
    P control of the position (what a policy holding its start point would send).
    """
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", obs_mode="state",
                   overrides=overrides)
    obs, _ = env.reset(seed=seed)
    start = obs["drone_position_m"].astype(float)
    positions, velocities = [], []
    for _ in range(round(seconds * 20)):
        action = np.zeros(4, np.float32)
        action[:3] = hold_gain_per_s * (start - obs["drone_position_m"])
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
        positions.append(obs["drone_position_m"] - start)
        velocities.append(obs["drone_velocity_mps"].astype(float))
    env.close()
    return np.array(positions), np.array(velocities)


def test_velocity_integrator_absorbs_the_drag_of_a_steady_wind():
    # A velocity loop has no position feedback: with a zero setpoint the drone drifts
    # downwind until its integrator equals the drag acceleration, i.e. by drag / K_i.
    config = load_config("seed_straight")
    positions, velocities = hover(HOVER_IN_WIND, 20.0)
    a = config.airframe
    drag_n = (a.drag_linear_ns_per_m[0] + a.drag_quadratic_ns2_per_m2[0] * 5.0) * 5.0
    expected_drift_m = drag_n / a.mass_kg / config.autopilot.velocity_i_xy
    assert np.abs(velocities[-1]).max() < 0.01
    assert positions[-1][0] == pytest.approx(expected_drift_m, rel=0.03)
    assert abs(positions[-1][1]) < 0.01


def test_hover_holds_position_within_half_a_metre_in_a_5mps_wind():
    config = load_config("seed_straight")
    positions, _ = hover(HOVER_IN_WIND, 5.0, hold_gain_per_s=config.autopilot.position_p_xy)
    errors = np.linalg.norm(positions, axis=1)
    assert errors.max() < 0.5
    assert errors[-1] < 0.2


def test_calm_air_by_default():
    assert EnvConfig().wind.is_calm
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight")
    _, info = env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    env.close()
    assert info["wind_mps"] == (0.0, 0.0, 0.0)


def test_derived_turbulence_follows_the_low_altitude_model():
    sigma, length = dryden_low_altitude(5.0, 6.0)
    assert sigma == pytest.approx((0.965, 0.965, 0.5), abs=0.005)
    assert length == pytest.approx((43.1, 43.1, 6.0), abs=0.1)


def test_turbulence_variance_and_correlation_time_match_the_model():
    field = WindField(WindConfig(mean_speed_mps=5.0, turbulence=True))
    field.reset(np.random.default_rng(1))
    dt_s, n = 0.05, 200_000
    series = np.array([field.step(dt_s) for _ in range(n)])
    # Axes: u along the mean wind (east here), v across it (north), w up.
    turbulence = series - (5.0, 0.0, 0.0)
    variance = turbulence.var(axis=0)
    expected = np.square(field.turbulence_sigma_mps)
    assert variance / expected == pytest.approx(np.ones(3), abs=0.2)
    for axis, tau_s in enumerate(field.turbulence_time_constants_s):
        lag = round(tau_s / dt_s)
        x = turbulence[:, axis]
        correlation = np.corrcoef(x[:-lag], x[lag:])[0, 1]
        assert correlation == pytest.approx(math.exp(-1.0), abs=0.08)


def test_one_minus_cosine_gust_reaches_the_configured_peak():
    config = WindConfig(mean_speed_mps=5.0, gust_amplitude_mps=(3.0, 3.0), gust_duration_s=2.0,
                        gust_start_times_s=(1.0,))
    field = WindField(config)
    field.reset(np.random.default_rng(0))
    times = np.arange(1, 101) * 0.05
    speeds = np.array([np.linalg.norm(field.step(0.05)) for _ in times])
    assert speeds.max() == pytest.approx(8.0, abs=1e-6)
    assert times[speeds.argmax()] == pytest.approx(2.0, abs=0.026)
    assert np.all(speeds[times < 1.0 - 1e-9] == 5.0)
    assert np.all(np.abs(speeds[times > 3.0 + 1e-9] - 5.0) < 1e-9)
    # Half way up the 1-cosine: half the amplitude.
    assert speeds[np.argmin(np.abs(times - 1.5))] == pytest.approx(6.5, abs=1e-6)


def test_random_gusts_come_at_the_configured_rate():
    config = WindConfig(gust_amplitude_mps=(1.0, 2.0), gust_duration_s=1.0,
                        gust_rate_per_min=6.0)
    field = WindField(config)
    field.reset(np.random.default_rng(3))
    speeds = np.array([field.step(0.05)[0] for _ in range(20 * 600)])
    starts = np.flatnonzero((speeds[1:] > 0.0) & (speeds[:-1] == 0.0))
    assert 40 <= len(starts) <= 80  # 60 expected in 10 minutes
    assert speeds.max() <= 4.0 + 1e-9 and speeds.min() >= 0.0


WINDY = {"wind.mean_speed_mps": 5.0, "wind.turbulence": True, "wind.direction_jitter_rad": 1.0,
         "wind.gust_amplitude_mps": [1.0, 3.0], "wind.gust_rate_per_min": 20.0}


def wind_series(seed, steps=60):
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", overrides=WINDY)
    _, info = env.reset(seed=seed)
    series = [info["wind_mps"]]
    for _ in range(steps):
        series.append(env.step(np.zeros(4, np.float32))[4]["wind_mps"])
    env.close()
    return np.array(series)


def test_same_seed_same_wind_different_seeds_differ():
    first = wind_series(4)
    assert np.array_equal(first, wind_series(4))
    assert not np.allclose(first, wind_series(5))
    assert np.isfinite(first).all() and np.abs(first).max() < 15.0


def test_wind_does_not_shift_the_other_random_draws():
    # Wind draws from its own generator: the rover and sensors see the same randomness.
    calm = gym.make("MovingPadLanding-v0", scenario="random")
    windy = gym.make("MovingPadLanding-v0", scenario="random", overrides=WINDY)
    calm_obs, calm_info = calm.reset(seed=2)
    windy_obs, windy_info = windy.reset(seed=2)
    assert calm_info["rover_trajectory"] == windy_info["rover_trajectory"]
    for key in ("rover_gps_position_m", "drone_position_m"):
        assert np.array_equal(calm_obs[key], windy_obs[key])
    calm.close()
    windy.close()


def test_yaml_lists_coerce_and_times_are_sorted():
    config = load_config({"wind": {"gust_start_times_s": [5, 2], "gust_amplitude_mps": [1, 2],
                                   "turbulence_intensity_mps": [1, 1, 0.5]}})
    assert config.wind.gust_start_times_s == (2.0, 5.0)
    assert config.wind.gust_amplitude_mps == (1.0, 2.0)
    assert config.wind.turbulence_intensity_mps == (1.0, 1.0, 0.5)


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("wind.mean_speed_mps", -1.0, "wind.mean_speed_mps"),
        ("wind.direction_rad", 4.0, "wind.direction_rad"),
        ("wind.gust_amplitude_mps", [4.0, 3.0], "wind.gust_amplitude_mps"),
        ("wind.gust_duration_s", 0.0, "wind.gust_duration_s"),
        ("wind.gust_start_times_s", [1.0, -2.0], r"wind.gust_start_times_s\[1\]"),
        ("wind.turbulence_length_scale_m", [0.0, 10.0, 10.0],
         r"wind.turbulence_length_scale_m\[0\]"),
        ("wind.shear_exponent", 2.0, "wind.shear_exponent"),
    ],
)
def test_bad_wind_values_name_the_field(key, value, field):
    with pytest.raises(ValueError, match=field):
        load_config("seed_straight", {key: value})


def test_shear_weakens_the_wind_near_the_ground():
    field = WindField(WindConfig(mean_speed_mps=5.0, shear_exponent=1.0 / 7.0))
    field.reset(np.random.default_rng(0), height_m=6.0)
    assert field.velocity_enu_mps[0] == pytest.approx(5.0)
    assert field.step(0.05, height_m=0.5)[0] == pytest.approx(5.0 * (0.5 / 6.0) ** (1 / 7))
