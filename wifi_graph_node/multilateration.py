"""Where an unknown UWB anchor is, from ranges taken at known tag positions (its start).

Planar: the tag moves in a plane, so the anchor's height comes from a prior (``height``) and the
horizontal position from the ranges projected onto the plane. A linear least-squares start (the
differences of squared ranges), then Huber-weighted Gauss-Newton steps. No answer when the tag
positions do not span both directions (a straight path leaves the mirror image as good) or the
ranges do not fit one point.
"""

import numpy as np

#: Gauss-Newton iterations after the linear start
_ITERATIONS = 10
#: Huber threshold of the iterations (metres)
_HUBER_M = 0.3
#: the median misfit (metres) above which the ranges fit no single point
_MAX_MEDIAN_MISFIT = 0.5


def multilaterate(
    tags: np.ndarray, ranges: np.ndarray, height: float, min_spread: float
) -> np.ndarray | None:
    """The anchor (x, y, ``height``) that the ranges from ``tags`` (N x 3) fit, or None."""
    tags = np.asarray(tags, dtype=np.float64)
    ranges = np.asarray(ranges, dtype=np.float64)
    if len(tags) < 4:
        return None
    xy = tags[:, :2]
    spread = np.linalg.eigvalsh(np.cov(xy.T))
    if 2.0 * np.sqrt(max(spread[0], 0.0)) < min_spread:
        return None
    dz = height - tags[:, 2]
    horizontal = np.sqrt(np.maximum(ranges**2 - dz**2, 0.0))
    centre = xy.mean(axis=0)
    local = xy - centre
    # |p_i - a|^2 = r_i^2  ->  2 p_i.a - |a|^2 = |p_i|^2 - r_i^2 ; minus its mean removes |a|^2
    lhs = 2.0 * (local - local.mean(axis=0))
    rhs = (local**2).sum(axis=1) - horizontal**2
    rhs = rhs - rhs.mean()
    a, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    for _ in range(_ITERATIONS):
        d = a - local
        dist = np.maximum(np.linalg.norm(d, axis=1), 1e-6)
        misfit = dist - horizontal
        weights = np.minimum(1.0, _HUBER_M / np.maximum(np.abs(misfit), 1e-9))
        J = d / dist[:, None]
        H = (J * weights[:, None]).T @ J
        if np.linalg.cond(H) > 1e8:
            return None
        a = a - np.linalg.solve(H, (J * weights[:, None]).T @ misfit)
    misfit = np.linalg.norm(a - local, axis=1) - horizontal
    if np.median(np.abs(misfit)) > _MAX_MEDIAN_MISFIT:
        return None
    return np.array([a[0] + centre[0], a[1] + centre[1], height])
