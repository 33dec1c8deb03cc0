"""Where a newly discovered AP starts (the WAIS paper, Section 4.3, and better).

The paper starts an AP at the robot pose of its strongest RSSI, with a small perturbation and a
weak prior, and reports that a start more than 5 m off makes iSAM fail. We first triangulate the
AP's first bearings once their rays cross at a wide enough angle (a consensus of ray pairs, so
outliers do not vote, refined by least squares), and keep the paper's RSSI start only as the
fallback for an AP whose rays never spread (one seen only straight ahead, along a corridor).
An AP from a map is checked against the same rays: kept where they point at it, fused with their
triangulation where both agree, and replaced by it where they do not.
"""

from dataclasses import dataclass

import numpy as np

#: at most this many rays seed the pair hypotheses (evenly spaced, so the search is deterministic)
_MAX_SEED_RAYS = 48
#: two rays closer than this in direction do not make a hypothesis
_MIN_PAIR_ANGLE = 0.15
#: a triangulated AP further than this from every ray origin is not believed
_MAX_RANGE = 60.0
#: the share of the rays a position must explain (bearings have outliers, not a majority)
_MIN_INLIER_FRACTION = 0.6
#: median |residual| / sigma of the inliers (0.67 for Gaussian noise) above which a fit is false
_MAX_MEDIAN_WHITENED = 1.2
#: rays from closer than this (horizontally) to the AP do not vote: their direction is noise
_MIN_RANGE = 1.0
#: squared Mahalanobis distance (2 dof, 99.9 %) beyond which a map and a triangulation disagree
_MAP_CHI2 = 13.8


@dataclass
class Rays:
    """Horizontal bearing rays in the map: origins ``(n, 2)``, directions (radians), sigmas."""

    origins: np.ndarray
    angles: np.ndarray
    sigmas: np.ndarray


@dataclass
class Triangulation:
    """A triangulated horizontal AP position, its 2x2 covariance and the inlier rays."""

    position: np.ndarray
    covariance: np.ndarray
    inliers: np.ndarray


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def angular_residuals(rays: Rays, point: np.ndarray) -> np.ndarray:
    """Measured minus predicted direction of each ray to ``point``."""
    delta = point[None, :] - rays.origins
    return _wrap(rays.angles - np.arctan2(delta[:, 1], delta[:, 0]))


def _inliers(rays: Rays, point: np.ndarray, inlier_angle: float) -> np.ndarray:
    far = np.linalg.norm(point[None, :] - rays.origins, axis=1) >= _MIN_RANGE
    limit = np.minimum(inlier_angle, 3.0 * rays.sigmas)
    inliers: np.ndarray = far & (np.abs(angular_residuals(rays, point)) < limit)
    return inliers


def _pair_hypotheses(rays: Rays) -> np.ndarray:
    """Intersections in front of both rays of every well-separated pair of seed rays."""
    n = len(rays.angles)
    seeds = np.unique(np.linspace(0, n - 1, min(n, _MAX_SEED_RAYS)).round().astype(int))
    i, j = np.triu_indices(len(seeds), 1)
    i, j = seeds[i], seeds[j]
    d = np.stack([np.cos(rays.angles), np.sin(rays.angles)], axis=1)
    cross = d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0]
    keep = np.abs(cross) > np.sin(_MIN_PAIR_ANGLE)
    i, j, cross = i[keep], j[keep], cross[keep]
    w = rays.origins[j] - rays.origins[i]
    t_i = (w[:, 0] * d[j, 1] - w[:, 1] * d[j, 0]) / cross
    t_j = (w[:, 0] * d[i, 1] - w[:, 1] * d[i, 0]) / cross
    front = (t_i > 0.0) & (t_j > 0.0) & (t_i < _MAX_RANGE) & (t_j < _MAX_RANGE)
    crossings: np.ndarray = rays.origins[i[front]] + t_i[front, None] * d[i[front]]
    return crossings


def _refine(
    rays: Rays, point: np.ndarray, inliers: np.ndarray, iterations: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton on the angular residuals of the inliers; returns (point, 2x2 covariance)."""
    cov = np.full((2, 2), np.inf)
    for _ in range(iterations):
        delta = point[None, :] - rays.origins[inliers]
        r2 = np.maximum(np.sum(delta**2, axis=1), 1e-6)
        # d(predicted angle)/d(point) = (-dy, dx) / r^2
        J = np.stack([-delta[:, 1], delta[:, 0]], axis=1) / r2[:, None]
        w = 1.0 / rays.sigmas[inliers] ** 2
        H = (J * w[:, None]).T @ J
        residual = _wrap(rays.angles[inliers] - np.arctan2(delta[:, 1], delta[:, 0]))
        try:
            cov = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            return point, np.full((2, 2), np.inf)
        point = point + cov @ (J.T @ (w * residual))
    return point, cov


def angular_spread(origins: np.ndarray, point: np.ndarray) -> float:
    """The angle (radians) that a set of ray origins spans, seen from ``point``."""
    delta = origins - point[None, :]
    angles = np.sort(np.arctan2(delta[:, 1], delta[:, 0]))
    if angles.size < 2:
        return 0.0
    gaps = np.diff(np.append(angles, angles[0] + 2.0 * np.pi))
    return float(2.0 * np.pi - gaps.max())


def _fits(rays: Rays, point: np.ndarray, inliers: np.ndarray, min_rays: int) -> bool:
    """Whether ``point`` explains the rays: enough inliers, most rays (outliers are a
    minority), scattered like their noise (a false crossing of a pencil of rays from afar fits
    them all loosely, the true position fits them to their sigma)."""
    if inliers.sum() < min_rays:
        return False
    far = np.linalg.norm(point[None, :] - rays.origins, axis=1) >= _MIN_RANGE
    if inliers.sum() < _MIN_INLIER_FRACTION * far.sum():
        return False
    whitened = np.abs(angular_residuals(rays, point)[inliers]) / rays.sigmas[inliers]
    return bool(np.median(whitened) <= _MAX_MEDIAN_WHITENED)


def explains(
    rays: Rays, point: np.ndarray, min_rays: int, inlier_angle: float, max_std: float
) -> bool:
    """Whether the rays point at ``point`` (a position from a map) as they would at the AP and
    pin it down to ``max_std``: the tests :func:`triangulate` puts its own fit to, the spread
    aside (a pencil of rays from afar fits any point along it, and tells nothing)."""
    inliers = _inliers(rays, point, inlier_angle)
    if not _fits(rays, point, inliers, min_rays):
        return False
    _, cov = _refine(rays, point, np.flatnonzero(inliers), iterations=1)
    return bool(np.all(np.isfinite(cov)) and np.sqrt(np.linalg.eigvalsh(cov).max()) <= max_std)


def fuse_with_map(
    found: Triangulation, position: np.ndarray, covariance: np.ndarray
) -> np.ndarray | None:
    """The information-weighted mean of a triangulation and a map's horizontal position (2x2
    ``covariance``), or None when they disagree beyond both covariances: the map is wrong."""
    difference = found.position - position
    if difference @ np.linalg.solve(covariance + found.covariance, difference) > _MAP_CHI2:
        return None
    info_map, info_found = np.linalg.inv(covariance), np.linalg.inv(found.covariance)
    fused: np.ndarray = np.linalg.solve(
        info_map + info_found, info_map @ position + info_found @ found.position
    )
    return fused


def triangulate(
    rays: Rays, min_rays: int, min_spread: float, inlier_angle: float, max_std: float
) -> Triangulation | None:
    """The AP position most rays agree on, or None while the rays do not pin it down."""
    if len(rays.angles) < min_rays:
        return None
    hypotheses = _pair_hypotheses(rays)
    if hypotheses.size == 0:
        return None
    delta = hypotheses[:, None, :] - rays.origins[None, :, :]
    residual = np.abs(_wrap(rays.angles[None, :] - np.arctan2(delta[..., 1], delta[..., 0])))
    far = np.hypot(delta[..., 0], delta[..., 1]) >= _MIN_RANGE
    votes = far & (residual < inlier_angle)
    score = votes.sum(axis=1) - np.where(votes, residual, 0.0).sum(axis=1) / inlier_angle / 2
    best = hypotheses[int(np.argmax(score))]
    inliers = votes[int(np.argmax(score))]
    for _ in range(2):
        best, cov = _refine(rays, best, np.flatnonzero(inliers))
        inliers = _inliers(rays, best, inlier_angle)
    if not np.all(np.isfinite(cov)) or not _fits(rays, best, inliers, min_rays):
        return None
    if angular_spread(rays.origins[inliers], best) < min_spread:
        return None
    if np.sqrt(np.linalg.eigvalsh(cov).max()) > max_std:
        return None
    return Triangulation(best, cov, np.flatnonzero(inliers))


def rssi_peak_start(
    rays: Rays, heights: np.ndarray, rssi: np.ndarray, ap_height: float
) -> np.ndarray:
    """The paper's start in 3D, ``ap_height`` above the radio's height there; without RSSI,
    the latest ray origin stands in for the peak."""
    start = strongest_rssi_start(rays.origins, rays.angles, rssi)
    if start is None:
        k = len(rays.angles) - 1
        start = rays.origins[k] + 0.1 * np.array([np.cos(rays.angles[k]), np.sin(rays.angles[k])])
    else:
        k = int(np.nanargmax(rssi))
    return np.append(start, float(heights[k]) + ap_height)


def strongest_rssi_start(
    origins: np.ndarray, angles: np.ndarray, rssi: np.ndarray, perturbation: float = 0.1
) -> np.ndarray | None:
    """The paper's start: the ray origin of the strongest RSSI, nudged along its bearing.

    The nudge (the paper's small perturbation, here deterministic) keeps the AP off the robot,
    where the bearing Jacobians vanish.
    """
    if rssi.size == 0 or not np.any(np.isfinite(rssi)):
        return None
    k = int(np.nanargmax(rssi))
    start: np.ndarray = origins[k] + perturbation * np.array([np.cos(angles[k]), np.sin(angles[k])])
    return start
