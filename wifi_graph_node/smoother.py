"""The incremental solver behind the graph: iSAM2 over the whole graph, or a fixed lag.

iSAM2 is configured on purpose (FACTS.md section 5), as measured with ``bench/graph.py`` and
20-minute runs: Gauss-Newton steps (Dogleg gave the same answer 3-4x slower); QR factorisation
(as fast as Cholesky here and immune to the near-indeterminate steps Cholesky raised); a
relinearisation threshold per kind of variable (poses 0.1, APs 0.25 m: every AP relinearisation
re-eliminates every clique, as the APs sit in all separators), checked on every step (skip 10
let the fixed lag marginalise badly linearised poses) and only where the step changed something.
The fixed-lag variant keeps the last ``lag`` seconds of keyframes, bounding the update time for
long runs; the APs are re-stamped on every update so that they are never marginalised away.
"""

import gtsam
import numpy as np

from wais_ros.core.errors import ConfigError

POSE_CHAR = "x"
AP_CHAR = "l"


def isam2_params(
    optimizer: str, pose_threshold: float, ap_threshold: float, skip: int
) -> gtsam.ISAM2Params:
    """iSAM2 parameters as measured for this graph (see bench/graph.py)."""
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
    thresholds.insert((AP_CHAR, np.full(3, ap_threshold)))
    params.setRelinearizeThreshold(thresholds)
    params.relinearizeSkip = skip
    # QR: as fast as Cholesky here, and it does not square the condition number
    params.setFactorization("QR")
    params.enableRelinearization = True
    # only look for relinearisation where the last update changed something (measured: p99 /3)
    params.enablePartialRelinearizationCheck = True
    return params


class WholeGraphSmoother:
    """iSAM2 over every keyframe since the start."""

    keeps_history = True

    def __init__(self, params: gtsam.ISAM2Params) -> None:
        self._params = params
        self.reset()

    def reset(self) -> None:
        self._isam = gtsam.ISAM2(self._params)

    def update(
        self, factors: gtsam.NonlinearFactorGraph, values: gtsam.Values, stamp_s: float, aps
    ) -> None:
        """One iSAM2 step (``stamp_s``, ``aps``: for the fixed lag).

        A RuntimeError (an indeterminant system) leaves the solver unusable: ``reset`` it.
        """
        self._isam.update(factors, values)

    def iterate(self) -> None:
        self._isam.update()

    def estimate(self) -> gtsam.Values:
        return self._isam.calculateEstimate()

    def pose(self, key: int) -> gtsam.Pose3:
        return self._isam.calculateEstimatePose3(key)

    def point(self, key: int):
        return self._isam.calculateEstimatePoint3(key)

    def marginal(self, key: int):
        return self._isam.marginalCovariance(key)

    def has(self, key: int) -> bool:
        return self._isam.valueExists(key)


class FixedLagSmoother(WholeGraphSmoother):
    """iSAM2 over the last ``lag`` seconds of keyframes; the APs stay."""

    keeps_history = False

    def __init__(self, params: gtsam.ISAM2Params, lag_s: float) -> None:
        self._lag = lag_s
        super().__init__(params)

    def reset(self) -> None:
        self._isam = gtsam.IncrementalFixedLagSmoother(self._lag, self._params)

    def update(
        self, factors: gtsam.NonlinearFactorGraph, values: gtsam.Values, stamp_s: float, aps
    ) -> None:
        stamps = {key: stamp_s for key in values.keys()}  # noqa: SIM118 (gtsam.Values)
        stamps.update({key: stamp_s for key in aps})
        self._isam.update(factors, values, stamps)

    def has(self, key: int) -> bool:
        return self._isam.getLinearizationPoint().exists(key)
