"""Measurements <-> messages: one implementation, for rclpy and rosbags messages alike."""

import numpy as np
import pytest

from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.measurements import (
    AccessPointEstimate,
    BearingMeasurement,
    CsiFrame,
    OdometrySample,
    TransformSample,
    mac_from_str,
    mac_to_str,
)
from wais_ros.core.messages import (
    ap_map_msg,
    aps_from_map,
    bearing_from_msg,
    bearing_msg,
    bearing_quality_msg,
    frame_from_wifi,
    odometry_from_msg,
    odometry_msg,
    path_msg,
    poses_from_path,
    tf_msg,
    transforms_from_tf,
    wifi_from_frame,
)
from wais_ros.core.ros.kit import RclpyKit

KITS = {"rosbags": RosbagsKit, "rclpy": RclpyKit}
MAC = bytes([0, 0x11, 0x32, 0xAB, 0xCD, 0xEF])


def _frame() -> CsiFrame:
    rng = np.random.default_rng(1)
    csi = rng.standard_normal((256, 4, 2)) + 1j * rng.standard_normal((256, 4, 2))
    return CsiFrame(1_700_000_000_123_456_789, MAC, 42, 80, csi, -50, 16, 2, 7, 8, "r0", 5, "f")


@pytest.mark.parametrize("kit", sorted(KITS))
def test_wifi_round_trip_keeps_layout(kit):
    frame = _frame()
    msg = wifi_from_frame(KITS[kit](), frame)
    assert (msg.n_sub, msg.n_rows, msg.n_cols) == (256, 4, 2)
    # WiROS layout: element sub + n_sub*rx + n_sub*n_rows*tx
    assert msg.csi_real[3 + 256 * 2 + 256 * 4 * 1] == frame.csi[3, 2, 1].real
    back = frame_from_wifi(msg)
    assert np.array_equal(back.csi, frame.csi)
    assert (back.stamp_ns, back.txmac, back.chan, back.rssi, back.rx_id) == (
        frame.stamp_ns,
        MAC,
        42,
        -50,
        "r0",
    )


def test_wifi_with_inconsistent_sizes_is_rejected():
    msg = wifi_from_frame(RosbagsKit(), _frame())
    msg.n_sub = 128
    with pytest.raises(ValueError, match="n_sub\\*n_rows\\*n_cols"):
        frame_from_wifi(msg)


@pytest.mark.parametrize("kit", sorted(KITS))
def test_bearing_and_quality_round_trip(kit):
    b = BearingMeasurement(
        5, MAC, 0.5, [-40, -41], 3, 9, 4, 1, "radio", 0.8, 0.05, 20, False, 0.3, 0.02
    )
    k = KITS[kit]()
    back = bearing_from_msg(bearing_msg(k, b), bearing_quality_msg(k, b))
    assert back == b


@pytest.mark.parametrize("kit", sorted(KITS))
def test_odometry_path_tf_and_map_round_trip(kit):
    k = KITS[kit]()
    cov = np.diag([0.1, 0.1, 0.2, 0.01, 0.01, 0.02])
    o = OdometrySample(7, np.array([1.0, 2.0, 0.5]), np.array([0, 0, 0.6, 0.8]), cov)
    back = odometry_from_msg(odometry_msg(k, o))
    assert np.array_equal(back.position, o.position) and np.array_equal(back.covariance, cov)
    poses = poses_from_path(path_msg(k, 9, "map", [o, o]))
    assert len(poses) == 2 and np.array_equal(poses[1].orientation, o.orientation)
    t = TransformSample(3, "map", "odom", np.array([1.0, 0, 0]), np.array([0, 0, 0, 1.0]))
    assert transforms_from_tf(tf_msg(k, [t]))[0].child_frame_id == "odom"
    ap = AccessPointEstimate(MAC, np.array([3.0, 4.0, 2.0]), np.eye(3) * 0.5, 12)
    (ap_back,) = aps_from_map(ap_map_msg(k, 1, "map", [ap]))
    assert ap_back.txmac == MAC and np.array_equal(ap_back.covariance, ap.covariance)


def test_mac_text():
    assert mac_to_str(MAC) == "00:11:32:ab:cd:ef"
    assert mac_from_str("00-11-32-AB-CD-EF") == MAC
    with pytest.raises(ValueError):
        mac_from_str("00:11")
