"""Algorithm log records reach /rosout at their severity; drops are said once, then summarised."""

import logging
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from wais_ros.core.counters import Counters, Level
from wais_ros.core.ros.diagnostics import CounterReporter
from wais_ros.core.ros.logging import LoggingBridge

ROSOUT_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)


@pytest.fixture
def ros():
    """A node under test and a listener of /rosout and /diagnostics, on a private context."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("logging_under_test", context=context)
    listener = rclpy.create_node("logging_listener", context=context)
    heard = {"rosout": [], "diagnostics": []}
    listener.create_subscription(Log, "/rosout", heard["rosout"].append, ROSOUT_QOS)
    listener.create_subscription(DiagnosticArray, "/diagnostics", heard["diagnostics"].append, 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(listener)

    def ours() -> list[Log]:
        return [m for m in heard["rosout"] if m.name == "logging_under_test"]

    def spin_until(done, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)

    # /rosout is a topic like any other: wait until the listener is matched
    deadline = time.monotonic() + 10
    while listener.count_publishers("/rosout") < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    yield node, heard, ours, spin_until
    listener.destroy_node()
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.mark.ros
def test_algorithm_records_reach_rosout_at_their_severity(ros):
    node, _, ours, spin_until = ros
    bridge = LoggingBridge(node, "wais_test_pkg")
    algorithm = logging.getLogger("wais_test_pkg.estimator")
    try:
        algorithm.debug("not asked for")
        algorithm.info("a summary")
        algorithm.warning("frames of 160 MHz are dropped")
        algorithm.error("cannot save the map")
        spin_until(lambda: len(ours()) >= 3)
    finally:
        bridge.close()
    algorithm.warning("after close")  # the node is going away: nothing more reaches it
    spin_until(lambda: len(ours()) >= 4, timeout=1.0)
    assert [(m.level, m.msg) for m in ours()] == [
        (Log.INFO, "a summary"),
        (Log.WARN, "frames of 160 MHz are dropped"),
        (Log.ERROR, "cannot save the map"),
    ]


@pytest.mark.ros
def test_drops_are_warned_once_per_cause_then_summarised(ros):
    node, heard, ours, spin_until = ros
    counters = Counters("room")
    reporter = CounterReporter(node, "room", counters.snapshot, summary_period=0.0)
    for second in range(5):
        counters.count("frames", 10)
        counters.drop("low_confidence", 2)
        if second >= 2:
            counters.drop("nan_csi")
        reporter.publish()
        reporter.log_summary()
    reporter.log_summary()  # nothing changed: no second line
    spin_until(lambda: len(heard["diagnostics"]) >= 5 and len(ours()) >= 7)
    warnings = [m.msg for m in ours() if m.level == Log.WARN]
    assert sum("dropping inputs: low_confidence" in m for m in warnings) == 1
    assert sum("dropping inputs: nan_csi" in m for m in warnings) == 1
    assert len(warnings) == 2  # the status ("dropped ...") is on /diagnostics, not repeated
    summaries = [m.msg for m in ours() if m.level == Log.INFO]
    assert summaries[-1] == "room: dropped/low_confidence=10 dropped/nan_csi=3 frames=50"
    assert len(summaries) == 5
    (status,) = heard["diagnostics"][-1].status
    assert status.name == "logging_under_test" and status.level == bytes([Level.WARN])
    assert status.message == "dropped low_confidence=2, nan_csi=1"
    assert {v.key: v.value for v in status.values} == {
        "frames": "50",
        "dropped/low_confidence": "10",
        "dropped/nan_csi": "3",
    }


@pytest.mark.ros
def test_a_quiet_second_is_ok_on_diagnostics(ros):
    node, heard, _, spin_until = ros
    counters = Counters("room")
    reporter = CounterReporter(node, "room", counters.snapshot, summary_period=0.0)
    counters.drop("late_packet")
    reporter.publish()
    reporter.publish()
    spin_until(lambda: len(heard["diagnostics"]) >= 2)
    levels = [d.status[0].level for d in heard["diagnostics"]]
    assert levels == [bytes([Level.WARN]), bytes([Level.OK])]


@pytest.mark.ros
def test_a_nodes_own_reading_is_said_once_per_kind(ros):
    node, heard, ours, spin_until = ros
    counters = Counters("csi_node")

    def diagnose(counts, previous):
        new = counts.get("packets", 0) - previous.get("packets", 0)
        if not new:
            return Level.WARN, "no packets received"
        if not counts.get("frames"):
            return Level.ERROR, f"{new} packets, 0 frames: set chip to bcm4366c0"
        return Level.OK, f"{new} packets"

    reporter = CounterReporter(node, "csi_node", counters.snapshot, 0.0, "radio0", diagnose)
    for packets, frames in ((0, 0), (0, 0), (5, 0), (7, 0), (0, 0), (3, 3), (0, 0)):
        counters.count("packets", packets)
        counters.count("frames", frames)
        reporter.publish()
    spin_until(lambda: len(heard["diagnostics"]) >= 7 and len(ours()) >= 2)
    spin_until(lambda: len(ours()) >= 3, timeout=1.0)
    assert [(m.level, m.msg) for m in ours()] == [
        (Log.WARN, "no packets received"),
        (Log.ERROR, "5 packets, 0 frames: set chip to bcm4366c0"),
    ]
    levels = [d.status[0].level[0] for d in heard["diagnostics"]]
    assert levels == [
        Level.WARN,
        Level.WARN,
        Level.ERROR,
        Level.ERROR,
        Level.WARN,
        Level.OK,
        Level.WARN,
    ]
    assert heard["diagnostics"][-1].status[0].hardware_id == "radio0"
