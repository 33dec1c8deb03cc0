"""The one trajectory type: interpolation at, between and around its samples, and its rules."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from wais_ros.core.geometry import quaternion_from_yaw, yaw_of_quaternion
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.trajectory import PoseTrajectory

S = 10**9


def _turning(n: int = 6) -> PoseTrajectory:
    """Along +x at 1 m/s from t = 1 s, turning 30 deg/s (yaw 0, 30, ... deg)."""
    yaws = np.radians(30.0 * np.arange(n))
    return PoseTrajectory(
        S * (1 + np.arange(n)),
        np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.full(n, 0.5)]),
        np.array([quaternion_from_yaw(y) for y in yaws]),
    )


def _random(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    stamps = 10**12 + np.cumsum(rng.integers(1, 5 * 10**8, n))
    return stamps, rng.normal(size=(n, 3)), Rotation.random(n, random_state=seed).as_quat()


def test_at_the_samples_gives_the_samples():
    track = _turning()
    there = track.at(track.stamps_ns)
    assert np.array_equal(there.stamps_ns, track.stamps_ns)
    assert np.array_equal(there.positions, track.positions)
    dots = np.abs(np.sum(there.quaternions * track.quaternions, axis=1))
    assert np.allclose(dots, 1.0, atol=1e-12)
    assert len(there) == len(track) == 6


def test_between_samples_positions_are_linear_and_rotations_slerped():
    track = _turning()
    mid = track.at(np.array([S + S // 4, 3 * S + S // 2]))
    assert np.allclose(mid.positions, [[0.25, 0.0, 0.5], [2.5, 0.0, 0.5]])
    yaws = [yaw_of_quaternion(q) for q in mid.quaternions]
    assert np.allclose(np.degrees(yaws), [7.5, 75.0])
    assert np.allclose(np.linalg.norm(mid.quaternions, axis=1), 1.0)


def test_slerp_takes_the_short_way_across_the_pi_wrap_and_either_quaternion_sign():
    q0, q1 = quaternion_from_yaw(np.radians(170.0)), quaternion_from_yaw(np.radians(-170.0))
    for q1_sign in (1.0, -1.0):
        track = PoseTrajectory(np.array([0, 4]), np.zeros((2, 3)), np.stack([q0, q1_sign * q1]))
        yaws = np.degrees([yaw_of_quaternion(q) for q in track.at(np.array([1, 2, 3])).quaternions])
        assert np.allclose(np.mod(yaws, 360.0), [175.0, 180.0, 185.0])


def test_interpolation_is_scipys_slerp_to_the_bit():
    """The calibration's true bearings must not depend on which library interpolated."""
    for seed in range(5):
        stamps, positions, quats = _random(40, seed)
        rotations = Rotation.from_quat(quats * np.linspace(0.5, 2.0, 40)[:, None])
        track = PoseTrajectory(stamps, positions, rotations.as_quat())
        rng = np.random.default_rng(seed)
        query = np.unique(np.concatenate([stamps, rng.integers(stamps[0], stamps[-1], 300)]))
        ref_t = (stamps - stamps[0]).astype(float)
        t = (query - stamps[0]).astype(float)
        expected = Slerp(ref_t, rotations)(t)
        got = track.at(query)
        assert np.array_equal(got.quaternions, expected.as_quat())
        assert np.array_equal(got.matrices()[:, :3, :3], expected.as_matrix())
        assert np.array_equal(got.matrices()[:, :3, 3], got.positions)


def test_outside_the_span_is_an_error_and_covers_says_where_at_applies():
    track = _turning()
    stamps = np.array([S - 1, S, 6 * S, 6 * S + 1])
    assert track.covers(stamps).tolist() == [False, True, True, False]
    for stamp in (S - 1, 6 * S + 1):
        with pytest.raises(ValueError, match="outside the trajectory"):
            track.at(np.array([2 * S, stamp]))
    single = PoseTrajectory(np.array([5]), np.ones((1, 3)), quaternion_from_yaw(1.0)[None])
    assert np.array_equal(single.at(np.array([5])).positions, np.ones((1, 3)))
    with pytest.raises(ValueError, match="outside"):
        single.at(np.array([6]))


def test_unsorted_or_repeated_stamps_and_bad_arrays_are_rejected():
    track = _turning(3)
    q, p = track.quaternions, track.positions
    for stamps in ([2, 1, 3], [1, 1, 3]):
        with pytest.raises(ValueError, match="increase strictly"):
            PoseTrajectory(np.array(stamps), p, q)
    with pytest.raises(ValueError, match="increase strictly"):
        track.at(track.stamps_ns[::-1])
    with pytest.raises(ValueError, match="integer stamps"):
        PoseTrajectory(np.array([1.0, 2.0, 3.0]), p, q)
    with pytest.raises(ValueError, match="integer stamps"):
        PoseTrajectory(np.array([], dtype=np.int64), p[:0], q[:0])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        PoseTrajectory(track.stamps_ns, p[:, :2], q)
    with pytest.raises(ValueError, match="unit"):
        PoseTrajectory(track.stamps_ns, p, 2.0 * q)
    with pytest.raises(ValueError, match="finite"):
        PoseTrajectory(track.stamps_ns, np.where(p == 0.0, np.nan, p), q)


def test_from_samples_sorts_normalises_and_keeps_the_first_pose_of_a_stamp():
    samples = [
        OdometrySample(3 * S, np.array([3.0, 0, 0]), np.array([0.0, 0, 0, 2.0])),
        OdometrySample(1 * S, np.array([1.0, 0, 0]), np.array([0.0, 0, 0, 1.0])),
        OdometrySample(3 * S, np.array([9.0, 0, 0]), np.array([0.0, 0, 0, 1.0])),
    ]
    track = PoseTrajectory.from_samples(samples)
    assert track.stamps_ns.tolist() == [S, 3 * S]
    assert track.positions[:, 0].tolist() == [1.0, 3.0]
    assert np.array_equal(track.quaternions, [[0, 0, 0, 1.0], [0, 0, 0, 1.0]])
    with pytest.raises(ValueError, match="empty"):
        PoseTrajectory.from_samples([])
    with pytest.raises(ValueError, match="zero quaternion"):
        PoseTrajectory.from_samples([OdometrySample(0, np.zeros(3), np.zeros(4))])


def test_the_ground_floor_type_loads_no_scipy():
    probe = "import sys, wais_ros.core.trajectory; print('scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
