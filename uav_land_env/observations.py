"""Observation spaces and the packing of observations.

Every observation is a ``Dict`` of float32 ``Box`` entries. Values are assembled into one
flat vector, clipped into the bounds once, and handed out as views, which is both cheap
and a guarantee that an observation is always inside its space.

``obs_mode="sensors"`` (what the onboard stack has)

=============================  =====  ========================================================
key                            shape  meaning (ENU world, FLU body, SI units)
=============================  =====  ========================================================
drone_position_m               3      autopilot estimate of the drone position (drifts)
drone_velocity_mps             3      autopilot estimate of the drone velocity
drone_quaternion_xyzw          4      autopilot estimate of the attitude, body FLU -> ENU
drone_angular_velocity_radps   3      body rates (FLU)
autopilot_armed                1      1 when armed
autopilot_mode                 5      one-hot DISARMED, OFFBOARD, HOLD, LAND, RTL
battery_soc                    1      state of charge in [0, 1]
rover_gps_position_m           2      newest rover GPS fix (x, y)
rover_gps_age_s                1      age of that fix (60 = never received)
rover_gps_new                  1      1 on the first observation after a new fix
rover_odom_velocity_mps        2      newest wheel odometry, rover body (forward, left)
rover_odom_age_s / _new        1/1    as for GPS
rover_imu_yaw_rate_radps       1      newest rover IMU yaw rate (CCW positive)
rover_imu_age_s / _new         1/1    as for GPS
tag_*                          ...    the tag block, see ``uav_land_env.sensors.tag_block``
=============================  =====  ========================================================

``obs_mode="state"`` (privileged truth, for debugging and state-based RL)

=============================  =====  ========================================================
drone_position_m               3      true drone position
drone_velocity_mps             3      true drone velocity
drone_quaternion_xyzw          4      true attitude
drone_angular_velocity_radps   3      true body rates (FLU)
rover_position_m               3      landing point (pad origin) position
rover_velocity_mps             3      rover velocity
rover_yaw_rad                  1      rover heading
rover_yaw_rate_radps           1      rover yaw rate
relative_position_m            3      landing point minus drone position
relative_velocity_mps          3      rover velocity minus drone velocity
autopilot_armed, autopilot_mode, battery_soc   as above
=============================  =====  ========================================================
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from uav_land_env.sensors.navigation import MAX_AGE_S
from uav_land_env.sensors.tag_block import TAG_BLOCK_SPACES

MAX_POSITION_M = 5000.0
MAX_SPEED_MPS = 50.0
MAX_RATE_RADPS = 50.0
PI32 = float(np.float32(math.pi))

_DRONE = {
    "drone_position_m": ((3,), -MAX_POSITION_M, MAX_POSITION_M),
    "drone_velocity_mps": ((3,), -MAX_SPEED_MPS, MAX_SPEED_MPS),
    "drone_quaternion_xyzw": ((4,), -1.0, 1.0),
    "drone_angular_velocity_radps": ((3,), -MAX_RATE_RADPS, MAX_RATE_RADPS),
}
_STATUS = {
    "autopilot_armed": ((1,), 0.0, 1.0),
    "autopilot_mode": ((5,), 0.0, 1.0),
    "battery_soc": ((1,), 0.0, 1.0),
}
_ROVER_SENSORS = {
    "rover_gps_position_m": ((2,), -MAX_POSITION_M, MAX_POSITION_M),
    "rover_gps_age_s": ((1,), 0.0, MAX_AGE_S),
    "rover_gps_new": ((1,), 0.0, 1.0),
    "rover_odom_velocity_mps": ((2,), -MAX_SPEED_MPS, MAX_SPEED_MPS),
    "rover_odom_age_s": ((1,), 0.0, MAX_AGE_S),
    "rover_odom_new": ((1,), 0.0, 1.0),
    "rover_imu_yaw_rate_radps": ((1,), -MAX_RATE_RADPS, MAX_RATE_RADPS),
    "rover_imu_age_s": ((1,), 0.0, MAX_AGE_S),
    "rover_imu_new": ((1,), 0.0, 1.0),
}
_ROVER_TRUTH = {
    "rover_position_m": ((3,), -MAX_POSITION_M, MAX_POSITION_M),
    "rover_velocity_mps": ((3,), -MAX_SPEED_MPS, MAX_SPEED_MPS),
    "rover_yaw_rad": ((1,), -PI32, PI32),
    "rover_yaw_rate_radps": ((1,), -MAX_RATE_RADPS, MAX_RATE_RADPS),
    "relative_position_m": ((3,), -MAX_POSITION_M, MAX_POSITION_M),
    "relative_velocity_mps": ((3,), -2 * MAX_SPEED_MPS, 2 * MAX_SPEED_MPS),
}

OBSERVATION_LAYOUTS: dict[str, dict[str, tuple[tuple[int, ...], float, float]]] = {
    "state": {**_DRONE, **_ROVER_TRUTH, **_STATUS},
    "sensors": {**_DRONE, **_STATUS, **_ROVER_SENSORS, **TAG_BLOCK_SPACES},
}
#: ``rgb`` is the ``sensors`` layout plus the camera image (added by the env).
OBS_MODES = (*OBSERVATION_LAYOUTS, "rgb")


class ObservationPacker:
    """Packs named values into one clipped float32 buffer and returns a dict of views."""

    def __init__(self, obs_mode: str) -> None:
        layout = OBSERVATION_LAYOUTS[obs_mode]
        self.keys = tuple(layout)
        self.space = spaces.Dict(
            {
                key: spaces.Box(low, high, shape, dtype=np.float32)
                for key, (shape, low, high) in layout.items()
            }
        )
        self._slices: dict[str, slice] = {}
        lows, highs = [], []
        offset = 0
        for key, (shape, low, high) in layout.items():
            self._slices[key] = slice(offset, offset + shape[0])
            offset += shape[0]
            lows.extend([low] * shape[0])
            highs.extend([high] * shape[0])
        self.size = offset
        self._low = np.array(lows, dtype=np.float32)
        self._high = np.array(highs, dtype=np.float32)

    def pack(self, values: dict[str, np.ndarray | list[float] | tuple[float, ...]]) -> dict:
        """Return the observation dict for ``values`` (every key of the layout)."""
        buffer = np.empty(self.size, dtype=np.float32)
        for key, part in self._slices.items():
            buffer[part] = values[key]
        if not np.isfinite(buffer).all():
            bad = [k for k, part in self._slices.items() if not np.isfinite(buffer[part]).all()]
            raise FloatingPointError(f"non-finite observation entries: {', '.join(bad)}")
        np.clip(buffer, self._low, self._high, out=buffer)
        return {key: buffer[part] for key, part in self._slices.items()}
