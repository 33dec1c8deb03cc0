"""Keyframes from odometry (by distance, angle and time) and the odometry between them.

A bearing is attached at its own stamp: to the keyframe before it, composed with the odometry
delta from that keyframe to the stamp, interpolated between the two odometry samples around it.
"""

import bisect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import overload

import gtsam
import numpy as np

from wifi_graph_node.poses import POSE_WIDTH, Rows, interpolate, pose_of_row, pose_row

#: gtsam symbol character of the keyframe poses
POSE_CHAR = "x"
#: the covariance of a keyframe that is no longer the latest (its one use is the next step)
_FORGOTTEN = np.zeros((0, 0))


def pose_key(index: int) -> int:
    """The graph key of keyframe ``index``."""
    return int(gtsam.symbol(POSE_CHAR, index))


@dataclass(slots=True)
class Keyframe:
    """One graph pose: its index, stamp and the odometry pose (in ``odom``) at that stamp."""

    index: int
    stamp_ns: int
    odom: gtsam.Pose3
    #: the message covariance (ROS order) at this keyframe; only the latest keyframe has it
    #: (:class:`Keyframes` keeps the others as rows)
    covariance: np.ndarray


class KeyframeSelector:
    """Decides when the robot has moved or waited enough for a new keyframe."""

    def __init__(self, distance: float, angle: float, interval_s: float) -> None:
        self.distance = distance
        self.angle = angle
        self.interval_ns = int(interval_s * 1e9)

    def is_new_keyframe(self, last: Keyframe | None, stamp_ns: int, odom: gtsam.Pose3) -> bool:
        if last is None:
            return True
        step = last.odom.between(odom)
        return bool(
            np.linalg.norm(step.translation()) >= self.distance
            or np.linalg.norm(gtsam.Rot3.Logmap(step.rotation())) >= self.angle
            or stamp_ns - last.stamp_ns >= self.interval_ns
        )


class OdometryHistory:
    """Recent odometry samples, so that a bearing's stamp can be looked up between keyframes.

    Not a ``wais_ros.core.trajectory.PoseTrajectory``: a buffer that grows at one end and is
    trimmed at the other as the robot drives, of ``gtsam.Pose3`` in ``odom``, interpolated on
    the SE(3) geodesic the graph's factors use (the evaluation type interpolates position and
    rotation apart, in numpy arrays rebuilt for each query).
    """

    def __init__(self) -> None:
        self._stamps: list[int] = []
        self._poses: list[gtsam.Pose3] = []

    def append(self, stamp_ns: int, pose: gtsam.Pose3) -> None:
        self._stamps.append(stamp_ns)
        self._poses.append(pose)

    def __len__(self) -> int:
        return len(self._stamps)

    def pose_at(self, stamp_ns: int) -> gtsam.Pose3 | None:
        """The odometry pose at a stamp inside the history (None outside it)."""
        i = bisect.bisect_left(self._stamps, stamp_ns)
        if i < len(self._stamps) and self._stamps[i] == stamp_ns:
            return self._poses[i]
        if i == 0 or i == len(self._stamps):
            return None
        t0, t1 = self._stamps[i - 1], self._stamps[i]
        return interpolate(self._poses[i - 1], self._poses[i], (stamp_ns - t0) / (t1 - t0))

    def forget_before(self, stamp_ns: int) -> None:
        """Drop samples before the last one at or before ``stamp_ns`` (kept to interpolate)."""
        i = bisect.bisect_right(self._stamps, stamp_ns) - 1
        if i > 0:
            del self._stamps[:i]
            del self._poses[:i]


class Keyframes(Sequence[Keyframe]):
    """Every keyframe so far, searchable by stamp; a keyframe's index is its position.

    Compact, for a shift: the stamps and odometry poses in two numpy blocks (:class:`Rows`),
    not an object each; the latest keyframe is kept whole (with its covariance), an older one
    is rebuilt from its rows when asked for (bit-identical, without its covariance).
    """

    def __init__(self) -> None:
        self._stamps = Rows(1, np.int64)
        self._odom = Rows(POSE_WIDTH)
        self._last: Keyframe | None = None

    def append(self, frame: Keyframe) -> None:
        if frame.index != len(self):
            raise ValueError(f"keyframe {frame.index} appended as number {len(self)}")
        self._stamps.append(frame.stamp_ns)
        self._odom.append(pose_row(frame.odom))
        self._last = frame

    def __len__(self) -> int:
        return len(self._stamps)

    @overload
    def __getitem__(self, i: int) -> Keyframe: ...

    @overload
    def __getitem__(self, i: slice) -> list[Keyframe]: ...

    def __getitem__(self, i: int | slice) -> Keyframe | list[Keyframe]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        index = i + n if i < 0 else i
        if not 0 <= index < n:
            raise IndexError(f"keyframe {i} of {n}")
        if index == n - 1:
            assert self._last is not None
            return self._last
        return Keyframe(
            index, int(self._stamps.view[index, 0]), pose_of_row(self._odom.view[index]), _FORGOTTEN
        )

    @property
    def stamps(self) -> np.ndarray:
        """The keyframes' stamps (ns), in index order (a view: valid until the next append)."""
        return self._stamps.view[:, 0]

    @property
    def last(self) -> Keyframe | None:
        return self._last

    def before(self, stamp_ns: int) -> Keyframe | None:
        """The latest keyframe at or before a stamp (None before the first)."""
        i = int(np.searchsorted(self.stamps, stamp_ns, side="right")) - 1
        return self[i] if i >= 0 else None
