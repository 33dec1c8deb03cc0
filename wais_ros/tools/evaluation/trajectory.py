"""Trajectory and AP accuracy against the ground truth (ATE, orientation error, AP error).

ATE is reported raw in ``map`` (what a user's planner sees) and after the best rigid alignment
(SE(2) about +z, or SE(3); Horn/Umeyama without scale), as evo does for odometry alone: an
odometry trajectory starts in ``odom``, which the raw figure compares with ``map`` directly.
"""

import numpy as np
from scipy.spatial.transform import Rotation

from wais_ros.core.measurements import AccessPointEstimate, OdometrySample
from wais_ros.core.trajectory import PoseTrajectory


def associate(
    estimate: PoseTrajectory, reference: PoseTrajectory
) -> tuple[PoseTrajectory, PoseTrajectory]:
    """The estimate at its stamps inside the reference's span, and the reference there."""
    inside = reference.covers(estimate.stamps_ns)
    if not np.any(inside):
        raise ValueError("the estimate and the reference do not overlap in time")
    est = PoseTrajectory(
        estimate.stamps_ns[inside], estimate.positions[inside], estimate.quaternions[inside]
    )
    return est, reference.at(est.stamps_ns)


def _rotations(trajectory: PoseTrajectory) -> Rotation:
    return Rotation.from_quat(trajectory.quaternions)


def rigid_alignment(
    source: np.ndarray, target: np.ndarray, planar: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``R`` and translation ``t`` minimising ``|R @ source + t - target|`` (no scale).

    ``planar`` restricts ``R`` to a rotation about +z (SE(2)); otherwise SE(3).
    """
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    s, t = source - mu_s, target - mu_t
    if planar:
        angle = np.arctan2(
            np.sum(s[:, 0] * t[:, 1] - s[:, 1] * t[:, 0]),
            np.sum(s[:, 0] * t[:, 0] + s[:, 1] * t[:, 1]),
        )
        R = Rotation.from_euler("z", angle).as_matrix()
    else:
        U, _, Vt = np.linalg.svd(t.T @ s)
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
        R = U @ D @ Vt
    return R, mu_t - R @ mu_s


def _stats(errors: np.ndarray, prefix: str, unit: str) -> dict[str, float]:
    return {
        f"{prefix}median_{unit}": float(np.median(errors)),
        f"{prefix}p90_{unit}": float(np.percentile(errors, 90)),
        f"{prefix}rmse_{unit}": float(np.sqrt(np.mean(errors**2))),
        f"{prefix}max_{unit}": float(np.max(errors)),
    }


def trajectory_errors(
    estimate: list[OdometrySample], reference: list[OdometrySample], prefix: str = ""
) -> dict[str, float]:
    """ATE (median, p90, RMSE, max; m) raw, SE(2)- and SE(3)-aligned, and orientation error.

    Keys: ``{prefix}ate_median_m`` ... (raw), ``{prefix}ate_se2_median_m`` ...,
    ``{prefix}ate_se3_median_m`` ..., ``{prefix}orientation_median_deg`` ... (raw) and
    ``{prefix}orientation_se2_median_deg``, plus ``{prefix}n_poses``.
    """
    est, ref = associate(
        PoseTrajectory.from_samples(estimate), PoseTrajectory.from_samples(reference)
    )
    est_rotations, ref_rotations = _rotations(est), _rotations(ref)
    figures = {f"{prefix}n_poses": float(len(est))}
    figures.update(
        _stats(np.linalg.norm(est.positions - ref.positions, axis=1), f"{prefix}ate_", "m")
    )
    angle = (ref_rotations.inv() * est_rotations).magnitude()
    figures.update(_stats(np.degrees(angle), f"{prefix}orientation_", "deg"))
    for name, planar in (("se2", True), ("se3", False)):
        R, t = rigid_alignment(est.positions, ref.positions, planar)
        aligned = est.positions @ R.T + t
        errors = np.linalg.norm(aligned - ref.positions, axis=1)
        figures.update(_stats(errors, f"{prefix}ate_{name}_", "m"))
        rotated = Rotation.from_matrix(R) * est_rotations
        angle = (ref_rotations.inv() * rotated).magnitude()
        figures.update(_stats(np.degrees(angle), f"{prefix}orientation_{name}_", "deg"))
    return figures


def position_errors(
    estimate: list[OdometrySample], reference: list[OdometrySample]
) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (s from the start) and raw position errors (m), for plots of error over time."""
    est, ref = associate(
        PoseTrajectory.from_samples(estimate), PoseTrajectory.from_samples(reference)
    )
    return (
        (est.stamps_ns - est.stamps_ns[0]) / 1e9,
        np.linalg.norm(est.positions - ref.positions, axis=1),
    )


def ap_errors(
    estimates: list[AccessPointEstimate], truth: list[AccessPointEstimate]
) -> dict[str, float | None]:
    """AP position error (3D and horizontal, m) of every true AP the estimate found.

    Keys: ``ap_error_median_m``, ``ap_error_max_m``, ``ap_error_horizontal_median_m``,
    ``ap_found`` (APs estimated / true APs); ``ap_error_median_m`` is None when none was found.
    """
    true = {bytes(ap.txmac): np.asarray(ap.position, dtype=np.float64) for ap in truth}
    found = [
        (np.asarray(ap.position, dtype=np.float64), true[bytes(ap.txmac)])
        for ap in estimates
        if bytes(ap.txmac) in true
    ]
    if not found:
        return {
            "ap_error_median_m": None,
            "ap_error_max_m": None,
            "ap_error_horizontal_median_m": None,
            "ap_found": 0.0,
        }
    errors = np.array([np.linalg.norm(e - t) for e, t in found])
    horizontal = np.array([np.linalg.norm(e[:2] - t[:2]) for e, t in found])
    return {
        "ap_error_median_m": float(np.median(errors)),
        "ap_error_max_m": float(errors.max()),
        "ap_error_horizontal_median_m": float(np.median(horizontal)),
        "ap_found": len(found) / max(len(true), 1),
    }
