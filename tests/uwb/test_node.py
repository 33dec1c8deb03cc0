"""uwb_node as a process: a DecaRanging log and a recording replayed, start-up errors."""

import subprocess
import time

import numpy as np
import pytest
from rf_msgs.msg import UwbCir, UwbRange

from tests.node_process import BIN, Listener, start_node, stop_node, subscriber_node
from tests.uwb.shared import log_path
from uwb_node.decaranging import LogCir, LogRange, open_log, read_log
from wais_ros.core.bags.io import read_messages
from wais_ros.core.counters import Counters
from wais_ros.core.uwb import cir_from_msg, range_from_msg

N_RANGES = 126  # log 1
#: replay speed: a pass of log 1 (129 s) takes 6.4 s, and the second pass is seen whole
RATE = 20.0


@pytest.fixture(scope="module")
def ros_node():
    with subscriber_node("uwb_test_subscriber") as node:
        yield node


class _Listener(Listener):
    """Collects the CIRs, ranges (with their arrival times) and diagnostics of one node run."""

    def __init__(self, node, prefix: str) -> None:
        super().__init__(node)
        self.cirs: list = []
        self.ranges: list = []
        self.arrivals: list[float] = []
        self.subscribe(UwbCir, f"{prefix}/cir", self.cirs.append)
        self.subscribe(UwbRange, f"{prefix}/range", self._on_range)

    def _on_range(self, msg) -> None:
        self.ranges.append(msg)
        self.arrivals.append(time.monotonic())


def _start(prefix: str, **params) -> subprocess.Popen:
    params |= {"cir_topic": f"{prefix}/cir", "range_topic": f"{prefix}/range"}
    return start_node("uwb_node", [], **params)


def _replay(ros_node, prefix: str, **params) -> _Listener:
    """Run the node on a looped replay until two passes of ranges have arrived."""
    listener = _Listener(ros_node, prefix)
    proc = _start(prefix, rate=RATE, loop=True, **params)
    try:
        listener.spin_until(lambda: len(listener.ranges) >= 2 * N_RANGES, 60)
        listener.spin_until(lambda: "range" in listener.counted("uwb_node"), 5)
    finally:
        stop_node(proc)
        listener.close()
    return listener


def _whole_pass(got: list, want: list) -> int:
    """Where the first whole pass ``want`` starts in ``got`` (the start is lost to discovery)."""
    for start in (i for i, k in enumerate(got) if k == want[0]):
        if got[start : start + len(want)] == want:
            return start
    raise AssertionError(f"no whole pass of {len(want)} in {len(got)} messages")


@pytest.mark.ros
def test_a_decaranging_log_is_published_with_its_paths(ros_node):
    with open_log(log_path("1")) as lines:
        records = list(read_log(lines, Counters("expected")))
    want_cirs = [r for r in records if isinstance(r, LogCir)]
    want_ranges = [r.range_m for r in records if isinstance(r, LogRange)]
    listener = _replay(ros_node, "/uwb_log_test", source="log", path=str(log_path("1")))
    cirs = [cir_from_msg(m) for m in listener.cirs]
    ranges = [range_from_msg(m) for m in listener.ranges]
    at = _whole_pass([c.first_path_index for c in cirs], [c.first_path_index for c in want_cirs])
    cirs = cirs[at : at + len(want_cirs)]
    assert all(np.array_equal(c.cir, w.cir) for c, w in zip(cirs, want_cirs, strict=True))
    at = _whole_pass([r.range_m for r in ranges], want_ranges)
    ranges = ranges[at : at + N_RANGES]
    assert all(r.range_sigma_m > 0 and r.reflection_excess_m.size > 0 for r in ranges)
    assert all(r.frame_id == "uwb_tag" and r.anchor_id == "A0" for r in ranges)
    # Stamped on the node's clock at the chip's pace, and paced at RATE x on the wall clock.
    recorded_s = (ranges[-1].stamp_ns - ranges[0].stamp_ns) / 1e9
    assert 120 < recorded_s < 140
    took = listener.arrivals[at + N_RANGES - 1] - listener.arrivals[at]
    assert took == pytest.approx(recorded_s / RATE, rel=0.25)
    counts = listener.counted("uwb_node")
    assert int(counts["range"]) >= N_RANGES and int(counts["dropped/bad_header"]) >= 1


@pytest.mark.ros
def test_a_recording_is_replayed_as_recorded(ros_node, tmp_path):
    bag = tmp_path / "log1"
    subprocess.run(
        [str(BIN / "wais"), "ingest", str(log_path("1")), "--out", str(bag)],
        check=True,
        capture_output=True,
    )
    recorded = [range_from_msg(m.msg) for m in read_messages(bag, ["/uwb/range"])]
    listener = _replay(ros_node, "/uwb_bag_test", source="bag", path=str(bag))
    ranges = [range_from_msg(m) for m in listener.ranges]
    at = _whole_pass([r.stamp_ns for r in ranges], [r.stamp_ns for r in recorded])
    for got, want in zip(ranges[at : at + N_RANGES], recorded, strict=True):
        assert (got.range_m, got.range_sigma_m) == (want.range_m, want.range_sigma_m)
        np.testing.assert_array_equal(got.reflection_excess_m, want.reflection_excess_m)
        np.testing.assert_array_equal(got.reflection_power_db, want.reflection_power_db)


@pytest.mark.ros
@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"source": "log", "path": "/nonexistent.log.gz"}, "DecaRanging log not found"),
        ({"source": "serial", "port": "/dev/nonexistent-tty"}, "cannot open /dev/nonexistent"),
        ({"source": "bag", "path": "/nonexistent_bag"}, "recording not found"),
        ({"source": "radio"}, "source: 'radio'"),
        ({"walls_update_period_s": -1.0}, "walls_update_period_s: must be > 0, got -1.0"),
        ({"fix_windw_s": 0.5}, "fix_windw_s (did you mean fix_window_s?)"),
    ],
)
def test_bad_setup_is_one_line_error_at_startup(params, message):
    proc = _start("/uwb_bad", **params)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert message in out and "Traceback" not in out
