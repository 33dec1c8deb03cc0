"""Two sides of the two-process test: ``publish`` or ``receive`` one known rf_msgs/Wifi.

Both sides build the same message from a fixed seed, so the receiver checks every field and
every CSI value exactly against what the publisher must have sent.
"""

import sys
import time

import numpy as np
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rf_msgs.msg import Wifi

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
N_SUB, N_ROWS, N_COLS = 256, 4, 4


def expected() -> Wifi:
    rng = np.random.default_rng(20261213)
    n = N_SUB * N_ROWS * N_COLS
    msg = Wifi()
    msg.header.stamp.sec = 1_700_000_000
    msg.header.stamp.nanosec = 123_456_789
    msg.header.frame_id = "wifi_radio"
    msg.ap_id = 7
    msg.txmac = [0x00, 0x11, 0x32, 0xAB, 0xCD, 0xEF]
    msg.chan = 42
    msg.n_sub = N_SUB
    msg.n_rows = N_ROWS
    msg.n_cols = N_COLS
    msg.bw = 80
    msg.mcs = 9
    msg.rssi = -48
    msg.fc = 0x88
    msg.seq_num = 4096
    msg.csi_real = rng.standard_normal(n).tolist()
    msg.csi_imag = (rng.standard_normal(n) * 1e-3).tolist()
    msg.rx_id = "robot-radio"
    msg.msg_id = 99
    return msg


def publish(seconds: float) -> int:
    rclpy.init()
    node = rclpy.create_node("wifi_test_publisher")
    pub = node.create_publisher(Wifi, "/csi_test", QOS)
    msg = expected()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and rclpy.ok():
        pub.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def receive(seconds: float) -> int:
    rclpy.init()
    node = rclpy.create_node("wifi_test_receiver")
    got: list[Wifi] = []
    node.create_subscription(Wifi, "/csi_test", got.append, QOS)
    deadline = time.monotonic() + seconds
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
    if not got:
        print("no message received", file=sys.stderr)
        return 1
    want, msg = expected(), got[0]
    wrong = [
        name
        for name in want.get_fields_and_field_types()
        if name not in ("csi_real", "csi_imag", "txmac")
        and getattr(msg, name) != getattr(want, name)
    ]
    if list(msg.txmac) != list(want.txmac):
        wrong.append("txmac")
    for name in ("csi_real", "csi_imag"):
        if not np.array_equal(np.asarray(getattr(msg, name)), np.asarray(getattr(want, name))):
            wrong.append(name)
    if wrong:
        print("fields differ: " + ", ".join(wrong), file=sys.stderr)
        return 1
    print(f"received {len(msg.csi_real)} CSI values, all fields equal")
    return 0


if __name__ == "__main__":
    role, seconds = sys.argv[1], float(sys.argv[2])
    sys.exit(publish(seconds) if role == "publish" else receive(seconds))
