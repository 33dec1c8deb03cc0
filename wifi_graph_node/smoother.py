"""The incremental solver behind the graph: iSAM2 over the whole graph, or a fixed lag.

iSAM2 is configured on purpose (docs/FACTS.md section 5), as measured with ``bench/graph.py`` and
20-minute runs: Gauss-Newton steps (Dogleg gave the same answer 3-4x slower); QR factorisation
(as fast as Cholesky here and immune to the near-indeterminate steps Cholesky raised); a
relinearisation threshold per kind of variable (poses 0.1, APs 0.25 m: every AP relinearisation
re-eliminates every clique, as the APs sit in all separators), checked on every step (skip 10
let the fixed lag marginalise badly linearised poses) and only where the step changed something.
Where the time goes (office, 22 min, session 5): 28% of the steps re-eliminate at least 65% of
the variables, which iSAM2 then solves as a batch (every factor relinearised; two thirds of its
time), because poses up to ~40 keyframes back relinearise as the path settles. A looser pose
threshold (0.2-0.3 m on the translation) avoids them but loses the track (ATE median 0.36 ->
2.3-2.5 m); marginalising in 10 s bunches (between them iSAM2 orders the newest keys last, which
the fixed lag's constrained ordering does not) only cuts them to 21%, at ATE 0.39 m.
The fixed-lag variant keeps the last ``lag`` seconds of keyframes, bounding the update time for
long runs; the APs are re-stamped on every update so that they are never marginalised away.

Each smoother carries its own window policy behind :class:`SmootherProtocol` (the way rosbags
puts its storage variants behind one reader protocol), so the graph never asks which it has:
which keyframes leave the window, whether the graph must keep every factor, how to recover
after a failed step (the whole graph rebuilds from everything kept; a fixed lag restarts from
the latest keyframe and the landmarks) and how a re-initialised landmark re-enters.
"""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import gtsam
import numpy as np

from wais_ros.core.errors import ConfigError
from wifi_graph_node import factors
from wifi_graph_node.keyframes import POSE_CHAR, Keyframe, pose_key

if TYPE_CHECKING:
    from wifi_graph_node.landmarks import Landmark
    from wifi_graph_node.measurement import GraphParts

logger = logging.getLogger(__name__)

#: extra iSAM2 iterations after a rebuild
_REBUILD_ITERATIONS = 3
#: keyframes between snapshots of the estimate a rebuild starts from
_SNAPSHOT_EVERY = 25
#: ROS-order std of the prior on the latest keyframe when a fixed lag restarts
_RESTART_POSE_SIGMA = 0.05
#: a fixed lag compacts iSAM2 once its factor slots reach this many (3x what the 22-min office
#: recording ends with, so the shipped recordings' answers stay as they were; 15-20 min of a
#: robot seeing six APs) ...
_COMPACT_MIN_SLOTS = 15_000
#: ... or this many times the factors it held after the last compaction
_COMPACT_RATIO = 4
#: glibc's malloc_trim (None elsewhere): returns the free pages inside the heap to the system
_MALLOC_TRIM = getattr(ctypes.CDLL(None), "malloc_trim", None)
#: keyframes between two such returns: a fixed lag frees what it marginalises (and a compaction
#: a whole iSAM2) among what lives on, and the heap would keep those pages resident (bench.soak,
#: 2 h: RSS growth 0.56 -> 0.24 kB/s after the lag; milliseconds each)
_TRIM_EVERY = 100


def isam2_params(
    optimizer: str,
    pose_threshold: float,
    landmark_thresholds: Mapping[str, float | np.ndarray],
    skip: int,
) -> Any:
    """iSAM2 parameters as measured for this graph (see bench/graph.py); one relinearisation
    threshold per landmark kind (key character -> threshold of each of its 3 coordinates, or
    an array with one per coordinate)."""
    params = gtsam.ISAM2Params()
    if optimizer == "gauss_newton":
        params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams())
    elif optimizer == "dogleg":
        params.setOptimizationParams(gtsam.ISAM2DoglegParams())
    else:
        raise ConfigError(
            f"parameter 'optimizer' must be gauss_newton or dogleg, got {optimizer!r}"
        )
    thresholds = gtsam.ISAM2ThresholdMap()
    thresholds.insert((POSE_CHAR, np.full(6, pose_threshold)))
    for char, threshold in landmark_thresholds.items():
        thresholds.insert((char, np.full(3, threshold) if np.isscalar(threshold) else threshold))
    params.setRelinearizeThreshold(thresholds)
    params.relinearizeSkip = skip
    # QR: as fast as Cholesky here, and it does not square the condition number
    params.setFactorization("QR")
    params.enableRelinearization = True
    # only look for relinearisation where the last update changed something (measured: p99 /3)
    params.enablePartialRelinearizationCheck = True
    return params


def start_values(initial: Any, estimate: Any, scalar_chars: Sequence[str]) -> Any:
    """Every variable of ``initial`` at its value in ``estimate`` where it has one (a rebuild,
    the batch optimum): poses, points, and the scalars of the kinds ``scalar_chars``."""
    scalars = {ord(c) for c in scalar_chars}
    values = gtsam.Values()
    for key in initial.keys():  # noqa: SIM118 (gtsam.Values)
        source = estimate if estimate.exists(key) else initial
        char = gtsam.Symbol(key).chr()
        if char == ord(POSE_CHAR):
            values.insert(key, source.atPose3(key))
        elif char in scalars:
            values.insert(key, source.atDouble(key))
        else:
            values.insert(key, source.atPoint3(key))
    return values


class SmootherProtocol(Protocol):
    """An incremental solver and its window policy (what the graph keeps and forgets)."""

    #: the graph must keep every factor and initial value (to rebuild from them)
    needs_all_factors: bool

    def update(self, graph: Any, values: Any, stamp_s: float, landmarks: Sequence[int]) -> None:
        """One step with new factors and values; ``landmarks``: keys that must stay.

        A RuntimeError (an indeterminant system) leaves the solver unusable: ``recover``."""

    def iterate(self) -> None:
        """One more step without new factors."""

    def estimate(self) -> Any:
        """Every variable's estimate (gtsam.Values)."""

    def pose(self, key: int) -> Any:
        """One keyframe pose's estimate (gtsam.Pose3)."""

    def point(self, key: int) -> Any:
        """One landmark's estimate (3 coordinates)."""

    def scalar(self, key: int) -> float:
        """One scalar variable's estimate (a range bias)."""

    def marginal(self, key: int) -> Any:
        """One variable's marginal covariance (RuntimeError when it cannot be computed)."""

    def has(self, key: int) -> bool:
        """Whether the solver holds a variable."""

    def holds(self, key: int, new_values: Any) -> bool:
        """Whether a factor on this variable can still enter (it is kept or new)."""

    def leaving(self, frames: Sequence[Keyframe], stamp_ns: int) -> list[Keyframe]:
        """The keyframes a step at ``stamp_ns`` marginalises (whose estimate the graph keeps)."""

    def first_in_window(self, frames: Sequence[Keyframe]) -> int:
        """Index of the oldest keyframe still in the window."""

    def after_step(self, index: int) -> bool:
        """Called after the step of keyframe ``index``; True when it changed the solver (the
        graph then looks its estimates up again)."""

    def recover(self, parts: GraphParts, stamp_ns: int) -> None:
        """A usable solver again after a failed step (or a re-initialised landmark)."""

    def restart_landmark(
        self, parts: GraphParts, landmark: Landmark, window_factors: Callable[[], list[Any]]
    ) -> None:
        """A re-initialised landmark re-enters under its new key (its prior, and the factors
        ``window_factors()`` gives on variables the solver still holds)."""


class WholeGraphSmoother:
    """iSAM2 over every keyframe since the start."""

    needs_all_factors = True

    def __init__(self, params: Any) -> None:
        self._params = params
        self._snapshot = gtsam.Values()
        self._isam: Any = None
        self.reset()

    def reset(self) -> None:
        self._isam = gtsam.ISAM2(self._params)

    def update(self, graph: Any, values: Any, stamp_s: float, landmarks: Sequence[int]) -> None:
        self._isam.update(graph, values)

    def iterate(self) -> None:
        self._isam.update()

    def estimate(self) -> Any:
        return self._isam.calculateEstimate()

    def pose(self, key: int) -> Any:
        return self._isam.calculateEstimatePose3(key)

    def point(self, key: int) -> Any:
        return self._isam.calculateEstimatePoint3(key)

    def scalar(self, key: int) -> float:
        return float(self._isam.calculateEstimateDouble(key))

    def marginal(self, key: int) -> Any:
        return self._isam.marginalCovariance(key)

    def has(self, key: int) -> bool:
        return bool(self._isam.valueExists(key))

    def holds(self, key: int, new_values: Any) -> bool:
        return True

    def leaving(self, frames: Sequence[Keyframe], stamp_ns: int) -> list[Keyframe]:
        return []

    def first_in_window(self, frames: Sequence[Keyframe]) -> int:
        return frames[0].index

    def after_step(self, index: int) -> bool:
        """Snapshot the estimate now and then: a rebuild after a failed step starts there."""
        if index % _SNAPSHOT_EVERY == 0:
            self._snapshot = self.estimate()
        return False

    def recover(self, parts: GraphParts, stamp_ns: int) -> None:
        """A fresh iSAM2 over everything kept, from the latest estimate known."""
        cached = parts.estimates.cached()
        estimate = cached if cached is not None else self._snapshot
        scalars = [k.char for k in parts.landmarks.kinds() if k.dimension == 1]
        values = start_values(parts.factor_log.initial, estimate, scalars)
        self.reset()
        parts.estimates.invalidate()
        parts.counters.count("rebuilds")
        self.update(parts.all_factors(), values, stamp_ns / 1e9, [])
        for _ in range(_REBUILD_ITERATIONS):
            self.iterate()

    def restart_landmark(
        self, parts: GraphParts, landmark: Landmark, window_factors: Callable[[], list[Any]]
    ) -> None:
        """Rebuild: the landmark's factors come from its measurement type under the new key."""
        last = parts.keyframes.last
        assert last is not None  # a landmark re-initialises after a keyframe's step
        self.recover(parts, last.stamp_ns)


class FixedLagSmoother(WholeGraphSmoother):
    """iSAM2 over the last ``lag`` seconds of keyframes; the landmarks stay."""

    needs_all_factors = False

    def __init__(self, params: Any, lag_s: float) -> None:
        self._lag = lag_s
        self._window_start = 0  # position in the keyframe list of the oldest one in the window
        self._compact_at = _COMPACT_MIN_SLOTS
        super().__init__(params)

    def reset(self) -> None:
        self._isam = gtsam.IncrementalFixedLagSmoother(self._lag, self._params)

    def update(self, graph: Any, values: Any, stamp_s: float, landmarks: Sequence[int]) -> None:
        stamps = {key: stamp_s for key in values.keys()}  # noqa: SIM118 (gtsam.Values)
        stamps.update({key: stamp_s for key in landmarks})
        self._isam.update(graph, values, stamps)

    def has(self, key: int) -> bool:
        return bool(self._isam.getLinearizationPoint().exists(key))

    def holds(self, key: int, new_values: Any) -> bool:
        return bool(new_values.exists(key)) or self.has(key)

    def leaving(self, frames: Sequence[Keyframe], stamp_ns: int) -> list[Keyframe]:
        horizon = stamp_ns - round(self._lag * 1e9)
        out = []
        while (
            self._window_start < len(frames) - 1 and frames[self._window_start].stamp_ns < horizon
        ):
            out.append(frames[self._window_start])
            self._window_start += 1
        return out

    def first_in_window(self, frames: Sequence[Keyframe]) -> int:
        return frames[self._window_start].index

    def after_step(self, index: int) -> bool:
        """Compact iSAM2's factor list when it is mostly empty slots (a fixed lag restarts from
        the latest keyframe, not from a snapshot); hand freed heap pages back now and then.

        iSAM2 keeps a slot for every factor it ever removed, and the fixed lag removes every
        keyframe's factors as it marginalises them: ~18 slots a keyframe, for ever (with its
        index bookkeeping, most of the graph's growth over a shift). A new smoother given the
        factors held, their estimate and their stamps solves the same problem without them.
        """
        if _MALLOC_TRIM is not None and index % _TRIM_EVERY == 0:
            _MALLOC_TRIM(0)
        factors_held = self._isam.getFactors()
        if factors_held.size() < self._compact_at:
            return False
        graph = gtsam.NonlinearFactorGraph()
        for i in range(factors_held.size()):
            if factors_held.exists(i):
                graph.add(factors_held.at(i))
        values = self._isam.calculateEstimate()
        stamps = dict(self._isam.timestamps())
        self.reset()
        self._isam.update(graph, values, stamps)
        self._compact_at = max(_COMPACT_MIN_SLOTS, _COMPACT_RATIO * graph.size())
        logger.debug("iSAM2 compacted to %d factors", graph.size())
        if _MALLOC_TRIM is not None:  # the old iSAM2's megabytes
            _MALLOC_TRIM(0)
        return True

    def recover(self, parts: GraphParts, stamp_ns: int) -> None:
        """Start again from the latest keyframe and the landmarks, with loose priors; from
        where iSAM2 linearised when it cannot give its estimate (an indeterminate system)."""
        last = parts.keyframes.last
        assert last is not None  # a step follows a keyframe
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        key = pose_key(last.index)
        try:
            pose = parts.estimates.pose(last.index)
            carried = parts.landmarks.carry_over(self.has, self.point)
        except RuntimeError:
            held = self._isam.getLinearizationPoint()
            pose = held.atPose3(key)
            carried = parts.landmarks.carry_over(held.exists, held.atPoint3)
        graph.add(factors.pose_prior(key, pose, np.full(6, _RESTART_POSE_SIGMA)))
        values.insert(key, pose)
        kept = []
        for landmark_key, position, cov in carried:
            graph.add(factors.ap_prior(landmark_key, position, cov))
            values.insert(landmark_key, position)
            kept.append(landmark_key)
        self.reset()
        parts.estimates.invalidate()
        parts.counters.count("window_restarts")
        self.update(graph, values, stamp_ns / 1e9, kept)

    def restart_landmark(
        self, parts: GraphParts, landmark: Landmark, window_factors: Callable[[], list[Any]]
    ) -> None:
        """The landmark continues under its new key from its factors still in the window.

        Its old key keeps its old factors until they leave the window with their keyframes.
        """
        assert landmark.key is not None and landmark.prior is not None
        last = parts.keyframes.last
        assert last is not None
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        values.insert(landmark.key, landmark.prior[0])
        graph.add(factors.ap_prior(landmark.key, *landmark.prior))
        for f in window_factors():
            graph.add(f)
        live = parts.landmarks.live_keys()
        parts.estimates.invalidate()
        try:
            self.update(graph, values, last.stamp_ns / 1e9, live)
        except RuntimeError as exc:
            parts.counters.count("indeterminant_updates")
            logger.warning("could not restart %s (%s); restarting the window", landmark, exc)
            self.recover(parts, last.stamp_ns)
