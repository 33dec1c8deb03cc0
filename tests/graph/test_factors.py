"""The bearing factor: the paper's azimuth model (Eq. 1, no elevation) with the radio offset."""

import gtsam
import numpy as np

from wais_ros.geometry import azimuth_in_frame
from wifi_graph_node import factors
from wifi_graph_node.poses import pose3_from_xyzrpy

X0, L0 = gtsam.symbol("x", 0), gtsam.symbol("l", 0)


def _values(pose: gtsam.Pose3, ap: np.ndarray) -> gtsam.Values:
    v = gtsam.Values()
    v.insert(X0, pose)
    v.insert(L0, ap)
    return v


def test_error_is_tangent_of_azimuth_error_whatever_the_height():
    pose = gtsam.Pose3(gtsam.Rot3.Yaw(0.7), np.array([1.0, -2.0, 0.0]))
    radio = pose3_from_xyzrpy([0.2, 0.1, 0.4, 0.0, 0.0, -0.5])
    noise = factors.bearing_noise(0.1, huber_k=1e9)
    for height in (0.5, 2.5, 6.0):
        ap = np.array([7.0, 3.0, height])
        true = azimuth_in_frame(pose.compose(radio).matrix(), ap)
        for error in (0.0, 0.2, -0.6, 1.2):
            f = factors.bearing_factor(X0, L0, radio, true + error, noise)
            u = f.unwhitenedError(_values(pose, ap))[0]
            assert abs(abs(u) - abs(np.tan(error))) < 1e-9
            assert np.sign(u) == np.sign(error) or error == 0.0


def test_height_gets_no_weight_and_residual_wraps():
    pose = gtsam.Pose3()
    radio = gtsam.Pose3()
    ap = np.array([4.0, 4.0, 2.0])
    f = factors.bearing_factor(X0, L0, radio, np.pi / 4, factors.bearing_noise(0.05, 1.345))
    jacobian = f.linearize(_values(pose, ap)).jacobian()[0]
    assert np.allclose(jacobian[:, -1], 0.0)  # d/d(AP z)
    assert abs(factors.azimuth_residual(pose, np.pi - 0.01, np.array([-1.0, -0.01, 0]))) < 0.03


def test_huber_down_weights_an_outlier():
    pose, radio = gtsam.Pose3(), gtsam.Pose3()
    ap = np.array([10.0, 0.0, 0.0])
    noise = factors.bearing_noise(0.05, 1.345)
    inlier = factors.bearing_factor(X0, L0, radio, 0.05, noise)
    outlier = factors.bearing_factor(X0, L0, radio, 1.0, noise)
    v = _values(pose, ap)
    quadratic = 0.5 * (np.tan(1.0) / 0.05) ** 2
    assert outlier.error(v) < 0.2 * quadratic
    assert abs(inlier.error(v) - 0.5 * (np.tan(0.05) / 0.05) ** 2) < 1e-6


def test_covariance_growth_is_rotated_into_the_body_frame():
    start = gtsam.Pose3(gtsam.Rot3.Yaw(np.pi / 2), np.zeros(3))
    before = np.diag([0.1, 0.1, 0.1, 0.01, 0.01, 0.01])
    after = before + np.diag([0.04, 0.01, 0.0, 0.0, 0.0, 0.0])  # grew along map x
    growth = factors.covariance_growth(start, before, after)
    assert np.isclose(growth[0, 0], 0.01) and np.isclose(growth[1, 1], 0.04)


def test_tilt_prior_only_constrains_roll_and_pitch():
    odom = gtsam.Pose3(gtsam.Rot3.Yaw(0.3), np.array([1.0, 2.0, 0.0]))
    prior = factors.tilt_prior(X0, odom, 0.01)
    v = gtsam.Values()
    v.insert(X0, gtsam.Pose3(gtsam.Rot3.Yaw(1.3), np.array([5.0, -2.0, 0.0])))
    assert prior.error(v) < 1e-12
    v.update(X0, gtsam.Pose3(gtsam.Rot3.Ypr(0.3, 0.02, 0.0), np.array([1.0, 2.0, 0.0])))
    assert prior.error(v) > 1.0
