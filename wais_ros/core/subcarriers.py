"""Wi-Fi OFDM subcarriers: which raw FFT bins carry CSI, and at what frequency (docs/FACTS.md s.3).

``Wifi`` messages carry ``n_sub = 3.2 * bw`` raw bins, fft-shifted (index 0 is the most negative
subcarrier); of those, WiROS uses the subcarriers below and leaves the others (guards, DC,
pilots) out.
"""

from functools import cache

import numpy as np

SPEED_OF_LIGHT = 299_792_458.0
SUBCARRIER_SPACING_HZ = 312_500.0

_EDGE_AND_EXCLUDED = {
    80: (122, {0, 1, 11, 39, 75, 103}),
    40: (58, {0, 1, 11, 25, 53}),
    20: (27, {0, 7, 21}),
}


def supported_bandwidths() -> tuple[int, ...]:
    """Bandwidths in MHz that have a subcarrier table."""
    return tuple(sorted(_EDGE_AND_EXCLUDED))


def n_raw_bins(bw_mhz: int) -> int:
    """Raw FFT bins of a frame of this bandwidth (64, 128, 256)."""
    return round(3.2 * _check(bw_mhz))


def _check(bw_mhz: int) -> int:
    if bw_mhz not in _EDGE_AND_EXCLUDED:
        raise ValueError(f"unsupported bandwidth {bw_mhz} MHz (supported: 20, 40, 80)")
    return bw_mhz


@cache
def used_subcarriers(bw_mhz: int) -> np.ndarray:
    """Subcarrier numbers (..., -2, 2, ...) WiROS uses at this bandwidth, ascending."""
    edge, excluded = _EDGE_AND_EXCLUDED[_check(bw_mhz)]
    numbers = [k for k in range(-edge, edge + 1) if abs(k) not in excluded]
    out = np.array(numbers, dtype=np.int64)
    out.setflags(write=False)
    return out


@cache
def used_bins(bw_mhz: int) -> np.ndarray:
    """Indices of the used subcarriers in the fft-shifted raw bins of a ``Wifi`` message."""
    out = used_subcarriers(bw_mhz) + n_raw_bins(bw_mhz) // 2
    out.setflags(write=False)
    return out


def centre_frequency_hz(channel: int) -> float:
    """Centre frequency of a Wi-Fi channel number: 5 GHz band, or 2.4 GHz for channels 1-14."""
    if 1 <= channel <= 13:
        return (2407.0 + 5.0 * channel) * 1e6
    if channel == 14:
        return 2484.0e6
    return (5000.0 + 5.0 * channel) * 1e6


def subcarrier_frequencies_hz(channel: int, bw_mhz: int) -> np.ndarray:
    """Absolute frequency of each used subcarrier."""
    return centre_frequency_hz(channel) + SUBCARRIER_SPACING_HZ * used_subcarriers(bw_mhz)
