"""``config/wais.rviz`` shows what the suite publishes, with the types and QoS it publishes them.

No rviz2 can be installed from PyPI, so the file is read as the YAML it is: every topic a display
names is one of ``wais_ros.core.topics``, its display class takes the type ``docs/INTERFACE.md``
gives that topic, and (over DDS) the running wifi_graph_node publishes it with that type and a QoS
the display's subscription can match; the fixed frame is ``map``.
"""

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)

from wais_ros.core import topics

ROOT = Path(__file__).resolve().parents[1]
RVIZ = ROOT / "config" / "wais.rviz"
BIN = Path(sys.executable).parent

#: the message type each RViz2 display class subscribes to
DISPLAY_TYPES = {
    "rviz_default_plugins/Path": "nav_msgs/msg/Path",
    "rviz_default_plugins/Odometry": "nav_msgs/msg/Odometry",
    "rviz_default_plugins/MarkerArray": "visualization_msgs/msg/MarkerArray",
}
#: RViz2's names of the QoS choices
DURABILITY = {
    "Volatile": DurabilityPolicy.VOLATILE,
    "Transient Local": DurabilityPolicy.TRANSIENT_LOCAL,
}
RELIABILITY = {
    "Reliable": ReliabilityPolicy.RELIABLE,
    "Best Effort": ReliabilityPolicy.BEST_EFFORT,
}
HISTORY = {"Keep Last": HistoryPolicy.KEEP_LAST, "Keep All": HistoryPolicy.KEEP_ALL}


def _config() -> dict:
    return yaml.safe_load(RVIZ.read_text())


def _topic_displays() -> list[tuple[str, dict]]:
    """(display class, its Topic property) of every display that subscribes to a topic."""
    displays = _config()["Visualization Manager"]["Displays"]
    return [(d["Class"], d["Topic"]) for d in displays if "Topic" in d]


def _subscription_qos(topic: dict) -> QoSProfile:
    """The QoS an RViz2 display subscribes with, from its Topic property (the policies it does
    not set are the system defaults: with Fast DDS, automatic liveliness)."""
    return QoSProfile(
        depth=int(topic["Depth"]),
        history=HISTORY[topic["History Policy"]],
        reliability=RELIABILITY[topic["Reliability Policy"]],
        durability=DURABILITY[topic["Durability Policy"]],
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


def _interface_types() -> dict[str, str]:
    """topic -> message type, from the topic tables of docs/INTERFACE.md."""
    text = (ROOT / "docs/INTERFACE.md").read_text()
    return dict(re.findall(r"^\| `(/[^`]+)` \| `([^`]+)` \|", text, re.M))


def _suite_topics() -> set[str]:
    names = [v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str)]
    return {topics.absolute(name) for name in names}


def test_the_fixed_frame_is_map_and_every_display_draws_in_it():
    manager = _config()["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "map"
    for display in manager["Displays"]:
        assert display.get("Reference Frame", "<Fixed Frame>") == "<Fixed Frame>", display["Name"]
    assert manager["Views"]["Current"]["Target Frame"] == "<Fixed Frame>"


def test_it_shows_the_corrected_pose_the_path_the_aps_the_input_odometry_and_tf():
    shown = {topic["Value"] for _, topic in _topic_displays()}
    assert shown == {
        topics.absolute(topics.WAIS_PATH),
        topics.absolute(topics.WAIS_ODOMETRY),
        topics.absolute(topics.ACCESS_POINT_MARKERS),
        topics.absolute(topics.ODOM),
    }
    classes = {d["Class"] for d in _config()["Visualization Manager"]["Displays"]}
    assert {"rviz_default_plugins/Grid", "rviz_default_plugins/TF"} <= classes


def test_every_topic_is_a_suite_topic_of_the_type_its_display_takes():
    suite, types = _suite_topics(), _interface_types()
    assert types, "docs/INTERFACE.md has no topic table"
    for display_class, topic in _topic_displays():
        name = topic["Value"]
        assert name in suite, f"{name} is not in wais_ros.core.topics"
        assert name in types, f"{name} is not in docs/INTERFACE.md"
        assert DISPLAY_TYPES[display_class] == types[name], name
        _subscription_qos(topic)  # every QoS choice is one RViz2 offers


def test_the_latched_ap_markers_are_asked_for_transient_local():
    """An RViz opened after the first keyframes still gets the AP map at once."""
    for _, topic in _topic_displays():
        if topic["Value"] == topics.absolute(topics.ACCESS_POINT_MARKERS):
            assert topic["Durability Policy"] == "Transient Local"


def _graph_node_publishers(node, name: str) -> list:
    """wifi_graph_node's publishers of ``name`` (a node's name is discovered after its topics)."""
    infos = node.get_publishers_info_by_topic(name)
    return [i for i in infos if i.node_name == "wifi_graph_node"]


def _wait_for_publishers(node, proc: subprocess.Popen, names: list[str], timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while missing := [n for n in names if not _graph_node_publishers(node, n)]:
        assert proc.poll() is None, f"wifi_graph_node exited:\n{proc.stdout.read()}"
        assert time.monotonic() < deadline, f"no publisher of {', '.join(missing)} discovered"
        rclpy.spin_once(node, timeout_sec=0.1)


@pytest.mark.ros
def test_wifi_graph_node_publishes_each_topic_with_a_qos_the_display_matches():
    proc = subprocess.Popen(
        [str(BIN / "wifi_graph_node"), "--ros-args"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    rclpy.init()
    node = rclpy.create_node("rviz_config_probe")
    try:
        published = [t["Value"] for _, t in _topic_displays() if t["Value"] != "/odom"]
        _wait_for_publishers(node, proc, [*published, topics.TF], timeout_s=20.0)
        for display_class, topic in _topic_displays():
            name = topic["Value"]
            if name == topics.absolute(topics.ODOM):  # the user's stack publishes it
                infos = node.get_subscriptions_info_by_topic(name)
                assert any(i.node_name == "wifi_graph_node" for i in infos), name
                assert {i.topic_type for i in infos} == {DISPLAY_TYPES[display_class]}
                continue
            for info in _graph_node_publishers(node, name):
                assert info.topic_type == DISPLAY_TYPES[display_class], name
                compatible, reason = qos_check_compatible(
                    info.qos_profile, _subscription_qos(topic)
                )
                assert compatible == QoSCompatibility.OK, f"{name}: {reason}"
        tf = _graph_node_publishers(node, topics.TF)
        assert {i.topic_type for i in tf} == {"tf2_msgs/msg/TFMessage"}
    finally:
        node.destroy_node()
        rclpy.shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
