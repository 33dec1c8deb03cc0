"""A damaged message inside a complete recording (its CDR bytes do not deserialise): left out,
counted per topic, warned about once, and the read goes on, in ``wais run``, ``wais replay``
and the nodes' bag sources (issue 15)."""

import json
import logging
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.sources import BagSource
from tests.faults import ODOM, WAIS, odom
from wais_ros.core.bags.io import BagWriter, Ros1BagWriter, read_messages, read_raw
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.counters import Counters
from wais_ros.core.measurements import CsiFrame
from wais_ros.core.messages import odometry_msg, wifi_from_frame
from wais_ros.tools.cli.main import main

WIFI = "rf_msgs/msg/Wifi"
#: CDR of a message whose first string claims 2 GB: what a damaged length looks like
GARBAGE = b"\x00\x01\x00\x00\xff\xff\xff\x7f" + bytes(24)


def _recording(path: Path, damaged: dict[str, set[int]], writer=BagWriter, kit=None) -> Path:
    """200 odometry poses and a CSI frame every fourth; the messages numbered in ``damaged``
    (per topic) written as GARBAGE."""
    kit = kit or RosbagsKit()
    rng = np.random.default_rng(0)
    with writer(path) as bag:
        for i in range(200):
            stamp, sample = odom(i)
            if i in damaged.get("/odom", ()):
                bag.write_raw("/odom", ODOM, stamp, GARBAGE)
            else:
                bag.write("/odom", ODOM, stamp, odometry_msg(kit, sample))
            if i % 4 or writer is not BagWriter:
                continue
            if i // 4 in damaged.get("/csi", ()):
                bag.write_raw("/csi", WIFI, stamp, GARBAGE)
                continue
            csi = rng.standard_normal((256, 4, 1)) + 1j * rng.standard_normal((256, 4, 1))
            frame = CsiFrame(stamp, bytes(6), 42, 80, csi, -50, i)
            bag.write("/csi", WIFI, stamp, wifi_from_frame(kit, frame))
    return path


def _warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if "does not deserialise" in r.getMessage()]


def test_a_damaged_message_is_left_out_counted_per_topic_and_warned_about_once(tmp_path, caplog):
    bag = _recording(tmp_path / "bag", {"/odom": {20, 120}, "/csi": {7}})
    counters = Counters("recording")
    with caplog.at_level(logging.WARNING):
        got = [(m.topic, m.stamp_ns) for m in read_messages(bag, None, counters)]
    assert len(got) == 200 + 50 - 3
    assert (("/odom", odom(20)[0]) not in got) and ("/odom", odom(21)[0]) in got
    assert counters.dropped() == {"damaged_message/odom": 2, "damaged_message/csi": 1}
    said = _warnings(caplog)
    assert len(said) == 1 and f"/odom message at {odom(20)[0]} ns" in said[0], said
    # the raw reader checks only when asked to (a replay), and counts the same way
    assert len(list(read_raw(bag))) == 250
    checked = Counters("replay")
    assert len(list(read_raw(bag, ["/odom"], checked))) == 198
    assert checked.dropped() == {"damaged_message/odom": 2}


def test_a_damaged_message_of_a_ros1_bag_is_left_out_too(tmp_path):
    from wais_ros.tools.sim.recording import Ros1Kit

    bag = _recording(tmp_path / "x.bag", {"/odom": {3}}, Ros1BagWriter, Ros1Kit())
    counters = Counters("recording")
    assert len(list(read_messages(bag, ["/odom"], counters))) == 199
    assert counters.dropped() == {"damaged_message/odom": 1}


def test_wais_run_goes_on_past_a_damaged_message_and_counts_it(tmp_path, capsys, caplog):
    bag = _recording(tmp_path / "bag", {"/odom": {50}, "/csi": {10, 11}})
    with caplog.at_level(logging.WARNING):
        status = main(["run", str(bag), "--out", str(tmp_path / "run"), "--quiet"])
    out = capsys.readouterr().out
    assert status == 0, out
    assert "48 CSI frames" in out and "199 odometry" in out
    assert "recording dropped: damaged_message/csi=2, damaged_message/odom=1" in out
    assert len(_warnings(caplog)) == 1
    summary = json.loads((tmp_path / "run" / "run.json").read_text())
    assert summary["counters"]["recording"] == {
        "dropped/damaged_message/csi": 2,
        "dropped/damaged_message/odom": 1,
    }


def test_csi_nodes_bag_source_counts_a_damaged_message_and_goes_on(tmp_path):
    bag = _recording(tmp_path / "bag", {"/csi": {0, 30}})
    config = CsiConfig(source="bag", path=str(bag))
    ingest = CsiIngest(config)
    frames = list(BagSource(config, ingest)._frames())
    assert len(frames) == 48
    assert ingest.counters["dropped/damaged_message/csi"] == 2


@pytest.mark.ros
def test_wais_replay_leaves_out_a_damaged_message_and_says_so(tmp_path):
    source, copy = _recording(tmp_path / "source", {"/odom": {5, 6}}), tmp_path / "copy"
    recorder = subprocess.Popen(
        [*WAIS, "record", str(copy), "--topics", "/odom", "/csi"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        replay = subprocess.run(
            [*WAIS, "replay", str(source), "--rate", "4", "--wait-for", "/odom", "/csi"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert replay.returncode == 0, replay.stderr
        assert "replayed 248 messages; left out: damaged_message/odom=2" in replay.stdout
        assert replay.stderr.count("does not deserialise") == 1, replay.stderr
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, out
    recorded = [raw for _, _, _, raw in read_raw(copy, ["/odom"])]
    assert len(recorded) == 198 and GARBAGE not in recorded


def test_uwb_nodes_bag_source_counts_a_damaged_message_and_goes_on(tmp_path):
    from uwb_node.config import UwbConfig
    from uwb_node.ingest import UwbIngest
    from uwb_node.sources import BagSource as UwbBagSource
    from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg

    kit = RosbagsKit()
    with BagWriter(tmp_path / "bag") as bag:
        for i in range(30):
            stamp = odom(i)[0]
            if i == 10:
                bag.write_raw("/uwb/range", UWB_RANGE, stamp, GARBAGE)
                continue
            measured = UwbRangeMeasurement(stamp, "A", "T0", 2.0, 0.1, np.ones(3))
            bag.write("/uwb/range", UWB_RANGE, stamp, uwb_range_msg(kit, measured))
    config = UwbConfig(source="bag", path=str(tmp_path / "bag"))
    ingest = UwbIngest(config)
    assert len(list(UwbBagSource(config, ingest)._items())) == 29
    assert ingest.counters["dropped/damaged_message/uwb/range"] == 1
