"""Outlier bearings: a bearing that disagrees with the same AP's bearings around it in time.

The direction to an AP, expressed in the odometry frame, changes smoothly as the robot moves;
a reflection or a bad window jumps. Comparing each bearing with the median of its neighbours
(the few seconds around it, odometry-compensated) judges it without using the AP estimate, so a
badly placed AP cannot reject the very bearings that would correct it.
"""

import bisect
import math
from collections import deque


def _wrap(a: float) -> float:
    return math.pi - (math.pi - a) % (2.0 * math.pi)


class ConsistencyGate:
    """Remembers each AP's recent bearing directions in ``odom`` and judges new ones."""

    def __init__(self, window_ns: int, gate: float, min_neighbours: int = 2) -> None:
        self.window_ns = window_ns
        self.gate = gate
        self.min_neighbours = min_neighbours
        self._recent: dict[bytes, deque[tuple[int, float]]] = {}

    def is_outlier(
        self, txmac: bytes, stamp_ns: int, direction: float, later: list[tuple[int, float]]
    ) -> bool:
        """Judge one bearing (direction in ``odom``) against its earlier and ``later`` neighbours.

        Call in stamp order; the bearing is remembered as an earlier neighbour of the next.
        """
        recent = self._recent.setdefault(txmac, deque())
        while recent and recent[0][0] < stamp_ns - self.window_ns:
            recent.popleft()
        neighbours = [d for _, d in recent] + [
            d for s, d in later if stamp_ns < s <= stamp_ns + self.window_ns
        ]
        recent.append((stamp_ns, direction))
        if len(neighbours) < self.min_neighbours:
            return False
        offsets = sorted(_wrap(d - direction) for d in neighbours)
        n = len(offsets)
        median = offsets[n // 2] if n % 2 else 0.5 * (offsets[n // 2 - 1] + offsets[n // 2])
        return abs(median) > self.gate


def later_of(stamps: list[int], stamp_ns: int, window_ns: int) -> slice:
    """The slice of sorted ``stamps`` strictly after ``stamp_ns`` and within the window."""
    lo = bisect.bisect_right(stamps, stamp_ns)
    hi = bisect.bisect_right(stamps, stamp_ns + window_ns)
    return slice(lo, hi)
