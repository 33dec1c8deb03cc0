"""Stamped poses, the one trajectory type of evaluation, calibration and the benchmarks.

Modelled on evo's ``PoseTrajectory3D``: the data type alone; association, alignment and metrics
are functions over it in ``wais_ros.tools.evaluation``. ``at`` interpolates positions linearly
and orientations by slerp between the two samples around each stamp (the shorter way round),
with the floating-point operations of scipy's ``Slerp`` and ``as_matrix``, so that ground-truth
bearings, and with them the compensation files ``wais calibrate`` writes, are reproducible to
the bit. Plain numpy: the ground floor is what nodes import, and scipy costs a node ~35 MB.
"""

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from wais_ros.core.measurements import OdometrySample

#: how far from unit length a given quaternion may be (``from_samples`` normalises)
UNIT_TOLERANCE = 1e-6


def _normalised(q: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        raise ValueError("a zero quaternion is no orientation")
    unit: np.ndarray = q / norm
    return unit


def _compose(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton products ``p q`` of ``(n, 4)`` unit quaternions, renormalised."""
    cross = np.cross(p[:, :3], q[:, :3])
    pw, qw = p[:, 3], q[:, 3]
    w = pw * qw - p[:, 0] * q[:, 0] - p[:, 1] * q[:, 1] - p[:, 2] * q[:, 2]
    xyz = [pw * q[:, i] + qw * p[:, i] + cross[:, i] for i in range(3)]
    return _normalised(np.stack([*xyz, w], axis=-1))


def _conjugate(q: np.ndarray) -> np.ndarray:
    out = q.copy()
    out[:, :3] *= -1.0
    return out


def _canonical(q: np.ndarray) -> np.ndarray:
    """The sign of each quaternion with ``w >= 0`` (ties broken on x, then y, then z)."""
    x, y, z, w = q.T
    flip = (w < 0) | ((w == 0) & ((x < 0) | ((x == 0) & ((y < 0) | ((y == 0) & (z < 0))))))
    return np.where(flip[:, None], -q, q)


def _log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors of unit quaternions, angle in ``[0, pi]`` (series below 1e-3 rad)."""
    q = _canonical(q)
    angle = 2.0 * np.arctan2(np.linalg.norm(q[:, :3], axis=-1, keepdims=True), q[:, 3:])
    small, a2 = angle <= 1e-3, angle**2
    series = 2.0 + a2 / 12.0 + 7.0 * a2**2 / 2880.0
    scale = np.where(small, series, angle / (np.sin(angle / 2.0) + small))
    rotvec: np.ndarray = scale * q[:, :3]
    return rotvec


def _exp(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (series below 1e-3 rad)."""
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    small, a2 = angle <= 1e-3, angle**2
    series = 0.5 - a2 / 48.0 + a2**2 / 3840.0
    scale = np.where(small, series, np.sin(angle / 2.0) / (angle + small))
    return np.concatenate([rotvec * scale, np.cos(angle / 2.0)], axis=-1)


def rotation_matrices(quaternions: np.ndarray) -> np.ndarray:
    """``(n, 3, 3)`` rotations of ``(n, 4)`` unit ``(x, y, z, w)`` quaternions."""
    x, y, z, w = np.asarray(quaternions, dtype=np.float64).T
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    rows = [
        [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
        [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
        [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


@dataclass(frozen=True, eq=False)
class PoseTrajectory:
    """Poses of one frame in another at strictly increasing stamps.

    ``stamps_ns`` ``(n,)`` int64, ``positions`` ``(n, 3)`` metres, ``quaternions`` ``(n, 4)``
    unit ``(x, y, z, w)``; ``n >= 1``. Build one from messages with ``from_samples``.
    """

    stamps_ns: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray

    def __post_init__(self) -> None:
        stamps = np.asarray(self.stamps_ns)
        if stamps.ndim != 1 or stamps.size == 0 or not np.issubdtype(stamps.dtype, np.integer):
            raise ValueError("a trajectory needs a non-empty 1-D array of integer stamps (ns)")
        positions = np.asarray(self.positions, dtype=np.float64)
        quaternions = np.asarray(self.quaternions, dtype=np.float64)
        if positions.shape != (stamps.size, 3) or quaternions.shape != (stamps.size, 4):
            raise ValueError(
                f"{stamps.size} stamps need positions (n, 3) and quaternions (n, 4), "
                f"got {positions.shape} and {quaternions.shape}"
            )
        if np.any(np.diff(stamps) <= 0):
            raise ValueError("trajectory stamps must increase strictly (from_samples sorts)")
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(quaternions))):
            raise ValueError("a trajectory's positions and quaternions must be finite")
        if np.any(np.abs(np.linalg.norm(quaternions, axis=1) - 1.0) > UNIT_TOLERANCE):
            raise ValueError("trajectory quaternions must be unit (from_samples normalises)")
        object.__setattr__(self, "stamps_ns", stamps.astype(np.int64))
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "quaternions", quaternions)

    @classmethod
    def from_samples(cls, samples: Iterable[OdometrySample]) -> "PoseTrajectory":
        """The samples sorted by stamp, quaternions normalised; of several samples at one
        stamp the first is kept (a stamp has one pose)."""
        ordered = sorted(samples, key=lambda s: s.stamp_ns)
        if not ordered:
            raise ValueError("an empty trajectory")
        stamps, first = np.unique(
            np.array([s.stamp_ns for s in ordered], dtype=np.int64), return_index=True
        )
        return cls(
            stamps,
            np.array([ordered[i].position for i in first], dtype=np.float64),
            _normalised(np.array([ordered[i].orientation for i in first], dtype=np.float64)),
        )

    def __len__(self) -> int:
        return len(self.stamps_ns)

    def covers(self, stamps_ns: np.ndarray) -> np.ndarray:
        """Which stamps lie in the trajectory's span, both ends included (``at`` takes these)."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        inside: np.ndarray = (stamps >= self.stamps_ns[0]) & (stamps <= self.stamps_ns[-1])
        return inside

    def at(self, stamps_ns: np.ndarray) -> "PoseTrajectory":
        """The trajectory interpolated at strictly increasing stamps inside its span.

        ValueError for a stamp outside it: nothing is extrapolated (select with ``covers``).
        """
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        outside = ~self.covers(stamps)
        if np.any(outside):
            raise ValueError(
                f"stamp {int(stamps[outside][0])} ns is outside the trajectory "
                f"[{int(self.stamps_ns[0])}, {int(self.stamps_ns[-1])}] ns"
            )
        ref = (self.stamps_ns - self.stamps_ns[0]).astype(np.float64)
        t = (stamps - self.stamps_ns[0]).astype(np.float64)
        positions = np.stack([np.interp(t, ref, self.positions[:, i]) for i in range(3)], axis=1)
        if len(self) == 1:
            return PoseTrajectory(stamps, positions, np.repeat(self.quaternions, t.size, 0))
        q = self.quaternions
        steps = _log(_compose(_conjugate(q[:-1]), q[1:]))
        i = np.searchsorted(ref, t) - 1
        i[t == ref[0]] = 0
        alpha = (t - ref[i]) / np.diff(ref)[i]
        return PoseTrajectory(stamps, positions, _compose(q[i], _exp(steps[i] * alpha[:, None])))

    def matrices(self) -> np.ndarray:
        """``(n, 4, 4)`` homogeneous poses."""
        poses = np.tile(np.eye(4), (len(self), 1, 1))
        poses[:, :3, :3] = rotation_matrices(self.quaternions)
        poses[:, :3, 3] = self.positions
        return poses
