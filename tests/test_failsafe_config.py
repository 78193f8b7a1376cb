"""Fail-safe configuration input (issue 14): a config that loads never fails later, no
input silently changes the run, and every bad input is a named error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uav_land_env.config import MAX_LIST_LENGTH, MAX_NESTING_DEPTH, load_config
from uav_land_env.env import MovingPadLandingEnv
from uav_land_env.sensors.calibration import fitted_tag_model


# ------------------------------------------------------- 1. validated once, at load time
def test_a_lens_that_folds_the_image_fails_at_load_naming_the_field() -> None:
    # It used to load, then fail only when an rgb env built its camera, unprefixed.
    with pytest.raises(ValueError, match=r"camera_effects\.k2 = -0\.03 fold the image"):
        load_config("seed_straight", {"camera_effects.k2": -0.03})


def test_a_lens_that_folds_a_drawn_camera_fails_at_load() -> None:
    # Nominally fine, but a 20 % shorter focal length widens the view past the fold.
    overrides = {"camera_effects.k1": -0.065,
                 "randomization.camera_focal_length_fraction": 0.2}
    load_config("seed_straight", {"camera_effects.k1": -0.065})
    with pytest.raises(ValueError, match=r"low end.*camera_focal_length_fraction.*"
                                         r"camera_effects\.k1 = -0\.065"):
        load_config("randomized", overrides)


def test_a_mild_lens_still_builds_an_rgb_env() -> None:
    env = MovingPadLandingEnv(overrides={"camera_effects.k1": -0.04}, obs_mode="rgb")
    obs, _ = env.reset(seed=0)
    assert obs["camera_image"].shape[:2] == (480, 640)
    env.close()


# ------------------------------------------------------------- 2. no silent change
def test_a_section_override_merges_into_the_scenario() -> None:
    section = {"speed_mps": 2.0}
    config = load_config("circle", {"rover": section, "rover.circle_radius_m": 15.0})
    assert config.rover.trajectory == "circle"  # was silently "straight"
    assert (config.rover.speed_mps, config.rover.circle_radius_m) == (2.0, 15.0)
    assert config.rover.start_position_m == (5.0, 5.0)
    assert section == {"speed_mps": 2.0}  # the caller's mapping is not changed


@pytest.mark.parametrize("overrides", [
    {"faults.gps_bias_jump": {"magnitude_m": 5.0}},
    {"faults": {"gps_bias_jump": {"magnitude_m": 5.0}}},
])
def test_a_nested_section_override_keeps_the_other_keys(overrides: dict) -> None:
    jump = load_config("gps_degraded", overrides).faults.gps_bias_jump
    assert jump.magnitude_m == 5.0
    assert jump.rate_per_min == 3.0  # was silently 0: the fault was off
    assert jump.time_range_s == (3.0, 40.0)


def test_a_section_override_still_names_unknown_keys() -> None:
    with pytest.raises(ValueError, match="rover.sped_mps.*speed_mps"):
        load_config("circle", {"rover": {"sped_mps": 2.0}})


def test_a_tag_model_section_changes_the_fitted_model(tmp_path: Path) -> None:
    fitted = fitted_tag_model()
    path = tmp_path / "noisy.yaml"
    path.write_text("tag_model:\n  pixel_noise_px: 0.7\n")
    for config in (load_config(path),
                   load_config("seed_straight", {"tag_model.pixel_noise_px": 0.7})):
        assert config.tag_model.pixel_noise_px == 0.7
        # The rest is the fit against the detector, not the class's guesses.
        assert config.tag_model.min_edge_px == fitted.min_edge_px
        assert config.tag_model.lateral_noise_gain == fitted.lateral_noise_gain


def test_duplicate_yaml_keys_name_the_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "twice.yaml"
    path.write_text("rover:\n  trajectory: circle\ntask:\n  start: ground\n"
                    "rover:\n  speed_mps: 1.0\n")
    with pytest.raises(ValueError, match=r"twice\.yaml.*duplicate key 'rover' \(first at "
                                         r"line 1\)(.|\n)*line 5"):
        load_config(path)
    nested = tmp_path / "nested.yaml"
    nested.write_text("rover:\n  speed_mps: 1.0\n  speed_mps: 2.0\n")
    with pytest.raises(ValueError, match=r"nested\.yaml.*duplicate key 'speed_mps'"):
        load_config(nested)


def test_yaml_merge_keys_may_be_overridden(tmp_path: Path) -> None:
    # "<<: *anchor" then a key of the anchor is an override, not a duplicate.
    path = tmp_path / "anchors.yaml"
    path.write_text("rover: &r {speed_mps: 1.0, trajectory: circle}\n"
                    "wind:\n  <<: {mean_speed_mps: 1.0, gust_duration_s: 2.0}\n"
                    "  mean_speed_mps: 2.0\n")
    config = load_config(path)
    assert (config.wind.mean_speed_mps, config.wind.gust_duration_s) == (2.0, 2.0)


@pytest.mark.parametrize("text", ["", "\n\n", "# nothing here yet\n", "---\n"])
def test_an_empty_scenario_file_names_the_file(tmp_path: Path, text: str) -> None:
    path = tmp_path / "blank.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"blank\.yaml is empty"):
        load_config(path)


# ------------------------------------------------------------ 3. named errors
def test_a_binary_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "image.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    with pytest.raises(ValueError, match=r"image\.yaml is not a UTF-8 YAML text file"):
        load_config(path)


@pytest.mark.parametrize("body", [
    "{a: " * 2000 + "1" + "}" * 2000,
    "[" * 2000 + "]" * 2000,
])
def test_deep_yaml_nesting_is_a_named_error(tmp_path: Path, body: str) -> None:
    path = tmp_path / "deep.yaml"
    path.write_text(f"rover: {body}\n")
    with pytest.raises(ValueError, match=rf"deep\.yaml.*nested deeper than "
                                         rf"{MAX_NESTING_DEPTH} levels"):
        load_config(path)


def test_deep_mapping_nesting_is_a_named_error() -> None:
    deep: dict = {}
    inner = deep
    for _ in range(2000):
        inner["a"] = {}
        inner = inner["a"]
    with pytest.raises(ValueError, match=f"nested deeper than {MAX_NESTING_DEPTH} levels"):
        load_config({"rover": deep})


@pytest.mark.parametrize("overrides", [[("rover.speed_mps", 2.0)], "rover.speed_mps=2", 3])
def test_overrides_must_be_a_mapping(overrides) -> None:
    with pytest.raises(TypeError, match="overrides must be a mapping"):
        load_config("seed_straight", overrides)


def test_numpy_scalars_are_numbers() -> None:
    config = load_config("seed_straight", {
        "rover.speed_mps": np.float32(2.0), "sim.solver_iterations": np.int64(12),
        "rover.start_position_m": [np.float64(1.0), np.int32(2)],
        "bundle.tag_ids": np.array([23, 11, 19]),
    })
    assert config.rover.speed_mps == 2.0 and type(config.rover.speed_mps) is float
    assert config.sim.solver_iterations == 12 and type(config.sim.solver_iterations) is int
    assert config.rover.start_position_m == (1.0, 2.0)
    assert config.bundle.tag_ids == (23, 11, 19)
    assert config == load_config(config.to_dict())
    # Still not numbers: bools (numpy's too), and a float where an integer is needed.
    with pytest.raises(TypeError, match="rover.speed_mps must be a number"):
        load_config("seed_straight", {"rover.speed_mps": np.True_})
    with pytest.raises(TypeError, match="sim.solver_iterations must be an integer"):
        load_config("seed_straight", {"sim.solver_iterations": np.float64(12.0)})


def test_yaml_exponents_without_a_dot_are_numbers(tmp_path: Path) -> None:
    path = tmp_path / "exponents.yaml"
    path.write_text("rover:\n  speed_mps: 1e0\n  speed_jitter_mps: 25E-2\n"
                    "  start_position_m: [+5e0, 5.0e+0]\n")
    rover = load_config(path).rover
    assert (rover.speed_mps, rover.speed_jitter_mps) == (1.0, 0.25)
    assert rover.start_position_m == (5.0, 5.0)
    path.write_text("description: 1e0\n")  # a number where text is wanted is still refused
    with pytest.raises(TypeError, match="description must be a string, got 1.0"):
        load_config(path)


def test_long_lists_are_refused_with_the_maximum() -> None:
    def windows(n: int) -> dict:
        return {"faults.gps_dropout.windows": [{"start_s": float(i), "duration_s": 0.5}
                                               for i in range(n)]}

    assert len(load_config("seed_straight", windows(MAX_LIST_LENGTH))
               .faults.gps_dropout.windows) == MAX_LIST_LENGTH
    with pytest.raises(ValueError, match=rf"faults\.gps_dropout\.windows must have at most "
                                         rf"{MAX_LIST_LENGTH} elements, got 20000"):
        load_config("seed_straight", windows(20_000))
