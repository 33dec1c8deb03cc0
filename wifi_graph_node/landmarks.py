"""The landmarks of the graph and their life cycle: start, hold back, re-initialise, restart, load.

A landmark is a fixed point of the building a measurement type observes (an AP for bearings; a
UWB anchor for ranges), of one :class:`LandmarkKind`: its gtsam key character, its
relinearisation threshold and the prior a fixed-lag restart gives it. The registry gives keys,
keeps the initial values in the factor log in step with them, and walks every landmark of every
kind in the order they became known (which fixes the order of factors and values, and so the
answer, bit for bit). What a measurement type knows beyond that (an AP's bearings) lives in its
own subclass of :class:`Landmark`.
"""

import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import gtsam
import numpy as np

from wifi_graph_node.factor_log import FactorLog

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class LandmarkKind:
    """A kind of landmark: its name in logs, key character and solver settings."""

    name: str
    #: gtsam symbol character of its keys (one per kind; the poses use "x")
    char: str
    #: iSAM2 relinearisation threshold of each coordinate (metres)
    relinearize_threshold: float
    #: covariance of the prior it keeps when a fixed lag restarts from its estimate
    restart_covariance: np.ndarray
    #: coordinates of each variable (3: a point; 1: a scalar that lives with the keyframes,
    #: like a range bias, never a landmark of the registry)
    dimension: int = 3


@dataclass(eq=False)
class Landmark:
    """One landmark: its identity within its kind, its graph key once started and its prior."""

    kind: LandmarkKind
    #: what identifies it among its kind (an AP's MAC address)
    ident: bytes
    key: int | None = None
    #: the start it was given: (position, 3x3 covariance)
    prior: tuple[np.ndarray, np.ndarray] | None = None
    reinits: int = 0

    def __str__(self) -> str:
        return f"{self.kind.name} {self.ident.hex(':')}"


class LandmarkRegistry:
    """Every landmark of every kind, in the order they became known, and their keys."""

    def __init__(self, factor_log: FactorLog) -> None:
        self._factor_log = factor_log
        self._kinds: dict[str, LandmarkKind] = {}
        self._landmarks: dict[tuple[str, bytes], Landmark] = {}
        self._next_index: dict[str, int] = {}

    def add_kind(self, kind: LandmarkKind) -> None:
        """Register a kind (once; its key character must be its own)."""
        if kind.char in self._kinds or kind.char == "x":
            raise ValueError(f"landmark key character {kind.char!r} is already taken")
        self._kinds[kind.char] = kind
        self._next_index[kind.char] = 0

    def kinds(self) -> list[LandmarkKind]:
        return list(self._kinds.values())

    def add(self, landmark: Landmark) -> None:
        """A landmark becomes known (discovered, or loaded from a map)."""
        if landmark.kind.char not in self._kinds:
            raise ValueError(f"unregistered landmark kind {landmark.kind.name!r}")
        self._landmarks[landmark.kind.char, landmark.ident] = landmark

    def get(self, kind: LandmarkKind, ident: bytes) -> Landmark | None:
        return self._landmarks.get((kind.char, ident))

    def __iter__(self) -> Iterator[Landmark]:
        return iter(self._landmarks.values())

    def __len__(self) -> int:
        return len(self._landmarks)

    def live_keys(self) -> list[int]:
        """Keys of the started landmarks (a fixed lag re-stamps them so they stay)."""
        return [lm.key for lm in self._landmarks.values() if lm.key is not None]

    def start(
        self,
        landmark: Landmark,
        position: np.ndarray,
        cov: np.ndarray,
        values: gtsam.Values,
        initial: np.ndarray | None = None,
    ) -> None:
        """Give a landmark its key, its prior at ``position`` and its initial value (in this
        step's ``values``): ``initial``, else the prior's position."""
        landmark.key = self._new_key(landmark.kind)
        landmark.prior = (position, cov)
        at = position if initial is None else initial
        values.insert(landmark.key, at)
        self._factor_log.initial.insert(landmark.key, at)
        logger.info("%s starts at (%.2f, %.2f, %.2f)", landmark, at[0], at[1], at[2])

    def hold_back(self, landmark: Landmark) -> None:
        """Undo a start whose step failed: no key, no prior, until it is started again."""
        assert landmark.key is not None
        self._factor_log.initial.erase(landmark.key)
        landmark.key, landmark.prior = None, None

    def reinitialise(self, landmark: Landmark, position: np.ndarray) -> None:
        """Move a started landmark to ``position`` under a new key (keeping its prior's spread)."""
        assert landmark.key is not None and landmark.prior is not None
        landmark.reinits += 1
        self._factor_log.initial.erase(landmark.key)
        prior_cov = landmark.prior[1]
        landmark.key = self._new_key(landmark.kind)
        landmark.prior = (position, prior_cov)
        self._factor_log.initial.insert(landmark.key, position)

    def carry_over(
        self, has: Callable[[int], bool], point: Callable[[int], object]
    ) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """For a restarted solver: key, estimate and restart covariance of each started landmark
        it holds; those it lost (never solved) lose their key and start again."""
        kept = []
        for lm in self._landmarks.values():
            if lm.key is not None and has(lm.key):
                kept.append((lm.key, np.asarray(point(lm.key)), lm.kind.restart_covariance))
            elif lm.key is not None:
                lm.key = None
        return kept

    def _new_key(self, kind: LandmarkKind) -> int:
        index = self._next_index[kind.char]
        self._next_index[kind.char] = index + 1
        return int(gtsam.symbol(kind.char, index))
