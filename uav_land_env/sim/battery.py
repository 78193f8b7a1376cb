"""Battery state of charge, drained by the power the rotors need for their thrust.

Rotor power follows momentum theory, ``P = k T^1.5`` per rotor, calibrated so that the
nominal airframe hovering draws ``hover_power_w`` (about 220 W for an x500 on 4S), plus a
constant avionics load. State of charge is the remaining fraction of usable energy.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_land_env.validation import check_range


@dataclass(frozen=True)
class BatteryConfig:
    """Battery parameters (defaults: 4S 5000 mAh, about 20 min of hover).

    Attributes:
        capacity_wh: usable energy when full.
        initial_soc: state of charge at the start of an episode, in [0, 1].
        hover_power_w: electrical power to hover the nominal airframe.
        avionics_power_w: constant draw of flight controller, companion computer, camera.
        drain_multiplier: scales the drain (a worn pack or a fault drains faster).
    """

    capacity_wh: float = 74.0
    initial_soc: float = 1.0
    hover_power_w: float = 220.0
    avionics_power_w: float = 10.0
    drain_multiplier: float = 1.0

    def __post_init__(self) -> None:
        # From a tiny racing pack to a heavy-lift one; the drain divides by the capacity.
        check_range("battery.capacity_wh", self.capacity_wh, 0.1, 10000.0)
        check_range("battery.initial_soc", self.initial_soc, 0.0, 1.0)
        check_range("battery.hover_power_w", self.hover_power_w, 1.0, 100000.0)
        check_range("battery.avionics_power_w", self.avionics_power_w, 0.0, 1000.0)
        check_range("battery.drain_multiplier", self.drain_multiplier, 0.0, 1000.0)


class Battery:
    """Energy bookkeeping for one episode."""

    def __init__(self, config: BatteryConfig, hover_thrust_n: float) -> None:
        self.config = config
        per_motor_hover_n = hover_thrust_n / 4.0
        self._k_w_per_n15 = (config.hover_power_w / 4.0) / per_motor_hover_n**1.5
        self._capacity_j = config.capacity_wh * 3600.0
        self.reset()

    def reset(self, initial_soc: float | None = None) -> None:
        """Refill to ``initial_soc`` (the configured one by default)."""
        soc = self.config.initial_soc if initial_soc is None else initial_soc
        self.energy_j = soc * self._capacity_j
        self.power_w = 0.0
        # A fault's extra drain (``fast_drain``), on top of the configured multiplier.
        self.fault_drain_multiplier = 1.0

    @property
    def soc(self) -> float:
        """State of charge in [0, 1]."""
        return max(0.0, self.energy_j / self._capacity_j)

    def drain(self, motor_thrusts_n: list[float], dt_s: float) -> None:
        """Remove the energy used over ``dt_s`` at the given motor thrusts."""
        rotor_w = sum(max(t, 0.0) ** 1.5 for t in motor_thrusts_n) * self._k_w_per_n15
        self.power_w = rotor_w + self.config.avionics_power_w
        multiplier = self.config.drain_multiplier * self.fault_drain_multiplier
        self.energy_j = max(0.0, self.energy_j - self.power_w * multiplier * dt_s)
