"""Receiver effects: what calibration must remove, what it must not need to, and losses."""

from dataclasses import replace

import numpy as np
import pytest

from wais_ros.core.subcarriers import subcarrier_frequencies_hz, used_bins, used_subcarriers
from wais_ros.tools.sim.receiver import (
    Receiver,
    apply_chip_quirks,
    hardware_phase_offsets,
    noise_floor_dbm,
)
from wais_ros.tools.sim.scenario import load_scenario

C = 299_792_458.0
SQUARE = np.array([[0.0, 0.0], [0.0, 0.019], [-0.019, 0.0], [-0.019, 0.019]])


def plane_wave(theta: float, freqs: np.ndarray, power_dbm: float) -> np.ndarray:
    k = 2 * np.pi * freqs[:, None] / C
    a = np.exp(1j * k * (SQUARE[:, 0] * np.cos(theta) + SQUARE[:, 1] * np.sin(theta)))
    return 10 ** (power_dbm / 20) * a


def pcab(csi: np.ndarray, freq: float) -> float:
    """Principal eigenvector of the antenna covariance, then a steering scan (WAIS s.5.1)."""
    _, v = np.linalg.eigh(csi.T @ csi.conj())
    u = v[:, -1]
    grid = np.radians(np.arange(-180.0, 180.0, 0.1))
    k = 2 * np.pi * freq / C
    a = np.exp(
        1j * k * (np.outer(np.cos(grid), SQUARE[:, 0]) + np.outer(np.sin(grid), SQUARE[:, 1]))
    )
    return float(grid[np.argmax(np.abs(a.conj() @ u))])


def radio(**changes):
    return replace(load_scenario("office").radio, **changes)


def test_hardware_offsets_are_fixed_per_radio_and_channel_and_smooth():
    a = hardware_phase_offsets(4366, 42, 80, 4)
    assert a.shape == (234, 4)
    np.testing.assert_allclose(np.abs(a), 1.0)
    np.testing.assert_array_equal(a, hardware_phase_offsets(4366, 42, 80, 4))
    assert not np.allclose(a, hardware_phase_offsets(4366, 155, 80, 4))
    assert not np.allclose(a, hardware_phase_offsets(4367, 42, 80, 4))
    step = np.abs(np.angle(a[1:] / a[:-1]))
    assert step.max() < 0.05  # smooth over subcarriers
    np.testing.assert_array_equal(hardware_phase_offsets(None, 42, 80, 4), np.ones((234, 4)))


def test_office_and_calibration_share_the_radio_and_office_calibrated_has_none():
    office, cal, calibrated = (
        load_scenario(n) for n in ("office", "calibration", "office-calibrated")
    )
    assert office.radio == cal.radio
    assert {ap.channel for ap in office.access_points} == {ap.channel for ap in cal.access_points}
    assert office.radio.hardware_seed is not None and calibrated.radio.hardware_seed is None
    assert load_scenario("small").radio.hardware_seed is None


def test_uncalibrated_bearing_is_wrong_and_conj_offsets_fix_it():
    freqs = subcarrier_frequencies_hz(42, 80)
    rx = Receiver(
        radio(chip_quirks="none", random_loss=0.0, burst_enter=0.0),
        42,
        80,
        4,
        np.random.default_rng(0),
    )
    thetas = np.radians([-140.0, -60.0, 10.0, 75.0, 150.0])
    response = np.stack([plane_wave(t, freqs, -40.0) for t in thetas])
    raw = rx.receive(response).raw_csi[:, used_bins(80)][..., 0]
    comp = np.conj(hardware_phase_offsets(4366, 42, 80, 4))
    before = [
        abs(np.angle(np.exp(1j * (pcab(x, 5.21e9) - t)))) for x, t in zip(raw, thetas, strict=True)
    ]
    after = [
        abs(np.angle(np.exp(1j * (pcab(x * comp, 5.21e9) - t))))
        for x, t in zip(raw, thetas, strict=True)
    ]
    assert np.degrees(np.median(before)) > 10.0
    assert np.degrees(np.max(after)) < 1.0


def test_cfo_delay_and_agc_keep_the_phase_differences_between_antennas():
    freqs = subcarrier_frequencies_hz(42, 80)
    rx = Receiver(
        radio(hardware_seed=None, chip_quirks="none"), 42, 80, 4, np.random.default_rng(1)
    )
    truth = plane_wave(0.7, freqs, -30.0)
    raw = rx.receive(np.stack([truth, truth])).raw_csi[:, used_bins(80)][..., 0]
    # the two packets differ (random common phase, detection delay) ...
    assert not np.allclose(raw[0], raw[1], rtol=0.1)
    # ... but antenna m relative to antenna 0 is the true relation (SNR ~ 58 dB)
    for x in raw:
        np.testing.assert_allclose(
            np.angle(x[:, 1:] / x[:, :1]), np.angle(truth[:, 1:] / truth[:, :1]), atol=0.02
        )
    # AGC: reported magnitude is near the target whatever the received power
    assert 150 < np.sqrt(np.mean(np.abs(raw) ** 2)) < 600
    delay_slope = np.polyfit(
        used_subcarriers(80), np.unwrap(np.angle(raw[0, :, 0] / truth[:, 0])), 1
    )[0]
    assert delay_slope <= 1e-3  # a delay: phase decreasing with subcarrier


def test_noise_floor_and_rssi_and_sensitivity():
    assert noise_floor_dbm(80, 7.0) == pytest.approx(-174 + 10 * np.log10(80e6) + 7)
    freqs = subcarrier_frequencies_hz(42, 80)
    quiet = radio(hardware_seed=None, random_loss=0.0, burst_enter=0.0)
    rx = Receiver(quiet, 42, 80, 4, np.random.default_rng(2))
    strong = rx.receive(np.stack([plane_wave(0.0, freqs, -50.0)] * 200))
    assert strong.received.all()
    assert abs(np.mean(strong.rssi) + 50.0) < 0.3 and 0.5 < np.std(strong.rssi) < 1.5
    weak = rx.receive(np.stack([plane_wave(0.0, freqs, -90.0)] * 50))
    assert not weak.received.any()
    # noise at the floor: SNR per element about -50 - (-88) = 38 dB
    x = strong.raw_csi[:, used_bins(80)][..., 0]
    rel = x / x[:, :, :1]
    ideal = plane_wave(0.0, freqs, 0.0)
    snr_db = -10 * np.log10(np.mean(np.abs(rel[:, :, 1:] - ideal[:, 1:] / ideal[:, :1]) ** 2) / 2)
    assert 33 < snr_db < 43


def test_burst_losses_follow_the_gilbert_elliott_chain():
    enter, leave = 0.05, 0.25
    rx = Receiver(
        radio(random_loss=0.0, burst_enter=enter, burst_exit=leave),
        42,
        80,
        4,
        np.random.default_rng(3),
    )
    lost = rx._losses(200_000)
    assert lost.mean() == pytest.approx(enter / (enter + leave), abs=0.01)
    edges = np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0]))
    bursts = edges[1::2] - edges[::2]
    assert bursts.mean() == pytest.approx(1 / leave, rel=0.05)


@pytest.mark.parametrize(("bw", "wiros"), [(80, -1.0), (40, -1j)])
def test_bcm4366c0_quirks_are_undone_by_the_wiros_correction(bw, wiros):
    rng = np.random.default_rng(4)
    n_raw = {80: 256, 40: 128}[bw]
    raw = rng.standard_normal((3, n_raw, 4, 1)) + 1j * rng.standard_normal((3, n_raw, 4, 1))
    quirky = apply_chip_quirks(raw.copy(), bw, "bcm4366c0")
    fixed = quirky.copy()
    fixed[:, :64] *= wiros
    keep = [b for b in used_bins(bw) if b != n_raw // 2 + 2 or bw != 80]
    np.testing.assert_allclose(fixed[:, keep], raw[:, keep])
    assert not np.allclose(quirky[:, used_bins(bw)], raw[:, used_bins(bw)])
    np.testing.assert_array_equal(apply_chip_quirks(raw.copy(), bw, "none"), raw)
