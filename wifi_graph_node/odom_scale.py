"""The odometry's scale error, which azimuths cannot see, read back from the graph's estimate.

A VIO a few percent long stretches every odometry step; azimuths to APs are blind to a uniform
scale of the map, so only what measures distance corrects it: elevations against the AP
heights (``ap_height``), UWB ranges. The graph weighs those against confident odometry steps and
takes out only part of the stretch. This state closes the loop: every ``_EVERY`` keyframes it
compares the path of the keyframes of the last ``odom_scale_window`` seconds in their raw
odometry with their estimate (chords of about 10 m, which a drifting heading does not
shorten), and divides the next odometry steps by the scale it finds (a slowly varying scale,
one value per stretch of keyframes). The fixed point is the scale the distance measurements
see: if the graph takes out a share ``w`` of the stretch left, each window removes ``w`` of it,
whatever ``w``; so it is as right as they are, and it moves as fast as ``w`` is large.

Off by default (``odom_scale_window: 0``): on simulated ``office`` elevations do not see the
scale. From a level radio an elevation observes ``h / (s d)`` only, AP height against map scale,
so the scale rests on the ``ap_height`` prior (0.3 m on 2.25 m, 5 APs: about 6%) against
confident VIO steps. Even with elevations chosen by the elevation the estimate predicts
(unbiased; tried, not kept: the ATE over seeds 0-11 got worse), the state settled at 1.008 on
seed 1 (VIO 5% long) and 1.015 on seed 3 (2.5% short). The elevations the graph keeps
by their measured value (``elevation_min``) read 1.9 deg high (median; +0.08 deg over all):
PCAB clips ``cos(elevation)`` at the horizon (14-61% of readings at 5-20 deg are 0), so among
low readings only those noise pushed up survive, and the APs look 11% close. That shrinks the
map: with a 300 s window the ATE median goes 0.39 -> 0.36, 0.59 -> 0.54, 0.28 -> 0.30 and
0.39 -> 0.42 m on seeds 0, 1, 2 and 11 (it suits a long VIO, hurts a short one).

Not a variable of the factor graph: the odometry stays ``BetweenFactorPose3`` (a scale key
needs a factor of its own on every step, a Python ``CustomFactor`` 18x slower).
"""

from collections.abc import Callable, Sequence
from typing import Any

import gtsam
import numpy as np

from wifi_graph_node.keyframes import Keyframe

#: the scale is re-estimated every this many keyframes
_EVERY = 10
#: the keyframes of the window must span this much path (metres) to judge a scale
_MIN_PATH_M = 20.0
#: keyframes between the two ends of a chord (about as many metres)
_CHORD = 10
#: the scale stays within this range (a VIO/LIO/wheel odometry off by more is broken)
_LIMITS = (0.8, 1.25)


def chord_scale(source: np.ndarray, target: np.ndarray, span: int = _CHORD) -> float:
    """How much longer ``target``'s path is than ``source``'s: the ratio of their summed chords
    between points ``span`` apart (blind to the rotation a drifting heading adds, which bends
    a whole path and would shorten a rigid fit's scale)."""
    if len(source) <= span:
        return float("nan")
    reach = float(np.sum(np.linalg.norm(source[span:] - source[:-span], axis=1)))
    if reach <= 0.0:
        return float("nan")
    return float(np.sum(np.linalg.norm(target[span:] - target[:-span], axis=1))) / reach


class OdometryScale:
    """The odometry's current scale (1.0 until a window of path has been estimated)."""

    def __init__(self, window_s: float) -> None:
        self.window_ns = round(window_s * 1e9)
        self.value = 1.0
        self.updates = 0

    def step(self, step: gtsam.Pose3) -> gtsam.Pose3:
        """An odometry step with the scale taken out."""
        return gtsam.Pose3(step.rotation(), np.asarray(step.translation()) / self.value)

    def update(self, frames: Sequence[Keyframe], pose_of: Callable[[int], Any]) -> None:
        """Re-fit the scale from the keyframes of the window (every ``_EVERY`` keyframes) and
        their estimates (``pose_of(index)``: gtsam.Pose3; a fixed lag's as they left it)."""
        if not frames or frames[-1].index % _EVERY != 0:
            return
        start = frames[-1].stamp_ns - self.window_ns
        odom, est = [], []
        for kf in reversed(frames):
            if kf.stamp_ns < start:
                break
            odom.append(np.asarray(kf.odom.translation())[:2])
            est.append(np.asarray(pose_of(kf.index).translation())[:2])
        if len(odom) < 3:
            return
        odom_xy = np.array(odom)
        if np.sum(np.linalg.norm(np.diff(odom_xy, axis=0), axis=1)) < _MIN_PATH_M:
            return
        c = chord_scale(odom_xy, np.array(est))
        if np.isfinite(c) and c > 0:
            self.value = float(np.clip(1.0 / c, *_LIMITS))
            self.updates += 1
