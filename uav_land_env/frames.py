"""Every frame, quaternion and yaw conversion of the project, in one place.

Conventions
-----------
* World ``map`` frame: ENU (x east, y north, z up). Body frame: FLU (forward, left, up).
  This is what every public observation and action uses (ROS REP 103).
* Autopilot frames: NED (x north, y east, z down) and body FRD (forward, right, down),
  as PX4 uses them internally.
* Quaternions are ``(x, y, z, w)`` (PyBullet's and SciPy's order). A quaternion
  ``q_A_B`` rotates vectors from frame B into frame A: ``v_A = R(q_A_B) v_B``.
* Yaw is the heading of the body's forward axis in the world frame: ENU yaw is measured
  from east, counter-clockwise; NED yaw from north, clockwise. So
  ``yaw_ned = pi/2 - yaw_enu`` and a drone facing east has ``yaw_enu = 0``,
  ``yaw_ned = pi/2``. Angles are wrapped to ``[-pi, pi)``.

The numpy functions accept anything array-like with a trailing axis of 3 (vectors) or 4
(quaternions) and broadcast over leading axes. The ``*_fast`` functions are the same
conversions on plain tuples: the autopilot calls them 240 times per simulated second,
where building numpy arrays would cost more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * math.pi

# The ENU->NED change of axes swaps x/y and flips z; FLU->FRD flips y and z. Both are
# their own inverse, which is why the same function converts in both directions.
_ENU_NED_AXES = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_FLU_FRD_AXES = np.diag([1.0, -1.0, -1.0])


def wrap_angle(angle_rad: ArrayLike) -> NDArray[np.float64] | float:
    """Wrap angles to ``[-pi, pi)``."""
    wrapped = np.mod(np.asarray(angle_rad, dtype=float) + math.pi, TWO_PI) - math.pi
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def wrap_angle_fast(angle_rad: float) -> float:
    """Scalar :func:`wrap_angle` for hot loops."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


# ----------------------------------------------------------------------------- vectors
def enu_to_ned(vector_enu: ArrayLike) -> NDArray[np.float64]:
    """Convert a world vector (position, velocity, ...) from ENU to NED."""
    v = np.asarray(vector_enu, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(vector_ned: ArrayLike) -> NDArray[np.float64]:
    """Convert a world vector from NED to ENU (the same swap as :func:`enu_to_ned`)."""
    return enu_to_ned(vector_ned)


def flu_to_frd(vector_flu: ArrayLike) -> NDArray[np.float64]:
    """Convert a body vector (rates, forces, torques) from FLU to FRD."""
    v = np.asarray(vector_flu, dtype=float)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def frd_to_flu(vector_frd: ArrayLike) -> NDArray[np.float64]:
    """Convert a body vector from FRD to FLU (the same flip as :func:`flu_to_frd`)."""
    return flu_to_frd(vector_frd)


def enu_to_ned_fast(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Tuple form of :func:`enu_to_ned` (and of :func:`ned_to_enu`)."""
    return (y, x, -z)


def flu_to_frd_fast(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Tuple form of :func:`flu_to_frd` (and of :func:`frd_to_flu`)."""
    return (x, -y, -z)


# ----------------------------------------------------------------------------- yaw
def yaw_enu_to_ned(yaw_enu_rad: ArrayLike) -> NDArray[np.float64] | float:
    """ENU yaw (from east, CCW) to NED yaw (from north, CW), wrapped."""
    return wrap_angle(math.pi / 2.0 - np.asarray(yaw_enu_rad, dtype=float))


def yaw_ned_to_enu(yaw_ned_rad: ArrayLike) -> NDArray[np.float64] | float:
    """NED yaw to ENU yaw, wrapped (the map is its own inverse)."""
    return yaw_enu_to_ned(yaw_ned_rad)


def yaw_rate_enu_to_ned(yaw_rate_enu_radps: float) -> float:
    """A CCW-positive ENU yaw rate is a CW-positive NED yaw rate of opposite sign."""
    return -yaw_rate_enu_radps


# ----------------------------------------------------------------------------- quaternions
def quat_multiply(q1: ArrayLike, q2: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``q1 * q2`` of ``(x, y, z, w)`` quaternions."""
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    x1, y1, z1, w1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    x2, y2, z2, w2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def quat_conjugate(q: ArrayLike) -> NDArray[np.float64]:
    """Conjugate (the inverse, for unit quaternions)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_normalize(q: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion with a non-negative ``w`` (one of the two equivalent signs)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0.0, -q, q)


def quat_to_rotation_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (..., 3, 3) of a unit ``(x, y, z, w)`` quaternion."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def rotation_matrix_to_quat(matrix: ArrayLike) -> NDArray[np.float64]:
    """Unit ``(x, y, z, w)`` quaternion (``w >= 0``) of a 3x3 rotation matrix."""
    m = np.asarray(matrix, dtype=float)
    if m.shape != (3, 3):
        return np.stack([rotation_matrix_to_quat(mi) for mi in m.reshape(-1, 3, 3)]).reshape(
            m.shape[:-2] + (4,)
        )
    return np.asarray(rotation_matrix_to_quat_fast(tuple(m.ravel())))


def rotation_matrix_to_quat_fast(m: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Shepperd's method on a row-major 9-tuple; returns ``(x, y, z, w)`` with ``w >= 0``."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
    trace = m00 + m11 + m22
    # Pick the largest diagonal term to divide by, which keeps the method well conditioned.
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    return (x, y, z, w)


def quat_to_rotation_matrix_fast(
    qx: float, qy: float, qz: float, qw: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Row-major 9-tuple form of :func:`quat_to_rotation_matrix`."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return (
        1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
        2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
        2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy),
    )  # fmt: skip


def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> NDArray[np.float64]:
    """Quaternion of intrinsic Z-Y-X (yaw, then pitch, then roll) Euler angles."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def quat_to_euler(q: ArrayLike) -> tuple[float, float, float]:
    """Intrinsic Z-Y-X Euler angles ``(roll, pitch, yaw)`` of a unit quaternion."""
    x, y, z, w = (float(c) for c in np.asarray(q, dtype=float))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_from_quat(q: ArrayLike) -> float:
    """Heading of the body's forward axis in the world frame of ``q`` (wrapped)."""
    x, y, z, w = (float(c) for c in np.asarray(q, dtype=float))
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def rotation_enu_flu_to_ned_frd(r_enu_flu: ArrayLike) -> NDArray[np.float64]:
    """Attitude matrix ENU<-FLU to NED<-FRD: ``R_ned_frd = T R_enu_flu B``."""
    return _ENU_NED_AXES @ np.asarray(r_enu_flu, dtype=float) @ _FLU_FRD_AXES


def rotation_ned_frd_to_enu_flu(r_ned_frd: ArrayLike) -> NDArray[np.float64]:
    """Attitude matrix NED<-FRD to ENU<-FLU (the inverse change of both frames)."""
    return _ENU_NED_AXES @ np.asarray(r_ned_frd, dtype=float) @ _FLU_FRD_AXES


def rotation_enu_flu_to_ned_frd_fast(m: tuple[float, ...]) -> tuple[float, ...]:
    """Row-major 9-tuple form of :func:`rotation_enu_flu_to_ned_frd` (also its inverse)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
    # T swaps rows 0/1 and negates row 2; B negates columns 1 and 2.
    return (m10, -m11, -m12, m00, -m01, -m02, -m20, m21, m22)


def quat_enu_flu_to_ned_frd(q_enu_flu: ArrayLike) -> NDArray[np.float64]:
    """Attitude quaternion ENU<-FLU to NED<-FRD (``w >= 0``)."""
    return rotation_matrix_to_quat(rotation_enu_flu_to_ned_frd(quat_to_rotation_matrix(q_enu_flu)))


def quat_ned_frd_to_enu_flu(q_ned_frd: ArrayLike) -> NDArray[np.float64]:
    """Attitude quaternion NED<-FRD to ENU<-FLU (``w >= 0``)."""
    return rotation_matrix_to_quat(rotation_ned_frd_to_enu_flu(quat_to_rotation_matrix(q_ned_frd)))


def rotation_z(yaw_rad: float) -> NDArray[np.float64]:
    """Rotation matrix of a yaw about the world z axis (a level body, pad or rover)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tilt_angle_rad(q: ArrayLike) -> float:
    """Angle between the body's up axis and the world's up axis (either frame pair)."""
    x, y, _, _ = (float(c) for c in np.asarray(q, dtype=float))
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


def lowest_foot_below_m(quaternion_xyzw: ArrayLike, leg_length_m: float,
                        leg_offset_m: tuple[float, float]) -> tuple[float, float]:
    """``(depth_m, r_zz)``: how far below the body centre the lowest of four feet at
    ``(+-a, +-b, -L)`` in the body frame (FLU) hangs, and the world-z component of the
    body's z axis (``cos(tilt)``), for an FLU -> ENU attitude ``(x, y, z, w)``.

    The depth is ``L r_zz + a |r_zx| + b |r_zy|`` (``r_z*``: the world-z row of the body
    rotation): ``L`` when level, more for a leaning drone, whose lowest foot touches a
    surface before a level drone's would."""
    x, y, z, w = (float(q) for q in quaternion_xyzw)
    a, b = (float(v) for v in leg_offset_m)
    r_zx, r_zy = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x)
    r_zz = 1.0 - 2.0 * (x * x + y * y)
    return leg_length_m * r_zz + a * abs(r_zx) + b * abs(r_zy), r_zz
