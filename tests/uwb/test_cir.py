"""CIR processing: the leading edge to a fraction of a tap, reflections, SNR and its sigma."""

import itertools

import numpy as np
import pytest

from uwb_node.cir import DW1000_SAMPLE_PERIOD_S, C, CirConfig, analyse_cir, range_sigma

TAP_M = DW1000_SAMPLE_PERIOD_S * C
#: a band-limited pulse about as wide as the DW1000's (Gaussian, taps)
WIDTH = 0.8
#: a Gaussian crosses half its height this far before its centre
HALF_RISE = WIDTH * np.sqrt(2.0 * np.log(2.0))


def _cir(paths: list[tuple[float, float, float]], noise: float, seed: int, n: int = 1016):
    """Pulses (centre in taps, amplitude, phase) in complex Gaussian noise of RMS ``noise``."""
    rng = np.random.default_rng(seed)
    taps = np.arange(n)
    h = sum(a * np.exp(-((taps - t) ** 2) / (2 * WIDTH**2) + 1j * phi) for t, a, phi in paths)
    return h + noise / np.sqrt(2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


@pytest.mark.parametrize("fraction", [0.0, 0.2, 0.45, 0.7, 0.9])
def test_two_pulses_at_known_fractional_delays(fraction):
    first, delay = 740.0 + fraction, 7.37  # a reflection 7.37 taps (2.21 m) later, 6 dB down
    cir = _cir([(first, 1000.0, 0.3), (first + delay, 500.0, 2.0)], noise=2.0, seed=7)
    paths = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S)
    assert paths is not None
    assert abs(paths.first_path_index - (first - HALF_RISE)) < 0.1
    assert paths.reflection_excess_m.shape == (1,)
    assert abs(paths.reflection_excess_m[0] - delay * TAP_M) < 0.05
    assert abs(paths.reflection_power_db[0] - 20 * np.log10(0.5)) < 0.5
    assert abs(paths.reflection_index[0] - paths.first_path_index - delay) < 0.17
    assert abs(paths.snr_db - 20 * np.log10(1000.0 / 2.0)) < 1.5


def test_a_weak_first_path_before_a_strong_late_one_is_the_first_path():
    # NLOS: the direct path is 12 dB under a reflection 20 taps later.
    cir = _cir([(700.3, 250.0, 0.0), (720.6, 1000.0, 1.0)], noise=2.0, seed=1)
    paths = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S)
    assert abs(paths.first_path_index - (700.3 - HALF_RISE)) < 0.1
    assert abs(paths.reflection_excess_m[0] - 20.3 * TAP_M) < 0.05
    assert paths.reflection_power_db[0] == pytest.approx(20 * np.log10(4.0), abs=0.5)


def test_reflections_are_ascending_bounded_and_above_the_floor():
    delays = [3.1, 9.4, 15.2, 22.8, 40.5, 61.0]
    amplitudes = [600.0, 300.0, 200.0, 30.0, 250.0, 400.0]  # 30: -30 dB, under the -20 dB floor
    paths = [(500.0 + d, a, d) for d, a in zip(delays, amplitudes, strict=True)]
    cir = _cir([(500.0, 1000.0, 0.0), *paths], noise=2.0, seed=3)
    config = CirConfig(max_excess_m=50 * TAP_M)  # 61 taps is past the search range
    paths = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S, config)
    expected = np.array([3.1, 9.4, 15.2, 40.5]) * TAP_M
    np.testing.assert_allclose(paths.reflection_excess_m, expected, atol=0.05)
    assert np.all(np.diff(paths.reflection_index) > 0)
    few = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S, CirConfig(max_reflections=2))
    np.testing.assert_allclose(few.reflection_excess_m, np.array([3.1, 61.0]) * TAP_M, atol=0.05)


def test_a_first_path_at_the_edge_of_the_accumulator_is_still_found():
    cir = _cir([(2.4, 1000.0, 0.0), (1013.0, 500.0, 0.0)], noise=1.0, seed=2)
    paths = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S, CirConfig(search_back=2000, max_excess_m=1e4))
    assert abs(paths.first_path_index - (2.4 - HALF_RISE)) < 0.1
    assert abs(paths.reflection_excess_m[0] - (1013.0 - 2.4) * TAP_M) < 0.05


@pytest.mark.parametrize(
    "cir",
    [
        np.zeros(1016, complex),
        np.full(1016, np.nan, complex),
        np.array([1.0, 2.0]),
        np.ones((4, 4), complex),
        _cir([], noise=2.0, seed=5),  # noise only: nothing above 6 sigma
    ],
    ids=["zeros", "nan", "short", "2d", "noise"],
)
def test_no_path_is_none(cir):
    assert analyse_cir(cir, DW1000_SAMPLE_PERIOD_S) is None


def test_a_single_nan_tap_is_none():
    cir = _cir([(500.0, 1000.0, 0.0)], noise=2.0, seed=4)
    cir[10] = np.nan
    assert analyse_cir(cir, DW1000_SAMPLE_PERIOD_S) is None


def test_range_sigma_falls_with_snr_to_its_floor():
    config = CirConfig()
    sigmas = [range_sigma(snr, config) for snr in (0.0, 10.0, 20.0, 60.0)]
    assert all(a > b for a, b in itertools.pairwise(sigmas))
    assert sigmas[-1] == pytest.approx(config.sigma_floor_m, rel=1e-3)
    weak = analyse_cir(_cir([(500.0, 20.0, 0.0)], 2.0, 6), DW1000_SAMPLE_PERIOD_S)
    strong = analyse_cir(_cir([(500.0, 2000.0, 0.0)], 2.0, 6), DW1000_SAMPLE_PERIOD_S)
    assert weak.range_sigma_m > strong.range_sigma_m


def test_side_lobes_are_not_paths():
    # A strong pulse's side lobes 19 dB down, 2.7 taps either side (the 802.15.4a pulse's),
    # and a real reflection 10 dB down, 20 taps later.
    lobe = 1000.0 * 10 ** (-19 / 20)
    cir = _cir(
        [(600.0, 1000.0, 0.0), (597.3, lobe, 2.0), (602.7, lobe, 2.0), (620.0, 316.0, 1.0)],
        noise=2.0,
        seed=8,
    )
    paths = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S)
    assert abs(paths.first_path_index - (600.0 - HALF_RISE)) < 0.1
    np.testing.assert_allclose(paths.reflection_excess_m, [20.0 * TAP_M], atol=0.05)
    # Counted as paths when side lobes are not looked for.
    naive = analyse_cir(cir, DW1000_SAMPLE_PERIOD_S, CirConfig(side_lobe_db=-60.0))
    assert naive.first_path_index < 598.0 and naive.reflection_excess_m.size == 3
