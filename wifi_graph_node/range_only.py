"""Range-only: without odometry, a random walk stands in for it (keyframes at range stamps).

A recording (or a robot) with UWB ranges and no odometry still needs keyframes and something
between them. Each range the graph takes gets a stand-in odometry message at its stamp: the
pose at the ``odom`` origin, and a covariance that grows as a random walk (``range_only_walk``
metres per sqrt second horizontally; the heading free, the height and tilt held). The graph's
odometry factor between two keyframes is then that walk (its covariance growth,
``use_odom_covariance``), so the ranges alone place each keyframe and the walk only smooths
between them. One rule for both paths: ``wais run`` on a recording without odometry (or with
``range_only``), and the node with ``range_only`` (it then reads no odometry).
"""

import numpy as np

from wais_ros.core.measurements import OdometrySample
from wifi_graph_node.config import GraphConfig

#: std growth per sqrt(second) of the height and of roll and pitch (held), and of the heading
_HELD = 1e-3
_HEADING = 1.0


class RandomWalkOdometry:
    """Stand-in odometry messages for a run without odometry."""

    def __init__(self, config: GraphConfig) -> None:
        self._walk = config.range_only_walk
        self._frames = (config.odom_frame, config.base_frame)
        self._first_ns: int | None = None
        self._last_ns: int | None = None

    def at(self, stamp_ns: int) -> OdometrySample | None:
        """The stand-in message at a range's stamp (None when not after the last one)."""
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            return None
        if self._first_ns is None:
            self._first_ns = stamp_ns
        self._last_ns = stamp_ns
        dt = (stamp_ns - self._first_ns) / 1e9 + 1e-3
        sigmas = np.array([self._walk, self._walk, _HELD, _HELD, _HELD, _HEADING])
        return OdometrySample(
            stamp_ns=stamp_ns,
            position=np.zeros(3),
            orientation=np.array([0.0, 0.0, 0.0, 1.0]),
            frame_id=self._frames[0],
            child_frame_id=self._frames[1],
            covariance=np.diag(sigmas**2 * dt),
        )
