"""uwb_node probed as issue 15 probed the other nodes: bad values, random IDs, a clock that jumps
back, nonsense parameters, a serial port that cuts lines or goes away, a publisher that refuses.

Each test failed before its fix: a range of 1e300 m crashed the localiser (OverflowError, the
source thread died), a NaN sigma made NaN poses, 20,000 CIR pairs were all kept, a looped
recording lost its second pass as ``late_range``, a line cut by the serial read timeout was two
bad lines, a negative ``walls_update_period_s`` was taken.
"""

import dataclasses
import logging
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.faults import counts_after_source_ends
from tests.uwb.test_dwm1001 import LINE, _read_until, pty_port  # noqa: F401 (a fixture)
from uwb_node.backend import UwbBackEnd
from uwb_node.config import UwbConfig
from uwb_node.dwm1001 import LEC
from uwb_node.ingest import MAX_PAIRS, UwbIngest
from uwb_node.sources import MAX_LINE_BYTES, open_source
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.uwb import UwbCirSample, UwbRangeMeasurement

BIN = Path(sys.executable).parent
ANCHORS = {"A": (0.0, 0.0, 2.0), "B": (8.0, 0.0, 2.0), "C": (8.0, 6.0, 2.0), "D": (0.0, 6.0, 2.0)}
TAG_HEIGHT = 1.0


def _config(**overrides) -> UwbConfig:
    anchors = [f"{name}={x},{y},{z}" for name, (x, y, z) in ANCHORS.items()]
    tag_pose = [0.0, 0.0, TAG_HEIGHT, 0.0, 0.0, 0.0]
    return UwbConfig(source="bag", path="unused", anchors=anchors, tag_pose=tag_pose, **overrides)


def _walk(n_cycles: int = 150) -> list[UwbRangeMeasurement]:
    """A tag walking a circle at 0.5 m/s, each anchor ranging in turn (20 ms apart)."""
    ranges = []
    for i in range(n_cycles):
        for k, (name, anchor) in enumerate(ANCHORS.items()):
            t = i * 0.1 + k * 0.02
            tag = np.array([4.0 + 2.0 * math.cos(t / 4.0), 3.0 + 2.0 * math.sin(t / 4.0), 1.0])
            distance = float(np.linalg.norm(np.array(anchor) - tag))
            ranges.append(UwbRangeMeasurement(round(t * 1e9), name, "T0", distance))
    return ranges


def _chain(config: UwbConfig) -> tuple[UwbIngest, UwbBackEnd]:
    ingest = UwbIngest(config)
    return ingest, UwbBackEnd(config, ingest.anchors, TAG_HEIGHT, Counters("uwb_node"))


def _track(ingest: UwbIngest, backend: UwbBackEnd, ranges) -> list[np.ndarray]:
    positions = []
    for measured in ranges:
        kept = ingest.range(measured)
        if kept is not None:
            positions += [p.position for p in backend.range(kept).poses]
    return positions


def test_values_no_radio_reports_are_dropped_before_the_back_end():
    ranges = _walk()
    bad = {
        40: {"range_m": 1e300},
        41: {"range_m": math.nan},
        42: {"range_m": -0.5},
        50: {"range_sigma_m": math.nan},
        51: {"range_sigma_m": -1.0},
        60: {"anchor_position": np.array([1e300, 1e300, 0.0])},
        61: {"anchor_position": np.array([math.nan, 1.0, 2.0])},
    }
    for i, change in bad.items():
        ranges[i] = dataclasses.replace(ranges[i], **change)
    ranges[80] = dataclasses.replace(ranges[80], anchor_id="Z")  # not in `anchors`
    ranges[70] = dataclasses.replace(
        ranges[70],
        reflection_excess_m=np.array([math.nan, -1.0, 2.5]),
        reflection_power_db=np.array([-3.0, -6.0, -9.0]),
    )
    ingest, backend = _chain(_config())
    positions = _track(ingest, backend, ranges)
    assert len(positions) > 400 and np.isfinite(positions).all()
    assert ingest.counters.dropped() == {
        "bad_range": 3,
        "bad_range_sigma": 2,
        "bad_anchor_position": 2,
        "bad_reflection": 2,
    }
    assert backend.counters.dropped() == {"unknown_anchor": 1}


def test_cirs_that_no_range_follows_are_bounded_and_evictions_counted():
    ingest = UwbIngest(_config())
    for i in range(MAX_PAIRS + 500):
        ingest.cir(UwbCirSample(i, f"anchor{i}", f"tag{i % 7}", 1e-9, np.ones(16, complex)))
    assert len(ingest._pending) == MAX_PAIRS
    assert ingest.snapshot()["cir_pairs_forgotten"] == 500


@pytest.mark.parametrize("period", [0.0, -1.0, math.inf, math.nan])
def test_a_cir_without_a_sample_period_is_dropped(period):
    ingest = UwbIngest(_config())
    assert ingest.cir(UwbCirSample(0, "A", "T0", period, np.ones(16, complex))) is None
    assert ingest.counters.dropped() == {"bad_cir": 1}


def test_the_track_starts_again_when_the_stamps_jump_back(caplog):
    ranges = _walk()
    ingest, backend = _chain(_config())
    first = _track(ingest, backend, ranges)
    with caplog.at_level(logging.WARNING, logger="uwb_node"):
        second = _track(ingest, backend, ranges)  # a recording looped
        third = _track(ingest, backend, ranges)
    assert len(first) > 400
    np.testing.assert_array_equal(second, first)
    np.testing.assert_array_equal(third, first)
    counts = backend.counters.snapshot()
    assert counts["restarts_on_time_jump"] == 2 and "dropped/late_range" not in counts
    warned = [r for r in caplog.records if "UWB range stamps jumped back" in r.getMessage()]
    assert len(warned) == 1 and warned[0].levelno == logging.WARNING


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"walls_update_period_s": -1.0}, "walls_update_period_s: must be > 0"),
        ({"fix_window_s": 0.0}, "fix_window_s: must be > 0"),
        ({"track_timeout_s": math.nan}, "track_timeout_s: must be > 0"),
        ({"track_mode": "kalman"}, "track_mode: 'kalman' is not one of range, fix"),
        ({"walls_min_fraction": 1.5}, "walls_min_fraction: must be in [0, 1]"),
        ({"search_back": -1}, "search_back: must be >= 0"),
    ],
)
def test_nonsense_parameters_are_start_up_errors(change, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        UwbIngest(dataclasses.replace(_config(), **change))


def _serial(port: str):
    config = UwbConfig(source="serial", port=port)
    ingest = UwbIngest(config)
    return ingest, open_source(config, ingest, lambda: 42)


def test_a_serial_line_cut_by_the_read_timeout_waits_for_its_rest(pty_port):  # noqa: F811
    master, name = pty_port
    ingest, source = _serial(name)
    emitted, stop = [], threading.Event()
    thread = threading.Thread(target=source.run, args=(emitted.extend, stop))
    thread.start()
    try:
        _read_until(master, LEC)
        half = len(LINE) // 2
        os.write(master, LINE[:half].encode())
        time.sleep(0.5)  # more than the read timeout
        os.write(master, LINE[half:].encode() + b"\r\n")
        os.write(master, bytes(range(128, 256)) * (MAX_LINE_BYTES // 64))  # a wrong baud rate
        time.sleep(0.5)  # no end of line for longer than a line can be
        os.write(master, b"\r\n" + LINE.encode() + b"\r\n")
        deadline = time.monotonic() + 5.0
        while len(emitted) < 8 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        thread.join(timeout=5.0)
    assert [r.range_m for r in emitted] == [6.44, 6.50, 3.24, 3.19] * 2
    counts = ingest.snapshot()
    assert counts["lec_lines"] == 2 and counts["dropped/overlong_line"] >= 1


@pytest.mark.ros
def test_the_node_exits_1_when_its_serial_port_goes_away():
    master, slave = os.openpty()
    proc = subprocess.Popen(
        [str(BIN / "uwb_node"), "--ros-args", "-p", f"port:={os.ttyname(slave)}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert LEC in _read_until(master, LEC, timeout=30.0)  # the node is up, reporting
        os.write(master, LINE.encode() + b"\r\n")
        time.sleep(0.5)
        os.close(master)  # unplugged
        os.close(slave)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=30)
    assert proc.returncode == 1, out
    assert "uwb_source thread died: SerialException" in out and "Traceback" not in out


@pytest.mark.ros
def test_messages_the_middleware_refuses_are_counted_not_the_sources_death(monkeypatch):
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.publisher import Publisher

    from tests.uwb.shared import log_path
    from uwb_node.node import UwbNode

    def refuse(self, msg):
        if msg.__class__.__name__ in ("UwbCir", "UwbRange"):
            raise RCLError("Failed to publish: cannot publish data")

    monkeypatch.setattr(Publisher, "publish", refuse)
    args = ["-p", "source:=log", "-p", f"path:={log_path('1')}", "-p", "rate:=0"]  # int: a float
    counts = counts_after_source_ends(UwbNode, ["uwb", "--ros-args", *args], timeout_s=60)
    assert counts["range"] > 100
    assert counts["dropped/publish_failed"] == counts["range"] + counts["cir"]


def test_a_recording_with_damaged_uwb_messages_is_replayed_without_them(tmp_path):
    from wais_ros.core.bags.io import BagWriter
    from wais_ros.core.bags.kit import RosbagsKit
    from wais_ros.core.uwb import UWB_CIR, UWB_RANGE, uwb_cir_msg, uwb_range_msg

    kit = RosbagsKit()
    cir = np.r_[np.full(100, 0.01), 50.0, np.full(100, 0.01)].astype(complex)
    good_cir = UwbCirSample(0, "A", "T0", 1e-9, cir)
    uneven = uwb_cir_msg(kit, good_cir)
    uneven.cir_imag = kit.f64(np.zeros(5))  # real and imaginary parts of different sizes
    ranges = _walk(20)
    far = dataclasses.replace(ranges[5], anchor_position=np.array([1e300, 0.0, 0.0]))
    lopsided = uwb_range_msg(kit, ranges[6])
    lopsided.reflection_excess = kit.f64(np.ones(3))  # 3 excess lengths, no powers
    with BagWriter(tmp_path / "bag") as writer:
        writer.write("/uwb/cir", UWB_CIR, 0, uwb_cir_msg(kit, good_cir))
        writer.write("/uwb/cir", UWB_CIR, 1, uneven)
        writer.write(
            "/uwb/cir",
            UWB_CIR,
            2,
            uwb_cir_msg(kit, dataclasses.replace(good_cir, sample_period_s=math.nan)),
        )
        for i, r in enumerate(ranges):
            msg = lopsided if i == 6 else uwb_range_msg(kit, far if i == 5 else r)
            writer.write("/uwb/range", UWB_RANGE, r.stamp_ns + 10, msg)
    config = dataclasses.replace(_config(), path=str(tmp_path / "bag"), rate=0.0, anchors=[])
    ingest = UwbIngest(config)
    emitted: list = []
    open_source(config, ingest, lambda: 0).run(emitted.extend, threading.Event())
    assert sum(isinstance(m, UwbCirSample) for m in emitted) == 1
    assert len(emitted) == 1 + len(ranges) - 2
    assert ingest.counters.dropped() == {
        "bad_uwb_message": 2,
        "bad_cir": 1,
        "bad_anchor_position": 1,
    }


def test_ranges_of_other_tags_do_not_mix_into_the_track(caplog):
    ranges = _walk()
    ingest, backend = _chain(_config())
    alone = _track(ingest, backend, ranges)
    rng = np.random.default_rng(5)
    mixed = []
    for r in ranges:  # thousands of tags that come and go (randomised IDs), ranging as well
        stranger = f"T{rng.integers(1, 10**6)}"
        mixed += [r, dataclasses.replace(r, tag_id=stranger, range_m=r.range_m + 3.0)]
    ingest, backend = _chain(_config())
    with caplog.at_level(logging.WARNING, logger="uwb_node"):
        np.testing.assert_array_equal(_track(ingest, backend, mixed), alone)
    assert backend.counters.dropped() == {"untracked_tag": len(ranges)}
    assert len([r for r in caplog.records if "UWB ranges of another tag" in r.getMessage()]) == 1
