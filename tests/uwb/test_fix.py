"""The LS fix: a known geometry recovered, an NLOS outlier rejected, the common bias estimated."""

import numpy as np
import pytest

from uwb_node.fix import FixConfig, coplanar, ls_fix

#: the UWB paper's room: 6 anchors at 1.5 m (coplanar), the tag at 1.2 m
ROOM = np.array(
    [
        [0.8, 0.8, 1.5],
        [4.0, 1.0, 1.5],
        [7.4, 0.8, 1.5],
        [7.4, 5.2, 1.5],
        [4.0, 5.0, 1.5],
        [0.8, 5.2, 1.5],
    ]
)
#: anchors at several heights: a 3D fix
TOWER = np.array(
    [[0, 0, 0.3], [8, 0, 2.5], [8, 6, 0.5], [0, 6, 2.8], [4, 3, 1.0], [2, 5, 2.0]], float
)
TAG = np.array([2.5, 3.5, 1.2])


def _ranges(anchors: np.ndarray, tag: np.ndarray, bias: float, sigma: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    return np.linalg.norm(anchors - tag, axis=1) + bias + rng.normal(0.0, sigma, len(anchors))


def test_coplanar_anchors_give_a_2d_fix_at_the_tag_height() -> None:
    assert coplanar(ROOM, 0.2) and not coplanar(TOWER, 0.2)
    fix = ls_fix(ROOM, _ranges(ROOM, TAG, 0.0, 0.02), np.full(6, 0.02), tag_height=1.2)
    assert fix is not None and fix.dims == 2
    assert np.linalg.norm(fix.position[:2] - TAG[:2]) < 0.05
    assert fix.position[2] == 1.2 and fix.covariance[2, 2] == 0.0
    with pytest.raises(ValueError, match="tag height"):
        ls_fix(ROOM, _ranges(ROOM, TAG, 0.0, 0.02))


def test_a_3d_fix_recovers_the_tag() -> None:
    fix = ls_fix(TOWER, _ranges(TOWER, TAG, 0.0, 0.02), np.full(6, 0.02))
    assert fix is not None and fix.dims == 3
    assert np.linalg.norm(fix.position - TAG) < 0.1
    # the covariance is the fix's uncertainty: 2 sigma holds the error
    error = fix.position - TAG
    assert error @ np.linalg.solve(fix.covariance, error) < 3 * 4.0


def test_the_common_bias_is_estimated_when_the_anchors_over_determine_it() -> None:
    ranges = _ranges(ROOM, TAG, 0.30, 0.02)
    fix = ls_fix(ROOM, ranges, np.full(6, 0.02), tag_height=1.2)
    assert abs(fix.bias_m - 0.30) < 0.05 and fix.bias_sigma_m < 0.05
    assert np.linalg.norm(fix.position[:2] - TAG[:2]) < 0.05
    unbiased = ls_fix(ROOM, ranges, np.full(6, 0.02), FixConfig(fix_estimate_bias=False), 1.2)
    assert unbiased.bias_m == 0.0
    # three anchors in 2D cannot tell a bias from the position: none is estimated
    few = ls_fix(ROOM[:3], ranges[:3], np.full(3, 0.02), tag_height=1.2)
    assert few.bias_m == 0.0 and few.bias_sigma_m == np.inf


def test_an_nlos_outlier_is_rejected() -> None:
    ranges = _ranges(TOWER, TAG, 0.0, 0.02)
    ranges[2] += 1.5  # NLOS: the direct path blocked, a reflection read instead
    fix = ls_fix(TOWER, ranges, np.full(6, 0.02), FixConfig(fix_estimate_bias=False))
    assert not fix.inliers[2] and fix.inliers.sum() == 5
    assert np.linalg.norm(fix.position - TAG) < 0.1
    assert fix.residuals_m[2] > 1.0  # its residual says why
    plain = ls_fix(
        TOWER,
        ranges,
        np.full(6, 0.02),
        FixConfig(fix_huber_sigma=1e9, fix_outlier_sigma=1e9, fix_estimate_bias=False),
    )
    assert np.linalg.norm(plain.position - TAG) > 0.2  # without the robust steps it is off


def test_too_few_or_bad_ranges_give_no_fix() -> None:
    assert ls_fix(ROOM[:2], np.array([3.0, 2.0]), tag_height=1.2) is None
    ranges = _ranges(TOWER, TAG, 0.0, 0.02)
    ranges[:3] = np.nan
    assert ls_fix(TOWER, ranges) is None
    with pytest.raises(ValueError, match="anchors"):
        ls_fix(TOWER, ranges[:4])
