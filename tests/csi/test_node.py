"""csi_node as a process: live UDP, pcap and bag replay, diagnostics, start-up errors."""

import socket
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rf_msgs.msg import Wifi

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.pcap import PcapReader
from csi_node.sources import capture_frames
from tests.csi.shared import SHARED_PCAP
from tests.node_process import BIN, Listener, start_node, stop_node, subscriber_node
from wais_ros.core.counters import Counters
from wais_ros.core.messages import frame_from_wifi

N_PACKETS = 293


@pytest.fixture(scope="module")
def ros_node():
    with subscriber_node("csi_test_subscriber") as node:
        yield node


@pytest.fixture(scope="module")
def expected():
    """The frames of the shared capture, decoded offline by the same objects."""
    ingest = CsiIngest(CsiConfig())
    return list(capture_frames(PcapReader(SHARED_PCAP, 5500, ingest.counters), ingest))


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Listener(Listener):
    """Collects /csi (with arrival times) and /diagnostics of one node run."""

    def __init__(self, node, topic: str) -> None:
        super().__init__(node)
        self.frames: list = []
        self.arrivals: list[float] = []
        self.sub = self.subscribe(Wifi, topic, self._on_frame)

    def _on_frame(self, msg) -> None:
        self.frames.append(msg)
        self.arrivals.append(time.monotonic())


def _start(topic: str, **params) -> subprocess.Popen:
    return start_node("csi_node", ["-p", f"topic:={topic}"], **params)


def _assert_same_frame(msg, want) -> None:
    got = frame_from_wifi(msg)
    assert (got.seq, got.txmac, got.chan, got.bw, got.rssi) == (
        want.seq,
        want.txmac,
        want.chan,
        want.bw,
        want.rssi,
    )
    np.testing.assert_array_equal(got.csi, want.csi)


@pytest.mark.ros
def test_live_udp_every_frame_reaches_a_subscriber_in_another_process(ros_node, expected):
    port = _free_udp_port()
    topic = "/csi_live_test"
    listener = _Listener(ros_node, topic)
    proc = _start(topic, source="udp", bind_address="127.0.0.1", port=port, rx_id="live")
    try:
        listener.spin_until(lambda: listener.diagnostics and listener.sub.get_publisher_count(), 30)
        assert listener.sub.get_publisher_count() == 1, "csi_node did not come up"
        payloads = [p for _, p in PcapReader(SHARED_PCAP, 5500, Counters("t"))]
        sent_from = ros_node.get_clock().now().nanoseconds
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for i, data in enumerate(payloads):
                sender.sendto(data, ("127.0.0.1", port))
                if i % 20 == 0:
                    rclpy.spin_once(ros_node, timeout_sec=0.001)
                time.sleep(0.0005)
        sent_to = ros_node.get_clock().now().nanoseconds
        listener.spin_until(lambda: len(listener.frames) >= N_PACKETS, 30)
        listener.spin_until(lambda: listener.counted("csi_node").get("packets"), 10)
    finally:
        stop_node(proc)
        listener.close()
    assert len(listener.frames) == N_PACKETS
    for msg, want in zip(listener.frames, expected, strict=True):
        _assert_same_frame(msg, want)
        assert msg.rx_id == "live"
    stamps = [frame_from_wifi(m).stamp_ns for m in listener.frames]
    # the receive time on the ROS clock: within the sending, or just after it (socket queue)
    assert sent_from <= stamps[0] and stamps[-1] <= sent_to + 200_000_000
    assert stamps == sorted(stamps)
    counts = listener.counted("csi_node")
    assert counts["packets"] == counts["frames"] == str(N_PACKETS)
    assert not any(k.startswith("dropped/") for k in counts)


@pytest.mark.ros
@pytest.mark.parametrize("source", ["pcap", "bag"])
def test_replay_sources_loop_the_recording_in_order(ros_node, expected, source, tmp_path):
    path = SHARED_PCAP
    if source == "bag":
        path = tmp_path / "ingested"
        subprocess.run(
            [str(BIN / "wais"), "ingest", str(SHARED_PCAP), "--out", str(path)],
            check=True,
            capture_output=True,
        )
    topic = f"/csi_{source}_test"
    listener = _Listener(ros_node, topic)
    # 10x: one pass of the 29 s capture takes 2.9 s; the second pass is seen whole
    proc = _start(topic, source=source, path=str(path), rate=10.0, loop=True)
    try:
        listener.spin_until(lambda: len(listener.frames) >= 2 * N_PACKETS, 40)
    finally:
        stop_node(proc)
        listener.close()
    seqs = [m.seq_num for m in listener.frames]
    first = [f.seq for f in expected]
    start = seqs.index(first[0])  # the first whole pass
    assert seqs[start : start + N_PACKETS] == first
    for msg, want in zip(listener.frames[start : start + N_PACKETS], expected, strict=True):
        _assert_same_frame(msg, want)
        assert frame_from_wifi(msg).stamp_ns == want.stamp_ns  # the capture time
    # paced at 10x the recorded time, not a burst
    recorded_s = (expected[-1].stamp_ns - expected[0].stamp_ns) / 1e9
    took = listener.arrivals[start + N_PACKETS - 1] - listener.arrivals[start]
    assert took == pytest.approx(recorded_s / 10, rel=0.25)


@pytest.mark.ros
@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"chip": "bcm9999"}, "chip: 'bcm9999'"),
        ({"source": "pcap", "path": "/nonexistent.pcap"}, "cannot read capture"),
        ({"source": "bag", "path": "/nonexistent_bag"}, "recording not found"),
    ],
)
def test_bad_setup_is_one_line_error_at_startup(params, message):
    proc = _start("/csi_bad", **params)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert message in out and "Traceback" not in out
