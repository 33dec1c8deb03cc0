"""The reflected-path factor: one reflection off a wall, the virtual-transmitter geometry (eq. 1).

A wall landmark is a Point3 ``(theta, d, 0)``: the vertical plane ``n . x = d`` in ``map``, with
``n = (cos theta, sin theta)`` pointing into the room. The third coordinate is unused (held at
0 by the wall's prior) so that the landmark life cycle, whose priors, rebuilds and fixed-lag
restarts handle points, serves walls unchanged. The wall mirrors the anchor ``A`` (a UWB anchor
landmark, surveyed or mapped) to the virtual transmitter ``V = A - 2 (n . A - d) n``; the tag
``T`` (a keyframe pose composed with ``body_T_tag``) hears the reflection ``|T - V| - |T - A|``
after the direct path: the reflection's excess (TDoA x c), the residual of the UWB paper's
eq. 2. The excess rather than the reflected length ``range + excess``: the two differ by the
direct range, which has its own factor (``ranges``), and the excess carries neither the range
bias nor a direct path's NLOS delay (both cancel in the difference).

A CustomFactor with analytic Jacobians (gtsam has no such factor), checked against numerical
ones in the tests.
"""

import math
from typing import Any

import gtsam
import numpy as np


def excess_and_jacobians(
    pose: Any, wall: np.ndarray, anchor: np.ndarray, body_T_tag: Any
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The predicted excess and its Jacobians in the pose's tangent (rotation, translation;
    1x6), the wall's (theta, d, unused; 1x3) and the anchor's (1x3).

    In plain floats: it runs in the optimiser's inner loop, where numpy's per-call cost on
    3-vectors would be most of it."""
    ox, oy, oz = (float(v) for v in body_T_tag.translation())
    R = pose.rotation().matrix().tolist()
    px, py, pz = (float(v) for v in pose.translation())
    tag = [
        px + R[0][0] * ox + R[0][1] * oy + R[0][2] * oz,
        py + R[1][0] * ox + R[1][1] * oy + R[1][2] * oz,
        pz + R[2][0] * ox + R[2][1] * oy + R[2][2] * oz,
    ]
    theta, d = float(wall[0]), float(wall[1])
    c, s = math.cos(theta), math.sin(theta)  # n = (c, s, 0); dn / dtheta = (-s, c, 0)
    ax, ay, az = (float(v) for v in anchor)
    s_a = c * ax + s * ay - d
    virtual = [ax - 2.0 * s_a * c, ay - 2.0 * s_a * s, az]
    to_v = [tag[i] - virtual[i] for i in range(3)]
    to_a = [tag[0] - ax, tag[1] - ay, tag[2] - az]
    r_v = max(math.sqrt(sum(v * v for v in to_v)), 1e-9)
    r_a = max(math.sqrt(sum(v * v for v in to_a)), 1e-9)
    u_v = [v / r_v for v in to_v]
    u_a = [v / r_a for v in to_a]
    g = [u_v[i] - u_a[i] for i in range(3)]  # d excess / d tag
    w = [g[0] * R[0][j] + g[1] * R[1][j] + g[2] * R[2][j] for j in range(3)]  # g R
    # d tag = R (-[offset]x omega + v): the rotation part is -(g R)[offset]x = offset x (g R)
    H_pose = np.array([[oy * w[2] - oz * w[1], oz * w[0] - ox * w[2], ox * w[1] - oy * w[0], *w]])
    # d V / d theta = -2 (t . A) n - 2 s_A t, t = dn / dtheta; d V / d d = 2 n
    t_a = -s * ax + c * ay
    dv_x, dv_y = -2.0 * t_a * c + 2.0 * s_a * s, -2.0 * t_a * s - 2.0 * s_a * c
    H_wall = np.array([[-(u_v[0] * dv_x + u_v[1] * dv_y), -2.0 * (u_v[0] * c + u_v[1] * s), 0.0]])
    # d V / d A = I - 2 n n^T (the mirror)
    n_u = c * u_v[0] + s * u_v[1]
    mirrored = [u_v[0] - 2.0 * n_u * c, u_v[1] - 2.0 * n_u * s, u_v[2]]
    H_anchor = np.array([[u_a[i] - mirrored[i] for i in range(3)]])
    return r_v - r_a, H_pose, H_wall, H_anchor


def reflection_factor(
    pose_key: int,
    wall_key: int,
    anchor: int | np.ndarray,
    excess: float,
    noise: Any,
    body_T_tag: Any,
) -> Any:
    """The factor of one reflection's measured excess off the wall ``wall_key``; ``anchor``: the
    anchor's key, or its surveyed position (then a constant: the factor ties only the pose and
    the wall, which keeps the walls out of the anchors' cliques)."""
    fixed = None if isinstance(anchor, int) else np.asarray(anchor, dtype=np.float64)
    keys = [pose_key, wall_key] if fixed is not None else [pose_key, wall_key, int(anchor)]

    def error(this: Any, values: Any, H: Any) -> np.ndarray:
        position = fixed if fixed is not None else values.atPoint3(keys[2])
        predicted, H_pose, H_wall, H_anchor = excess_and_jacobians(
            values.atPose3(pose_key), values.atPoint3(wall_key), position, body_T_tag
        )
        if H is not None:
            H[0], H[1] = H_pose, H_wall
            if fixed is None:
                H[2] = H_anchor
        return np.array([predicted - excess])

    return gtsam.CustomFactor(noise, keys, error)
