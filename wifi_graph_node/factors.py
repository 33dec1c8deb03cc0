"""The factors of the Wi-Fi graph (the WAIS paper, Section 4.2, Eq. 1-2).

Odometry: ``BetweenFactorPose3`` between consecutive keyframes. Bearing: the paper's Eq. 1,
``Local(TransformTo(x_j, p_i))``, written as the gnomonic projection of the AP onto the plane
tangent to the measured direction: a pinhole "camera" at the radio (at the bearing's own stamp:
keyframe composed with the odometry delta and ``radio_pose``) whose optical axis points along
the measured azimuth, level. Its horizontal image coordinate is ``-tan(azimuth error)`` whatever
the AP's elevation; its vertical one is ``-tan(elevation)``. The paper ignores the elevation
(no weight on the vertical coordinate); we weigh it when the bearing carries one, because it is
what observes the map's scale (with the AP height prior). This is GTSAM's C++
``GenericProjectionFactor`` with ``body_P_sensor``: no Python callback in the optimiser's inner
loop. An AP more than 90 degrees off the measured direction gives a constant error and no
gradient (an outlier the Huber model would down-weight anyway).
"""

import functools

import gtsam
import numpy as np

from wifi_graph_node.poses import ros_covariance_to_gtsam

#: radio frame (x forward, y left, z up) -> camera frame (z along x, x along -y, y along -z)
_RADIO_R_CAMERA = gtsam.Rot3(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))
_UNIT_CAMERA = gtsam.Cal3_S2(1.0, 1.0, 0.0, 0.0, 0.0)
#: weight of the vertical image coordinate of a bearing without elevation (as the paper)
_NO_WEIGHT = 0.0


def bearing_noise(
    sigma: float,
    huber_k: float,
    elevation: float = float("nan"),
    elevation_sigma: float = float("nan"),
) -> gtsam.noiseModel.Base:
    """Huber-robust noise of one azimuth of std ``sigma`` and, when finite, an elevation of std
    ``elevation_sigma`` (radians): ``tan`` stretches it by ``1 / cos^2(elevation)``."""
    vertical = _NO_WEIGHT
    if np.isfinite(elevation) and np.isfinite(elevation_sigma) and elevation_sigma > 0:
        vertical = (np.cos(elevation) ** 2 / elevation_sigma) ** 2
    return _robust(1.0 / sigma**2, float(vertical), huber_k)


@functools.lru_cache(maxsize=256)
def _robust(horizontal: float, vertical: float, huber_k: float) -> gtsam.noiseModel.Base:
    """One noise model per precision pair, shared by the factors that have it (immutable; a
    keyframe's bearings mostly share one sigma)."""
    base = gtsam.noiseModel.Diagonal.Precisions(np.array([horizontal, vertical]))
    return gtsam.noiseModel.Robust.Create(_huber(huber_k), base)


@functools.cache
def _huber(k: float) -> gtsam.noiseModel.mEstimator.Huber:
    """One Huber estimator per threshold, shared by every factor (it holds only ``k``)."""
    return gtsam.noiseModel.mEstimator.Huber.Create(k)


def measured_direction(body_P_radio: gtsam.Pose3, aoa: float) -> gtsam.Pose3:
    """The virtual camera looking along the measured azimuth, in the keyframe's body frame."""
    return body_P_radio.compose(
        gtsam.Pose3(gtsam.Rot3.Yaw(aoa).compose(_RADIO_R_CAMERA), np.zeros(3))
    )


def bearing_factor(
    pose_key: int,
    ap_key: int,
    body_P_radio: gtsam.Pose3,
    aoa: float,
    noise: gtsam.noiseModel.Base,
    elevation: float = float("nan"),
) -> gtsam.NonlinearFactor:
    """The azimuth ``aoa`` (and the elevation, if finite and weighed by ``noise``) of AP
    ``ap_key`` seen by the radio at ``body_P_radio`` of a keyframe."""
    vertical = -np.tan(elevation) if np.isfinite(elevation) else 0.0
    return gtsam.GenericProjectionFactorCal3_S2(
        np.array([0.0, vertical]),
        noise,
        pose_key,
        ap_key,
        _UNIT_CAMERA,
        False,
        False,
        measured_direction(body_P_radio, aoa),
    )


def azimuth_residual(world_P_radio: gtsam.Pose3, aoa: float, ap: np.ndarray) -> float:
    """Measured minus predicted azimuth of an AP, wrapped to (-pi, pi]."""
    local = world_P_radio.transformTo(np.asarray(ap, dtype=np.float64))
    diff = aoa - np.arctan2(local[1], local[0])
    return float(np.pi - np.mod(np.pi - diff, 2.0 * np.pi))


def odometry_sigmas(
    step: gtsam.Pose3, per_m: np.ndarray, floor: np.ndarray, yaw_per_rad: float
) -> np.ndarray:
    """ROS-order (x, y, z, rx, ry, rz) std of one keyframe step from the parameters."""
    distance = float(np.linalg.norm(step.translation()))
    turned = float(np.linalg.norm(gtsam.Rot3.Logmap(step.rotation())))
    sigmas = np.asarray(floor, dtype=np.float64) + np.asarray(per_m, dtype=np.float64) * distance
    sigmas[5] += yaw_per_rad * turned
    return sigmas


def covariance_growth(
    odom_from: gtsam.Pose3, cov_from: np.ndarray, cov_to: np.ndarray
) -> np.ndarray:
    """The covariance a step added, rotated into the body frame at its start (ROS order).

    Odometry messages carry the covariance of the pose in ``odom``, which grows with the
    distance travelled; its growth over a step is the step's own uncertainty.
    """
    R = odom_from.rotation().matrix()
    rotate = np.zeros((6, 6))
    rotate[:3, :3] = R.T
    rotate[3:, 3:] = R.T
    growth = np.asarray(cov_to, dtype=np.float64) - np.asarray(cov_from, dtype=np.float64)
    return rotate @ growth @ rotate.T


def odometry_factor(
    key_from: int, key_to: int, step: gtsam.Pose3, ros_covariance: np.ndarray
) -> gtsam.BetweenFactorPose3:
    """The odometry step between two keyframes with its ROS-order covariance."""
    noise = gtsam.noiseModel.Gaussian.Covariance(ros_covariance_to_gtsam(ros_covariance))
    return gtsam.BetweenFactorPose3(key_from, key_to, step, noise)


def pose_prior(key: int, pose: gtsam.Pose3, ros_sigmas: np.ndarray) -> gtsam.PriorFactorPose3:
    """A prior on a keyframe pose with ROS-order standard deviations."""
    sigmas = np.asarray(ros_sigmas, dtype=np.float64)[[3, 4, 5, 0, 1, 2]]
    return gtsam.PriorFactorPose3(key, pose, gtsam.noiseModel.Diagonal.Sigmas(sigmas))


def tilt_prior(key: int, odom_pose: gtsam.Pose3, sigma: float) -> gtsam.PriorFactorPose3:
    """Roll and pitch of a keyframe as its (gravity-aligned) odometry says; nothing else.

    Azimuths of APs above the robot couple strongly to the radio's tilt, which odometry steps
    alone let random-walk: VIO/LIO observe gravity, a wheeled robot stays level.
    """
    return gtsam.PriorFactorPose3(key, odom_pose, _tilt_noise(sigma))


@functools.cache
def _tilt_noise(sigma: float) -> gtsam.noiseModel.Base:
    """One noise model per std, shared by every keyframe's prior (immutable)."""
    return gtsam.noiseModel.Diagonal.Precisions(np.array([sigma**-2, sigma**-2, 0, 0, 0, 0]))


def plane_prior(key: int, height: float, sigma: float) -> gtsam.PoseTranslationPrior3D:
    """A keyframe's height in ``map`` held at the plane's (x and y free)."""
    return gtsam.PoseTranslationPrior3D(key, np.array([0.0, 0.0, height]), _plane_noise(sigma))


@functools.cache
def _plane_noise(sigma: float) -> gtsam.noiseModel.Base:
    """One noise model per std, shared by every keyframe's prior (immutable)."""
    return gtsam.noiseModel.Diagonal.Precisions(np.array([0.0, 0.0, sigma**-2]))


def ap_prior(key: int, position: np.ndarray, covariance: np.ndarray) -> gtsam.PriorFactorPoint3:
    """A prior on an AP position with a 3x3 covariance."""
    noise = gtsam.noiseModel.Gaussian.Covariance(np.asarray(covariance, dtype=np.float64))
    return gtsam.PriorFactorPoint3(key, np.asarray(position, dtype=np.float64), noise)
