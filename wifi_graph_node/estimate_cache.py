"""The solver's estimates, looked up once per step (a lookup costs tens of microseconds).

Also the estimates of the keyframes a fixed lag marginalised, as they left the window: the
path and the batch optimum start from them, not from their dead-reckoned initial values.
"""

from typing import Any

import numpy as np

from wifi_graph_node.factor_log import FactorLog
from wifi_graph_node.keyframes import pose_key
from wifi_graph_node.smoother import SmootherProtocol


class EstimateCache:
    """Estimates since the last solver step; :meth:`invalidate` before each step."""

    def __init__(self, smoother: SmootherProtocol, factor_log: FactorLog) -> None:
        self._smoother = smoother
        self._factor_log = factor_log
        self._all: Any = None
        self._lookups: dict[int, Any] = {}
        #: keyframe index -> its estimate when it left the fixed lag's window
        self.left_window: dict[int, Any] = {}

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
            elif index in self.left_window:
                self._lookups[key] = self.left_window[index]
            else:
                self._lookups[key] = self._factor_log.initial.atPose3(key)
        return self._lookups[key]

    def point(self, key: int) -> np.ndarray:
        """A landmark's estimate."""
        if key not in self._lookups:
            self._lookups[key] = np.asarray(self._smoother.point(key), dtype=np.float64)
        return self._lookups[key]  # type: ignore[no-any-return]

    def remember_leaving(self, index: int) -> None:
        """Keyframe ``index`` leaves the window: keep its estimate."""
        self.left_window[index] = self.pose(index)
