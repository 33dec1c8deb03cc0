"""What every bearing algorithm provides to the estimator."""

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from processing_node.band import Band
from processing_node.search import BearingSearch


class Arrival(NamedTuple):
    """The direct path a window's bearing algorithm found."""

    #: bearing in the radio frame, radians in (-pi, pi]
    aoa: float
    #: the largest eigenvalue's share of the window's spatial covariance (any algorithm)
    confidence: float
    #: radians above the radio's x-y plane; NaN from algorithms that do not measure it
    elevation: float = float("nan")


class BearingAlgorithm:
    """Per-packet features computed once on arrival, and an :class:`Arrival` from a window.

    ``features`` takes the clean CSI of a batch of packets ``(F, n_sub, n_rx, n_tx)``;
    ``bearing`` returns the window's arrival. ``bearings`` serves many windows of one band at
    once; algorithms that can, vectorise it.
    """

    name = ""

    def __init__(self, positions: np.ndarray, search: BearingSearch) -> None:
        self.positions = positions
        self.search = search

    def features(self, csi: np.ndarray, band: Band) -> np.ndarray | Sequence[Any]:
        raise NotImplementedError

    def bearing(self, features: list[Any], band: Band) -> Arrival:
        return self.bearings([features], band)[0]

    def bearings(self, windows: list[list[Any]], band: Band) -> list[Arrival]:
        return [self.bearing(window, band) for window in windows]
