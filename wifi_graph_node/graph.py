"""The Wi-Fi graph: odometry keyframes and AP bearings in iSAM2 (the WAIS paper, Section 4.2-4.3).

Determinism: the answer depends only on the message stamps. A bearing waits in a buffer until
odometry has passed its stamp plus ``bearing_delay``; it then enters the graph at the next
keyframe, in (stamp, txmac) order, attached to the keyframe before its stamp composed with the
odometry delta to the stamp. A bearing that arrives after that moment is a counted drop.
"""

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import gtsam
import numpy as np

from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import (
    AccessPointEstimate,
    BearingMeasurement,
    OdometrySample,
    TransformSample,
    elevation_tangent,
)
from wifi_graph_node import factors
from wifi_graph_node.ap_map import load_ap_map, save_ap_map
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.initialisation import Rays, strongest_rssi_start, triangulate
from wifi_graph_node.keyframes import Keyframe, Keyframes, KeyframeSelector, OdometryHistory
from wifi_graph_node.outliers import ConsistencyGate
from wifi_graph_node.poses import (
    is_positive_definite,
    pose3_from_xyzrpy,
    pose3_of,
    quaternion_xyzw,
    sample_of,
)
from wifi_graph_node.smoother import (
    AP_CHAR,
    POSE_CHAR,
    FixedLagSmoother,
    WholeGraphSmoother,
    isam2_params,
)

#: a triangulated AP must be pinned down to this horizontal std (metres) before it enters
_MAX_INIT_STD = 1.5
#: horizontal std of the prior that keeps a triangulated AP determined (effectively none)
_FREE_HORIZONTAL_SIGMA = 1e3
#: a re-triangulation closer than this (m) to the current AP is no reason to restart it
_MIN_REINIT_MOVE = 2.0
#: an AP is re-initialised at most this many times
_MAX_REINITS = 3
#: bearings that may wait for odometry before the oldest are dropped
_MAX_BUFFERED = 20000
#: keyframes between snapshots of the estimate a rebuild starts from
_SNAPSHOT_EVERY = 25
#: extra iSAM2 iterations after a rebuild
_REBUILD_ITERATIONS = 3
#: an odometry step faster than this (m/s) is a tracking jump: its factor is loosened
_MAX_SPEED = 5.0


def pose_key(index: int) -> int:
    return gtsam.symbol(POSE_CHAR, index)


def ap_key(index: int) -> int:
    return gtsam.symbol(AP_CHAR, index)


@dataclass
class _Bearing:
    """A bearing ready for the graph: its keyframe, the radio there at its stamp, its noise."""

    stamp_ns: int
    keyframe: int
    radio_in_keyframe: gtsam.Pose3
    aoa: float
    sigma: float
    rssi: float
    #: radians, and its std; NaN when the bearing has none (or elevations are not used)
    elevation: float = float("nan")
    elevation_sigma: float = float("nan")


@dataclass
class _AccessPoint:
    """One AP: its graph key once initialised, its bearings, and how well they fit it."""

    txmac: bytes
    key: int | None = None
    bearings: list[_Bearing] = field(default_factory=list)
    pending: list[_Bearing] = field(default_factory=list)
    residuals: deque = field(default_factory=lambda: deque(maxlen=64))
    since_check: int = 0
    reinits: int = 0
    last_attempt: int = 0
    #: prior of the AP start: (position, 3x3 covariance)
    prior: tuple[np.ndarray, np.ndarray] | None = None
    loaded_bearings: int = 0
    #: from an AP map file (known before its first bearing)
    loaded: bool = False

    #: bearings forgotten once their keyframes left the fixed lag (without batch_history)
    forgotten_bearings: int = 0

    @property
    def n_bearings(self) -> int:
        return self.loaded_bearings + self.forgotten_bearings + len(self.bearings)


def _validate(config: GraphConfig) -> None:
    positive = [
        "keyframe_distance",
        "keyframe_angle",
        "keyframe_interval",
        "bearing_sigma",
        "bearing_sigma_min",
        "huber_k",
        "tilt_sigma",
        "bearing_gate",
        "outlier_window",
        "ap_height_sigma",
        "ap_min_spread",
        "ap_inlier_angle",
        "ap_prior_sigma",
        "ap_reinit_residual",
        "relinearize_threshold",
        "ap_relinearize_threshold",
        "ap_map_prior_scale",
    ]
    for name in positive:
        value = getattr(config, name)
        if not np.isfinite(value) or value <= 0:
            raise ConfigError(f"parameter '{name}' must be a positive number, got {value!r}")
    if config.bearing_delay < 0:
        raise ConfigError("parameter 'bearing_delay' must be >= 0")
    for name in ("ap_min_bearings", "ap_fallback_bearings", "ap_reinit_window"):
        if getattr(config, name) < 2:
            raise ConfigError(f"parameter '{name}' must be >= 2")
    if config.relinearize_skip < 1:
        raise ConfigError("parameter 'relinearize_skip' must be >= 1")
    for name in ("odom_sigma_per_m", "odom_sigma_floor", "initial_pose_sigma"):
        values = np.asarray(getattr(config, name), dtype=np.float64)
        if values.shape != (6,) or not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ConfigError(f"parameter '{name}' must list 6 non-negative numbers")
    if np.any(np.asarray(config.odom_sigma_floor) <= 0) or np.any(
        np.asarray(config.initial_pose_sigma) <= 0
    ):
        raise ConfigError("parameters 'odom_sigma_floor' and 'initial_pose_sigma' must be > 0")
    if config.fixed_lag < 0:
        raise ConfigError("parameter 'fixed_lag' must be >= 0 (0 = the whole graph)")
    if 0 < config.fixed_lag < 2 * (config.bearing_delay + config.keyframe_interval):
        raise ConfigError(
            "parameter 'fixed_lag' must be at least 2 * (bearing_delay + keyframe_interval)"
        )


class WifiGraph:
    """Odometry + bearings -> corrected poses in ``map`` and an AP map (one object per run)."""

    def __init__(self, config: GraphConfig, log: Callable[[str], None] = print) -> None:
        _validate(config)
        try:
            self._radio = pose3_from_xyzrpy(config.radio_pose)
        except ValueError as exc:
            raise ConfigError(f"parameter 'radio_pose': {exc}") from None
        self.config = config
        self.log = log
        self.counters = Counters("wifi_graph_node")
        self.update_times_s: list[float] = []
        params = isam2_params(
            config.optimizer,
            config.relinearize_threshold,
            config.ap_relinearize_threshold,
            config.relinearize_skip,
        )
        self._smoother = (
            FixedLagSmoother(params, config.fixed_lag)
            if config.fixed_lag > 0
            else WholeGraphSmoother(params)
        )
        self._selector = KeyframeSelector(
            config.keyframe_distance, config.keyframe_angle, config.keyframe_interval
        )
        self._delay_ns = round(config.bearing_delay * 1e9)
        self._gate = ConsistencyGate(round(config.outlier_window * 1e9), config.bearing_gate)
        self._keyframes = Keyframes()
        self._history = OdometryHistory()
        self._buffer: dict[tuple[int, bytes], BearingMeasurement] = {}
        #: odom-frame directions of buffered bearings, once computed (see _later_directions)
        self._directions: dict[tuple[int, bytes], float] = {}
        self._cut_ns: int | None = None  # bearings at or before this stamp are in (or late)
        self._last_odom: OdometrySample | None = None
        self._last_odom_pose: gtsam.Pose3 | None = None
        self._jump_since_keyframe = False
        self._map_T_odom = gtsam.Pose3()
        self._aps: dict[bytes, _AccessPoint] = {}
        self._next_ap_index = 0
        # everything the graph holds, for rebuilding iSAM2 and for the batch optimum (a fixed
        # lag needs neither: without batch_history it forgets what leaves its window)
        self._keeps_all_factors = self._smoother.keeps_history or config.batch_history
        self._odometry_factors: list[gtsam.NonlinearFactor] = []
        self._initial = gtsam.Values()
        self._estimate_cache: gtsam.Values | None = None
        #: estimates looked up since the last solver step (a lookup costs tens of microseconds)
        self._lookups: dict[int, object] = {}
        self._snapshot = gtsam.Values()
        self._history_poses: dict[int, gtsam.Pose3] = {}
        self._window_start = 0
        if config.ap_map_file and Path(config.ap_map_file).exists():
            self._load_map(Path(config.ap_map_file))

    # ------------------------------------------------------------------------------ inputs

    def add_odometry(self, o: OdometrySample) -> OdometrySample | None:
        """The real-time estimate of this odometry message in ``map`` (None when dropped)."""
        if not self._odometry_is_valid(o):
            return None
        pose = pose3_of(o)
        self.counters.count("odometry")
        if self._last_odom is not None:
            dt = (o.stamp_ns - self._last_odom.stamp_ns) / 1e9
            step = np.linalg.norm(pose.translation() - self._last_odom_pose.translation())
            if step > _MAX_SPEED * dt and step > self.config.keyframe_distance:
                self._jump_since_keyframe = True
                self.counters.count("odometry_jumps")
        self._history.append(o.stamp_ns, pose)
        self._last_odom, self._last_odom_pose = o, pose
        if self._selector.is_new_keyframe(self._keyframes.last, o.stamp_ns, pose):
            start = time.perf_counter()
            self._add_keyframe(o, pose)
            self.update_times_s.append(time.perf_counter() - start)
        return self._corrected(o, pose)

    def add_bearing(self, b: BearingMeasurement) -> None:
        """Buffer a bearing until odometry has passed its stamp plus ``bearing_delay``."""
        if not np.isfinite(b.aoa) or abs(b.aoa) > np.pi + 1e-6:
            self.counters.drop("bad_bearing_aoa")
            return
        if len(b.txmac) == 0:
            self.counters.drop("bearing_without_txmac")
            return
        if not np.isfinite(b.confidence) or b.confidence < self.config.min_confidence:
            self.counters.drop("low_confidence")
            return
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

    # ------------------------------------------------------------------------------ outputs

    def map_to_odom(self, stamp_ns: int) -> TransformSample:
        """The latest ``map`` -> ``odom`` correction, stamped ``stamp_ns``."""
        return TransformSample(
            stamp_ns=stamp_ns,
            frame_id=self.config.map_frame,
            child_frame_id=self.config.odom_frame,
            translation=np.asarray(self._map_T_odom.translation(), dtype=np.float64),
            rotation=quaternion_xyzw(self._map_T_odom),
        )

    def path(self) -> list[OdometrySample]:
        """The current smoothed keyframes in ``map``."""
        estimate = self._estimate()
        poses = []
        for kf in self._keyframes.frames:
            key = pose_key(kf.index)
            if estimate.exists(key):
                pose = estimate.atPose3(key)
            elif kf.index in self._history_poses:
                pose = self._history_poses[kf.index]
            else:
                continue
            poses.append(
                OdometrySample(
                    stamp_ns=kf.stamp_ns,
                    position=np.asarray(pose.translation(), dtype=np.float64),
                    orientation=quaternion_xyzw(pose),
                    frame_id=self.config.map_frame,
                    child_frame_id=self.config.base_frame,
                )
            )
        return poses

    def access_points(self) -> list[AccessPointEstimate]:
        """The current AP map: position, 3x3 covariance and bearings fused, per AP."""
        estimate = self._estimate()
        out = []
        for ap in self._aps.values():
            if ap.key is not None and estimate.exists(ap.key):
                position = np.asarray(estimate.atPoint3(ap.key), dtype=np.float64)
                try:
                    cov = np.asarray(self._smoother.marginal(ap.key), dtype=np.float64)
                except RuntimeError:
                    cov = ap.prior[1] if ap.prior is not None else np.eye(3)
            elif ap.key is None and ap.prior is not None and ap.loaded:
                position, cov = ap.prior
            else:
                continue
            out.append(AccessPointEstimate(bytes(ap.txmac), position, cov, ap.n_bearings))
        return out

    def save_map(self, path: str | Path) -> None:
        """Write the current AP map (YAML) for a later run to start from."""
        save_ap_map(Path(path), self.access_points(), self.config.map_frame)
        self.log(f"wifi_graph_node: saved {len(self.access_points())} APs to {path}")

    # ------------------------------------------------------------------------------ batch

    def held(self) -> dict[str, int]:
        """How much history the graph holds (what grows with the run)."""
        return {
            "keyframes": len(self._keyframes),
            "odometry_factors": len(self._odometry_factors),
            "initial_values": self._initial.size(),
            "bearings": sum(len(ap.bearings) for ap in self._aps.values()),
        }

    def graph_and_initial(self) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values]:
        """Every factor of the run and the initial value of every variable (batch optimum).

        ValueError when the graph forgot them (a fixed lag without ``batch_history``)."""
        if not self._keeps_all_factors:
            raise ValueError("the batch optimum needs batch_history (or fixed_lag 0)")
        return self._all_factors(), gtsam.Values(self._initial)

    def current_estimate(self) -> gtsam.Values:
        """The latest estimate of every variable of the run (the batch optimum starts here).

        The solver's for the variables it holds; for keyframes a fixed lag marginalised, their
        estimate as they left the window (not their dead-reckoned initial value, from which
        Levenberg-Marquardt would stop in a worse minimum).
        """
        estimate = gtsam.Values(self._estimate())
        for index, pose in self._history_poses.items():
            if not estimate.exists(pose_key(index)):
                estimate.insert(pose_key(index), pose)
        return estimate

    def keyframe_stamps(self) -> dict[int, int]:
        """Graph key -> stamp of every keyframe."""
        return {pose_key(kf.index): kf.stamp_ns for kf in self._keyframes.frames}

    def ap_keys(self) -> dict[bytes, int]:
        """txmac -> graph key of every AP in the graph."""
        return {ap.txmac: ap.key for ap in self._aps.values() if ap.key is not None}

    # ------------------------------------------------------------------------------ odometry

    def _odometry_is_valid(self, o: OdometrySample) -> bool:
        position = np.asarray(o.position, dtype=np.float64)
        q = np.asarray(o.orientation, dtype=np.float64)
        if (
            position.shape != (3,)
            or q.shape != (4,)
            or not np.all(np.isfinite(position))
            or not np.all(np.isfinite(q))
            or np.linalg.norm(q) < 1e-6
        ):
            self.counters.drop("nan_odometry")
            return False
        if self._last_odom is not None:
            if o.stamp_ns == self._last_odom.stamp_ns:
                self.counters.drop("duplicate_odometry_stamp")
                return False
            if o.stamp_ns < self._last_odom.stamp_ns:
                self.counters.drop("backwards_odometry")
                return False
        return True

    def _corrected(self, o: OdometrySample, pose: gtsam.Pose3) -> OdometrySample:
        return sample_of(
            self._map_T_odom.compose(pose), o, self.config.map_frame, self.config.base_frame
        )

    def _step_covariance(self, last: Keyframe, step: gtsam.Pose3, o: OdometrySample) -> np.ndarray:
        cfg = self.config
        if self._jump_since_keyframe:
            self.counters.count("odometry_factors/jump")
            spread = max(float(np.linalg.norm(step.translation())), 1.0)
            return np.diag([spread**2] * 3 + [0.05**2, 0.05**2, 0.5**2])
        if (
            cfg.use_odom_covariance
            and is_positive_definite(last.covariance)
            and is_positive_definite(o.covariance)
        ):
            growth = factors.covariance_growth(last.odom, last.covariance, o.covariance)
            if is_positive_definite(growth):
                self.counters.count("odometry_factors/message_covariance")
                return growth + np.diag(np.asarray(cfg.odom_sigma_floor) ** 2)
        self.counters.count("odometry_factors/parameter_noise")
        sigmas = factors.odometry_sigmas(
            step,
            np.asarray(cfg.odom_sigma_per_m),
            np.asarray(cfg.odom_sigma_floor),
            cfg.odom_yaw_sigma_per_rad,
        )
        return np.diag(sigmas**2)

    def _add_keyframe(self, o: OdometrySample, pose: gtsam.Pose3) -> None:
        last = self._keyframes.last
        index = len(self._keyframes)
        kf = Keyframe(index, o.stamp_ns, pose, np.array(o.covariance, dtype=np.float64))
        new_factors: list[gtsam.NonlinearFactor] = []
        values = gtsam.Values()
        key = pose_key(index)
        if last is None:
            initial = self._map_T_odom.compose(pose)
            new_factors.append(
                factors.pose_prior(key, initial, np.asarray(self.config.initial_pose_sigma))
            )
        else:
            step = last.odom.between(pose)
            new_factors.append(
                factors.odometry_factor(
                    pose_key(last.index), key, step, self._step_covariance(last, step, o)
                )
            )
            initial = self._pose_estimate(last.index).compose(step)
            new_factors.append(factors.tilt_prior(key, pose, self.config.tilt_sigma))
        self._jump_since_keyframe = False
        values.insert(key, initial)
        self._keyframes.append(kf)
        self.counters.count("keyframes")
        self._cut_ns = o.stamp_ns - self._delay_ns
        if self._keeps_all_factors:
            self._odometry_factors.extend(new_factors)
        self._initial.insert(key, initial)
        new_aps = self._insert_loaded_aps(values) if last is None else []
        bearing_factors, started = self._take_ready_bearings(values, initial, kf)
        self._update(new_factors + bearing_factors, values, new_aps + started, o.stamp_ns)
        self._after_update(index)
        self._forget_old_odometry()

    def _forget_old_odometry(self) -> None:
        """Keep only the odometry a bearing still to come could be attached to."""
        oldest = self._cut_ns - self._gate.window_ns  # the oldest bearing still to enter
        kf = self._keyframes.before(oldest)
        if kf is not None:
            self._history.forget_before(kf.stamp_ns)

    # ------------------------------------------------------------------------------ bearings

    def _take_ready_bearings(
        self, values: gtsam.Values, new_pose: gtsam.Pose3, new_kf: Keyframe
    ) -> tuple[list[gtsam.NonlinearFactor], list[_AccessPoint]]:
        """Factors of the bearings whose time has come, and the APs they started."""
        # a bearing is judged against the bearings of the window after it: all of them are in
        # (the late rule) once the cut has passed it by the window
        ready = sorted(k for k in self._buffer if k[0] <= self._cut_ns - self._gate.window_ns)
        later = self._later_directions(self._cut_ns)
        new_factors: list[gtsam.NonlinearFactor] = []
        touched: list[_AccessPoint] = []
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
            ap = self._aps.get(txmac)
            if ap is None:
                ap = self._aps[txmac] = _AccessPoint(txmac)
                self.counters.count("access_points_discovered")
                self.log(f"wifi_graph_node: new AP {txmac.hex(':')}")
            if ap.key is None:
                ap.pending.append(attached)
                if ap not in touched:
                    touched.append(ap)
                continue
            world_radio = self._world_radio(attached, new_kf, new_pose)
            self._watch_residual(ap, attached, world_radio)
            self._weigh_elevation_at_estimate(ap, attached, world_radio)
            ap.bearings.append(attached)
            new_factors.append(self._bearing_factor(ap, attached))
        started = [ap for ap in touched if self._try_start(ap, values, new_kf, new_pose)]
        for ap in started:
            if not self._smoother.keeps_history:  # bearings on keyframes out of the window go
                ap.bearings = [
                    b
                    for b in ap.bearings
                    if values.exists(pose_key(b.keyframe))
                    or self._smoother.has(pose_key(b.keyframe))
                ]
            new_factors.extend(self._ap_factors(ap))
        return new_factors, started

    def _odom_direction(self, stamp_ns: int, aoa: float) -> float:
        """The horizontal direction of a bearing in ``odom`` (the radio at its stamp)."""
        radio = self._history.pose_at(stamp_ns).compose(self._radio)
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
            if direction is None and self._history.pose_at(stamp_ns) is not None:
                direction = self._directions[key] = self._odom_direction(stamp_ns, b.aoa)
            if direction is not None:
                later.setdefault(txmac, []).append((stamp_ns, direction))
        return later

    def _attach(self, b: BearingMeasurement) -> _Bearing | None:
        kf = self._keyframes.before(b.stamp_ns)
        if kf is None:
            self.counters.drop("bearing_before_first_keyframe")
            return None
        odom_at = self._history.pose_at(b.stamp_ns)
        if odom_at is None:
            self.counters.drop("bearing_outside_odometry")
            return None
        given = b.sigma if np.isfinite(b.sigma) and b.sigma > 0 else self.config.bearing_sigma
        sigma = max(given, self.config.bearing_sigma_min)
        rssi = float(max(b.rssi)) if len(b.rssi) else float("nan")
        body_P_radio = kf.odom.between(odom_at).compose(self._radio)
        attached = _Bearing(b.stamp_ns, kf.index, body_P_radio, float(b.aoa), sigma, rssi)
        if self.config.use_elevation and b.elevation >= self.config.elevation_min:
            # trusted no more than its azimuth: the same floor stretches both stds
            attached.elevation = float(b.elevation)
            attached.elevation_sigma = float(b.elevation_sigma) * sigma / given
        return attached

    def _bearing_factor(self, ap: _AccessPoint, b: _Bearing) -> gtsam.NonlinearFactor:
        noise = factors.bearing_noise(b.sigma, self.config.huber_k, b.elevation, b.elevation_sigma)
        return factors.bearing_factor(
            pose_key(b.keyframe), ap.key, b.radio_in_keyframe, b.aoa, noise, b.elevation
        )

    def _ap_factors(self, ap: _AccessPoint) -> list[gtsam.NonlinearFactor]:
        """The prior and every bearing factor of an AP (when it starts, or on a rebuild)."""
        position, cov = ap.prior
        return [factors.ap_prior(ap.key, position, cov)] + [
            self._bearing_factor(ap, b) for b in ap.bearings
        ]

    def _world_radio(self, b: _Bearing, new_kf: Keyframe, new_pose: gtsam.Pose3) -> gtsam.Pose3:
        base = new_pose if b.keyframe == new_kf.index else self._pose_estimate(b.keyframe)
        return base.compose(b.radio_in_keyframe)

    def _pose_estimate(self, index: int) -> gtsam.Pose3:
        key = pose_key(index)
        if key not in self._lookups:
            if self._smoother.has(key):
                self._lookups[key] = self._smoother.pose(key)
            elif index in self._history_poses:
                self._lookups[key] = self._history_poses[index]
            else:
                self._lookups[key] = self._initial.atPose3(key)
        return self._lookups[key]

    def _ap_estimate(self, key: int) -> np.ndarray:
        if key not in self._lookups:
            self._lookups[key] = np.asarray(self._smoother.point(key), dtype=np.float64)
        return self._lookups[key]

    def _rays(self, bearings: list[_Bearing], new_kf: Keyframe, new_pose: gtsam.Pose3):
        poses = [self._world_radio(b, new_kf, new_pose) for b in bearings]
        origins = np.array([p.translation()[:2] for p in poses])
        angles = []
        for p, b in zip(poses, bearings, strict=True):
            d = p.rotation().matrix() @ np.array([np.cos(b.aoa), np.sin(b.aoa), 0.0])
            angles.append(np.arctan2(d[1], d[0]))
        heights = np.array([p.translation()[2] for p in poses])
        sigmas = np.array([b.sigma for b in bearings])
        return Rays(origins, np.array(angles), sigmas), heights

    def _try_start(
        self, ap: _AccessPoint, values: gtsam.Values, new_kf: Keyframe, new_pose: gtsam.Pose3
    ) -> bool:
        """Give a pending AP a start (triangulated, or the paper's RSSI peak) and a key."""
        cfg = self.config
        n = len(ap.pending)
        if n < cfg.ap_min_bearings or (n - ap.last_attempt < 4 and n < cfg.ap_fallback_bearings):
            return False
        ap.last_attempt = n
        rays, heights = self._rays(ap.pending, new_kf, new_pose)
        found = triangulate(
            rays, cfg.ap_min_bearings, cfg.ap_min_spread, cfg.ap_inlier_angle, _MAX_INIT_STD
        )
        if found is not None:
            height = float(np.median(heights[found.inliers])) + cfg.ap_height
            position = np.append(found.position, height)
            cov = np.diag([_FREE_HORIZONTAL_SIGMA**2] * 2 + [cfg.ap_height_sigma**2])
            self.counters.count("access_points_triangulated")
        elif n >= cfg.ap_fallback_bearings:
            rssi = np.array([b.rssi for b in ap.pending])
            start = strongest_rssi_start(rays.origins, rays.angles, rssi)
            if start is None:
                k = n - 1  # no RSSI: the latest ray origin stands in for the peak
                start = rays.origins[k] + 0.1 * np.array(
                    [np.cos(rays.angles[k]), np.sin(rays.angles[k])]
                )
                height = float(heights[k]) + cfg.ap_height
            else:
                height = float(heights[int(np.nanargmax(rssi))]) + cfg.ap_height
            position = np.append(start, height)
            cov = np.diag([cfg.ap_prior_sigma**2] * 2 + [cfg.ap_height_sigma**2])
            self.counters.count("access_points_started_at_rssi_peak")
        else:
            return False
        self._give_key(ap, position, cov, values)
        ap.bearings.extend(ap.pending)
        ap.pending = []
        return True

    def _give_key(
        self, ap: _AccessPoint, position: np.ndarray, cov: np.ndarray, values: gtsam.Values
    ) -> None:
        ap.key = ap_key(self._next_ap_index)
        self._next_ap_index += 1
        ap.prior = (position, cov)
        values.insert(ap.key, position)
        self._initial.insert(ap.key, position)
        self.log(
            f"wifi_graph_node: AP {ap.txmac.hex(':')} starts at "
            f"({position[0]:.2f}, {position[1]:.2f}, {position[2]:.2f})"
        )

    def _watch_residual(self, ap: _AccessPoint, b: _Bearing, world_radio: gtsam.Pose3) -> None:
        """Keep the misfit of a bearing, to notice an AP that started in the wrong place."""
        residual = abs(factors.azimuth_residual(world_radio, b.aoa, self._ap_estimate(ap.key)))
        ap.residuals.append(residual)
        ap.since_check += 1

    def _weigh_elevation_at_estimate(
        self, ap: _AccessPoint, b: _Bearing, world_radio: gtsam.Pose3
    ) -> None:
        """Give an elevation the std of the elevation the estimate predicts, not of the measured
        one (``BearingQuality.elevation_sigma`` goes as ``1 / elevation_tangent``): weighed at the
        measured value, elevations that noise pushed up would count more than those it pushed
        down, and shrink the map."""
        if not np.isfinite(b.elevation):
            return
        local = world_radio.transformTo(self._ap_estimate(ap.key))
        predicted = float(np.arctan2(local[2], np.hypot(local[0], local[1])))
        b.elevation_sigma *= elevation_tangent(b.elevation) / elevation_tangent(predicted)

    def _insert_loaded_aps(self, values: gtsam.Values) -> list[_AccessPoint]:
        started = []
        for ap in self._aps.values():
            if ap.key is None and ap.prior is not None:
                position, cov = ap.prior
                self._give_key(ap, position, cov * self.config.ap_map_prior_scale, values)
                started.append(ap)
        return started

    # ------------------------------------------------------------------------------ solving

    def _all_factors(self) -> gtsam.NonlinearFactorGraph:
        graph = gtsam.NonlinearFactorGraph()
        for f in self._odometry_factors:
            graph.add(f)
        for ap in self._aps.values():
            if ap.key is not None:
                for f in self._ap_factors(ap):
                    graph.add(f)
        return graph

    def _update(
        self,
        new_factors: list[gtsam.NonlinearFactor],
        values: gtsam.Values,
        new_aps: list[_AccessPoint],
        stamp_ns: int,
    ) -> None:
        graph = gtsam.NonlinearFactorGraph()
        for f in new_factors:
            graph.add(f)
        live_aps = [ap.key for ap in self._aps.values() if ap.key is not None]
        self._keep_leaving_keyframes(stamp_ns)
        self._estimate_cache = None
        self._lookups = {}
        try:
            self._smoother.update(graph, values, stamp_s=stamp_ns / 1e9, aps=live_aps)
            if new_aps:
                self._smoother.iterate()
        except RuntimeError as exc:
            self.counters.count("indeterminant_updates")
            self.log(f"wifi_graph_node: iSAM2 could not solve this step ({exc}); holding back")
            self._hold_back(new_aps)
            self._rebuild(stamp_ns)

    def _keep_leaving_keyframes(self, stamp_ns: int) -> None:
        """Fixed lag: remember the last estimate of the keyframes this step marginalises."""
        if self._smoother.keeps_history:
            return
        horizon = stamp_ns - round(self.config.fixed_lag * 1e9)
        frames = self._keyframes.frames
        while (
            self._window_start < len(frames) - 1 and frames[self._window_start].stamp_ns < horizon
        ):
            index = frames[self._window_start].index
            self._history_poses[index] = self._pose_estimate(index)
            if not self._keeps_all_factors:
                self._initial.erase(pose_key(index))
            self._window_start += 1

    def _forget_bearings_out_of_window(self, first_in_window: int) -> None:
        """Without batch_history: an AP keeps the bearings on keyframes still in the window and
        the recent ones its re-initialisation triangulates from, nothing older."""
        recent = 4 * self.config.ap_reinit_window
        for ap in self._aps.values():
            old = len(ap.bearings) - recent
            while old > 0 and ap.bearings[0].keyframe < first_in_window:
                ap.bearings.pop(0)
                ap.forgotten_bearings += 1
                old -= 1

    def _hold_back(self, new_aps: list[_AccessPoint]) -> None:
        """Return the APs that just started to pending until more bearings constrain them."""
        for ap in new_aps:
            self._initial.erase(ap.key)
            ap.key, ap.prior = None, None
            ap.pending = ap.bearings + ap.pending
            ap.bearings = []
            ap.last_attempt = len(ap.pending)
            self.counters.count("access_points_held_back")

    def _rebuild(self, stamp_ns: int) -> None:
        """A fresh iSAM2 over everything kept (after a failed step or a re-initialisation)."""
        if not self._smoother.keeps_history:
            self._restart_window(stamp_ns)
            return
        values = gtsam.Values()
        estimate = self._estimate_cache if self._estimate_cache is not None else self._snapshot
        for key in self._initial.keys():  # noqa: SIM118 (gtsam.Values)
            if estimate is not None and estimate.exists(key):
                if gtsam.Symbol(key).chr() == ord(POSE_CHAR):
                    values.insert(key, estimate.atPose3(key))
                else:
                    values.insert(key, estimate.atPoint3(key))
            elif gtsam.Symbol(key).chr() == ord(POSE_CHAR):
                values.insert(key, self._initial.atPose3(key))
            else:
                values.insert(key, self._initial.atPoint3(key))
        self._smoother.reset()
        self._estimate_cache = None
        self._lookups = {}
        self.counters.count("rebuilds")
        self._smoother.update(self._all_factors(), values, stamp_s=stamp_ns / 1e9, aps=[])
        for _ in range(_REBUILD_ITERATIONS):
            self._smoother.iterate()

    def _restart_window(self, stamp_ns: int) -> None:
        """Fixed lag: start again from the latest keyframe and the APs, with their marginals."""
        last = self._keyframes.last
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        key = pose_key(last.index)
        pose = self._pose_estimate(last.index)
        graph.add(factors.pose_prior(key, pose, np.full(6, 0.05)))
        values.insert(key, pose)
        aps = []
        for ap in self._aps.values():
            if ap.key is not None and self._smoother.has(ap.key):
                position = np.asarray(self._smoother.point(ap.key))
                graph.add(factors.ap_prior(ap.key, position, np.diag([0.25, 0.25, 1.0])))
                values.insert(ap.key, position)
                aps.append(ap.key)
            elif ap.key is not None:
                ap.key = None
        self._smoother.reset()
        self._lookups = {}
        self.counters.count("window_restarts")
        self._smoother.update(graph, values, stamp_s=stamp_ns / 1e9, aps=aps)

    def _after_update(self, index: int) -> None:
        if not self._keeps_all_factors:
            self._forget_bearings_out_of_window(self._keyframes.frames[self._window_start].index)
        if index % _SNAPSHOT_EVERY == 0 and self._smoother.keeps_history:
            self._snapshot = self._smoother.estimate()
        key = pose_key(index)
        last = self._keyframes.last
        estimate = self._smoother.pose(key)
        self._map_T_odom = estimate.compose(last.odom.inverse())
        self._reinitialise_misfits(index)

    def _reinitialise_misfits(self, index: int) -> None:
        """Re-triangulate an AP whose recent bearings keep missing it (a wrong start)."""
        cfg = self.config
        for ap in self._aps.values():
            if ap.key is None or ap.since_check < cfg.ap_reinit_window:
                continue
            ap.since_check = 0
            recent = list(ap.residuals)[-cfg.ap_reinit_window :]
            if np.median(recent) < cfg.ap_reinit_residual or ap.reinits >= _MAX_REINITS:
                continue
            kf = self._keyframes.last
            pose = self._smoother.pose(pose_key(index))
            window = ap.bearings[-4 * cfg.ap_reinit_window :]
            rays, _ = self._rays(window, kf, pose)
            found = triangulate(
                rays, cfg.ap_min_bearings, cfg.ap_min_spread, cfg.ap_inlier_angle, _MAX_INIT_STD
            )
            if found is None:
                continue
            current = np.asarray(self._smoother.point(ap.key))
            position = np.append(found.position, current[2])
            if np.linalg.norm(position[:2] - current[:2]) < _MIN_REINIT_MOVE:
                self.counters.count("reinit_found_the_same_place")
                continue
            self.log(
                f"wifi_graph_node: AP {ap.txmac.hex(':')} misses its bearings by "
                f"{np.degrees(np.median(recent)):.0f} deg; re-initialised "
                f"{np.linalg.norm(position[:2] - current[:2]):.1f} m away"
            )
            ap.reinits += 1
            ap.residuals.clear()
            self._estimate_cache = self._smoother.estimate()
            self._initial.erase(ap.key)
            prior_cov = ap.prior[1]
            ap.key = ap_key(self._next_ap_index)
            self._next_ap_index += 1
            ap.prior = (position, prior_cov)
            self._initial.insert(ap.key, position)
            self.counters.count("access_points_reinitialised")
            if self._smoother.keeps_history:
                self._rebuild(self._keyframes.last.stamp_ns)
            else:
                self._restart_ap_in_window(ap, index)

    def _restart_ap_in_window(self, ap: _AccessPoint, index: int) -> None:
        """Fixed lag: the AP continues under its new key from its bearings still in the window.

        Its old key keeps its old factors until they leave the window with their keyframes.
        """
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        values.insert(ap.key, ap.prior[0])
        graph.add(factors.ap_prior(ap.key, *ap.prior))
        for b in ap.bearings:
            if self._smoother.has(pose_key(b.keyframe)):
                graph.add(self._bearing_factor(ap, b))
        live_aps = [a.key for a in self._aps.values() if a.key is not None]
        self._lookups = {}
        self._estimate_cache = None
        try:
            self._smoother.update(graph, values, self._keyframes.last.stamp_ns / 1e9, live_aps)
        except RuntimeError as exc:
            self.counters.count("indeterminant_updates")
            self.log(f"wifi_graph_node: could not restart AP {ap.txmac.hex(':')} ({exc})")
            self._restart_window(self._keyframes.last.stamp_ns)

    def _estimate(self) -> gtsam.Values:
        if self._estimate_cache is None:
            self._estimate_cache = self._smoother.estimate()

        return self._estimate_cache

    def _load_map(self, path: Path) -> None:
        for ap in load_ap_map(path):
            state = self._aps[ap.txmac] = _AccessPoint(ap.txmac)
            cov = np.asarray(ap.covariance, dtype=np.float64)
            cov = 0.5 * (cov + cov.T) + np.eye(3) * 0.01
            state.prior = (np.asarray(ap.position, dtype=np.float64), cov)
            state.loaded_bearings = ap.n_bearings
            state.loaded = True
        self.log(f"wifi_graph_node: loaded {len(self._aps)} APs from {path}")
