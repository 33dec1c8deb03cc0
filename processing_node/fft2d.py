"""The 2D-FFT AoA-ToF profile WiROS and P2SLAM use: the baseline PCAB is measured against.

Per packet and stream, the profile ``P(theta, tau) = |sum_(m,n) conj(a_m(theta)) X[n, m]
exp(+j 2 pi f_n tau)|^2`` is a beamformer over antennas times an inverse FFT over the zero-filled
subcarriers (covering every delay, so a random packet-detection delay cannot push the peak off
the grid). The profiles of a window are summed (their delays differ, their angles do not) and
the strongest peak is the bearing, as WiROS picks it; the angle is then refined on the fine
grid at that peak's delay. The cost per packet grows with subcarriers x angles x delays.
"""

import numpy as np

from processing_node.algorithm import Arrival, BearingAlgorithm
from processing_node.band import Band
from processing_node.csi_math import packet_covariances, principal_vector
from processing_node.pcab import SteeringTable
from processing_node.search import BearingSearch

#: delay bins per raw bin: zero-padding of the inverse FFT over subcarriers
OVERSAMPLE = 2


class Fft2d(BearingAlgorithm):
    """2D-FFT (AoA x ToF) bearing."""

    name = "fft"

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        super().__init__(positions, search)
        self.table = SteeringTable(positions, search)

    def features(self, csi: np.ndarray, band: Band) -> list[np.ndarray]:
        """Per packet of ``(F, n_sub, n_rx, n_tx)``: its CSI, streams first."""
        return list(csi.transpose(0, 3, 1, 2))

    def bearing(self, features: list[np.ndarray], band: Band) -> Arrival:
        csi = np.concatenate(features, axis=0)  # (packets x streams, n_sub, n_rx)
        n_fft = OVERSAMPLE * band.n_raw
        slots = np.mod(band.subcarriers, n_fft)
        freq = band.centre_hz
        beams = csi @ self.table.coarse(freq).conj().T  # (P, n_sub, n_theta)
        grid = np.zeros((csi.shape[0], n_fft, beams.shape[2]), dtype=np.complex128)
        grid[:, slots, :] = beams
        profile = (np.abs(np.fft.ifft(grid, axis=1)) ** 2).sum(axis=0)  # (n_fft, n_theta)
        tau_bin, _ = np.unravel_index(int(np.argmax(profile)), profile.shape)
        focus = np.exp(2j * np.pi * tau_bin * slots / n_fft)

        def at_peak_delay(index: np.ndarray) -> np.ndarray:
            beam = csi @ self.table.fine(freq)[index[0]].conj().T  # (P, n_sub, n_fine)
            power: np.ndarray = (np.abs(np.einsum("pst,s->pt", beam, focus)) ** 2).sum(axis=0)
            return power[None]

        theta = float(self.search.best(profile[tau_bin][None], at_peak_delay)[0])
        cov = packet_covariances(np.stack(features).transpose(0, 2, 3, 1)).sum(axis=0)
        return Arrival(theta, principal_vector(cov)[1])
