"""Phase calibration of the radio from CSI at known bearings (the WAIS paper, Section 5.2).

The receive chains add a fixed phase per antenna and subcarrier, ``X = offset (.) X_true``;
the compensation ``C`` makes ``C (.) X`` match the geometry again. Two stages, as the paper:

- coarse: the expected phases of the known bearing are suppressed, ``X_sup = X (.) conj(X_hat)``
  (here with each subcarrier's own frequency), each packet's detection delay removed, and the
  strongest component of all packets, ``U_0`` of ``SVD([flatten(X_sup_t)])``, gives
  ``Phi_coarse = angle(U_0)``;
- fine: Levenberg-Marquardt from ``Phi_coarse`` on the re-projection error of the known
  geometry: per subcarrier, the part of ``exp(-j Phi) (.) x_t`` the steering vector ``a(theta_t)``
  does not explain, ``sum_t ||P_perp(a_t) (exp(-j Phi) (.) x_t)||^2``. This cost is the
  quadratic form ``c^H Q c`` of ``c = exp(-j Phi)``, so it is accumulated packet by packet and
  the minimisation is small (n_rx - 1 phases per subcarrier; antenna 0 keeps the coarse phase,
  which no bearing can observe, so the result stays smooth across subcarriers).

The paper's robot drives a calibration path around a transmitter at a known position
(``wais calibrate``); the simple WiROS way, a static capture at one known bearing, is the same
solver with one bearing for every packet.
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse.linalg import svds

from processing_node.band import Band
from processing_node.config import ProcessingConfig
from processing_node.csi_math import remove_common_delay
from processing_node.preprocessing import FramePreparer, check_rx_chains
from processing_node.quirks import check_chip_quirks
from wais_ros.core.array_geometry import antenna_positions, steering_vector
from wais_ros.core.counters import Counters
from wais_ros.core.errors import ConfigError, WaisError
from wais_ros.core.measurements import CsiFrame

#: packets kept per radio and channel for the SVD (beyond it every other one is kept)
MAX_SNAPSHOTS = 6000


@dataclass
class CalibrationResult:
    """The compensation of one radio and channel, and how well it explains the data."""

    rx_id: str
    chan: int
    bw: int
    #: ``(n_used_sub, n_rx, 1)`` unit phasors, multiplied into the CSI (WiROS format)
    phasors: np.ndarray
    n_packets: int
    #: share of the CSI power the known bearings do not explain: raw, coarse, fine
    residual_raw: float
    residual_coarse: float
    residual_fine: float


@dataclass
class _Accumulator:
    band: Band
    #: rows: flattened bearing-suppressed, delay-free CSI of a packet (for the SVD)
    rows: list[np.ndarray] = field(default_factory=list)
    stride: int = 1
    seen: int = 0
    #: per subcarrier: sum_t diag(|x|^2) and sum_t conj(y) y^T with y = conj(a) (.) x
    power: np.ndarray | None = None
    cross: np.ndarray | None = None
    n_packets: int = 0


class PhaseCalibrator:
    """Collects packets with their true bearing; :meth:`solve` gives the compensation."""

    def __init__(self, config: ProcessingConfig) -> None:
        try:
            self.positions = antenna_positions(config.rx_position)
        except ValueError as exc:
            raise ConfigError(f"parameter 'rx_position': {exc}") from None
        check_chip_quirks(config.chip_quirks)
        self.rssi_threshold = config.rssi_threshold
        self.counters = Counters("calibration")
        self.preparer = FramePreparer(
            self.positions.shape[0],
            config.chip_quirks,
            {},
            "",
            config.dead_antenna_db,
            False,
            check_rx_chains(config.rx_chains, self.positions.shape[0]),
        )
        self._acc: dict[tuple[str, int, int], _Accumulator] = {}

    def add(self, frame: CsiFrame, bearing: float) -> bool:
        """Use one frame whose true bearing (radio frame, radians) is known; False if refused."""
        self.counters.count("frames")
        if frame.rssi < self.rssi_threshold:
            self.counters.count("below_rssi_threshold")
            return False
        refusal = self.preparer.check(frame)
        if refusal is None:
            route = self.preparer.route(frame)
            batch = self.preparer.prepare(route, frame.csi[None])
            refusal = batch.refusals[0]
        if refusal is not None:
            self.counters.drop(refusal)
            return False
        band = route.band
        acc = self._acc.setdefault((frame.rx_id, frame.chan, frame.bw), _Accumulator(band))
        a = steering_vector(self.positions, bearing, band.freqs_hz)  # (n_sub, n_rx)
        for stream in np.flatnonzero(batch.csi[0].any(axis=(0, 1))):
            x = batch.csi[0, :, :, stream]
            x = x / np.linalg.norm(x)
            self._accumulate(acc, x, a)
        self.counters.count("frames_used")
        return True

    def _accumulate(self, acc: _Accumulator, x: np.ndarray, a: np.ndarray) -> None:
        y = a.conj() * x
        if acc.power is None:
            acc.power = np.zeros(x.shape)
            acc.cross = np.zeros((x.shape[0], x.shape[1], x.shape[1]), dtype=np.complex128)
        acc.power += np.abs(x) ** 2
        acc.cross += y.conj()[:, :, None] * y[:, None, :]
        acc.n_packets += 1
        if acc.seen % acc.stride == 0:
            clean = remove_common_delay(y[:, :, None], acc.band.subcarriers)[:, :, 0]
            acc.rows.append(clean.reshape(-1).astype(np.complex64))
            if len(acc.rows) >= MAX_SNAPSHOTS:
                acc.rows = acc.rows[::2]
                acc.stride *= 2
        acc.seen += 1

    def solve(self, min_packets: int = 20) -> list[CalibrationResult]:
        """The compensation of every radio and channel with at least ``min_packets`` packets."""
        results = []
        for (rx_id, chan, bw), acc in sorted(self._acc.items()):
            if acc.n_packets < min_packets:
                raise WaisError(
                    f"radio '{rx_id}' channel {chan}: only {acc.n_packets} usable packets "
                    f"(need {min_packets}); record longer or closer to the transmitter"
                )
            results.append(self._solve_one(rx_id, chan, bw, acc))
        return results

    def _solve_one(self, rx_id: str, chan: int, bw: int, acc: _Accumulator) -> CalibrationResult:
        assert acc.power is not None and acc.cross is not None, "solved only with packets"
        n_sub, n_rx = acc.power.shape
        rows = np.array(acc.rows, dtype=np.complex128)
        if rows.shape[0] >= 2:
            vh = svds(rows, k=1, rng=np.random.default_rng(0))[2]
            principal = vh[0]
        else:
            principal = rows[0]
        phi_coarse = np.angle(principal.reshape(n_sub, n_rx))
        # Q_n = sum_t diag(|x|^2) - conj(y) y^T / n_rx: cost c^H Q_n c of c = exp(-j phi)
        q = -acc.cross / n_rx
        q[:, np.arange(n_rx), np.arange(n_rx)] += acc.power
        phi_fine = np.array([_refine(q[n], phi_coarse[n]) for n in range(n_sub)])
        total = float(acc.power.sum())
        return CalibrationResult(
            rx_id=rx_id,
            chan=chan,
            bw=bw,
            phasors=np.exp(-1j * phi_fine)[:, :, None],
            n_packets=acc.n_packets,
            residual_raw=_cost(q, np.zeros_like(phi_coarse)) / total,
            residual_coarse=_cost(q, phi_coarse) / total,
            residual_fine=_cost(q, phi_fine) / total,
        )


def _cost(q: np.ndarray, phi: np.ndarray) -> float:
    """``sum_n c_n^H Q_n c_n`` with ``c = exp(-j phi)``."""
    c = np.exp(-1j * phi)
    return float(np.einsum("nm,nmq,nq->", c.conj(), q, c).real)


def _refine(q: np.ndarray, phi0: np.ndarray) -> np.ndarray:
    """Levenberg-Marquardt on ``c^H Q c`` over the phases of antennas 1.. (antenna 0 fixed)."""
    values, vectors = np.linalg.eigh(q)
    root = np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.conj().T  # Q = root^H root

    def phasors(free: np.ndarray) -> np.ndarray:
        return np.exp(-1j * np.concatenate([phi0[:1], free]))

    def residual(free: np.ndarray) -> np.ndarray:
        r = root @ phasors(free)
        return np.concatenate([r.real, r.imag])

    def jacobian(free: np.ndarray) -> np.ndarray:
        d = -1j * root[:, 1:] * phasors(free)[1:]  # d r / d phi_k, k = 1..
        return np.concatenate([d.real, d.imag])

    fit = least_squares(residual, phi0[1:], jac=jacobian, method="lm", xtol=1e-10, ftol=1e-12)
    return np.concatenate([phi0[:1], fit.x])
