"""The receive antenna array and its steering convention (docs/FACTS.md section 3).

Antenna positions ``rx_position`` are a flat list ``x0, y0, x1, y1, ...`` in metres in the radio
frame, bearings counter-clockwise from +x, pointing to the transmitter. A plane wave from bearing
theta reaches antenna m with the phase ``exp(+j 2 pi f / c (x_m cos theta + y_m sin theta))``,
the convention seen to recover true bearings with WiROS recordings (the WAIS paper's Eq. 5 with
the sign that matches its hardware).
"""

import numpy as np

from wais_ros.core.subcarriers import SPEED_OF_LIGHT


def antenna_positions(rx_position: list[float] | np.ndarray) -> np.ndarray:
    """``(n_rx, 2)`` antenna positions from the flat WiROS list; a clear error if malformed."""
    flat = np.asarray(rx_position, dtype=np.float64)
    if flat.ndim != 1 or flat.size < 4 or flat.size % 2:
        raise ValueError(
            f"rx_position must list x,y for at least 2 antennas, got {flat.size} values"
        )
    if not np.all(np.isfinite(flat)):
        raise ValueError("rx_position holds a non-finite value")
    return flat.reshape(-1, 2)


def is_linear(positions: np.ndarray, tol: float = 1e-6) -> bool:
    """True when all antennas lie on one line (a ULA: bearings only in a half plane)."""
    centred = positions - positions.mean(axis=0)
    return bool(np.linalg.svd(centred, compute_uv=False)[1] <= tol)


def steering_phase(
    positions: np.ndarray, theta: np.ndarray | float, freq_hz: np.ndarray | float
) -> np.ndarray:
    """Phase (radians) at each antenna of a plane wave from ``theta``.

    Broadcasts as ``theta[..., None] * freq`` shapes: the result's last axis is the antenna.
    """
    theta = np.asarray(theta, dtype=np.float64)[..., None]
    k = 2.0 * np.pi * np.asarray(freq_hz, dtype=np.float64)[..., None] / SPEED_OF_LIGHT
    phase: np.ndarray = k * (positions[:, 0] * np.cos(theta) + positions[:, 1] * np.sin(theta))
    return phase


def steering_vector(
    positions: np.ndarray, theta: np.ndarray | float, freq_hz: np.ndarray | float
) -> np.ndarray:
    """Unit-modulus steering vector(s) ``exp(+j * steering_phase)``."""
    return np.exp(1j * steering_phase(positions, theta, freq_hz))
