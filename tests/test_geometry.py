"""Geometry helpers against hand-worked cases."""

import numpy as np

from wais_ros.geometry import (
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
