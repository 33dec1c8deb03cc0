"""Two robots on one DDS domain: ``-r __ns:=/robotN`` keeps their graphs apart (relative names)."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg

from tests.graph.world import make_world
from wais_ros.core import messages, topics
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.qos import LATCHED, STREAM

BIN = Path(sys.executable).parent
ROBOTS = ("/robot1", "/robot2")


def _name(namespace: str, topic: str) -> str:
    return f"{namespace}/{topic}"


@pytest.mark.ros
def test_two_namespaced_graph_nodes_side_by_side():
    worlds = {
        "/robot1": make_world(seed=21, duration_s=12.0, odom_rate=10.0),
        "/robot2": make_world(seed=22, duration_s=8.0, odom_rate=10.0),
    }
    procs = [
        subprocess.Popen(
            [str(BIN / "wifi_graph_node"), "--ros-args", "-r", f"__ns:={ns}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for ns in ROBOTS
    ]
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("namespace_test_feeder", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received = {ns: [] for ns in (*ROBOTS, "")}
    latched: list = []
    try:
        for ns in received:
            node.create_subscription(
                Odometry, _name(ns, topics.WAIS_ODOMETRY), received[ns].append, STREAM
            )
        feeds = {
            ns: node.create_publisher(Odometry, _name(ns, topics.ODOM), STREAM) for ns in ROBOTS
        }
        root_feed = node.create_publisher(Odometry, topics.absolute(topics.ODOM), STREAM)
        deadline = time.monotonic() + 30
        while not all(p.get_subscription_count() == 1 for p in feeds.values()):
            executor.spin_once(timeout_sec=0.1)
            assert time.monotonic() < deadline, "the namespaced nodes did not subscribe"
        assert root_feed.get_subscription_count() == 0  # nobody listens in the root namespace
        kit = RclpyKit()
        for ns, world in worlds.items():
            for o in world.odom:
                feeds[ns].publish(messages.odometry_msg(kit, o))
                executor.spin_once(timeout_sec=0.0)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and any(
            len(received[ns]) < len(worlds[ns].odom) for ns in ROBOTS
        ):
            executor.spin_once(timeout_sec=0.1)
        # a viewer opened late still gets robot1's path at once: the maps are latched
        node.create_subscription(
            PathMsg, _name("/robot1", topics.WAIS_PATH), latched.append, LATCHED
        )
        deadline = time.monotonic() + 10
        while not latched and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        services = dict(node.get_service_names_and_types())
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        outs = []
        for proc in procs:
            proc.send_signal(signal.SIGINT)
            outs.append(proc.communicate(timeout=30)[0])
    for proc, out in zip(procs, outs, strict=True):
        assert proc.returncode == 0, out
        assert "Traceback" not in out
    for ns, world in worlds.items():
        stamps = [o.stamp_ns for o in world.odom]
        got = [messages.odometry_from_msg(m).stamp_ns for m in received[ns]]
        assert got == stamps, ns  # every message of its own robot, nothing of the other
    assert received[""] == []
    assert latched and latched[-1].header.frame_id == "map"
    for ns in ROBOTS:
        assert f"{ns}/wifi_graph_node/save_map" in services
