"""The least-squares fix of a tag from its ranges to known anchors (the UWB paper, III-B).

Robust Gauss-Newton: Huber weights on the residuals, then the worst range dropped while it is
more than ``outlier_sigma`` sigmas off and the rest still over-determine the fix (real ranges
have NLOS outliers, always long). A common range bias (every link reads long by the same amount:
antenna delays, a DW1000's low-SNR lateness) is an unknown when the anchors over-determine it
(>= 4 anchors in 2D, >= 5 in 3D), optionally held by a prior (a running estimate). Anchors in
one plane leave the tag's offset from that plane unobservable in sign: the fix is then 2D at a
known tag height (``tag_height``). The solver works in plain floats (a handful of ranges, where
numpy's per-call overhead would be the cost); no rclpy.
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


#: one range in plain floats: anchor x, y, z, the range and its sigma
_Row = tuple[float, float, float, float, float]


def _cholesky_solve(
    A: list[list[float]], B: list[list[float]], tolerance: float
) -> list[list[float]] | None:
    """``A X = B`` for a small symmetric positive-definite ``A`` (k x k, k <= 4; ``B`` k rows)
    by Cholesky in plain floats (numpy's per-call overhead on a 3x3 is ten times the
    arithmetic; each dot product is summed in index order, in loops, not generators, which
    cost more than a handful of terms); None when a pivot is at most ``tolerance`` times
    ``A``'s largest diagonal."""
    k = len(A)
    floor = tolerance * max(A[i][i] for i in range(k))
    L: list[list[float]] = []  # the factor's rows, row i with i + 1 entries
    for i in range(k):
        a_i = A[i]
        row: list[float] = []
        for j in range(i + 1):
            l_j = row if j == i else L[j]
            total = 0.0
            for m in range(j):
                total += row[m] * l_j[m]
            v = a_i[j] - total
            if j < i:
                row.append(v / l_j[j])
            elif not v > floor:
                return None
            else:
                row.append(math.sqrt(v))
        L.append(row)
    X = [list(b) for b in B]  # L Y = B, then L^T X = Y, in place
    for n in range(len(B[0])):
        for i in range(k):
            total, l_i = 0.0, L[i]
            for m in range(i):
                total += l_i[m] * X[m][n]
            X[i][n] = (X[i][n] - total) / l_i[i]
        for i in range(k - 1, -1, -1):
            total = 0.0
            for m in range(i + 1, k):
                total += L[m][i] * X[m][n]
            X[i][n] = (X[i][n] - total) / L[i][i]
    return X


def _initial(rows: list[_Row], dims: int, z: float) -> list[float] | None:
    """Linearised multilateration (each range's circle minus the mean circle, least squares by
    its normal equations), None when that is singular."""
    points = [(ax, ay, az)[:dims] for ax, ay, az, _, _ in rows]
    c = [
        sum(v * v for v in p) - r * r + ((az - z) ** 2 if dims == 2 else 0.0)
        for p, (_, _, az, r, _) in zip(points, rows, strict=True)
    ]
    n = len(rows)
    centre = [sum(p[a] for p in points) / n for a in range(dims)]
    c_mean = sum(c) / n
    A = [[2.0 * (p[a] - centre[a]) for a in range(dims)] for p in points]
    b = [v - c_mean for v in c]
    normal = [[sum(row[a] * row[e] for row in A) for e in range(dims)] for a in range(dims)]
    rhs = [[sum(row[a] * v for row, v in zip(A, b, strict=True))] for a in range(dims)]
    solution = _cholesky_solve(normal, rhs, 1e-12)
    return [v[0] for v in solution] if solution is not None else None


def _solve(
    rows: list[_Row],
    x: list[float],
    dims: int,
    z: float,
    bias_prior: tuple[float, float] | None,
    huber: float,
    iterations: int = 30,
) -> tuple[list[float], list[list[float]] | None, list[float]]:
    """Levenberg-Marquardt on the Huber cost from ``x`` (position, then the bias when
    ``bias_prior`` is given): the solution, its covariance (None: singular) and the residuals.
    Plain floats: a fix has a handful of ranges and at most 4 unknowns."""
    with_bias = bias_prior is not None
    k = dims + (1 if with_bias else 0)
    mean, sigma = bias_prior if bias_prior is not None else (0.0, math.inf)
    prior_info = 1.0 / sigma**2

    keep = [0, 1, 2][:dims] + ([3] if with_bias else [])  # of x, y, z, bias

    def linearise(x: list[float]) -> tuple[float, list[list[float]], list[float], list[float]]:
        """Huber on r / sigma: cost 0.5 s^2 inside, huber s - 0.5 huber^2 beyond; weight
        min(1, huber / s) / sigma^2 in the normal equations. Written out for x, y, z and the
        bias (straight-line floats are several times faster than loops over a k x k); the
        unknowns' entries are then taken (each summed over the ranges in their order)."""
        px, py = x[0], x[1]
        pz = x[2] if dims == 3 else z
        bias = x[dims] if with_bias else 0.0
        residuals, cost = [], 0.0
        xx = xy = xz = xb = yy = yz = yb = zz = zb = bb = gx = gy = gz = gb = 0.0
        for ax, ay, az, r, s in rows:
            dx, dy, dz = px - ax, py - ay, pz - az
            distance = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
            residual = r - bias - distance
            residuals.append(residual)
            scaled = abs(residual) / s
            clipped = min(scaled, huber)
            cost += clipped * (scaled - 0.5 * clipped)
            weight = huber / max(scaled, huber) / (s * s)
            jx, jy, jz = dx / distance, dy / distance, dz / distance
            wx, wy, wz, wb = weight * jx, weight * jy, weight * jz, weight * 1.0
            gx += wx * residual
            gy += wy * residual
            gz += wz * residual
            gb += wb * residual
            xx += wx * jx
            xy += wx * jy
            xz += wx * jz
            xb += wx * 1.0
            yy += wy * jy
            yz += wy * jz
            yb += wy * 1.0
            zz += wz * jz
            zb += wz * 1.0
            bb += wb * 1.0
        full = [[xx, xy, xz, xb], [xy, yy, yz, yb], [xz, yz, zz, zb], [xb, yb, zb, bb]]
        info = [[full[a][b] for b in keep] for a in keep]
        gradient = [(gx, gy, gz, gb)[a] for a in keep]
        if with_bias:
            info[dims][dims] += prior_info
            gradient[dims] += (mean - bias) * prior_info
            cost += 0.5 * ((bias - mean) / sigma) ** 2 if math.isfinite(sigma) else 0.0
        return cost, info, gradient, residuals

    cost, info, gradient, residuals = linearise(x)
    damping = 1e-6  # Gauss-Newton while the cost falls, damped when it does not
    for _ in range(iterations):
        damped = [
            [v + (damping * (v + 1e-9) if a == b else 0.0) for b, v in enumerate(row)]
            for a, row in enumerate(info)
        ]
        solved = _cholesky_solve(damped, [[g] for g in gradient], 0.0)
        if solved is None:
            break
        step = [v[0] for v in solved]
        trial_x = [u + v for u, v in zip(x, step, strict=True)]
        trial = linearise(trial_x)
        if trial[0] <= cost:
            gain = cost - trial[0]
            x, (cost, info, gradient, residuals) = trial_x, trial
            damping = max(damping / 10.0, 1e-9)
            if sum(v * v for v in step) < 1e-8 or gain <= 1e-9 * cost:  # 0.1 mm, or no gain
                break
        else:
            damping *= 10.0
            if damping > 1e6:
                break
    identity = [[1.0 if a == b else 0.0 for b in range(k)] for a in range(k)]
    covariance = _cholesky_solve(info, identity, 0.0)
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
    table = np.column_stack([anchors, ranges, s]).tolist()
    while True:
        idx = np.flatnonzero(inliers)
        rows = [tuple(table[i]) for i in idx]
        if initial is not None:
            x0 = [float(v) for v in np.asarray(initial)[:dims]]
        else:  # linearised multilateration, else the anchors' centroid
            x0 = _initial(rows, dims, z) or [float(v) for v in anchors[idx, :dims].mean(axis=0)]
        if prior is not None:
            x0.append(prior[0] if math.isfinite(prior[1]) else 0.0)
        solution, covariance, residuals = _solve(rows, x0, dims, z, prior, config.fix_huber_sigma)
        scaled = [abs(r) / row[4] for r, row in zip(residuals, rows, strict=True)]
        worst = max(range(len(scaled)), key=scaled.__getitem__)
        if scaled[worst] <= config.fix_outlier_sigma or len(idx) <= needed:
            break
        inliers[idx[worst]] = False
    if covariance is None or not all(
        math.isfinite(v) for v in [*solution, *(c for row in covariance for c in row)]
    ):
        return None
    point = [*solution[:2], z] if dims == 2 else solution[:3]
    full = np.zeros((3, 3))
    full[:dims, :dims] = [row[:dims] for row in covariance[:dims]]
    bias = solution[dims] if prior is not None else 0.0
    return Fix(
        position=np.array(point),
        covariance=full,
        bias_m=bias,
        bias_sigma_m=math.sqrt(max(covariance[dims][dims], 0.0)) if prior is not None else math.inf,
        residuals_m=np.array([row[3] - bias - math.dist(point, row[:3]) for row in table]),
        inliers=inliers,
        dims=dims,
    )
