"""processing_node in its own process: /csi in, /bearing and /bearing/quality out."""

import dataclasses
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rf_msgs.msg import Bearing, BearingQuality, Wifi

from tests.processing.channel import moving_frames
from wais_ros.core.messages import bearing_from_msg, wifi_from_frame
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.qos import STREAM

BIN = Path(sys.executable).parent


@pytest.mark.ros
def test_node_publishes_bearings_with_quality_and_survives_bad_frames():
    theta = 1.1
    # reflections weak enough that every window has a dominant path (the default gate, 0.8)
    frames = moving_frames(theta, 30, np.random.default_rng(1), rate_hz=10.0, reflection_gain=0.3)
    kit = RclpyKit()
    proc = subprocess.Popen(
        [str(BIN / "processing_node"), "--ros-args", "-p", "hop_s:=0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    rclpy.init()
    node = rclpy.create_node("processing_node_test")
    bearings, qualities = [], []
    node.create_subscription(Bearing, "/bearing", bearings.append, STREAM)
    node.create_subscription(BearingQuality, "/bearing/quality", qualities.append, STREAM)
    publisher = node.create_publisher(Wifi, "/csi", STREAM)
    try:
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert publisher.get_subscription_count() == 1, "processing_node did not subscribe"
        for i, frame in enumerate(frames):
            publisher.publish(wifi_from_frame(kit, frame))
            if i == 10:  # CSI arrays shorter than n_sub * n_rows * n_cols
                bad = wifi_from_frame(kit, frame)
                bad.csi_real = bad.csi_real[:-5]
                publisher.publish(bad)
                nan = dataclasses.replace(frame, csi=frame.csi * np.nan)
                publisher.publish(wifi_from_frame(kit, nan))
        while min(len(bearings), len(qualities)) < 5 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        time.sleep(1.5)  # one counter report
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "Traceback" not in out
    assert 5 <= len(bearings) == len(qualities) <= 6  # 3 s of frames, one per 0.5 s
    for b, q in zip(bearings, qualities, strict=True):
        m = bearing_from_msg(b, q)
        assert abs(np.angle(np.exp(1j * (m.aoa - theta)))) < np.radians(5.0)
        assert q.header.stamp == b.header.stamp and bytes(q.txmac) == bytes(b.txmac)
        assert 0.8 <= q.confidence <= 1.0 and q.n_packets >= 3 and not q.calibrated
        assert b.header.frame_id == "wifi_radio" and b.n_rx == 4
    assert "malformed_wifi=1" in out and "nonfinite_csi=1" in out
    assert "UNCALIBRATED" in out


@pytest.mark.ros
def test_node_refuses_a_bad_configuration_with_one_line():
    proc = subprocess.run(
        [str(BIN / "processing_node"), "--ros-args", "-p", "algo:=esprit"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "parameter 'algo' must be one of pcab, fft, music, spotfi" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
