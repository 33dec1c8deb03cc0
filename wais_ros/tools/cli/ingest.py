"""``wais ingest SOURCE --out BAG``: a Nexmon capture or a ROS 1 WAIS recording -> rosbag2.

A pcap (``tcpdump -w`` of the Nexmon port) is decoded and assembled by the same ``csi_node``
objects the live node uses, into ``/csi``. A ROS 1 ``.bag`` of the WAIS dataset has its
``/csi`` (rf_msgs/Wifi), ``/aoa`` (rf_msgs/Aoa, written as ``/bearing``), ``/odom`` and
``/tf`` converted message by message. Prints what it kept and what it dropped, and why.
"""

import argparse
from pathlib import Path

from csi_node.config import CsiConfig
from csi_node.health import diagnose
from csi_node.ingest import CsiIngest
from csi_node.pcap import PcapReader
from csi_node.sources import capture_frames
from wais_ros.core.bags.io import BagWriter, read_messages
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.bags.types import ROS1_BEARING
from wais_ros.core.config import load_config
from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError
from wais_ros.core.messages import (
    bearing_from_msg,
    bearing_msg,
    frame_from_wifi,
    odometry_from_msg,
    odometry_msg,
    tf_msg,
    transforms_from_tf,
    wifi_from_frame,
)

WIFI = "rf_msgs/msg/Wifi"
#: ROS 1 WAIS topics -> (rosbag2 topic, msgtype)
ROS1_TOPICS = {
    "/csi": ("/csi", WIFI),
    "/aoa": ("/bearing", "rf_msgs/msg/Bearing"),
    "/odom": ("/odom", "nav_msgs/msg/Odometry"),
    "/tf": ("/tf", "tf2_msgs/msg/TFMessage"),
}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "ingest", help="a Nexmon CSI pcap or a ROS 1 WAIS .bag -> rosbag2 recording"
    )
    p.add_argument("source", help="capture (.pcap/.pcapng) or ROS 1 recording (.bag)")
    p.add_argument("--out", required=True, help="rosbag2 recording to write (a new directory)")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    p.add_argument(
        "--params", help="params file: its csi_node section (chip, rx_id, filters, port ...)"
    )
    p.set_defaults(func=run)


def ingest_capture(path: Path, config: CsiConfig, writer: BagWriter, kit: RosbagsKit) -> Counters:
    """Every frame of a capture into ``/csi``; the counters of the ingest."""
    ingest = CsiIngest(config)
    for frame in capture_frames(PcapReader(path, config.port, ingest.counters), ingest):
        writer.write(config.topic, WIFI, frame.stamp_ns, wifi_from_frame(kit, frame))
    return ingest.counters


def ingest_ros1(path: Path, writer: BagWriter, kit: RosbagsKit) -> Counters:
    """The WAIS topics of a ROS 1 recording, converted; unconvertible messages are counted."""
    counters = Counters("ingest")
    convert = {
        "/csi": lambda m: wifi_from_frame(kit, frame_from_wifi(m)),
        "/aoa": lambda m: bearing_msg(kit, bearing_from_msg(m)),
        "/odom": lambda m: odometry_msg(kit, odometry_from_msg(m)),
        "/tf": lambda m: tf_msg(kit, transforms_from_tf(m)),
    }
    for message in read_messages(path, list(ROS1_TOPICS)):
        topic, msgtype = ROS1_TOPICS[message.topic]
        if message.topic == "/aoa" and message.msgtype not in (ROS1_BEARING, msgtype):
            counters.drop(f"{message.topic}/type_{message.msgtype}")
            continue
        try:
            converted = convert[message.topic](message.msg)
        except (ValueError, AttributeError) as exc:
            counters.drop(f"{message.topic}/{type(exc).__name__}")
            continue
        writer.write(topic, msgtype, message.stamp_ns, converted)
        counters.count(f"{message.topic}->{topic}")
    return counters


def run(args: argparse.Namespace) -> int:
    source = Path(args.source)
    if not source.exists():
        raise WaisError(f"not found: {source}")
    config = load_config(CsiConfig, args.params, "csi_node")
    kit = RosbagsKit()
    with BagWriter(args.out, storage=args.storage) as writer:
        if source.suffix == ".bag":
            counters = ingest_ros1(source, writer, kit)
        else:
            counters = ingest_capture(source, config, writer, kit)
    print(f"wrote {args.out}: " + ", ".join(f"{t} {n}" for t, n in sorted(writer.counts.items())))
    print(counters.summary())
    if source.suffix != ".bag":
        level, message = diagnose(counters.snapshot(), {}, "pcap")
        print(f"{level.name}: {message}")
    return 0
