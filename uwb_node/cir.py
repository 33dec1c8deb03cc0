"""CIR processing: the first path (leading edge), the reflections after it, a range sigma.

The UWB paper (Sections III-A, IV-A) reads two things from a DW1000 channel impulse response:
the direct path's time of arrival and the reflected paths' delays after it, whose time
difference x c is each reflection's excess path length (what locates the walls). Plain numpy,
no rclpy. The CIR is complex, tap 0 first (``cir_real + 1j * cir_imag`` of ``rf_msgs/UwbCir``).

Noise: the taps are mostly noise (a DW1000 accumulator holds ~1016 taps, the paths fill a few
tens), so the noise amplitude comes from the median tap magnitude, robust to the paths in it.
A pulse has side lobes (the 802.15.4a reference pulse's first ones are 19 dB down, 2.7 taps
out): a peak ``side_lobe_db`` or more under a stronger one within ``side_lobe_taps`` is not a
path. The first path is the earliest peak above ``threshold_sigma`` noise amplitudes within
``search_back`` taps before the strongest one (in NLOS the strongest path comes late).
Reflections are the later peaks above the threshold and no weaker than ``min_reflection_db``
below the first path. Sub-tap figures come from the CIR interpolated to 1/16 tap (band-limited,
windowed sinc): each peak's position and height, and the first path's leading edge, where the
rising magnitude crosses half its peak's height, which is where the DW1000's own first-path
index (``FP_INDEX``, the logs' ``HLP``) sits. A reflection's index is its peak shifted by the
first path's rise time (peak minus edge), so index differences are delays between the paths.
"""

import math
from dataclasses import dataclass

import numpy as np

from wais_ros.core.config import param

C = 299792458.0
#: the DW1000's CIR sample period: half a 499.2 MHz chip clock period (~1.0016 ns)
DW1000_SAMPLE_PERIOD_S = 1.0 / (2.0 * 499.2e6)
#: median |h| of complex Gaussian noise is sqrt(ln 2) x its RMS amplitude (Rayleigh)
_RAYLEIGH_MEDIAN = float(np.sqrt(np.log(2.0)))


@dataclass
class CirConfig:
    """How paths are picked out of a CIR (also uwb_node's parameters: ``UwbConfig`` extends it)."""

    threshold_sigma: float = param(
        6.0, "CIR: a path must exceed this many noise RMS amplitudes (the noise floor)"
    )
    search_back: int = param(
        60, "CIR: taps before the strongest peak searched for an earlier first path"
    )
    min_reflection_db: float = param(
        -20.0, "CIR: weakest reflection kept, dB relative to the first path"
    )
    side_lobe_db: float = param(
        -16.0, "CIR: a peak this many dB or more under a stronger one near it is its side lobe"
    )
    side_lobe_taps: float = param(4.0, "CIR: how far (taps) a pulse's side lobes reach")
    max_reflections: int = param(8, "CIR: strongest reflections kept per CIR")
    max_excess_m: float = param(30.0, "CIR: reflections searched up to this excess length")
    bandwidth_hz: float = param(
        499.2e6, "CIR: signal bandwidth for the SNR-based range sigma (DW1000 channel 2: 499.2 MHz)"
    )
    sigma_floor_m: float = param(
        0.05, "CIR: range sigma at infinite SNR (clock and antenna-delay errors)"
    )


#: the defaults (``analyse_cir``'s when no config is given)
DEFAULT_CIR_CONFIG = CirConfig()


@dataclass(frozen=True)
class CirPaths:
    """The paths found in one CIR."""

    first_path_index: float
    reflection_index: np.ndarray
    reflection_excess_m: np.ndarray
    reflection_power_db: np.ndarray
    snr_db: float
    range_sigma_m: float


def range_sigma(snr_db: float, config: CirConfig) -> float:
    """1-sigma range error from the first path's SNR: the time-of-arrival bound plus a floor.

    Cramer-Rao: sigma_t = 1 / (2 pi B sqrt(2 SNR)) for a pulse of RMS bandwidth ~B.
    """
    snr = 10.0 ** (snr_db / 10.0)
    toa_m = C / (2.0 * math.pi * config.bandwidth_hz * math.sqrt(2.0 * snr))
    return math.hypot(config.sigma_floor_m, toa_m)


def analyse_cir(
    cir: np.ndarray, sample_period_s: float, config: CirConfig = DEFAULT_CIR_CONFIG
) -> CirPaths | None:
    """The first path and reflections of a complex CIR; None when no path clears the noise.

    Returns None (the caller counts a drop) for a CIR too short, not finite, all zero, or with
    no peak above the threshold.
    """
    cir = np.asarray(cir)
    if cir.ndim != 1 or cir.size < 3:
        return None
    magnitude = np.abs(cir).astype(np.float64, copy=False)
    middle = magnitude.size // 2
    # The (upper) median: a partition is cheaper than a sort; NaN/inf taps poison it and stop here.
    noise_rms = float(np.partition(magnitude, middle)[middle]) / _RAYLEIGH_MEDIAN
    if not 0.0 < noise_rms < math.inf or not math.isfinite(float(magnitude.sum())):
        return None
    threshold = config.threshold_sigma * noise_rms
    # Local maxima above the threshold (the end taps have no two neighbours); two of them are
    # at least two taps apart.
    inner = magnitude[1:-1]
    is_peak = (inner > threshold) & (inner >= magnitude[:-2]) & (inner > magnitude[2:])
    peaks = np.flatnonzero(is_peak) + 1
    if peaks.size > 1:
        peaks = peaks[~_side_lobes(peaks, magnitude[peaks], config)]
    if peaks.size == 0:
        return None
    strongest = int(peaks[np.argmax(magnitude[peaks])])
    first_at = int(np.searchsorted(peaks, strongest - config.search_back))
    first = int(peaks[first_at])
    tap_m = sample_period_s * C
    later = peaks[
        first_at + 1 : np.searchsorted(peaks, first + config.max_excess_m / tap_m, "right")
    ]
    weakest = magnitude[first] * 10.0 ** (config.min_reflection_db / 20.0)
    later = later[magnitude[later] >= weakest]
    if later.size > config.max_reflections:
        strongest_first = np.argsort(-magnitude[later], kind="stable")
        later = np.sort(later[strongest_first[: config.max_reflections]])

    # Zero taps beyond both ends, so that the interpolation kernel fits around every peak.
    padded = np.concatenate((_PAD, cir, _PAD))
    shift = _PAD.size
    position, height = _fine_peaks(padded, np.concatenate(([first], later)) + shift)
    position -= shift
    edge = _leading_edge(padded, first + shift, 0.5 * height[0])
    if edge is None:  # no half-height point within EDGE_BACK taps: search the taps
        edge = _rising_edge(magnitude, first, 0.5 * height[0])
    else:
        edge -= shift
    # Reflections on the first path's (leading-edge) scale: peak differences are delays.
    index = position[1:] - (position[0] - edge)
    # Two peaks whose interpolated maxima met are one path: strictly ascending, after the first.
    ascending = index > np.maximum.accumulate(np.concatenate(([edge], index[:-1])))
    index, reflected = index[ascending], height[1:][ascending]
    first_power = float(height[0]) ** 2
    snr_db = 10.0 * math.log10(first_power / noise_rms**2)
    return CirPaths(
        first_path_index=edge,
        reflection_index=index,
        reflection_excess_m=(index - edge) * tap_m,
        reflection_power_db=20.0 * np.log10(reflected / height[0]),
        snr_db=snr_db,
        range_sigma_m=range_sigma(snr_db, config),
    )


def _side_lobes(peaks: np.ndarray, height: np.ndarray, config: CirConfig) -> np.ndarray:
    """Which peaks are side lobes: within ``side_lobe_taps`` of a peak ``side_lobe_db`` higher."""
    near = np.abs(peaks[:, None] - peaks[None, :]) <= config.side_lobe_taps
    louder = height[None, :] * 10.0 ** (config.side_lobe_db / 20.0) > height[:, None]
    lobes: np.ndarray = np.any(near & louder, axis=1)
    return lobes


#: the CIR is interpolated to 1/UPSAMPLE tap by a Hann-windowed sinc of KERNEL_HALF taps a side
#: (the DW1000 samples its ~900 MHz pulse about twice over, so band-limited interpolation holds):
#: within a tap of each peak for its position and height, and from EDGE_BACK taps before the
#: first peak for its leading edge
UPSAMPLE = 16
KERNEL_HALF = 8
EDGE_BACK = 4
_PAD = np.zeros(KERNEL_HALF + 1 + EDGE_BACK, dtype=np.complex128)


def _kernel(fine: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """Interpolation weights: rows the fine points, columns the taps (both relative)."""
    offset = fine[:, None] - taps[None, :]
    window = np.where(
        np.abs(offset) < KERNEL_HALF, 0.5 + 0.5 * np.cos(np.pi * offset / KERNEL_HALF), 0.0
    )
    weights: np.ndarray = np.sinc(offset) * window
    return weights


_PEAK_FINE = np.arange(-UPSAMPLE, UPSAMPLE + 1) / UPSAMPLE
_PEAK_TAPS = np.arange(-KERNEL_HALF - 1, KERNEL_HALF + 2)
_PEAK_KERNEL = _kernel(_PEAK_FINE, _PEAK_TAPS).T  # (taps, fine)
_EDGE_FINE = np.arange(-EDGE_BACK * UPSAMPLE, UPSAMPLE + 1) / UPSAMPLE
_EDGE_TAPS = np.arange(-EDGE_BACK - KERNEL_HALF, KERNEL_HALF + 2)
_EDGE_KERNEL = _kernel(_EDGE_FINE, _EDGE_TAPS)  # (fine, taps)


def _fine_peaks(cir: np.ndarray, peaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-tap position and height of each peak: the interpolated maximum within a tap of it,
    refined by a parabola through the fine points around it."""
    fine = np.abs(cir[peaks[:, None] + _PEAK_TAPS[None, :]] @ _PEAK_KERNEL)
    rows = np.arange(peaks.size)
    j = np.minimum(np.maximum(np.argmax(fine, axis=1), 1), 2 * UPSAMPLE - 1)
    left, centre, right = fine[rows, j - 1], fine[rows, j], fine[rows, j + 1]
    curvature = np.minimum(left - 2.0 * centre + right, -1e-300)  # <= 0 at a maximum
    offset = np.minimum(np.maximum(0.5 * (left - right) / curvature, -0.5), 0.5)
    position = peaks + (j + offset - UPSAMPLE) / UPSAMPLE
    return position, centre - 0.25 * (left - right) * offset


def _leading_edge(cir: np.ndarray, peak: int, level: float) -> float | None:
    """Where the interpolated CIR last rises through ``level`` before ``peak`` (up to a tap
    after it), within EDGE_BACK taps; None when it is above ``level`` all that way."""
    fine = np.abs(_EDGE_KERNEL @ cir[peak + _EDGE_TAPS[0] : peak + _EDGE_TAPS[-1] + 1])
    top = int(np.argmax(fine))
    below = np.flatnonzero(fine[: top + 1] < level)
    if below.size == 0:
        return None
    j = int(below[-1])
    low, high = float(fine[j]), float(fine[j + 1])
    return peak - EDGE_BACK + (j + (level - low) / (high - low)) / UPSAMPLE


def _rising_edge(magnitude: np.ndarray, peak: int, level: float) -> float:
    """Where ``magnitude`` last rises through ``level`` before ``peak``, between two taps."""
    below = np.flatnonzero(magnitude[: peak + 1] < level)
    if below.size == 0:
        return float(peak)
    k = int(below[-1])
    low, high = float(magnitude[k]), float(magnitude[k + 1])
    return k + (level - low) / (high - low)
