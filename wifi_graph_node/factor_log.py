"""What the graph keeps of its past: the initial value of every variable it holds, and (when
the smoother or the batch optimum needs them) the odometry factors of the whole run.

The measurement types keep their own factors' ingredients (an AP's bearings) and rebuild them
under the landmarks' current keys; :meth:`FactorLog.graph` puts everything together for an
iSAM2 rebuild and for the batch optimum (``batch_history``).
"""

from collections.abc import Iterable
from typing import Any

import gtsam

from wifi_graph_node.keyframes import pose_key


class FactorLog:
    """Initial values of the variables held, and the odometry factors when ``keep_all``."""

    def __init__(self, keep_all: bool) -> None:
        #: every factor is kept (to rebuild iSAM2, or for the batch optimum)
        self.keep_all = keep_all
        self.initial = gtsam.Values()
        self._odometry: list[Any] = []

    def add_keyframe(self, key: int, initial: Any, new_factors: list[Any]) -> None:
        """A keyframe's odometry factors (or prior) and its initial pose."""
        if self.keep_all:
            self._odometry.extend(new_factors)
        self.initial.insert(key, initial)

    def forget_keyframe(self, index: int) -> None:
        """A keyframe left the window: its initial value goes, unless everything is kept."""
        if not self.keep_all:
            self.initial.erase(pose_key(index))

    @property
    def n_odometry_factors(self) -> int:
        return len(self._odometry)

    def graph(self, measurement_factors: Iterable[Any]) -> Any:
        """The odometry factors, then ``measurement_factors``, as one factor graph."""
        graph = gtsam.NonlinearFactorGraph()
        for f in self._odometry:
            graph.add(f)
        for f in measurement_factors:
            graph.add(f)
        return graph

    def graph_and_initial(self, measurement_factors: Iterable[Any]) -> tuple[Any, Any]:
        """Every factor of the run and the initial value of every variable (batch optimum).

        ValueError when the graph forgot them (a fixed lag without ``batch_history``)."""
        if not self.keep_all:
            raise ValueError("the batch optimum needs batch_history (or fixed_lag 0)")
        return self.graph(measurement_factors), gtsam.Values(self.initial)
