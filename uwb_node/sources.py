"""Where UWB data comes from: a DWM1001 over its serial port, a DecaRanging log, a recording.

A source runs in a thread of its own (``run(emit, stop)``) and hands what the
:class:`~uwb_node.ingest.UwbIngest` passed (CIRs and ranges, in arrival order) to ``emit``.
The ``log`` and ``bag`` sources replay at ``rate`` times their recorded pace on the wall clock
(``rate`` 0: as fast as possible); a log is stamped from the node's clock at the start plus the
chip's elapsed time, a recording keeps its stamps.
"""

import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from uwb_node.config import UwbConfig
from uwb_node.decaranging import log_measurements, open_log, read_log
from uwb_node.dwm1001 import LEC, SHELL_MODE, is_shell_chatter, parse_lec
from uwb_node.ingest import UwbIngest
from wais_ros.core.errors import WaisError
from wais_ros.core.time import NS_PER_S
from wais_ros.core.uwb import (
    UWB_CIR,
    UWB_RANGE,
    UwbCirSample,
    UwbRangeMeasurement,
    cir_from_msg,
    range_from_msg,
)

Measurement = UwbCirSample | UwbRangeMeasurement
Emit = Callable[[list[Measurement]], None]
Clock = Callable[[], int]
#: seconds the DWM1001 shell needs after the double Enter before it takes a command
SHELL_START_S = 1.0
#: serial read timeout: bounds how late a stop is noticed
READ_TIMEOUT_S = 0.2
#: bytes a DWM1001 line can hold (``lec`` with 15 anchors: ~600); longer is no report
MAX_LINE_BYTES = 4096


def _feed(ingest: UwbIngest, item: Measurement) -> Measurement | None:
    if isinstance(item, UwbCirSample):
        return ingest.cir(item)
    return ingest.range(item)


def _replay(
    items: Iterable[Measurement], ingest: UwbIngest, rate: float, emit: Emit, stop: threading.Event
) -> bool:
    """Emit ``items`` at ``rate`` times the pace of their stamps; False when stopped."""
    anchor: tuple[int, float] | None = None
    for item in items:
        if rate > 0:
            if anchor is None:
                anchor = (item.stamp_ns, time.monotonic())
            due = anchor[1] + (item.stamp_ns - anchor[0]) / NS_PER_S / rate
            if stop.wait(max(0.0, due - time.monotonic())):
                return False
        elif stop.is_set():
            return False
        kept = _feed(ingest, item)
        if kept is not None:
            emit([kept])
    return True


class LogSource:
    """A DecaRanging log of a DW1000 (``.log`` or ``.log.gz``), replayed on the chip's times."""

    def __init__(self, config: UwbConfig, ingest: UwbIngest, now_ns: Clock) -> None:
        self.config, self.ingest, self.now_ns = config, ingest, now_ns
        if not Path(config.path).is_file():
            raise WaisError(f"path: DecaRanging log not found: {config.path}")

    def run(self, emit: Emit, stop: threading.Event) -> None:
        c = self.config
        while True:
            with open_log(c.path) as lines:
                items = log_measurements(
                    read_log(lines, self.ingest),
                    self.now_ns(),
                    c.source_anchor_id,
                    c.source_tag_id,
                    c.frame_id,
                )
                if not _replay(items, self.ingest, c.rate, emit, stop) or not c.loop:
                    return


class BagSource:
    """The ``/uwb/cir`` and ``/uwb/range`` of a rosbag2 or ROS 1 recording."""

    def __init__(self, config: UwbConfig, ingest: UwbIngest) -> None:
        from wais_ros.core.bags.io import topics_of  # rosbags only for the bag source

        self.config, self.ingest = config, ingest
        present = topics_of(config.path)
        self.topics = sorted(t for t, kind in present.items() if kind in (UWB_CIR, UWB_RANGE))
        if not self.topics:
            listed = ", ".join(sorted(present)) or "none"
            raise WaisError(f"{config.path} has no UwbCir or UwbRange topic (it has: {listed})")

    def _items(self) -> Iterator[Measurement]:
        from wais_ros.core.bags.io import read_messages

        for message in read_messages(self.config.path, self.topics, self.ingest.counters):
            try:
                if message.msgtype == UWB_CIR:
                    yield cir_from_msg(message.msg)
                else:
                    yield range_from_msg(message.msg)
            except ValueError:
                self.ingest.drop("bad_uwb_message")

    def run(self, emit: Emit, stop: threading.Event) -> None:
        while _replay(self._items(), self.ingest, self.config.rate, emit, stop):
            if not self.config.loop:
                return


class SerialSource:
    """A DWM1001 tag's UART shell: ``lec`` reports, one range per anchor, stamped on arrival.

    Counters: ``lec_lines``; drops ``bad_lec_line`` (a line that is not a whole report: noise,
    a wrong baud rate, a garbled report; the shell's prompt and echo are skipped),
    ``overlong_line`` (``MAX_LINE_BYTES`` without an end of line). A line cut by the read
    timeout waits for its rest. A port that goes away (unplugged) raises: the node ends.
    """

    def __init__(self, config: UwbConfig, ingest: UwbIngest, now_ns: Clock) -> None:
        import serial  # pyserial, only for this source

        self.config, self.ingest, self.now_ns = config, ingest, now_ns
        try:
            self.port = serial.Serial(config.port, config.baudrate, timeout=READ_TIMEOUT_S)
        except (serial.SerialException, ValueError) as exc:
            raise WaisError(f"port: cannot open {config.port}: {exc}") from None

    def _start_reports(self, stop: threading.Event) -> None:
        """Shell mode (two Enters), then ``lec``: the module reports at its update rate."""
        self.port.write(SHELL_MODE)
        self.port.flush()
        if stop.wait(SHELL_START_S):
            return
        self.port.reset_input_buffer()  # the shell's banner and prompt
        self.port.write(LEC)
        self.port.flush()

    def _ranges(self, line: str, stamp_ns: int) -> list[UwbRangeMeasurement]:
        if is_shell_chatter(line):
            return []
        report = parse_lec(line)
        if report is None:
            self.ingest.drop("bad_lec_line")
            return []
        self.ingest.count("lec_lines")
        c = self.config
        return [
            UwbRangeMeasurement(
                stamp_ns=stamp_ns,
                anchor_id=a.anchor_id,
                tag_id=c.source_tag_id,
                range_m=a.distance_m,
                anchor_position=a.position,
                frame_id=c.frame_id,
            )
            for a in report.anchors
        ]

    def run(self, emit: Emit, stop: threading.Event) -> None:
        try:
            self._start_reports(stop)
            start = b""  # a line the read timeout cut, waiting for its rest
            while not stop.is_set():
                raw = self.port.readline()
                if not raw.endswith(b"\n"):  # nothing yet, or cut by the timeout
                    start += raw
                    if len(start) > MAX_LINE_BYTES:
                        self.ingest.drop("overlong_line")
                        start = b""
                    continue
                raw, start = start + raw, b""
                if not raw.strip():
                    continue
                stamp = self.now_ns()
                text = raw.decode("ascii", errors="replace")
                kept = [r for r in (self.ingest.range(m) for m in self._ranges(text, stamp)) if r]
                if kept:
                    emit(list(kept))
        finally:
            self.port.close()


def open_source(
    config: UwbConfig, ingest: UwbIngest, now_ns: Clock
) -> SerialSource | LogSource | BagSource:
    """The configured source, opened (port, file checks): errors here are start-up errors."""
    if config.source == "serial":
        return SerialSource(config, ingest, now_ns)
    if config.source == "log":
        return LogSource(config, ingest, now_ns)
    return BagSource(config, ingest)
