"""Small linear-algebra pieces the bearing algorithms and the calibration share."""

import numpy as np

#: the joint angle-delay estimators (spotfi, ula_tof): eigenvalues at least this share of the
#: largest count as signal paths, at most MAX_PATHS of them
SIGNAL_SHARE = 0.03
MAX_PATHS = 6


def signal_paths(values: np.ndarray, share: float = SIGNAL_SHARE, most: int = MAX_PATHS) -> int:
    """How many of a subspace's eigenvalues (in any order) belong to the signal: those at least
    ``share`` of the largest, 1 .. ``most`` of them (one path always; more than the array can
    separate never)."""
    return int(np.clip(np.sum(values >= share * values.max()), 1, most))


def packet_covariances(csi: np.ndarray) -> np.ndarray:
    """Spatial covariance ``sum_(sub, tx) x x^H`` of each packet, scaled to unit trace.

    ``csi`` is ``(F, n_sub, n_rx, n_tx)``; the result ``(F, n_rx, n_rx)``. The scaling gives
    every packet the same weight: AGC makes a packet's absolute level meaningless. The random
    common phase of a packet (CFO) and its detection delay (a phase linear over subcarriers,
    common to all antennas) cancel in ``x x^H``, which is why PCAB needs no sanitisation.
    """
    n_packets, _, n_rx, _ = csi.shape
    flat = csi.transpose(0, 1, 3, 2).reshape(n_packets, -1, n_rx)
    cov = flat.transpose(0, 2, 1) @ flat.conj()
    trace = np.trace(cov, axis1=1, axis2=2).real
    unit: np.ndarray = cov / np.where(trace > 0.0, trace, 1.0)[:, None, None]
    return unit


def packet_covariance(csi: np.ndarray) -> np.ndarray:
    """:func:`packet_covariances` of one packet ``(n_sub, n_rx, n_tx)``."""
    cov: np.ndarray = packet_covariances(csi[None])[0]
    return cov


def principal_vector(cov: np.ndarray) -> tuple[np.ndarray, float]:
    """The eigenvector of the largest eigenvalue of a Hermitian matrix, and that eigenvalue's
    share of the trace (the Hermitian solver sorts ascending; WiROS's unsorted ``eig`` could
    return another eigenvector, docs/FACTS.md section 3)."""
    values, vectors = np.linalg.eigh(cov)
    total = float(values.sum())
    share = float(values[-1] / total) if total > 0.0 else 0.0
    return vectors[:, -1], share


def remove_common_delay(csi: np.ndarray, subcarriers: np.ndarray) -> np.ndarray:
    """``csi`` without the phase slope over subcarriers common to all antennas (a delay).

    The slope comes from the products of neighbouring subcarriers summed over antennas and
    streams (no phase unwrapping, so multipath and noise do not derail it); ``csi`` is
    ``(n_sub, n_rx, n_tx)`` on the subcarrier numbers ``subcarriers``.
    """
    neighbours = np.flatnonzero(np.diff(subcarriers) == 1)
    lag = (csi[neighbours + 1] * csi[neighbours].conj()).sum()
    slope = float(np.angle(lag))
    return csi * np.exp(-1j * slope * subcarriers)[:, None, None]
