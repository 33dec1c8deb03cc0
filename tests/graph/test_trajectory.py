"""ATE raw and aligned, orientation error and AP error against a known answer."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from wais_ros.core.measurements import AccessPointEstimate, OdometrySample
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.tools.evaluation.trajectory import (
    ap_errors,
    associate,
    rigid_alignment,
    trajectory_errors,
)


def _trajectory(n=200, yaw=0.0, shift=(0.0, 0.0, 0.0), noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 20, n)
    xyz = np.stack([5 * np.cos(t / 3), 3 * np.sin(t / 2), 0.1 * t], axis=1)
    R = Rotation.from_euler("z", yaw)
    out = []
    for i in range(n):
        p = R.apply(xyz[i]) + np.asarray(shift) + rng.normal(0, noise, 3)
        q = (R * Rotation.from_euler("z", t[i])).as_quat()
        out.append(OdometrySample(int(i * 1e8), p, q))
    return out


def test_a_rigidly_moved_trajectory_is_off_raw_and_exact_aligned():
    truth = _trajectory()
    moved = _trajectory(yaw=0.2, shift=(1.0, -2.0, 0.0))
    f = trajectory_errors(moved, truth)
    assert f["ate_median_m"] > 1.0 and np.isclose(f["orientation_median_deg"], np.degrees(0.2))
    assert f["ate_se2_median_m"] < 1e-9 and f["ate_se3_median_m"] < 1e-9
    assert f["orientation_se2_median_deg"] < 1e-6
    assert f["n_poses"] == 200


def test_noise_gives_its_rmse_and_interpolation_between_stamps():
    truth = _trajectory(n=400)
    noisy = _trajectory(n=400, noise=0.1, seed=1)[::3]
    f = trajectory_errors(noisy, truth)
    assert abs(f["ate_rmse_m"] - 0.1 * np.sqrt(3)) < 0.03
    half = [OdometrySample(s.stamp_ns + 5 * 10**7, s.position, s.orientation) for s in truth[:-1]]
    assert trajectory_errors(half, truth)["ate_median_m"] < 0.2


def test_association_keeps_the_estimate_inside_the_reference_and_interpolates_it_there():
    reference = PoseTrajectory.from_samples(_trajectory(n=11))  # stamps 0, 0.1 s, ... 1 s
    stamps = np.array([-5, 0, 25, 50, 1000, 1001]) * 10**6  # ms -> ns
    estimate = PoseTrajectory(stamps, np.zeros((6, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (6, 1)))
    est, ref = associate(estimate, reference)
    assert est.stamps_ns.tolist() == ref.stamps_ns.tolist() == [0, 25e6, 50e6, 1e9]
    p0, p1 = reference.positions[:2]
    assert np.allclose(ref.positions[1:3], [0.75 * p0 + 0.25 * p1, 0.5 * p0 + 0.5 * p1])
    assert np.array_equal(ref.positions[3], reference.positions[-1])
    later = PoseTrajectory(stamps[-1:], np.zeros((1, 3)), np.array([[0.0, 0.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="do not overlap"):
        associate(later, reference)


def test_alignment_recovers_a_rotation_in_3d():
    rng = np.random.default_rng(2)
    source = rng.normal(size=(50, 3))
    R = Rotation.from_euler("xyz", [0.1, -0.2, 0.7]).as_matrix()
    R_est, t_est = rigid_alignment(source, source @ R.T + [1, 2, 3], planar=False)
    assert np.allclose(R_est, R) and np.allclose(t_est, [1, 2, 3])


def test_ap_errors_by_txmac():
    truth = [AccessPointEstimate(b"a" * 6, np.zeros(3)), AccessPointEstimate(b"b" * 6, np.ones(3))]
    est = [AccessPointEstimate(b"b" * 6, np.array([1.0, 1.0, 3.0]))]
    f = ap_errors(est, truth)
    assert f["ap_error_median_m"] == 2.0 and f["ap_error_horizontal_median_m"] == 0.0
    assert f["ap_found"] == 0.5
    assert ap_errors([], truth)["ap_error_median_m"] is None
