"""Ranges in, the tracked tag out: LS fixes per TDMA cycle, the running range bias, the KF.

One object for uwb_node and ``wais run``, fed ranges in stamp order. The anchors range in
turn: a cycle's ranges (one per anchor, within ``fix_window_s``) make one LS fix
(:func:`uwb_node.fix.ls_fix`), which starts the track, feeds the running bias (the median of
recent fixes' free bias estimates, held as a prior on later fixes and removed from ranges) and,
in ``track_mode: fix``, is the tracker's observation. Each fix holds the bias at the running
estimate (a prior of ``fix_bias_prior_sigma_m``): the ranges' own information on it, the prior
taken out, says whether the geometry pins it (inside the anchors) or trades it against the
range direction (far outside), and only the pinned estimates feed the running one. In
``track_mode: range`` every range updates the tracker at its own stamp, each known anchor with
its own range offset as a state (:attr:`link_offsets`). With ``track_smooth_lag_s`` the
tracker's states also leave a fixed-lag RTS smoother (:meth:`smoothed`), a second track some
seconds behind the real-time one, which stays as it is. Plain numpy, no rclpy.
"""

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from uwb_node.fix import Fix, FixConfig, coplanar, ls_fix
from uwb_node.tracker import KalmanTracker, TrackerConfig
from wais_ros.core.config import param
from wais_ros.core.counters import Counters
from wais_ros.core.time import NS_PER_S
from wais_ros.core.uwb import UwbRangeMeasurement

#: fixes whose free bias estimates make the running bias
_BIAS_HISTORY = 50
#: fixes in a row that the track refuses before the track restarts at the latest
_RESTART_AFTER = 10


@dataclass
class LocaliserConfig(FixConfig, TrackerConfig):
    """Fix and tracker parameters plus how ranges group into fixes."""

    fix_window_s: float = param(
        0.5, "fix: a cycle's ranges (one per anchor) must lie within this, seconds"
    )
    fix_2d: bool = param(
        True,
        "fix: 2D at the tag's height (tag_pose z above the floor); false = 3D if anchors allow",
    )


@dataclass
class TagPose:
    """The tracked tag at one instant (map frame)."""

    stamp_ns: int
    position: np.ndarray  # (3,)
    velocity: np.ndarray  # (3,)
    covariance: np.ndarray  # (6, 6): position then velocity; the z rows zero in 2D
    fix: Fix | None = None  # the LS fix that made this update (track_mode fix)


@dataclass
class _Cycle:
    stamps: list[int] = field(default_factory=list)
    anchors: dict[str, UwbRangeMeasurement] = field(default_factory=dict)


class UwbLocaliser:
    """Counters (in ``counters``): ``fix``, ``pose``; drops ``unknown_anchor``, ``late_range``,
    ``gated_range``, ``gated_fix``. ``_RESTART_AFTER`` fixes in a row that fail the track's gate
    restart it at the latest (a track that lost the tag does not recover from ranges alone)."""

    def __init__(
        self,
        config: LocaliserConfig,
        anchors: dict[str, np.ndarray],
        tag_height: float,
        counters: Counters | None = None,
    ) -> None:
        self.config = config
        self.anchors = anchors
        positions = np.array(list(anchors.values())).reshape(-1, 3)
        planar = len(anchors) >= 1 and coplanar(positions, config.fix_planar_tolerance_m)
        self.dims = 2 if (config.fix_2d or planar) else 3
        self.tag_height = tag_height if self.dims == 2 else math.nan
        self.counters = counters or Counters("uwb_localiser")
        #: per-link offset states (range mode): each known anchor's index
        self._links = (
            {a: i for i, a in enumerate(sorted(anchors))} if config.track_mode == "range" else {}
        )
        self.tracker = KalmanTracker(config, self.dims, len(self._links))
        self.biases: deque[float] = deque(maxlen=_BIAS_HISTORY)
        self._bias_m = 0.0  # their median, kept as they change (each range reads it)
        self.fixes = 0
        self._refused = 0  # fixes in a row the track disagreed with
        self._cycle = _Cycle()
        index = [0, 1, 2][: self.dims] + [3, 4, 5][: self.dims]
        self._pose_index = np.ix_(index, index)  # the tracker's P in a TagPose's (6, 6)

    @property
    def bias_m(self) -> float:
        """The running common range bias (0 until a fix estimated it)."""
        return self._bias_m

    @property
    def link_offsets(self) -> dict[str, float]:
        """Each anchor's own range offset beyond the common bias, as the tracker estimates it
        (empty without per-link states)."""
        offsets = self.tracker.offsets
        return {a: float(offsets[i]) for a, i in self._links.items() if i < len(offsets)}

    def _fix(self, cycle: _Cycle) -> Fix | None:
        ranges = list(cycle.anchors.values())
        if len(ranges) < self.dims + 1:
            return None
        anchors = np.array([r.anchor_position for r in ranges])
        values = np.array([r.range_m for r in ranges])
        sigmas = np.array([r.range_sigma_m for r in ranges])
        held = self.config.fix_bias_prior_sigma_m
        prior = (self.bias_m, held)
        fix = ls_fix(anchors, values, sigmas, self.config, self.tag_height, prior)
        if fix is not None and 0.0 < fix.bias_sigma_m < held:
            # the ranges' own information on the bias, the prior's taken out (linearised):
            # when it pins the bias as well as the prior would, its estimate joins the running one
            free_info = 1.0 / fix.bias_sigma_m**2 - 1.0 / held**2
            if free_info >= 1.0 / held**2:
                free = (fix.bias_m / fix.bias_sigma_m**2 - prior[0] / held**2) / free_info
                self.biases.append(free)
                self._bias_m = float(np.median(self.biases))
        if fix is not None:
            self.fixes += 1
            self.counters.count("fix")
        return fix

    def _pose(self, fix: Fix | None) -> TagPose:
        t = self.tracker
        self.counters.count("pose")
        return self._tag_pose(int(t.stamp_ns or 0), t.x, t.P, fix)

    def _tag_pose(self, stamp_ns: int, x: np.ndarray, P: np.ndarray, fix: Fix | None) -> TagPose:
        """The tracker's state layout as a TagPose (3D position and velocity, (6, 6))."""
        d = self.dims
        position = np.zeros(3)
        position[:d] = x[:d]
        if d == 2:
            position[2] = self.tag_height
        velocity = np.zeros(3)
        velocity[:d] = x[d : 2 * d]
        covariance = np.zeros((6, 6))
        covariance[self._pose_index] = P[: 2 * d, : 2 * d]
        return TagPose(stamp_ns, position, velocity, covariance, fix)

    def smoothed(self, final: bool = False) -> list[TagPose]:
        """The fixed-lag smoothed track's poses that are ready, oldest first (none without
        ``track_smooth_lag_s``); ``final``: the ranges ended, so all the states held."""
        t, smoother = self.tracker, self.tracker.smoother
        if smoother is None:
            return []
        if final and t.stamp_ns is not None:
            smoother.end(t.stamp_ns, t.x, t.P)
        ready, smoother.ready = smoother.ready, []
        return [self._tag_pose(s.stamp_ns, s.x, s.P, None) for s in ready]

    def _close_cycle(self) -> TagPose | None:
        cycle, self._cycle = self._cycle, _Cycle()
        if not cycle.anchors:
            return None
        fix = self._fix(cycle)
        if fix is None:
            return None
        stamp = sum(cycle.stamps) // len(cycle.stamps)  # exact in integers
        t = self.tracker
        if not t.started or t.stale(stamp) or self._refused >= _RESTART_AFTER:
            self._refused = 0
            t.start(max(stamp, t.stamp_ns or stamp), fix.position, fix.covariance)
            return self._pose(fix)
        if self.config.track_mode == "fix":
            if stamp < (t.stamp_ns or 0):
                self.counters.drop("late_range")
                return None
            accepted = t.update_fix(stamp, fix.position, fix.covariance)
        else:  # the fix only checks the track (where the ranges have brought it)
            accepted = t.agrees(max(stamp, t.stamp_ns or stamp), fix.position, fix.covariance)
        self._refused = 0 if accepted else self._refused + 1
        if not accepted:
            self.counters.drop("gated_fix")
        return self._pose(fix) if accepted and self.config.track_mode == "fix" else None

    def range(self, measured: UwbRangeMeasurement) -> list[TagPose]:
        """One range (stamp order): the tag poses it produced (none, one or two)."""
        position = np.asarray(measured.anchor_position, dtype=np.float64)
        if not np.isfinite(position).all():
            self.counters.drop("unknown_anchor")
            return []
        out: list[TagPose] = []
        cycle = self._cycle
        window_ns = self.config.fix_window_s * NS_PER_S
        if measured.anchor_id in cycle.anchors or (
            cycle.stamps and measured.stamp_ns - cycle.stamps[0] > window_ns
        ):
            pose = self._close_cycle()
            out += [pose] if pose is not None else []
        self._cycle.anchors[measured.anchor_id] = measured
        self._cycle.stamps.append(measured.stamp_ns)
        if self.config.track_mode == "range" and self.tracker.started:
            out += self._range_update(measured, position)
        if self.anchors and self._cycle.anchors.keys() >= self.anchors.keys():
            pose = self._close_cycle()  # every anchor heard: no need to wait for the next
            out += [pose] if pose is not None else []
        return out

    def _range_update(self, measured: UwbRangeMeasurement, anchor: np.ndarray) -> list[TagPose]:
        if measured.stamp_ns < (self.tracker.stamp_ns or 0):
            self.counters.drop("late_range")
            return []
        sigma = measured.range_sigma_m or self.config.fix_range_sigma_m
        value = measured.range_m - self.bias_m
        z = self.tag_height
        link = self._links.get(measured.anchor_id)
        if self.tracker.update_range(measured.stamp_ns, anchor, value, sigma, z, link):
            return [self._pose(None)]
        self.counters.drop("gated_range")
        return []
