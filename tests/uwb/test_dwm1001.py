"""The DWM1001 UART shell: ``lec`` lines parsed, and the serial source on a pseudo-terminal."""

import os
import threading
import time

import numpy as np
import pytest

from uwb_node.config import UwbConfig
from uwb_node.dwm1001 import LEC, SHELL_MODE, parse_lec
from uwb_node.ingest import UwbIngest
from uwb_node.sources import SerialSource, open_source
from wais_ros.core.errors import WaisError

#: the example of the DWM1001 Firmware API Guide (``lec``)
LINE = (
    "DIST,4,AN0,1151,5.00,8.00,2.25,6.44,AN1,0CA8,0.00,8.00,2.25,6.50,AN2,111C,5.00,0.00,2.25,"
    "3.24,AN3,1150,0.00,0.00,2.25,3.19,POS,2.55,2.01,1.71,98"
)


def test_lec_line():
    report = parse_lec(LINE + "\r\n")
    assert [a.anchor_id for a in report.anchors] == ["1151", "0CA8", "111C", "1150"]
    assert [a.distance_m for a in report.anchors] == [6.44, 6.50, 3.24, 3.19]
    np.testing.assert_array_equal(report.anchors[2].position, [5.0, 0.0, 2.25])
    np.testing.assert_array_equal(report.position, [2.55, 2.01, 1.71])
    assert report.quality == 98


def test_lec_line_without_a_fix_and_after_a_prompt():
    report = parse_lec("dwm> DIST,1,AN0,0c2e,0.00,0.00,0.00,2.03")
    assert report.position is None and report.quality is None
    assert report.anchors[0].anchor_id == "0C2E" and report.anchors[0].distance_m == 2.03


@pytest.mark.parametrize(
    "line",
    [
        "",
        "dwm> lec",
        "POS,2.55,2.01,1.71,98",
        LINE.replace("DIST,4", "DIST,5"),  # fewer anchors than announced
        LINE.replace("AN2", "AN7"),
        LINE.replace("6.50", "nan"),
        LINE.replace("3.19", "-3.19"),
        LINE.replace(",98", ",x"),
        LINE[:-20],  # cut
        # interleaved at a high update rate (seen in the field)
        "DIST,4,AN0,0090,0.00,0.00,0.00,3.25,AN1,D91E,0.00,0.00,0.00,3.33,AN2,0487,0.00,0.00,"
        "0.00,0.18,AN3,15BA,0.00,0,AN3,15BA,0.00,0.00,0.00,0.00",
    ],
)
def test_anything_else_is_not_a_report(line):
    assert parse_lec(line) is None


@pytest.fixture
def pty_port():
    """A pseudo-terminal pair: the source opens the slave as it would /dev/ttyACM0."""
    master, slave = os.openpty()
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


def _read_until(fd: int, wanted: bytes, timeout: float = 5.0) -> bytes:
    got = b""
    deadline = time.monotonic() + timeout
    while wanted not in got and time.monotonic() < deadline:
        got += os.read(fd, 256)
    return got


def test_serial_source_starts_lec_and_publishes_each_anchor(pty_port):
    master, name = pty_port
    config = UwbConfig(source="serial", port=name, anchors=["0CA8=1.0,2.0,3.0"])
    ingest = UwbIngest(config)
    source = open_source(config, ingest, lambda: 42)
    assert isinstance(source, SerialSource)
    emitted: list = []
    stop = threading.Event()
    thread = threading.Thread(target=source.run, args=(emitted.extend, stop))
    thread.start()
    try:
        assert _read_until(master, SHELL_MODE) == SHELL_MODE  # the double Enter first
        assert LEC in _read_until(master, LEC)  # then lec, once the shell is up
        os.write(master, b"lec\r\ndwm> \r\n" + LINE.encode() + b"\r\nDIST,2,AN0,12\r\n")
        deadline = time.monotonic() + 5.0
        while len(emitted) < 4 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        thread.join(timeout=5.0)
    assert not thread.is_alive()
    assert [r.anchor_id for r in emitted] == ["1151", "0CA8", "111C", "1150"]
    assert [r.range_m for r in emitted] == [6.44, 6.50, 3.24, 3.19]
    assert all(r.stamp_ns == 42 and r.tag_id == "T0" for r in emitted)
    np.testing.assert_array_equal(emitted[0].anchor_position, [5.0, 8.0, 2.25])  # the module's
    np.testing.assert_array_equal(emitted[1].anchor_position, [1.0, 2.0, 3.0])  # the parameter
    counts = ingest.snapshot()
    assert counts["range"] == 4 and counts["lec_lines"] == 1
    assert ingest.counters.dropped() == {"bad_lec_line": 1}  # the cut line; echo, prompt skipped


def test_a_missing_port_is_a_start_up_error():
    config = UwbConfig(source="serial", port="/dev/does-not-exist")
    with pytest.raises(WaisError, match="port: cannot open /dev/does-not-exist"):
        open_source(config, UwbIngest(config), lambda: 0)
