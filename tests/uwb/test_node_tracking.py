"""uwb_node as a process tracks the tag and maps the walls: ``uwb/pose``, the fixed-lag smoothed
``uwb/pose_smoothed`` (the same as ``wais run``'s) and the latched ``uwb/walls`` from a simulated
room replayed, against the recording's truth."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rf_msgs.msg import WallMap

from wais_ros.core.bags.io import read_messages
from wais_ros.core.config import read_params_file
from wais_ros.core.messages import odometry_from_msg
from wais_ros.core.ros.qos import LATCHED, STREAM
from wais_ros.tools.evaluation.uwb import uwb_ate, wall_errors, walls_from_msg
from wais_ros.tools.uwb_run import process_recording

BIN = Path(sys.executable).parent
PREFIX = "/uwb_tracking_test"


@pytest.fixture(scope="module")
def room(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("room") / "uwb-room"
    subprocess.run(
        [str(BIN / "wais"), "sim", "--scenario", "uwb-room", "--seed", "2", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    return out


@pytest.mark.ros
def test_the_node_tracks_the_tag_and_latches_the_walls(room):
    rclpy.init()
    node = rclpy.create_node("uwb_tracking_listener")
    poses = []
    node.create_subscription(Odometry, f"{PREFIX}/pose", poses.append, STREAM)
    smoothed = []  # track_smooth_lag_s: the fixed-lag smoothed track beside the real-time one
    node.create_subscription(Odometry, f"{PREFIX}/pose_smoothed", smoothed.append, STREAM)
    uwb = read_params_file(room / "params.yaml", "uwb_node")
    args = [str(BIN / "uwb_node"), "--ros-args", "-p", "source:=bag", "-p", f"path:={room}"]
    args += ["-p", "rate:=4.0", "-p", f"tag_pose:={list(uwb['tag_pose'])}"]
    args += ["-p", "track_smooth_lag_s:=2.0"]
    args += ["-p", f"anchors:={list(uwb['anchors'])}".replace("'", '"')]
    for name in ("cir", "range", "pose", "pose_smoothed", "walls"):
        args += ["-p", f"{name}_topic:={PREFIX}/{name}"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 25  # the 90 s room at 4x: 22.5 s
        while proc.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        walls = []  # a late subscriber still gets the walls: latched
        node.create_subscription(WallMap, f"{PREFIX}/walls", walls.append, LATCHED)
        until = time.monotonic() + 5
        while not walls and time.monotonic() < until:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        node.destroy_node()
        rclpy.shutdown()
    assert "Traceback" not in out, out
    truth = [odometry_from_msg(m.msg) for m in read_messages(room, ["/ground_truth"])]
    tracked = [odometry_from_msg(m) for m in poses]
    assert tracked and all(p.frame_id == "map" and p.child_frame_id == "uwb_tag" for p in tracked)
    assert all(p.covariance[0, 0] > 0 and p.covariance[5, 5] > 1e3 for p in tracked)
    figures = uwb_ate(tracked, truth, uwb["tag_pose"])
    assert figures["uwb_ate_median_m"] < 0.10
    # the smoothed track: closer, and flushed to the last state when the source ended
    track = [odometry_from_msg(m) for m in smoothed]
    assert track and all(p.frame_id == "map" and p.child_frame_id == "uwb_tag" for p in track)
    assert track[-1].stamp_ns == tracked[-1].stamp_ns
    # as wais run has it (the first seconds may go before the subscription is matched)
    offline = process_recording(room, room / "params.yaml", track_smooth_lag_s=2.0).smoothed
    assert len(offline) // 2 < len(track) <= len(offline)
    tail = offline[len(offline) - len(track) :]
    assert [p.stamp_ns for p in track] == [p.stamp_ns for p in tail]
    np.testing.assert_array_equal([p.position for p in track], [p.position for p in tail])
    assert uwb_ate(track, truth, uwb["tag_pose"])["uwb_ate_rmse_m"] < figures["uwb_ate_rmse_m"]
    speeds = np.array([np.linalg.norm(p.linear_velocity) for p in tracked])
    assert 0.2 < np.median(speeds) < 1.2  # walking
    assert walls, "no latched /uwb/walls"
    true_walls = walls_from_msg(next(iter(read_messages(room, ["/ground_truth/walls"]))).msg)
    errors = wall_errors(walls_from_msg(walls[-1]), true_walls)
    assert errors["walls_found"] >= 2 and errors["wall_error_median_m"] < 0.3
