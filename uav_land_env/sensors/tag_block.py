"""The tag observation block that every tag source (analytic or rendered) produces.

============================  =====  ===============================================  ===========
key                           shape  meaning                                          bounds
============================  =====  ===============================================  ===========
``tag_visible``               (1,)   1.0 when any tag of the bundle is detected       [0, 1]
``tag_ids_seen``              (3,)   1.0 per detected id, in the bundle's id order    [0, 1]
``tag_position_m``            (3,)   bundle origin minus drone body position, ENU, m  [-100, 100]
``tag_yaw_rad``               (1,)   ENU yaw of the bundle's x axis, [-pi, pi)        (*)
``tag_age_s``                 (1,)   seconds since the last detection (0: this step)  [0, 60]
``tag_pixel_center_px``       (2,)   mean (u, v) of the detected tags' corners        [0, 1280]
``tag_reprojection_error_px`` (1,)   RMS corner reprojection error of the pose fit    [0, 100]
============================  =====  ===============================================  ===========

(*) [-pi, pi] with pi rounded to float32 (``PI_FLOAT32``); a yaw that float32 would round
up onto +pi is stored as -pi, so the stored interval stays half-open.

All values are float32.  When nothing is detected every field except ``tag_age_s`` is
zero; an age of ``MAX_AGE_S`` means "never detected (or not for a minute)".  The position
is what the onboard vision chain reports: the camera-frame pose rotated to the world with
the autopilot's attitude estimate, so it carries attitude-estimation error.

``TAG_BLOCK_SPACES`` maps each key to ``(shape, low, high)``; build gymnasium spaces with
``Box(low, high, shape, np.float32)``.  ``make_tag_block`` clips into those bounds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

MAX_AGE_S = 60.0
MAX_RELATIVE_POSITION_M = 100.0
MAX_PIXEL_COORDINATE_PX = 1280.0
MAX_REPROJECTION_ERROR_PX = 100.0
N_BUNDLE_TAGS = 3
#: pi rounded to float32 (slightly above math.pi): the yaw bound that float32 values respect.
PI_FLOAT32 = float(np.float32(math.pi))
# Midpoint between the two float32 neighbours of pi: float64 values at or above it round
# up to PI_FLOAT32 when stored as float32.
_PI_ROUNDS_UP_FROM = (
    float(np.nextafter(np.float32(math.pi), np.float32(0.0))) / 2.0 + PI_FLOAT32 / 2.0
)

TAG_BLOCK_SPACES: dict[str, tuple[tuple[int, ...], float, float]] = {
    "tag_visible": ((1,), 0.0, 1.0),
    "tag_ids_seen": ((N_BUNDLE_TAGS,), 0.0, 1.0),
    "tag_position_m": ((3,), -MAX_RELATIVE_POSITION_M, MAX_RELATIVE_POSITION_M),
    "tag_yaw_rad": ((1,), -PI_FLOAT32, PI_FLOAT32),
    "tag_age_s": ((1,), 0.0, MAX_AGE_S),
    "tag_pixel_center_px": ((2,), 0.0, MAX_PIXEL_COORDINATE_PX),
    "tag_reprojection_error_px": ((1,), 0.0, MAX_REPROJECTION_ERROR_PX),
}
TAG_BLOCK_KEYS: tuple[str, ...] = tuple(TAG_BLOCK_SPACES)

# All fields live in one float32 buffer per block; these name its slices.
_SLICES: dict[str, slice] = {}
_offset = 0
for _key, (_shape, _, _) in TAG_BLOCK_SPACES.items():
    _SLICES[_key] = slice(_offset, _offset + _shape[0])
    _offset += _shape[0]
TAG_BLOCK_SIZE = _offset
del _offset, _key, _shape

_TWO_PI = 2.0 * math.pi


def check_bundle_fits_block(tag_ids: Sequence[int]) -> None:
    """Every tag source fills this block: the bundle must have ``N_BUNDLE_TAGS`` tags."""
    if len(tag_ids) != N_BUNDLE_TAGS:
        raise ValueError(
            f"the tag observation block has room for {N_BUNDLE_TAGS} tags, the bundle has "
            f"{len(tag_ids)} ({list(tag_ids)}); use a {N_BUNDLE_TAGS}-tag bundle"
        )


def _views(buffer: np.ndarray) -> dict[str, np.ndarray]:
    return {key: buffer[part] for key, part in _SLICES.items()}


def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


def empty_tag_block(age_s: float) -> dict[str, np.ndarray]:
    """A block for a step without detection: zeros, and ``age_s`` clipped to ``[0, MAX_AGE_S]``."""
    buffer = np.zeros(TAG_BLOCK_SIZE, dtype=np.float32)
    buffer[_SLICES["tag_age_s"]] = _clip(float(age_s), 0.0, MAX_AGE_S)
    return _views(buffer)


def make_tag_block(
    ids_seen: Sequence[bool] | np.ndarray,
    relative_position_world_m: Sequence[float] | np.ndarray,
    yaw_rad: float,
    pixel_center_px: Sequence[float] | np.ndarray,
    reprojection_error_px: float,
    age_s: float = 0.0,
) -> dict[str, np.ndarray]:
    """A block for a step with a detection.

    Args:
        ids_seen: One flag per bundle tag (``N_BUNDLE_TAGS``), in the bundle's id order
            (truthy = detected).  If none is set the result is ``empty_tag_block(age_s)``.
        relative_position_world_m: Bundle origin minus drone body position, ENU, metres.
        yaw_rad: ENU yaw of the bundle's x axis; wrapped to ``[-pi, pi)``.
        pixel_center_px: Mean (u, v) of the detected tags' corners.
        reprojection_error_px: RMS corner reprojection error of the pose fit.
        age_s: Age of this detection (0 for one made this step; a detector with latency
            may pass its delay).

    Values outside ``TAG_BLOCK_SPACES`` are clipped into it.
    """
    ids = [1.0 if seen else 0.0 for seen in ids_seen]
    if len(ids) != N_BUNDLE_TAGS:
        raise ValueError(f"ids_seen must have {N_BUNDLE_TAGS} flags, got {len(ids)}")
    if not any(ids):
        return empty_tag_block(age_s)
    x, y, z = (
        _clip(float(v), -MAX_RELATIVE_POSITION_M, MAX_RELATIVE_POSITION_M)
        for v in relative_position_world_m
    )
    u, v = (_clip(float(c), 0.0, MAX_PIXEL_COORDINATE_PX) for c in pixel_center_px)
    yaw = (float(yaw_rad) + math.pi) % _TWO_PI - math.pi
    if yaw >= _PI_ROUNDS_UP_FROM:
        # float32 would round it onto +pi; keep the interval half-open.
        yaw = -math.pi
    values = [
        1.0,
        *ids,
        x,
        y,
        z,
        yaw,
        _clip(float(age_s), 0.0, MAX_AGE_S),
        u,
        v,
        _clip(float(reprojection_error_px), 0.0, MAX_REPROJECTION_ERROR_PX),
    ]
    return _views(np.array(values, dtype=np.float32))
