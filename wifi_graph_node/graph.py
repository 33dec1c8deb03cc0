"""The Wi-Fi graph: odometry keyframes and the measurements on them in iSAM2 (WAIS, 4.2-4.3).

A short coordinator. Odometry makes keyframes (``odometry``); at each keyframe every registered
measurement type (``measurement``; bearings to APs first, ``bearings``) adds the factors of the
measurements whose time has come and the landmarks they start (``landmarks``); the smoother
takes the step under its own window policy (``smoother``); the estimates of the step are looked
up once (``estimate_cache``) and what the batch optimum needs is kept (``factor_log``).
Determinism: the answer depends only on the message stamps (see ``bearing_queue``).
"""

import logging
import time
from array import array
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gtsam
import numpy as np

from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import (
    AccessPointEstimate,
    BearingMeasurement,
    OdometrySample,
    TransformSample,
)
from wais_ros.core.uwb import UwbRangeMeasurement
from wais_ros.core.walls import MappedWall
from wifi_graph_node.ap_bearings import ApSideBearings
from wifi_graph_node.ap_map import save_ap_map
from wifi_graph_node.bearings import Bearings
from wifi_graph_node.config import GraphConfig, validate
from wifi_graph_node.estimate_cache import EstimateCache
from wifi_graph_node.factor_log import FactorLog
from wifi_graph_node.keyframes import Keyframe, Keyframes, pose_key
from wifi_graph_node.landmarks import Landmark, LandmarkRegistry
from wifi_graph_node.measurement import GraphParts, KeyframeStep, Measurement, MeasurementType
from wifi_graph_node.odometry import OdometryInput
from wifi_graph_node.poses import pose3_from_xyzrpy, quaternion_xyzw, sample_of
from wifi_graph_node.ranges import Ranges
from wifi_graph_node.smoother import (
    FixedLagSmoother,
    SmootherProtocol,
    WholeGraphSmoother,
    isam2_params,
)
from wifi_graph_node.walls import Walls

logger = logging.getLogger(__name__)


class WifiGraph:
    """Odometry + bearings -> corrected poses in ``map`` and an AP map (one object per run).

    With ``use_uwb``, UWB ranges too (``ranges``); ``extra_measurements``: more measurement
    types fused beside them (``measurement``)."""

    def __init__(
        self, config: GraphConfig, extra_measurements: Sequence[MeasurementType] = ()
    ) -> None:
        validate(config)
        try:
            radio = pose3_from_xyzrpy(config.radio_pose)
        except ValueError as exc:
            raise ConfigError(f"parameter 'radio_pose': {exc}") from None
        self.config = config
        self.counters = Counters("wifi_graph_node")
        #: seconds each keyframe's step took (8 bytes a keyframe: a shift makes tens of thousands)
        self.update_times_s = array("d")
        ranges: list[MeasurementType] = [Ranges] if config.use_uwb else []
        ap_side: list[MeasurementType] = [ApSideBearings] if config.ap_side_arrays else []
        walls: list[MeasurementType] = [Walls] if config.use_uwb_walls else []
        types: list[MeasurementType] = [Bearings, *ranges, *ap_side, *walls, *extra_measurements]
        kinds = [kind for t in types for kind in t.landmark_kinds(config)]
        params = isam2_params(
            config.optimizer,
            config.relinearize_threshold,
            {kind.char: np.full(kind.dimension, kind.relinearize_threshold) for kind in kinds},
            config.relinearize_skip,
        )
        self._smoother: SmootherProtocol = (
            FixedLagSmoother(params, config.fixed_lag)
            if config.fixed_lag > 0
            else WholeGraphSmoother(params)
        )
        # everything the graph holds, for rebuilding iSAM2 and for the batch optimum (a fixed
        # lag needs neither: without batch_history it forgets what leaves its window)
        self._factor_log = FactorLog(self._smoother.needs_all_factors or config.batch_history)
        self._keyframes = Keyframes()
        self._odometry = OdometryInput(config, self.counters)
        self._estimates = EstimateCache(self._smoother, self._factor_log)
        self._landmarks = LandmarkRegistry(self._factor_log)
        for kind in kinds:
            self._landmarks.add_kind(kind)
        self._parts = GraphParts(
            config,
            self.counters,
            self._keyframes,
            self._odometry.history,
            radio,
            self._smoother,
            self._estimates,
            self._landmarks,
            self._factor_log,
        )
        self._bearings = Bearings(self._parts)
        self._ranges = Ranges(self._parts) if config.use_uwb else None
        self._measurements: list[Measurement] = [self._bearings]
        self._measurements += [self._ranges] if self._ranges is not None else []
        self._ap_side = ApSideBearings(self._parts) if config.ap_side_arrays else None
        self._measurements += [self._ap_side] if self._ap_side is not None else []
        self._walls = Walls(self._parts) if config.use_uwb_walls else None
        self._measurements += [self._walls] if self._walls is not None else []
        self._measurements += [t(self._parts) for t in extra_measurements]
        self._parts.measurements = self._measurements
        self._delay_ns = round(config.bearing_delay * 1e9)
        self._map_T_odom = gtsam.Pose3()
        if config.ap_map_file and Path(config.ap_map_file).exists():
            self._bearings.load_map(Path(config.ap_map_file))

    # ------------------------------------------------------------------------------ inputs

    def add_odometry(self, o: OdometrySample) -> OdometrySample | None:
        """The real-time estimate of this odometry message in ``map`` (None when dropped)."""
        pose = self._odometry.accept(o)
        if pose is None:
            return None
        if self._odometry.is_keyframe(self._keyframes.last, o.stamp_ns, pose):
            start = time.perf_counter()
            self._add_keyframe(o, pose)
            self.update_times_s.append(time.perf_counter() - start)
        return sample_of(
            self._map_T_odom.compose(pose), o, self.config.map_frame, self.config.base_frame
        )

    def add_bearing(self, b: BearingMeasurement) -> None:
        """Buffer a bearing until odometry has passed its stamp plus ``bearing_delay``; one
        whose frame is an AP-side array (``ap_side_arrays``) is the robot seen from an AP."""
        if self._ap_side is not None and b.frame_id in self._ap_side.arrays:
            self._ap_side.add(b)
        else:
            self._bearings.add(b)

    def add_range(self, r: UwbRangeMeasurement) -> None:
        """Buffer a UWB range until odometry has passed its stamp (counted drop with use_uwb
        off)."""
        if self._ranges is None:
            self.counters.drop("range_with_use_uwb_off")
            return
        self._ranges.add(r)
        if self._walls is not None:  # its reflections (use_uwb_walls)
            self._walls.add(r)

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
        """The current smoothed keyframes in ``map``, the newest ``path_max_poses`` (0: all):
        the solver's estimate, or (a fixed lag's older ones) as they left the window."""
        estimate = self._estimates.all()
        left_positions, left_quaternions = self._estimates.left_path()
        stamps = self._keyframes.stamps
        newest = self.config.path_max_poses
        first = max(0, len(stamps) - newest) if newest else 0
        poses = []
        for index in range(first, len(stamps)):
            key = pose_key(index)
            if estimate.exists(key):
                pose = estimate.atPose3(key)
                position = np.asarray(pose.translation(), dtype=np.float64)
                orientation = quaternion_xyzw(pose)
            elif index < len(left_quaternions):
                position = left_positions[index].copy()
                orientation = left_quaternions[index].copy()
            else:
                continue
            poses.append(
                OdometrySample(
                    stamp_ns=int(stamps[index]),
                    position=position,
                    orientation=orientation,
                    frame_id=self.config.map_frame,
                    child_frame_id=self.config.base_frame,
                )
            )
        return poses

    def access_points(self) -> list[AccessPointEstimate]:
        """The current AP map: position, 3x3 covariance and bearings fused, per AP."""
        return self._bearings.access_points()

    def uwb_anchors(self) -> dict[str, np.ndarray]:
        """Anchor ID -> position estimate of every UWB anchor in the graph (empty without)."""
        return self._ranges.anchors() if self._ranges is not None else {}

    def uwb_walls(self) -> list[MappedWall]:
        """The walls mapped from the UWB reflections (empty without use_uwb_walls)."""
        return self._walls.walls() if self._walls is not None else []

    def ap_side_arrays(self) -> dict[str, np.ndarray]:
        """Frame -> position of every AP-side array in the graph (empty without)."""
        return self._ap_side.positions() if self._ap_side is not None else {}

    def range_biases(self) -> dict[str, float]:
        """The range bias estimates, per chain ("" = common to every link)."""
        return self._ranges.calibration.biases() if self._ranges is not None else {}

    def range_scale(self) -> float:
        """The range scale error estimate (0 when not estimated)."""
        return self._ranges.calibration.scale() if self._ranges is not None else 0.0

    def save_map(self, path: str | Path) -> None:
        """Write the current AP map (YAML) for a later run to start from."""
        aps = self.access_points()
        save_ap_map(Path(path), aps, self.config.map_frame)
        logger.info("saved %d APs to %s", len(aps), path)

    # ------------------------------------------------------------------------------ batch

    def held(self) -> dict[str, int]:
        """How much history the graph holds (what grows with the run)."""
        return {
            "keyframes": len(self._keyframes),
            "odometry_factors": self._factor_log.n_odometry_factors,
            "initial_values": self._factor_log.initial.size(),
            "bearings": self._bearings.n_held(),
        }

    def graph_and_initial(self) -> tuple[Any, Any]:
        """Every factor of the run and the initial value of every variable (batch optimum).

        ValueError when the graph forgot them (a fixed lag without ``batch_history``)."""
        return self._factor_log.graph_and_initial(
            f for m in self._measurements for f in m.factors()
        )

    def current_estimate(self) -> Any:
        """The latest estimate of every variable of the run (the batch optimum starts here).

        The solver's for the variables it holds; for keyframes a fixed lag marginalised, their
        estimate as they left the window (not their dead-reckoned initial value, from which
        Levenberg-Marquardt would stop in a worse minimum).
        """
        estimate = gtsam.Values(self._estimates.all())
        for index in range(self._estimates.n_left):
            if not estimate.exists(pose_key(index)):
                estimate.insert(pose_key(index), self._estimates.left_pose(index))
        return estimate

    def scalar_chars(self) -> list[str]:
        """Key characters of the graph's scalar variables (range biases), not points."""
        return [k.char for k in self._landmarks.kinds() if k.dimension == 1]

    def keyframe_stamps(self) -> dict[int, int]:
        """Graph key -> stamp of every keyframe."""
        return {pose_key(i): int(stamp) for i, stamp in enumerate(self._keyframes.stamps)}

    def ap_keys(self) -> dict[bytes, int]:
        """txmac -> graph key of every AP in the graph."""
        return self._bearings.keys()

    # ------------------------------------------------------------------------------ a step

    def _add_keyframe(self, o: OdometrySample, pose: Any) -> None:
        last = self._keyframes.last
        kf = Keyframe(len(self._keyframes), o.stamp_ns, pose, np.array(o.covariance, dtype=float))
        # the first keyframe starts where the correction puts it; the next ones compose their
        # odometry step onto the estimate of the keyframe before
        if last is None:
            anchor = self._map_T_odom.compose(pose)
        else:
            try:
                anchor = self._estimates.pose(last.index)
            except RuntimeError:  # a solver that could not recover (estimate_failures)
                anchor = self._map_T_odom.compose(last.odom)
        new_factors, initial = self._odometry.keyframe_factors(last, kf, o, anchor)
        values = gtsam.Values()
        key = pose_key(kf.index)
        values.insert(key, initial)
        self._keyframes.append(kf)
        self.counters.count("keyframes")
        cut_ns = o.stamp_ns - self._delay_ns
        self._factor_log.add_keyframe(key, initial, new_factors)
        step = KeyframeStep(kf, initial, values, cut_ns, first=last is None)
        started: list[Landmark] = []
        for m in self._measurements:
            measured, landmarks = m.factors_for_keyframe(step)
            new_factors += measured
            started += landmarks
        self._update(new_factors, values, started, o.stamp_ns)
        self._after_update(step)
        oldest = min(m.oldest_needed_ns(cut_ns) for m in self._measurements)
        before = self._keyframes.before(oldest)
        if before is not None:  # keep only the odometry a measurement to come may need
            self._odometry.history.forget_before(before.stamp_ns)

    def _update(
        self, new_factors: list[Any], values: Any, started: list[Landmark], stamp_ns: int
    ) -> None:
        graph = gtsam.NonlinearFactorGraph()
        for f in new_factors:
            graph.add(f)
        live = self._landmarks.live_keys()
        for kf in self._smoother.leaving(self._keyframes, stamp_ns):
            self._estimates.remember_leaving(kf.index)
            self._factor_log.forget_keyframe(kf.index)
        self._estimates.invalidate()
        try:
            self._smoother.update(graph, values, stamp_ns / 1e9, live)
            if started:
                self._smoother.iterate()
        except RuntimeError as exc:
            self.counters.count("indeterminant_updates")
            logger.warning("iSAM2 could not solve this step (%s); holding back", exc)
            for m in self._measurements:
                m.hold_back(started)
            self._recover(stamp_ns)

    def _after_update(self, step: KeyframeStep) -> None:
        if not self._factor_log.keep_all:
            first = self._smoother.first_in_window(self._keyframes)
            for m in self._measurements:
                m.forget_before(first)
        try:
            if self._smoother.after_step(step.keyframe.index):
                self._estimates.invalidate()
            self._read_step(step)
        except RuntimeError as exc:
            # QR solves an indeterminate step without a word; reading its estimate raises
            self.counters.count("indeterminant_estimates")
            logger.warning("iSAM2 could not give this step's estimate (%s); recovering", exc)
            if self._recover(step.keyframe.stamp_ns):
                try:
                    self._read_step(step)
                except RuntimeError as again:
                    self._estimate_failed(again)

    def _recover(self, stamp_ns: int) -> bool:
        """Recover the solver after a failed step or read; False (counted) when it cannot."""
        try:
            self._smoother.recover(self._parts, stamp_ns)
        except RuntimeError as exc:
            self._estimate_failed(exc)
            return False
        return True

    def _estimate_failed(self, cause: RuntimeError) -> None:
        """Even a recovered solver gives no estimate: the previous correction stays (counted,
        warned once: the next steps try again)."""
        if self.counters["estimate_failures"] == 0:
            logger.warning(
                "the solver gives no estimate even after recovering (%s); keeping the previous "
                "map -> odom correction (counted as estimate_failures)",
                cause,
            )
        self.counters.count("estimate_failures")
        self._estimates.invalidate()

    def _read_step(self, step: KeyframeStep) -> None:
        """The step's estimates: the correction, then what each measurement and the
        odometry scale take from them."""
        estimate = self._smoother.pose(pose_key(step.keyframe.index))
        self._map_T_odom = estimate.compose(step.keyframe.odom.inverse())
        for m in self._measurements:
            m.after_update(step)
        if self._odometry.scale is not None:
            self._odometry.scale.update(self._keyframes, self._estimates.pose)
