"""UWB ranges from the tag to anchors: the second measurement type of the graph (issue 14).

A range enters at the keyframe where odometry has passed its stamp (the bearings' cut), attached
to the keyframe before its stamp: the tag there is the keyframe composed with the odometry delta
to the stamp and ``tag_pose`` (``range_factors``: gtsam's C++ factors where it has them). Each
range factor is Huber-robust (NLOS paths read long); a range that misses the estimate by more
than ``uwb_gate`` once its anchor is settled is a counted drop.

Anchors are landmarks (their own kind, key ``u``). A surveyed one (``anchors``) starts at its
first range with a tight prior, but its range factors hold its surveyed position as a constant
(a variable tied to every keyframe would sit in every separator of the Bayes tree); its key
serves factors that need the anchor as a variable (the reflections of ``walls``). An unknown one
waits, pending, until its ranges were taken from tag positions spread enough to multilaterate
it (``multilateration``), then starts with a free horizontal prior and a height prior, is held
back when its step fails, and is re-multilaterated under a new key when its recent ranges keep
missing it, as APs are.

Ranges read long: a bias (``uwb_bias``: common or per link) and, with ``uwb_range_scale``, a
scale error (Plaza's 2.8 m is 7% at every distance), estimated as chains of scalar variables
beside the keyframes (``range_calibration``). The scale starts only once the fused ranges
spread enough to tell it from the bias.
"""

import logging
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np

from wais_ros.core.errors import ConfigError
from wais_ros.core.uwb import UwbRangeMeasurement, parse_anchors
from wifi_graph_node import factors
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.keyframes import pose_key
from wifi_graph_node.landmarks import Landmark, LandmarkKind
from wifi_graph_node.measurement import GraphParts, KeyframeStep
from wifi_graph_node.multilateration import multilaterate
from wifi_graph_node.poses import pose3_from_xyzrpy
from wifi_graph_node.range_calibration import RangeCalibration
from wifi_graph_node.range_factors import range_factor, scaled_range_group

logger = logging.getLogger(__name__)

ANCHOR_CHAR = "u"
#: horizontal std of the prior of a multilaterated anchor (effectively none)
_FREE_HORIZONTAL_SIGMA = 1e3
#: ranges an anchor must have fused before the gate judges its ranges
_SETTLED_RANGES = 30
#: an anchor is re-multilaterated at most this many times
_MAX_REINITS = 3
#: ranges that may wait for odometry before the oldest are dropped
_MAX_BUFFERED = 20000


@dataclass
class AttachedRange:
    """A range ready for the graph: its keyframe, the tag there at its stamp, and its std."""

    stamp_ns: int
    keyframe: int
    #: the tag at the range's stamp in the keyframe's body frame (gtsam.Pose3)
    tag_in_keyframe: Any
    range_m: float
    sigma: float
    #: the bias variable it was given and its chain (None: no bias)
    bias_key: int | None = None
    bias_chain: str | None = None
    #: the range scale variable it was given (None: no scale)
    scale_key: int | None = None


@dataclass(eq=False)
class Anchor(Landmark):
    """One UWB anchor: surveyed or not, its ranges (pending until it starts)."""

    surveyed: np.ndarray | None = None
    ranges: list[AttachedRange] = field(default_factory=list)
    pending: list[AttachedRange] = field(default_factory=list)
    residuals: deque[float] = field(default_factory=lambda: deque(maxlen=64))
    since_check: int = 0
    last_attempt: int = 0
    fused: int = 0

    def __str__(self) -> str:
        return f"UWB anchor {self.ident.decode()}"


class Ranges:
    """UWB ranges in the graph (a :class:`~wifi_graph_node.measurement.Measurement`)."""

    @staticmethod
    def landmark_kinds(config: GraphConfig) -> Sequence[LandmarkKind]:
        restart = np.diag([0.25, 0.25, config.uwb_anchor_height_sigma**2])
        return [LandmarkKind("UWB anchor", ANCHOR_CHAR, 0.1, restart), *RangeCalibration.kinds()]

    def __init__(self, parts: GraphParts) -> None:
        self._parts = parts
        self.config = cfg = parts.config
        self.kind = next(k for k in parts.landmarks.kinds() if k.char == ANCHOR_CHAR)
        try:
            self._tag = pose3_from_xyzrpy(cfg.tag_pose)
        except ValueError as exc:
            raise ConfigError(f"parameter 'tag_pose': {exc}") from None
        self._surveyed = parse_anchors(list(cfg.anchors))
        self._anchors: dict[str, Anchor] = {}
        self._buffer: list[UwbRangeMeasurement] = []
        self._cut_ns: int | None = None
        self.calibration = RangeCalibration(parts)
        self._huber = gtsam.noiseModel.mEstimator.Huber.Create(cfg.uwb_huber_k)

    # ------------------------------------------------------------------------------ inputs

    def add(self, r: UwbRangeMeasurement) -> None:
        """Buffer a range until odometry has passed its stamp (bad, late ones: counted drops)."""
        counters = self._parts.counters
        if not np.isfinite(r.range_m) or r.range_m <= 0 or not r.anchor_id:
            counters.drop("bad_range")
            return
        if self._cut_ns is not None and r.stamp_ns <= self._cut_ns:
            counters.drop("late_range")
            return
        if len(self._buffer) >= _MAX_BUFFERED:
            counters.drop("range_buffer_full")
            return
        self._buffer.append(r)
        counters.count("ranges")

    # ------------------------------------------------------------------------------ outputs

    def anchors(self) -> dict[str, np.ndarray]:
        """Anchor ID -> its current position estimate (started anchors the solver holds)."""
        out = {}
        for name, a in self._anchors.items():
            if a.key is not None and self._parts.smoother.has(a.key):
                out[name] = np.asarray(self._parts.estimates.point(a.key), dtype=np.float64)
        return out

    # ------------------------------------------------------------------------------ the graph

    def factors_for_keyframe(self, step: KeyframeStep) -> tuple[list[Any], list[Landmark]]:
        """Factors of the ranges whose time has come, and the anchors they started."""
        self._cut_ns = step.cut_ns
        ready = sorted(
            (r for r in self._buffer if r.stamp_ns <= step.cut_ns),
            key=lambda r: (r.stamp_ns, r.anchor_id),
        )
        if not ready:
            return [], []
        self._buffer = [r for r in self._buffer if r.stamp_ns > step.cut_ns]
        new: list[Any] = []
        touched: list[Anchor] = []
        started: list[Landmark] = []
        accepted: list[tuple[Anchor, AttachedRange]] = []
        for r in ready:
            attached = self._attach(r)
            if attached is None:
                continue
            anchor = self._anchor(r.anchor_id)
            attached.bias_chain = self.calibration.chain_of(r.anchor_id)
            if anchor.key is None and anchor.surveyed is not None:
                self._start(anchor, anchor.surveyed, self._surveyed_cov(), step, new, started)
            if anchor.key is None:
                anchor.pending.append(attached)
                if anchor not in touched:
                    touched.append(anchor)
                continue
            if not self._parts.smoother.holds(pose_key(attached.keyframe), step.values):
                self._parts.counters.drop("range_keyframe_left_window")
                continue
            self._calibrate(attached, step, new)
            if not self._judge(anchor, attached, step):
                continue
            anchor.ranges.append(attached)
            anchor.fused += 1
            self.calibration.observe(attached.range_m, attached.bias_chain)
            accepted.append((anchor, attached))
        new += self._range_factors(accepted)
        for anchor in touched:
            if self._try_start(anchor, step, new, started):
                new += self._range_factors([(anchor, a) for a in anchor.ranges])
        return new, started

    def factors(self) -> list[Any]:
        out = self.calibration.factors()
        started = [a for a in self._anchors.values() if a.key is not None]
        for a in started:
            assert a.key is not None and a.prior is not None
            out.append(factors.ap_prior(a.key, *a.prior))
        return out + self._range_factors([(a, r) for a in started for r in a.ranges])

    def hold_back(self, started: Sequence[Landmark]) -> None:
        """Return the anchors that just started to pending (surveyed ones start again later)."""
        for a in started:
            if not isinstance(a, Anchor):
                continue
            self._parts.landmarks.hold_back(a)
            a.pending = a.ranges + a.pending if a.surveyed is None else []
            a.ranges = []
            a.last_attempt = len(a.pending)
            self._parts.counters.count("anchors_held_back")

    def forget_before(self, first_in_window: int) -> None:
        """Drop ranges and bias variables of keyframes that left the window."""
        for a in self._anchors.values():
            a.ranges = [r for r in a.ranges if r.keyframe >= first_in_window]
        self.calibration.forget_before(first_in_window)

    def oldest_needed_ns(self, cut_ns: int) -> int:
        return cut_ns

    def after_update(self, step: KeyframeStep) -> None:
        """Keep the bias estimates; re-multilaterate an anchor whose ranges keep missing it."""
        self.calibration.after_update()
        cfg = self.config
        for a in self._anchors.values():
            if a.key is None or a.surveyed is not None or a.since_check < cfg.uwb_reinit_window:
                continue
            a.since_check = 0
            recent = list(a.residuals)[-cfg.uwb_reinit_window :]
            if np.median(np.abs(recent)) < cfg.uwb_reinit_residual or a.reinits >= _MAX_REINITS:
                continue
            found = self._multilaterate(a.ranges[-4 * cfg.uwb_reinit_window :], step)
            if found is None:
                continue
            current = np.asarray(self._parts.smoother.point(a.key))
            logger.warning(
                "%s misses its ranges by %.2f m; re-multilaterated %.1f m away",
                a,
                float(np.median(np.abs(recent))),
                float(np.linalg.norm(found - current)),
            )
            a.residuals.clear()
            self._parts.estimates.keep(self._parts.smoother.estimate())
            self._parts.landmarks.reinitialise(a, found)
            self._parts.counters.count("anchors_reinitialised")
            self._parts.smoother.restart_landmark(self._parts, a, self._window_factors(a))

    # ------------------------------------------------------------------------------ anchors

    def _anchor(self, name: str) -> Anchor:
        anchor = self._anchors.get(name)
        if anchor is None:
            anchor = Anchor(self.kind, name.encode(), surveyed=self._surveyed.get(name))
            self._anchors[name] = anchor
            self._parts.landmarks.add(anchor)
            self._parts.counters.count("anchors_discovered")
            logger.info(
                "new %s (%s)", anchor, "surveyed" if anchor.surveyed is not None else "to map"
            )
        return anchor

    def _window_factors(self, anchor: Anchor) -> Callable[[], list[Any]]:
        """The range factors of an anchor on variables the solver still holds (lazily: the
        whole graph rebuilds instead)."""
        return lambda: self._range_factors([(anchor, r) for r in anchor.ranges if self._holds(r)])

    def _calibrate(self, r: AttachedRange, step: KeyframeStep, new: list[Any]) -> None:
        """Give a range entering now this step's bias and scale variables (always held)."""
        r.bias_key, r.scale_key = self.calibration.keys(r.bias_chain, step, new)

    def _holds(self, r: AttachedRange, new_values: Any = None) -> bool:
        """Whether a range's factor can still enter: the solver holds (or this step adds) its
        keyframe and its bias and scale variables (a fixed lag marginalised the older ones)."""
        values = gtsam.Values() if new_values is None else new_values
        keys = (pose_key(r.keyframe), r.bias_key, r.scale_key)
        return all(self._parts.smoother.holds(k, values) for k in keys if k is not None)

    def _surveyed_cov(self) -> np.ndarray:
        return np.eye(3) * self.config.uwb_anchor_sigma**2

    def _start(
        self,
        anchor: Anchor,
        position: np.ndarray,
        cov: np.ndarray,
        step: KeyframeStep,
        new: list[Any],
        started: list[Landmark],
    ) -> None:
        self._parts.landmarks.start(anchor, position, cov, step.values)
        assert anchor.key is not None
        new.append(factors.ap_prior(anchor.key, position, cov))
        started.append(anchor)

    def _try_start(
        self, anchor: Anchor, step: KeyframeStep, new: list[Any], started: list[Landmark]
    ) -> bool:
        """Multilaterate a pending unknown anchor once its ranges allow it."""
        n = len(anchor.pending)
        if n < self.config.uwb_anchor_min_ranges or n - anchor.last_attempt < 10:
            return False
        anchor.last_attempt = n
        found = self._multilaterate(anchor.pending, step)
        if found is None:
            return False
        cov = np.diag([_FREE_HORIZONTAL_SIGMA**2] * 2 + [self.config.uwb_anchor_height_sigma**2])
        self._start(anchor, found, cov, step, new, started)
        self._parts.counters.count("anchors_multilaterated")
        holds = self._parts.smoother.holds
        anchor.ranges = [r for r in anchor.pending if holds(pose_key(r.keyframe), step.values)]
        for r in anchor.ranges:
            self._calibrate(r, step, new)
            self.calibration.observe(r.range_m, r.bias_chain)
        anchor.fused += len(anchor.ranges)
        anchor.pending = []
        return True

    def _multilaterate(self, ranges: list[AttachedRange], step: KeyframeStep) -> np.ndarray | None:
        if len(ranges) < 4:
            return None
        tags = np.array([self._tag_at(r, step).translation() for r in ranges])
        measured = np.array([self._corrected(r) for r in ranges])
        height = float(np.median(tags[:, 2])) + self.config.uwb_anchor_height
        return multilaterate(tags, measured, height, self.config.uwb_anchor_min_spread)

    # ------------------------------------------------------------------------------ ranges

    def _attach(self, r: UwbRangeMeasurement) -> AttachedRange | None:
        parts = self._parts
        kf = parts.keyframes.before(r.stamp_ns)
        if kf is None:
            parts.counters.drop("range_before_first_keyframe")
            return None
        odom_at = parts.odometry.pose_at(r.stamp_ns)
        if odom_at is None:
            parts.counters.drop("range_outside_odometry")
            return None
        sigma = r.range_sigma_m if np.isfinite(r.range_sigma_m) and r.range_sigma_m > 0 else 0.0
        sigma = max(sigma, self.config.uwb_range_sigma)
        tag = kf.odom.between(odom_at).compose(self._tag)
        return AttachedRange(r.stamp_ns, kf.index, tag, float(r.range_m), sigma)

    def _corrected(self, r: AttachedRange) -> float:
        """A range with the latest estimates of its bias and the scale taken out."""
        return self.calibration.corrected(r.range_m, r.bias_chain)

    def _tag_at(self, r: AttachedRange, step: KeyframeStep) -> Any:
        """The tag at a range's stamp in ``map`` (the new keyframe at ``step.pose``)."""
        if r.keyframe == step.keyframe.index:
            base = step.pose
        else:
            base = self._parts.estimates.pose(r.keyframe)
        return base.compose(r.tag_in_keyframe)

    def _judge(self, anchor: Anchor, r: AttachedRange, step: KeyframeStep) -> bool:
        """Watch the misfit; gate it once the anchor is settled (False: a counted drop)."""
        assert anchor.key is not None
        tag = self._tag_at(r, step).translation()
        if anchor.surveyed is not None:
            position = anchor.surveyed
        elif step.values.exists(anchor.key):
            position = step.values.atPoint3(anchor.key)
        else:
            position = self._parts.estimates.point(anchor.key)
        residual = self._corrected(r) - float(np.linalg.norm(position - tag))
        anchor.residuals.append(residual)
        anchor.since_check += 1
        if anchor.fused >= _SETTLED_RANGES and abs(residual) > self.config.uwb_gate:
            self._parts.counters.drop("range_outlier")
            return False
        return True

    def _range_factors(self, ranges: Sequence[tuple[Anchor, AttachedRange]]) -> list[Any]:
        """The factors of these ranges: one each, or with a scale, one per keyframe and
        calibration variables for the surveyed anchors' (``scaled_range_group``)."""
        out: list[Any] = []
        groups: dict[tuple[int, int | None, int | None], list[Any]] = {}
        for anchor, r in ranges:
            if anchor.surveyed is not None and r.scale_key is not None:
                row = (anchor.surveyed, r.range_m, r.sigma, r.tag_in_keyframe)
                groups.setdefault((r.keyframe, r.bias_key, r.scale_key), []).append(row)
            else:
                out.append(self._range_factor(anchor, r))
        for (keyframe, bias_key, scale_key), rows in groups.items():
            assert bias_key is not None and scale_key is not None
            k = self.config.uwb_huber_k
            out.append(scaled_range_group(pose_key(keyframe), bias_key, scale_key, rows, k))
        return out

    def _range_factor(self, anchor: Anchor, r: AttachedRange) -> Any:
        assert anchor.key is not None
        noise = gtsam.noiseModel.Robust.Create(
            self._huber, gtsam.noiseModel.Isotropic.Sigma(1, r.sigma)
        )
        return range_factor(
            pose_key(r.keyframe),
            anchor.key if anchor.surveyed is None else anchor.surveyed,
            r.range_m,
            noise,
            r.tag_in_keyframe,
            r.bias_key,
            r.scale_key,
        )
