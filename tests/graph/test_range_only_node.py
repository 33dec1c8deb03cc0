"""Range-only in the live node: ``range_only`` gives over DDS the track ``wais run`` writes.

libRSF's Labyrinth (the CI fixture, ``tests/uwb/data``): its ranges and, to be ignored, its
wheel odometry. ``wais run`` with ``range_only`` writes ``/uwb/range`` (as uwb_node publishes
it) and ``/wais/odometry``; wifi_graph_node started with the same params file and fed those
ranges (and the wheels, which it must not read) publishes the same poses at the same stamps.
"""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.uwb.labyrinth import DATA, write_labyrinth
from wais_ros.core.bags.io import BagWriter, read_messages
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.messages import odometry_from_msg, odometry_msg
from wais_ros.core.uwb import range_from_msg, uwb_range_msg
from wais_ros.tools.evaluation.trajectory import trajectory_errors
from wais_ros.tools.ingest_librsf import read_librsf
from wais_ros.tools.pipeline import run_pipeline

BIN = Path(sys.executable).parent


def _recording(root: Path) -> tuple[Path, Path, list]:
    """The ranges, the wheels and the truth in a bag; params for range-only; the truth."""
    bag = root / "labyrinth"
    anchors, truth = write_labyrinth(bag, wheels=True)
    graph = {
        "range_only": True,
        "anchors": anchors,
        "keyframe_interval": 0.25,
        "bearing_delay": 0.3,
        "fixed_lag": 0.0,
        "initial_pose_sigma": [10.0, 10.0, 0.01, 0.01, 0.01, 3.0],
    }
    params = root / "params.yaml"
    params.write_text(
        yaml.safe_dump(
            {
                # a copy: rcl's parser refuses YAML aliases
                "uwb_node": {"ros__parameters": {"anchors": list(anchors)}},
                "wifi_graph_node": {"ros__parameters": graph},
            }
        )
    )
    return bag, params, truth


def _poses(messages: list) -> dict[int, np.ndarray]:
    out = {}
    for msg in messages:
        o = odometry_from_msg(msg)
        out[o.stamp_ns] = np.concatenate([o.position, o.orientation])
    return out


@pytest.mark.ros
def test_the_node_tracks_ranges_alone_as_wais_run_does(tmp_path):
    import rclpy
    from nav_msgs.msg import Odometry
    from rf_msgs.msg import UwbRange

    from wais_ros.core.ros.kit import RclpyKit
    from wais_ros.core.ros.qos import STREAM

    bag, params, truth = _recording(tmp_path)
    offline = tmp_path / "offline"
    summary = run_pipeline(bag, params, offline, progress=False, batch=False)
    want = _poses([m.msg for m in read_messages(offline, ["/wais/odometry"])])
    # the wheels were not read: one stand-in odometry message per range
    assert summary.odometry == summary.uwb_ranges == len(want) == 233
    errors = trajectory_errors(
        [odometry_from_msg(m.msg) for m in read_messages(offline, ["/wais/odometry"])], truth
    )
    assert errors["ate_median_m"] < 0.4  # measured 0.22 m (test_librsf: the same without /odom)
    # what the node gets: uwb_node's ranges (as wais run wrote them) and the robot's wheels
    feed = list(read_messages(offline, ["/uwb/range"])) + list(read_messages(bag, ["/odom"]))
    feed.sort(key=lambda m: m.stamp_ns)

    proc = subprocess.Popen(
        [str(BIN / "wifi_graph_node"), "--ros-args", "--params-file", str(params)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    rclpy.init()
    node = rclpy.create_node("range_only_feeder")
    received: list = []
    try:
        node.create_subscription(Odometry, "/wais/odometry", received.append, STREAM)
        range_pub = node.create_publisher(UwbRange, "/uwb/range", STREAM)
        odom_pub = node.create_publisher(Odometry, "/odom", STREAM)
        deadline = time.monotonic() + 30
        while (
            range_pub.get_subscription_count() == 0 or node.count_publishers("/wais/odometry") == 0
        ):
            rclpy.spin_once(node, timeout_sec=0.1)
            assert time.monotonic() < deadline, "the node did not subscribe"
        assert odom_pub.get_subscription_count() == 0  # range_only: no odometry read
        kit = RclpyKit()
        for m in feed:
            if m.topic == "/uwb/range":
                range_pub.publish(uwb_range_msg(kit, range_from_msg(m.msg)))
            else:
                odom_pub.publish(odometry_msg(kit, odometry_from_msg(m.msg)))
            rclpy.spin_once(node, timeout_sec=0.0)
        deadline = time.monotonic() + 60
        while len(received) < len(want) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "range_only" in out and "Traceback" not in out
    got = _poses(received)
    assert sorted(got) == sorted(want), f"{len(got)} online vs {len(want)} offline poses"
    worst = max(np.max(np.abs(got[t] - want[t])) for t in want)
    assert worst == 0.0, f"online and offline differ by up to {worst:.3g}"  # bit-identical


def test_range_only_needs_ranges_and_the_path_bound_is_not_negative(tmp_path):
    from wais_ros.core.errors import ConfigError, WaisError
    from wifi_graph_node.config import GraphConfig
    from wifi_graph_node.graph import WifiGraph

    with pytest.raises(ConfigError, match="'range_only' needs 'use_uwb'"):
        WifiGraph(GraphConfig(range_only=True, use_uwb=False))
    with pytest.raises(ConfigError, match="'path_max_poses' must be >= 0"):
        WifiGraph(GraphConfig(path_max_poses=-1))
    # wais run: range_only on a recording without ranges is an error, not a silent odometry run
    kit, bag = RosbagsKit(), tmp_path / "wheels"
    odometry, _, _ = read_librsf(DATA)
    with BagWriter(bag) as writer:
        for o in odometry:
            writer.write("/odom", "nav_msgs/msg/Odometry", o.stamp_ns, odometry_msg(kit, o))
    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump({"wifi_graph_node": {"ros__parameters": {"range_only": True}}})
    )
    with pytest.raises(WaisError, match="no UWB ranges"):
        run_pipeline(bag, params, tmp_path / "out", progress=False, batch=False)
