"""The UWB part of ``wais run``: a recording's CIRs and chip ranges through uwb_node's chain.

The same :class:`~uwb_node.ingest.UwbIngest` as uwb_node's ``source:=bag``: each recorded range
gets the range sigma and the reflections of its exchange's CIR (when the recording has
``/uwb/cir``) and its anchor's surveyed position (uwb_node's ``anchors``), and is written to
``/uwb/range`` of the run, as uwb_node publishes it; a recording with ranges alone passes
them through with the anchors filled in. The same :class:`~uwb_node.backend.UwbBackEnd` as
uwb_node then tracks the tag and maps the walls: ``/uwb/pose`` and ``/uwb/walls`` of the run,
with ``track_smooth_lag_s`` > 0 also ``/uwb/pose_smoothed`` (the last states at the run's end).
"""

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from uwb_node.backend import WALL_MAP, UwbBackEnd, pose_msg, wall_map_msg
from uwb_node.config import UwbConfig
from uwb_node.ingest import UwbIngest
from uwb_node.localiser import TagPose
from uwb_node.walls import MappedWall
from wais_ros.core.bags.io import BagWriter, read_messages, topics_of
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.config import load_config
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_from_msg
from wais_ros.core.topics import absolute
from wais_ros.core.uwb import (
    UWB_RANGE,
    UwbCirSample,
    UwbRangeMeasurement,
    cir_from_msg,
    range_from_msg,
    uwb_range_msg,
)

ODOMETRY = "nav_msgs/msg/Odometry"


def uwb_config(params: str | Path | None, bag: str | Path) -> UwbConfig:
    """uwb_node's parameters from the params file, reading ``bag`` as its source."""
    return replace(load_config(UwbConfig, params, "uwb_node"), source="bag", path=str(bag))


class UwbChain:
    """Recorded ``/uwb/cir`` and ``/uwb/range`` in, ``/uwb/range`` with paths out."""

    def __init__(self, params: str | Path | None, bag: str | Path, writer: BagWriter) -> None:
        config = uwb_config(params, bag)
        self.ingest = UwbIngest(config)
        self.cir_topic = absolute(config.cir_topic)
        self.range_topic = absolute(config.range_topic)
        self.writer, self.kit = writer, RosbagsKit()
        self.config = config
        self.backend = backend(config, self.ingest)
        self.pose_topic = absolute(config.pose_topic)
        self.smoothed_topic = absolute(config.pose_smoothed_topic)
        self.walls_topic = absolute(config.walls_topic)
        self.ranges = 0

    @property
    def topics(self) -> list[str]:
        return [self.cir_topic, self.range_topic]

    def message(self, topic: str, msg: Any) -> UwbRangeMeasurement | None:
        """One recorded UWB message; the range it gives, written (malformed: counted drops)."""
        try:
            item = cir_from_msg(msg) if topic == self.cir_topic else range_from_msg(msg)
        except (ValueError, AttributeError):
            self.ingest.counters.drop("malformed_" + topic.rsplit("/", 1)[-1])
            return None
        if isinstance(item, UwbCirSample):
            self.ingest.cir(item)
            return None
        out = self.ingest.range(item)
        if out is None:
            return None
        self.ranges += 1
        self.writer.write(self.range_topic, UWB_RANGE, out.stamp_ns, uwb_range_msg(self.kit, out))
        result = self.backend.range(out)
        self._write_poses(self.pose_topic, result.poses)
        self._write_poses(self.smoothed_topic, result.smoothed, out.stamp_ns)
        c = self.config
        if result.walls is not None:
            msg = wall_map_msg(self.kit, out.stamp_ns, c.map_frame, result.walls)
            self.writer.write(self.walls_topic, WALL_MAP, out.stamp_ns, msg)
        return out

    def _write_poses(self, topic: str, poses: list[TagPose], at_ns: int | None = None) -> None:
        """The poses, each at its own stamp, or all at ``at_ns``: when the node would publish
        them (a smoothed pose leaves when a later range releases it, as a live recording has it)."""
        c = self.config
        for pose in poses:
            msg = pose_msg(self.kit, pose, c.map_frame, c.frame_id)
            self.writer.write(topic, ODOMETRY, pose.stamp_ns if at_ns is None else at_ns, msg)

    def finish(self, stamp_ns: int) -> None:
        """The smoothed poses still held and the walls from every reflection of the run,
        written at its end."""
        self._write_poses(self.smoothed_topic, self.backend.end(), stamp_ns)
        if self.backend.mapper is not None:
            walls = self.backend.mapper.update()
            msg = wall_map_msg(self.kit, stamp_ns, self.config.map_frame, walls)
            self.writer.write(self.walls_topic, WALL_MAP, stamp_ns, msg)


def backend(config: UwbConfig, ingest: UwbIngest) -> UwbBackEnd:
    """uwb_node's back end for these parameters (the tag's height: ``tag_pose`` z)."""
    return UwbBackEnd(config, ingest.anchors, config.tag_pose[2], ingest.counters)


@dataclass
class UwbRecording:
    """A recording's ground truth, CIRs, the ranges uwb_node makes of them, the tracked tag
    (and its fixed-lag smoothed track, ``track_smooth_lag_s``) and the last walls mapped."""

    truth: list[OdometrySample] = field(default_factory=list)
    cirs: list[UwbCirSample] = field(default_factory=list)
    ranges: list[UwbRangeMeasurement] = field(default_factory=list)
    poses: list[TagPose] = field(default_factory=list)
    smoothed: list[TagPose] = field(default_factory=list)
    walls: list[MappedWall] = field(default_factory=list)


def process_recording(bag: str | Path, params: str | Path | None, **overrides: Any) -> UwbRecording:
    """Every CIR and range of ``bag`` through uwb_node's chain (as ``wais run``), in memory;
    ``overrides`` replace uwb_node parameters (a bench's variants)."""
    config = replace(uwb_config(params, bag), **overrides)
    ingest = UwbIngest(config)
    end = backend(config, ingest)
    cir_topic, range_topic = absolute(config.cir_topic), absolute(config.range_topic)
    out = UwbRecording()
    wanted = [t for t in ("/ground_truth", cir_topic, range_topic) if t in topics_of(bag)]
    for m in read_messages(bag, wanted):
        if m.topic == "/ground_truth":
            out.truth.append(odometry_from_msg(m.msg))
        elif m.topic == cir_topic:
            sample = ingest.cir(cir_from_msg(m.msg))
            if sample is not None:
                out.cirs.append(sample)
        else:
            measurement = ingest.range(range_from_msg(m.msg))
            if measurement is not None:
                out.ranges.append(measurement)
                result = end.range(measurement)
                out.poses += result.poses
                out.smoothed += result.smoothed
                out.walls = result.walls if result.walls is not None else out.walls
    out.smoothed += end.end()
    if end.mapper is not None:
        out.walls = end.mapper.update()  # every reflection counted
    return out
