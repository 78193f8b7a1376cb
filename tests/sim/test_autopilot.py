"""The PX4-like autopilot flying the simulated airframe (no noise, no wind)."""

import math

import numpy as np
import pytest

from uav_land_env.config import load_config
from uav_land_env.frames import yaw_from_quat
from uav_land_env.sim.autopilot import AutopilotConfig, FlightMode
from uav_land_env.sim.simulation import Simulation

NO_DRIFT = {
    "sensors.drone_odometry.position_drift_m": 0.0,
    "sensors.drone_odometry.vertical_drift_m": 0.0,
}


@pytest.fixture
def sim():
    simulation = Simulation(load_config("seed_straight", NO_DRIFT))
    simulation.reset_rover(np.random.default_rng(0), 60.0)
    yield simulation
    simulation.close()


def fly(sim, seconds, velocity=(0.0, 0.0, 0.0), yaw_rate=0.0, stream=True, soc=1.0):
    """Stream a setpoint for ``seconds``; return the drone positions and velocities."""
    positions, velocities = [], []
    for _ in range(round(seconds / sim.control_dt_s)):
        if stream:
            sim.autopilot.receive_setpoint(sim.time_s, velocity, yaw_rate)
        sim.autopilot.update_mode(sim.time_s, soc)
        sim.advance()
        positions.append(sim.drone_position_m)
        velocities.append(sim.drone_velocity_mps)
    return np.array(positions), np.array(velocities)


def test_hover_holds_position_within_5cm_for_10s(sim):
    sim.reset_drone((0.0, 0.0, 5.0), 0.3, (0.0, 0.0, 0.0), airborne=True)
    positions, _ = fly(sim, 10.0)
    assert np.abs(positions - [0.0, 0.0, 5.0]).max() < 0.05


def test_hover_in_hold_mode_after_a_disturbance(sim):
    # Start with a 1 m/s drift: HOLD captures the position and brings it back.
    sim.reset_drone((0.0, 0.0, 5.0), 0.0, (1.0, 0.0, 0.0), airborne=True)
    sim.autopilot.command(FlightMode.HOLD)
    positions, velocities = fly(sim, 10.0, stream=False)
    assert np.linalg.norm(velocities[-1]) < 0.05
    assert np.ptp(positions[-40:], axis=0).max() < 0.05


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, 1.0), (-0.6, 0.8)])
def test_velocity_step_response(direction):
    simulation = Simulation(load_config("seed_straight", NO_DRIFT))
    simulation.reset_rover(np.random.default_rng(0), 60.0)
    simulation.reset_drone((0.0, 0.0, 5.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    # Use single physics steps per sample for a precise rise time.
    simulation.substeps = 1
    target = 2.0 * np.array(direction)
    speeds = []
    for _ in range(int(5.0 * 240)):
        simulation.autopilot.receive_setpoint(simulation.time_s, (*target, 0.0), 0.0)
        simulation.autopilot.update_mode(simulation.time_s, 1.0)
        simulation.advance()
        speeds.append(np.dot(simulation.drone_velocity_mps[:2], direction))
    simulation.close()
    speeds = np.array(speeds)
    t90 = (np.argmax(speeds >= 0.9 * 2.0) + 1) / 240.0
    overshoot = (speeds.max() - 2.0) / 2.0
    assert t90 < 1.5
    assert overshoot < 0.15
    assert abs(speeds[-1] - 2.0) < 0.05


def test_vertical_speed_limits(sim):
    sim.reset_drone((0.0, 0.0, 10.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    _, up = fly(sim, 3.0, velocity=(0.0, 0.0, 10.0))
    assert up[-1][2] == pytest.approx(3.0, abs=0.1)  # MPC_Z_VEL_MAX_UP
    _, down = fly(sim, 4.0, velocity=(0.0, 0.0, -10.0))
    assert down[-1][2] == pytest.approx(-1.5, abs=0.1)  # MPC_Z_VEL_MAX_DN


def test_yaw_rate_is_counter_clockwise_positive(sim):
    sim.reset_drone((0.0, 0.0, 5.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    fly(sim, 2.0, yaw_rate=0.5)
    assert yaw_from_quat(sim.drone_quaternion_xyzw) == pytest.approx(1.0, abs=0.08)


def test_offboard_entry_needs_a_streamed_setpoint(sim):
    sim.reset_drone((0.0, 0.0, 0.202), 0.0, (0.0, 0.0, 0.0), airborne=False)
    ap = sim.autopilot
    assert ap.mode == FlightMode.DISARMED and not ap.armed
    fly(sim, 2.0, stream=False)  # no stream: stays on the ground, disarmed
    assert ap.mode == FlightMode.DISARMED
    assert sim.drone_position_m[2] < 0.25
    entry = ap.config.offboard_entry_s
    fly(sim, entry - 0.1, velocity=(0.0, 0.0, 1.0))
    assert ap.mode == FlightMode.DISARMED  # not yet: the stream is too short
    fly(sim, 0.15, velocity=(0.0, 0.0, 1.0))
    assert ap.mode == FlightMode.OFFBOARD and ap.armed
    fly(sim, 2.0, velocity=(0.0, 0.0, 1.0))
    assert sim.drone_position_m[2] > 1.2  # it took off


def test_horizontal_setpoints_wait_for_takeoff(sim):
    # PX4 applies no horizontal or yaw correction before the vehicle is clear of the
    # ground: a full sideways command at arming must neither tilt nor slide it.
    sim.reset_drone((0.0, 0.0, 0.202), 0.0, (0.0, 0.0, 0.0), airborne=False)
    ap = sim.autopilot
    fly(sim, ap.config.offboard_entry_s + 0.5, velocity=(12.0, 0.0, 0.0), yaw_rate=1.0)
    assert ap.mode == FlightMode.OFFBOARD and ap.armed
    assert sim.tilt_rad() < math.radians(2.0)
    assert np.hypot(*sim.drone_position_m[:2]) < 0.02
    assert abs(yaw_from_quat(sim.drone_quaternion_xyzw)) < 0.02
    # Climbing with the same sideways command: level until clear, then it goes sideways.
    positions, velocities = fly(sim, 3.0, velocity=(3.0, 0.0, 1.0))
    low = positions[:, 2] < 0.202 + ap.config.takeoff_clearance_m - 0.05
    assert low.any() and np.abs(positions[low, 0]).max() < 0.05
    assert velocities[-1][0] == pytest.approx(3.0, abs=0.3)
    assert sim.tilt_rad() < math.radians(45.0)


def test_takeoff_clearance_is_validated():
    with pytest.raises(ValueError, match="takeoff_clearance_m"):
        AutopilotConfig(takeoff_clearance_m=-1.0)


def test_link_loss_falls_back_to_hold_and_resumes(sim):
    sim.reset_drone((0.0, 0.0, 5.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    ap = sim.autopilot
    fly(sim, 2.0, velocity=(1.0, 0.0, 0.0))
    timeout = ap.config.offboard_loss_timeout_s
    fly(sim, timeout - 0.1, stream=False)
    assert ap.mode == FlightMode.OFFBOARD  # within COM_OF_LOSS_T it keeps the last setpoint
    positions, velocities = fly(sim, 5.0, stream=False)
    assert ap.mode == FlightMode.HOLD
    assert ap.failsafe_reason == "offboard_loss"
    assert np.linalg.norm(velocities[-1]) < 0.1  # holding, not drifting
    fly(sim, ap.config.offboard_entry_s + 0.1, velocity=(0.0, 1.0, 0.0))
    assert ap.mode == FlightMode.OFFBOARD  # the stream came back
    _, velocities = fly(sim, 2.0, velocity=(0.0, 1.0, 0.0))
    assert velocities[-1][1] == pytest.approx(1.0, abs=0.1)


def test_land_mode_descends_and_disarms_on_touchdown(sim):
    sim.reset_drone((-3.0, -3.0, 3.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    ap = sim.autopilot
    ap.command(FlightMode.LAND)
    _, velocities = fly(sim, 2.5, stream=False)
    assert velocities[-1][2] == pytest.approx(-ap.config.land_speed_mps, abs=0.08)
    fly(sim, 6.0, stream=False)
    assert not ap.armed and ap.mode == FlightMode.DISARMED
    assert sim.drone_position_m[2] < 0.25
    assert np.hypot(sim.drone_position_m[0] + 3.0, sim.drone_position_m[1] + 3.0) < 0.1


def test_rtl_returns_home_and_lands(sim):
    sim.reset_drone((8.0, -6.0, 4.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    ap = sim.autopilot
    ap.command(FlightMode.RTL)
    fly(sim, 40.0, stream=False)
    assert not ap.armed
    assert np.hypot(*sim.drone_position_m[:2]) < 0.3
    assert sim.drone_position_m[2] < 0.25


def test_low_battery_triggers_rtl_then_land(sim):
    sim.reset_drone((5.0, 0.0, 4.0), 0.0, (0.0, 0.0, 0.0), airborne=True)
    ap = sim.autopilot
    fly(sim, 0.2, soc=ap.config.battery_rtl_soc - 0.01)
    assert ap.mode == FlightMode.RTL and ap.failsafe_reason == "battery_critical"
    fly(sim, 0.2, soc=ap.config.battery_land_soc - 0.01)
    assert ap.mode == FlightMode.LAND and ap.failsafe_reason == "battery_emergency"


def test_autopilot_config_errors_name_the_field():
    with pytest.raises(ValueError, match="autopilot.max_tilt_rad"):
        AutopilotConfig(max_tilt_rad=2.0)
    with pytest.raises(ValueError, match="offboard_loss_action"):
        AutopilotConfig(offboard_loss_action="panic")
    with pytest.raises(ValueError, match="battery_land_soc"):
        AutopilotConfig(battery_rtl_soc=0.05, battery_land_soc=0.1)
    assert math.isclose(AutopilotConfig().max_tilt_rad, math.radians(45))
