"""The batch optimum: Levenberg-Marquardt over the whole Wi-Fi graph of a run, offline.

The same factors iSAM2 saw, solved to convergence at once: the bar the real-time estimate is
compared with (it cannot know the future; the batch uses every bearing for every pose).
"""

import logging
from dataclasses import dataclass

import gtsam
import numpy as np

from wais_ros.core.measurements import AccessPointEstimate, OdometrySample
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.poses import quaternion_xyzw
from wifi_graph_node.smoother import start_values

logger = logging.getLogger(__name__)


@dataclass
class BatchResult:
    """The batch trajectory (keyframes in ``map``), AP map and final graph error."""

    path: list[OdometrySample]
    access_points: list[AccessPointEstimate]
    error: float
    iterations: int


def batch_optimum(graph: WifiGraph, max_iterations: int = 100) -> BatchResult:
    """LM over every factor of ``graph``, started from its current smoothed estimate."""
    factors, initial = graph.graph_and_initial()
    start = start_values(initial, graph.current_estimate(), graph.scalar_chars())
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(max_iterations)
    optimizer = gtsam.LevenbergMarquardtOptimizer(factors, start, params)
    result = optimizer.optimize()
    stamps = graph.keyframe_stamps()
    cfg = graph.config
    path = [
        OdometrySample(
            stamp_ns=stamp,
            position=np.asarray(result.atPose3(key).translation(), dtype=np.float64),
            orientation=quaternion_xyzw(result.atPose3(key)),
            frame_id=cfg.map_frame,
            child_frame_id=cfg.base_frame,
        )
        for key, stamp in sorted(stamps.items(), key=lambda kv: kv[1])
    ]
    try:
        marginals = gtsam.Marginals(factors, result)
    except RuntimeError as exc:
        logger.warning("batch optimum: no marginals (%s); the APs report unit covariances", exc)
        marginals = None
    n_bearings = {ap.txmac: ap.n_bearings for ap in graph.access_points()}
    aps = []
    for txmac, key in graph.ap_keys().items():
        cov = marginals.marginalCovariance(key) if marginals is not None else np.eye(3)
        aps.append(
            AccessPointEstimate(
                txmac, np.asarray(result.atPoint3(key)), cov, n_bearings.get(txmac, 0)
            )
        )
    return BatchResult(path, aps, float(factors.error(result)), int(optimizer.iterations()))
