"""What a real receiver does to the channel before we see it as CSI.

In order: fixed per-antenna hardware phase offsets (smooth over subcarriers, constant per radio
and channel: what calibration removes, the WAIS paper Section 5.2), thermal noise at the noise
floor ``-174 dBm/Hz + 10 log10(B) + NF``, a random common phase per packet (carrier frequency
offset), a random linear phase across subcarriers common to all antennas (packet detection
delay), automatic gain control in steps, and the chip's own quirks. RSSI is the received power
with a little jitter, and packets are lost below the sensitivity, at random, and in bursts
(a Gilbert-Elliott chain).
"""

from dataclasses import dataclass

import numpy as np

from wais_ros.core.subcarriers import SUBCARRIER_SPACING_HZ, n_raw_bins, used_bins, used_subcarriers
from wais_ros.tools.sim.scenario import RadioSpec

#: RMS magnitude the AGC aims the CSI values at (the order of Nexmon's raw values).
AGC_TARGET_AMPLITUDE = 300.0


def hardware_phase_offsets(
    hardware_seed: int | None, channel: int, bw_mhz: int, n_rx: int
) -> np.ndarray:
    """``(n_used_sub, n_rx)`` unit phasors: measured CSI = offset * true CSI.

    A constant, a slope and a curvature per antenna over the band, drawn from the radio's own
    seed and the channel (never from a run seed), so every recording of this radio on this
    channel shares them. A calibrated radio (seed None) has none.
    """
    n_sub = len(used_subcarriers(bw_mhz))
    if hardware_seed is None:
        return np.ones((n_sub, n_rx), dtype=np.complex128)
    rng = np.random.default_rng([int(hardware_seed), int(channel), int(bw_mhz), n_rx])
    x = used_subcarriers(bw_mhz) / float(np.max(used_subcarriers(bw_mhz)))
    constant = rng.uniform(-np.pi, np.pi, n_rx)
    slope = rng.normal(0.0, 0.8, n_rx)
    curve = rng.normal(0.0, 0.3, n_rx)
    phase = constant + slope * x[:, None] + curve * (x[:, None] ** 2 - 1.0 / 3.0)
    offsets: np.ndarray = np.exp(1j * phase)
    return offsets


def noise_floor_dbm(bw_mhz: int, noise_figure_db: float) -> float:
    """Thermal noise over the band: ``-174 dBm/Hz + 10 log10(B) + NF``."""
    return -174.0 + 10.0 * float(np.log10(bw_mhz * 1e6)) + noise_figure_db


def apply_chip_quirks(raw: np.ndarray, bw_mhz: int, chip_quirks: str) -> np.ndarray:
    """What a bcm4366c0 does to the raw bins (the inverse of WiROS' empirical corrections).

    WiROS multiplies raw bins ``[:64]`` by -1 (80 MHz) or -1j (40 MHz) and replaces the used
    subcarrier +2 by +3 at 80 MHz, so the chip rotates those bins and garbles subcarrier +2.
    ``raw`` is ``(F, n_raw, n_rx, n_tx)``, modified in place and returned.
    """
    if chip_quirks == "none":
        return raw
    if bw_mhz == 80:
        raw[:, :64] *= -1.0
        plus2 = n_raw_bins(80) // 2 + 2
        raw[:, plus2] = raw[:, plus2] * np.exp(1j * np.pi / 2) * 0.5
    elif bw_mhz == 40:
        raw[:, :64] *= 1j
    return raw


@dataclass
class Reception:
    """What the receiver made of a batch of packets."""

    #: (F,) whether each packet was received
    received: np.ndarray
    #: (F,) integer RSSI in dBm (meaningful where received)
    rssi: np.ndarray
    #: (F, n_raw, n_rx, 1) raw fft-shifted bins as the chip reports them
    raw_csi: np.ndarray


class Receiver:
    """One radio receiving one AP's packets in time order (the burst state carries over)."""

    def __init__(
        self, radio: RadioSpec, channel: int, bw_mhz: int, n_rx: int, rng: np.random.Generator
    ) -> None:
        self.radio = radio
        self.bw = bw_mhz
        self.rng = rng
        self.offsets = hardware_phase_offsets(radio.hardware_seed, channel, bw_mhz, n_rx)
        self.noise_mw = 10.0 ** (noise_floor_dbm(bw_mhz, radio.noise_figure_db) / 10.0)
        self.subcarriers = used_subcarriers(bw_mhz)
        self.in_burst = False

    def _losses(self, n: int) -> np.ndarray:
        """Gilbert-Elliott burst losses plus independent random losses, in packet order."""
        lost: np.ndarray = self.rng.random(n) < self.radio.random_loss
        draws = self.rng.random(n)
        for i in range(n):
            if self.in_burst:
                self.in_burst = draws[i] >= self.radio.burst_exit
            else:
                self.in_burst = draws[i] < self.radio.burst_enter
            lost[i] |= self.in_burst
        return lost

    def receive(self, response: np.ndarray) -> Reception:
        """Receiver effects on ``(F, n_used, n_rx)`` channel responses in sqrt(mW)."""
        n_frames: int
        n_frames, n_sub, n_rx = response.shape
        rng = self.rng
        power_mw = np.mean(np.abs(response) ** 2, axis=(1, 2))
        rx_dbm = 10.0 * np.log10(np.maximum(power_mw, 1e-30))
        rssi = np.round(rx_dbm + rng.normal(0.0, self.radio.rssi_jitter_db, n_frames))
        received = (rx_dbm >= self.radio.sensitivity_dbm) & ~self._losses(n_frames)

        noise = rng.standard_normal((n_frames, n_sub, n_rx, 2)) @ np.array([1.0, 1j])
        csi = (response + np.sqrt(self.noise_mw / 2.0) * noise) * self.offsets[None]
        cfo = rng.uniform(-np.pi, np.pi, n_frames)
        delay = rng.uniform(0.0, self.radio.detection_delay_ns * 1e-9, n_frames)
        detect = -2.0 * np.pi * SUBCARRIER_SPACING_HZ * delay[:, None] * self.subcarriers
        csi *= np.exp(1j * (cfo[:, None] + detect))[:, :, None]
        agc_db = 20.0 * np.log10(AGC_TARGET_AMPLITUDE) - rx_dbm
        if self.radio.agc_step_db > 0:
            agc_db = np.round(agc_db / self.radio.agc_step_db) * self.radio.agc_step_db
        csi *= (10.0 ** (agc_db / 20.0))[:, None, None]
        csi = np.round(csi.real) + 1j * np.round(csi.imag)

        raw = np.zeros((n_frames, n_raw_bins(self.bw), n_rx, 1), dtype=np.complex128)
        raw[:, used_bins(self.bw)] = csi[..., None]
        apply_chip_quirks(raw, self.bw, self.radio.chip_quirks)
        return Reception(received=received, rssi=rssi.astype(np.int64), raw_csi=raw)
