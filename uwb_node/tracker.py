"""The constant-velocity Kalman filter of a moving tag (the UWB paper, eqs. 3-10).

State ``x = [p, v]`` (2D or 3D). Between updates, eq. 5 with the paper's ``F = [[1, dt], [0,
1]]`` and ``B = [dt^2 / 2, dt]`` (per axis); the control ``u`` is an unknown acceleration, zero
in the mean and white with ``accel_sigma``, so ``Q = B B^T accel_sigma^2`` (eq. 6). Two ways in:

- ``update_fix``: an LS fix as the observation, ``H = [I, 0]``, ``R`` its covariance (the
  paper's way, eqs. 7-10);
- ``update_range``: one range to a known anchor (an extended KF: ``H`` the range's gradient,
  ``R`` its variance), so each range counts at its own instant instead of a whole TDMA cycle
  smeared into one fix while the tag moves.

In range mode each link (anchor) may also carry its own range offset as a state, a slow random
walk (``track_link_sigma_m``, ``track_link_walk``): real DW1000 links differ by a few cm (antenna
delays), which far outside a small anchor layout turns the track sideways. Near the anchors the
geometry separates the offsets from the position; far out they hold what was learnt there.

Both gate the innovation (NIS over ``gate_sigma^2``: an NLOS range or a broken fix is refused,
counted by the caller). With ``track_smooth_lag_s`` each prediction also feeds a
:class:`~uwb_node.smoother.FixedLagSmoother` (the filter's own estimates unchanged). Plain
numpy, no rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

from uwb_node.smoother import FixedLagSmoother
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
    track_link_sigma_m: float = param(
        0.03,
        "tracker (range mode): prior 1-sigma of each anchor's own range offset beyond the common "
        "bias, then estimated as a state of the EKF; 0 = no per-link states",
    )
    track_link_walk: float = param(
        0.002, "tracker: random walk of each per-link offset, m per sqrt(s)"
    )
    track_smooth_lag_s: float = param(
        0.0,
        "tracker: > 0 = also a fixed-lag RTS-smoothed track, each state with this to twice this "
        "of later ranges behind it, seconds (the real-time track unchanged); 0 = none",
    )


class KalmanTracker:
    """``x = [p, v, o]`` with its covariance ``P``; started by a fix (:meth:`start`). ``o``:
    one range offset per link (``links``, when ``track_link_sigma_m`` > 0), a random walk that a
    range to that link's anchor reads on top of the distance; kept across track restarts (it
    belongs to the anchor and the tag, not to the track)."""

    def __init__(self, config: TrackerConfig, dims: int, links: int = 0) -> None:
        if config.track_mode not in MODES:
            raise ValueError(f"track_mode: '{config.track_mode}' is not one of {MODES}")
        self.config, self.dims = config, dims
        self.links = links if config.track_link_sigma_m > 0 else 0
        n = 2 * dims + self.links
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.P[2 * dims :, 2 * dims :] *= config.track_link_sigma_m**2
        self.stamp_ns: int | None = None
        self.last_update_ns: int | None = None
        self.H = np.eye(dims, n)
        lag = config.track_smooth_lag_s
        self.smoother = FixedLagSmoother(lag, dims) if lag > 0 else None
        # Q's non-zero entries (the diagonals of its pp, pv, vp and vv blocks, then the
        # offsets'), as indices into the flattened P, and which of Q's coefficients each takes
        diagonal = np.arange(dims)
        rows = np.concatenate([diagonal, diagonal, dims + diagonal, dims + diagonal])
        columns = np.concatenate([diagonal, dims + diagonal, diagonal, dims + diagonal])
        links_at = np.arange(2 * dims, n)
        self._q_index = np.concatenate([rows * n + columns, links_at * (n + 1)])
        self._q_which = np.concatenate([np.repeat(np.arange(4), dims), np.full(self.links, 4)])

    @property
    def started(self) -> bool:
        return self.stamp_ns is not None

    def start(self, stamp_ns: int, position: np.ndarray, covariance: np.ndarray) -> None:
        """A new track at a fix: the velocity unknown (``track_initial_speed_sigma``)."""
        d = self.dims
        if self.smoother is not None and self.stamp_ns is not None:
            self.smoother.end(self.stamp_ns, self.x, self.P)
        offsets, offsets_P = self.x[2 * d :].copy(), self.P[2 * d :, 2 * d :].copy()
        self.x = np.zeros(2 * d + self.links)
        self.x[:d] = position[:d]
        self.x[2 * d :] = offsets
        self.P = np.zeros((len(self.x), len(self.x)))
        self.P[2 * d :, 2 * d :] = offsets_P
        self.P[:d, :d] = covariance[:d, :d]
        self.P[d : 2 * d, d : 2 * d] = np.eye(d) * self.config.track_initial_speed_sigma**2
        self.stamp_ns = self.last_update_ns = int(stamp_ns)

    def stale(self, stamp_ns: int) -> bool:
        """Whether no update was accepted for ``track_timeout_s`` before ``stamp_ns``."""
        if self.last_update_ns is None:
            return True
        return (stamp_ns - self.last_update_ns) / NS_PER_S > self.config.track_timeout_s

    def _propagate(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 5-6 over ``dt``: ``F x`` and ``F P F^T + Q`` with the paper's ``F = [[I, dt I],
        [0, I]]`` and ``Q = B B^T accel_sigma^2``, ``B = [dt^2 / 2 I, dt I]``, written out by
        blocks (the 4x4 or 6x6 products cost more in numpy's call overhead than in arithmetic)."""
        d = self.dims
        x, P = self.x.copy(), self.P.copy()
        x[:d] += dt * x[d : 2 * d]
        P[:d] += dt * P[d : 2 * d]  # F P: the position rows gain dt times the velocity rows
        P[:, :d] += dt * P[:, d : 2 * d]  # (F P) F^T, the same on the columns
        b_p, b_v, q = 0.5 * dt**2, dt, self.config.track_accel_sigma**2
        walk = self.config.track_link_walk**2 * dt
        coefficients = np.array([b_p * b_p * q, b_p * b_v * q, b_v * b_p * q, b_v * b_v * q, walk])
        flat = P.reshape(-1)  # a view: the copy is C-contiguous
        flat[self._q_index] += coefficients[self._q_which]  # each entry once: one add each
        return x, P

    def predict(self, stamp_ns: int) -> bool:
        """Eqs. 5-6 up to ``stamp_ns`` (u = 0 in the mean); False when ``stamp_ns`` is older."""
        if self.stamp_ns is None or stamp_ns < self.stamp_ns:
            return False
        dt = (stamp_ns - self.stamp_ns) / NS_PER_S
        if dt > 0:
            x, P = self._propagate(dt)
            if self.smoother is not None:
                self.smoother.predicted(self.stamp_ns, self.x, self.P, dt, x, P)
            self.x, self.P = x, P
            self.stamp_ns = int(stamp_ns)
        return True

    def _gate(self, innovation: np.ndarray, S: np.ndarray) -> bool:
        nis = float(innovation @ np.linalg.solve(S, innovation))
        return nis <= self.config.track_gate_sigma**2 * len(innovation)

    def agrees(self, stamp_ns: int, position: np.ndarray, covariance: np.ndarray) -> bool:
        """Whether a fix passes the gate of the track predicted to ``stamp_ns`` (no update)."""
        if self.stamp_ns is None or stamp_ns < self.stamp_ns:
            return False
        x, P = self._propagate((stamp_ns - self.stamp_ns) / NS_PER_S)
        d = self.dims
        return self._gate(position[:d] - x[:d], P[:d, :d] + covariance[:d, :d])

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
        self,
        stamp_ns: int,
        anchor: np.ndarray,
        range_m: float,
        sigma_m: float,
        z: float,
        link: int | None = None,
    ) -> bool:
        """One range (bias removed) to ``anchor`` (3,); in 2D the tag sits at height ``z``;
        ``link`` the index of its per-link offset (None: none, or no per-link states)."""
        if not self.predict(stamp_ns):
            return False
        d = self.dims
        dx, dy = self.x[0] - anchor[0], self.x[1] - anchor[1]
        dz = (z if d == 2 else self.x[2]) - anchor[2]
        distance = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-6)
        h = np.zeros(len(self.x))  # H: the range's gradient (a row)
        h[:d] = (dx / distance, dy / distance, dz / distance)[:d]
        offset = 0.0
        if self.links and link is not None:
            h[2 * d + link] = 1.0
            offset = self.x[2 * d + link]
        # eqs. 8-10 with a scalar observation: S = H P H^T + R, K = P H^T / S
        Ph = self.P @ h
        S = float(h @ Ph) + sigma_m**2
        innovation = range_m - distance - offset
        if innovation**2 > self.config.track_gate_sigma**2 * S:
            return False
        K = Ph / S
        self.x = self.x + K * innovation
        self.P = self.P - np.multiply.outer(Ph, Ph) / S  # P - K H P, exactly symmetric
        self.last_update_ns = int(stamp_ns)
        return True

    @property
    def position(self) -> np.ndarray:
        return self.x[: self.dims].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[self.dims : 2 * self.dims].copy()

    @property
    def offsets(self) -> np.ndarray:
        """The per-link range offsets (empty without per-link states)."""
        return self.x[2 * self.dims :].copy()

    def speed_sigma(self) -> float:
        """RMS 1-sigma of the velocity (how settled the track is)."""
        d = self.dims
        return math.sqrt(float(np.trace(self.P[d : 2 * d, d : 2 * d])) / d)
