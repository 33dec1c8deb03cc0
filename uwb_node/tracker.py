"""The constant-velocity Kalman filter of a moving tag (the UWB paper, eqs. 3-10).

State ``x = [p, v]`` (2D or 3D). Between updates, eq. 5 with the paper's ``F = [[1, dt], [0,
1]]`` and ``B = [dt^2 / 2, dt]`` (per axis); the control ``u`` is an unknown acceleration, zero
in the mean and white with ``accel_sigma``, so ``Q = B B^T accel_sigma^2`` (eq. 6). Two ways in:

- ``update_fix``: an LS fix as the observation, ``H = [I, 0]``, ``R`` its covariance (the
  paper's way, eqs. 7-10);
- ``update_range``: one range to a known anchor (an extended KF: ``H`` the range's gradient,
  ``R`` its variance), so each range counts at its own instant instead of a whole TDMA cycle
  smeared into one fix while the tag moves.

Both gate the innovation (NIS over ``gate_sigma^2``: an NLOS range or a broken fix is refused,
counted by the caller). Plain numpy, no rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

from wais_ros.core.config import param
from wais_ros.core.time import NS_PER_S

MODES = ("range", "fix")


@dataclass
class TrackerConfig:
    """How the tag is tracked (also uwb_node's parameters: ``UwbConfig`` extends it)."""

    track_mode: str = param(
        "range",
        "tracker: 'range' (an EKF update per range) or 'fix' (the paper: LS fixes as observations)",
    )
    track_accel_sigma: float = param(
        1.0, "tracker: the tag's unknown acceleration, 1-sigma, m/s^2 (the process noise Q)"
    )
    track_gate_sigma: float = param(
        4.0, "tracker: an observation whose innovation exceeds this many sigmas is refused"
    )
    track_timeout_s: float = param(
        3.0, "tracker: no accepted update for this long restarts the track from the next fix"
    )
    track_initial_speed_sigma: float = param(
        1.0, "tracker: 1-sigma of the velocity when a track starts, m/s"
    )


class KalmanTracker:
    """``x = [p, v]`` with its covariance ``P``; started by a fix (:meth:`start`)."""

    def __init__(self, config: TrackerConfig, dims: int) -> None:
        if config.track_mode not in MODES:
            raise ValueError(f"track_mode: '{config.track_mode}' is not one of {MODES}")
        self.config, self.dims = config, dims
        self.x = np.zeros(2 * dims)
        self.P = np.eye(2 * dims)
        self.stamp_ns: int | None = None
        self.last_update_ns: int | None = None
        self.H = np.hstack([np.eye(dims), np.zeros((dims, dims))])

    @property
    def started(self) -> bool:
        return self.stamp_ns is not None

    def start(self, stamp_ns: int, position: np.ndarray, covariance: np.ndarray) -> None:
        """A new track at a fix: the velocity unknown (``track_initial_speed_sigma``)."""
        d = self.dims
        self.x = np.zeros(2 * d)
        self.x[:d] = position[:d]
        self.P = np.zeros((2 * d, 2 * d))
        self.P[:d, :d] = covariance[:d, :d]
        self.P[d:, d:] = np.eye(d) * self.config.track_initial_speed_sigma**2
        self.stamp_ns = self.last_update_ns = int(stamp_ns)

    def stale(self, stamp_ns: int) -> bool:
        """Whether no update was accepted for ``track_timeout_s`` before ``stamp_ns``."""
        if self.last_update_ns is None:
            return True
        return (stamp_ns - self.last_update_ns) / NS_PER_S > self.config.track_timeout_s

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The paper's ``F``, ``B`` and ``Q = B B^T accel_sigma^2`` for a step of ``dt``."""
        d = self.dims
        F = np.eye(2 * d)
        F[:d, d:] = dt * np.eye(d)
        B = np.zeros((2 * d, d))
        B[:d] = 0.5 * dt**2 * np.eye(d)
        B[d:] = dt * np.eye(d)
        Q = B @ B.T * self.config.track_accel_sigma**2
        return F, B, Q

    def predict(self, stamp_ns: int) -> bool:
        """Eqs. 5-6 up to ``stamp_ns`` (u = 0 in the mean); False when ``stamp_ns`` is older."""
        if self.stamp_ns is None or stamp_ns < self.stamp_ns:
            return False
        dt = (stamp_ns - self.stamp_ns) / NS_PER_S
        if dt > 0:
            F, _, Q = self.matrices(dt)
            self.x = F @ self.x
            self.P = F @ self.P @ F.T + Q
            self.stamp_ns = int(stamp_ns)
        return True

    def _gate(self, innovation: np.ndarray, S: np.ndarray) -> bool:
        nis = float(innovation @ np.linalg.solve(S, innovation))
        return nis <= self.config.track_gate_sigma**2 * len(innovation)

    def agrees(self, stamp_ns: int, position: np.ndarray, covariance: np.ndarray) -> bool:
        """Whether a fix passes the gate of the track predicted to ``stamp_ns`` (no update)."""
        if self.stamp_ns is None or stamp_ns < self.stamp_ns:
            return False
        F, _, Q = self.matrices((stamp_ns - self.stamp_ns) / NS_PER_S)
        d = self.dims
        innovation = position[:d] - self.H @ F @ self.x
        S = self.H @ (F @ self.P @ F.T + Q) @ self.H.T + covariance[:d, :d]
        return self._gate(innovation, S)

    def _correct(self, innovation: np.ndarray, H: np.ndarray, R: np.ndarray, stamp_ns: int) -> bool:
        """Eqs. 8-10 unless the innovation fails the gate."""
        S = H @ self.P @ H.T + R
        if not self._gate(innovation, S):
            return False
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ innovation
        eye = np.eye(len(self.x))
        # Joseph form of eq. 10: (I - K H) P (I - K H)^T + K R K^T stays symmetric and positive
        self.P = (eye - K @ H) @ self.P @ (eye - K @ H).T + K @ R @ K.T
        self.last_update_ns = int(stamp_ns)
        return True

    def update_fix(self, stamp_ns: int, position: np.ndarray, covariance: np.ndarray) -> bool:
        """An LS fix as ``z_t`` (eq. 7): ``H = [I, 0]``, ``R`` the fix's covariance."""
        if not self.predict(stamp_ns):
            return False
        d = self.dims
        innovation = position[:d] - self.H @ self.x
        return self._correct(innovation, self.H, covariance[:d, :d], stamp_ns)

    def update_range(
        self, stamp_ns: int, anchor: np.ndarray, range_m: float, sigma_m: float, z: float
    ) -> bool:
        """One range (bias removed) to ``anchor`` (3,); in 2D the tag sits at height ``z``."""
        if not self.predict(stamp_ns):
            return False
        d = self.dims
        delta = np.full(3, z) if d == 2 else np.zeros(3)
        delta[:d] = self.x[:d]
        delta -= anchor
        distance = max(math.sqrt(float(delta @ delta)), 1e-6)
        h = np.zeros(2 * d)  # H: the range's gradient (a row)
        h[:d] = delta[:d] / distance
        # eqs. 8-10 with a scalar observation: S = H P H^T + R, K = P H^T / S
        Ph = self.P @ h
        S = float(h @ Ph) + sigma_m**2
        innovation = range_m - distance
        if innovation**2 > self.config.track_gate_sigma**2 * S:
            return False
        K = Ph / S
        self.x = self.x + K * innovation
        P = self.P - np.outer(K, Ph)
        self.P = 0.5 * (P + P.T)
        self.last_update_ns = int(stamp_ns)
        return True

    @property
    def position(self) -> np.ndarray:
        return self.x[: self.dims].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[self.dims :].copy()

    def speed_sigma(self) -> float:
        """RMS 1-sigma of the velocity (how settled the track is)."""
        return math.sqrt(float(np.trace(self.P[self.dims :, self.dims :])) / self.dims)
