"""The node over DDS: every /odom gets its /wais/odometry, the AP map appears and is saved."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry
from rf_msgs.msg import AccessPointMap, Bearing, BearingQuality

from tests.graph.world import make_world
from wais_ros.core import messages
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.qos import STREAM as QOS
from wifi_graph_node.ap_map import load_ap_map

BIN = Path(sys.executable).parent


@pytest.mark.ros
def test_node_corrects_every_odometry_message_and_saves_the_map(tmp_path):
    world = make_world(seed=11, duration_s=50.0, odom_rate=10.0)
    map_file = tmp_path / "aps.yaml"
    pose = ",".join(str(v) for v in world.radio_pose)
    proc = subprocess.Popen(
        [
            str(BIN / "wifi_graph_node"),
            "--ros-args",
            "-p",
            f"radio_pose:=[{pose}]",
            "-p",
            f"ap_map_file:={map_file}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    rclpy.init()
    node = rclpy.create_node("graph_test_feeder")
    received, maps = [], []
    try:
        node.create_subscription(Odometry, "/wais/odometry", received.append, QOS)
        node.create_subscription(AccessPointMap, "/wais/access_points", maps.append, QOS)
        odom_pub = node.create_publisher(Odometry, "/odom", QOS)
        bearing_pub = node.create_publisher(Bearing, "/bearing", QOS)
        quality_pub = node.create_publisher(BearingQuality, "/bearing/quality", QOS)
        deadline = time.monotonic() + 30
        while odom_pub.get_subscription_count() == 0 or bearing_pub.get_subscription_count() == 0:
            rclpy.spin_once(node, timeout_sec=0.1)
            assert time.monotonic() < deadline, "the node did not subscribe"
        kit = RclpyKit()
        k = 0
        for o in world.odom:
            while k < len(world.bearings) and world.bearings[k].stamp_ns + 2 * 10**8 <= o.stamp_ns:
                b = world.bearings[k]
                bearing_pub.publish(messages.bearing_msg(kit, b))
                if k % 2 == 0:  # half of them come with their quality
                    quality_pub.publish(messages.bearing_quality_msg(kit, b))
                k += 1
            odom_pub.publish(messages.odometry_msg(kit, o))
            rclpy.spin_once(node, timeout_sec=0.0)
        deadline = time.monotonic() + 60
        while len(received) < len(world.odom) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "Traceback" not in out
    assert len(received) == len(world.odom)
    assert received[-1].header.frame_id == "map" and received[-1].child_frame_id == "base_link"
    assert maps and len(maps[-1].aps) >= 2
    saved = load_ap_map(map_file)
    assert {ap.txmac for ap in saved} <= {ap.txmac for ap in world.aps} and len(saved) >= 2
