"""PCAB (the WAIS paper, Section 5.1): bearings from CSI built from geometry."""

import numpy as np
import pytest

from processing_node.config import ProcessingConfig
from processing_node.csi_math import principal_vector
from processing_node.estimator import ELEVATION_SIGMA_RATIO, BearingEstimator
from tests.processing.channel import SQUARE, ULA, Path, channel, frame, moving_frames


def _flat(positions: np.ndarray) -> list[float]:
    return [float(v) for v in positions.reshape(-1)]


def _error_deg(aoa: float, theta: float) -> float:
    return float(np.degrees(abs(np.angle(np.exp(1j * (aoa - theta))))))


def _run(est: BearingEstimator, frames: list) -> list:
    return [b for f in frames for b in est.add(f)]


@pytest.mark.parametrize("theta_deg", [0.0, 37.0, 90.0, 135.0, -100.0, 178.0, -170.0])
def test_noiseless_single_path_gives_its_bearing_over_the_full_circle(theta_deg):
    rng = np.random.default_rng(1)
    theta = np.radians(theta_deg)
    h = channel(SQUARE, 42, 80, [Path(theta, 30e-9, 1.0)])
    frames = [frame(h, 80, rng, 10**9 + i * 10**8, snr_db=200.0) for i in range(6)]
    bearings = _run(BearingEstimator(ProcessingConfig()), frames)
    assert bearings
    for b in bearings:
        assert _error_deg(b.aoa, theta) < 0.05
        assert -np.pi < b.aoa <= np.pi
        assert b.confidence > 0.999


@pytest.mark.parametrize(
    ("theta_deg", "elevation_deg"), [(30.0, 10.0), (-120.0, 35.0), (170.0, 45.0)]
)
def test_noiseless_single_path_gives_its_elevation_and_a_std_that_grows_at_the_horizon(
    theta_deg, elevation_deg
):
    rng = np.random.default_rng(2)
    theta, elevation = np.radians(theta_deg), np.radians(elevation_deg)
    h = channel(SQUARE, 42, 80, [Path(theta, 30e-9, 1.0, elevation)])
    frames = [frame(h, 80, rng, 10**9 + i * 10**8, snr_db=200.0) for i in range(6)]
    bearings = _run(BearingEstimator(ProcessingConfig()), frames)
    assert bearings
    for b in bearings:
        # the azimuth is searched on the horizon: 0.1 deg off at 45 deg elevation
        assert _error_deg(b.aoa, theta) < 0.15
        assert abs(np.degrees(b.elevation - elevation)) < 0.3
        # sigma_aoa / tan(elevation), scaled: an AP overhead pins the range, one far off not
        assert b.elevation_sigma == pytest.approx(
            ELEVATION_SIGMA_RATIO * b.sigma / np.tan(b.elevation)
        )


def test_a_linear_array_measures_no_elevation():
    rng = np.random.default_rng(3)
    h = channel(ULA, 42, 80, [Path(np.radians(20.0), 30e-9, 1.0, np.radians(30.0))])
    frames = [frame(h, 80, rng, 10**9 + i * 10**8, snr_db=200.0) for i in range(6)]
    config = ProcessingConfig(rx_position=_flat(ULA))
    bearings = _run(BearingEstimator(config), frames)
    assert bearings
    assert all(np.isnan(b.elevation) and np.isnan(b.elevation_sigma) for b in bearings)


@pytest.mark.parametrize("theta_deg", [-75.0, -20.0, 0.0, 45.0, 80.0])
def test_ula_is_searched_over_its_half_plane(theta_deg):
    rng = np.random.default_rng(2)
    config = ProcessingConfig(rx_position=_flat(ULA))
    est = BearingEstimator(config)
    assert est.search.high - est.search.low == pytest.approx(np.pi)
    # the mirror bearing about the array axis (the y axis) gives the same CSI, same answer
    for theta in (np.radians(theta_deg), np.pi - np.radians(theta_deg)):
        h = channel(ULA, 42, 80, [Path(theta, 30e-9, 1.0)])
        frames = [frame(h, 80, rng, 10**9 + i * 10**8, snr_db=40.0) for i in range(5)]
        (b,) = _run(BearingEstimator(config), frames)[:1]
        assert _error_deg(b.aoa, np.radians(theta_deg)) < 1.0


def test_paper_range_is_a_parameter():
    """The paper's +-160 deg: a source behind it comes out at the edge, one inside unchanged."""
    paper = ProcessingConfig(search_min_deg=-160.0, search_max_deg=160.0)
    for theta_deg, full_circle, limited in ((175.0, 175.0, 160.0), (100.0, 100.0, 100.0)):
        h = channel(SQUARE, 42, 80, [Path(np.radians(theta_deg), 30e-9, 1.0)])
        for config, expected in ((ProcessingConfig(), full_circle), (paper, limited)):
            rng = np.random.default_rng(3)
            frames = [frame(h, 80, rng, 10**9 + i * 10**8, snr_db=40.0) for i in range(4)]
            bearings = _run(BearingEstimator(config), frames)
            assert len(bearings) == 1  # one window of 4 frames
            assert _error_deg(bearings[0].aoa, np.radians(expected)) < 0.1, config.search_max_deg


def test_multipath_averages_out_over_a_window_of_a_moving_robot():
    rng = np.random.default_rng(4)
    errors = []
    for theta in np.radians([-150.0, -60.0, 10.0, 95.0, 160.0]):
        frames = moving_frames(theta, 40, rng, reflections=2, reflection_gain=0.5)
        bearings = _run(BearingEstimator(ProcessingConfig()), frames)
        errors += [_error_deg(b.aoa, theta) for b in bearings]
    assert np.median(errors) < 3.0
    assert np.percentile(errors, 90) < 8.0


def test_principal_vector_is_the_largest_eigenvalue_of_a_rank_three_covariance():
    rng = np.random.default_rng(5)
    vectors = np.linalg.qr(rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4)))[0]
    for order in ([2.0, 5.0, 1.0, 0.0], [0.0, 1.0, 2.0, 9.0], [9.0, 0.0, 3.0, 1.0]):
        cov = vectors @ np.diag(order) @ vectors.conj().T
        u, share = principal_vector(cov)
        best = vectors[:, int(np.argmax(order))]
        assert abs(np.vdot(best, u)) == pytest.approx(1.0, abs=1e-9)
        assert share == pytest.approx(max(order) / sum(order))


def test_confidence_and_sigma_follow_how_clearly_one_path_dominates():
    rng = np.random.default_rng(6)
    clean = moving_frames(0.5, 20, rng, reflections=0, snr_db=40.0)
    messy = moving_frames(0.5, 20, rng, reflections=3, reflection_gain=0.9, snr_db=5.0)
    a = _run(BearingEstimator(ProcessingConfig(min_confidence=0.0)), clean)
    b = _run(BearingEstimator(ProcessingConfig(min_confidence=0.0)), messy)
    assert min(x.confidence for x in a) > max(x.confidence for x in b)
    assert max(x.sigma for x in a) < min(x.sigma for x in b)
    assert all(np.radians(3.0) <= x.sigma <= np.radians(45.0) for x in a + b)


def test_add_batch_gives_exactly_what_add_gives_one_by_one():
    rng = np.random.default_rng(7)
    frames = moving_frames(1.0, 30, rng) + moving_frames(
        -2.0, 30, rng, mac=bytes(6), t0_ns=1_000_000_001
    )
    frames.sort(key=lambda f: f.stamp_ns)
    one = _run(BearingEstimator(ProcessingConfig()), frames)
    batch = BearingEstimator(ProcessingConfig()).add_batch(frames)
    again = _run(BearingEstimator(ProcessingConfig()), frames)
    assert len(one) == len(batch) > 0
    assert one == batch == again
