"""MUSIC on the spatial covariance: the classic subspace baseline (Schmidt 1986).

The same window covariance as PCAB, but the bearing is the steering vector most orthogonal to
the noise subspace, ``argmax 1 / ||E_n^H a(theta)||^2``. The signal subspace holds the
eigenvalues above a fraction of the largest (at most ``n_rx - 1`` paths); the highest peak is
taken as the direct path.
"""

import numpy as np

from processing_node.algorithm import Arrival, BearingAlgorithm
from processing_node.band import Band
from processing_node.csi_math import packet_covariances, signal_paths
from processing_node.pcab import SteeringTable
from processing_node.search import BearingSearch

#: eigenvalues at least this share of the largest count as signal paths (at most n_rx - 1)
SIGNAL_SHARE = 0.05


class Music(BearingAlgorithm):
    """Spatial MUSIC over a window of packets."""

    name = "music"

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        super().__init__(positions, search)
        self.table = SteeringTable(positions, search)
        self.n_rx = positions.shape[0]

    def features(self, csi: np.ndarray, band: Band) -> np.ndarray:
        return packet_covariances(csi)

    def bearing(self, features: list[np.ndarray], band: Band) -> Arrival:
        cov = np.sum(features, axis=0)
        values, vectors = np.linalg.eigh(cov)
        noise = vectors[:, : self.n_rx - signal_paths(values, SIGNAL_SHARE, self.n_rx - 1)]
        freq = band.centre_hz

        def pseudo_spectrum(a: np.ndarray) -> np.ndarray:
            spectrum: np.ndarray = 1.0 / (np.sum(np.abs(a.conj() @ noise) ** 2, axis=-1) + 1e-12)
            return spectrum

        theta = self.search.best(
            pseudo_spectrum(self.table.coarse(freq))[None],
            lambda index: pseudo_spectrum(self.table.fine(freq)[index]),
        )[0]
        return Arrival(float(theta), float(values[-1] / values.sum()))
