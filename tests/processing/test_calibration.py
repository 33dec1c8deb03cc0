"""Phase calibration (the WAIS paper, Section 5.2): offsets back from CSI at known bearings."""

import numpy as np
import pytest

from processing_node.calibration import PhaseCalibrator
from processing_node.compensation import save_compensation
from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from tests.processing.channel import SQUARE, Path, channel, frame, hardware_offsets, moving_frames
from wais_ros.core.errors import WaisError


def _calibration_run(offsets, rng, n=300, thetas=None, reflection_gain=0.3):
    """Frames while the robot circles the transmitter: the bearing sweeps the full circle."""
    thetas = rng.uniform(-np.pi, np.pi, n) if thetas is None else thetas
    frames = []
    for i, theta in enumerate(thetas):
        paths = [Path(theta, 15e-9, 1.0)]
        paths.append(
            Path(
                rng.uniform(-np.pi, np.pi),
                rng.uniform(30e-9, 80e-9),
                reflection_gain * np.exp(1j * rng.uniform(-np.pi, np.pi)),
            )
        )
        h = channel(SQUARE, 42, 80, paths)
        frames.append(frame(h, 80, rng, 10**9 + i * 5 * 10**7, offsets=offsets, quirks=True))
    return frames, thetas


def _relative_phase_error_deg(phasors, offsets):
    """How far compensation x offsets is from one phase per subcarrier (what bearings ignore)."""
    corrected = phasors[:, :, 0] * offsets
    relative = corrected * corrected[:, :1].conj()
    return np.degrees(np.abs(np.angle(relative)))


def test_the_papers_method_recovers_the_offsets_and_fixes_the_bearings(tmp_path):
    rng = np.random.default_rng(1)
    offsets = hardware_offsets(4, 80, seed=3)
    frames, thetas = _calibration_run(offsets, rng)
    config = ProcessingConfig(chip_quirks="bcm4366c0")
    calibrator = PhaseCalibrator(config)
    for f, theta in zip(frames, thetas, strict=True):
        assert calibrator.add(f, theta)
    (result,) = calibrator.solve()
    assert (result.rx_id, result.chan, result.bw, result.n_packets) == ("radio", 42, 80, 300)
    assert result.phasors.shape == (234, 4, 1)
    np.testing.assert_allclose(np.abs(result.phasors), 1.0)
    assert np.median(_relative_phase_error_deg(result.phasors, offsets)) < 2.0
    assert result.residual_fine <= result.residual_coarse + 1e-9
    assert result.residual_fine < 0.3 * result.residual_raw
    # a separate test run (new bearings, new multipath) is fixed by the file
    save_compensation(tmp_path, result.rx_id, result.chan, result.phasors)
    test = []
    for theta in np.radians([-160.0, -70.0, 15.0, 120.0]):
        test += [(f, theta) for f in moving_frames(theta, 20, rng, offsets=offsets, quirks=True)]
    errors = {}
    for name, folder in (("raw", ""), ("calibrated", str(tmp_path))):
        errors[name] = []
        for theta in np.unique([t for _, t in test]):
            est = BearingEstimator(
                ProcessingConfig(chip_quirks="bcm4366c0", compensation_dir=folder)
            )
            for f, t in test:
                if t == theta:
                    errors[name] += [abs(np.angle(np.exp(1j * (b.aoa - t)))) for b in est.add(f)]
    assert np.degrees(np.median(errors["calibrated"])) < 2.0
    assert np.median(errors["raw"]) > 5 * np.median(errors["calibrated"])


def test_levenberg_marquardt_improves_a_poor_coarse_start():
    # strong multipath corrupts the SVD's principal component; the re-projection fit of the
    # known geometry does better
    rng = np.random.default_rng(2)
    offsets = hardware_offsets(4, 80, seed=4)
    frames, thetas = _calibration_run(offsets, rng, n=200, reflection_gain=0.8)
    calibrator = PhaseCalibrator(ProcessingConfig(chip_quirks="bcm4366c0"))
    for f, theta in zip(frames, thetas, strict=True):
        calibrator.add(f, theta)
    (result,) = calibrator.solve()
    assert result.residual_fine < result.residual_coarse


def test_the_simple_wiros_way_a_static_capture_at_one_bearing():
    rng = np.random.default_rng(3)
    offsets = hardware_offsets(4, 80, seed=5)
    theta = np.radians(30.0)
    frames, _ = _calibration_run(offsets, rng, n=100, thetas=np.full(100, theta))
    calibrator = PhaseCalibrator(ProcessingConfig(chip_quirks="bcm4366c0"))
    for f in frames:
        calibrator.add(f, theta)
    (result,) = calibrator.solve()
    assert np.median(_relative_phase_error_deg(result.phasors, offsets)) < 3.0


def test_too_few_usable_packets_is_a_clear_error():
    rng = np.random.default_rng(4)
    frames, thetas = _calibration_run(None, rng, n=5)
    calibrator = PhaseCalibrator(ProcessingConfig())
    for f, theta in zip(frames, thetas, strict=True):
        calibrator.add(f, theta)
    with pytest.raises(WaisError, match="only 5 usable packets"):
        calibrator.solve()
