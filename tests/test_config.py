"""Configuration loading, overrides and validation errors."""

import pytest

import uav_land_env
from uav_land_env.config import EnvConfig, SimConfig, load_config
from uav_land_env.env import MovingPadLandingEnv

SCENARIOS = ("seed_straight", "straight_fast", "circle", "figure8", "lane_change",
             "stop_and_go", "random")


def test_every_shipped_scenario_loads():
    names = uav_land_env.available_scenarios()
    assert set(SCENARIOS) <= set(names)
    for name in names:
        config = load_config(name)
        assert config.name == name and config.description


def test_seed_straight_matches_the_reference_system():
    config = load_config("seed_straight")
    assert config.rover.trajectory == "straight"
    assert config.rover.speed_mps == 0.5
    assert config.rover.start_position_m == (5.0, 5.0)
    assert config.task.start == "ground"
    assert config.sim.physics_hz == 240 and config.sim.control_hz == 20
    assert load_config("straight_fast").rover.speed_mps == 2.0


def test_overrides_apply_dotted_keys():
    config = load_config("seed_straight", {"rover.speed_mps": 2.0, "task.start": "airborne",
                                           "sensors.gps.noise_m": 0.5})
    assert config.rover.speed_mps == 2.0
    assert config.task.start == "airborne"
    assert config.sensors.gps.noise_m == 0.5
    assert config.rover.trajectory == "straight"  # untouched values stay


def test_scenario_from_a_path_and_from_a_mapping(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("rover:\n  trajectory: circle\n  speed_mps: 1.0\n")
    assert load_config(path).rover.trajectory == "circle"
    assert load_config(str(path)).name == "mine"
    assert load_config({"rover": {"speed_mps": 3.0}}).rover.speed_mps == 3.0


@pytest.mark.parametrize(
    "scenario, overrides, error, match",
    [
        ("sead_straight", None, ValueError, "unknown scenario 'sead_straight'.*seed_straight"),
        ("missing.yaml", None, ValueError, "does not exist"),
        ("seed_straight", {"rover.sped_mps": 1.0}, ValueError, "rover.sped_mps.*rover.speed_mps"),
        ("seed_straight", {"rovers.speed_mps": 1.0}, ValueError, "unknown override key"),
        ("seed_straight", {"rover.speed_mps.x": 1.0}, ValueError, "not a section"),
        ("seed_straight", {"rover.speed_mps": -1.0}, ValueError, "speed_mps"),
        ("seed_straight", {"rover.speed_mps": 12.5}, ValueError, "speed_mps"),
        ("seed_straight", {"rover.speed_mps": "fast"}, TypeError, "rover.speed_mps"),
        ("seed_straight", {"rover.trajectory": "zigzag"}, ValueError, "trajectory"),
        ("seed_straight", {"sim.control_hz": 17.0}, ValueError, "must divide"),
        ("seed_straight", {"airframe.mass_kg": 0.0}, ValueError, "airframe.mass_kg"),
        ("seed_straight", {"airframe.max_thrust_per_motor_n": 2.0}, ValueError, "too small"),
        ("seed_straight", {"camera.hfov_rad": 4.0}, ValueError, "hfov"),
        ("seed_straight", {"task.start": "orbit"}, ValueError, "task.start"),
        ("seed_straight", {"task.airborne_height_m": [5.0]}, ValueError, "2 elements"),
        ("seed_straight", {"battery.initial_soc": 1.5}, ValueError, "battery.initial_soc"),
        ("seed_straight", {"sensors.gps.rate_hz": 50.0}, ValueError, "exceeds sim.control_hz"),
        ("seed_straight", {"autopilot.offboard_loss_action": "x"}, ValueError, "loss_action"),
        ("seed_straight", {"task.airborne_match_rover_velocity": 1}, TypeError, "true or false"),
        # An int beyond float64 (YAML has no such literal; Python callers can pass one).
        ("seed_straight", {"rover.speed_mps": 10**400}, ValueError, "rover.speed_mps.*finite"),
        ("seed_straight", {"rover.start_position_m": [0, -(10**400)]}, ValueError,
         r"rover.start_position_m\[1\].*finite"),
        # A cross-field check names both fields.
        ("seed_straight", {"task.crash_tilt_rad": 0.3}, ValueError,
         "task.landed_max_tilt_rad.*task.crash_tilt_rad"),
        ("seed_straight", {"airframe.mass_kg": 10.0}, ValueError,
         "airframe.max_thrust_per_motor_n.*airframe.mass_kg"),
        # The env divides by the action bounds: they must be positive.
        ("seed_straight", {"autopilot.max_yaw_rate_radps": 0.0}, ValueError,
         r"autopilot.max_yaw_rate_radps must be in \[0.05, 6\]"),
        ("seed_straight", {"battery.capacity_wh": 5e-324}, ValueError, "battery.capacity_wh"),
        ("seed_straight", {"camera.near_clip_m": 1e300}, ValueError, "near_clip_m"),
        # A rover as fast as the autopilot's horizontal limit could never be caught.
        ("seed_straight", {"rover.speed_mps": 12.0}, ValueError,
         "rover can drive at 12 m/s.*autopilot.max_horizontal_speed_mps = 12"),
        ("seed_straight", {"rover.speed_mps": 11.0, "rover.speed_jitter_mps": 1.5}, ValueError,
         "rover can drive at 12 m/s"),
        ("randomized", {"rover.speed_mps": 9.0, "randomization.rover_speed_mps": 3.5},
         ValueError,
         r"rover can drive at 12 m/s \(rover.speed_mps \+ rover.speed_jitter_mps \+ "
         "randomization.rover_speed_mps"),
        ("seed_straight", {"rover.speed_mps": 12.5}, ValueError, r"rover.speed_mps.*\[0, 12\]"),
        # Randomisation must keep every drawable episode valid.
        ("randomized", {"rover.circle_radius_m": 190.0}, ValueError,
         "randomization.rover_trajectory_fraction.*rover.circle_radius_m must be in "
         r"\[1, 200\], got 228"),
        ("randomized", {"airframe.motor_time_constant_s": 0.4}, ValueError,
         "randomization.motor_time_constant_fraction.*airframe.motor_time_constant_s"),
        ("randomized", {"camera.principal_point_offset_px": [158.0, 0.0]}, ValueError,
         r"randomization.camera_principal_point_px.*principal_point_offset_px\[0\]"),
    ],
)
def test_bad_configuration_is_a_clear_error(scenario, overrides, error, match):
    with pytest.raises(error, match=match):
        load_config(scenario, overrides)


def test_the_rover_may_drive_up_to_12_mps_when_the_autopilot_is_faster():
    config = load_config("seed_straight", {"rover.speed_mps": 12.0,
                                           "autopilot.max_horizontal_speed_mps": 14.0})
    assert config.rover.speed_mps == 12.0
    assert load_config("straight_10").rover.speed_mps == 10.0


def test_malformed_yaml_names_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("rover: [unclosed\n")
    with pytest.raises(ValueError, match="malformed YAML in .*bad.yaml"):
        load_config(bad)
    not_mapping = tmp_path / "list.yaml"
    not_mapping.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="must hold a mapping"):
        load_config(not_mapping)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("rover:\n  speeed_mps: 2.0\n")
    with pytest.raises(ValueError, match="rover.speeed_mps.*speed_mps"):
        load_config(unknown)


def test_env_reports_config_errors_before_touching_pybullet():
    with pytest.raises(ValueError, match="unknown scenario"):
        MovingPadLandingEnv("nowhere")
    with pytest.raises(ValueError, match="rover.speed_mps"):
        MovingPadLandingEnv(overrides={"rover.speed_mps": -2.0})
    with pytest.raises(TypeError, match="EnvConfig"):
        MovingPadLandingEnv(config={"rover": {}})


def test_config_round_trips_through_a_plain_dict():
    config = load_config("figure8", {"rover.speed_mps": 1.25})
    again = load_config(config.to_dict())
    assert again == config
    assert isinstance(again, EnvConfig)
    assert SimConfig().substeps == 12


def test_every_shipped_scenario_keeps_its_randomized_episodes_valid():
    # Each config validates the extreme draws of its randomisation at load time; the
    # shipped scenarios, randomised or made so with wide ranges, stay valid.
    wide = {"randomization.enabled": True, "randomization.rover_trajectory_fraction": 0.5,
            "randomization.sensor_noise_fraction": 1.0, "randomization.drag_fraction": 1.0}
    for name in uav_land_env.available_scenarios():
        load_config(name)
        load_config(name, wide)


def test_negative_zero_is_stored_as_zero():
    # -0.0 passes ">= 0", but rng.uniform(-x, x) reads its sign: uniform(0.0, -0.0) raises.
    config = load_config("seed_straight", {"rover.speed_jitter_mps": -0.0,
                                           "faults.low_battery.initial_soc": [0.0, -0.0]})
    assert str(config.rover.speed_jitter_mps) == "0.0"
    assert str(config.faults.low_battery.initial_soc) == "(0.0, 0.0)"
