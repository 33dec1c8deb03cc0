"""The range factors: gtsam's C++ ones where they exist, one CustomFactor where none does.

A range from the tag (``body_T_tag`` of a keyframe pose) to an anchor (a point), read with an
additive bias ``b`` and, optionally, a scale error ``s`` (a ranging clock running fast reads
every range ``(1 + s)`` long: Plaza's ranges are 7% long, which a constant bias only fits at one
distance): ``measured = (1 + s) * |tag - anchor| + b``.

Without a scale: ``RangeFactorWithTransform3D`` / ``RangeFactorWithTransformBias3D`` (C++). With
one, gtsam has no factor: a ``CustomFactor`` with analytic Jacobians (a Python call per
linearisation; ``bench/graph.py --uwb`` measures what it costs).
"""

from typing import Any

import gtsam
import numpy as np


def range_factor(
    pose_key: int,
    anchor_key: int,
    measured: float,
    noise: Any,
    body_T_tag: Any,
    bias_key: int | None = None,
    scale_key: int | None = None,
) -> Any:
    """The factor of one range (bias and scale variables when their keys are given)."""
    if scale_key is not None:
        assert bias_key is not None
        return _scaled_range_factor(
            pose_key, anchor_key, bias_key, scale_key, measured, noise, body_T_tag
        )
    if bias_key is None:
        return gtsam.RangeFactorWithTransform3D(pose_key, anchor_key, measured, noise, body_T_tag)
    return gtsam.RangeFactorWithTransformBias3D(
        pose_key, anchor_key, bias_key, measured, noise, body_T_tag
    )


def _scaled_range_factor(
    pose_key: int,
    anchor_key: int,
    bias_key: int,
    scale_key: int,
    measured: float,
    noise: Any,
    body_T_tag: Any,
) -> Any:
    offset = np.asarray(body_T_tag.translation(), dtype=np.float64)
    skew = np.array(
        [[0.0, -offset[2], offset[1]], [offset[2], 0.0, -offset[0]], [-offset[1], offset[0], 0.0]]
    )

    def error(this: Any, values: Any, H: Any) -> np.ndarray:
        pose = values.atPose3(pose_key)
        R = pose.rotation().matrix()
        tag = pose.translation() + R @ offset
        delta = tag - values.atPoint3(anchor_key)
        distance = max(float(np.linalg.norm(delta)), 1e-9)
        scale = 1.0 + values.atDouble(scale_key)
        if H is not None:
            u = delta / distance
            # Pose3 tangent (rotation, translation): d tag = R (-[offset]x w + v)
            H[0] = scale * np.concatenate([-(u @ R @ skew), u @ R]).reshape(1, 6)
            H[1] = (-scale * u).reshape(1, 3)
            H[2] = np.ones((1, 1))
            H[3] = np.array([[distance]])
        return np.array([scale * distance + values.atDouble(bias_key) - measured])

    return gtsam.CustomFactor(noise, [pose_key, anchor_key, bias_key, scale_key], error)
