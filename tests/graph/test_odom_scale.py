"""The odometry scale state: fitted from the graph's estimate, taken out of the next steps."""

import gtsam
import numpy as np
import pytest

from wais_ros.core.errors import ConfigError
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.keyframes import Keyframe
from wifi_graph_node.odom_scale import OdometryScale, chord_scale


def test_the_chord_scale_ignores_a_rotation_that_grows_along_the_path():
    t = np.linspace(0.0, 100.0, 101)
    path = np.stack([t, np.zeros_like(t)], axis=1)  # 100 m straight ahead
    bend = np.radians(0.3) * t  # a heading drifting by 30 deg over the path
    curled = np.zeros_like(path)
    curled[1:] = np.cumsum(np.stack([np.cos(bend[:-1]), np.sin(bend[:-1])], axis=1), axis=0)
    assert chord_scale(curled, 0.95 * path) == pytest.approx(0.95, rel=5e-3)
    assert np.isnan(chord_scale(path[:5], path[:5]))


def test_the_scale_divides_the_steps_and_keeps_their_rotation():
    scale = OdometryScale(60.0)
    scale.value = 1.05
    step = gtsam.Pose3(gtsam.Rot3.Yaw(0.2), np.array([1.05, 0.0, 0.021]))
    out = scale.step(step)
    assert np.asarray(out.translation()) == pytest.approx([1.0, 0.0, 0.02])
    assert out.rotation().equals(step.rotation(), 1e-12)


def _keyframes(stamps_s: np.ndarray, xy: np.ndarray) -> list[Keyframe]:
    return [
        Keyframe(i, round(t * 1e9), gtsam.Pose3(gtsam.Rot3(), np.array([x, y, 0.0])), np.eye(6))
        for i, (t, (x, y)) in enumerate(zip(stamps_s, xy, strict=True))
    ]


def test_the_scale_is_fitted_from_the_windows_estimate():
    # 100 s of an odometry 5% long (a lap of a 10 m x 6 m room), and before them 100 s that
    # the window no longer sees, estimated at half the size
    t = np.arange(0.0, 201.0, 1.0)
    angle = 2 * np.pi * t / 50.0
    truth = np.stack([5.0 * np.cos(angle), 3.0 * np.sin(angle)], axis=1)
    frames = _keyframes(t, 1.05 * truth)
    estimate = {}
    for kf, (x, y) in zip(frames, truth, strict=True):
        shrink = 0.5 if kf.stamp_ns < 100e9 else 1.0
        estimate[kf.index] = gtsam.Pose3(gtsam.Rot3(), shrink * np.array([x, y, 0.0]))
    scale = OdometryScale(window_s=99.0)
    asked = []
    scale.update(frames[:-1], lambda i: asked.append(i) or estimate[i])  # index 199: not due
    assert scale.value == 1.0 and not asked
    scale.update(frames[:191], estimate.get)  # the last 99 s, its first 9 estimates shrunk
    assert scale.value > 1.055
    scale.update(frames, estimate.get)
    assert scale.value == pytest.approx(1.05, rel=1e-9) and scale.updates == 2
    short = OdometryScale(window_s=3.0)  # 3 m of path judge nothing
    short.update(frames, estimate.get)
    assert short.value == 1.0 and short.updates == 0


def test_a_negative_scale_window_is_refused():
    with pytest.raises(ConfigError, match="odom_scale_window"):
        WifiGraph(GraphConfig(odom_scale_window=-1.0))
