"""The baselines PCAB is measured against: 2D-FFT, MUSIC and SpotFi all work."""

import numpy as np
import pytest

from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from processing_node.spotfi import uniform_comb
from tests.processing.channel import SQUARE, ULA, moving_frames, used


def _errors(algo: str, theta: float, positions=SQUARE, **kwargs) -> list[float]:
    flat = [float(v) for v in positions.reshape(-1)]
    # every window: the algorithms are judged under multipath the confidence gate would drop
    est = BearingEstimator(ProcessingConfig(algo=algo, rx_position=flat, min_confidence=0.0))
    frames = moving_frames(theta, 16, np.random.default_rng(11), positions=positions, **kwargs)
    bearings = [b for f in frames for b in est.add(f)]
    assert bearings
    return [float(np.degrees(abs(np.angle(np.exp(1j * (b.aoa - theta)))))) for b in bearings]


@pytest.mark.parametrize("algo", ["fft", "music", "spotfi"])
@pytest.mark.parametrize("theta_deg", [-135.0, 20.0, 100.0])
def test_baseline_finds_a_dominant_direct_path(algo, theta_deg):
    errors = _errors(algo, np.radians(theta_deg), reflections=1, reflection_gain=0.3)
    assert np.median(errors) < 3.0


@pytest.mark.parametrize("algo", ["fft", "music", "spotfi"])
def test_baseline_works_on_a_ula_too(algo):
    errors = _errors(algo, np.radians(-40.0), positions=ULA, reflections=1, reflection_gain=0.3)
    assert np.median(errors) < 3.0


def test_spotfi_ranks_the_early_steady_path_over_a_stronger_late_one():
    # a reflection stronger than the direct path but arriving later and from ever new angles:
    # SpotFi's clustering should still pick the direct path
    errors = _errors("spotfi", np.radians(50.0), reflections=1, reflection_gain=1.2)
    assert np.median(errors) < 10.0


def test_spotfi_smooths_over_a_uniform_comb_of_used_subcarriers():
    for bw in (20, 40, 80):
        subcarriers = used(bw)
        index, step = uniform_comb(tuple(int(k) for k in subcarriers))
        comb = subcarriers[index]
        assert np.all(np.diff(comb) == step)
        assert comb.size >= 14
