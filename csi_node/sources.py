"""Where CSI comes from: the radio's UDP stream, or a capture or recording replayed on time.

The ``pcap`` and ``bag`` sources are the replay driver that stands in for the radio. A source
runs in a thread of its own (``run(emit, stop)``) and hands frames to ``emit`` as they close.
Recorded items are released by a :class:`Pacer`: at ``rate`` times their recorded pace on the
wall clock (``rate`` 0: as fast as possible), or, under ``use_sim_time``, when the ROS clock
(``/clock``, e.g. from ``wais replay`` of the same session) passes their recorded stamp.
"""

import os
import select
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.pcap import PcapReader
from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import CsiFrame
from wais_ros.core.messages import frame_from_wifi
from wais_ros.core.time import NS_PER_S, jump_back_ns, s_to_ns
from wais_ros.core.topics import Root

Emit = Callable[[list[CsiFrame]], None]
Clock = Callable[[], int]
WIFI = "rf_msgs/msg/Wifi"
#: packets handed to the decoder at once when nothing has to wait (fast replay, bursts)
CHUNK = 256
#: payload rows decoded at once from a capture
DECODE_ROWS = 256
#: how long the UDP source sleeps while no frame is waiting for packets (bounds how late a stop
#: is noticed); while one is waiting it wakes every frame_timeout / 2 to close it on time
IDLE_WAIT_S = 0.5
#: the kernel's UDP socket tables (columns: ... inode ref pointer drops)
UDP_TABLES = ("/proc/net/udp", "/proc/net/udp6")


class Pacer:
    """Waits until a recorded stamp is due: wall clock at ``rate``, or the ROS (sim) clock."""

    def __init__(self, rate: float, stop: threading.Event, sim_clock: Clock | None = None) -> None:
        self.rate = rate
        self.stop = stop
        self.sim_clock = sim_clock
        self._anchor: tuple[int, float] | None = None

    def _delay(self, stamp_ns: int) -> float:
        """Seconds until ``stamp_ns`` is due (<= 0: due now)."""
        if self.sim_clock is not None:
            return (stamp_ns - self.sim_clock()) / NS_PER_S
        if self.rate == 0:
            return 0.0
        if self._anchor is None:
            self._anchor = (stamp_ns, time.monotonic())
        first_stamp, first_wall = self._anchor
        return first_wall + (stamp_ns - first_stamp) / NS_PER_S / self.rate - time.monotonic()

    def is_due(self, stamp_ns: int) -> bool:
        return self._delay(stamp_ns) <= 0

    def wait(self, stamp_ns: int) -> bool:
        """Block until ``stamp_ns`` is due; False when stopped meanwhile."""
        while (delay := self._delay(stamp_ns)) > 0:
            # Sim time can jump: look at the clock again at least every 10 ms.
            step = min(delay, 0.01) if self.sim_clock is not None else delay
            if self.stop.wait(step):
                return False
        return not self.stop.is_set()

    def new_pass(self, last_stamp_ns: int) -> bool:
        """Before replaying again (``loop``): re-anchor, or wait for the sim clock to go back."""
        self._anchor = None
        if self.sim_clock is None:
            return not self.stop.is_set()
        while self.sim_clock() >= last_stamp_ns:
            if self.stop.wait(0.01):
                return False
        return True


def _replay(
    items: Iterable[tuple[int, Any]],
    pacer: Pacer,
    handle: Callable[[list[tuple[int, Any]]], None],
    before_wait: Callable[[int], None],
) -> int | None:
    """Hand ``(stamp, item)`` s to ``handle`` when due, in chunks.

    Returns the last stamp handed on, or None when stopped (or nothing was there).
    """
    chunk: list[tuple[int, Any]] = []
    last = None
    for stamp, item in items:
        if not pacer.is_due(stamp):
            if chunk:
                handle(chunk)
                chunk = []
            before_wait(stamp)
            if not pacer.wait(stamp):
                return None
        chunk.append((stamp, item))
        last = stamp
        if len(chunk) >= CHUNK:
            handle(chunk)
            chunk = []
    if chunk:
        handle(chunk)
    return last


def udp_socket_drops(inode: int, tables: tuple[str, ...] = UDP_TABLES) -> int | None:
    """The ``drops`` column of the socket with ``inode`` in ``/proc/net/udp`` (Linux)."""
    for table in tables:
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 12 and fields[9] == str(inode):
                return int(fields[12])
    return None


class UdpSource:
    """Nexmon's UDP stream; each packet stamped on ``now_ns`` (the ROS clock) as it is read."""

    def __init__(self, config: CsiConfig, ingest: CsiIngest, now_ns: Clock) -> None:
        self.ingest = ingest
        self.now_ns = now_ns
        self.timeout_s = config.frame_timeout / 2
        self.timeout_ns = s_to_ns(config.frame_timeout)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            self.sock.bind((config.bind_address, config.port))
        except (OSError, OverflowError) as exc:
            self.sock.close()
            reason = getattr(exc, "strerror", None) or str(exc)
            raise WaisError(
                f"bind_address/port: cannot listen on {config.bind_address}:{config.port}: {reason}"
            ) from None
        self.sock.setblocking(False)
        self.inode = os.fstat(self.sock.fileno()).st_ino

    def kernel_drops(self) -> int | None:
        """Datagrams the kernel dropped on this socket (receive buffer full: the reader fell
        behind), from the ``drops`` column of ``/proc/net/udp``; None where that is not known."""
        return udp_socket_drops(self.inode)

    @property
    def address(self) -> tuple[str, int]:
        """The bound address (the real port when ``port`` was 0)."""
        address: tuple[str, int] = self.sock.getsockname()
        return address

    def _drain(self) -> tuple[list[int], list[bytes]]:
        stamps: list[int] = []
        payloads: list[bytes] = []
        while len(payloads) < CHUNK:
            try:
                payload = self.sock.recv(65536)
            except BlockingIOError:
                break
            stamps.append(self.now_ns())
            payloads.append(payload)
        return stamps, payloads

    def run(self, emit: Emit, stop: threading.Event) -> None:
        # A frame can only be waiting until frame_timeout after the last packet: past that one
        # expire() closes every frame, and the loop may sleep until the next packet or a stop.
        waiting_until: int | None = None
        try:
            while not stop.is_set():
                timeout = IDLE_WAIT_S if waiting_until is None else self.timeout_s
                readable, _, _ = select.select([self.sock], [], [], timeout)
                if readable:
                    stamps, payloads = self._drain()
                    if payloads:
                        emit(self.ingest.packets(stamps, payloads))
                        waiting_until = stamps[-1] + self.timeout_ns
                if waiting_until is not None:
                    now = self.now_ns()
                    emit(self.ingest.expire(now))
                    if now > waiting_until or jump_back_ns(now, waiting_until):
                        waiting_until = None
        finally:
            self.sock.close()


def capture_frames(reader: PcapReader, ingest: CsiIngest) -> Iterator[CsiFrame]:
    """Every frame of a capture, as fast as possible (``wais ingest``, the offline tools).

    Single-threaded use: frames are yielded one by one as they close (see
    :meth:`FrameAssembler.stream`), not under the ingest lock.
    """
    for stamps, rows in reader.batches(DECODE_ROWS):
        for batch in ingest.decoder.decode_rows(stamps, rows):
            yield from ingest.assembler.stream(batch)
    yield from ingest.flush()


class PcapSource:
    """A ``tcpdump -w`` capture of the Nexmon port, stamped with its capture times."""

    def __init__(
        self, config: CsiConfig, ingest: CsiIngest, sim_clock: Clock | None = None
    ) -> None:
        self.config = config
        self.ingest = ingest
        self.sim_clock = sim_clock
        # Open now: a missing or unreadable capture is a start-up error.
        self.reader = PcapReader(config.path, config.port, ingest.counters)

    def run(self, emit: Emit, stop: threading.Event) -> None:
        pacer = Pacer(self.config.rate, stop, self.sim_clock)

        def handle(chunk: list[tuple[int, bytes]]) -> None:
            emit(self.ingest.packets([s for s, _ in chunk], [p for _, p in chunk]))

        def before_wait(stamp: int) -> None:
            emit(self.ingest.expire(stamp))

        while True:
            last = _replay(self.reader, pacer, handle, before_wait)
            emit(self.ingest.flush())
            if last is None or not self.config.loop or not pacer.new_pass(last):
                return


def wifi_topics(path: str | Path) -> list[str]:
    """The ``rf_msgs/Wifi`` topics to replay: ``/csi`` if present, else every Wifi topic."""
    from wais_ros.core.bags.io import topics_of  # rosbags (~13 MB) only for the bag source

    topics = topics_of(path)
    if topics.get(Root.CSI) == WIFI:
        return [Root.CSI]
    wifi = sorted(t for t, kind in topics.items() if kind == WIFI)
    if not wifi:
        present = ", ".join(sorted(topics)) or "none"
        raise WaisError(f"{path} has no /csi (no rf_msgs/Wifi topic; it has: {present})")
    return wifi


class BagSource:
    """The ``/csi`` of a rosbag2 or ROS 1 recording, paced by its recorded times."""

    def __init__(
        self, config: CsiConfig, ingest: CsiIngest, sim_clock: Clock | None = None
    ) -> None:
        self.config = config
        self.ingest = ingest
        self.sim_clock = sim_clock
        self.topics = wifi_topics(config.path)

    def _frames(self) -> Iterator[tuple[int, CsiFrame]]:
        from wais_ros.core.bags.io import read_messages

        for message in read_messages(self.config.path, self.topics, self.ingest.counters):
            try:
                frame = frame_from_wifi(message.msg)
            except ValueError:
                self.ingest.counters.drop("bad_wifi_message")
                continue
            kept = self.ingest.recorded(frame)
            if kept is not None:
                yield message.stamp_ns, kept

    def run(self, emit: Emit, stop: threading.Event) -> None:
        pacer = Pacer(self.config.rate, stop, self.sim_clock)

        def handle(chunk: list[tuple[int, CsiFrame]]) -> None:
            emit([frame for _, frame in chunk])

        while True:
            last = _replay(self._frames(), pacer, handle, lambda _: None)
            if last is None or not self.config.loop or not pacer.new_pass(last):
                return


def open_source(
    config: CsiConfig, ingest: CsiIngest, now_ns: Clock, use_sim_time: bool = False
) -> UdpSource | PcapSource | BagSource:
    """The configured source, opened (bind, file checks): errors here are start-up errors."""
    sim_clock = now_ns if use_sim_time else None
    if config.source == "udp":
        return UdpSource(config, ingest, now_ns)
    if config.source == "pcap":
        return PcapSource(config, ingest, sim_clock)
    return BagSource(config, ingest, sim_clock)
