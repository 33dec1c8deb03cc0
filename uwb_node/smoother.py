"""A fixed-lag Rauch-Tung-Striebel smoother behind the tag's Kalman filter.

The filter's track is real time: each range moves it at once. On real DW1000 ranges far
outside a small anchor layout its sideways error stays correlated for seconds; ranges that
come later see the same stretch of track from other anchors' directions. The RTS backward pass
(``C_i = P_i F^T P_{i+1|i}^-1``, ``x_i^s = x_i + C_i (x_{i+1}^s - x_{i+1|i})``, the same for
``P``) spreads them back. Here it runs over the filter's recent steps in batches: once the
steps held span ``2 lag``, one backward pass from the newest, and the states at least ``lag``
older than the newest leave, smoothed. Each state thus has ``lag`` to ``2 lag`` of later
ranges behind it and each step costs at most two backward steps. A new track (the filter
restarted) ends the smoothing chain: the states held leave smoothed by what came after them.
Plain numpy, no rclpy.
"""

from dataclasses import dataclass, field

import numpy as np

from wais_ros.core.time import NS_PER_S


@dataclass
class SmoothedState:
    """A filter state smoothed by the ranges after it (the tracker's state layout)."""

    stamp_ns: int
    x: np.ndarray
    P: np.ndarray


@dataclass
class _Step:
    stamp_ns: int
    x: np.ndarray  # the filter's posterior at stamp_ns
    P: np.ndarray
    # the filter's prediction at the next step and the RTS gain C (the newest: none yet)
    x_next: np.ndarray = field(default_factory=lambda: np.zeros(0))
    P_next: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    gain: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


class FixedLagSmoother:
    """Fed by :class:`~uwb_node.tracker.KalmanTracker` at each prediction; the smoothed
    states collect in :attr:`ready` (oldest first) for the caller to take."""

    def __init__(self, lag_s: float, dims: int) -> None:
        if not lag_s > 0:
            raise ValueError(f"track_smooth_lag_s: {lag_s} must be > 0 to smooth")
        self.lag_ns = int(lag_s * NS_PER_S)
        self.dims = dims
        self._steps: list[_Step] = []
        self.ready: list[SmoothedState] = []

    def predicted(
        self,
        stamp_ns: int,
        x: np.ndarray,
        P: np.ndarray,
        dt: float,
        x_next: np.ndarray,
        P_next: np.ndarray,
    ) -> None:
        """The filter's posterior at ``stamp_ns`` and its prediction ``dt`` later; the gain
        ``C = P F^T P_next^-1`` (both symmetric) depends on the filter only: taken once here."""
        d = self.dims
        FP = P.copy()  # F P: the position rows gain dt times the velocity rows
        FP[:d] += dt * P[d : 2 * d]
        gain = np.linalg.solve(P_next, FP).T
        self._steps.append(_Step(int(stamp_ns), x.copy(), P.copy(), x_next, P_next, gain))
        if stamp_ns - self._steps[0].stamp_ns >= 2 * self.lag_ns:
            self._release(stamp_ns - self.lag_ns)

    def end(self, stamp_ns: int, x: np.ndarray, P: np.ndarray) -> None:
        """The chain ends (a new track, or the last range) with the filter's posterior ``x``,
        ``P`` at ``stamp_ns``: every state held leaves, smoothed from there."""
        if self._steps:
            self._steps.append(_Step(int(stamp_ns), x.copy(), P.copy()))
            self._release(None)

    def _release(self, until_ns: int | None) -> None:
        """One backward pass from the newest step; the steps up to ``until_ns`` (None: all)
        leave smoothed."""
        steps = self._steps
        xs, Ps = steps[-1].x, steps[-1].P
        smoothed = [SmoothedState(steps[-1].stamp_ns, xs, Ps)]
        for step in reversed(steps[:-1]):
            C = step.gain
            xs = step.x + C @ (xs - step.x_next)
            Ps = step.P + C @ (Ps - step.P_next) @ C.T
            smoothed.append(SmoothedState(step.stamp_ns, xs, Ps))
        smoothed.reverse()
        keep = len(steps) if until_ns is None else sum(s.stamp_ns <= until_ns for s in steps)
        self.ready += smoothed[:keep]
        del self._steps[:keep]
