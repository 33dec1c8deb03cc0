"""The least-squares fix of a tag from its ranges to known anchors (the UWB paper, III-B).

Robust Gauss-Newton: Huber weights on the residuals, then the worst range dropped while it is
more than ``outlier_sigma`` sigmas off and the rest still over-determine the fix (real ranges
have NLOS outliers, always long). A common range bias (every link reads long by the same amount:
antenna delays, a DW1000's low-SNR lateness) is an unknown when the anchors over-determine it
(>= 4 anchors in 2D, >= 5 in 3D), optionally held by a prior (a running estimate). Anchors in
one plane leave the tag's offset from that plane unobservable in sign: the fix is then 2D at a
known tag height (``tag_height``). Plain numpy, no rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

from wais_ros.core.config import param


@dataclass
class FixConfig:
    """How a fix is computed (also uwb_node's parameters: ``UwbConfig`` extends it)."""

    fix_huber_sigma: float = param(
        1.5, "fix: Huber threshold, sigmas (residuals beyond it weigh as 1/|r|)"
    )
    fix_outlier_sigma: float = param(
        4.0, "fix: a range this many sigmas off is dropped (NLOS) while the rest over-determine"
    )
    fix_range_sigma_m: float = param(
        0.10, "fix: range sigma when a range carries none (range_sigma 0), metres"
    )
    fix_estimate_bias: bool = param(
        True, "fix: estimate a common range bias when the anchors over-determine it"
    )
    fix_bias_prior_sigma_m: float = param(
        0.05, "fix: sigma of the running bias estimate held as a prior on each fix's bias"
    )
    fix_planar_tolerance_m: float = param(
        0.20, "fix: anchors within this of one plane are coplanar (2D fix at the tag height)"
    )


@dataclass
class Fix:
    """A tag position from ranges, its covariance, the range bias and each range's residual."""

    position: np.ndarray  # (3,) map frame; in 2D z is the given tag height
    covariance: np.ndarray  # (3, 3); in 2D the z row and column are zero
    bias_m: float  # common range bias (range = distance + bias); 0 when not estimated
    bias_sigma_m: float  # its 1-sigma, inf when not estimated
    residuals_m: np.ndarray  # (N,) range - bias - distance of each range, in input order
    inliers: np.ndarray  # (N,) bool: the ranges the fix kept
    dims: int  # 2 or 3


def coplanar(anchors: np.ndarray, tolerance_m: float) -> bool:
    """Whether the anchors lie within ``tolerance_m`` of one plane (fewer than 4 always do)."""
    a = np.asarray(anchors, dtype=np.float64).reshape(-1, 3)
    if len(a) < 4:
        return True
    singular = np.linalg.svd(a - a.mean(axis=0), compute_uv=False)
    return bool(singular[-1] / math.sqrt(len(a)) <= tolerance_m)


def _initial(anchors: np.ndarray, ranges: np.ndarray, dims: int, z: float) -> np.ndarray:
    """Linearised multilateration (each range's circle minus the mean circle), else the
    anchors' centroid when that is singular."""
    a = anchors[:, :dims]
    r2 = ranges**2
    if dims == 2:
        r2 = r2 - (anchors[:, 2] - z) ** 2
    A = 2.0 * (a - a.mean(axis=0))
    b = (np.sum(a**2, axis=1) - r2) - np.mean(np.sum(a**2, axis=1) - r2)
    solution, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    start: np.ndarray = solution if rank == dims else a.mean(axis=0)
    return start


def _solve(
    anchors: np.ndarray,
    ranges: np.ndarray,
    sigmas: np.ndarray,
    x: np.ndarray,
    dims: int,
    z: float,
    bias_prior: tuple[float, float] | None,
    huber: float,
    iterations: int = 30,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Levenberg-Marquardt on the Huber cost from ``x`` (position, then the bias when
    ``bias_prior`` is given): the solution, its covariance and the residuals."""
    n_bias = 0 if bias_prior is None else 1
    J = np.ones((len(ranges), dims + n_bias))  # d(prediction)/dx; the bias column stays 1
    point = np.full(3, z)

    def linearise(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        point[:dims] = x[:dims]
        delta = point - anchors
        distance = np.maximum(np.sqrt(np.einsum("ij,ij->i", delta, delta)), 1e-9)
        bias = x[dims] if n_bias else 0.0
        residuals = ranges - bias - distance
        J[:, :dims] = delta[:, :dims] / distance[:, None]
        scaled = np.abs(residuals) / sigmas
        inside = scaled <= huber
        cost = float(np.sum(np.where(inside, 0.5 * scaled**2, huber * scaled - 0.5 * huber**2)))
        weight = np.where(inside, 1.0, huber / np.maximum(scaled, 1e-12)) / sigmas**2
        info = J.T @ (weight[:, None] * J)
        gradient = J.T @ (weight * residuals)
        if bias_prior is not None:
            mean, sigma = bias_prior
            info[dims, dims] += 1.0 / sigma**2
            gradient[dims] += (mean - bias) / sigma**2
            cost += 0.5 * ((bias - mean) / sigma) ** 2 if math.isfinite(sigma) else 0.0
        return cost, info, gradient, residuals

    cost, info, gradient, residuals = linearise(x)
    damping = 1e-6  # Gauss-Newton while the cost falls, damped when it does not
    eye = np.eye(len(x))
    for _ in range(iterations):
        scale = info * eye + 1e-9 * eye
        try:
            step = np.linalg.solve(info + damping * scale, gradient)
        except np.linalg.LinAlgError:
            break
        trial = linearise(x + step)
        if trial[0] <= cost:
            gain = cost - trial[0]
            x, (cost, info, gradient, residuals) = x + step, trial
            damping = max(damping / 10.0, 1e-9)
            if float(step @ step) < 1e-8 or gain <= 1e-9 * cost:  # 0.1 mm, or no gain left
                break
        else:
            damping *= 10.0
            if damping > 1e6:
                break
    try:
        covariance = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        covariance = np.full_like(info, np.inf)
    return x, covariance, residuals


def ls_fix(
    anchors: np.ndarray,
    ranges: np.ndarray,
    sigmas: np.ndarray | None = None,
    config: FixConfig | None = None,
    tag_height: float = math.nan,
    bias_prior: tuple[float, float] | None = None,
    initial: np.ndarray | None = None,
) -> Fix | None:
    """The robust LS fix of a static tag, None when too few ranges remain or it diverged.

    ``anchors`` (N, 3), ``ranges`` (N,) and their ``sigmas`` (0 or None = ``fix_range_sigma_m``).
    Coplanar anchors need ``tag_height`` (2D fix); otherwise NaN = 3D fix. ``bias_prior``
    (mean, sigma) holds the bias near a running estimate (sigma inf = free). ``initial``
    (a tracker's prediction) starts the solver instead of linearised multilateration.
    """
    config = config or FixConfig()
    anchors = np.asarray(anchors, dtype=np.float64).reshape(-1, 3)
    ranges = np.asarray(ranges, dtype=np.float64).reshape(-1)
    if len(anchors) != len(ranges):
        raise ValueError(f"{len(anchors)} anchors but {len(ranges)} ranges")
    s = np.zeros(len(ranges)) if sigmas is None else np.asarray(sigmas, dtype=np.float64)
    s = np.where(s > 0, s, config.fix_range_sigma_m)
    dims = 3
    if math.isfinite(tag_height) or coplanar(anchors, config.fix_planar_tolerance_m):
        if not math.isfinite(tag_height):
            raise ValueError("coplanar anchors: a 2D fix needs the tag height")
        dims = 2
    inliers = np.isfinite(ranges) & np.all(np.isfinite(anchors), axis=1)
    if inliers.sum() < dims + 1:
        return None
    # a free bias needs one range more than the position; a held one (a prior) does not
    held = bias_prior is not None and math.isfinite(bias_prior[1])
    with_bias = config.fix_estimate_bias and (held or inliers.sum() >= dims + 2)
    needed = dims + 1 + (1 if with_bias and not held else 0)
    prior = None
    if with_bias:
        mean, sigma = bias_prior if bias_prior is not None else (0.0, math.inf)
        prior = (mean, sigma if sigma > 0 else config.fix_bias_prior_sigma_m)
    z = tag_height if dims == 2 else 0.0
    while True:
        idx = np.flatnonzero(inliers)
        if initial is not None:
            x0 = np.asarray(initial, dtype=np.float64)[:dims].copy()
        else:
            x0 = _initial(anchors[idx], ranges[idx], dims, z)
        if prior is not None:
            x0 = np.append(x0, prior[0] if math.isfinite(prior[1]) else 0.0)
        x, covariance, residuals = _solve(
            anchors[idx], ranges[idx], s[idx], x0, dims, z, prior, config.fix_huber_sigma
        )
        scaled = np.abs(residuals) / s[idx]
        worst = int(np.argmax(scaled))
        if scaled[worst] <= config.fix_outlier_sigma or len(idx) <= needed:
            break
        inliers[idx[worst]] = False
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(covariance))):
        return None
    position = np.append(x[:2], z) if dims == 2 else x[:3].copy()
    full = np.zeros((3, 3))
    full[:dims, :dims] = covariance[:dims, :dims]
    point_delta = position - anchors
    bias = float(x[dims]) if prior is not None else 0.0
    all_residuals = ranges - bias - np.linalg.norm(point_delta, axis=1)
    return Fix(
        position=position,
        covariance=full,
        bias_m=bias,
        bias_sigma_m=math.sqrt(max(covariance[dims, dims], 0.0)) if prior is not None else math.inf,
        residuals_m=all_residuals,
        inliers=inliers,
        dims=dims,
    )
