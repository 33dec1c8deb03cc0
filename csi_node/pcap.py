"""Captures as ``tcpdump -w`` writes them: UDP payloads of the Nexmon port, with capture times.

Classic pcap (either byte order, micro- or nanosecond stamps) and pcapng (section header,
interface description, enhanced and simple packet blocks, per-interface ``if_tsresol``), with
Ethernet, Linux cooked (SLL, SLL2) and raw IPv4 link types. A capture that is not one of these
is a :class:`WaisError` at open; a damaged record later on is a counted drop, the read going on
at the next record that is whole (a torn end: the read ends there).
"""

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError

LINKTYPE_ETHERNET = 1
LINKTYPE_RAW = 101
LINKTYPE_LINUX_SLL = 113
LINKTYPE_IPV4 = 228
LINKTYPE_LINUX_SLL2 = 276
#: bytes of link header before the IP header, and where its ethertype (0x0800 = IPv4) sits
_LINK_HEADERS = {
    LINKTYPE_ETHERNET: (14, 12),
    LINKTYPE_LINUX_SLL: (16, 14),
    LINKTYPE_LINUX_SLL2: (20, 0),
    LINKTYPE_RAW: (0, None),
    LINKTYPE_IPV4: (0, None),
}
_PCAP_MAGIC = {
    b"\xd4\xc3\xb2\xa1": ("<", 1000),
    b"\xa1\xb2\xc3\xd4": (">", 1000),
    b"\x4d\x3c\xb2\xa1": ("<", 1),
    b"\xa1\xb2\x3c\x4d": (">", 1),
}
_PCAPNG_SHB = 0x0A0D0D0A
_PCAPNG_IDB = 1
_PCAPNG_SPB = 3
_PCAPNG_EPB = 6
_PCAPNG_BLOCKS = (_PCAPNG_SHB, _PCAPNG_IDB, _PCAPNG_SPB, _PCAPNG_EPB)
#: the snap length assumed when a pcap header gives 0, and how far from the last good record's
#: time a record found by resynchronising may be
_MAX_SNAPLEN = 262_144
_RESYNC_WINDOW_S = 3600
#: how far past a damaged pcapng block the next whole one is looked for
_RESYNC_SPAN = 1 << 20


class CapturedPacket(NamedTuple):
    """One UDP payload and its capture time."""

    stamp_ns: int
    payload: bytes


def _udp_payload(frame: bytes, linktype: int, port: int) -> bytes | str:
    """The UDP payload to ``port`` in one captured frame, or the reason it has none."""
    offset, ethertype_at = _LINK_HEADERS[linktype]
    if len(frame) < offset + 20:
        return "short_frame"
    if ethertype_at is not None and frame[ethertype_at : ethertype_at + 2] != b"\x08\x00":
        return "not_ipv4"
    version_ihl = frame[offset]
    if version_ihl >> 4 != 4:
        return "not_ipv4"
    if frame[offset + 9] != 17:
        return "not_udp"
    udp = offset + 4 * (version_ihl & 0x0F)
    if len(frame) < udp + 8:
        return "short_frame"
    dst_port, length = struct.unpack_from(">HH", frame, udp + 2)
    if dst_port != port:
        return "other_port"
    end = udp + length
    if length < 8 or end > len(frame):
        return "truncated_udp"
    return frame[udp + 8 : end]


class PcapReader:
    """Reads one capture's UDP payloads to ``port``; drops go to ``counters``."""

    def __init__(self, path: str | Path, port: int, counters: Counters) -> None:
        self.path = Path(path)
        self.port = port
        self.counters = counters
        try:
            self.data = self.path.read_bytes()
        except OSError as exc:
            raise WaisError(f"cannot read capture {self.path}: {exc.strerror}") from None
        head = self.data[:4]
        if head in _PCAP_MAGIC:
            self._records = self._pcap_records
            if len(self.data) < 24:
                raise WaisError(f"{self.path}: truncated pcap header")
            self._endian, self._ticks_ns = _PCAP_MAGIC[head]
            self._linktype = struct.unpack_from(self._endian + "I", self.data, 20)[0] & 0xFFFF
            self._check_linktype(self._linktype)
        elif len(head) == 4 and struct.unpack("<I", head)[0] == _PCAPNG_SHB:
            self._records = self._pcapng_records
        else:
            raise WaisError(f"{self.path} is not a pcap or pcapng capture")

    def _check_linktype(self, linktype: int) -> None:
        if linktype not in _LINK_HEADERS:
            raise WaisError(
                f"{self.path}: link type {linktype} not supported "
                "(Ethernet, Linux cooked SLL/SLL2 or raw IPv4)"
            )

    def __iter__(self) -> Iterator[CapturedPacket]:
        for stamp_ns, linktype, frame in self._records():
            payload = _udp_payload(frame, linktype, self.port)
            if isinstance(payload, str):
                self.counters.drop(f"capture/{payload}")
                continue
            yield CapturedPacket(stamp_ns, payload)

    def batches(self, size: int) -> Iterator[tuple[list[int], np.ndarray]]:
        """``(stamps_ns, payload rows)``: runs of up to ``size`` equal-length payloads, in order.

        The fast path for reading a whole capture: a classic pcap whose records all have one
        size is cut into rows at once; otherwise records are walked one by one and runs of
        same-size frames are checked and cut with array operations.
        """
        uniform = self._uniform_records() if self._records == self._pcap_records else None
        if uniform is not None:
            stamps, frames = uniform
            for start in range(0, len(stamps), size):
                yield from self._cut_rows(
                    stamps[start : start + size], frames[start : start + size], self._linktype
                )
            return
        stamps = []
        chunk: list[bytes] = []
        linktype = -1  # none yet: compared only once chunk holds a frame
        for stamp, kind, frame in self._records():
            if chunk and (len(frame) != len(chunk[0]) or kind != linktype or len(chunk) >= size):
                yield from self._cut(stamps, chunk, linktype)
                stamps, chunk = [], []
            stamps.append(stamp)
            chunk.append(frame)
            linktype = kind
        if chunk:
            yield from self._cut(stamps, chunk, linktype)

    def _uniform_records(self) -> tuple[list[int], np.ndarray] | None:
        """Stamps and frame rows of a classic pcap whose records all have one size, else None."""
        data = self.data
        if len(data) < 40:
            return None
        included = struct.unpack_from(self._endian + "I", data, 32)[0]
        record = 16 + included
        n = (len(data) - 24) // record
        if n == 0 or (len(data) - 24) % record:
            return None
        table = np.frombuffer(data, dtype=np.uint8, count=n * record, offset=24).reshape(n, record)
        head = table[:, :16].copy().view(self._endian + "u4")
        if not (head[:, 2] == included).all():
            return None
        stamps = head[:, 0].astype(np.int64) * 1_000_000_000 + head[:, 1].astype(np.int64) * (
            self._ticks_ns
        )
        return stamps.tolist(), table[:, 16:]

    def _cut(
        self, stamps: list[int], frames: list[bytes], linktype: int
    ) -> Iterator[tuple[list[int], np.ndarray]]:
        rows = np.frombuffer(b"".join(frames), dtype=np.uint8).reshape(len(frames), -1)
        yield from self._cut_rows(stamps, rows, linktype)

    def _cut_rows(
        self, stamps: list[int], rows: np.ndarray, linktype: int
    ) -> Iterator[tuple[list[int], np.ndarray]]:
        """The UDP payload rows of equal-length frames; odd ones go the per-packet way."""
        offset, ethertype_at = _LINK_HEADERS[linktype]
        length = rows.shape[1]
        udp = offset + 20
        if length >= udp + 8:
            ip = rows[:, offset:]
            uniform = (ip[:, 0] == 0x45) & (ip[:, 9] == 17)
            if ethertype_at is not None:
                uniform &= (rows[:, ethertype_at] == 8) & (rows[:, ethertype_at + 1] == 0)
            ports = rows[:, udp + 2 : udp + 4].astype(np.int64)
            udp_length = rows[:, udp + 4 : udp + 6].astype(np.int64)
            uniform &= (ports[:, 0] << 8 | ports[:, 1]) == self.port
            uniform &= (udp_length[:, 0] << 8 | udp_length[:, 1]) == length - udp
        else:
            uniform = np.zeros(len(rows), dtype=bool)
        if uniform.all():
            yield stamps, rows[:, udp + 8 :]
            return
        # Mixed run: decide frame by frame (counting the reasons), keeping arrival order.
        for i, frame in enumerate(rows):
            payload = _udp_payload(frame.tobytes(), linktype, self.port)
            if isinstance(payload, str):
                self.counters.drop(f"capture/{payload}")
                continue
            yield [stamps[i]], np.frombuffer(payload, dtype=np.uint8).reshape(1, -1)

    def _truncated(self) -> None:
        self.counters.drop("capture/truncated_record")

    def _pcap_header(self, offset: int, snaplen: int) -> tuple[int, int, int] | None:
        """``(sec, frac, included)`` of a pcap record header that can be one, else None."""
        data = self.data
        if offset + 16 > len(data):
            return None
        sec, frac, included, original = struct.unpack_from(self._endian + "IIII", data, offset)
        if included > snaplen or offset + 16 + included > len(data):
            return None
        if frac >= 1_000_000_000 // self._ticks_ns or included > original:
            return None
        return sec, frac, included

    def _pcap_resync(self, offset: int, last_sec: int, snaplen: int) -> int | None:
        """The next offset after ``offset`` that starts a plausible record (near ``last_sec``)
        followed by another one or by the end of the file; None if there is none."""
        # A record whose length was damaged ends within one snap length of its start.
        for candidate in range(offset + 1, min(len(self.data) - 15, offset + 17 + snaplen)):
            header = self._pcap_header(candidate, snaplen)
            if header is None or abs(header[0] - last_sec) > _RESYNC_WINDOW_S:
                continue
            end = candidate + 16 + header[2]
            if end == len(self.data) or self._pcap_header(end, snaplen) is not None:
                return candidate
        return None

    def _pcap_records(self) -> Iterator[tuple[int, int, bytes]]:
        """Records in file order; a damaged header (a length past the snap length or the end
        of the file) is skipped, the read going on at the next plausible record."""
        data, ticks = self.data, self._ticks_ns
        snaplen = struct.unpack_from(self._endian + "I", data, 16)[0] or _MAX_SNAPLEN
        offset, last_sec = 24, None
        while offset < len(data):
            header = self._pcap_header(offset, snaplen)
            if header is None:
                resumed = None
                if last_sec is not None:
                    resumed = self._pcap_resync(offset, last_sec, snaplen)
                if resumed is None:
                    self._truncated()
                    return
                self.counters.drop("capture/corrupt_record")
                offset = resumed
                continue
            last_sec, frac, included = header
            offset += 16
            yield (
                last_sec * 1_000_000_000 + frac * ticks,
                self._linktype,
                data[offset : offset + included],
            )
            offset += included

    def _pcapng_block(self, offset: int, endian: str) -> int | None:
        """The length of a block at ``offset`` that is whole (its trailing length repeats the
        leading one), else None."""
        data = self.data
        if offset + 12 > len(data):
            return None
        length: int = struct.unpack_from(endian + "I", data, offset + 4)[0]
        if length < 12 or length % 4 or offset + length > len(data):
            return None
        if struct.unpack_from(endian + "I", data, offset + length - 4)[0] != length:
            return None
        return length

    def _pcapng_resync(self, offset: int, endian: str) -> int | None:
        """The next 4-byte aligned offset, within ``_RESYNC_SPAN``, that starts a whole block of
        a known type."""
        end = min(len(self.data) - 11, offset + _RESYNC_SPAN)
        for candidate in range(offset + 4, end, 4):
            block_type = struct.unpack_from(endian + "I", self.data, candidate)[0]
            if block_type in _PCAPNG_BLOCKS and self._pcapng_block(candidate, endian):
                return candidate
        return None

    def _pcapng_records(self) -> Iterator[tuple[int, int, bytes]]:
        data = self.data
        offset = 0
        endian = "<"
        interfaces: list[tuple[int, int] | None] = []  # (linktype, ticks per second)
        while offset < len(data):
            if offset + 12 > len(data):
                self._truncated()
                return
            block_type = struct.unpack_from(endian + "I", data, offset)[0]
            if block_type == _PCAPNG_SHB:
                bom = data[offset + 8 : offset + 12]
                endian = "<" if bom == b"\x4d\x3c\x2b\x1a" else ">"
                interfaces = []
            length = self._pcapng_block(offset, endian)
            if length is None:
                resumed = self._pcapng_resync(offset, endian) if offset else None
                if resumed is None:
                    self._truncated()
                    return
                self.counters.drop("capture/corrupt_block")
                offset = resumed
                continue
            body = data[offset + 8 : offset + length - 4]
            offset += length
            if block_type == _PCAPNG_IDB:
                interfaces.append(self._interface(body, endian))
            elif block_type == _PCAPNG_EPB and len(body) >= 20:
                iface, high, low, included, _ = struct.unpack_from(endian + "IIIII", body)
                if iface >= len(interfaces) or interfaces[iface] is None:
                    self.counters.drop("capture/unknown_interface")
                    continue
                if 20 + included > len(body):
                    self.counters.drop("capture/corrupt_block")
                    continue
                linktype, per_second = interfaces[iface]
                ticks = (high << 32) | low
                yield ticks * 1_000_000_000 // per_second, linktype, body[20 : 20 + included]
            elif block_type == _PCAPNG_SPB and interfaces and len(body) >= 4:
                # Simple packets carry no time stamp: they cannot be replayed on time.
                self.counters.drop("capture/no_timestamp")

    def _interface(self, body: bytes, endian: str) -> tuple[int, int] | None:
        """``(linktype, ticks per second)`` of an interface block; None (counted) if it is too
        short to say, so that the packets on it are dropped and the others kept."""
        if len(body) < 8:
            self.counters.drop("capture/empty_interface_block")
            return None
        linktype = struct.unpack_from(endian + "H", body)[0]
        self._check_linktype(linktype)
        per_second = 1_000_000
        offset = 8
        while offset + 4 <= len(body):
            code, length = struct.unpack_from(endian + "HH", body, offset)
            if code == 0:
                break
            if code == 9 and length == 1:  # if_tsresol
                value = body[offset + 4]
                per_second = 2 ** (value & 0x7F) if value & 0x80 else 10 ** (value & 0x7F)
            offset += 4 + (length + 3) // 4 * 4
        return linktype, per_second


def write_pcap(path: str | Path, packets: list[CapturedPacket], port: int = 5500) -> None:
    """A classic little-endian pcap of UDP packets to ``port`` over Ethernet (microseconds).

    What ``tcpdump -w`` writes for the Nexmon stream; for tests and synthetic captures.
    """
    out = [struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, LINKTYPE_ETHERNET)]
    for stamp_ns, payload in packets:
        udp = struct.pack(">HHHH", port, port, 8 + len(payload), 0) + payload
        ip = struct.pack(
            ">BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 1, 0, 64, 17, 0, bytes(4), bytes(4)
        )
        frame = b"\xff" * 6 + b"NEXMON" + b"\x08\x00" + ip + udp
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        out.append(struct.pack("<IIII", sec, nsec // 1000, len(frame), len(frame)) + frame)
    Path(path).write_bytes(b"".join(out))
