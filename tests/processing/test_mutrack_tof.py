"""ula_tof: joint AoA-ToF MUSIC on a 3-antenna linear array (the muTrack APs' cores 0, 1, 3)."""

import logging

import numpy as np
import pytest

from processing_node.band import band_of
from processing_node.estimator import BearingEstimator
from processing_node.ula_tof import array_order, uniform_csi
from tests.csi.shared import SHARED_DATA
from tests.processing.channel import used
from wais_ros.core.errors import ConfigError
from wais_ros.core.measurements import CsiFrame
from wais_ros.tools.evaluation import mutrack

C = 299_792_458.0


def _frames(paths: list[tuple[float, float, float]], n: int, seed: int = 0) -> list[CsiFrame]:
    """Frames of a 5.75 cm ULA (CSI rows 0, 1, 3 at y = +d, 0, -d), 2.4 GHz channel 6, 20 MHz,
    receiving plane waves ``(amplitude, bearing rad, delay s)``; each packet has its own random
    common phase and detection delay, and a little noise."""
    rng = np.random.default_rng(seed)
    k = used(20)
    f = (2407.0 + 5.0 * 6) * 1e6 + 312_500.0 * k
    y = np.array([1.0, 0.0, -1.0]) * mutrack.SPACING_M
    frames = []
    for i in range(n):
        sto = rng.normal(0.0, 20e-9)
        x = sum(
            a
            * np.exp(2j * np.pi * f[:, None] / C * y[None, :] * np.sin(theta))
            * np.exp(-2j * np.pi * 312_500.0 * k[:, None] * (tau + sto))
            for a, theta, tau in paths
        )
        x = x * np.exp(2j * np.pi * rng.random()) + 0.01 * rng.normal(size=x.shape)
        csi = np.zeros((64, 4, 4), dtype=np.complex128)
        for column, row in enumerate((0, 1, 3)):
            csi[k + 32, row, 0] = x[:, column]
        frames.append(CsiFrame(i * 50_000_000, b"\x02" * 6, 6, 20, csi, -40, rx_id="r"))
    return frames


def _bearings_deg(frames: list[CsiFrame], algo: str) -> np.ndarray:
    config = mutrack.mutrack_config(mutrack.ANTENNA_SLOTS, algo=algo)
    return np.degrees([b.aoa for b in BearingEstimator(config).add_batch(frames)])


def test_a_reflection_at_another_delay_is_separated_from_the_direct_path():
    """Direct path at +30 deg, a reflection 0.8 as strong from -25 deg 30 ns later: the
    spatial-only PCAB merges them into one bearing 12 deg off; ula_tof resolves them in delay
    and reads the stronger one."""
    frames = _frames([(1.0, np.radians(30.0), 0.0), (0.8, np.radians(-25.0), 30e-9)], 40)
    tof = _bearings_deg(frames, "ula_tof")
    pcab = _bearings_deg(frames, "pcab")
    assert len(tof) >= 3
    np.testing.assert_allclose(tof, 30.0, atol=1.0)
    assert np.all(np.abs(pcab - 30.0) > 5.0)


def test_single_path_is_read_at_its_bearing_on_either_side_of_broadside():
    for truth in (-60.0, -10.0, 45.0):
        frames = _frames([(1.0, np.radians(truth), 10e-9)], 12, seed=int(truth) + 100)
        np.testing.assert_allclose(_bearings_deg(frames, "ula_tof"), truth, atol=1.0)


def test_only_evenly_spaced_linear_arrays_are_accepted():
    line = np.array([[0.0, 0.0575], [0.0, 0.0], [0.0, -0.0575]])
    # in order along the line (either way along it)
    np.testing.assert_allclose(np.abs(np.diff(line[array_order(line)][:, 1])), [0.0575, 0.0575])
    assert array_order(line)[1] == 1
    square = np.array([[0.0, 0.0], [0.03, 0.0], [0.0, 0.03], [0.03, 0.03]])
    uneven = np.array([[0.0, 0.0], [0.0, 0.03], [0.0, 0.09]])
    for bad in (square, uneven, line[:2]):
        with pytest.raises(ConfigError, match="ula_tof"):
            array_order(bad)


def test_missing_subcarriers_are_interpolated_onto_a_uniform_comb():
    """DC, pilots and bins a capture left empty (muTrack's +-1) are filled from neighbours: a
    channel linear in frequency comes back exactly."""
    band = band_of(6, 20)
    sub = band.subcarriers
    true = (1.0 + 0.02j * np.arange(-27, 28))[:, None, None] * np.array([1.0, 1j])[None, :, None]
    csi = true[sub + 27].copy()
    csi[np.abs(sub) == 1] = 0.0
    np.testing.assert_allclose(uniform_csi(csi, sub), true, atol=1e-12)


def test_mutrack_ap2_with_the_authors_offsets_beats_pcab():
    """README figure: D1 at six spots, AP2, the authors' offsets: ula_tof's median error is well
    below PCAB's (see bench.mutrack for all APs)."""
    root = SHARED_DATA / "wifi" / "mutrack-2022"
    logging.disable(logging.WARNING)
    try:
        spots = mutrack.processed_spots(root, "AP2")
    finally:
        logging.disable(logging.NOTSET)
    phasors = mutrack.authors_phasors(root, "AP2", mutrack.AUTHORS_SIGN, mutrack.CORES)
    medians = {}
    for algo in ("pcab", "ula_tof"):
        config = mutrack.mutrack_config(mutrack.ANTENNA_SLOTS, algo=algo)
        measured = mutrack.bearings_with(spots, config, phasors)
        medians[algo] = float(np.median(mutrack.errors_deg(measured, spots)))
    assert medians["ula_tof"] < medians["pcab"] - 5.0, medians
