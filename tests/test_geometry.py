"""Geometry helpers against hand-worked cases."""

import numpy as np

from wais_ros.core.geometry import (
    azimuth_in_frame,
    invert,
    pose_from_xyzrpy,
    pose_matrix,
    quaternion_from_yaw,
    quaternion_of,
    wrap_angle,
    yaw_of_quaternion,
)


def test_yaw_round_trip_and_wrap():
    for yaw in (-3.0, -0.5, 0.0, 1.2, 3.1):
        assert np.isclose(yaw_of_quaternion(quaternion_from_yaw(yaw)), yaw)
    assert np.isclose(wrap_angle(3 * np.pi / 2), -np.pi / 2)
    assert np.isclose(wrap_angle(-np.pi), np.pi)


def test_azimuth_of_a_point_from_a_rotated_frame():
    # Robot at (1, 1) facing +y: a point at (1, 3) is straight ahead, (3, 1) is on its right.
    T = pose_matrix(np.array([1.0, 1.0, 0.0]), quaternion_from_yaw(np.pi / 2))
    assert np.isclose(azimuth_in_frame(T, np.array([1.0, 3.0, 2.0])), 0.0)
    assert np.isclose(azimuth_in_frame(T, np.array([3.0, 1.0, 0.0])), -np.pi / 2)


def test_radio_pose_composes_with_the_body_pose():
    body = pose_matrix(np.array([2.0, 0.0, 0.0]), quaternion_from_yaw(0.3))
    radio = pose_from_xyzrpy([0.1, 0.0, 0.5, 0.0, 0.0, np.pi / 2])
    T = body @ radio
    assert np.isclose(yaw_of_quaternion(quaternion_of(T)), 0.3 + np.pi / 2)
    assert np.allclose(invert(T) @ T, np.eye(4))


def test_half_turns_and_rpy_axes_by_hand():
    # 180 degrees about x: the trace is -1, the branch where the w-based formula fails
    assert np.allclose(pose_matrix(np.zeros(3), [1.0, 0.0, 0.0, 0.0])[:3, :3], np.diag([1, -1, -1]))
    half_turn_z = np.diag([-1.0, -1.0, 1.0, 1.0])
    assert np.allclose(np.abs(quaternion_of(half_turn_z)), [0.0, 0.0, 1.0, 0.0])
    # pitch +90 deg turns +x down to -z; roll +90 deg turns +y up to +z (REP-103)
    pitch = pose_from_xyzrpy([0.0, 0.0, 0.0, 0.0, np.pi / 2, 0.0])
    roll = pose_from_xyzrpy([0.0, 0.0, 0.0, np.pi / 2, 0.0, 0.0])
    assert np.allclose(pitch[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0])
    assert np.allclose(roll[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])


def test_quaternion_matrix_round_trip():
    rng = np.random.default_rng(3)
    for q in rng.normal(size=(200, 4)) * 3.0:  # not unit length: normalised on the way in
        R = pose_matrix(np.zeros(3), q)[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        back = quaternion_of(pose_matrix(np.zeros(3), q))
        unit = q / np.linalg.norm(q)
        assert np.allclose(back, unit) or np.allclose(back, -unit)
