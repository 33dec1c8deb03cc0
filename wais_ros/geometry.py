"""Rigid-body geometry shared by the simulator, the graph and evaluation (REP-103 axes).

Poses are 4x4 homogeneous matrices; quaternions are ``(x, y, z, w)`` as in ROS messages.
"""

import numpy as np
from scipy.spatial.transform import Rotation


def pose_matrix(position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """4x4 pose from a position and an ``(x, y, z, w)`` quaternion."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
    T[:3, 3] = position
    return T


def pose_from_xyzrpy(values: list[float] | np.ndarray) -> np.ndarray:
    """4x4 pose from ``x, y, z, roll, pitch, yaw`` (the ``radio_pose`` parameter's layout)."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (6,) or not np.all(np.isfinite(values)):
        raise ValueError("a pose needs 6 finite values: x, y, z, roll, pitch, yaw")
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", values[3:]).as_matrix()
    T[:3, 3] = values[:3]
    return T


def quaternion_of(T: np.ndarray) -> np.ndarray:
    """The ``(x, y, z, w)`` quaternion of a 4x4 pose."""
    return Rotation.from_matrix(T[:3, :3]).as_quat()


def yaw_of_quaternion(quaternion: np.ndarray) -> float:
    """Heading (rotation about +z) of an ``(x, y, z, w)`` quaternion, radians."""
    x, y, z, w = quaternion
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def quaternion_from_yaw(yaw: float) -> np.ndarray:
    """``(x, y, z, w)`` of a rotation by ``yaw`` about +z."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 pose."""
    inv = np.eye(4)
    inv[:3, :3] = T[:3, :3].T
    inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return inv


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into (-pi, pi]."""
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=np.float64), 2.0 * np.pi)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def azimuth_in_frame(T_world_frame: np.ndarray, point_world: np.ndarray) -> float:
    """Azimuth of a world point seen from a frame, counter-clockwise from the frame's +x.

    This is the bearing the radio measures (the WAIS paper, Section 4.2, elevation ignored).
    """
    local = invert(T_world_frame) @ np.append(np.asarray(point_world, dtype=np.float64), 1.0)
    return float(np.arctan2(local[1], local[0]))
