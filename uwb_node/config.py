"""The uwb_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

from uwb_node.backend import BackEndConfig
from uwb_node.cir import CirConfig
from wais_ros.core import topics
from wais_ros.core.config import param
from wais_ros.core.counters import ReportingConfig


@dataclass
class UwbConfig(BackEndConfig, CirConfig, ReportingConfig):
    """Where UWB ranges and CIRs come from, how their paths are read (``CirConfig``), how the
    tag is tracked and the walls mapped (``BackEndConfig``)."""

    source: str = param(
        "serial",
        "UWB source: 'serial' (DWM1001 UART shell), 'log' (DecaRanging log of a DW1000) or 'bag'",
    )
    path: str = param("", "log/bag: the DecaRanging log (.log or .log.gz) or recording to replay")
    port: str = param("/dev/ttyACM0", "serial: the DWM1001's serial device (UART shell, 115200 Bd)")
    baudrate: int = param(115200, "serial: baud rate of the DWM1001 UART")
    rate: float = param(1.0, "log/bag: replay speed relative to the recorded time; 0 = fast")
    loop: bool = param(False, "log/bag: start again at the end")
    anchors: list[str] = param(
        [], "anchors as 'ID=x,y,z' (map frame, metres); empty = unknown, to be estimated", str
    )
    tag_id: str = param("", "only this tag's ranges and CIRs (empty = every tag)")
    tag_pose: list[float] = param(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "x, y, z, roll, pitch, yaw of the tag's frame in base_link (metres, radians)",
        float,
    )
    source_anchor_id: str = param("A0", "log: the anchor ID written (a DecaRanging log names none)")
    source_tag_id: str = param(
        "T0", "log/serial: the tag ID written (a DecaRanging log and the DWM1001 shell name none)"
    )
    frame_id: str = param("uwb_tag", "frame of the tag, written to the messages' frame_id")
    cir_topic: str = param(topics.UWB_CIR, "topic the CIRs are published on")
    range_topic: str = param(topics.UWB_RANGE, "topic the ranges are published on")
    pose_topic: str = param(topics.UWB_POSE, "topic the tracked tag is published on (Odometry)")
    pose_smoothed_topic: str = param(
        topics.UWB_POSE_SMOOTHED,
        "topic the fixed-lag smoothed tag is published on (Odometry; track_smooth_lag_s > 0)",
    )
    walls_topic: str = param(topics.UWB_WALLS, "topic the mapped walls are published on (latched)")
    map_frame: str = param("map", "frame of the anchors, the tracked tag and the walls")
