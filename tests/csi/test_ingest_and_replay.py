"""``wais ingest`` (pcap and ROS 1 WAIS bags) and the replay sources' pacing, in one process."""

import dataclasses
import threading
import time

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.pcap import PcapReader
from csi_node.sources import BagSource, PcapSource, capture_frames
from tests.csi.shared import SHARED_PCAP
from wais_ros.core.bags.io import read_messages
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.bags.types import ROS1_BEARING, ros1_typestore
from wais_ros.core.measurements import BearingMeasurement, OdometrySample, TransformSample
from wais_ros.core.messages import (
    bearing_from_msg,
    bearing_msg,
    frame_from_wifi,
    odometry_from_msg,
    odometry_msg,
    tf_msg,
    transforms_from_tf,
    wifi_from_frame,
)
from wais_ros.tools.cli.main import main as wais


@pytest.fixture(scope="module")
def expected():
    ingest = CsiIngest(CsiConfig())
    return list(capture_frames(PcapReader(SHARED_PCAP, 5500, ingest.counters), ingest))


def _same(a, b) -> None:
    assert (a.stamp_ns, a.seq, a.txmac, a.chan, a.bw, a.rssi) == (
        b.stamp_ns,
        b.seq,
        b.txmac,
        b.chan,
        b.bw,
        b.rssi,
    )
    np.testing.assert_array_equal(a.csi, b.csi)


def test_ingest_pcap_writes_every_frame(tmp_path, capsys, expected):
    out = tmp_path / "bag"
    assert wais(["ingest", str(SHARED_PCAP), "--out", str(out), "--storage", "sqlite3"]) == 0
    printed = capsys.readouterr().out
    assert "/csi 293" in printed and "frames=293" in printed and "OK:" in printed
    frames = [frame_from_wifi(m.msg) for m in read_messages(out, ["/csi"])]
    assert len(frames) == len(expected) == 293
    for got, want in zip(frames, expected, strict=True):
        _same(got, want)


def _to_ros1(msg, store):
    """A rosbags ROS 2 message rebuilt as its ROS 1 type (headers gain ``seq``)."""
    if not dataclasses.is_dataclass(msg):
        return msg
    values = {f.name: _to_ros1(getattr(msg, f.name), store) for f in dataclasses.fields(msg)}
    if isinstance(values.get("transforms"), list) or isinstance(values.get("aps"), list):
        key = "transforms" if "transforms" in values else "aps"
        values[key] = [_to_ros1(v, store) for v in getattr(msg, key)]
    kind = type(msg).__msgtype__
    if kind == "std_msgs/msg/Header":
        values["seq"] = 0
    return store.types[kind](**values)


def _ros1_store():
    """Noetic's types, rf_msgs and tf2_msgs/TFMessage (the bag carries its definition)."""
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register({k: v for k, v in ros1_typestore().fielddefs.items() if k.startswith("rf_msgs")})
    store.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
    )
    return store


def _ros1_bag(path, frames) -> dict:
    """A WAIS-style ROS 1 recording: /csi, /aoa (rf_msgs/Aoa), /odom, /tf."""
    kit, store = RosbagsKit(), _ros1_store()
    bearing = BearingMeasurement(5, frames[0].txmac, 0.75, rssi=[-40, -41, -42, -43], seq=3)
    odom = OdometrySample(6, np.array([1.0, 2.0, 0.0]), np.array([0.0, 0.0, 0.6, 0.8]))
    tf = TransformSample(7, "odom", "base_link", np.array([1.0, 0, 0]), np.array([0, 0, 0, 1.0]))
    messages = [("/csi", "rf_msgs/msg/Wifi", f.stamp_ns, wifi_from_frame(kit, f)) for f in frames]
    messages += [
        ("/aoa", ROS1_BEARING, 5, bearing_msg(kit, bearing)),
        ("/odom", "nav_msgs/msg/Odometry", 6, odometry_msg(kit, odom)),
        ("/tf", "tf2_msgs/msg/TFMessage", 7, tf_msg(kit, [tf])),
    ]
    with Ros1Writer(path) as writer:
        connections = {}
        for topic, kind, stamp, msg in sorted(messages, key=lambda m: m[2]):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, kind, typestore=store)
            writer.write(
                connections[topic], stamp, store.serialize_ros1(_to_ros1(msg, store), kind)
            )
    return {"bearing": bearing, "odom": odom, "tf": tf}


def test_ingest_ros1_wais_bag_converts_every_topic(tmp_path, capsys, expected):
    source = tmp_path / "wais.bag"
    sent = _ros1_bag(source, expected[:20])
    out = tmp_path / "converted"
    assert wais(["ingest", str(source), "--out", str(out)]) == 0
    assert "/bearing 1" in capsys.readouterr().out
    got = {}
    for m in read_messages(out):
        got.setdefault(m.topic, []).append(m.msg)
    assert sorted(got) == ["/bearing", "/csi", "/odom", "/tf"]
    for msg, want in zip(got["/csi"], expected[:20], strict=True):
        _same(frame_from_wifi(msg), want)
    bearing = bearing_from_msg(got["/bearing"][0])
    assert (bearing.aoa, bearing.rssi, bearing.seq) == (0.75, [-40, -41, -42, -43], 3)
    odom = odometry_from_msg(got["/odom"][0])
    np.testing.assert_array_equal(odom.orientation, sent["odom"].orientation)
    (tf,) = transforms_from_tf(got["/tf"][0])
    assert (tf.frame_id, tf.child_frame_id) == ("odom", "base_link")


def _run(source, stop=None) -> tuple[list, threading.Thread, threading.Event]:
    frames: list = []
    stop = stop or threading.Event()
    thread = threading.Thread(target=source.run, args=(frames.extend, stop), daemon=True)
    thread.start()
    return frames, thread, stop


def test_bag_source_replays_a_ros1_recording(tmp_path, expected):
    path = tmp_path / "wais.bag"
    _ros1_bag(path, expected[:30])
    config = CsiConfig(source="bag", path=str(path), rate=0.0, mac_allowlist=["18:83:bf:65:70:9f"])
    ingest = CsiIngest(config)
    frames, thread, _ = _run(BagSource(config, ingest))
    thread.join(10)
    assert len(frames) == 30
    for got, want in zip(frames, expected[:30], strict=True):
        _same(got, want)
    assert ingest.counters["frames_read"] == 30


def test_sim_time_releases_frames_as_the_clock_passes_them(expected):
    first = expected[0].stamp_ns
    clock = [first - 1]
    config = CsiConfig(source="pcap", path=str(SHARED_PCAP), rate=1.0)
    frames, thread, stop = _run(PcapSource(config, CsiIngest(config), sim_clock=lambda: clock[0]))
    try:
        time.sleep(0.3)
        assert frames == []  # the clock has not reached the first capture time
        clock[0] = first + 1_000_000_000  # one second of sim time: ~10 packets at 10 Hz
        time.sleep(0.5)
        released = len(frames)
        assert 8 <= released <= 12
        assert all(f.stamp_ns <= clock[0] for f in frames)
        clock[0] = expected[-1].stamp_ns + 1
        thread.join(10)
        assert len(frames) == 293
    finally:
        stop.set()


def test_wall_clock_replay_keeps_the_recorded_pace(expected):
    config = CsiConfig(source="pcap", path=str(SHARED_PCAP), rate=20.0)
    start = time.monotonic()
    frames, thread, _ = _run(PcapSource(config, CsiIngest(config)))
    thread.join(20)
    took = time.monotonic() - start
    recorded = (expected[-1].stamp_ns - expected[0].stamp_ns) / 1e9
    assert len(frames) == 293
    assert took == pytest.approx(recorded / 20, rel=0.3)
