"""What one (channel, bandwidth) pair means for the array: used bins, frequencies, aliasing."""

from dataclasses import dataclass
from functools import cache

import numpy as np

from wais_ros.core.array_geometry import steering_vector
from wais_ros.core.subcarriers import (
    centre_frequency_hz,
    n_raw_bins,
    subcarrier_frequencies_hz,
    supported_bandwidths,
    used_bins,
    used_subcarriers,
)


@dataclass(frozen=True, eq=False)
class Band:
    """The used subcarriers of one channel and bandwidth, as the algorithms need them.

    One object per (chan, bw) (:func:`band_of` is cached), compared and hashed by identity.
    """

    chan: int
    bw: int
    n_raw: int
    #: indices of the used subcarriers in the fft-shifted raw bins
    bins: np.ndarray
    #: subcarrier numbers (..., -2, 2, ...) of the used bins
    subcarriers: np.ndarray
    #: absolute frequency of each used subcarrier, Hz
    freqs_hz: np.ndarray
    centre_hz: float


@cache
def band_of(chan: int, bw: int) -> Band:
    """The :class:`Band` of a channel and bandwidth; ValueError for an unsupported bandwidth."""
    return Band(
        chan=chan,
        bw=bw,
        n_raw=n_raw_bins(bw),
        bins=used_bins(bw),
        subcarriers=used_subcarriers(bw),
        freqs_hz=subcarrier_frequencies_hz(chan, bw),
        centre_hz=centre_frequency_hz(chan),
    )


def n_used_to_bandwidth(n_used: int) -> int | None:
    """The bandwidth whose used-subcarrier count is ``n_used`` (234, 108, 50), else None."""
    for bw in supported_bandwidths():
        if used_subcarriers(bw).size == n_used:
            return bw
    return None


def aliased_bearings(
    positions: np.ndarray, freq_hz: float, thetas: np.ndarray, min_separation_deg: float = 15.0
) -> tuple[float, float] | None:
    """Two searched bearings the array cannot tell apart at ``freq_hz``, or None.

    Bearings whose steering vectors agree up to a common phase (normalised correlation above
    0.999) yet lie more than ``min_separation_deg`` apart alias: the array is too sparse for
    this frequency (a square of side lambda/2 along its axes, docs/FACTS.md section 3).
    """
    a = steering_vector(positions, thetas, freq_hz)
    corr = np.abs(a.conj() @ a.T) / positions.shape[0]
    gap = np.abs(np.angle(np.exp(1j * (thetas[:, None] - thetas[None, :]))))
    mask = (corr > 0.999) & (gap > np.radians(min_separation_deg))
    if not mask.any():
        return None
    i, j = np.argwhere(mask)[0]
    return float(thetas[i]), float(thetas[j])
