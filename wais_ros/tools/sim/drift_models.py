"""Drift presets of the odometry models ``vio``, ``lio`` and ``wheel`` (see ``odometry``).

Tuned so that odometry alone drifts like the no-loop-closure baselines of the WAIS paper
(Section 7.2, Fig. 9c): a few metres of median error over a 20-minute, 400 m run for ``vio``,
less for ``lio``, more for ``wheel``.
"""

from dataclasses import dataclass, fields, replace

import numpy as np


@dataclass(frozen=True)
class DriftParameters:
    """Error model of one odometry source (all standard deviations)."""

    #: per-run translation scale error (fraction)
    scale_sigma: float
    #: random walk of that scale, per sqrt(second)
    scale_walk: float
    #: per-run rotation scale error (fraction)
    yaw_scale_sigma: float
    #: constant yaw-rate bias, rad/s
    yaw_bias_sigma: float
    #: random walk of the bias, rad/s per sqrt(second)
    yaw_bias_walk: float
    #: translation noise, metres per sqrt(metre driven), each axis
    translation_noise: float
    #: heading noise, rad per sqrt(second)
    heading_noise: float
    #: tracking jumps per second
    jump_rate: float = 0.0
    #: size of a jump in translation (m) and heading (rad)
    jump_translation: float = 0.0
    jump_yaw: float = 0.0


_DEG = np.pi / 180.0
_PER_MIN = 1.0 / 60.0

PRESETS = {
    "vio": DriftParameters(
        scale_sigma=0.02,
        scale_walk=2e-4,
        yaw_scale_sigma=0.01,
        yaw_bias_sigma=2.0 * _DEG * _PER_MIN,
        yaw_bias_walk=0.2 * _DEG * _PER_MIN,
        translation_noise=0.01,
        heading_noise=0.05 * _DEG,
        jump_rate=0.25 * _PER_MIN,
        jump_translation=0.15,
        jump_yaw=3.0 * _DEG,
    ),
    "lio": DriftParameters(
        scale_sigma=0.008,
        scale_walk=1e-4,
        yaw_scale_sigma=0.005,
        yaw_bias_sigma=1.0 * _DEG * _PER_MIN,
        yaw_bias_walk=0.1 * _DEG * _PER_MIN,
        translation_noise=0.005,
        heading_noise=0.03 * _DEG,
    ),
    "wheel": DriftParameters(
        scale_sigma=0.03,
        scale_walk=3e-4,
        yaw_scale_sigma=0.02,
        yaw_bias_sigma=3.0 * _DEG * _PER_MIN,
        yaw_bias_walk=0.3 * _DEG * _PER_MIN,
        translation_noise=0.02,
        heading_noise=0.1 * _DEG,
    ),
}


def drift_parameters(model: str, overrides: dict[str, float] | None = None) -> DriftParameters:
    """A preset with a scenario's overrides; ValueError naming an unknown or negative one."""
    if model not in PRESETS:
        raise ValueError(f"unknown odometry model '{model}' (use {', '.join(PRESETS)})")
    params = PRESETS[model]
    overrides = overrides or {}
    names = {f.name for f in fields(DriftParameters)}
    for key, value in overrides.items():
        if key not in names:
            raise ValueError(f"unknown drift parameter '{key}' (known: {', '.join(sorted(names))})")
        if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
            raise ValueError(f"{key} must be a number >= 0, got {value!r}")
    return replace(params, **{k: float(v) for k, v in overrides.items()})
