"""Hardware phase offsets, compensation files and chip quirks."""

import logging

import numpy as np

from processing_node.band import band_of
from processing_node.compensation import load_compensation_dir, save_compensation
from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from processing_node.quirks import quirk_bins, quirk_factors
from tests.processing.channel import hardware_offsets, moving_frames


def _errors(bearings, theta):
    return [np.degrees(abs(np.angle(np.exp(1j * (b.aoa - theta))))) for b in bearings]


def _run(config, frames):
    est = BearingEstimator(config)
    return [b for f in frames for b in est.add(f)], est


def test_compensation_removes_hardware_offsets_and_marks_bearings_calibrated(tmp_path):
    offsets = hardware_offsets(4, 80)
    save_compensation(tmp_path, "radio", 42, offsets.conj()[:, :, None])
    rng = np.random.default_rng(1)
    raw_errors, fixed_errors = [], []
    for theta in np.radians([-120.0, -30.0, 50.0, 140.0]):
        frames = moving_frames(theta, 30, rng, offsets=offsets, reflection_gain=0.3)
        raw, _ = _run(ProcessingConfig(), frames)
        fixed, _ = _run(ProcessingConfig(compensation_dir=str(tmp_path)), frames)
        assert not any(b.calibrated for b in raw) and all(b.calibrated for b in fixed)
        raw_errors += _errors(raw, theta)
        fixed_errors += _errors(fixed, theta)
    assert np.median(fixed_errors) < 2.0
    assert np.median(raw_errors) > 10 * np.median(fixed_errors)


def test_a_missing_compensation_file_is_warned_once_per_radio_and_channel(tmp_path, caplog):
    save_compensation(tmp_path, "other", 42, np.ones((234, 4, 1)))
    caplog.set_level(logging.WARNING, "processing_node")
    frames = moving_frames(0.2, 20, np.random.default_rng(2))
    frames += moving_frames(0.2, 20, np.random.default_rng(3), chan=155, t0_ns=5 * 10**9)
    bearings, _ = _run(ProcessingConfig(compensation_dir=str(tmp_path)), frames)
    assert bearings and not any(b.calibrated for b in bearings)
    warnings = [m for m in caplog.messages if "UNCALIBRATED" in m]
    assert len(warnings) == 2
    assert str(tmp_path / "radio-42.npy") in warnings[0]
    assert str(tmp_path / "radio-155.npy") in warnings[1]


def test_compensation_files_round_trip_in_the_wiros_format(tmp_path):
    phasors = hardware_offsets(4, 40)[:, :, None]
    path = save_compensation(tmp_path, "robot-radio", 38, phasors)
    assert path.name == "robot-radio-38.npy"
    data = np.load(path)
    assert data.shape == (108, 4, 1) and np.iscomplexobj(data)
    np.testing.assert_allclose(np.abs(data), 1.0)
    loaded = load_compensation_dir(str(tmp_path), 4)
    np.testing.assert_allclose(loaded[("robot-radio", 38)], phasors)


def test_bcm4366c0_quirks_are_undone_exactly_as_wiros_does():
    for bw, chan in ((80, 42), (40, 38)):
        chip = moving_frames(0.7, 3, np.random.default_rng(5), bw=bw, chan=chan, quirks=True)
        clean = moving_frames(0.7, 3, np.random.default_rng(5), bw=bw, chan=chan)
        band = band_of(chan, bw)
        for c, q in zip(clean, chip, strict=True):
            undone = (
                q.csi[quirk_bins("bcm4366c0", band)]
                * quirk_factors("bcm4366c0", band)[:, None, None]
            )
            expected = c.csi[band.bins]
            if bw == 80:  # WiROS: csi[117] = csi[118], the garbled +2 read from +3
                expected[band.subcarriers == 2] = expected[band.subcarriers == 3]
            np.testing.assert_allclose(undone, expected)


def test_bcm4366c0_quirks_change_nothing_for_pcab_and_fft_handles_them():
    rng = np.random.default_rng(4)
    theta = np.radians(60.0)
    for bw, chan in ((80, 42), (40, 38)):
        frames = moving_frames(theta, 30, rng, bw=bw, chan=chan, quirks=True, reflections=1)
        pcab_fixed, _ = _run(ProcessingConfig(chip_quirks="bcm4366c0"), frames)
        pcab_ignored, _ = _run(ProcessingConfig(chip_quirks="none"), frames)
        np.testing.assert_allclose(
            [b.aoa for b in pcab_fixed], [b.aoa for b in pcab_ignored], atol=np.radians(0.2)
        )
        fft_fixed, _ = _run(ProcessingConfig(algo="fft", chip_quirks="bcm4366c0"), frames)
        assert np.median(_errors(fft_fixed, theta)) < 3.0
