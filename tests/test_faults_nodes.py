"""Faults in the nodes (issue 15): parameters, a lost AP map, a thread that dies, unbounded
per-transmitter state, a replay that loops, two graph nodes on one domain.

Each test failed before its fix: an int for a float crashed rclpy's typed declaration, a
misspelled name was ignored, a failed map save killed the node, ... (the graph's own faults:
tests/graph/test_faults.py).
"""

import dataclasses
import logging
import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from std_srvs.srv import Trigger

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.node import CsiNode
from csi_node.sources import udp_socket_drops
from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from tests.csi.packets import payload
from tests.csi.shared import SHARED_PCAP
from tests.faults import counts_after_source_ends
from tests.graph.world import make_world
from tests.processing.channel import moving_frames
from wais_ros.core.config import read_params_file
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import AccessPointEstimate
from wais_ros.core.messages import odometry_msg
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.parameters import declare_config
from wifi_graph_node.ap_map import load_ap_map
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.node import WifiGraphNode

BIN = Path(sys.executable).parent


@pytest.fixture
def context():
    rclpy.init(args=[])
    yield
    rclpy.shutdown()


def _node(name, **overrides):
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return rclpy.create_node(name, parameter_overrides=params)


@pytest.mark.ros
def test_an_int_where_a_float_is_expected_is_that_float(context):
    node = _node("int_for_float", fixed_lag=60, radio_pose=[0, 0, 1, 0, 0, 0])
    try:
        config = declare_config(node, GraphConfig)
        assert config.fixed_lag == 60.0 and isinstance(config.fixed_lag, float)
        assert node.get_parameter("fixed_lag").type_ == Parameter.Type.DOUBLE
        assert node.get_parameter("fixed_lag").value == 60.0
        assert config.radio_pose == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_a_misspelled_or_mistyped_parameter_is_an_error_not_ignored(context):
    node = _node("misspelled", fixed_lagg=60.0)
    try:
        with pytest.raises(ConfigError, match=r"fixed_lagg \(did you mean fixed_lag\?\)"):
            declare_config(node, GraphConfig)
    finally:
        node.destroy_node()
    node = _node("mistyped", fixed_lag="long")
    try:
        with pytest.raises(ConfigError, match="'fixed_lag' must be float"):
            declare_config(node, GraphConfig)
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_a_live_node_given_an_unknown_parameter_exits_2_with_one_line():
    proc = subprocess.run(
        [str(BIN / "wifi_graph_node"), "--ros-args", "-p", "fixed_lagg:=5"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "fixed_lagg (did you mean fixed_lag?)" in out and "Traceback" not in out


def test_the_graph_refuses_a_min_confidence_processing_node_refuses():
    with pytest.raises(ConfigError, match="min_confidence"):
        WifiGraph(GraphConfig(min_confidence=2.0))


def test_a_params_file_section_that_misspells_a_node_is_an_error(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(
        "wifi_graph_nod:\n  ros__parameters:\n    fixed_lag: 60.0\n"
        "/robot1/csi_node:\n  ros__parameters:\n    port: 5501\n"
    )
    with pytest.raises(ConfigError, match=r"'wifi_graph_nod'.*did you mean wifi_graph_node\?"):
        read_params_file(path, "wifi_graph_node")


@pytest.mark.ros
def test_a_node_whose_own_thread_dies_exits_1_not_half_alive():
    script = textwrap.dedent(
        """
        import sys
        from rclpy.node import Node
        from wais_ros.core.ros.run import NodeThread, run_node

        class Dying(Node):
            def __init__(self):
                super().__init__("dying")
                self.worker = NodeThread(self, "source", self.work)
                self.worker.start()

            def work(self, stop):
                raise OSError("socket closed")

            def close(self):
                self.worker.stop()

        sys.exit(run_node(Dying, ["dying"]))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 1, proc.stderr
    assert "source thread died: OSError: socket closed" in proc.stderr


@pytest.mark.ros
@pytest.mark.skipif(not SHARED_PCAP.exists(), reason="shared capture not present")
def test_csi_node_counts_frames_it_cannot_publish_and_keeps_its_source(monkeypatch):
    def refuse(self, msg):
        if msg.__class__.__name__ == "Wifi":
            raise RCLError("Failed to publish: cannot publish data")

    monkeypatch.setattr(Publisher, "publish", refuse)
    args = [
        "csi",
        "--ros-args",
        "-p",
        "source:=pcap",
        "-p",
        f"path:={SHARED_PCAP}",
        "-p",
        "rate:=0.0",
    ]
    counts = counts_after_source_ends(CsiNode, args, timeout_s=30)
    assert counts["frames"] > 10
    assert counts["dropped/publish_failed"] == counts["frames"]


def test_kernel_socket_drops_are_read_for_the_socket():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.bind(("127.0.0.1", 0))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        inode = os.fstat(sock.fileno()).st_ino
        assert udp_socket_drops(inode) == 0
        for _ in range(500):
            sender.sendto(b"x" * 1000, sock.getsockname())
        assert udp_socket_drops(inode) > 0
    finally:
        sock.close()
        sender.close()
    assert udp_socket_drops(inode) is None


@pytest.mark.ros
def test_a_map_that_cannot_be_written_is_answered_and_saved_elsewhere_at_shutdown(
    tmp_path, monkeypatch, capsys
):
    (tmp_path / "not_a_folder").write_text("")
    wanted = tmp_path / "not_a_folder" / "aps.yaml"
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "ros"))
    rclpy.init(args=["graph", "--ros-args", "-p", f"ap_map_file:={wanted}"])
    node = WifiGraphNode()
    ap = AccessPointEstimate(b"\x02\x00\x00\x00\x00\x01", np.array([1.0, 2.0, 3.0]), np.eye(3), 9)
    try:
        monkeypatch.setattr(node.graph, "access_points", lambda: [ap])
        response = node.on_save_map(Trigger.Request(), Trigger.Response())
        assert not response.success and f"cannot write {wanted}" in response.message
        node.close()
    finally:
        node.destroy_node()
        rclpy.shutdown()
    fallback = tmp_path / "ros" / "wais" / "aps.yaml"
    assert [a.txmac for a in load_ap_map(fallback)] == [ap.txmac]
    assert f"AP map saved to {fallback} ({wanted} could not be written)" in capsys.readouterr().err


def test_csi_node_state_per_transmitter_is_bounded_and_evictions_counted():
    ingest = CsiIngest(CsiConfig(max_transmitters=16))
    rng = np.random.default_rng(3)
    macs = [bytes(rng.integers(0, 256, 6, dtype=np.uint8)) for _ in range(200)]
    words = np.full(256, 0x01000000, dtype=np.uint32)
    payloads = [payload(words, mac=m, seq=i) for i, m in enumerate(macs)]
    frames = ingest.packets([i * 10**6 for i in range(200)], payloads) + ingest.flush()
    assert len(frames) == 200
    assembler = ingest.assembler
    assert max(len(assembler._ap_ids), len(assembler._fullest), len(assembler._closed)) <= 16
    assert ingest.snapshot()["transmitters_forgotten"] == 200 - 16


def test_processing_node_windows_are_bounded_and_evictions_counted():
    estimator = BearingEstimator(ProcessingConfig(max_transmitters=8))
    rng = np.random.default_rng(4)
    base = moving_frames(0.4, 60, rng)
    for i, f in enumerate(base):
        estimator.add(dataclasses.replace(f, txmac=bytes([2, 0, 0, 0, 0, i])))
    assert len(estimator._windows) <= 8
    assert estimator.counters.snapshot()["transmitters_forgotten"] == 60 - 8


def _warnings(caplog, text):
    return [r for r in caplog.records if r.levelno == logging.WARNING and text in r.getMessage()]


def test_processing_starts_each_ap_afresh_when_the_stamps_jump_back(caplog):
    frames = moving_frames(0.4, 80, np.random.default_rng(6))  # 8 s: past a 5 s jump
    estimator = BearingEstimator(ProcessingConfig())
    first = [b.aoa for f in frames for b in estimator.add(f)]
    with caplog.at_level(logging.WARNING, logger="processing_node"):
        second = [b.aoa for f in frames for b in estimator.add(f)]  # wais replay --loop
    assert len(first) >= 5 and second == first
    assert "dropped/stamp_backwards" not in estimator.counters.snapshot()
    assert len(_warnings(caplog, "CSI stamps jumped back")) == 1


@pytest.mark.ros
def test_the_graph_node_starts_again_when_odometry_jumps_back(caplog):
    world = make_world(seed=7, duration_s=30.0)
    pose = ",".join(str(v) for v in world.radio_pose)
    rclpy.init(args=["graph", "--ros-args", "-p", f"radio_pose:=[{pose}]"])
    node = WifiGraphNode()
    kit = RclpyKit()
    try:
        for o in world.odom:
            node.on_odometry(odometry_msg(kit, o))
        keyframes = len(node.graph.update_times_s)
        for o in world.odom:  # the replay loops
            node.on_odometry(odometry_msg(kit, o))
        counts = node.graph.counters.snapshot()
        assert len(node.graph.update_times_s) == keyframes > 5
    finally:
        node.close()
        node.destroy_node()
        rclpy.shutdown()
    assert counts["restarts_on_time_jump"] == 1
    assert "dropped/backwards_odometry" not in counts


@pytest.mark.ros
def test_a_second_graph_node_on_the_domain_is_warned_about_once(monkeypatch):
    other = subprocess.Popen(
        [str(BIN / "wifi_graph_node"), "--ros-args", "-r", "__ns:=/other_robot"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rclpy.init(args=["graph"])
    node = WifiGraphNode()
    said = []

    class Log:
        def warning(self, message):
            said.append(message)

    try:
        monkeypatch.setattr(node, "get_logger", Log)
        deadline = time.monotonic() + 30
        while not said and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.2)
            node._check_other_graphs()
        node._check_other_graphs()
    finally:
        node.destroy_node()
        rclpy.shutdown()
        other.terminate()
        other.wait(timeout=30)
    assert len(said) == 1
    assert "/other_robot/wifi_graph_node" in said[0] and "'map' -> 'odom'" in said[0]


@pytest.mark.ros
def test_a_node_refuses_a_params_file_section_that_misspells_a_node(context, tmp_path, monkeypatch):
    path = tmp_path / "params.yaml"
    path.write_text("wifi_graph_nod:\n  ros__parameters:\n    fixed_lag: 60.0\n")
    monkeypatch.setattr(sys, "argv", ["wifi_graph_node", "--ros-args", "--params-file", str(path)])
    node = _node("sections")
    try:
        with pytest.raises(ConfigError, match="section 'wifi_graph_nod' is for no node"):
            declare_config(node, GraphConfig)
    finally:
        node.destroy_node()
