"""SpotFi (Kotaru et al., SIGCOMM 2015): joint AoA-ToF MUSIC with direct-path clustering.

Per packet: remove the detection delay (the phase slope common to all antennas), stack the CSI
of a uniform comb of subcarriers into the smoothed matrix (sliding groups of ``n_smooth``
subcarriers over all antennas; the antennas of a square array are not shift-invariant, so only
the subcarriers are smoothed), find its signal subspace, and the peaks of the 2D pseudo-spectrum
``1 / (||a||^2 - ||E_s^H a(theta, tau)||^2)`` with ``a = a(theta) (x) [1, w, .., w^(n-1)]``,
``w = exp(-j 2 pi d_f tau)``. Over a window the peaks are clustered; the direct path is the
cluster SpotFi's likelihood ranks first: many members, tight in angle and delay, short delay.
Slow by nature (a 2D spectrum per packet); WiROS's version of this is broken, this one works.
"""

from functools import cache

import numpy as np

from processing_node.algorithm import Arrival, BearingAlgorithm
from processing_node.band import Band
from processing_node.csi_math import (
    packet_covariance,
    principal_vector,
    remove_common_delay,
    signal_paths,
)
from processing_node.search import BearingSearch
from wais_ros.core.array_geometry import steering_vector
from wais_ros.core.subcarriers import SUBCARRIER_SPACING_HZ

#: subcarriers per smoothing group
N_SMOOTH = 16
#: searched delays relative to the sanitised mean, seconds
TAU_RANGE_S = (-100e-9, 300e-9)
TAU_STEP_S = 4e-9
#: pseudo-spectrum peaks kept per packet
PEAKS_PER_PACKET = 4
#: clustering scale: peaks closer than this (angle radians ~ delay / TAU_SCALE) join
CLUSTER_DISTANCE = 0.25
TAU_SCALE_S = 50e-9

#: one packet's pseudo-spectrum peaks ``(theta, tau)`` and its spatial covariance
PacketFeature = tuple[list[tuple[float, float]], np.ndarray]


@cache
def uniform_comb(subcarriers: tuple[int, ...]) -> tuple[np.ndarray, int]:
    """Indices (into ``subcarriers``) of the widest uniform comb of used subcarriers, and its
    step in subcarriers (smoothing needs equal spacing; pilots and DC leave gaps)."""
    used = set(subcarriers)
    best: tuple[int, int, list[int]] = (0, 0, [])
    lo, hi = min(subcarriers), max(subcarriers)
    for step in (1, 2, 3, 4, 6, 8):
        for offset in range(step):
            run: list[int] = []
            for k in range(lo + offset, hi + 1, step):
                if k in used:
                    run.append(k)
                    span = (len(run) - 1) * step
                    if span > best[0]:
                        best = (span, step, list(run))
                else:
                    run = []
    index = {k: i for i, k in enumerate(subcarriers)}
    return np.array([index[k] for k in best[2]]), best[1]


class SpotFi(BearingAlgorithm):
    """Super-resolution AoA-ToF with SpotFi's direct-path selection."""

    name = "spotfi"

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        super().__init__(positions, search)
        self.taus = np.arange(TAU_RANGE_S[0], TAU_RANGE_S[1] + TAU_STEP_S / 2, TAU_STEP_S)
        self._steering: dict[tuple[float, int], tuple[np.ndarray, np.ndarray]] = {}

    def _grids(self, freq_hz: float, step: int) -> tuple[np.ndarray, np.ndarray]:
        key = (freq_hz, step)
        if key not in self._steering:
            angle = steering_vector(self.positions, self.search.coarse, freq_hz)  # (T, M)
            spacing = step * SUBCARRIER_SPACING_HZ
            delay = np.exp(-2j * np.pi * spacing * np.outer(np.arange(N_SMOOTH), self.taus))
            self._steering[key] = (angle, delay)
        return self._steering[key]

    def features(self, csi: np.ndarray, band: Band) -> list[PacketFeature]:
        """Per packet of ``(F, n_sub, n_rx, n_tx)``, once: its pseudo-spectrum peaks
        ``(theta, tau)`` and its covariance."""
        return [self._packet(packet, band) for packet in csi]

    def _packet(self, csi: np.ndarray, band: Band) -> PacketFeature:
        comb, step = uniform_comb(tuple(int(k) for k in band.subcarriers))
        clean = remove_common_delay(csi, band.subcarriers)[comb]  # (n_comb, n_rx, n_tx)
        n_comb, n_rx, n_tx = clean.shape
        groups = n_comb - N_SMOOTH + 1
        # smoothed matrix: rows (antenna, subcarrier in group), columns (group, stream)
        rows = np.stack([clean[g : g + N_SMOOTH] for g in range(groups)], axis=-1)
        smoothed = rows.transpose(1, 0, 3, 2).reshape(n_rx * N_SMOOTH, groups * n_tx)
        u, s, _ = np.linalg.svd(smoothed, full_matrices=False)
        power = s**2
        k = signal_paths(power)
        signal = u[:, :k].reshape(n_rx, N_SMOOTH, k)
        angle, delay = self._grids(band.centre_hz, step)
        # |E_s^H (a_theta (x) w_tau)|^2 = sum_k |a_theta^H S_k w_tau|^2 (Kronecker structure)
        projected = np.einsum("tm,mnk->tnk", angle.conj(), signal)
        energy = np.abs(np.einsum("tnk,nd->tdk", projected, delay.conj())) ** 2
        norm = self.positions.shape[0] * N_SMOOTH
        spectrum = 1.0 / np.maximum(norm - energy.sum(axis=-1), 1e-9 * norm)
        peaks = _peaks(spectrum, self.search.coarse, self.taus, self.search.full_circle)
        return peaks, packet_covariance(csi)

    def bearing(self, features: list[PacketFeature], band: Band) -> Arrival:
        peaks = np.array([p for packet_peaks, _ in features for p in packet_peaks])
        share = principal_vector(np.sum([cov for _, cov in features], axis=0))[1]
        return Arrival(_direct_path(peaks, len(features)), share)


def _peaks(
    spectrum: np.ndarray, thetas: np.ndarray, taus: np.ndarray, wrap: bool
) -> list[tuple[float, float]]:
    """The strongest local maxima of a (theta, tau) spectrum."""
    from scipy.ndimage import maximum_filter  # here: scipy costs ~35 MB in nodes not using SpotFi

    mode = ("wrap", "nearest") if wrap else ("nearest", "nearest")
    local = spectrum == maximum_filter(spectrum, size=3, mode=mode)
    i, j = np.nonzero(local)
    order = np.argsort(spectrum[i, j])[::-1][:PEAKS_PER_PACKET]
    return [(float(thetas[i[o]]), float(taus[j[o]])) for o in order]


def _direct_path(peaks: np.ndarray, n_packets: int) -> float:
    """Circular mean bearing of the cluster SpotFi's likelihood ranks first."""
    if len(peaks) == 1:
        return float(peaks[0, 0])
    from scipy.cluster.hierarchy import fcluster, linkage  # here: see _peaks

    points = np.column_stack([np.cos(peaks[:, 0]), np.sin(peaks[:, 0]), peaks[:, 1] / TAU_SCALE_S])
    labels = fcluster(linkage(points, method="average"), CLUSTER_DISTANCE, criterion="distance")
    best, best_score = 0.0, -np.inf
    for label in np.unique(labels):
        members = peaks[labels == label]
        mean = np.angle(np.mean(np.exp(1j * members[:, 0])))
        spread = np.abs(np.angle(np.exp(1j * (members[:, 0] - mean))))
        score = (
            len(members) / n_packets
            - float(np.std(spread))
            - float(np.std(members[:, 1])) / TAU_SCALE_S
            - float(np.mean(members[:, 1])) / (TAU_RANGE_S[1] - TAU_RANGE_S[0])
        )
        if score > best_score:
            best, best_score = float(mean), score
    return best
