"""Per-AP sliding windows of recent packets, and when a window is due to give a bearing.

The WAIS paper (Section 5.1) combines the packets of the last 0.5-1 s, over which the robot
moves little, so reflections average out while the direct path stays. A window emits at most
once per ``hop``, decided only from the packet stamps (deterministic, no wall clock).
"""

from collections import deque
from dataclasses import dataclass
from typing import Any


@dataclass
class Packet:
    """One accepted frame in a window: its stamp, RSSI and the algorithm's per-packet data."""

    stamp_ns: int
    rssi: int
    feature: Any


class ApWindow:
    """The recent packets of one AP on one channel."""

    def __init__(self, window_ns: int, hop_ns: int, min_packets: int, max_packets: int) -> None:
        self.window_ns = window_ns
        self.hop_ns = hop_ns
        self.min_packets = min_packets
        self.packets: deque[Packet] = deque(maxlen=max_packets)
        self.last_stamp_ns: int | None = None
        self.next_emit_ns: int | None = None
        self.key: tuple[str, int, int] | None = None
        self.n_bearings = 0

    def reset(self, key: tuple[str, int, int]) -> None:
        """Start afresh (a new channel, bandwidth or calibration state)."""
        self.packets.clear()
        self.next_emit_ns = None
        self.key = key

    def add(self, packet: Packet) -> bool:
        """Add a packet; True when the window is now due to give a bearing."""
        self.packets.append(packet)
        self.last_stamp_ns = packet.stamp_ns
        oldest = packet.stamp_ns - self.window_ns
        while self.packets[0].stamp_ns <= oldest:
            self.packets.popleft()
        if len(self.packets) < self.min_packets:
            return False
        return self.next_emit_ns is None or packet.stamp_ns >= self.next_emit_ns

    def emitted(self) -> None:
        """Record that the window gave a bearing at its newest packet."""
        self.next_emit_ns = self.packets[-1].stamp_ns + self.hop_ns
        self.n_bearings += 1

    def stamp_ns(self) -> int:
        """The instant the window describes: the mean of its packet stamps (exact integers)."""
        first = self.packets[0].stamp_ns
        return first + round(sum(p.stamp_ns - first for p in self.packets) / len(self.packets))

    def features(self) -> list[Any]:
        return [p.feature for p in self.packets]

    def rssi(self) -> list[int]:
        return [p.rssi for p in self.packets]
