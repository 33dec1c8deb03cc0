"""The bearing factor: the paper's azimuth model (Eq. 1) with the radio offset; our elevation."""

import gtsam
import numpy as np

from wais_ros.core.geometry import azimuth_in_frame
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


def test_a_measured_elevation_weighs_the_height_with_its_tangent():
    pose = gtsam.Pose3(gtsam.Rot3.Yaw(-0.4), np.array([2.0, 1.0, 0.0]))
    radio = pose3_from_xyzrpy([0.1, 0.0, 0.35, 0.0, 0.0, 0.2])
    ap = np.array([6.0, -1.5, 2.6])
    local = pose.compose(radio).transformTo(ap)
    aoa = float(np.arctan2(local[1], local[0]))
    elevation = float(np.arctan2(local[2], np.hypot(local[0], local[1])))
    noise = factors.bearing_noise(0.05, 1e9, elevation, 0.02)
    f = factors.bearing_factor(X0, L0, radio, aoa, noise, elevation)
    assert np.allclose(f.unwhitenedError(_values(pose, ap)), 0.0, atol=1e-12)
    # an AP hung 0.5 m lower is seen lower: the vertical error is the tangents' difference
    lower = ap - np.array([0.0, 0.0, 0.5])
    seen = np.arctan2(local[2] - 0.5, np.hypot(local[0], local[1]))
    v = f.unwhitenedError(_values(pose, lower))[1]
    assert abs(abs(v) - (np.tan(elevation) - np.tan(seen))) < 1e-9
    # its weight: 1 / (sigma / cos^2), and the height now has a gradient
    whitened = f.linearize(_values(pose, lower)).jacobian()[0]
    assert np.abs(whitened[1, -1]) > 0.0
    assert abs(noise.noise().sigmas()[1] - 0.02 / np.cos(elevation) ** 2) < 1e-12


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
