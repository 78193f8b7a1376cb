"""Navigation sensors: rates, ages, new flags, noise levels, drift."""

import numpy as np
import pytest

from uav_land_env.sensors.navigation import (
    MAX_AGE_S,
    DroneOdometry,
    DroneOdometryConfig,
    GpsConfig,
    RoverSensors,
    SensorsConfig,
    check_rates,
)

DT = 0.05


def run(sensors, steps, rng, xy=(3.0, 4.0), body_v=(2.0, 0.0), yaw_rate=0.1):
    rows = []
    for k in range(steps):
        t = k * DT
        sensors.sample(t, DT, rng, xy, body_v, yaw_rate)
        rows.append(sensors.observation(t))
    return rows


def test_gps_at_10_hz_with_ages_and_new_flags():
    sensors = RoverSensors(SensorsConfig())
    rng = np.random.default_rng(0)
    sensors.reset(rng, 0.0)
    rows = run(sensors, 40, rng)
    news = [float(r["rover_gps_new"][0]) for r in rows]
    ages = [float(r["rover_gps_age_s"][0]) for r in rows]
    assert news[:6] == [1.0, 0.0, 1.0, 0.0, 1.0, 0.0]  # every other 20 Hz step
    assert ages[:4] == pytest.approx([0.0, 0.05, 0.0, 0.05])
    odom_news = [float(r["rover_odom_new"][0]) for r in rows]
    assert all(flag == 1.0 for flag in odom_news)  # 20 Hz odometry at 20 Hz control


def test_a_sample_is_new_only_once_even_if_observed_twice():
    sensors = RoverSensors(SensorsConfig())
    rng = np.random.default_rng(0)
    sensors.reset(rng, 0.0)
    sensors.sample(0.0, DT, rng, (0.0, 0.0), (0.0, 0.0), 0.0)
    first = sensors.observation(0.0)
    second = sensors.observation(0.0)
    assert first["rover_gps_new"][0] == 1.0 and second["rover_gps_new"][0] == 0.0
    np.testing.assert_array_equal(first["rover_gps_position_m"], second["rover_gps_position_m"])


def test_never_received_and_dropout_are_marked_by_age():
    sensors = RoverSensors(SensorsConfig())
    rng = np.random.default_rng(0)
    sensors.reset(rng, 0.0)
    never = sensors.observation(0.0)
    assert never["rover_gps_age_s"][0] == MAX_AGE_S and never["rover_gps_new"][0] == 0.0
    run(sensors, 4, rng)
    sensors.dropouts = {"gps"}
    rows = []
    for k in range(4, 24):
        sensors.sample(k * DT, DT, rng, (0.0, 0.0), (0.0, 0.0), 0.0)
        rows.append(sensors.observation(k * DT))
    assert all(r["rover_gps_new"][0] == 0.0 for r in rows)
    last_fix_s = 0.1
    assert rows[-1]["rover_gps_age_s"][0] == pytest.approx(23 * DT - last_fix_s, abs=1e-6)
    assert all(r["rover_odom_new"][0] == 1.0 for r in rows)  # other sensors unaffected


def test_noise_levels_match_the_configuration():
    config = SensorsConfig()
    sensors = RoverSensors(config)
    rng = np.random.default_rng(1)
    sensors.reset(rng, 0.0)
    rows = run(sensors, 4000, rng, xy=(3.0, 4.0), body_v=(2.0, 0.0), yaw_rate=0.1)
    gps = np.array([r["rover_gps_position_m"] for r in rows if r["rover_gps_new"][0]])
    assert np.std(gps - [3.0, 4.0], axis=0) == pytest.approx([1.2, 1.2], rel=0.1)
    odom = np.array([r["rover_odom_velocity_mps"] for r in rows])
    assert np.mean(odom, axis=0) == pytest.approx([2.0, 0.0], abs=0.03)
    assert np.std(odom, axis=0) == pytest.approx([0.3, 0.3], rel=0.1)
    imu = np.array([r["rover_imu_yaw_rate_radps"][0] for r in rows])
    assert np.std(imu) == pytest.approx(config.imu.noise_radps, rel=0.15)


def test_gps_bias_walk_when_enabled():
    config = SensorsConfig(gps=GpsConfig(noise_m=0.0, bias_m=2.0, bias_time_constant_s=10.0))
    biases = []
    for seed in range(200):
        sensors = RoverSensors(config)
        rng = np.random.default_rng(seed)
        sensors.reset(rng, 0.0)
        rows = run(sensors, 20, rng, xy=(0.0, 0.0))
        biases.append(rows[-1]["rover_gps_position_m"])
    assert np.std(np.array(biases)) == pytest.approx(2.0, rel=0.15)


def test_drone_odometry_drift_and_noise():
    config = DroneOdometryConfig(position_noise_m=0.0, position_drift_m=0.3,
                                 drift_time_constant_s=60.0)
    finals = []
    for seed in range(300):
        odometry = DroneOdometry(config)
        rng = np.random.default_rng(seed)
        odometry.reset(rng)
        for _ in range(20):
            odometry.advance(DT, rng)
        position, *_ = odometry.measure(rng, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
        finals.append(position)
    finals = np.array(finals)
    assert np.std(finals[:, 0]) == pytest.approx(0.3, rel=0.15)
    assert np.std(finals[:, 2]) == pytest.approx(config.vertical_drift_m, rel=0.15)
    # Drift is slow: one step changes it by far less than its size.
    odometry = DroneOdometry(config)
    rng = np.random.default_rng(0)
    odometry.reset(rng)
    before = odometry.drift_enu_m.copy()
    odometry.advance(DT, rng)
    assert np.linalg.norm(odometry.drift_enu_m - before) < 0.05


def test_sensor_faster_than_control_is_a_clear_error():
    with pytest.raises(ValueError, match="sensors.gps.rate_hz"):
        check_rates(SensorsConfig(gps=GpsConfig(rate_hz=50.0)), 20.0)
    with pytest.raises(ValueError, match="sensors.gps.noise_m"):
        GpsConfig(noise_m=-1.0)
