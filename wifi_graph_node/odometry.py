"""Odometry into the graph: checked samples, tracking jumps, and the factors of each keyframe.

Each keyframe is tied to the one before by the odometry step between them, with the noise the
message covariance grew by over the step (when it is positive definite) or the parameters'; its
roll and pitch are held to the odometry's (gravity). A step faster than a robot moves is a
tracking jump: its factor is loosened so that the bearings decide where the robot went.
"""

import logging
from typing import Any

import numpy as np

from wais_ros.core.counters import Counters
from wais_ros.core.measurements import OdometrySample
from wifi_graph_node import factors
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.keyframes import Keyframe, KeyframeSelector, OdometryHistory, pose_key
from wifi_graph_node.odom_scale import OdometryScale
from wifi_graph_node.poses import is_positive_definite, pose3_of

#: an odometry step faster than this (m/s) is a tracking jump: its factor is loosened
_MAX_SPEED = 5.0
#: a variance at least this large says the odometry does not measure that axis (ROS planar
#: odometry: diff_drive_controller's 1e6 for z, roll and pitch)
_UNMEASURED = 1e3
#: how far (m, rad) odometry may leave its first sample's plane and still be planar
_PLANAR_TOLERANCE = 1e-6
#: metres; std of the prior that keeps a planar robot's keyframes on their plane
_PLANE_SIGMA = 0.01

logger = logging.getLogger(__name__)


class OdometryInput:
    """Accepts odometry samples, decides keyframes and makes their factors."""

    def __init__(self, config: GraphConfig, counters: Counters) -> None:
        self.config = config
        self.counters = counters
        self.history = OdometryHistory()
        self._selector = KeyframeSelector(
            config.keyframe_distance, config.keyframe_angle, config.keyframe_interval
        )
        self._last: OdometrySample | None = None
        self._last_pose: Any = None
        self._jump_since_keyframe = False
        self._jump_said = False
        #: the odometry has stayed on one level plane (or said it does not measure z, roll and
        #: pitch): the keyframes are held at the first one's height (see keyframe_factors)
        self.planar = True
        self._first_z = 0.0
        self._plane_z: float | None = None
        window = config.odom_scale_window
        self.scale = OdometryScale(window) if window > 0 else None
        #: the last message covariance checked and the answer: it is checked again as the
        #: start of the next keyframe's step
        self._checked: tuple[tuple[int, ...], bytes, bool] | None = None

    def _on_plane(self, o: OdometrySample, pose: Any) -> bool:
        variances = np.diag(np.asarray(o.covariance, dtype=np.float64).reshape(6, 6))
        if np.all(variances[2:5] >= _UNMEASURED):
            return True
        level = np.abs(np.asarray(o.orientation, dtype=np.float64)[:2]) <= _PLANAR_TOLERANCE
        return bool(abs(pose.z() - self._first_z) <= _PLANAR_TOLERANCE and np.all(level))

    def accept(self, o: OdometrySample) -> Any:
        """The pose (gtsam.Pose3) of a valid sample, remembered; None (a counted drop) else."""
        if not self._is_valid(o):
            return None
        pose = pose3_of(o)
        self.counters.count("odometry")
        if self._last_pose is None:
            self._first_z = pose.z()
        if self.planar and not self._on_plane(o, pose):
            self.planar = False
            logger.info("odometry leaves its plane: keyframe heights are no longer held")
        if self._last is not None:
            dt = (o.stamp_ns - self._last.stamp_ns) / 1e9
            step = np.linalg.norm(pose.translation() - self._last_pose.translation())
            if step > _MAX_SPEED * dt and step > self.config.keyframe_distance:
                self._jump_since_keyframe = True
                self.counters.count("odometry_jumps")
                if not self._jump_said:
                    self._jump_said = True
                    logger.warning(
                        f"odometry jumped {step:.1f} m in {dt:.2f} s (faster than {_MAX_SPEED:g} "
                        "m/s): a teleport, a relocalisation or a tracking reset? The step is "
                        "loosened and the bearings place the robot; until they do, the estimate "
                        "may be off by the jump (said once; counted as odometry_jumps)"
                    )
        self.history.append(o.stamp_ns, pose)
        self._last, self._last_pose = o, pose
        return pose

    def is_keyframe(self, last: Keyframe | None, stamp_ns: int, pose: Any) -> bool:
        return self._selector.is_new_keyframe(last, stamp_ns, pose)

    def keyframe_factors(
        self, last: Keyframe | None, kf: Keyframe, o: OdometrySample, anchor: Any
    ) -> tuple[list[Any], Any]:
        """The factors of a new keyframe and its initial estimate in ``map``.

        The first keyframe gets a prior at ``anchor`` (its pose in ``map``); each next one an
        odometry factor from ``last``, and ``anchor`` (the estimate of ``last``) composed with
        the step as its initial estimate."""
        cfg = self.config
        key = pose_key(kf.index)
        new_factors: list[Any] = []
        if last is None:
            initial = anchor
            new_factors.append(factors.pose_prior(key, initial, np.asarray(cfg.initial_pose_sigma)))
            self._plane_z = float(initial.z())
        else:
            step = last.odom.between(kf.odom)
            if self.scale is not None:
                step = self.scale.step(step)
            new_factors.append(
                factors.odometry_factor(
                    pose_key(last.index), key, step, self._step_covariance(last, step, o)
                )
            )
            initial = anchor.compose(step)
            new_factors.append(factors.tilt_prior(key, kf.odom, cfg.tilt_sigma))
            if self.planar and self._plane_z is not None:
                # a planar robot stays on its plane: a wrong AP height must not lift it
                new_factors.append(factors.plane_prior(key, self._plane_z, _PLANE_SIGMA))
        self._jump_since_keyframe = False
        return new_factors, initial

    def _is_valid(self, o: OdometrySample) -> bool:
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
        if self._last is not None:
            if o.stamp_ns == self._last.stamp_ns:
                self.counters.drop("duplicate_odometry_stamp")
                return False
            if o.stamp_ns < self._last.stamp_ns:
                self.counters.drop("backwards_odometry")
                return False
        return True

    def _positive_definite(self, cov: np.ndarray) -> bool:
        """:func:`is_positive_definite` of a message covariance, answered again without the
        Cholesky when it is the one checked last (tens of microseconds)."""
        values = np.asarray(cov, dtype=np.float64)
        shape, data = values.shape, values.tobytes()
        if self._checked is None or self._checked[:2] != (shape, data):
            self._checked = (shape, data, is_positive_definite(values))
        return self._checked[2]

    def _step_covariance(self, last: Keyframe, step: Any, o: OdometrySample) -> np.ndarray:
        cfg = self.config
        if self._jump_since_keyframe:
            self.counters.count("odometry_factors/jump")
            spread = max(float(np.linalg.norm(step.translation())), 1.0)
            return np.diag([spread**2] * 3 + [0.05**2, 0.05**2, 0.5**2])
        if (
            cfg.use_odom_covariance
            and self._positive_definite(last.covariance)
            and self._positive_definite(o.covariance)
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
