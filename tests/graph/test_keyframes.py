"""Keyframes by distance, angle and time; odometry looked up between samples."""

import gtsam
import numpy as np

from wifi_graph_node.keyframes import Keyframe, Keyframes, KeyframeSelector, OdometryHistory
from wifi_graph_node.outliers import ConsistencyGate


def _pose(x, yaw=0.0):
    return gtsam.Pose3(gtsam.Rot3.Yaw(yaw), np.array([x, 0.0, 0.0]))


def test_selector_thresholds():
    s = KeyframeSelector(1.0, 0.3, 2.0)
    last = Keyframe(0, 0, _pose(0.0), np.zeros((6, 6)))
    assert s.is_new_keyframe(None, 0, _pose(0.0))
    assert not s.is_new_keyframe(last, 1_000_000_000, _pose(0.5, 0.1))
    assert s.is_new_keyframe(last, 1_000_000_000, _pose(1.0))
    assert s.is_new_keyframe(last, 1_000_000_000, _pose(0.0, 0.31))
    assert s.is_new_keyframe(last, 2_000_000_000, _pose(0.0))


def test_history_interpolates_and_forgets():
    h = OdometryHistory()
    h.append(0, _pose(0.0, 0.0))
    h.append(100, _pose(1.0, 0.2))
    mid = h.pose_at(25)
    assert np.isclose(mid.rotation().yaw(), 0.05)
    assert 0.2 < mid.x() < 0.3
    assert h.pose_at(150) is None and h.pose_at(-1) is None
    h.append(200, _pose(2.0))
    h.forget_before(150)
    assert h.pose_at(150) is not None and h.pose_at(50) is None


def test_keyframe_before_a_stamp():
    k = Keyframes()
    for i in range(3):
        k.append(Keyframe(i, i * 10, _pose(i), np.zeros((6, 6))))
    assert k.before(-1) is None
    assert k.before(10).index == 1 and k.before(29).index == 2


def test_consistency_gate_rejects_the_odd_one_out():
    gate = ConsistencyGate(window_ns=1000, gate=0.35)
    later = [(300, 0.52), (600, 0.55)]
    assert not gate.is_outlier(b"a", 0, 0.50, later)  # judged by its later neighbours
    assert gate.is_outlier(b"a", 100, 2.0, later)
    assert not gate.is_outlier(b"a", 200, 0.51, later)
