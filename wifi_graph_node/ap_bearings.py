"""Bearings measured at an AP of the robot's own transmissions (WAIS's ``useAPAngles``).

An AP with an antenna array hears the robot's radio and measures the bearing of the robot in
the array's frame. Such a bearing arrives as any ``Bearing`` on the bearing topic (its ``txmac``
the robot's, with its ``BearingQuality`` companion as usual); its ``header.frame_id`` names the
array, one of ``ap_side_arrays``: ``FRAME=QUALITY,x,y,z,yaw`` (the array in ``map``, level, yaw
in radians) or ``FRAME=unknown,z,yaw``. Every other bearing is the robot's own
(``wifi_graph_node.bearings``). The quality is WAIS's ``apLocQual``:

- ``known``: the array's position is surveyed; each bearing is a factor on its keyframe alone;
- ``erroneous``: the given position is off by about ``ap_side_position_sigma``: the position is
  a variable (key ``k``) with that prior, refined by the bearings;
- ``unknown``: the position is a variable, started where its first bearings (reversed, from the
  robot's estimated positions) triangulate it, with no horizontal prior.

The array's yaw is given in every case (how the AP is mounted): an error in it is a constant
bearing offset, which the AP's phase calibration takes out. The factor is the horizontal
azimuth, in the array frame, of the robot's radio at the bearing's stamp (the keyframe composed
with the odometry delta and ``radio_pose``, as for the robot's own bearings), Huber-robust with
the bearing's sigma. It is a ``gtsam.CustomFactor`` with analytic Jacobians: GTSAM has no C++
factor for a camera fixed in the map observing a point fixed on a pose (a few AP-side bearings
per second cost little; the robot's own, many more, stay C++ projection factors).
"""

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np

from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import BearingMeasurement
from wifi_graph_node import factors
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.initialisation import Rays, triangulate
from wifi_graph_node.keyframes import pose_key
from wifi_graph_node.landmarks import Landmark, LandmarkKind
from wifi_graph_node.measurement import GraphParts, KeyframeStep

logger = logging.getLogger(__name__)

#: gtsam key character of the AP-side arrays' positions
ARRAY_CHAR = "k"
QUALITIES = ("known", "erroneous", "unknown")
#: horizontal std of an unknown array's prior (effectively none: it keeps the system determined)
_FREE_SIGMA = 1e3
#: a triangulated array must be pinned down to this horizontal std (metres) before it starts
_MAX_INIT_STD = 1.5


@dataclass(eq=False)
class ApArray(Landmark):
    """One AP-side array: where it is said to be, how well, and its bearings."""

    quality: str = "known"
    #: the given position in ``map`` (x, y unused when unknown)
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: the array frame's rotation in ``map`` (yaw only: the array is level)
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    bearings: list["ApBearing"] = field(default_factory=list)
    pending: list["ApBearing"] = field(default_factory=list)


@dataclass
class ApBearing:
    """An AP-side bearing attached to its keyframe."""

    stamp_ns: int
    keyframe: int
    #: the robot's radio at the bearing's stamp in the keyframe's body frame (metres)
    radio_in_keyframe: np.ndarray
    aoa: float
    sigma: float


def parse_arrays(entries: Sequence[str], kind: LandmarkKind) -> dict[str, ApArray]:
    """``ap_side_arrays`` entries -> array per frame name (ConfigError naming a bad one)."""
    arrays: dict[str, ApArray] = {}
    for entry in entries:
        frame, _, rest = entry.partition("=")
        quality, *numbers = [s.strip() for s in rest.split(",")]
        expected = 2 if quality == "unknown" else 4
        try:
            values = [float(v) for v in numbers]
        except ValueError:
            values = []
        if not frame.strip() or quality not in QUALITIES or len(values) != expected:
            raise ConfigError(
                f"parameter 'ap_side_arrays': {entry!r} is not 'FRAME=known|erroneous,x,y,z,yaw' "
                "or 'FRAME=unknown,z,yaw'"
            )
        if not np.all(np.isfinite(values)) or frame.strip() in arrays:
            raise ConfigError(f"parameter 'ap_side_arrays': {entry!r} is not finite or repeated")
        x, y, z, yaw = [0.0, 0.0, *values] if quality == "unknown" else values
        arrays[frame.strip()] = ApArray(
            kind,
            frame.strip().encode(),
            quality=quality,
            position=np.array([x, y, z]),
            rotation=gtsam.Rot3.Yaw(yaw).matrix(),
        )
    return arrays


def azimuth_error(
    pose: gtsam.Pose3,
    radio: np.ndarray,
    array_position: np.ndarray,
    array_rotation: np.ndarray,
    aoa: float,
    jacobians: list[np.ndarray] | None = None,
) -> float:
    """Predicted minus measured azimuth (wrapped) of the radio at ``radio`` on ``pose``, seen
    from the array; with ``jacobians``, fills in d/d(pose) (1x6) and d/d(array position)
    (1x3)."""
    h_pose = np.zeros((3, 6), order="F")
    point = pose.transformFrom(radio, h_pose)
    local = array_rotation.T @ (np.asarray(point) - array_position)
    rho2 = max(local[0] ** 2 + local[1] ** 2, 1e-12)
    diff = float(np.arctan2(local[1], local[0])) - aoa
    if jacobians is not None:
        d_point = (np.array([-local[1], local[0], 0.0]) / rho2) @ array_rotation.T
        jacobians.append((d_point @ h_pose).reshape(1, 6))
        jacobians.append(-d_point.reshape(1, 3))
    return float(np.pi - np.mod(np.pi - diff, 2.0 * np.pi))


def ap_side_factor(
    key: int, array: ApArray, b: ApBearing, noise: gtsam.noiseModel.Base
) -> gtsam.CustomFactor:
    """One AP-side bearing: on the keyframe, and on the array's position unless it is known."""
    keys = [key] if array.key is None else [key, array.key]
    fixed, rotation, radio, aoa = array.position, array.rotation, b.radio_in_keyframe, b.aoa

    def error(
        this: gtsam.CustomFactor, values: gtsam.Values, out: list[np.ndarray] | None
    ) -> np.ndarray:
        ks = this.keys()
        position = fixed if len(ks) == 1 else np.asarray(values.atPoint3(ks[1]))
        jac: list[np.ndarray] | None = [] if out is not None else None
        e = azimuth_error(values.atPose3(ks[0]), radio, position, rotation, aoa, jac)
        if out is not None and jac is not None:
            for i in range(len(ks)):
                out[i] = jac[i]
        return np.array([e])

    return gtsam.CustomFactor(noise, gtsam.KeyVector(keys), error)


class ApSideBearings:
    """AP-side bearings in the graph (a :class:`~wifi_graph_node.measurement.Measurement`)."""

    @staticmethod
    def landmark_kinds(config: GraphConfig) -> Sequence[LandmarkKind]:
        return [ApSideBearings._kind(config)]

    @staticmethod
    def _kind(config: GraphConfig) -> LandmarkKind:
        restart = np.diag([1.0, 1.0, config.ap_height_sigma**2])
        return LandmarkKind("AP-side array", ARRAY_CHAR, config.ap_relinearize_threshold, restart)

    def __init__(self, parts: GraphParts) -> None:
        self._parts = parts
        self.config = parts.config
        kind = next(k for k in parts.landmarks.kinds() if k.char == ARRAY_CHAR)
        self.arrays = parse_arrays(parts.config.ap_side_arrays, kind)
        for array in self.arrays.values():
            if array.quality != "known":
                parts.landmarks.add(array)
        self._buffer: dict[tuple[int, str], BearingMeasurement] = {}
        self._cut_ns: int | None = None
        self._huber = gtsam.noiseModel.mEstimator.Huber.Create(parts.config.huber_k)

    def add(self, b: BearingMeasurement) -> None:
        """Buffer an AP-side bearing until odometry has passed its stamp (drops counted)."""
        counters = self._parts.counters
        if not np.isfinite(b.aoa) or abs(b.aoa) > np.pi + 1e-6:
            counters.drop("bad_ap_side_aoa")
        elif not np.isfinite(b.confidence) or b.confidence < self.config.min_confidence:
            counters.drop("ap_side_low_confidence")
        elif self._cut_ns is not None and b.stamp_ns <= self._cut_ns:
            counters.drop("late_ap_side_bearing")
        elif (b.stamp_ns, b.frame_id) in self._buffer:
            counters.drop("duplicate_ap_side_bearing")
        else:
            self._buffer[b.stamp_ns, b.frame_id] = b
            counters.count("ap_side_bearings")

    def positions(self) -> dict[str, np.ndarray]:
        """Frame -> the array position the graph holds (given, or estimated)."""
        estimates = self._parts.estimates
        out = {}
        for frame, array in self.arrays.items():
            if array.quality == "known":
                out[frame] = array.position.copy()
            elif array.key is not None and estimates.all().exists(array.key):
                out[frame] = np.asarray(estimates.point(array.key), dtype=np.float64)
        return out

    # ------------------------------------------------------------------------------ the graph

    def factors_for_keyframe(self, step: KeyframeStep) -> tuple[list[Any], list[Landmark]]:
        self._cut_ns = step.cut_ns
        parts = self._parts
        new: list[Any] = []
        touched: list[ApArray] = []
        for key in sorted(k for k in self._buffer if k[0] <= step.cut_ns):
            b = self._buffer.pop(key)
            attached = self._attach(b)
            if attached is None:
                continue
            if not parts.smoother.holds(pose_key(attached.keyframe), step.values):
                # a fixed lag that restarted after a failed step holds only the latest keyframe
                parts.counters.drop("ap_side_bearing_keyframe_left_window")
                continue
            array = self.arrays[b.frame_id]
            if array.quality != "known" and array.key is None:
                array.pending.append(attached)
                if array not in touched:
                    touched.append(array)
                continue
            array.bearings.append(attached)
            new.append(self._factor(array, attached))
        started = [a for a in touched if self._try_start(a, step)]
        for array in started:
            array.bearings = [
                b for b in array.bearings if parts.smoother.holds(pose_key(b.keyframe), step.values)
            ]
            new.extend(self._array_factors(array))
        return new, list(started)

    def factors(self) -> list[Any]:
        return [
            f
            for a in self.arrays.values()
            if a.quality == "known" or a.key is not None
            for f in self._array_factors(a)
        ]

    def hold_back(self, started: Sequence[Landmark]) -> None:
        for array in started:
            if isinstance(array, ApArray):
                self._parts.landmarks.hold_back(array)
                array.pending = array.bearings + array.pending
                array.bearings = []

    def forget_before(self, first_in_window: int) -> None:
        for array in self.arrays.values():
            array.bearings = [b for b in array.bearings if b.keyframe >= first_in_window]

    def after_update(self, step: KeyframeStep) -> None:
        """Nothing: a given yaw and a prior (or a triangulated start) keep an array in place."""

    def oldest_needed_ns(self, cut_ns: int) -> int:
        return cut_ns  # every buffered bearing at or before the cut was taken

    # ------------------------------------------------------------------------------ arrays

    def _attach(self, b: BearingMeasurement) -> ApBearing | None:
        parts, cfg = self._parts, self.config
        kf = parts.keyframes.before(b.stamp_ns)
        odom_at = parts.odometry.pose_at(b.stamp_ns)
        if kf is None or odom_at is None:
            parts.counters.drop("ap_side_bearing_outside_odometry")
            return None
        radio = kf.odom.between(odom_at).compose(parts.radio).translation()
        given = b.sigma if np.isfinite(b.sigma) and b.sigma > 0 else cfg.bearing_sigma
        sigma = max(given, cfg.bearing_sigma_min)
        return ApBearing(b.stamp_ns, kf.index, np.asarray(radio), float(b.aoa), sigma)

    def _factor(self, array: ApArray, b: ApBearing) -> gtsam.CustomFactor:
        base = gtsam.noiseModel.Isotropic.Sigma(1, b.sigma)
        noise = gtsam.noiseModel.Robust.Create(self._huber, base)
        return ap_side_factor(pose_key(b.keyframe), array, b, noise)

    def _array_factors(self, array: ApArray) -> list[Any]:
        out = []
        if array.key is not None and array.prior is not None:
            out.append(factors.ap_prior(array.key, *array.prior))
        return out + [self._factor(array, b) for b in array.bearings]

    def _try_start(self, array: ApArray, step: KeyframeStep) -> bool:
        """Start an erroneous array at its given position, an unknown one where its bearings
        triangulate it (False while they do not yet)."""
        cfg = self.config
        position = array.position
        horizontal = cfg.ap_side_position_sigma
        if array.quality == "unknown":
            found = triangulate(
                self._rays(array, step),
                cfg.ap_min_bearings,
                cfg.ap_min_spread,
                cfg.ap_inlier_angle,
                _MAX_INIT_STD,
            )
            if found is None:
                return False
            position = np.append(found.position, array.position[2])
            horizontal = _FREE_SIGMA
            self._parts.counters.count("ap_side_arrays_triangulated")
        cov = np.diag([horizontal**2] * 2 + [cfg.ap_height_sigma**2])
        self._parts.landmarks.start(array, position, cov, step.values)
        array.bearings.extend(array.pending)
        array.pending = []
        return True

    def _rays(self, array: ApArray, step: KeyframeStep) -> Rays:
        """The pending bearings reversed: from the robot's radio towards the array, in ``map``."""
        origins, angles = [], []
        yaw = float(np.arctan2(array.rotation[1, 0], array.rotation[0, 0]))
        for b in array.pending:
            index = b.keyframe
            base = step.pose if index == step.keyframe.index else self._parts.estimates.pose(index)
            origins.append(np.asarray(base.transformFrom(b.radio_in_keyframe))[:2])
            angles.append(yaw + b.aoa + np.pi)
        sigmas = np.array([b.sigma for b in array.pending])
        return Rays(np.array(origins), np.array(angles), sigmas)
