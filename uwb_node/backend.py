"""uwb_node's back end: ranges in, the tracked tag (``/uwb/pose``) and the walls (``/uwb/walls``)
out. One object for the node and ``wais run``, so both publish the same estimates.

Each range goes to the :class:`~uwb_node.localiser.UwbLocaliser` (fixes, bias, Kalman filter);
its reflections, with the tag where the track puts it at the range's stamp (once the track's
position sigma is under ``walls_max_tag_sigma_m``), to the :class:`~uwb_node.walls.WallMapper`,
whose walls are re-derived every ``walls_update_period_s`` of range stamps. Also the messages:
``nav_msgs/Odometry`` (map -> the tag's frame; position, velocity and their covariances;
orientation unknown: identity with a large variance) and ``rf_msgs/WallMap``.
"""

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwb_node.localiser import LocaliserConfig, TagPose, UwbLocaliser
from uwb_node.walls import MappedWall, WallConfig, WallMapper
from wais_ros.core.counters import Counters
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import MessageKit, header, odometry_msg
from wais_ros.core.time import NS_PER_S
from wais_ros.core.uwb import UwbRangeMeasurement

WALL_MAP = "rf_msgs/msg/WallMap"
#: variance written for the orientation, which UWB ranges do not observe
UNKNOWN_VARIANCE = 1e6


@dataclass
class BackEndConfig(LocaliserConfig, WallConfig):
    """The tracker's and the wall mapper's parameters."""


@dataclass
class BackEndOutput:
    """What one range produced: tag poses, and the walls when they were re-derived."""

    poses: list[TagPose] = field(default_factory=list)
    walls: list[MappedWall] | None = None


class UwbBackEnd:
    """The localiser and the wall mapper for one tag (counters shared with the node's)."""

    def __init__(
        self,
        config: BackEndConfig,
        anchors: dict[str, np.ndarray],
        tag_height: float,
        counters: Counters | None = None,
    ) -> None:
        self.counters = counters or Counters("uwb_backend")
        self.localiser = UwbLocaliser(config, anchors, tag_height, self.counters)
        self.walls_config = config
        self.mapper: WallMapper | None = None
        self._last_walls_ns: int | None = None

    def _tag_at(self, stamp_ns: int) -> np.ndarray | None:
        """The tag (3,) where the track puts it at ``stamp_ns``, None while it is unsettled."""
        t = self.localiser.tracker
        if not t.started or t.stale(stamp_ns):
            return None
        d = t.dims
        if math.sqrt(float(np.trace(t.P[:d, :d])) / d) > self.walls_config.walls_max_tag_sigma_m:
            return None
        dt = (stamp_ns - (t.stamp_ns or stamp_ns)) / NS_PER_S
        tag = np.zeros(3)
        tag[:d] = t.position + dt * t.velocity
        tag[2] = self.localiser.tag_height if d == 2 else tag[2]
        return tag

    def range(self, measured: UwbRangeMeasurement) -> BackEndOutput:
        """One range, in stamp order."""
        out = BackEndOutput(poses=self.localiser.range(measured))
        if not self.walls_config.walls_enabled:
            return out
        anchor = np.asarray(measured.anchor_position, dtype=np.float64)
        tag = self._tag_at(measured.stamp_ns)
        if tag is not None and np.asarray(measured.reflection_excess_m).size:
            if self.mapper is None:
                self.mapper = WallMapper(self.walls_config, anchor)
            direct = measured.range_m - self.localiser.bias_m
            self.mapper.add(anchor, tag, direct, measured.reflection_excess_m)
            self.counters.count("reflection", int(np.asarray(measured.reflection_excess_m).size))
        period_ns = self.walls_config.walls_update_period_s * NS_PER_S
        if self.mapper is not None and (
            self._last_walls_ns is None or measured.stamp_ns - self._last_walls_ns >= period_ns
        ):
            self._last_walls_ns = measured.stamp_ns
            out.walls = self.mapper.update()
        return out


def pose_sample(pose: TagPose, frame_id: str, child_frame_id: str) -> OdometrySample:
    """The tag pose as an :class:`OdometrySample` (the position covariance; orientation unknown)."""
    covariance = np.zeros((6, 6))
    covariance[:3, :3] = pose.covariance[:3, :3]
    covariance[3:, 3:] = np.eye(3) * UNKNOWN_VARIANCE
    return OdometrySample(
        stamp_ns=pose.stamp_ns,
        position=pose.position.copy(),
        orientation=np.array([0.0, 0.0, 0.0, 1.0]),
        covariance=covariance,
        frame_id=frame_id,
        child_frame_id=child_frame_id,
        linear_velocity=pose.velocity.copy(),
    )


def pose_msg(kit: MessageKit, pose: TagPose, frame_id: str, child_frame_id: str) -> Any:
    """``nav_msgs/Odometry`` of the tag: position, velocity and both covariances."""
    msg = odometry_msg(kit, pose_sample(pose, frame_id, child_frame_id))
    twist = np.zeros((6, 6))
    twist[:3, :3] = pose.covariance[3:, 3:]
    twist[3:, 3:] = np.eye(3) * UNKNOWN_VARIANCE
    msg.twist.covariance = kit.f64_fixed(twist.reshape(36))
    return msg


def wall_map_msg(kit: MessageKit, stamp_ns: int, frame_id: str, walls: list[MappedWall]) -> Any:
    """``rf_msgs/WallMap`` of the mapped walls."""

    def point(xy: np.ndarray) -> Any:
        return kit.new("geometry_msgs/msg/Point", x=float(xy[0]), y=float(xy[1]), z=0.0)

    items = [
        kit.new(
            "rf_msgs/msg/Wall",
            id=w.id,
            a=w.a,
            b=w.b,
            c=w.c,
            start=point(w.start),
            end=point(w.end),
            sigma=w.sigma,
        )
        for w in walls
    ]
    return kit.new(WALL_MAP, header=header(kit, stamp_ns, frame_id), walls=items)
