"""Odometry that drifts like a real VIO, LIO or wheel stack without loop closure.

The true body-frame increments of each step are corrupted and re-integrated:
``dx' = (1 + s_k) dx + n``, ``dyaw' = (1 + s_yaw) dyaw + b_k dt + n``, with a per-run scale
error ``s`` that slowly wanders, a gyro-like yaw bias ``b`` that does a random walk, noise that
grows with the square root of distance (translation) and time (heading), and for ``vio``
occasional tracking jumps. The defaults give odometry-only errors of a few metres over a
20-minute run (the no-loop-closure baselines of the WAIS paper, Section 7.2). The odometry frame
coincides with ``map`` at the first sample, so odometry and truth start at the same pose.
"""

from dataclasses import dataclass

import numpy as np

from wais_ros.tools.sim.drift_models import DriftParameters
from wais_ros.tools.sim.motion import DrivenPath


@dataclass
class DriftedOdometry:
    """Odometry in ``odom`` at the trajectory's samples, with a growing covariance."""

    xy: np.ndarray  # (T, 2)
    yaw: np.ndarray  # (T,)
    speed: np.ndarray  # (T,) body-frame forward speed
    lateral_speed: np.ndarray  # (T,)
    yaw_rate: np.ndarray  # (T,)
    #: (T, 6) diagonal of the pose covariance: x, y, z, roll, pitch, yaw
    variance: np.ndarray
    #: sample indices where a tracking jump happened
    jumps: np.ndarray


def body_increments(truth: DrivenPath) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(dx, dy, dyaw)`` of each step, in the body frame at the step's start."""
    d = np.diff(truth.xy, axis=0)
    c, s = np.cos(truth.yaw[:-1]), np.sin(truth.yaw[:-1])
    return c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], np.diff(truth.yaw)


def integrate(
    xy0: np.ndarray, yaw0: float, dx: np.ndarray, dy: np.ndarray, dyaw: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Poses from body-frame increments (the composition of SE(2) steps)."""
    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(dyaw)])
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    steps = np.column_stack([c * dx - s * dy, s * dx + c * dy])
    xy = np.asarray(xy0, dtype=np.float64) + np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    return xy, yaw


def drift(truth: DrivenPath, p: DriftParameters, rng: np.random.Generator) -> DriftedOdometry:
    """The odometry a source with error model ``p`` reports along ``truth``."""
    dx, dy, dyaw = body_increments(truth)
    n = len(dx)
    dt = np.diff(truth.t)
    ds = np.hypot(dx, dy)
    scale = rng.normal(0.0, p.scale_sigma) + np.cumsum(rng.normal(0.0, 1.0, n) * np.sqrt(dt)) * (
        p.scale_walk
    )
    bias = rng.normal(0.0, p.yaw_bias_sigma) + np.cumsum(rng.normal(0.0, 1.0, n) * np.sqrt(dt)) * (
        p.yaw_bias_walk
    )
    yaw_scale = rng.normal(0.0, p.yaw_scale_sigma)
    trans_noise = rng.normal(0.0, 1.0, (n, 2)) * (p.translation_noise * np.sqrt(ds))[:, None]
    odx = (1.0 + scale) * dx + trans_noise[:, 0]
    ody = (1.0 + scale) * dy + trans_noise[:, 1]
    odyaw = (
        (1.0 + yaw_scale) * dyaw
        + bias * dt
        + rng.normal(0.0, 1.0, n) * p.heading_noise * (np.sqrt(dt))
    )
    jumps = np.flatnonzero(rng.random(n) < p.jump_rate * dt)
    odx[jumps] += rng.normal(0.0, p.jump_translation, len(jumps))
    ody[jumps] += rng.normal(0.0, p.jump_translation, len(jumps))
    odyaw[jumps] += rng.normal(0.0, p.jump_yaw, len(jumps))
    xy, yaw = integrate(truth.xy[0], truth.yaw[0], odx, ody, odyaw)

    travelled = np.concatenate([[0.0], np.cumsum(ds)])
    elapsed = truth.t - truth.t[0]
    var_xy = (
        (p.scale_sigma * travelled) ** 2
        + p.translation_noise**2 * travelled
        + (p.jump_translation**2) * p.jump_rate * elapsed
        + 1e-4
    )
    var_yaw = (
        (p.yaw_bias_sigma * elapsed) ** 2
        + p.heading_noise**2 * elapsed
        + (p.jump_yaw**2) * p.jump_rate * elapsed
        + 1e-5
    )
    planar = np.full(len(xy), 1e-4)
    variance = np.column_stack([var_xy, var_xy, planar, planar * 0.1, planar * 0.1, var_yaw])
    safe_dt = np.concatenate([[1.0], dt])
    return DriftedOdometry(
        xy=xy,
        yaw=yaw,
        speed=np.concatenate([[0.0], odx]) / safe_dt,
        lateral_speed=np.concatenate([[0.0], ody]) / safe_dt,
        yaw_rate=np.concatenate([[0.0], odyaw]) / safe_dt,
        variance=variance,
        jumps=jumps + 1,
    )
