"""Frame assembly: the (core, stream) packets of one received frame -> one :class:`CsiFrame`.

A frame is the group of packets with the same transmitter MAC and sequence number (docs/FACTS.md
section 4). The radio sends them back to back, so a frame is closed when

- it holds as many (core, stream) pairs as this transmitter's fullest frame so far (complete),
- a packet of another sequence number, or a second packet of a pair it holds, arrives from the
  same transmitter (the radio has moved on), or
- ``timeout_ns`` has passed since its first packet (by packet stamps, so a replay ends up with
  the same frames as the live run).

Stamps that jump back in time (``wais_ros.core.time.jump_back_ns``: a live node's ROS clock under
``use_sim_time`` with ``wais replay --loop``, a wall clock stepped back) start the assembly
afresh: the frames waiting for packets are closed as they are (they would otherwise wait until
the clock came back to them), said once in the log and counted ``restarts_on_time_jump``.

Frames closed with fewer pairs than the fullest one are published too, counted ``incomplete``.
The CSI is the WiROS 4x4 layout (docs/INTERFACE.md, docs/FACTS.md section 3):
``(n_sub, 4 rx, 4 tx)``, zeros for pairs not received, stamped with the receive time of the
frame's first packet.
"""

import logging
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from csi_node.nexmon import PacketBatch
from wais_ros.core.counters import Counters
from wais_ros.core.measurements import CsiFrame
from wais_ros.core.recent import RecentKeys
from wais_ros.core.time import jump_back_ns

logger = logging.getLogger(__name__)
N_RX = 4
N_TX = 4
_NEVER = 1 << 63


@dataclass(slots=True)
class _Pending:
    stamp_ns: int
    txmac: bytes
    seq: int
    chan: int
    bw: int
    rssi: int
    fc: int
    ap_id: int
    pairs: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)


@dataclass
class FrameFilter:
    """Which frames to keep: transmitter MACs and centre channels (empty = all)."""

    macs: frozenset[bytes] = frozenset()
    channels: frozenset[int] = frozenset()

    def passes(self, txmac: bytes, chan: int) -> str | None:
        """None when kept, else the drop reason."""
        if self.macs and txmac not in self.macs:
            return "mac_not_allowed"
        if self.channels and chan not in self.channels:
            return "channel_not_allowed"
        return None


class FrameAssembler:
    """Groups decoded packets into frames; one pending frame per transmitter."""

    def __init__(
        self,
        counters: Counters,
        timeout_ns: int,
        rx_id: str = "",
        frame_id: str = "",
        frame_filter: FrameFilter | None = None,
        max_transmitters: int = 4096,
    ) -> None:
        self.counters = counters
        self.timeout_ns = int(timeout_ns)
        self.rx_id = rx_id
        self.frame_id = frame_id
        self.filter = frame_filter or FrameFilter()
        self._pending: dict[bytes, _Pending] = {}
        self._fullest: dict[bytes, int] = {}
        self._ap_ids: dict[bytes, int] = {}
        self._n_ap_ids = 0
        #: bounds the per-transmitter dicts (``wais_ros.core.recent``); an open frame stays
        self._recent: RecentKeys[bytes] = RecentKeys(max_transmitters)
        #: per transmitter: sequence number and pairs of the last frame closed
        self._closed: dict[bytes, tuple[int, set[tuple[int, int]]]] = {}
        self._msg_id = 0
        self._next_expiry = _NEVER
        #: the latest packet stamp, to tell a jump back in time (None: none since a restart)
        self._latest_ns: int | None = None
        self._jump_said = False

    def ap_id(self, txmac: bytes) -> int:
        """A small id per transmitter, by first appearance (stable for a given input)."""
        ap_id = self._ap_ids.get(txmac)
        if ap_id is None:
            ap_id = self._n_ap_ids % 256
            self._n_ap_ids += 1
            self._ap_ids[txmac] = ap_id
        return ap_id

    def heard(self, txmac: bytes) -> None:
        """Mark a transmitter whose frame just closed as heard; forget the state of the least
        recently heard one beyond ``max_transmitters`` (one with a frame open comes back when
        that frame closes, so the tables hold at most the recent and the open ones)."""
        forget = self._recent.touch(txmac)
        if forget is not None:
            self._ap_ids.pop(forget, None)
            self._fullest.pop(forget, None)
            self._closed.pop(forget, None)
            self.counters.count("transmitters_forgotten")

    def add(self, batch: PacketBatch) -> list[CsiFrame]:
        """Add decoded packets in arrival order; returns the frames they close, in order."""
        return list(self.stream(batch))

    def stream(self, batch: PacketBatch) -> Iterator[CsiFrame]:
        """As :meth:`add`, yielding each frame as it closes.

        For readers of whole captures: a consumer that drops each frame before taking the
        next lets the next frame reuse its memory (64 KB each) instead of fresh pages.
        """
        stamps = batch.stamp_ns
        if not stamps:
            return
        top = max(stamps) if self._latest_ns is None else max(self._latest_ns, max(stamps))
        if not jump_back_ns(min(stamps), top):  # the rule: no stamp far behind one before it
            self._latest_ns = top
            yield from self._stream(batch)
            return
        start = 0
        for i, stamp in enumerate(stamps):
            if back_ns := jump_back_ns(stamp, self._latest_ns):
                yield from self._stream(_rows(batch, start, i))
                yield from self._restart(back_ns)
                start = i
            self._latest_ns = max(stamp, self._latest_ns or stamp)
        yield from self._stream(_rows(batch, start, len(stamps)))

    def _restart(self, back_ns: int) -> list[CsiFrame]:
        """The stamps jumped back ``back_ns``: close the waiting frames, forget the last ones."""
        self.counters.count("restarts_on_time_jump")
        if not self._jump_said:
            self._jump_said = True
            logger.warning(
                f"CSI packet stamps jumped back {back_ns / 1e9:.1f} s (a replay looping, a clock "
                "stepped back?): the frames waiting for packets are published as they are and "
                "assembly starts again (said once; counted as restarts_on_time_jump)"
            )
        frames = self.flush()
        self._closed.clear()
        return frames

    def _stream(self, batch: PacketBatch) -> Iterator[CsiFrame]:
        """:meth:`stream` of packets whose stamps do not jump back."""
        filtering = bool(self.filter.macs or self.filter.channels)
        pending_by_mac, fullest, closed = self._pending, self._fullest, self._closed
        bw = batch.bw
        n_sub = batch.csi.shape[1]
        for i, (stamp, mac, seq, chan, pair, values) in enumerate(
            zip(
                batch.stamp_ns,
                batch.txmac,
                batch.seq,
                batch.chan,
                zip(batch.core, batch.stream, strict=True),
                batch.csi,
                strict=True,
            )
        ):
            if pending_by_mac and stamp > self._next_expiry:
                yield from self._expire(stamp)
            if filtering:
                reason = self.filter.passes(mac, chan)
                if reason is not None:
                    self.counters.drop(reason)
                    continue
            last = closed.get(mac)
            if last is not None and last[0] == seq and self._is_late(mac, pair):
                continue
            pending = pending_by_mac.get(mac)
            if pending is None and fullest.get(mac) == 1:
                # one (core, stream) per frame, as single-antenna radios send: no grouping
                closed[mac] = (seq, {pair})
                csi = np.zeros((n_sub, N_RX, N_TX), dtype=np.complex128, order="F")
                csi[:, pair[0], pair[1]] = values
                ap_id = self.ap_id(mac)
                yield self._frame(stamp, mac, seq, chan, bw, batch.rssi[i], batch.fc[i], ap_id, csi)
                continue
            if pending is not None and (
                pending.seq != seq or pair in pending.pairs or pending.bw != bw
            ):
                yield self._close(pending_by_mac.pop(mac))
                pending = None
            if pending is None:
                pending = _Pending(
                    stamp, mac, seq, chan, bw, batch.rssi[i], batch.fc[i], self.ap_id(mac)
                )
                pending_by_mac[mac] = pending
                self._next_expiry = min(self._next_expiry, stamp + self.timeout_ns)
            pending.pairs[pair] = values
            if len(pending.pairs) >= fullest.get(mac, N_RX * N_TX + 1):
                yield self._close(pending_by_mac.pop(mac))

    def _is_late(self, mac: bytes, pair: tuple[int, int]) -> bool:
        """A packet of the frame this transmitter last completed: the frame was closed too early.

        The fullest frame seen so far had fewer pairs than the radio sends; learn the larger
        count and count the packet as a late drop.
        """
        closed = self._closed[mac]
        if pair in closed[1]:
            return False
        closed[1].add(pair)
        self._fullest[mac] = max(self._fullest.get(mac, 0), len(closed[1]))
        self.counters.drop("late_packet")
        return True

    def expire(self, now_ns: int) -> list[CsiFrame]:
        """Frames whose first packet is more than the timeout older than ``now_ns``; every
        waiting frame when ``now_ns`` jumped back in time from the packets' stamps."""
        if back_ns := jump_back_ns(now_ns, self._latest_ns):
            return self._restart(back_ns)
        return self._expire(now_ns)

    def _expire(self, now_ns: int) -> list[CsiFrame]:
        limit = now_ns - self.timeout_ns
        old = sorted((p.stamp_ns, mac) for mac, p in self._pending.items() if p.stamp_ns < limit)
        frames = [self._close(self._pending.pop(mac)) for _, mac in old]
        self._next_expiry = min(
            (p.stamp_ns + self.timeout_ns for p in self._pending.values()), default=_NEVER
        )
        return frames

    def flush(self) -> list[CsiFrame]:
        """Every pending frame (end of a recording: the next, a loop's next pass, may start at
        any time), oldest first."""
        pending = sorted(self._pending.values(), key=lambda p: p.stamp_ns)
        self._pending.clear()
        self._next_expiry = _NEVER
        self._latest_ns = None
        return [self._close(p) for p in pending]

    def _close(self, p: _Pending) -> CsiFrame:
        """The frame of a group that is done (complete or not), counted."""
        n_pairs = len(p.pairs)
        if n_pairs < self._fullest.get(p.txmac, 0):
            self.counters.count("frames_incomplete")
        else:
            self._fullest[p.txmac] = n_pairs
        self._closed[p.txmac] = (p.seq, set(p.pairs))
        n_sub = next(iter(p.pairs.values())).shape[0]
        csi = np.zeros((n_sub, N_RX, N_TX), dtype=np.complex128, order="F")
        for (core, stream), values in p.pairs.items():
            csi[:, core, stream] = values
        return self._frame(p.stamp_ns, p.txmac, p.seq, p.chan, p.bw, p.rssi, p.fc, p.ap_id, csi)

    def _frame(
        self,
        stamp_ns: int,
        txmac: bytes,
        seq: int,
        chan: int,
        bw: int,
        rssi: int,
        fc: int,
        ap_id: int,
        csi: np.ndarray,
    ) -> CsiFrame:
        """A closed group's :class:`CsiFrame`, counted.

        ``csi`` is the frame's own Fortran-ordered 4x4 block: each (rx, tx) column is one
        contiguous run, as ``Wifi`` stores it, so the message copy is one view. One 64 KB block
        per frame (not one per batch), so frames a consumer has dropped hand their memory on.
        """
        self.counters.count("frames")
        self.heard(txmac)
        msg_id = self._msg_id
        self._msg_id = (msg_id + 1) % (1 << 32)
        # positional (a third of the keyword call's cost): CsiFrame's field order, mcs = 0
        return CsiFrame(
            stamp_ns,
            txmac,
            chan,
            bw,
            csi,
            rssi,
            seq,
            ap_id,
            0,
            fc,
            self.rx_id,
            msg_id,
            self.frame_id,
        )


def _rows(batch: PacketBatch, start: int, stop: int) -> PacketBatch:
    """Packets ``start:stop`` of a batch."""
    return PacketBatch(
        batch.stamp_ns[start:stop],
        batch.txmac[start:stop],
        batch.seq[start:stop],
        batch.core[start:stop],
        batch.stream[start:stop],
        batch.chan[start:stop],
        batch.rssi[start:stop],
        batch.fc[start:stop],
        batch.bw,
        batch.csi[start:stop],
    )
