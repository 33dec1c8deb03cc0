"""``wais replay`` into ``wais record`` over DDS gives back the recording, message for message."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wais_ros.core.bags.io import BagWriter, read_messages, read_raw
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.measurements import CsiFrame, OdometrySample
from wais_ros.core.messages import odometry_msg, wifi_from_frame

WAIS = [str(Path(sys.executable).parent / "wais")]


def _fixture(path: Path) -> None:
    kit = RosbagsKit()
    rng = np.random.default_rng(0)
    with BagWriter(path) as writer:
        for i in range(200):
            stamp = 1_000_000_000 + i * 20_000_000
            odom = OdometrySample(
                stamp, np.array([0.01 * i, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0])
            )
            writer.write("/odom", "nav_msgs/msg/Odometry", stamp, odometry_msg(kit, odom))
            if i % 4 == 0:
                csi = rng.standard_normal((256, 4, 1)) + 1j * rng.standard_normal((256, 4, 1))
                frame = CsiFrame(stamp, bytes(6), 42, 80, csi, -50, i)
                writer.write("/csi", "rf_msgs/msg/Wifi", stamp, wifi_from_frame(kit, frame))


@pytest.mark.ros
def test_replay_then_record_is_lossless(tmp_path):
    source, copy = tmp_path / "source", tmp_path / "copy"
    _fixture(source)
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
        assert "replayed 250 messages" in replay.stdout
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, out
    original = {}
    for topic, _, _, raw in read_raw(source):
        original.setdefault(topic, []).append(raw)
    recorded = {}
    for topic, _, _, raw in read_raw(copy):
        recorded.setdefault(topic, []).append(raw)
    assert {t: len(v) for t, v in recorded.items()} == {"/odom": 200, "/csi": 50}
    assert recorded == original


@pytest.mark.ros
def test_replay_publishes_clock_at_its_rate_and_ends_at_the_last_message(tmp_path):
    source, clocks = tmp_path / "source", tmp_path / "clocks"
    _fixture(source)  # a message every 20 ms: /clock with every message would step by 20 ms
    recorder = subprocess.Popen(
        [*WAIS, "record", str(clocks), "--topics", "/clock"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        time.sleep(2.0)  # the recorder is up before the replay's /clock appears
        replay = subprocess.run(
            [*WAIS, "replay", str(source), "--clock", "10"], capture_output=True, text=True
        )
        assert replay.returncode == 0, replay.stderr
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, out
    stamps = [m.msg.clock.sec * 10**9 + m.msg.clock.nanosec for m in read_messages(clocks)]
    assert len(stamps) > 10, out
    assert stamps == sorted(stamps)
    assert stamps[-1] == 1_000_000_000 + 199 * 20_000_000  # the last message's stamp
    steps = np.diff(stamps[:-1])  # 10 Hz at real time: 100 ms of sim time a step
    assert 80_000_000 <= np.median(steps) <= 120_000_000


def test_replay_of_a_missing_bag_is_a_clear_error(tmp_path):
    result = subprocess.run(
        [*WAIS, "replay", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2
    assert "recording not found" in result.stderr
    assert "Traceback" not in result.stderr


def test_replay_of_a_topic_the_bag_lacks_is_a_clear_error(tmp_path):
    _fixture(tmp_path / "b")
    result = subprocess.run(
        [*WAIS, "replay", str(tmp_path / "b"), "--topics", "/nothing"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "has no topic /nothing" in result.stderr
