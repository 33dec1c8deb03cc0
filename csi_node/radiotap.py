"""RSSI for Nexmon frames from a radiotap monitor capture of the same air (``tcpdump -i mon0``).

The plain Nexmon payload carries no RSSI. A monitor-mode capture taken beside it (link type 127,
IEEE 802.11 + radiotap) gives each received 802.11 frame its ``dBm antenna signal``; the CSI
frame and the monitor's copy share the transmitter MAC (addr2) and the 12-bit sequence number,
which is what they are matched on (the two captures' clocks differ by a constant offset, 0.1 to
0.5 s in the muTrack captures, so stamps are not used). A retried frame appears once per attempt
with one sequence number: its last copy is taken, the attempt the receiver acknowledged.
A monitor somewhere else in the room measures its own RSSI, not the AP's: say so where it
matters. Sequence numbers wrap after 4096 frames of one transmitter; for longer captures the
match would need the stamps too.
"""

import struct
from collections.abc import Iterator
from pathlib import Path

from csi_node.pcap import PcapReader
from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import CsiFrame

LINKTYPE_RADIOTAP = 127
#: radiotap fields before the antenna signal (bit 5): (alignment, size) of bits 0..4
_FIELDS_BEFORE_SIGNAL = ((8, 8), (1, 1), (1, 1), (2, 4), (2, 2))
_SIGNAL_BIT = 5
_FLAGS_BIT = 1
_FLAG_BAD_FCS = 0x40
_EXTENDED = 1 << 31


class _RadiotapReader(PcapReader):
    """The capture reader, for 802.11 + radiotap records (no UDP inside)."""

    def __init__(self, path: str | Path, counters: Counters) -> None:
        super().__init__(path, 0, counters)

    def _check_linktype(self, linktype: int) -> None:
        if linktype != LINKTYPE_RADIOTAP:
            raise WaisError(f"{self.path}: link type {linktype} is not 802.11 + radiotap (127)")

    def records(self) -> Iterator[bytes]:
        """Every record's bytes (radiotap header, then the 802.11 frame), in order."""
        for _, _, record in self._records():
            yield record


def radiotap_rssi(frame: bytes) -> tuple[bytes, int, int] | str:
    """``(addr2, sequence number, dBm)`` of one radiotap record, or the reason it has none."""
    if len(frame) < 8:
        return "short_frame"
    length = struct.unpack_from("<H", frame, 2)[0]
    present = struct.unpack_from("<I", frame, 4)[0]
    offset = 8
    word = present
    while word & _EXTENDED:  # further presence words (other namespaces) follow
        if offset + 4 > length:
            return "bad_radiotap"
        word = struct.unpack_from("<I", frame, offset)[0]
        offset += 4
    if not present & (1 << _SIGNAL_BIT):
        return "no_signal_field"
    flags = 0
    for bit, (align, size) in enumerate(_FIELDS_BEFORE_SIGNAL):
        if present & (1 << bit):
            offset += -offset % align
            if bit == _FLAGS_BIT:
                flags = frame[offset]
            offset += size
    if offset >= length or len(frame) < length + 24:
        return "short_frame"
    if flags & _FLAG_BAD_FCS:
        return "bad_fcs"
    dbm = struct.unpack_from("b", frame, offset)[0]
    header = frame[length:]
    if (header[0] >> 2) & 3 == 1:  # control frames carry no sequence number
        return "control_frame"
    seq = struct.unpack_from("<H", header, 22)[0] >> 4
    return bytes(header[10:16]), seq, dbm


class RadiotapRssi:
    """RSSI per (transmitter, sequence number) of a monitor capture; fills it into frames."""

    def __init__(self, path: str | Path, counters: Counters | None = None) -> None:
        #: its own counters by default: records without RSSI are no drop of the CSI ingest
        self.counters = counters or Counters("radiotap")
        self.table: dict[tuple[bytes, int], int] = {}
        reader = _RadiotapReader(path, self.counters)
        for record in reader.records():
            entry = radiotap_rssi(record)
            if isinstance(entry, str):
                self.counters.drop(entry)
                continue
            mac, seq, dbm = entry
            self.table[(mac, seq)] = dbm  # the last copy: the acknowledged attempt
        self.counters.count("frames_with_rssi", len(self.table))

    def fill(self, frame: CsiFrame) -> CsiFrame:
        """``frame`` with the monitor's RSSI of its (MAC, sequence number), counted; frames the
        monitor did not hear keep theirs (0 = unknown for the plain Nexmon build)."""
        dbm = self.table.get((frame.txmac, frame.seq))
        if dbm is None:
            self.counters.count("rssi_not_in_radiotap")
            return frame
        frame.rssi = dbm
        self.counters.count("rssi_from_radiotap")
        return frame
