"""Empirical per-chip CSI corrections WiROS applies before use (docs/FACTS.md section 3).

The bcm4366c0 reports the lowest 64 raw bins of an 80 MHz frame negated and of a 40 MHz frame
multiplied by j; WiROS undoes this with ``csi[:64] *= -1`` and ``csi[:64] *= -1j``, and at
80 MHz it also replaces the garbled subcarrier +2 by its neighbour +3 (``csi[117] = csi[118]``
on the used subcarriers, WiROS ``pipeline_utils.extract_csi``). The factors are common to every
antenna of a subcarrier, so bearing-only methods (PCAB, MUSIC) do not see them; delay-based
ones (2D-FFT, SpotFi) do.
"""

import numpy as np

from processing_node.band import Band
from wais_ros.core.errors import ConfigError

#: chip -> {bandwidth MHz: (number of lowest raw bins, factor applied to them)}
_QUIRKS: dict[str, dict[int, tuple[int, complex]]] = {
    "none": {},
    "bcm4366c0": {80: (64, -1.0), 40: (64, -1.0j)},
}
#: chip -> {bandwidth MHz: (garbled subcarrier, the subcarrier whose value replaces it)}
_REPLACED: dict[str, dict[int, tuple[int, int]]] = {"none": {}, "bcm4366c0": {80: (2, 3)}}


def check_chip_quirks(name: str) -> str:
    """``name`` if it is a known chip_quirks value, else a ConfigError listing them."""
    if name not in _QUIRKS:
        raise ConfigError(f"chip_quirks must be one of {', '.join(sorted(_QUIRKS))}, got {name!r}")
    return name


def quirk_factors(name: str, band: Band) -> np.ndarray:
    """Complex factor per used subcarrier of ``band`` that undoes the chip's quirk."""
    factors = np.ones(band.bins.size, dtype=np.complex128)
    quirk = _QUIRKS[name].get(band.bw)
    if quirk is not None:
        n_low, factor = quirk
        factors[band.bins < n_low] = factor
    return factors


def quirk_bins(name: str, band: Band) -> np.ndarray:
    """Raw-bin index to read for each used subcarrier: ``band.bins`` with garbled subcarriers
    read from their replacement."""
    bins = np.array(band.bins)
    replaced = _REPLACED[name].get(band.bw)
    if replaced is not None:
        garbled, source = (np.flatnonzero(band.subcarriers == k)[0] for k in replaced)
        bins[garbled] = bins[source]
    return bins
