"""uwb_node on a serial port that gives nothing says so, as csi_node does for its socket: WARN
"no ranges received" on ``/diagnostics`` in each quiet second, said once in the log, counted as
``seconds_without_input``; and nothing of it while the module reports (issue 15)."""

import os
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from tests.uwb.test_dwm1001 import LINE

pytestmark = pytest.mark.ros


def _spin(node, seconds: float, write=None) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if write is not None:
            write()


def test_uwb_node_warns_once_when_its_serial_port_gives_nothing(capfd):
    from uwb_node.node import UwbNode

    master, slave = os.openpty()
    port = os.ttyname(slave)
    rclpy.init(args=["uwb", "--ros-args", "-p", f"port:={port}", "-p", "summary_period:=0.0"])
    node = UwbNode()
    statuses: list = []
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: statuses.extend(m.status), 10
    )
    try:
        _spin(node, 5.0)  # the shell is opened, reports asked for: then nothing comes
        quiet = [s for s in statuses if s.name == "uwb_node"]
        warned = [s for s in quiet if s.message.startswith("no ranges received")]
        assert len(warned) >= 2, [s.message for s in quiet]
        assert warned[-1].level == b"\x01"
        assert f"is the DWM1001 on {port} on, and sending at 115200 baud?" in warned[-1].message
        counts = {kv.key: int(kv.value) for kv in quiet[-1].values}
        assert counts["seconds_without_input"] == len(warned) - 1  # counted as it is said
        assert quiet[0].level == b"\x00"  # not before the module was asked for its reports

        last_line = [0.0]

        def report() -> None:
            if time.monotonic() - last_line[0] > 0.1:  # the module's 10 Hz
                os.write(master, LINE.encode() + b"\r\n")
                last_line[0] = time.monotonic()

        statuses.clear()
        _spin(node, 3.0, report)
        reporting = [s for s in statuses if s.name == "uwb_node"][1:]  # whole seconds of lines
        assert reporting and not any("no ranges" in s.message for s in reporting), reporting
        lines = {kv.key: int(kv.value) for kv in reporting[-1].values}
        assert lines["lec_lines"] > 15
        assert lines["seconds_without_input"] <= counts["seconds_without_input"] + 2
    finally:
        node.close()
        node.destroy_node()
        rclpy.shutdown()
        os.close(master)
        os.close(slave)
    logged = capfd.readouterr()
    assert (logged.out + logged.err).count("no ranges received") == 1


def test_a_log_source_that_has_ended_is_not_warned_about(capfd):
    from tests.uwb.shared import log_path
    from uwb_node.node import UwbNode

    args = ["-p", "source:=log", "-p", f"path:={log_path('1')}", "-p", "rate:=0.0"]
    rclpy.init(args=["uwb", "--ros-args", *args, "-p", "summary_period:=0.0"])
    node = UwbNode()
    statuses: list = []
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: statuses.extend(m.status), 10
    )
    try:
        _spin(node, 4.0)  # the log is read at once, then the node idles
    finally:
        node.close()
        node.destroy_node()
        rclpy.shutdown()
    assert len(statuses) >= 3
    assert not any("no ranges received" in s.message for s in statuses)
    assert "no ranges received" not in capfd.readouterr().err
