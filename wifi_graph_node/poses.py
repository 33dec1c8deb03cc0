"""Poses as ``gtsam.Pose3``: conversion from the measurement dataclasses and interpolation, and
:class:`Rows`, the compact store of a shift's worth of them."""

import gtsam
import numpy as np

from wais_ros.core.geometry import pose_from_xyzrpy
from wais_ros.core.measurements import OdometrySample

#: ROS covariance order (x, y, z, rot x, rot y, rot z) -> gtsam Pose3 tangent (rot, trans)
ROS_TO_GTSAM = np.array([3, 4, 5, 0, 1, 2])


def pose3_of(o: OdometrySample) -> gtsam.Pose3:
    """The pose of an odometry sample (its quaternion is normalised)."""
    x, y, z, w = np.asarray(o.orientation, dtype=np.float64) / np.linalg.norm(o.orientation)
    return gtsam.Pose3(gtsam.Rot3.Quaternion(w, x, y, z), np.asarray(o.position, dtype=float))


def pose3_from_xyzrpy(values: list[float]) -> gtsam.Pose3:
    """A pose from ``x, y, z, roll, pitch, yaw`` (the ``radio_pose`` layout)."""
    return gtsam.Pose3(pose_from_xyzrpy(values))


def quaternion_xyzw(pose: gtsam.Pose3) -> np.ndarray:
    """The ``(x, y, z, w)`` quaternion of a pose."""
    q = pose.rotation().toQuaternion()
    return np.array([q.x(), q.y(), q.z(), q.w()])  # type: ignore[attr-defined]


def sample_of(
    pose: gtsam.Pose3, like: OdometrySample, frame_id: str, child_frame_id: str
) -> OdometrySample:
    """An odometry sample at ``like``'s stamp, twist and covariance with ``pose`` in a frame."""
    return OdometrySample(
        stamp_ns=like.stamp_ns,
        position=np.asarray(pose.translation(), dtype=np.float64),
        orientation=quaternion_xyzw(pose),
        covariance=np.array(like.covariance, dtype=np.float64),
        frame_id=frame_id,
        child_frame_id=child_frame_id,
        linear_velocity=np.array(like.linear_velocity, dtype=np.float64),
        angular_velocity=np.array(like.angular_velocity, dtype=np.float64),
    )


def interpolate(a: gtsam.Pose3, b: gtsam.Pose3, fraction: float) -> gtsam.Pose3:
    """The pose ``fraction`` of the way from ``a`` to ``b`` (geodesic in SE(3))."""
    return a.compose(gtsam.Pose3.Expmap(fraction * gtsam.Pose3.Logmap(a.between(b))))


def ros_covariance_to_gtsam(cov: np.ndarray) -> np.ndarray:
    """A 6x6 ROS pose covariance reordered to gtsam's (rotation, translation) tangent."""
    reordered: np.ndarray = np.asarray(cov, dtype=np.float64)[np.ix_(ROS_TO_GTSAM, ROS_TO_GTSAM)]
    return reordered


def gtsam_covariance_to_ros(cov: np.ndarray) -> np.ndarray:
    """A 6x6 gtsam tangent covariance reordered to ROS's (x, y, z, rot x, rot y, rot z)."""
    inverse = np.argsort(ROS_TO_GTSAM)
    return np.asarray(cov, dtype=np.float64)[np.ix_(inverse, inverse)]


def is_positive_definite(cov: np.ndarray) -> bool:
    """True when a symmetric matrix is finite and positive definite."""
    cov = np.asarray(cov, dtype=np.float64)
    if not np.isfinite(cov).all() or np.abs(cov - cov.T).max() > 1e-9:
        return False
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return False
    return True


#: numbers per pose in :class:`Rows` of poses: the 3x4 ``[R | t]`` row by row (a ``Pose3``
#: rebuilt from them is bit-identical to the one stored)
POSE_WIDTH = 12


def pose_row(pose: gtsam.Pose3) -> np.ndarray:
    """A pose as its :data:`POSE_WIDTH` numbers."""
    return np.asarray(pose.matrix(), dtype=np.float64)[:3].ravel()


def pose_of_row(row: np.ndarray) -> gtsam.Pose3:
    """The pose :func:`pose_row` gave these numbers for (exactly)."""
    m = row.reshape(3, 4)
    return gtsam.Pose3(gtsam.Rot3(m[:, :3]), m[:, 3])


class Rows:
    """A 2-D array that grows at one end by doubling, for what a shift adds per keyframe.

    One numpy block instead of a Python object (and a C++ one) per keyframe: 8 bytes a number,
    amortised O(1) appends, and views without copies.
    """

    def __init__(self, width: int, dtype: type = np.float64) -> None:
        self._data: np.ndarray = np.empty((16, width), dtype=dtype)
        self._n = 0

    def append(self, row: np.ndarray | float) -> None:
        if self._n == len(self._data):
            grown = np.empty((2 * len(self._data), self._data.shape[1]), dtype=self._data.dtype)
            grown[: self._n] = self._data
            self._data = grown
        self._data[self._n] = row
        self._n += 1

    def __len__(self) -> int:
        return self._n

    @property
    def view(self) -> np.ndarray:
        """The rows so far (a view: valid until the next append)."""
        return self._data[: self._n]
