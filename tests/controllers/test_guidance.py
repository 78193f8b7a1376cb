"""Tests of the pure guidance laws against hand-computed numbers (reference config)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.guidance import (
    GuidanceConfig,
    aim_point_m,
    allowed_error_m,
    altitude_hold_mps,
    chase_velocity_mps,
    descent_velocity_mps,
    home_descent_continues,
    home_velocity_mps,
    limit_correction_mps,
    predicted_contact_error_m,
    reacquire_velocity_mps,
    touchdown_abort,
    touchdown_ready,
    yaw_rate_radps,
)

G = GuidanceConfig()
GATE_M = G.touchdown_height_m + G.touchdown_height_margin_m  # 0.3 m
#: The funnel alone: no slow-down into the gate height.
FUNNEL = dataclasses.replace(G, gate_approach_gain_per_s=0.0)
LOOKAHEAD = dataclasses.replace(G, lookahead_gain=1.0)


def test_reference_values() -> None:
    assert (G.funnel_min_error_m, G.funnel_slope) == (0.2, 0.4)
    assert (G.descent_rate_mps, G.touchdown_height_m, G.touchdown_height_margin_m) == (
        0.3, 0.2, 0.1
    )
    assert G.touchdown_max_error_m == 0.05
    assert (G.yaw_gain, G.yaw_rate_limit_radps, G.yaw_moving_speed_mps) == (0.6, 0.4, 0.15)


# -- funnel --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "height_m, expected_m",
    [(-1.0, 0.2), (0.0, 0.2), (0.3, 0.2), (0.5, 0.2), (0.6, 0.24), (1.0, 0.4), (4.0, 1.6)],
)
def test_allowed_error_has_a_floor_and_a_slope(height_m: float, expected_m: float) -> None:
    assert allowed_error_m(G, height_m) == pytest.approx(expected_m)


# -- descent gate --------------------------------------------------------------------------
@pytest.mark.parametrize("height_m", [0.31, 0.5, 1.0, 4.0])
def test_descent_outside_the_funnel_holds_height(height_m: float) -> None:
    error_m = allowed_error_m(G, height_m) + 0.01
    vz, inside = descent_velocity_mps(G, error_m, height_m)
    assert not inside
    assert vz == 0.0


def test_descent_on_the_funnel_edge_is_outside() -> None:
    vz, inside = descent_velocity_mps(G, 0.4, 1.0)  # |err| == eps_max: not strictly inside
    assert (vz, inside) == (0.0, False)


@pytest.mark.parametrize("height_m, error_m", [(4.0, 1.5), (1.0, 0.39), (0.5, 0.19), (0.31, 0.0)])
def test_descent_inside_the_funnel_at_the_descent_rate(height_m: float, error_m: float) -> None:
    vz, inside = descent_velocity_mps(FUNNEL, error_m, height_m)
    assert inside
    assert vz == pytest.approx(-0.3)


@pytest.mark.parametrize("height_m", [0.29, 0.25, 0.2, 0.1, 0.0])
@pytest.mark.parametrize("error_m", [0.0, 0.1, 0.5])
def test_below_the_gate_it_climbs_back_and_never_descends(height_m: float, error_m: float) -> None:
    vz, inside = descent_velocity_mps(G, error_m, height_m)
    assert inside is (error_m < 0.2)
    assert vz > 0.0
    assert vz == pytest.approx(G.altitude_gain_per_s * (GATE_M - height_m))


def test_far_below_the_gate_the_climb_is_limited() -> None:
    vz, _ = descent_velocity_mps(G, 0.0, -5.0)
    assert vz == pytest.approx(G.max_climb_mps)


def test_a_descent_from_high_up_stops_at_the_gate() -> None:
    height_m, dt = 2.0, 0.05
    for _ in range(400):  # 20 s, centred on the pad the whole time
        vz, _ = descent_velocity_mps(G, 0.0, height_m)
        height_m += vz * dt
    assert height_m == pytest.approx(GATE_M, abs=0.01)
    assert height_m > G.touchdown_height_m  # the feet never reached the pad


# -- touchdown criteria --------------------------------------------------------------------
@pytest.mark.parametrize(
    "error_m, height_m, ready",
    [
        (0.0, 0.0, True),
        (0.049, 0.3, True),
        (0.049, 0.2, True),
        (0.05, 0.2, False),  # error must be strictly below 0.05 m
        (0.0, 0.31, False),  # above the gate height
        (0.15, 0.2, False),  # the seed's 0.15 m tolerance is not accepted
    ],
)
def test_touchdown_ready(error_m: float, height_m: float, ready: bool) -> None:
    assert touchdown_ready(G, error_m, height_m) is ready


def test_touchdown_gate_on_relative_speed() -> None:
    assert touchdown_ready(G, 0.02, 0.3, np.array([0.1, 0.2]))  # 0.22 m/s < 0.25 m/s
    assert not touchdown_ready(G, 0.02, 0.3, np.array([0.15, 0.2]))  # exactly 0.25 m/s
    # The position criteria still come first.
    assert not touchdown_ready(G, 0.06, 0.3, np.zeros(2))
    assert not touchdown_ready(G, 0.0, 0.31, np.zeros(2))


def test_touchdown_gate_on_the_error_predicted_at_contact() -> None:
    # From 0.3 m the committed descent takes (0.3 - 0.2) / 0.3 s: a 0.2 m/s drift carries
    # the drone 6.7 cm on.
    error, drift = np.array([0.02, 0.0]), np.array([0.2, 0.0])
    assert predicted_contact_error_m(G, error, drift, 0.3) == pytest.approx(0.02 + 0.2 / 3)
    assert not touchdown_ready(G, 0.02, 0.3, drift, error)
    # The same drift toward the centre carries it across, inside the gate.
    assert touchdown_ready(G, 0.02, 0.3, -drift, error)
    assert predicted_contact_error_m(G, error, -drift, 0.3) == pytest.approx(0.2 / 3 - 0.02)
    # On the pad (h <= h_td) there is no descent left to drift over.
    assert predicted_contact_error_m(G, error, drift, 0.15) == pytest.approx(0.02)


def test_touchdown_abort_thresholds_sit_above_the_gate() -> None:
    assert not touchdown_abort(G, G.touchdown_max_error_m, G.touchdown_max_relative_speed_mps)
    assert touchdown_abort(G, 0.081, 0.0)
    assert touchdown_abort(G, 0.0, 0.41)
    assert not touchdown_abort(G, 0.08, 0.4)  # strictly above
    with pytest.raises(ValueError, match="touchdown_abort_error_m must exceed"):
        GuidanceConfig(touchdown_abort_error_m=0.05)
    with pytest.raises(ValueError, match="touchdown_abort_relative_speed_mps must exceed"):
        GuidanceConfig(touchdown_abort_relative_speed_mps=0.2)


# -- lookahead aim point -------------------------------------------------------------------
def test_reference_lookahead_is_off() -> None:
    aim, lookahead_s = aim_point_m(G, np.array([1.0, 2.0]), np.array([3.0, 0.0]), 4.0, 5.0)
    np.testing.assert_allclose(aim, [1.0, 2.0])
    assert lookahead_s == 0.0


def test_lookahead_leads_the_tag_by_its_velocity() -> None:
    aim, lookahead_s = aim_point_m(
        LOOKAHEAD, np.array([1.0, -1.0]), np.array([0.5, 0.25]), 2.2, 10.0
    )
    assert lookahead_s == pytest.approx(2.0)  # k_la (h - h_td) = 1 * (2.2 - 0.2)
    np.testing.assert_allclose(aim, [2.0, -0.5])


def test_lookahead_offset_is_clipped_to_the_fov_fraction() -> None:
    # Offset (3, 4) * 2 s = (6, 8), |10| m; limit 0.7 * 5 m = 3.5 m along the same direction.
    aim, lookahead_s = aim_point_m(LOOKAHEAD, np.zeros(2), np.array([3.0, 4.0]), 2.2, 5.0)
    assert lookahead_s == pytest.approx(2.0)
    np.testing.assert_allclose(aim, [2.1, 2.8])
    assert float(np.hypot(*aim)) == pytest.approx(0.7 * 5.0)


def test_no_lookahead_below_the_touchdown_height_or_without_a_footprint() -> None:
    aim, lookahead_s = aim_point_m(LOOKAHEAD, np.zeros(2), np.array([1.0, 0.0]), 0.1, 5.0)
    assert lookahead_s == 0.0
    np.testing.assert_allclose(aim, [0.0, 0.0])
    aim, lookahead_s = aim_point_m(LOOKAHEAD, np.zeros(2), np.array([1.0, 0.0]), 2.2, 0.0)
    assert lookahead_s == pytest.approx(2.0)
    np.testing.assert_allclose(aim, [0.0, 0.0])


# -- yaw -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "drone_yaw_rad, velocity, expected",
    [
        (0.0, (1.0, 0.1), 0.6 * math.atan2(0.1, 1.0)),  # small error: gain 0.6
        (0.5, (1.0, 0.0), -0.3),  # nose left of the velocity: turn right
        (0.0, (0.0, 1.0), 0.4),  # pi/2 error clipped at +0.4
        (0.0, (0.0, -1.0), -0.4),
        (3.0, (math.cos(-3.0), math.sin(-3.0)), 0.6 * (2 * math.pi - 6.0)),  # wraps through pi
    ],
)
def test_yaw_rate_aligns_with_the_rover_velocity(
    drone_yaw_rad: float, velocity: tuple[float, float], expected: float
) -> None:
    rate = yaw_rate_radps(G, drone_yaw_rad, np.array(velocity), tag_yaw_rad=-1.0)
    assert rate == pytest.approx(expected)


def test_yaw_rate_uses_the_tag_yaw_when_the_rover_is_stopped() -> None:
    slow = np.array([0.1, 0.1])  # 0.14 m/s < 0.15 m/s
    assert yaw_rate_radps(G, 0.0, slow, tag_yaw_rad=0.2) == pytest.approx(0.12)
    assert yaw_rate_radps(G, 0.0, slow, tag_yaw_rad=-2.0) == pytest.approx(-0.4)
    assert yaw_rate_radps(G, 1.0, np.array([0.15, 0.0]), tag_yaw_rad=1.0) == 0.0


def test_yaw_rate_is_zero_without_velocity_or_tag() -> None:
    assert yaw_rate_radps(G, 1.0, np.zeros(2), tag_yaw_rad=None) == 0.0
    assert yaw_rate_radps(G, -2.0, np.array([0.1, 0.0]), tag_yaw_rad=None) == 0.0


# -- correction limit ----------------------------------------------------------------------
def test_large_corrections_are_capped_by_height() -> None:
    v_tag = np.array([1.0, 0.0])
    # At 1 m the cap is 0.3 + 0.6 * 1 = 0.9 m/s; a correction (3, 4) keeps its direction.
    command = limit_correction_mps(G, v_tag + np.array([3.0, 4.0]), v_tag, 1.0)
    np.testing.assert_allclose(command - v_tag, [0.54, 0.72])
    # At 3 m the cap is 2.1 m/s.
    command = limit_correction_mps(G, np.array([5.0, 0.0]), v_tag, 3.0)
    np.testing.assert_allclose(command, [3.1, 0.0])
    # On or below the pad only the 0.3 m/s base is left.
    command = limit_correction_mps(G, np.array([5.0, 0.0]), v_tag, -0.5)
    np.testing.assert_allclose(command, [1.3, 0.0])


def test_small_corrections_are_untouched() -> None:
    v_tag = np.array([0.5, -0.5])
    command = np.array([0.7, -0.4])  # |correction| = 0.22 m/s < 0.3 m/s
    np.testing.assert_array_equal(limit_correction_mps(G, command, v_tag, 0.0), command)
    command = np.array([1.2, 0.1])  # 0.92 m/s < 0.3 + 0.6 * 2 = 1.5 m/s
    np.testing.assert_allclose(limit_correction_mps(G, command, v_tag, 2.0), command)


# -- chase, altitude, home -----------------------------------------------------------------
def test_chase_feeds_the_rover_velocity_forward_plus_a_gain() -> None:
    command = chase_velocity_mps(G, np.array([1.0, 1.0]), np.array([3.0, 0.0]),
                                 np.array([0.5, 0.2]))
    np.testing.assert_allclose(command, [0.5 + 0.6 * 2.0, 0.2 - 0.6 * 1.0])
    # On top of the rover the command is its velocity.
    command = chase_velocity_mps(G, np.array([3.0, 0.0]), np.array([3.0, 0.0]),
                                 np.array([0.5, 0.2]))
    np.testing.assert_allclose(command, [0.5, 0.2])


def test_chase_speed_is_capped() -> None:
    command = chase_velocity_mps(G, np.zeros(2), np.array([30.0, 40.0]), np.zeros(2))
    np.testing.assert_allclose(command, [6.6, 8.8])  # (18, 24) scaled to 11 m/s
    assert float(np.hypot(*command)) == pytest.approx(11.0)


@pytest.mark.parametrize(
    "altitude_m, expected", [(4.0, 0.0), (3.5, 0.5), (0.0, 2.0), (4.4, -0.4), (10.0, -1.0)]
)
def test_altitude_hold(altitude_m: float, expected: float) -> None:
    assert altitude_hold_mps(G, altitude_m, 4.0) == pytest.approx(expected)


def test_reacquire_climbs_below_the_target_altitude() -> None:
    assert reacquire_velocity_mps(G, 1.0) == 0.5
    assert reacquire_velocity_mps(G, 4.0) == 0.0


def test_home_descends_only_within_the_landing_radius() -> None:
    home = np.zeros(2)
    near = home_velocity_mps(G, np.array([0.3, 0.0, 4.0]), home)
    np.testing.assert_allclose(near, [-0.18, 0.0, -0.7])
    far = home_velocity_mps(G, np.array([3.0, 4.0, 2.0]), home)
    np.testing.assert_allclose(far, [-1.8, -2.4, 2.0])  # climbs back to 4 m, at most 2 m/s
    edge = home_velocity_mps(G, np.array([0.5, 0.0, 4.0]), home)  # radius is strict
    np.testing.assert_allclose(edge, [-0.3, 0.0, 0.0])


def test_home_descent_once_begun_goes_on_to_the_exit_radius() -> None:
    # Entering needs 0.5 m; a descent under way stops only beyond 1.0 m, so estimate noise
    # at the edge does not send the drone back up to the target altitude.
    assert not home_descent_continues(G, 0.7, descending=False)
    assert home_descent_continues(G, 0.4, descending=False)
    assert home_descent_continues(G, 0.7, descending=True)
    assert not home_descent_continues(G, 1.0, descending=True)  # strict, as the entry
    drone, home = np.array([0.7, 0.0, 3.0]), np.zeros(2)
    np.testing.assert_allclose(home_velocity_mps(G, drone, home, descending=True),
                               [-0.42, 0.0, -0.7])
    np.testing.assert_allclose(home_velocity_mps(G, drone, home, descending=False),
                               [-0.42, 0.0, 1.0])  # holds: climbs back toward 4 m


def test_home_exit_radius_below_the_landing_radius_is_refused() -> None:
    with pytest.raises(ValueError, match="home_landing_exit_radius_m"):
        GuidanceConfig(home_landing_radius_m=0.5, home_landing_exit_radius_m=0.4)


# -- configuration -------------------------------------------------------------------------
POSITIVE_FIELDS = ["altitude_gain_per_s", "max_climb_mps", "descent_rate_mps",
                   "touchdown_height_m", "touchdown_max_error_m", "funnel_min_error_m",
                   "home_landing_radius_m", "correction_speed_base_mps",
                   "touchdown_max_relative_speed_mps", "touchdown_abort_error_m",
                   "touchdown_abort_relative_speed_mps"]


@pytest.mark.parametrize("field", POSITIVE_FIELDS)
@pytest.mark.parametrize("value", [0.0, -0.1])
def test_config_rejects_non_positive_values(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"guidance\.{field} must be in \(0, inf\]"):
        GuidanceConfig(**{field: value})


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("target_altitude_m", 0.5, r"guidance\.target_altitude_m must be in \[1, 25\], got 0\.5"),
        ("lookahead_fov_fraction", 1.5, r"guidance\.lookahead_fov_fraction must be in \[0, 1\]"),
        ("funnel_slope", -0.1, r"guidance\.funnel_slope must be in \[0, 100\]"),
        ("yaw_rate_limit_radps", math.nan, r"guidance\.yaw_rate_limit_radps must be finite"),
        ("descent_rate_mps", math.inf, r"guidance\.descent_rate_mps must be finite"),
    ],
)
def test_config_rejects_out_of_range_values(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GuidanceConfig(**{field: value})


def test_descent_rate_grows_with_height_up_to_its_cap_and_never_below_the_base():
    g = GuidanceConfig(descent_rate_mps=0.3, descent_rate_per_m=0.4, max_descent_rate_mps=1.0,
                       gate_approach_gain_per_s=0.0)
    gate = g.touchdown_height_m + g.touchdown_height_margin_m
    assert descent_velocity_mps(g, 0.0, gate + 1.0) == (pytest.approx(-0.7), True)
    assert descent_velocity_mps(g, 0.0, gate + 5.0) == (pytest.approx(-1.0), True)
    assert descent_velocity_mps(g, 0.0, gate) == (pytest.approx(-0.3), True)
    # Outside the funnel it holds, however high.
    assert descent_velocity_mps(g, 5.0, gate + 1.0) == (0.0, False)
    # A cap below the base rate never slows the base descent.
    slow_cap = GuidanceConfig(descent_rate_mps=0.3, descent_rate_per_m=0.4,
                              max_descent_rate_mps=0.1, gate_approach_gain_per_s=0.0)
    assert descent_velocity_mps(slow_cap, 0.0, gate + 1.0) == (pytest.approx(-0.3), True)
    # The default (no per-metre term) is the reference's constant 0.3 m/s.
    assert descent_velocity_mps(GuidanceConfig(), 0.0, gate + 3.0) == (pytest.approx(-0.3), True)


@pytest.mark.parametrize("above_gate_m, rate_mps", [(1.0, 0.3), (0.125, 0.3), (0.1, 0.25),
                                                    (0.05, 0.15), (0.0, 0.05)])
def test_the_descent_slows_into_the_gate(above_gate_m: float, rate_mps: float) -> None:
    # min(0.3, 0.05 + 2 (h - h_gate)): full rate down to 12.5 cm above the gate.
    vz, inside = descent_velocity_mps(G, 0.0, GATE_M + above_gate_m)
    assert inside and vz == pytest.approx(-rate_mps)


def test_slowing_into_the_gate_takes_away_the_overshoot() -> None:
    # A first-order vertical response (0.3 s lag) to the commanded rate: at full rate into
    # the gate the height dips 6 cm below it, slowed down half that.
    def lowest(config: GuidanceConfig) -> float:
        height_m, vz_mps, dt = GATE_M + 0.5, -0.3, 0.05
        low = height_m
        for _ in range(200):
            command, _ = descent_velocity_mps(config, 0.0, height_m)
            vz_mps += dt / 0.3 * (command - vz_mps)
            height_m += vz_mps * dt
            low = min(low, height_m)
        return GATE_M - low
    assert lowest(FUNNEL) > 0.055
    assert lowest(G) < 0.035
