"""DecaRanging logs of a DW1000 (EVK1000, DecaRanging MP 3.x): CIR dumps and two-way ranges.

Per received frame the tool writes a status line ``RX OK WInd(..), HLP(first path, fractional
taps), ..., RSL(dBm), FSL(dBm), ...``, then ``Accum Len N`` and N lines ``I, Q`` (the
accumulator, tap 0 first). Ranging results are separate lines ``Anchor ToF: .. ns Dist: D m
...``. Real logs carry damage as the tool wrote it (``RX E`` error frames without HLP, garbled
or truncated fields, cut dumps): such a block is counted and skipped, never raised. Plain
Python, no rclpy; the reader takes lines (a ``str`` iterator), so a file, a gzip stream or a
test's list all work.
"""

import gzip
import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Protocol, TextIO

import numpy as np

from uwb_node.cir import DW1000_SAMPLE_PERIOD_S
from wais_ros.core.time import NS_PER_S, s_to_ns
from wais_ros.core.uwb import UwbCirSample, UwbRangeMeasurement

_HEADER = re.compile(
    r"^RX OK WInd\(\d+\), HLP\((?P<hlp>\d+\.\d+)\).*"
    r"RSL\((?P<rsl>-?\d+\.\d+)\), FSL\((?P<fsl>-?\d+\.\d+)\)"
)
_ACCUM = re.compile(r"^Accum Len (?P<n>\d+)$")
_TAP = re.compile(r"^(-?\d+), ?(-?\d+)$")
_CREATED = re.compile(r"^File:(?P<t>\d{8}-\d{6})_")
_RX_TIME = re.compile(r"Rx time = (?P<t>\d+\.\d+e[+-]\d+)")
_RANGE = re.compile(r"ToF: (?P<tof>-?\d+(?:\.\d+)?) ns Dist: (?P<dist>-?\d+(?:\.\d+)?) m")
#: the DW1000's 40-bit system time wraps every 2^40 / (128 x 499.2 MHz) s
CHIP_TIME_WRAP_S = 2.0**40 / (128 * 499.2e6)
#: the longest accumulator a DW1000 has (PRF 64 MHz: 1016 taps; 16 MHz: 992)
MAX_TAPS = 1016


@dataclass(frozen=True)
class LogCir:
    """One received frame's CIR with the chip's own figures."""

    line: int  # line number of the status line, 1-based
    rx_time_s: float  # the chip's reception time (wraps at CHIP_TIME_WRAP_S); NaN = not logged
    first_path_index: float  # the chip's HLP, taps (fractional)
    rsl_dbm: float
    fsl_dbm: float
    cir: np.ndarray  # complex128, tap 0 first


@dataclass(frozen=True)
class LogRange:
    """One two-way-ranging result."""

    line: int
    tof_s: float
    range_m: float


LogRecord = LogCir | LogRange


class Drops(Protocol):
    """Where damage is counted (a ``Counters``, or the thread-safe ``UwbIngest``)."""

    def drop(self, reason: str, n: int = 1) -> None: ...


def read_log(lines: Iterable[str], counters: Drops) -> Iterator[LogRecord]:
    """The CIRs and ranges of a DecaRanging log, in file order; damage counted in ``counters``.

    Drops: ``bad_header`` (an ``RX`` status line that is not a clean ``RX OK`` with HLP, RSL
    and FSL: its dump is skipped), ``bad_dump`` (an accumulator cut short, over-long or with a
    garbled tap line), ``bad_range_line``, ``unreadable_rest`` (the file cannot be read on).
    """
    header: tuple[int, float, float, float] | None = None
    rx_time = math.nan
    stream = _Lines(lines, counters)
    while (item := stream.next()) is not None:
        number, line = item
        if "Rx time =" in line:  # not "Rx time(un)", the unadjusted one
            match = _RX_TIME.search(line)
            rx_time = float(match["t"]) if match else math.nan
        elif line.startswith("RX OK") or line.startswith("RX E"):
            header = _header(number, line, counters)
        elif line.startswith("Accum Len"):
            match = _ACCUM.match(line)
            taps = int(match["n"]) if match else 0
            if header is None or not 0 < taps <= MAX_TAPS:
                if header is not None:
                    counters.drop("bad_dump")
                header = None  # its tap lines are skipped as unknown lines below
                continue
            cir = _dump(stream, taps)
            if cir is None:
                counters.drop("bad_dump")
            else:
                yield LogCir(header[0], rx_time, header[1], header[2], header[3], cir)
            header = None
        elif "Dist:" in line:
            match = _RANGE.search(line)
            if match is None:
                counters.drop("bad_range_line")
                continue
            yield LogRange(number, float(match["tof"]) * 1e-9, float(match["dist"]))


def _header(number: int, line: str, counters: Drops) -> tuple[int, float, float, float] | None:
    match = _HEADER.match(line)
    if match is None:
        counters.drop("bad_header")
        return None
    return number, float(match["hlp"]), float(match["rsl"]), float(match["fsl"])


class _Lines:
    """Numbered, stripped lines with one line of push-back (a dump cut short by a header).

    A file that cannot be read on (a gzip cut short, a bad disk) ends there, counted as
    ``unreadable_rest``: what was read stands.
    """

    def __init__(self, lines: Iterable[str], counters: Drops) -> None:
        self._lines = enumerate(lines, start=1)
        self._counters = counters
        self._back: tuple[int, str] | None = None

    def next(self) -> tuple[int, str] | None:
        if self._back is not None:
            item, self._back = self._back, None
            return item
        try:
            number, raw = next(self._lines, (0, None))
        except (OSError, EOFError):
            self._counters.drop("unreadable_rest")
            self._lines = enumerate((), start=1)
            return None
        return None if raw is None else (number, raw.strip())

    def push_back(self, item: tuple[int, str]) -> None:
        self._back = item


def _dump(stream: _Lines, taps: int) -> np.ndarray | None:
    """The next ``taps`` ``I, Q`` lines as a complex CIR; None when one is missing or garbled.

    A line that is not a tap is handed back to the reader: it may be the next frame's header.
    """
    values = np.empty((taps, 2), dtype=np.float64)
    for k in range(taps):
        item = stream.next()
        if item is None:
            return None
        match = _TAP.match(item[1])
        if match is None:
            stream.push_back(item)
            return None
        values[k, 0] = float(match[1])
        values[k, 1] = float(match[2])
    return values[:, 0] + 1j * values[:, 1]


def log_measurements(
    records: Iterable[LogRecord], start_ns: int, anchor_id: str, tag_id: str, frame_id: str
) -> Iterator[UwbCirSample | UwbRangeMeasurement]:
    """A log's records as measurements stamped ``start_ns`` + the chip's elapsed time.

    The chip's reception times are unwrapped (they wrap every ``CHIP_TIME_WRAP_S``); a range is
    stamped with the CIR before it (the exchange's last frame). The log names no devices: the
    IDs are given.
    """
    elapsed_s = 0.0
    last_rx: float | None = None
    for record in records:
        if isinstance(record, LogCir):
            if math.isfinite(record.rx_time_s):
                if last_rx is not None:
                    elapsed_s += (record.rx_time_s - last_rx) % CHIP_TIME_WRAP_S
                last_rx = record.rx_time_s
            yield UwbCirSample(
                stamp_ns=start_ns + s_to_ns(elapsed_s),
                anchor_id=anchor_id,
                tag_id=tag_id,
                sample_period_s=DW1000_SAMPLE_PERIOD_S,
                cir=record.cir,
                first_path_index=record.first_path_index,
                frame_id=frame_id,
            )
        else:
            yield UwbRangeMeasurement(
                stamp_ns=start_ns + s_to_ns(elapsed_s),
                anchor_id=anchor_id,
                tag_id=tag_id,
                range_m=record.range_m,
                frame_id=frame_id,
            )


def log_start_ns(path: str | Path) -> int:
    """When the log was started, from its first line (``File:YYYYMMDD-HHMMSS_...``, taken as
    UTC); 0 when the line is missing, damaged or unreadable. Stamps an ingested log
    reproducibly."""
    try:
        with open_log(path) as lines:
            match = _CREATED.match(next(lines, "").strip())
    except (OSError, EOFError):
        return 0
    if match is None:
        return 0
    try:
        created = datetime.strptime(match["t"], "%Y%m%d-%H%M%S").replace(tzinfo=UTC)
    except ValueError:  # digits, but no date (month 13, ...)
        return 0
    return int(created.timestamp()) * NS_PER_S


def open_log(path: str | Path) -> TextIO:
    """A DecaRanging log as text lines (``.gz`` decompressed); undecodable bytes replaced."""
    path = Path(path)
    if path.suffix == ".gz":
        return gzip.open(path, "rt", encoding="ascii", errors="replace", newline=None)
    return path.open("r", encoding="ascii", errors="replace", newline=None)
