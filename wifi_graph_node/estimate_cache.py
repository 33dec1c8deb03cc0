"""The solver's estimates, looked up once per step (a lookup costs tens of microseconds).

Also the estimates of the keyframes a fixed lag marginalised, as they left the window: the
path and the batch optimum start from them, not from their dead-reckoned initial values. They
leave in index order (0, 1, ...), so row ``i`` of a compact block (:class:`Rows`) is keyframe
``i``: a shift's worth in a few numpy arrays rather than an object and a dict entry each.
"""

from typing import Any

import numpy as np

from wifi_graph_node.factor_log import FactorLog
from wifi_graph_node.keyframes import pose_key
from wifi_graph_node.poses import POSE_WIDTH, Rows, pose_of_row, pose_row, quaternion_xyzw
from wifi_graph_node.smoother import SmootherProtocol


class EstimateCache:
    """Estimates since the last solver step; :meth:`invalidate` before each step."""

    def __init__(self, smoother: SmootherProtocol, factor_log: FactorLog) -> None:
        self._smoother = smoother
        self._factor_log = factor_log
        self._all: Any = None
        self._lookups: dict[int, Any] = {}
        #: row i: keyframe i's estimate as it left the fixed lag's window, and its quaternion
        #: (x, y, z, w) for the path
        self._left = Rows(POSE_WIDTH)
        self._left_quaternions = Rows(4)

    def invalidate(self) -> None:
        """The solver is about to change: forget every estimate looked up."""
        self._all = None
        self._lookups = {}

    def all(self) -> Any:
        """Every variable's estimate (gtsam.Values)."""
        if self._all is None:
            self._all = self._smoother.estimate()
        return self._all

    def cached(self) -> Any:
        """The full estimate if it was computed since the last step, else None."""
        return self._all

    def keep(self, estimate: Any) -> None:
        """Keep a full estimate just computed (a rebuild starts from it)."""
        self._all = estimate

    def pose(self, index: int) -> Any:
        """Keyframe ``index``: the solver's estimate, else as it left the window, else its
        initial value."""
        key = pose_key(index)
        if key not in self._lookups:
            if self._smoother.has(key):
                self._lookups[key] = self._smoother.pose(key)
            elif index < len(self._left):
                self._lookups[key] = self.left_pose(index)
            else:
                self._lookups[key] = self._factor_log.initial.atPose3(key)
        return self._lookups[key]

    def point(self, key: int) -> np.ndarray:
        """A landmark's estimate."""
        if key not in self._lookups:
            self._lookups[key] = np.asarray(self._smoother.point(key), dtype=np.float64)
        return self._lookups[key]  # type: ignore[no-any-return]

    def remember_leaving(self, index: int) -> None:
        """Keyframe ``index`` (the next in index order) leaves the window: keep its estimate."""
        if index != len(self._left):
            raise ValueError(f"keyframe {index} left the window after {len(self._left)} others")
        pose = self.pose(index)
        self._left.append(pose_row(pose))
        self._left_quaternions.append(quaternion_xyzw(pose))

    @property
    def n_left(self) -> int:
        """How many keyframes left the window (0 .. n_left - 1)."""
        return len(self._left)

    def left_pose(self, index: int) -> Any:
        """Keyframe ``index``'s estimate as it left the window (gtsam.Pose3, bit-identical)."""
        return pose_of_row(self._left.view[index])

    def left_path(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 3) and quaternions (n, 4) of the keyframes that left the window, in
        index order (views: valid until the next keyframe leaves)."""
        return self._left.view[:, 3::4], self._left_quaternions.view
