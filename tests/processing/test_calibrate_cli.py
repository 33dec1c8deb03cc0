"""``wais calibrate`` on a recording written here: robot poses, one AP, uncalibrated CSI."""

import numpy as np
import yaml

from processing_node.compensation import load_compensation_dir
from tests.processing.channel import SQUARE, Path, channel, frame, hardware_offsets
from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.geometry import (
    azimuth_in_frame,
    pose_from_xyzrpy,
    pose_matrix,
    quaternion_from_yaw,
)
from wais_ros.core.measurements import AccessPointEstimate, OdometrySample
from wais_ros.core.messages import ap_map_msg, odometry_msg, wifi_from_frame
from wais_ros.tools.cli.main import main

AP = bytes([2, 0, 0, 0, 0, 5])
AP_POSITION = np.array([1.0, 2.0, 1.5])
RADIO_POSE = [0.1, 0.0, 0.3, 0.0, 0.0, 0.0]


def _write_recording(path, offsets, rng, seconds=30, still=False):
    kit = RosbagsKit()
    with BagWriter(path) as writer:
        aps = [AccessPointEstimate(AP, AP_POSITION)]
        writer.write(
            "/ground_truth/access_points",
            "rf_msgs/msg/AccessPointMap",
            0,
            ap_map_msg(kit, 0, "map", aps),
        )
        for i in range(seconds * 20):  # ground truth at 20 Hz, CSI at 10 Hz
            t = i * 50_000_000
            angle = 0.0 if still else 0.3 * t * 1e-9  # circling the AP at 2.5 m while turning
            position = AP_POSITION[:2] + 2.5 * np.array([np.cos(angle), np.sin(angle)])
            q = quaternion_from_yaw(4.0 * angle)
            pose = OdometrySample(t, np.array([*position, 0.0]), q, frame_id="map")
            writer.write("/ground_truth", "nav_msgs/msg/Odometry", t, odometry_msg(kit, pose))
            if i % 2:
                continue
            radio = pose_matrix(pose.position, q) @ pose_from_xyzrpy(RADIO_POSE)
            theta = azimuth_in_frame(radio, AP_POSITION)
            # a reflection whose path length (so its phase) changes as the robot moves
            reflection = Path(rng.uniform(-np.pi, np.pi), rng.uniform(30e-9, 80e-9), 0.3)
            h = channel(SQUARE, 42, 80, [Path(theta, 10e-9, 1.0), reflection])
            f = frame(h, 80, rng, t, offsets=offsets, quirks=True, mac=AP, rx_id="robot")
            writer.write("/csi", "rf_msgs/msg/Wifi", t, wifi_from_frame(kit, f))


def _params(path):
    params = {
        "processing_node": {"ros__parameters": {"chip_quirks": "bcm4366c0"}},
        "wifi_graph_node": {"ros__parameters": {"radio_pose": RADIO_POSE}},
    }
    path.write_text(yaml.safe_dump(params))
    return path


def test_calibrate_writes_wiros_files_that_fix_the_bearings(tmp_path, capsys):
    offsets = hardware_offsets(4, 80, seed=9)
    _write_recording(tmp_path / "cal", offsets, np.random.default_rng(1))
    params = _params(tmp_path / "params.yaml")
    out = tmp_path / "comp"
    assert (
        main(["calibrate", str(tmp_path / "cal"), "--params", str(params), "--out", str(out)]) == 0
    )
    text = capsys.readouterr().out
    phasors = load_compensation_dir(str(out), 4)[("robot", 42)]
    assert phasors.shape == (234, 4, 1)
    corrected = phasors[:, :, 0] * offsets
    relative = np.degrees(np.abs(np.angle(corrected * corrected[:, :1].conj())))
    assert np.median(relative) < 1.5
    line = text.splitlines()[-1]  # PCAB bearing error on this recording: median A deg -> B deg
    before, after = (float(part.split(" deg")[0]) for part in line.split("median ")[1].split("-> "))
    assert after < 2.0 and before > 5 * after


def test_calibrate_by_hand_position(tmp_path):
    offsets = hardware_offsets(4, 80, seed=9)
    _write_recording(tmp_path / "cal", offsets, np.random.default_rng(2), seconds=10)
    params = _params(tmp_path / "params.yaml")
    ap = f"02:00:00:00:00:05={AP_POSITION[0]},{AP_POSITION[1]},{AP_POSITION[2]}"
    args = ["calibrate", str(tmp_path / "cal"), "--params", str(params), "--ap", ap]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert load_compensation_dir(str(tmp_path / "a"), 4)[("robot", 42)].shape == (234, 4, 1)


def test_calibrate_a_static_capture_at_a_known_bearing(tmp_path, capsys):
    # the robot stands still at (3.5, 2) facing +x, its radio 0.1 m ahead at (3.6, 2): the AP
    # at (1, 2) is right behind the radio, at 180 deg
    offsets = hardware_offsets(4, 80, seed=10)
    _write_recording(tmp_path / "cal", offsets, np.random.default_rng(3), seconds=10, still=True)
    params = _params(tmp_path / "params.yaml")
    bearing = np.degrees(np.arctan2(AP_POSITION[1] - 2.0, AP_POSITION[0] - 3.6))
    out = tmp_path / "b"
    args = ["calibrate", str(tmp_path / "cal"), "--params", str(params), "--out", str(out)]
    assert main([*args, "--static-bearing", f"{bearing}", "--mac", "02:00:00:00:00:05"]) == 0
    assert "static capture: 100 frames of 02:00:00:00:00:05" in capsys.readouterr().out
    corrected = load_compensation_dir(str(out), 4)[("robot", 42)][:, :, 0] * offsets
    relative = np.degrees(np.abs(np.angle(corrected * corrected[:, :1].conj())))
    assert np.median(relative) < 1.5


def test_calibrate_errors_are_one_line(tmp_path, capsys):
    offsets = hardware_offsets(4, 80)
    _write_recording(tmp_path / "cal", offsets, np.random.default_rng(3), seconds=2)
    bad = ["calibrate", str(tmp_path / "cal"), "--out", str(tmp_path / "x"), "--ap", "nonsense"]
    assert main(bad) == 2
    assert "--ap must look like" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 2
    assert "recording not found" in capsys.readouterr().err
