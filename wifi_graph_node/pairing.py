"""Pair each ``Bearing`` with its ``BearingQuality`` companion (same header stamp and txmac).

The two arrive on separate topics in either order. A bearing whose quality has not come by the
time odometry passes its stamp plus ``wait`` goes on alone, with the default sigma, so that it
still reaches the graph before its ``bearing_delay`` is up.
"""

from dataclasses import dataclass

from wais_ros.counters import Counters
from wais_ros.measurements import BearingMeasurement


@dataclass
class Quality:
    """What a ``BearingQuality`` adds to its bearing."""

    confidence: float
    sigma: float
    n_packets: int
    calibrated: bool


class BearingPairer:
    """Holds bearings and qualities until their partner arrives (or waiting is over)."""

    def __init__(self, default_sigma: float, wait_ns: int, counters: Counters) -> None:
        self.default_sigma = default_sigma
        self.wait_ns = wait_ns
        self.counters = counters
        self._bearings: dict[tuple[int, bytes], BearingMeasurement] = {}
        self._qualities: dict[tuple[int, bytes], Quality] = {}

    def add_bearing(self, b: BearingMeasurement) -> list[BearingMeasurement]:
        key = (b.stamp_ns, bytes(b.txmac))
        quality = self._qualities.pop(key, None)
        if quality is None:
            self._bearings[key] = b
            return []
        return [self._merge(b, quality)]

    def add_quality(
        self, stamp_ns: int, txmac: bytes, quality: Quality
    ) -> list[BearingMeasurement]:
        key = (stamp_ns, bytes(txmac))
        b = self._bearings.pop(key, None)
        if b is None:
            self._qualities[key] = quality
            return []
        return [self._merge(b, quality)]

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

    @staticmethod
    def _merge(b: BearingMeasurement, q: Quality) -> BearingMeasurement:
        b.confidence, b.sigma = q.confidence, q.sigma
        b.n_packets, b.calibrated = q.n_packets, q.calibrated
        return b
