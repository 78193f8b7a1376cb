"""Frame conversions: known cases and round trips (hypothesis)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_land_env import frames

angles = st.floats(-math.pi, math.pi, allow_nan=False)
small = st.floats(-100.0, 100.0, allow_nan=False)
vectors = st.tuples(small, small, small)


@st.composite
def quaternions(draw):
    q = np.array([draw(st.floats(-1, 1)) for _ in range(4)])
    if np.linalg.norm(q) < 1e-3:
        q = np.array([0.0, 0.0, 0.0, 1.0])
    return frames.quat_normalize(q)


def same_rotation(q1, q2, atol=1e-9) -> bool:
    """q and -q are the same rotation."""
    return np.allclose(q1, q2, atol=atol) or np.allclose(q1, -np.asarray(q2), atol=atol)


def test_known_vector_conversions():
    assert np.allclose(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert np.allclose(frames.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    assert np.allclose(frames.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    assert frames.enu_to_ned_fast(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)


def test_yaw_east_is_zero_enu_and_half_pi_ned():
    assert frames.yaw_enu_to_ned(0.0) == pytest.approx(math.pi / 2)
    assert frames.yaw_ned_to_enu(math.pi / 2) == pytest.approx(0.0)
    # North: ENU pi/2, NED 0. West: ENU pi, NED -pi/2.
    assert frames.yaw_enu_to_ned(math.pi / 2) == pytest.approx(0.0)
    assert frames.yaw_enu_to_ned(math.pi) == pytest.approx(-math.pi / 2)


def test_attitude_of_drone_facing_east():
    q_enu = frames.euler_to_quat(0.0, 0.0, 0.0)  # nose east in ENU
    r_ned = frames.quat_to_rotation_matrix(frames.quat_enu_flu_to_ned_frd(q_enu))
    # Body forward (FRD x) points east = NED y; body down (FRD z) points NED down.
    assert np.allclose(r_ned[:, 0], [0.0, 1.0, 0.0])
    assert np.allclose(r_ned[:, 2], [0.0, 0.0, 1.0])
    q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
    assert frames.yaw_from_quat(q_ned) == pytest.approx(math.pi / 2)


def test_nose_up_pitch_is_nose_up_in_both_frames():
    # ENU/FLU: positive pitch about body y (left) tips the nose down; check via vectors.
    q_enu = frames.euler_to_quat(0.0, -0.3, 0.0)  # nose up by 0.3 rad
    forward_enu = frames.quat_to_rotation_matrix(q_enu)[:, 0]
    assert forward_enu[2] > 0.0  # the nose points up
    q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
    forward_ned = frames.quat_to_rotation_matrix(q_ned)[:, 0]
    assert forward_ned[2] < 0.0  # up is negative down
    assert np.allclose(frames.ned_to_enu(forward_ned), forward_enu)


@given(vectors)
def test_vector_round_trips(v):
    assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
    assert np.allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)
    assert np.allclose(frames.enu_to_ned_fast(*frames.enu_to_ned_fast(*v)), v)


@given(angles)
def test_yaw_round_trip_and_wrap(yaw):
    back = frames.yaw_ned_to_enu(frames.yaw_enu_to_ned(yaw))
    assert abs(frames.wrap_angle(back - yaw)) < 1e-9
    wrapped = frames.wrap_angle(yaw + 6 * math.pi)
    assert -math.pi <= wrapped < math.pi
    assert frames.wrap_angle_fast(yaw) == pytest.approx(frames.wrap_angle(yaw), abs=1e-12)


@settings(max_examples=200)
@given(quaternions())
def test_quaternion_matrix_round_trip(q):
    r = frames.quat_to_rotation_matrix(q)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert same_rotation(frames.rotation_matrix_to_quat(r), q)
    fast = np.array(frames.quat_to_rotation_matrix_fast(*q)).reshape(3, 3)
    assert np.allclose(fast, r)


@settings(max_examples=200)
@given(quaternions(), vectors)
def test_attitude_conversion_rotates_vectors_consistently(q_enu, v_body_flu):
    # Rotating a body vector then converting must equal converting then rotating.
    v_world_enu = frames.quat_to_rotation_matrix(q_enu) @ np.asarray(v_body_flu)
    q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
    v_world_ned = frames.quat_to_rotation_matrix(q_ned) @ frames.flu_to_frd(v_body_flu)
    assert np.allclose(frames.ned_to_enu(v_world_ned), v_world_enu, atol=1e-9)
    assert same_rotation(frames.quat_ned_frd_to_enu_flu(q_ned), q_enu)
    r = tuple(frames.quat_to_rotation_matrix(q_enu).ravel())
    fast = np.array(frames.rotation_enu_flu_to_ned_frd_fast(r)).reshape(3, 3)
    assert np.allclose(fast, frames.quat_to_rotation_matrix(q_ned), atol=1e-9)


@settings(max_examples=200)
@given(angles, st.floats(-1.2, 1.2), st.floats(-1.2, 1.2))
def test_yaw_of_converted_attitude(yaw, roll, pitch):
    q_enu = frames.euler_to_quat(roll, pitch, yaw)
    roll2, pitch2, yaw2 = frames.quat_to_euler(q_enu)
    assert np.allclose([roll2, pitch2], [roll, pitch], atol=1e-9)
    assert abs(frames.wrap_angle(yaw2 - yaw)) < 1e-9
    q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
    # The heading (yaw) of the forward axis obeys yaw_ned = pi/2 - yaw_enu.
    assert abs(frames.wrap_angle(frames.yaw_from_quat(q_ned) - frames.yaw_enu_to_ned(yaw))) < 1e-9
    assert frames.tilt_angle_rad(q_ned) == pytest.approx(frames.tilt_angle_rad(q_enu), abs=1e-9)


def test_quat_multiply_identity_and_inverse():
    q = frames.quat_normalize([0.1, -0.2, 0.3, 0.9])
    identity = frames.quat_multiply(q, frames.quat_conjugate(q))
    assert np.allclose(identity, [0, 0, 0, 1])
    r = frames.quat_to_rotation_matrix(frames.quat_multiply(q, q))
    assert np.allclose(r, frames.quat_to_rotation_matrix(q) @ frames.quat_to_rotation_matrix(q))
