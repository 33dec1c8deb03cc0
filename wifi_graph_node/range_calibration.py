"""The ranging's calibration states: a range bias (common or per link) and a range scale.

Ranges read long: by a bias of the hardware and antennas, and, when the ranging clock runs
fast, by a scale (Plaza: 7% at every distance, which a constant bias fits at one distance
only); the scale starts only when the ranges observe it (:meth:`RangeCalibration.
observe`). Each is a chain of scalar variables (keys ``b``, ``s``), a new one every
``uwb_bias_period`` seconds of keyframes with ranges (one per keyframe cost 7 ms per update on
the office), tied by a random walk (``uwb_bias_walk``, ``uwb_scale_walk`` per sqrt second).
Living with the keyframes (a fixed lag marginalises each after its lag), nothing has to be kept
alive; a chain whose last variable the solver no longer holds starts again from its last
estimate with its prior's std.

A bias variable is held in light-seconds (``range_factors``: a surveyed anchor's factor is
gtsam's pseudorange factor, whose clock bias is a time); the parameters and :meth:`biases`
stay in metres.
"""

from dataclasses import dataclass
from typing import Any

import gtsam
import numpy as np

from wifi_graph_node.landmarks import LandmarkKind
from wifi_graph_node.measurement import GraphParts, KeyframeStep
from wifi_graph_node.range_factors import SPEED_OF_LIGHT

BIAS_CHAR = "b"
SCALE_CHAR = "s"
#: variables of one chain kind per keyframe step at most (common: 1; per anchor: one each)
_CHAIN_SLOTS = 64
#: fused ranges before their spread is judged (20 put its std within ~16%)
SCALE_MIN_RANGES = 20
#: metres the fused ranges of each bias chain must spread (std, pooled) for the scale to start
SCALE_MIN_SPREAD_M = 3.0


@dataclass
class _Chain:
    """One random walk of a scalar: its last variable and estimate."""

    slot: int
    key: int | None = None
    stamp_ns: int = 0
    value: float = 0.0


class RangeCalibration:
    """The bias and scale chains of the ranges (see the module docstring)."""

    @staticmethod
    def kinds() -> list[LandmarkKind]:
        """The scalar variable kinds (their iSAM2 relinearisation thresholds)."""
        return [
            LandmarkKind("UWB range bias", BIAS_CHAR, 0.2 / SPEED_OF_LIGHT, np.eye(1), dimension=1),
            LandmarkKind("UWB range scale", SCALE_CHAR, 0.01, np.eye(1), dimension=1),
        ]

    def __init__(self, parts: GraphParts) -> None:
        self._parts = parts
        self.config = parts.config
        #: key character -> chain name ("" = common) -> chain
        self._chains: dict[str, dict[str, _Chain]] = {}
        #: (keyframe index, factor) of every chain prior and random-walk step kept
        self._factors: list[tuple[int, Any]] = []
        self._keys: list[tuple[int, int]] = []
        self._period_ns = round(parts.config.uwb_bias_period * 1e9)
        #: bias chain -> (count, mean, sum of squared deviations) of its fused ranges
        self._spread: dict[str | None, tuple[int, float, float]] = {}
        #: the scale starts at the next keyframe step (``_scale_due``: after this update)
        self.scale_started = self._scale_due = False

    def chain_of(self, anchor: str) -> str | None:
        """The bias chain a range of ``anchor`` belongs to (None: no bias)."""
        if self.config.uwb_bias == "none":
            return None
        return anchor if self.config.uwb_bias == "per_anchor" else ""

    def keys(
        self, bias_chain: str | None, step: KeyframeStep, new: list[Any]
    ) -> tuple[int | None, int | None]:
        """The bias (light-seconds) and scale variables of a range entering at this step
        (None: not estimated); new variables go into ``step.values``, their factors into
        ``new``."""
        cfg = self.config
        bias_key = scale_key = None
        if bias_chain is not None:
            bias_key = self._key(
                bias_chain,
                BIAS_CHAR,
                cfg.uwb_bias_initial / SPEED_OF_LIGHT,
                cfg.uwb_bias_sigma / SPEED_OF_LIGHT,
                cfg.uwb_bias_walk / SPEED_OF_LIGHT,
                step,
                new,
            )
        if self.scale_started and bias_chain is not None:
            scale_key = self._key(
                "", SCALE_CHAR, 0.0, cfg.uwb_scale_sigma, cfg.uwb_scale_walk, step, new
            )
        return bias_key, scale_key

    def observe(self, range_m: float, bias_chain: str | None) -> None:
        """Count a fused range towards starting the range scale (for the ranges after).

        A scale is the ranges' length against the map's, which a survey gives (surveyed
        anchors) or the odometry (mapped anchors are placed by the ranges at tag positions
        the odometry spaced: there the scale is only as good as the odometry's, Plaza's wheels
        against its 7%; with no odometry no anchor can be mapped). Beside a bias, a scale
        shows only as ``s * (d - mean d)``: while the fused ranges of each bias chain spread
        (std) less than ``SCALE_MIN_SPREAD_M`` the two trade (a 2% scale over 1 m is 2 cm,
        under a range's noise), and the librsf labyrinth's 0.2-3.4 m ranges took the scale
        to -1 with the bias at the mean range, which fits any path."""
        if not self.config.uwb_range_scale or self._scale_due:
            return
        n, mean, m2 = self._spread.get(bias_chain, (0, 0.0, 0.0))
        n += 1
        delta = range_m - mean
        mean += delta / n
        self._spread[bias_chain] = (n, mean, m2 + delta * (range_m - mean))
        total = sum(v[0] for v in self._spread.values())
        pooled = sum(v[2] for v in self._spread.values()) / total
        self._scale_due = total >= SCALE_MIN_RANGES and pooled >= SCALE_MIN_SPREAD_M**2

    def corrected(self, range_m: float, bias_chain: str | None) -> float:
        """A range with the latest estimates of its bias and the scale taken out."""
        bias = 0.0
        if bias_chain is not None:
            chain = self._chains.get(BIAS_CHAR, {}).get(bias_chain)
            bias = (
                SPEED_OF_LIGHT * chain.value if chain is not None else self.config.uwb_bias_initial
            )
        return (range_m - bias) / (1.0 + self.scale())

    def biases(self) -> dict[str, float]:
        """Bias chain name ("" = common) -> its latest estimate (metres)."""
        return {
            name: SPEED_OF_LIGHT * chain.value
            for name, chain in self._chains.get(BIAS_CHAR, {}).items()
        }

    def scale(self) -> float:
        """The latest estimate of the range scale error (0 when not estimated)."""
        chain = self._chains.get(SCALE_CHAR, {}).get("")
        return chain.value if chain is not None else 0.0

    def factors(self) -> list[Any]:
        """Every prior and random-walk step kept (a rebuild, the batch optimum)."""
        return [f for _, f in self._factors]

    def n_factors(self) -> int:
        return len(self._factors)

    def forget_before(self, first_in_window: int) -> None:
        """Drop the variables (initial values) and factors of keyframes left the window."""
        self._factors = [(i, f) for i, f in self._factors if i >= first_in_window]
        initial = self._parts.factor_log.initial
        while self._keys and self._keys[0][0] < first_in_window:
            _, key = self._keys.pop(0)
            if initial.exists(key):
                initial.erase(key)

    def after_update(self) -> None:
        """Keep each chain's latest estimate; start the scale when it became due."""
        smoother = self._parts.smoother
        for chain in (c for chains in self._chains.values() for c in chains.values()):
            if chain.key is not None and smoother.has(chain.key):
                chain.value = smoother.scalar(chain.key)
        if self._scale_due and not self.scale_started:
            self.scale_started = True
            # the bias beside a scale is another state than the bias alone, which took the
            # scale in at the mean distance: its chains start again from their prior (their
            # random walk could not take a 5% scale's metre back in minutes)
            for chain in self._chains.get(BIAS_CHAR, {}).values():
                chain.key = None

    def latest_key(self, char: str, name: str = "") -> int | None:
        """The last variable of a chain (None before its first)."""
        chain = self._chains.get(char, {}).get(name)
        return chain.key if chain is not None else None

    def _key(
        self,
        name: str,
        char: str,
        initial: float,
        prior_sigma: float,
        walk: float,
        step: KeyframeStep,
        new: list[Any],
    ) -> int:
        """This step's variable of a chain (created, tied to the last one by a random walk, or
        by a prior at its last estimate when the solver no longer holds the last)."""
        chains = self._chains.setdefault(char, {})
        chain = chains.get(name)
        if chain is None:
            if len(chains) >= _CHAIN_SLOTS:
                raise ValueError(f"more than {_CHAIN_SLOTS} range calibration chains")
            chain = chains[name] = _Chain(len(chains), value=initial)
        stamp = step.keyframe.stamp_ns
        last = chain.key
        held = last is not None and self._parts.smoother.holds(last, step.values)
        if last is not None and held and stamp - chain.stamp_ns < self._period_ns:
            return last
        index = step.keyframe.index
        key = int(gtsam.symbol(char, index * _CHAIN_SLOTS + chain.slot))
        factor: Any
        if last is not None and held:
            dt = max((stamp - chain.stamp_ns) / 1e9, 1e-3)
            noise = gtsam.noiseModel.Isotropic.Sigma(1, walk * np.sqrt(dt))
            factor = gtsam.BetweenFactorDouble(last, key, 0.0, noise)
        else:
            noise = gtsam.noiseModel.Isotropic.Sigma(1, prior_sigma)
            factor = gtsam.PriorFactorDouble(key, chain.value, noise)
        step.values.insert(key, chain.value)
        self._parts.factor_log.initial.insert(key, chain.value)
        self._keys.append((index, key))
        self._factors.append((index, factor))
        new.append(factor)
        chain.key, chain.stamp_ns = key, stamp
        return key
