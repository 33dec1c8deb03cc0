"""Bearing error against the ground truth of a (simulated) recording.

The true bearing of a measurement is the azimuth of the AP's true position seen from the radio
at the bearing's stamp: the robot's true pose interpolated there (position linearly, rotation
by slerp), composed with ``radio_pose`` on ``base_link`` (the WAIS paper, Section 4.2, elevation
ignored). Figures are in degrees: median and 90th percentile per AP and overall, and the share
of an AP's hop slots that produced a bearing.
"""

from typing import Any

import numpy as np

from wais_ros.core.geometry import azimuth_in_frame, pose_from_xyzrpy, wrap_angle
from wais_ros.core.measurements import (
    AccessPointEstimate,
    BearingMeasurement,
    OdometrySample,
    mac_to_str,
)
from wais_ros.core.trajectory import PoseTrajectory


def true_bearings(
    bearings: list[BearingMeasurement],
    ground_truth: list[OdometrySample] | PoseTrajectory,
    access_points: list[AccessPointEstimate],
    radio_pose: list[float],
) -> np.ndarray:
    """The true bearing (radians, radio frame) of each measurement (or of anything with
    ``stamp_ns`` and ``txmac``, such as a CSI frame); NaN where it cannot be known (a stamp
    outside the ground truth, an AP without a true position)."""
    track = (
        ground_truth
        if isinstance(ground_truth, PoseTrajectory)
        else PoseTrajectory.from_samples(ground_truth)
    )
    truth = {ap.txmac: np.asarray(ap.position, dtype=np.float64) for ap in access_points}
    stamps = np.array([b.stamp_ns for b in bearings], dtype=np.int64)
    out = np.full(len(bearings), np.nan)
    known = track.covers(stamps) & np.array([b.txmac in truth for b in bearings], dtype=bool)
    if not known.any():
        return out
    radio = pose_from_xyzrpy(radio_pose)
    # at() takes increasing stamps: the measurements' may repeat (several APs) or be unsorted
    unique, index = np.unique(stamps[known], return_inverse=True)
    poses = track.at(unique).matrices()[index]
    for k, i in enumerate(np.flatnonzero(known)):
        out[i] = azimuth_in_frame(poses[k] @ radio, truth[bearings[i].txmac])
    return out


def bearing_errors_deg(
    bearings: list[BearingMeasurement],
    ground_truth: list[OdometrySample] | PoseTrajectory,
    access_points: list[AccessPointEstimate],
    radio_pose: list[float],
) -> np.ndarray:
    """Absolute error of each measurement in degrees (NaN where the truth is unknown)."""
    truth = true_bearings(bearings, ground_truth, access_points, radio_pose)
    measured = np.array([b.aoa for b in bearings], dtype=np.float64)
    errors: np.ndarray = np.degrees(np.abs(wrap_angle(measured - truth)))
    return errors


def window_fraction(n_bearings: int, frame_stamps_ns: np.ndarray, hop_s: float) -> float:
    """Share of an AP's hop slots (``hop_s`` long, counted from its first frame, those with at
    least one frame) that produced a bearing: the estimator emits at most one per slot."""
    stamps = np.asarray(frame_stamps_ns, dtype=np.int64)
    if stamps.size == 0:
        return float("nan")
    slots = np.unique((stamps - stamps.min()) // round(hop_s * 1e9)).size
    return min(1.0, n_bearings / slots)


def _stats(errors: np.ndarray) -> dict[str, float | int | None]:
    errors = errors[np.isfinite(errors)]
    if errors.size == 0:
        return {"n": 0, "median_deg": None, "p90_deg": None}
    return {
        "n": int(errors.size),
        "median_deg": float(np.median(errors)),
        "p90_deg": float(np.percentile(errors, 90)),
    }


def bearing_figures(
    bearings: list[BearingMeasurement],
    ground_truth: list[OdometrySample] | PoseTrajectory,
    access_points: list[AccessPointEstimate],
    radio_pose: list[float],
    frame_stamps: dict[bytes, np.ndarray] | None = None,
    hop_s: float = 0.5,
) -> dict[str, Any]:
    """Flat figures for ``wais eval``: ``bearing_median_deg``, ``bearing_p90_deg``, ``bearing_n``,
    ``bearing_uncalibrated_share``, ``bearing_window_fraction`` (when the CSI frame stamps per
    AP are given), and ``bearing_per_ap`` ``{mac: {n, median_deg, p90_deg[, window_fraction]}}``.
    """
    errors = bearing_errors_deg(bearings, ground_truth, access_points, radio_pose)
    overall = _stats(errors)
    figures: dict[str, Any] = {
        "bearing_median_deg": overall["median_deg"],
        "bearing_p90_deg": overall["p90_deg"],
        "bearing_n": overall["n"],
        "bearing_without_truth": int(np.count_nonzero(~np.isfinite(errors))),
        "bearing_uncalibrated_share": (
            float(np.mean([not b.calibrated for b in bearings])) if bearings else None
        ),
    }
    macs = np.array([b.txmac for b in bearings], dtype=object)
    per_ap: dict[str, dict[str, Any]] = {}
    for mac in sorted(set(macs.tolist()) | set(frame_stamps or {})):
        entry = _stats(errors[macs == mac]) if len(bearings) else _stats(np.array([]))
        if frame_stamps is not None and mac in frame_stamps:
            entry["window_fraction"] = window_fraction(
                int(np.count_nonzero(macs == mac)), frame_stamps[mac], hop_s
            )
        per_ap[mac_to_str(mac)] = entry
    if frame_stamps is not None:
        fractions = [e["window_fraction"] for e in per_ap.values() if "window_fraction" in e]
        figures["bearing_window_fraction"] = float(np.mean(fractions)) if fractions else None
    figures["bearing_per_ap"] = per_ap
    return figures
