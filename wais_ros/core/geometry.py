"""Rigid-body geometry shared by the simulator, the graph and evaluation (REP-103 axes).

Poses are 4x4 homogeneous matrices; quaternions are ``(x, y, z, w)`` as in ROS messages.
Plain numpy (no scipy.spatial.transform): importing it costs a node ~35 MB of memory for these
few lines of quaternion algebra.
"""

from typing import overload

import numpy as np


def rotation_matrix(quaternion: np.ndarray) -> np.ndarray:
    """3x3 rotation of an ``(x, y, z, w)`` quaternion (normalised first)."""
    q = np.asarray(quaternion, dtype=np.float64)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """The ``(x, y, z, w)`` quaternion of a 3x3 rotation.

    Shepperd's method: built on the largest of the diagonal and the trace, so it stays
    accurate near 180 degrees (and gives the same sign as scipy's ``Rotation.from_matrix``).
    """
    R = np.asarray(R, dtype=np.float64)
    trace = np.trace(R)
    i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2], trace]))
    q = np.empty(4)
    if i == 3:
        q[:] = [R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1], 1.0 + trace]
    else:
        j, k = (i + 1) % 3, (i + 2) % 3
        q[i] = 1.0 - trace + 2.0 * R[i, i]
        q[j] = R[j, i] + R[i, j]
        q[k] = R[k, i] + R[i, k]
        q[3] = R[k, j] - R[j, k]
    return q / np.linalg.norm(q)


def pose_matrix(position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """4x4 pose from a position and an ``(x, y, z, w)`` quaternion."""
    T = np.eye(4)
    T[:3, :3] = rotation_matrix(quaternion)
    T[:3, 3] = position
    return T


def pose_from_xyzrpy(values: list[float] | np.ndarray) -> np.ndarray:
    """4x4 pose from ``x, y, z, roll, pitch, yaw`` (the ``radio_pose`` parameter's layout)."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (6,) or not np.all(np.isfinite(values)):
        raise ValueError("a pose needs 6 finite values: x, y, z, roll, pitch, yaw")
    (cr, cp, cy), (sr, sp, sy) = np.cos(values[3:]), np.sin(values[3:])
    T = np.eye(4)
    # fixed axes x, then y, then z (REP-103 roll, pitch, yaw): R = Rz(yaw) Ry(pitch) Rx(roll)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = values[:3]
    return T


def quaternion_of(T: np.ndarray) -> np.ndarray:
    """The ``(x, y, z, w)`` quaternion of a 4x4 pose."""
    return quaternion_from_matrix(T[:3, :3])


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


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...
def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into (-pi, pi]: a float for a scalar, else an array of the same shape."""
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=np.float64), 2.0 * np.pi)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def azimuth_in_frame(T_world_frame: np.ndarray, point_world: np.ndarray) -> float:
    """Azimuth of a world point seen from a frame, counter-clockwise from the frame's +x.

    This is the bearing the radio measures (the WAIS paper, Section 4.2, elevation ignored).
    """
    local = invert(T_world_frame) @ np.append(np.asarray(point_world, dtype=np.float64), 1.0)
    return float(np.arctan2(local[1], local[0]))
