"""The registration point of measurement types: what a kind of measurement gives the graph.

The graph itself knows odometry keyframes only. Everything else it fuses is a measurement type:
a module with a class that satisfies :class:`MeasurementType` (its landmark kinds, built before
the solver, which needs their relinearisation thresholds) and builds a :class:`Measurement`
from the :class:`GraphParts` it may use. Bearings to Wi-Fi APs (``wifi_graph_node.bearings``)
are the first, UWB ranges (``wifi_graph_node.ranges``, with ``use_uwb``) the second, their
reflections off walls (``wifi_graph_node.walls``, with ``use_uwb_walls``; it uses the ranges'
anchor landmarks through ``parts.landmarks``, not their code) another;
``WifiGraph(config, extra_measurements=[...])`` adds more.

How a type plugs in without editing the others (as ``ranges`` did):

- a ``LandmarkKind("UWB anchor", "u", ...)`` (its own key character) and a ``Landmark``
  subclass for an anchor with its ranges;
- a class whose ``add(range)`` buffers ranges and whose ``factors_for_keyframe(step)``, at each
  keyframe, returns the range factors (e.g. ``gtsam.RangeFactor3D``-like, pose key from
  ``keyframes.pose_key``) of the ranges whose time has come, and the anchors it started through
  ``parts.landmarks.start`` (inserting their values into ``step.values``);
- ``factors()`` (all its factors, for a rebuild and the batch optimum), ``hold_back``,
  ``after_update``, ``forget_before`` and ``oldest_needed_ns`` as below;
- register it (``WifiGraph`` builds ``Ranges`` itself under ``use_uwb``; another type is
  passed as ``extra_measurements``) and give the node a subscription that calls its ``add``;
- scalar variables (a range bias) are a ``LandmarkKind`` of ``dimension=1`` that lives with
  the keyframes (``range_calibration``).

The graph calls each registered type in registration order (bearings first), so adding one
changes nothing of the others' factor order.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from wais_ros.core.counters import Counters
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.estimate_cache import EstimateCache
from wifi_graph_node.factor_log import FactorLog
from wifi_graph_node.keyframes import Keyframe, Keyframes, OdometryHistory
from wifi_graph_node.landmarks import Landmark, LandmarkKind, LandmarkRegistry
from wifi_graph_node.smoother import SmootherProtocol


@dataclass
class KeyframeStep:
    """One keyframe's step: what a measurement type adds its factors and landmarks to."""

    keyframe: Keyframe
    #: the initial estimate of the new keyframe in ``map`` (gtsam.Pose3)
    pose: Any
    #: the new values of this step (gtsam.Values): a starting landmark inserts its own
    values: Any
    #: measurements at or before this stamp enter now or never (odometry + ``bearing_delay``)
    cut_ns: int
    first: bool


@dataclass
class GraphParts:
    """What a measurement type may use of the graph (shared, not copied)."""

    config: GraphConfig
    counters: Counters
    keyframes: Keyframes
    odometry: OdometryHistory
    #: the radio (sensor) frame in ``base_link`` (gtsam.Pose3)
    radio: Any
    smoother: SmootherProtocol
    estimates: EstimateCache
    landmarks: LandmarkRegistry
    factor_log: FactorLog
    measurements: list["Measurement"] = field(default_factory=list)

    def all_factors(self) -> Any:
        """Every factor kept: the odometry, then each measurement type's (a rebuild)."""
        return self.factor_log.graph(f for m in self.measurements for f in m.factors())


class Measurement(Protocol):
    """A kind of measurement in the graph (see the module docstring)."""

    def factors_for_keyframe(self, step: KeyframeStep) -> tuple[list[Any], list[Landmark]]:
        """The factors of the measurements whose time has come, and the landmarks they started."""

    def factors(self) -> list[Any]:
        """Every factor it keeps on started landmarks (a rebuild, the batch optimum)."""

    def hold_back(self, started: Sequence[Landmark]) -> None:
        """The step that started these landmarks (of any type) failed: undo its own starts."""

    def forget_before(self, first_in_window: int) -> None:
        """Without ``batch_history``: drop what is kept for keyframes before this index."""

    def after_update(self, step: KeyframeStep) -> None:
        """After the step (e.g. re-initialise landmarks whose measurements keep missing them)."""

    def oldest_needed_ns(self, cut_ns: int) -> int:
        """The oldest stamp a measurement still to enter may need odometry at."""


class MeasurementType(Protocol):
    """What registers a measurement type: its landmark kinds, and how to build it."""

    def landmark_kinds(self, config: GraphConfig) -> Sequence[LandmarkKind]:
        """The kinds of landmark it brings (before the solver is built)."""

    def __call__(self, parts: GraphParts) -> Measurement:
        """The measurement type working on this graph."""
