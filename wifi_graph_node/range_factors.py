"""The range factors: gtsam's C++ ones where they exist, one CustomFactor where none does.

A range from the tag (``body_T_tag`` of a keyframe pose) to an anchor, read with an additive
bias and, optionally, a scale error ``s`` (a ranging clock running fast reads every range
``(1 + s)`` long: Plaza's ranges are 7% long, which a constant bias only fits at one distance):
``measured = (1 + s) * |tag - anchor| + c * b``. The bias ``b`` is held in light-seconds (``c``
the speed of light): what it is physically, the antennas' and radios' delay, and the unit of
gtsam's pseudorange factor.

A surveyed anchor is a constant of its factors, not a variable: an anchor variable is tied to
every keyframe of the window, so it sits in every separator of iSAM2's Bayes tree and each
update re-eliminates it with the path (office-uwb, ``bench.graph``'s feed: Wi-Fi + UWB took
1.6-2.1x the update median of Wi-Fi alone with 7 anchor variables, 1.0-1.2x with constants).
The factors:

- surveyed anchor with a bias: ``PseudorangeFactorArm`` (C++; a pseudorange to a satellite at
  the anchor, with the tag as its lever arm and the bias as the receiver clock);
- surveyed anchors with a scale: one ``CustomFactor`` per keyframe for all its ranges
  (``scaled_range_group``);
- unknown anchor (a variable), no bias: ``RangeFactorWithTransform3D`` (C++);
- any other (an unknown anchor with a bias or a scale, a surveyed one without a bias): a
  ``CustomFactor`` per range with analytic Jacobians (a Python call per linearisation).
"""

from collections.abc import Sequence
from typing import Any

import gtsam
import numpy as np

#: metres per light-second: the unit of the range bias variables
SPEED_OF_LIGHT = 299_792_458.0


def range_factor(
    pose_key: int,
    anchor: int | np.ndarray,
    measured: float,
    noise: Any,
    body_T_tag: Any,
    bias_key: int | None = None,
    scale_key: int | None = None,
) -> Any:
    """The factor of one range to an anchor (its key, or its surveyed position: a constant),
    with bias (light-seconds) and scale variables when their keys are given."""
    lever = np.asarray(body_T_tag.translation(), dtype=np.float64)
    if isinstance(anchor, np.ndarray):
        if bias_key is not None and scale_key is None:
            return gtsam.PseudorangeFactorArm(
                pose_key, bias_key, measured, anchor, lever, 0.0, noise
            )
    elif bias_key is None and scale_key is None:
        return gtsam.RangeFactorWithTransform3D(pose_key, anchor, measured, noise, body_T_tag)
    return _custom_range_factor(pose_key, anchor, bias_key, scale_key, measured, noise, lever)


def _custom_range_factor(
    pose_key: int,
    anchor: int | np.ndarray,
    bias_key: int | None,
    scale_key: int | None,
    measured: float,
    noise: Any,
    offset: np.ndarray,
) -> Any:
    skew = np.array(
        [[0.0, -offset[2], offset[1]], [offset[2], 0.0, -offset[0]], [-offset[1], offset[0], 0.0]]
    )
    anchor_key = None if isinstance(anchor, np.ndarray) else anchor
    keys = [k for k in (pose_key, anchor_key, bias_key, scale_key) if k is not None]

    def error(this: Any, values: Any, H: Any) -> np.ndarray:
        pose = values.atPose3(pose_key)
        R = pose.rotation().matrix()
        tag = pose.translation() + R @ offset
        position = anchor if anchor_key is None else values.atPoint3(anchor_key)
        delta = tag - position
        distance = max(float(np.linalg.norm(delta)), 1e-9)
        scale = 1.0 if scale_key is None else 1.0 + values.atDouble(scale_key)
        bias = 0.0 if bias_key is None else SPEED_OF_LIGHT * values.atDouble(bias_key)
        if H is not None:
            u = delta / distance
            # Pose3 tangent (rotation, translation): d tag = R (-[offset]x w + v)
            blocks = [scale * np.concatenate([-(u @ R @ skew), u @ R]).reshape(1, 6)]
            if anchor_key is not None:
                blocks.append((-scale * u).reshape(1, 3))
            if bias_key is not None:
                blocks.append(np.array([[SPEED_OF_LIGHT]]))
            if scale_key is not None:
                blocks.append(np.array([[distance]]))
            for i, block in enumerate(blocks):
                H[i] = block
        return np.array([scale * distance + bias - measured])

    return gtsam.CustomFactor(noise, keys, error)


def scaled_range_group(
    pose_key: int,
    bias_key: int,
    scale_key: int,
    ranges: Sequence[tuple[np.ndarray, float, float, Any]],
    huber_k: float,
) -> Any:
    """The ranges of one keyframe to surveyed anchors with a scale, in one CustomFactor: each
    (anchor position, measured, sigma, ``body_T_tag``).

    A scale has no C++ factor, and a Python call per linearisation per range made it the
    graph's largest cost (office-uwb: ~230 linearisations an update, ~16x the new ranges, as
    relinearised poses take their ranges along); one call per keyframe does the same work
    vectorised. Each range stays Huber-robust on its own: its residual is returned as
    ``sign(r) sqrt(2 rho(r))`` (``rho`` Huber's loss of the whitened residual ``r``), so the
    factor's error is the sum of the ranges' Huber losses and its gradient theirs.
    """
    anchors = np.array([r[0] for r in ranges], dtype=np.float64)
    measured = np.array([r[1] for r in ranges], dtype=np.float64)
    sigmas = np.array([r[2] for r in ranges], dtype=np.float64)
    levers = np.array([r[3].translation() for r in ranges], dtype=np.float64)
    k = float(huber_k)
    inverse = 1.0 / sigmas
    jacobian = np.empty((len(measured), 6))

    def error(this: Any, values: Any, H: Any) -> np.ndarray:
        pose = values.atPose3(pose_key)
        R = pose.rotation().matrix()
        delta = levers @ R.T + (pose.translation() - anchors)
        distance = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        scale = 1.0 + values.atDouble(scale_key)
        bias = SPEED_OF_LIGHT * values.atDouble(bias_key)
        r = (scale * distance + (bias - measured)) * inverse
        a = np.abs(r)
        outside = a > k
        e: np.ndarray = r.copy()
        if outside.any():
            e[outside] = np.sign(r[outside]) * np.sqrt(2 * k * a[outside] - k * k)
        if H is not None:
            # d e / d r, over sigma: 1 inside, k / |e| outside
            g = inverse.copy()
            g[outside] *= k / np.abs(e[outside])
            uR = (delta / distance[:, None]) @ R
            # Pose3 tangent (rotation, translation): d tag = R (-[lever]x w + v); lever x uR
            jacobian[:, 0] = levers[:, 1] * uR[:, 2] - levers[:, 2] * uR[:, 1]
            jacobian[:, 1] = levers[:, 2] * uR[:, 0] - levers[:, 0] * uR[:, 2]
            jacobian[:, 2] = levers[:, 0] * uR[:, 1] - levers[:, 1] * uR[:, 0]
            jacobian[:, 3:] = uR
            H[0] = (g * scale)[:, None] * jacobian
            H[1] = (g * SPEED_OF_LIGHT)[:, None]
            H[2] = (g * distance)[:, None]
        return e

    noise = gtsam.noiseModel.Unit.Create(len(measured))
    return gtsam.CustomFactor(noise, [pose_key, bias_key, scale_key], error)
