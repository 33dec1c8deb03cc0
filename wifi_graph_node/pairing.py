"""Pair each ``Bearing`` with its ``BearingQuality`` companion (same header and txmac: the
frame too, so that arrays at two APs that measure the robot at one stamp stay apart).

The two arrive on separate topics in either order. A bearing whose quality has not come by the
time odometry passes its stamp plus ``wait`` goes on alone, with the default sigma, so that it
still reaches the graph before its ``bearing_delay`` is up.
"""

from wais_ros.core.counters import Counters
from wais_ros.core.measurements import BearingMeasurement, BearingQuality


class BearingPairer:
    """Holds bearings and qualities until their partner arrives (or waiting is over)."""

    def __init__(self, default_sigma: float, wait_ns: int, counters: Counters) -> None:
        self.default_sigma = default_sigma
        self.wait_ns = wait_ns
        self.counters = counters
        self._bearings: dict[tuple[int, bytes, str], BearingMeasurement] = {}
        self._qualities: dict[tuple[int, bytes, str], BearingQuality] = {}

    def add_bearing(self, b: BearingMeasurement) -> list[BearingMeasurement]:
        key = (b.stamp_ns, bytes(b.txmac), b.frame_id)
        quality = self._qualities.pop(key, None)
        if quality is None:
            self._bearings[key] = b
            return []
        return [quality.apply_to(b)]

    def add_quality(
        self, stamp_ns: int, txmac: bytes, quality: BearingQuality, frame_id: str = ""
    ) -> list[BearingMeasurement]:
        key = (stamp_ns, bytes(txmac), frame_id)
        b = self._bearings.pop(key, None)
        if b is None:
            self._qualities[key] = quality
            return []
        return [quality.apply_to(b)]

    def flush(self, odom_stamp_ns: int) -> list[BearingMeasurement]:
        """Bearings whose quality is overdue, with the default sigma; stale qualities go."""
        horizon = odom_stamp_ns - self.wait_ns
        overdue = sorted(k for k in self._bearings if k[0] <= horizon)
        out = []
        for key in overdue:
            b = self._bearings.pop(key)
            b.sigma = self.default_sigma
            self.counters.count("bearings_without_quality")
            out.append(b)
        for key in [k for k in self._qualities if k[0] <= horizon]:
            del self._qualities[key]
            self.counters.drop("quality_without_bearing")
        return out
