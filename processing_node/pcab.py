"""PCAB, the WAIS paper's bearing estimator (Section 5.1, Eq. 3-5).

The principal eigenvector of the spatial covariance summed over subcarriers and the packets of
a window is the strongest, steadiest arrival: reflections change from packet to packet as the
robot moves, the direct path does not. Its bearing is the steering vector it matches best,
``theta* = argmax_theta |a(theta)^H U|`` (Eq. 4, with Eq. 5's steering for any planar array),
searched coarse-to-fine. Only the antenna domain is used, so the cost per packet is one small
matrix product, and the windows of a batch are solved together.

The paper ignores elevation; we measure it too. A plane wave arriving ``phi`` above the plane of
a planar array gives Eq. 5's phases scaled by ``cos(phi)``, so at the found azimuth the best
``u = cos(phi)`` in [0, 1] is the elevation (a planar array cannot tell above from below). Its
error follows from the azimuth's: the same phase noise moves ``u`` by ``sigma_aoa * u``, so
``sigma_phi = sigma_aoa / tan(phi)``: useless near the horizon, good for an AP overhead. Against
a known AP height it observes range, hence the map's scale (azimuths alone are scale-free). The
azimuth is still searched on the horizon, which costs 0.1 deg at 45 deg elevation, 1 deg at 60.
"""

import numpy as np

from processing_node.algorithm import Arrival, BearingAlgorithm
from processing_node.band import Band
from processing_node.csi_math import packet_covariances
from processing_node.search import BearingSearch
from wais_ros.core.array_geometry import is_linear, steering_vector

#: grid of u = cos(elevation) searched at the found azimuth (then refined by a parabola)
ELEVATION_COSINES = np.linspace(0.0, 1.0, 21)


class SteeringTable:
    """Steering vectors of the coarse and fine grids per centre frequency (computed once)."""

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        self.positions = positions
        self.search = search
        self._tables: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _table(self, freq_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        table = self._tables.get(freq_hz)
        if table is None:
            coarse = steering_vector(self.positions, self.search.coarse, freq_hz)
            fine = steering_vector(self.positions, self.search.fine, freq_hz)
            table = (coarse.conj().T.copy(), fine, fine.conj().transpose(0, 2, 1).copy())
            self._tables[freq_hz] = table
        return table

    def coarse_conj_t(self, freq_hz: float) -> np.ndarray:
        """``(n_rx, n_coarse)``: the conjugated coarse steering vectors as columns."""
        return self._table(freq_hz)[0]

    def coarse(self, freq_hz: float) -> np.ndarray:
        """``(n_coarse, n_rx)`` steering vectors of the coarse grid."""
        return self._table(freq_hz)[0].conj().T

    def fine(self, freq_hz: float) -> np.ndarray:
        """``(n_coarse, n_fine, n_rx)`` steering vectors of the fine grid around each coarse
        bearing."""
        return self._table(freq_hz)[1]

    def fine_conj_t(self, freq_hz: float) -> np.ndarray:
        """``(n_coarse, n_rx, n_fine)``: :meth:`fine` conjugated, antennas before bearings."""
        return self._table(freq_hz)[2]


def _power(values: np.ndarray) -> np.ndarray:
    power: np.ndarray = values.real**2 + values.imag**2
    return power


def best_matches(vectors: np.ndarray, table: SteeringTable, freq_hz: float) -> np.ndarray:
    """For each row of ``vectors`` ``(E, n_rx)``, the bearing whose steering vector matches it
    best (Eq. 4, on the squared match), coarse-to-fine."""
    coarse = _power(vectors @ table.coarse_conj_t(freq_hz))

    def fine_scores(index: np.ndarray) -> np.ndarray:
        products = table.fine_conj_t(freq_hz)[index] * vectors[:, :, None]  # (E, n_rx, n_fine)
        matches = products[:, 0]
        for antenna in range(1, products.shape[1]):  # numpy sums tiny complex axes slowly
            matches = matches + products[:, antenna]
        return _power(matches)

    return table.search.best(coarse, fine_scores)


def best_elevations(
    vectors: np.ndarray, aoa: np.ndarray, positions: np.ndarray, freq_hz: float
) -> np.ndarray:
    """The elevation (radians, [0, pi/2]) whose steering at azimuth ``aoa`` matches each row of
    ``vectors`` best: Eq. 4 over ``u = cos(elevation)`` (see the module docstring)."""
    u = ELEVATION_COSINES
    steering = steering_vector(positions, aoa[:, None], freq_hz * u)  # (E, n_u, n_rx)
    scores = _power(np.einsum("eur,er->eu", steering.conj(), vectors))
    best = np.clip(np.argmax(scores, axis=1), 1, u.size - 2)[:, None]
    left, mid, right = (np.take_along_axis(scores, best + k, axis=1)[:, 0] for k in (-1, 0, 1))
    curvature = left - 2.0 * mid + right  # negative at a peak
    shift = np.divide(0.5 * (left - right), curvature, out=np.zeros_like(mid), where=curvature < 0)
    refined = u[best[:, 0]] + np.clip(shift, -1.0, 1.0) * (u[1] - u[0])
    elevation: np.ndarray = np.arccos(np.clip(refined, 0.0, 1.0))
    return elevation


class Pcab(BearingAlgorithm):
    """Principal component analysis based bearing."""

    name = "pcab"

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        super().__init__(positions, search)
        self.table = SteeringTable(positions, search)
        self.planar = not is_linear(positions)

    def features(self, csi: np.ndarray, band: Band) -> np.ndarray:
        """Per packet: its unit-trace spatial covariance (all a window needs)."""
        return packet_covariances(csi)

    def bearings(self, windows: list[list[np.ndarray]], band: Band) -> list[Arrival]:
        """The arrival per window; confidence = largest eigenvalue / trace."""
        cov = np.stack([np.sum(window, axis=0) for window in windows])
        values, vectors = np.linalg.eigh(cov)  # ascending: the last is the largest
        share = values[:, -1] / values.sum(axis=1)
        principal = vectors[:, :, -1]
        aoa = best_matches(principal, self.table, band.centre_hz)
        elevation = (
            best_elevations(principal, aoa, self.positions, band.centre_hz)
            if self.planar
            else np.full(aoa.shape, np.nan)
        )
        return [
            Arrival(float(a), float(c), float(e))
            for a, c, e in zip(aoa, share, elevation, strict=True)
        ]
