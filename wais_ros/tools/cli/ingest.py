"""``wais ingest SOURCE --out BAG``: a Nexmon capture, a WAIS .bag or a DW1000 log -> rosbag2.

A pcap (``tcpdump -w`` of the Nexmon port) is decoded and assembled by the same ``csi_node``
objects the live node uses, into ``/csi``. A ROS 1 ``.bag`` of the WAIS dataset has its
``/csi`` (rf_msgs/Wifi), ``/aoa`` (rf_msgs/Aoa, written as ``/bearing``), ``/odom`` and
``/tf`` converted message by message. A DecaRanging log of a DW1000 (``.log``, ``.log.gz``)
goes through the same ``uwb_node`` objects as the live node into ``/uwb/cir`` and
``/uwb/range`` (sigma and reflections from each exchange's CIR), stamped from the time the log
was started. Prints what it kept and what it dropped, and why.
"""

import argparse
import dataclasses
from pathlib import Path

from csi_node.config import CsiConfig
from csi_node.health import diagnose
from csi_node.ingest import CsiIngest
from csi_node.pcap import PcapReader
from csi_node.radiotap import RadiotapRssi
from csi_node.sources import capture_frames
from uwb_node.config import UwbConfig
from uwb_node.decaranging import log_measurements, log_start_ns, open_log, read_log
from uwb_node.ingest import UwbIngest
from wais_ros.core import topics
from wais_ros.core.bags.io import BagWriter, read_messages
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.bags.types import ROS1_BEARING
from wais_ros.core.config import load_config
from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError
from wais_ros.core.messages import (
    MessageKit,
    bearing_from_msg,
    bearing_msg,
    frame_from_wifi,
    odometry_from_msg,
    odometry_msg,
    tf_msg,
    transforms_from_tf,
    wifi_from_frame,
)
from wais_ros.core.uwb import UWB_CIR, UWB_RANGE, UwbCirSample, uwb_cir_msg, uwb_range_msg
from wais_ros.tools.cli import Subparsers
from wais_ros.tools.ingest_rows import in_ros_time

WIFI = "rf_msgs/msg/Wifi"
#: ROS 1 WAIS topics -> (rosbag2 topic, msgtype)
ROS1_TOPICS = {
    "/csi": ("/csi", WIFI),
    "/aoa": ("/bearing", "rf_msgs/msg/Bearing"),
    "/odom": ("/odom", "nav_msgs/msg/Odometry"),
    "/tf": ("/tf", "tf2_msgs/msg/TFMessage"),
}


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "ingest",
        help="a Nexmon CSI pcap, a ROS 1 WAIS .bag or a DecaRanging log -> rosbag2 recording",
    )
    p.add_argument(
        "source",
        help="capture (.pcap/.pcapng), ROS 1 recording (.bag) or DecaRanging log (.log/.log.gz)",
    )
    p.add_argument("--out", required=True, help="rosbag2 recording to write (a new directory)")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    p.add_argument(
        "--radiotap",
        metavar="PCAP",
        help="for a Nexmon capture: a radiotap monitor capture of the same air whose RSSI the "
        "frames take (matched by transmitter MAC and sequence number; see csi_node.radiotap)",
    )
    p.add_argument(
        "--format",
        choices=["auto", "plaza", "hanyang", "librsf"],
        default="auto",
        help="auto: by the file's suffix; plaza: SOURCE is the PREFIX of a Plaza range-only "
        "dataset (PREFIX_DR.txt, PREFIX_TD.txt, PREFIX_.mat) -> /odom, /uwb/range, /ground_truth; "
        "hanyang: SOURCE is a dynamic case folder of the Hanyang UWB dataset (A<id>.csv, "
        "trajectory.csv) -> /uwb/range, /ground_truth; librsf: SOURCE is a libRSF UWB dataset "
        "(X_Input.txt, X_GT.txt beside it) -> /odom, /uwb/range, /ground_truth",
    )
    p.add_argument(
        "--params",
        help="params file: its csi_node section (chip, rx_id, filters, port ...), or for a "
        "DecaRanging log its uwb_node section (anchors, IDs, CIR thresholds)",
    )
    p.set_defaults(func=run)


def ingest_capture(
    path: Path,
    config: CsiConfig,
    writer: BagWriter,
    kit: RosbagsKit,
    rssi: RadiotapRssi | None = None,
) -> Counters:
    """Every frame of a capture into ``/csi``, with the RSSI of a radiotap capture if given;
    the counters of the ingest."""
    ingest = CsiIngest(config)
    topic = topics.absolute(config.topic)
    for frame in capture_frames(PcapReader(path, config.port, ingest.counters), ingest):
        if not in_ros_time(frame.stamp_ns):  # a record's seconds past 2038 (uint32 in pcap)
            ingest.counters.drop("capture/bad_stamp")
            continue
        if rssi is not None:
            frame = rssi.fill(frame)
        writer.write(topic, WIFI, frame.stamp_ns, wifi_from_frame(kit, frame))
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


def is_decaranging_log(path: Path) -> bool:
    """A DecaRanging log by its name: ``.log`` or ``.log.gz``."""
    return path.name.endswith((".log", ".log.gz"))


def ingest_decaranging(
    path: Path, config: UwbConfig, writer: BagWriter, kit: MessageKit
) -> Counters:
    """A DecaRanging log's CIRs and ranges into ``/uwb/cir`` and ``/uwb/range``."""
    ingest = UwbIngest(dataclasses.replace(config, source="log", path=str(path)))
    cir_topic, range_topic = topics.absolute(config.cir_topic), topics.absolute(config.range_topic)
    try:
        log = open_log(path)
    except OSError as exc:
        raise WaisError(f"cannot read DecaRanging log {path}: {exc.strerror or exc}") from None
    with log as lines:
        items = log_measurements(
            read_log(lines, ingest),
            log_start_ns(path),
            config.source_anchor_id,
            config.source_tag_id,
            config.frame_id,
        )
        for item in items:
            if not in_ros_time(item.stamp_ns):  # a log "created" in 9999
                ingest.drop("bad_stamp")
                continue
            if isinstance(item, UwbCirSample):
                cir = ingest.cir(item)
                if cir is not None:
                    writer.write(cir_topic, UWB_CIR, cir.stamp_ns, uwb_cir_msg(kit, cir))
            else:
                measured = ingest.range(item)
                if measured is not None:
                    msg = uwb_range_msg(kit, measured)
                    writer.write(range_topic, UWB_RANGE, measured.stamp_ns, msg)
    return ingest.counters


def _require_output(writer: BagWriter, source: Path, counters: Counters, what: str) -> None:
    """A WaisError (the output is then removed) when the source gave nothing to write."""
    if not writer.counts:
        raise WaisError(f"no {what} in {source}, nothing written ({counters.summary()})")


def _report_written(out: str, counts: dict[str, int], notes: list[str], params: str) -> int:
    """What a dataset ingest wrote: messages per topic, its notes, the params file and what it
    holds."""
    print(f"wrote {out}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    for note in notes:
        print(f"note: {note}")
    print(f"params: {Path(out) / 'params.yaml'} ({params})")
    return 0


def run(args: argparse.Namespace) -> int:
    source = Path(args.source)
    if args.format == "plaza":
        from wais_ros.tools.ingest_plaza import ingest_plaza

        counts, notes = ingest_plaza(source, args.out, args.storage)
        return _report_written(args.out, counts, notes, "the beacons as anchors")
    if args.format == "librsf":
        from wais_ros.tools.ingest_librsf import ingest_librsf

        counts, notes = ingest_librsf(source, args.out, args.storage)
        return _report_written(args.out, counts, notes, "the anchors, the graph's settings")
    if args.format == "hanyang":
        from wais_ros.tools.ingest_hanyang import ingest_hanyang

        counts, data = ingest_hanyang(source, args.out, args.storage)
        return _report_written(args.out, counts, data.notes, "the anchors, the tag's height")
    if not source.exists():
        raise WaisError(f"not found: {source}")
    if args.radiotap and (is_decaranging_log(source) or source.suffix == ".bag"):
        raise WaisError("--radiotap gives RSSI to the frames of a Nexmon capture (.pcap/.pcapng)")
    kit = RosbagsKit()
    if is_decaranging_log(source):
        uwb_config = load_config(UwbConfig, args.params, "uwb_node")
        with BagWriter(args.out, storage=args.storage) as writer:
            counters = ingest_decaranging(source, uwb_config, writer, kit)
            _require_output(writer, source, counters, "UWB measurement")
        print(
            f"wrote {args.out}: " + ", ".join(f"{t} {n}" for t, n in sorted(writer.counts.items()))
        )
        print(counters.summary())
        return 0
    config = load_config(CsiConfig, args.params, "csi_node")
    with BagWriter(args.out, storage=args.storage) as writer:
        if source.suffix == ".bag":
            counters = ingest_ros1(source, writer, kit)
        else:
            rssi = RadiotapRssi(args.radiotap) if args.radiotap else None
            counters = ingest_capture(source, config, writer, kit, rssi)
            if rssi is not None:
                print(rssi.counters.summary())
        _require_output(
            writer, source, counters, "message" if source.suffix == ".bag" else "CSI frame"
        )
    print(f"wrote {args.out}: " + ", ".join(f"{t} {n}" for t, n in sorted(writer.counts.items())))
    print(counters.summary())
    if source.suffix != ".bag":
        level, message = diagnose(counters.snapshot(), {}, "pcap")
        print(f"{level.name}: {message}")
    return 0
