"""uwb_node's back end: ranges in, the tracked tag (``/uwb/pose``) and the walls (``/uwb/walls``)
out. One object for the node and ``wais run``, so both publish the same estimates.

Each range goes to the :class:`~uwb_node.localiser.UwbLocaliser` (fixes, bias, Kalman filter);
its reflections, with the tag where the track puts it at the range's stamp (once the track's
position sigma is under ``walls_max_tag_sigma_m``), to the :class:`~uwb_node.walls.WallMapper`,
whose walls are re-derived every ``walls_update_period_s`` of range stamps. Stamps that jump
back in time (``wais_ros.core.time.jump_back_ns``: a recording looped, a clock stepped back)
start both afresh, said once and counted ``restarts_on_time_jump``, instead of every later range
being refused as late. One tag is tracked: the first one heard (the node's ``tag_id`` filter
chooses it); other tags' ranges are counted drops ``untracked_tag``, said once, instead of
mixing into one track. Also the messages:
``nav_msgs/Odometry`` (map -> the tag's frame; position, velocity and their covariances;
orientation unknown: identity with a large variance) and ``rf_msgs/WallMap``.
"""

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwb_node.localiser import LocaliserConfig, TagPose, UwbLocaliser
from uwb_node.walls import MappedWall, WallConfig, WallMapper
from wais_ros.core.counters import Counters
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import MessageKit, odometry_msg
from wais_ros.core.time import NS_PER_S, jump_back_ns
from wais_ros.core.uwb import UwbRangeMeasurement
from wais_ros.core.walls import WALL_MAP as WALL_MAP  # the message builder: one copy, shared
from wais_ros.core.walls import wall_map_msg as wall_map_msg

logger = logging.getLogger(__name__)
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
    #: the fixed-lag smoothed poses that became ready (``track_smooth_lag_s``), oldest first
    smoothed: list[TagPose] = field(default_factory=list)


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
        self._setup = (config, anchors, tag_height)
        self.localiser = UwbLocaliser(config, anchors, tag_height, self.counters)
        self.walls_config = config
        self.mapper: WallMapper | None = None
        self._last_walls_ns: int | None = None
        self._latest_ns: int | None = None
        self._jump_said = False
        self._tag: str | None = None
        self._tag_said = False

    def _restart(self, back_ns: int) -> None:
        """The range stamps jumped back ``back_ns``: a new track and wall map."""
        self.counters.count("restarts_on_time_jump")
        if not self._jump_said:
            self._jump_said = True
            logger.warning(
                f"UWB range stamps jumped back {back_ns / 1e9:.1f} s (a replay looping, a clock "
                "stepped back?): the track and the wall map start again (said once; counted as "
                "restarts_on_time_jump)"
            )
        self.localiser = UwbLocaliser(*self._setup, self.counters)
        self.mapper = None
        self._last_walls_ns = None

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
        if self._tag is None:
            self._tag = measured.tag_id
        elif measured.tag_id != self._tag:
            if not self._tag_said:
                self._tag_said = True
                logger.warning(
                    f"UWB ranges of another tag ({measured.tag_id!r}; tracked: {self._tag!r}): "
                    "only the first tag heard is tracked, set tag_id to choose (said once; "
                    "counted as dropped untracked_tag)"
                )
            self.counters.drop("untracked_tag")
            return BackEndOutput()
        held: list[TagPose] = []
        if back_ns := jump_back_ns(measured.stamp_ns, self._latest_ns):
            held = self.localiser.smoothed(final=True)  # the old track's, before it goes
            self._restart(back_ns)
            self._latest_ns = None
        self._latest_ns = max(measured.stamp_ns, self._latest_ns or measured.stamp_ns)
        out = BackEndOutput(poses=self.localiser.range(measured))
        out.smoothed = held + self.localiser.smoothed()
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

    def end(self) -> list[TagPose]:
        """The ranges ended (the source finished, the node stops): every smoothed pose held."""
        return self.localiser.smoothed(final=True)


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
