"""What every bearing algorithm provides to the estimator."""

from collections.abc import Sequence
from typing import Any

import numpy as np

from processing_node.band import Band
from processing_node.search import BearingSearch


class BearingAlgorithm:
    """Per-packet features computed once on arrival, and a bearing from a window of them.

    ``features`` takes the clean CSI of a batch of packets ``(F, n_sub, n_rx, n_tx)``;
    ``bearing`` returns ``(aoa, confidence)`` with the confidence the largest eigenvalue's
    share of the window's spatial covariance (comparable across algorithms). ``bearings``
    serves many windows of one band at once; algorithms that can, vectorise it.
    """

    name = ""

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        self.positions = positions
        self.search = search

    def features(self, csi: np.ndarray, band: Band) -> Sequence[Any]:
        raise NotImplementedError

    def bearing(self, features: list[Any], band: Band) -> tuple[float, float]:
        return self.bearings([features], band)[0]

    def bearings(self, windows: list[list[Any]], band: Band) -> list[tuple[float, float]]:
        return [self.bearing(window, band) for window in windows]
