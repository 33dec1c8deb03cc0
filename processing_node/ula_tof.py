"""Joint AoA-ToF MUSIC for a uniform linear array, with SpotFi's smoothing over antennas.

SpotFi (Kotaru et al., SIGCOMM 2015, s.3.2) smooths a 3-antenna linear array over antennas AND
subcarriers: sub-arrays of ``n_rx - 1`` neighbouring antennas by ``n_smooth`` neighbouring
subcarriers, which is possible because a ULA is shift-invariant along its axis (processing_node.
spotfi smooths over subcarriers only, as square arrays need). With forward-backward averaging
this gives ``2 (n_sub - n_smooth + 1)`` snapshots per packet and stream, enough to resolve paths
that arrive from different bearings AND at different delays, which a spatial-only estimator
(PCAB, MUSIC on 3 antennas) merges into one biased bearing. The window's covariance is searched
on ``a(theta) (x) [1, w, .., w^(n-1)]``, ``w = exp(-j 2 pi d_f tau)``; the bearing is the
strongest of the pseudo-spectrum's peaks, by least-squares path power (on the muTrack captures
the strongest beat the earliest).

The comb must be uniform: subcarriers the band leaves out (DC, pilots) and bins a capture left
empty are interpolated from their neighbours, per antenna, after the detection delay is removed.
"""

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
from wais_ros.core.array_geometry import is_linear, steering_vector
from wais_ros.core.errors import ConfigError
from wais_ros.core.geometry import wrap_angle
from wais_ros.core.subcarriers import SUBCARRIER_SPACING_HZ

#: subcarriers per smoothing group, at most (half the comb when the comb is shorter)
MAX_SMOOTH = 28
#: searched delays relative to the sanitised mean delay, seconds
TAU_RANGE_S = (-150e-9, 250e-9)
TAU_STEP_S = 2e-9
#: relative spread of the antenna spacings accepted as uniform
SPACING_TOLERANCE = 0.02

#: one packet's smoothed covariance and its spatial covariance (for the confidence)
PacketFeature = tuple[np.ndarray, np.ndarray]


def array_order(positions: np.ndarray) -> np.ndarray:
    """The antennas' order along a uniform linear array; ConfigError for any other array."""
    if positions.shape[0] < 3 or not is_linear(positions, tol=1e-4):
        raise ConfigError("algo 'ula_tof' needs a linear array of at least 3 antennas")
    centred = positions - positions.mean(axis=0)
    axis = np.linalg.svd(centred)[2][0]
    along = centred @ axis
    order = np.argsort(along)
    gaps = np.diff(along[order])
    if gaps.min() <= 0.0 or np.ptp(gaps) > SPACING_TOLERANCE * gaps.mean():
        raise ConfigError(f"algo 'ula_tof' needs evenly spaced antennas, got gaps {gaps} m")
    return order


def uniform_csi(csi: np.ndarray, subcarriers: np.ndarray) -> np.ndarray:
    """``(n_sub, n_rx, n_tx)`` CSI on every subcarrier from the lowest used to the highest:
    missing and all-zero subcarriers interpolated linearly from their neighbours."""
    grid = np.arange(subcarriers.min(), subcarriers.max() + 1)
    present = np.abs(csi).sum(axis=(1, 2)) > 0.0
    known = subcarriers[present]
    flat = csi[present].reshape(known.size, -1)
    out = np.empty((grid.size, flat.shape[1]), dtype=np.complex128)
    for column in range(flat.shape[1]):
        out[:, column] = np.interp(grid, known, flat[:, column].real) + 1j * np.interp(
            grid, known, flat[:, column].imag
        )
    return out.reshape(grid.size, *csi.shape[1:])


class UlaTof(BearingAlgorithm):
    """Super-resolution AoA-ToF on a ULA; the strongest path's bearing."""

    name = "ula_tof"

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        super().__init__(positions, search)
        self.order = array_order(positions)
        self.sub_positions = positions[self.order[:-1]]
        self.taus = np.arange(TAU_RANGE_S[0], TAU_RANGE_S[1] + TAU_STEP_S / 2, TAU_STEP_S)
        self._delays: dict[int, np.ndarray] = {}

    def _delay(self, n_smooth: int) -> np.ndarray:
        if n_smooth not in self._delays:
            lags = np.arange(n_smooth) * SUBCARRIER_SPACING_HZ
            self._delays[n_smooth] = np.exp(-2j * np.pi * np.outer(lags, self.taus))
        return self._delays[n_smooth]

    def features(self, csi: np.ndarray, band: Band) -> list[PacketFeature]:
        """Per packet of ``(F, n_sub, n_rx, n_tx)``: its smoothed covariance, unit trace."""
        return [self._packet(packet, band) for packet in csi]

    def _packet(self, csi: np.ndarray, band: Band) -> PacketFeature:
        clean = uniform_csi(remove_common_delay(csi, band.subcarriers), band.subcarriers)
        clean = clean[:, self.order]
        n_sub, n_rx = clean.shape[:2]
        n_smooth = min(MAX_SMOOTH, n_sub // 2)
        # snapshot (antenna shift, subcarrier shift, stream): rows (antenna, subcarrier)
        windows = np.lib.stride_tricks.sliding_window_view(clean, (n_smooth, n_rx - 1), (0, 1))
        # antenna-major rows, as the steering a(theta) (x) w(tau) is laid out
        snapshots = windows.transpose(4, 3, 0, 1, 2).reshape((n_rx - 1) * n_smooth, -1)
        cov = snapshots @ snapshots.conj().T
        cov = cov + cov[::-1, ::-1].conj()  # forward-backward: J cov* J
        trace = float(np.trace(cov).real)
        return cov / (trace if trace > 0.0 else 1.0), packet_covariance(csi)

    def _spectrum(self, signal: np.ndarray, thetas: np.ndarray, freq_hz: float) -> np.ndarray:
        """Pseudo-spectrum ``(len(thetas), n_tau)``; ``signal`` is the signal subspace
        ``(n_rx - 1, n_smooth, k)``."""
        n_smooth = signal.shape[1]
        angle = steering_vector(self.sub_positions, thetas, freq_hz)  # (T, n_rx - 1)
        projected = np.einsum("ta,ask->kts", angle.conj(), signal) @ self._delay(n_smooth).conj()
        energy = np.sum(np.abs(projected) ** 2, axis=0)
        norm = self.sub_positions.shape[0] * n_smooth
        spectrum: np.ndarray = 1.0 / np.maximum(norm - energy, 1e-9 * norm)
        return spectrum

    def _strongest(
        self, cov: np.ndarray, spectrum: np.ndarray, freq_hz: float, n_paths: int
    ) -> tuple[int, int]:
        """The (bearing, delay) grid cell of the strongest of the spectrum's ``n_paths``
        highest local maxima: path powers by least squares on the covariance (a pseudo-
        spectrum's height is no power)."""
        from scipy.ndimage import maximum_filter  # here: as processing_node.spotfi

        local = spectrum == maximum_filter(spectrum, size=5, mode="nearest")
        i, j = np.nonzero(local)
        top = np.argsort(spectrum[i, j])[::-1][:n_paths]
        i, j = i[top], j[top]
        n_smooth = cov.shape[0] // self.sub_positions.shape[0]
        angle = steering_vector(self.sub_positions, self.search.coarse[i], freq_hz)
        delay = self._delay(n_smooth)[:, j]
        paths = (angle[:, :, None] * delay.T[:, None, :]).reshape(len(i), -1).T
        fit = np.linalg.pinv(paths)
        power = np.real(np.einsum("pi,ij,pj->p", fit, cov, fit.conj()))
        best = int(np.argmax(power))
        return int(i[best]), int(j[best])

    def bearing(self, features: list[PacketFeature], band: Band) -> Arrival:
        cov = np.sum([c for c, _ in features], axis=0)
        n_smooth = cov.shape[0] // (self.positions.shape[0] - 1)
        values, vectors = np.linalg.eigh(cov)
        k = signal_paths(values)
        signal = vectors[:, ::-1][:, :k].reshape(self.positions.shape[0] - 1, n_smooth, k)
        freq = band.centre_hz
        index, tau = self._strongest(cov, self._spectrum(signal, self.search.coarse, freq), freq, k)
        fine = self._spectrum(signal, self.search.fine[index], freq)[:, tau]
        theta = float(self.search.fine[index, int(np.argmax(fine))])
        share = principal_vector(np.sum([c for _, c in features], axis=0))[1]
        return Arrival(float(wrap_angle(theta)), share)
