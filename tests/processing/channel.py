"""CSI made from geometry for the processing tests: plane waves, reflections, receiver effects.

Written from the conventions of docs/FACTS.md section 3 independently of the code under test: a path
from bearing theta with delay tau reaches antenna m with the phase
``+2 pi f / c (x_m cos theta + y_m sin theta) - 2 pi f tau``.
"""

from dataclasses import dataclass

import numpy as np

from wais_ros.core.measurements import CsiFrame

C = 299_792_458.0
SPACING = 312_500.0
SQUARE = np.array([[0.0, 0.0], [0.0, 0.019], [-0.019, 0.0], [-0.019, 0.019]])
ULA = np.array([[0.0, 0.0], [0.0, -0.026], [0.0, -0.052], [0.0, -0.078]])
MAC = bytes([0x02, 0, 0, 0, 0, 1])
#: used-subcarrier tables of docs/FACTS.md section 3: (edge, excluded |k|)
TABLES = {80: (122, {0, 1, 11, 39, 75, 103}), 40: (58, {0, 1, 11, 25, 53}), 20: (27, {0, 7, 21})}


def used(bw: int) -> np.ndarray:
    edge, excluded = TABLES[bw]
    return np.array([k for k in range(-edge, edge + 1) if abs(k) not in excluded])


def freqs(chan: int, bw: int) -> np.ndarray:
    return (5000.0 + 5.0 * chan) * 1e6 + SPACING * used(bw)


@dataclass
class Path:
    theta: float
    delay_s: float
    gain: complex
    #: radians above the array's plane: a plane wave's in-plane phases shrink by its cosine
    elevation: float = 0.0


def hardware_offsets(n_rx: int, bw: int, seed: int = 7) -> np.ndarray:
    """Fixed per-antenna phases, smooth over the band: measured = offset * true."""
    rng = np.random.default_rng(seed)
    x = used(bw) / used(bw).max()
    phase = rng.uniform(-np.pi, np.pi, n_rx) + rng.normal(0, 0.6, n_rx) * x[:, None]
    return np.exp(1j * phase)


def channel(positions: np.ndarray, chan: int, bw: int, paths: list[Path]) -> np.ndarray:
    """``(n_used, n_rx)`` noiseless channel of a sum of plane waves."""
    f = freqs(chan, bw)[:, None]
    h = np.zeros((f.size, positions.shape[0]), dtype=np.complex128)
    for p in paths:
        along = positions[:, 0] * np.cos(p.theta) + positions[:, 1] * np.sin(p.theta)
        along = along * np.cos(p.elevation)
        h += p.gain * np.exp(2j * np.pi * f / C * along[None, :] - 2j * np.pi * f * p.delay_s)
    return h


def frame(
    h: np.ndarray,
    bw: int,
    rng: np.random.Generator,
    stamp_ns: int,
    snr_db: float = 25.0,
    offsets: np.ndarray | None = None,
    quirks: bool = False,
    n_tx: int = 1,
    chan: int = 42,
    rssi: int = -50,
    mac: bytes = MAC,
    rx_id: str = "radio",
) -> CsiFrame:
    """One received frame: noise, hardware offsets, CFO, detection delay, AGC, chip quirks,
    the used subcarriers placed in the fft-shifted raw bins, zeros elsewhere."""
    n_used, n_rx = h.shape
    power = np.mean(np.abs(h) ** 2)
    noise = rng.standard_normal((n_used, n_rx)) + 1j * rng.standard_normal((n_used, n_rx))
    x = h + np.sqrt(power / 10 ** (snr_db / 10) / 2) * noise
    if offsets is not None:
        x = x * offsets
    cfo = rng.uniform(-np.pi, np.pi)
    delay = rng.uniform(0, 200e-9)
    x = x * np.exp(1j * cfo - 2j * np.pi * SPACING * used(bw) * delay)[:, None]
    x = x * rng.uniform(50, 500) / np.sqrt(power)
    n_raw = round(3.2 * bw)
    raw = np.zeros((n_raw, n_rx, n_tx), dtype=np.complex128)
    raw[used(bw) + n_raw // 2, :, 0] = x
    if quirks and bw == 80:
        raw[:64] *= -1.0
        raw[n_raw // 2 + 2] *= 0.3j
    elif quirks and bw == 40:
        raw[:64] *= 1j
    return CsiFrame(
        stamp_ns=stamp_ns,
        txmac=mac,
        chan=chan,
        bw=bw,
        csi=raw,
        rssi=rssi,
        rx_id=rx_id,
        frame_id="wifi_radio",
    )


def moving_frames(
    theta: float,
    n: int,
    rng: np.random.Generator,
    positions: np.ndarray = SQUARE,
    bw: int = 80,
    chan: int = 42,
    reflections: int = 2,
    reflection_gain: float = 0.4,
    rate_hz: float = 10.0,
    t0_ns: int = 1_000_000_000,
    **kwargs,
) -> list[CsiFrame]:
    """Frames of a direct path at ``theta`` plus reflections whose bearing and delay change
    from packet to packet (a moving robot sees a reflector from ever new angles)."""
    out = []
    for i in range(n):
        paths = [Path(theta, 20e-9, 1.0)]
        for _ in range(reflections):
            paths.append(
                Path(
                    rng.uniform(-np.pi, np.pi),
                    rng.uniform(30e-9, 80e-9),
                    reflection_gain * np.exp(1j * rng.uniform(-np.pi, np.pi)),
                )
            )
        h = channel(positions, chan, bw, paths)
        out.append(frame(h, bw, rng, t0_ns + round(i * 1e9 / rate_hz), chan=chan, **kwargs))
    return out
