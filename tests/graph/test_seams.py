"""The graph's seams: a second measurement type plugs in, the landmark life cycle, the window
policies, and the counted covariance fallback."""

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np
import pytest

from tests.graph.world import feed, make_world
from wais_ros.tools.evaluation.trajectory import ap_errors, trajectory_errors
from wifi_graph_node import factors
from wifi_graph_node.batch import batch_optimum
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.factor_log import FactorLog
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.keyframes import Keyframe, Keyframes, pose_key
from wifi_graph_node.landmarks import Landmark, LandmarkKind, LandmarkRegistry
from wifi_graph_node.measurement import GraphParts, KeyframeStep
from wifi_graph_node.smoother import FixedLagSmoother, WholeGraphSmoother, isam2_params

ANCHOR = LandmarkKind("UWB anchor", "u", 0.25, np.diag([0.25, 0.25, 1.0]))


@dataclass(eq=False)
class _Anchor(Landmark):
    #: (keyframe index, measured range in metres)
    ranges: list[tuple[int, float]] = field(default_factory=list)


class _RangeType:
    """A measurement type written against the registration point only: a range from the robot
    to one surveyed anchor at every keyframe (from the world's truth, with noise)."""

    def __init__(self, world: Any, anchor: np.ndarray | None, sigma: float = 0.05) -> None:
        self.truth = {s.stamp_ns: s.position for s in world.truth}
        self.anchor, self.sigma = anchor, sigma
        self.rng = np.random.default_rng(0)
        self.built: list[_Ranges] = []

    def landmark_kinds(self, config: GraphConfig) -> Sequence[LandmarkKind]:
        return [ANCHOR]

    def __call__(self, parts: GraphParts) -> "_Ranges":
        self.built.append(_Ranges(self, parts))
        return self.built[-1]


class _Ranges:
    def __init__(self, spec: _RangeType, parts: GraphParts) -> None:
        self.spec, self.parts = spec, parts
        self.anchor = _Anchor(ANCHOR, b"\x01")
        parts.landmarks.add(self.anchor)
        self.noise = gtsam.noiseModel.Isotropic.Sigma(1, spec.sigma)

    def _factor(self, index: int, measured: float) -> Any:
        return gtsam.RangeFactor3D(pose_key(index), self.anchor.key, measured, self.noise)

    def factors_for_keyframe(self, step: KeyframeStep) -> tuple[list[Any], list[Landmark]]:
        if self.spec.anchor is None:
            return [], []
        started: list[Landmark] = []
        new: list[Any] = []
        if self.anchor.key is None:
            surveyed = self.spec.anchor + np.array([0.2, -0.1, 0.0])
            self.parts.landmarks.start(self.anchor, surveyed, np.eye(3) * 0.3**2, step.values)
            new.append(factors.ap_prior(self.anchor.key, *self.anchor.prior))
            started.append(self.anchor)
        truth = self.spec.truth[step.keyframe.stamp_ns]
        measured = float(np.linalg.norm(truth - self.spec.anchor)) + self.spec.rng.normal(
            0.0, self.spec.sigma
        )
        self.anchor.ranges.append((step.keyframe.index, measured))
        self.parts.counters.count("ranges")
        new.append(self._factor(step.keyframe.index, measured))
        return new, started

    def factors(self) -> list[Any]:
        if self.anchor.key is None:
            return []
        return [factors.ap_prior(self.anchor.key, *self.anchor.prior)] + [
            self._factor(i, r) for i, r in self.anchor.ranges
        ]

    def hold_back(self, started: Sequence[Landmark]) -> None:
        if self.anchor in started:
            self.parts.landmarks.hold_back(self.anchor)

    def forget_before(self, first_in_window: int) -> None:
        self.anchor.ranges = [(i, r) for i, r in self.anchor.ranges if i >= first_in_window]

    def after_update(self, step: KeyframeStep) -> None:
        pass

    def oldest_needed_ns(self, cut_ns: int) -> int:
        return cut_ns


def _config(world: Any, **overrides: Any) -> GraphConfig:
    # the graph's own UWB ranges off: the fake range type here takes their key character
    return GraphConfig(radio_pose=world.radio_pose, use_uwb=False, **overrides)


def test_a_second_measurement_type_adds_its_factors_and_landmarks():
    world = make_world(seed=3, duration_s=120.0)
    anchor = np.array([12.0, 8.0, 2.0])
    ranges = _RangeType(world, anchor)
    g = WifiGraph(_config(world, fixed_lag=0.0), extra_measurements=[ranges])
    ours = trajectory_errors(feed(g, world), world.truth)
    alone = WifiGraph(_config(world, fixed_lag=0.0))
    without = trajectory_errors(feed(alone, world), world.truth)
    graph, initial = g.graph_and_initial()
    bearings_only, _ = alone.graph_and_initial()
    # one prior and one range per keyframe, beside exactly the bearing graph's factors
    assert g.counters["ranges"] == g.counters["keyframes"]
    assert graph.size() == bearings_only.size() + 1 + g.counters["ranges"]
    key = ranges.built[0].anchor.key
    assert gtsam.Symbol(key).chr() == ord("u") and initial.exists(key)
    assert np.linalg.norm(g.current_estimate().atPoint3(key) - anchor) < 0.3
    assert ap_errors(g.access_points(), world.aps)["ap_found"] == 1.0
    assert ours["ate_median_m"] < without["ate_median_m"]
    batch = batch_optimum(g)
    assert np.isfinite(batch.error) and len(batch.path) == g.counters["keyframes"]


def test_a_registered_type_that_measures_nothing_changes_nothing():
    world = make_world(seed=3, duration_s=60.0)
    idle = WifiGraph(_config(world), extra_measurements=[_RangeType(world, anchor=None)])
    alone = WifiGraph(_config(world))
    assert [o.position.tolist() for o in feed(idle, world)] == [
        o.position.tolist() for o in feed(alone, world)
    ]


def test_a_fixed_lag_forgets_a_measurement_types_old_factors():
    world = make_world(seed=3, duration_s=90.0)
    ranges = _RangeType(world, np.array([12.0, 8.0, 2.0]))
    g = WifiGraph(_config(world, fixed_lag=20.0), extra_measurements=[ranges])
    feed(g, world)
    kept = ranges.built[0].anchor.ranges
    assert 0 < len(kept) < g.counters["ranges"] / 2  # the window's, not the run's


def test_a_failed_marginal_is_counted_and_warned_once(caplog):
    world = make_world(seed=3, duration_s=90.0)
    g = WifiGraph(_config(world))
    feed(g, world)
    solved = g.access_points()

    def failing(key: int) -> None:
        raise RuntimeError("Indeterminate linear system detected while working near variable 7")

    g._smoother.marginal = failing
    with caplog.at_level(logging.WARNING, logger="wifi_graph_node"):
        first, second = g.access_points(), g.access_points()
    n = len(solved)
    assert n == len(world.aps) and g.counters["marginal_fallbacks/indeterminant_system"] == 2 * n
    warnings = [r for r in caplog.records if "marginal" in r.getMessage()]
    assert len(warnings) == 1 and warnings[0].levelno == logging.WARNING
    # positions as solved; the covariance is the AP's start prior (the horizontal std 1 km)
    assert [a.position.tolist() for a in first] == [a.position.tolist() for a in solved]
    assert all(np.sqrt(a.covariance[0, 0]) == pytest.approx(1e3) for a in second)


def test_the_landmark_life_cycle_keeps_keys_and_initial_values_in_step():
    log = FactorLog(keep_all=True)
    registry = LandmarkRegistry(log)
    ap_kind = LandmarkKind("AP", "l", 0.25, np.eye(3))
    registry.add_kind(ap_kind)
    registry.add_kind(ANCHOR)
    with pytest.raises(ValueError, match="taken"):
        registry.add_kind(LandmarkKind("other", "l", 0.1, np.eye(3)))
    with pytest.raises(ValueError, match="unregistered"):
        registry.add(Landmark(LandmarkKind("wall", "w", 0.1, np.eye(3)), b"w"))
    ap, anchor = Landmark(ap_kind, b"a"), Landmark(ANCHOR, b"b")
    registry.add(ap)
    registry.add(anchor)
    values = gtsam.Values()
    registry.start(ap, np.array([1.0, 2.0, 3.0]), np.eye(3) * 4.0, values)
    registry.start(anchor, np.zeros(3), np.eye(3), values)
    assert [gtsam.Symbol(k).string() for k in registry.live_keys()] == ["l0", "u0"]
    assert values.size() == log.initial.size() == 2
    registry.reinitialise(ap, np.array([5.0, 2.0, 3.0]))
    assert gtsam.Symbol(ap.key).string() == "l1" and ap.reinits == 1
    assert np.array_equal(ap.prior[1], np.eye(3) * 4.0)
    assert not log.initial.exists(gtsam.symbol("l", 0)) and log.initial.exists(ap.key)
    registry.hold_back(anchor)
    assert anchor.key is None and anchor.prior is None and log.initial.size() == 1
    # a restarted solver that lost the AP: it loses its key and starts again later
    assert registry.carry_over(lambda key: False, lambda key: np.zeros(3)) == []
    assert ap.key is None and registry.live_keys() == []


def _frames(stamps_s: list[float]) -> Keyframes:
    frames = Keyframes()
    for i, s in enumerate(stamps_s):
        frames.append(Keyframe(i, round(s * 1e9), gtsam.Pose3(), np.zeros((6, 6))))
    return frames


def test_each_smoother_carries_its_window_policy():
    params = isam2_params("gauss_newton", 0.1, {"l": 0.25}, 1)
    frames = _frames([0.0, 5.0, 10.0, 15.0, 20.0])
    lag = FixedLagSmoother(params, lag_s=8.0)
    assert [f.index for f in lag.leaving(frames, round(20e9))] == [0, 1, 2]
    assert lag.leaving(frames, round(20e9)) == [] and lag.first_in_window(frames) == 3
    # never the latest keyframe, however old
    assert [f.index for f in lag.leaving(frames, round(100e9))] == [3]
    assert not lag.needs_all_factors and not lag.holds(pose_key(0), gtsam.Values())
    whole = WholeGraphSmoother(params)
    assert whole.leaving(frames, round(100e9)) == [] and whole.first_in_window(frames) == 0
    assert whole.needs_all_factors and whole.holds(pose_key(0), gtsam.Values())
