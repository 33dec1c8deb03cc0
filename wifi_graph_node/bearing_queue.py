"""Bearings waiting for their keyframe: the buffer, the outlier gate and the attachment.

Determinism: the answer depends only on the message stamps. A bearing waits in a buffer until
odometry has passed its stamp plus ``bearing_delay`` (the cut); once the cut has passed it by
the outlier window too (so that every later neighbour that judges it is in), it is taken, in
(stamp, txmac) order, attached to the keyframe before its stamp composed with the odometry
delta to the stamp. A bearing that arrives after the cut is a counted drop.
"""

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from wais_ros.core.counters import Counters
from wais_ros.core.measurements import BearingMeasurement
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.keyframes import Keyframes, OdometryHistory
from wifi_graph_node.outliers import ConsistencyGate

#: bearings that may wait for odometry before the oldest are dropped
_MAX_BUFFERED = 20000
#: a bearing stamped this far (ns) from the odometry's time is a clock problem, not a delay
_CLOCK_GAP_NS = 10 * 10**9

logger = logging.getLogger(__name__)


@dataclass
class AttachedBearing:
    """A bearing ready for the graph: its keyframe, the radio there at its stamp, its noise."""

    stamp_ns: int
    keyframe: int
    #: the radio at the bearing's stamp in the keyframe's body frame (gtsam.Pose3)
    radio_in_keyframe: Any
    aoa: float
    sigma: float
    rssi: float
    #: radians, and its std; NaN when the bearing has none (or elevations are not used)
    elevation: float = float("nan")
    elevation_sigma: float = float("nan")


class BearingQueue:
    """Buffers bearings until their time comes, gates outliers, attaches them to keyframes."""

    def __init__(
        self,
        config: GraphConfig,
        counters: Counters,
        keyframes: Keyframes,
        odometry: OdometryHistory,
        radio: Any,
    ) -> None:
        self.config = config
        self.counters = counters
        self._keyframes = keyframes
        self._odometry = odometry
        self._radio = radio
        self._gate = ConsistencyGate(round(config.outlier_window * 1e9), config.bearing_gate)
        self._buffer: dict[tuple[int, bytes], BearingMeasurement] = {}
        #: odom-frame directions of buffered bearings, once computed (see _later_directions)
        self._directions: dict[tuple[int, bytes], float] = {}
        self._cut_ns: int | None = None  # bearings at or before this stamp are in (or late)
        self._clock_said = False

    def __len__(self) -> int:
        return len(self._buffer)

    def add(self, b: BearingMeasurement) -> None:
        """Buffer a bearing (bad, late, duplicate ones are counted drops)."""
        if not np.isfinite(b.aoa) or abs(b.aoa) > np.pi + 1e-6:
            self.counters.drop("bad_bearing_aoa")
            return
        if len(b.txmac) == 0:
            self.counters.drop("bearing_without_txmac")
            return
        if not np.isfinite(b.confidence) or b.confidence < self.config.min_confidence:
            self.counters.drop("low_confidence")
            return
        if self._cut_ns is not None and abs(b.stamp_ns - self._cut_ns) > _CLOCK_GAP_NS:
            self._say_clock_gap(b.stamp_ns - self._cut_ns)
        if self._cut_ns is not None and b.stamp_ns <= self._cut_ns:
            self.counters.drop("late_bearing")
            return
        key = (b.stamp_ns, bytes(b.txmac))
        if key in self._buffer:
            self.counters.drop("duplicate_bearing")
            return
        if len(self._buffer) >= _MAX_BUFFERED:
            self.counters.drop("bearing_buffer_full")
            return
        self._buffer[key] = b
        self.counters.count("bearings")

    def _say_clock_gap(self, gap_ns: int) -> None:
        """Warn once: bearings far from the odometry's time are a clock problem (CSI stamped 0,
        two machines' clocks apart), and they would only be counted as late or held back."""
        if self._clock_said:
            return
        self._clock_said = True
        where = "before" if gap_ns < 0 else "after"
        logger.warning(
            f"bearings are stamped {abs(gap_ns) / 1e9:.1f} s {where} the odometry's time: are "
            "the CSI and the odometry on one clock (the radio host's clock set, both machines "
            "synchronised, stamps not 0)? Such bearings are dropped (late_bearing) or wait "
            "(said once)"
        )

    def oldest_needed_ns(self, cut_ns: int) -> int:
        """The oldest stamp a bearing still to be taken may have."""
        return cut_ns - self._gate.window_ns

    def take(self, cut_ns: int) -> list[tuple[bytes, AttachedBearing]]:
        """The bearings whose time has come at this cut, attached, outliers dropped, in order."""
        self._cut_ns = cut_ns
        # a bearing is judged against the bearings of the window after it: all of them are in
        # (the late rule) once the cut has passed it by the window
        ready = sorted(k for k in self._buffer if k[0] <= cut_ns - self._gate.window_ns)
        later = self._later_directions(cut_ns)
        out = []
        for stamp_ns, txmac in ready:
            b = self._buffer.pop((stamp_ns, txmac))
            direction = self._directions.pop((stamp_ns, txmac), None)
            attached = self._attach(b)
            if attached is None:
                continue
            if direction is None:
                direction = self._odom_direction(stamp_ns, attached.aoa)
            if self._gate.is_outlier(txmac, stamp_ns, direction, later.get(txmac, [])):
                self.counters.drop("bearing_outlier")
                continue
            out.append((txmac, attached))
        return out

    def _odom_direction(self, stamp_ns: int, aoa: float) -> float:
        """The horizontal direction of a bearing in ``odom`` (the radio at its stamp)."""
        odom = self._odometry.pose_at(stamp_ns)
        assert odom is not None  # called for stamps inside the odometry history
        radio = odom.compose(self._radio)
        d = radio.rotation().matrix() @ np.array([np.cos(aoa), np.sin(aoa), 0.0])
        return float(np.arctan2(d[1], d[0]))

    def _later_directions(self, until_ns: int) -> dict[bytes, list[tuple[int, float]]]:
        """Buffered bearings up to a stamp, per AP: the later neighbours of the ready ones.

        A bearing's direction depends on the odometry at its stamp alone, so it is computed
        once (a bearing is a later neighbour at several keyframes before its own turn)."""
        later: dict[bytes, list[tuple[int, float]]] = {}
        for key, b in sorted(self._buffer.items()):
            stamp_ns, txmac = key
            if stamp_ns > until_ns:
                break
            direction = self._directions.get(key)
            if direction is None and self._odometry.pose_at(stamp_ns) is not None:
                direction = self._directions[key] = self._odom_direction(stamp_ns, b.aoa)
            if direction is not None:
                later.setdefault(txmac, []).append((stamp_ns, direction))
        return later

    def _attach(self, b: BearingMeasurement) -> AttachedBearing | None:
        kf = self._keyframes.before(b.stamp_ns)
        if kf is None:
            self.counters.drop("bearing_before_first_keyframe")
            return None
        odom_at = self._odometry.pose_at(b.stamp_ns)
        if odom_at is None:
            self.counters.drop("bearing_outside_odometry")
            return None
        cfg = self.config
        given = b.sigma if np.isfinite(b.sigma) and b.sigma > 0 else cfg.bearing_sigma
        sigma = max(given, cfg.bearing_sigma_min)
        rssi = float(max(b.rssi)) if len(b.rssi) else float("nan")
        body_P_radio = kf.odom.between(odom_at).compose(self._radio)
        attached = AttachedBearing(b.stamp_ns, kf.index, body_P_radio, float(b.aoa), sigma, rssi)
        if cfg.use_elevation and b.elevation >= cfg.elevation_min:
            # trusted no more than its azimuth: the same floor stretches both stds
            attached.elevation = float(b.elevation)
            attached.elevation_sigma = float(b.elevation_sigma) * sigma / given
        return attached
