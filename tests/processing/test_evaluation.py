"""Bearing error against ground truth: geometry checked by hand."""

import numpy as np
import pytest

from wais_ros.core.geometry import quaternion_from_yaw
from wais_ros.core.measurements import AccessPointEstimate, BearingMeasurement, OdometrySample
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.tools.evaluation.bearings import (
    bearing_errors_deg,
    bearing_figures,
    true_bearings,
    window_fraction,
)

AP = bytes([2, 0, 0, 0, 0, 9])


def _truth():
    """The robot drives along +x from (0, 0) to (10, 0) in 10 s, turning from yaw 0 to 90 deg."""
    return [
        OdometrySample(
            stamp_ns=i * 10**9,
            position=np.array([float(i), 0.0, 0.0]),
            orientation=quaternion_from_yaw(np.radians(9.0 * i)),
            frame_id="map",
        )
        for i in range(11)
    ]


def test_true_bearings_interpolate_the_pose_and_apply_the_radio_pose():
    aps = [AccessPointEstimate(AP, np.array([5.0, 5.0, 2.0]))]
    # at t = 5 s: robot at (5, 0) with yaw 45 deg; radio 1 m ahead of base_link, turned 90 deg
    # -> radio at (5.707, 0.707), heading 135 deg; AP direction atan2(4.293, -0.707)
    radio_pose = [1.0, 0.0, 0.3, 0.0, 0.0, np.pi / 2]
    expected = np.arctan2(5.0 - np.sin(np.pi / 4), 5.0 - 5.0 - np.cos(np.pi / 4)) - 3 * np.pi / 4
    for error_deg in (0.0, 7.0, -20.0):
        b = BearingMeasurement(5 * 10**9, AP, float(expected + np.radians(error_deg)))
        (e,) = bearing_errors_deg([b], _truth(), aps, radio_pose)
        assert e == pytest.approx(abs(error_deg), abs=1e-6)


def test_true_bearings_of_unsorted_and_shared_stamps_match_one_by_one():
    other = bytes([2, 0, 0, 0, 0, 8])
    aps = [
        AccessPointEstimate(AP, np.array([5.0, 5.0, 2.0])),
        AccessPointEstimate(other, np.zeros(3)),
    ]
    stamps = [7 * 10**9 + 3, 2 * 10**9, 7 * 10**9 + 3, 5 * 10**9, 11 * 10**9, 2 * 10**9]
    macs = [AP, other, other, AP, AP, AP]
    bearings = [BearingMeasurement(t, mac, 0.0) for t, mac in zip(stamps, macs, strict=True)]
    track = PoseTrajectory.from_samples(_truth())
    together = true_bearings(bearings, track, aps, [0.2, 0.0, 0.0, 0.0, 0.0, 0.3])
    alone = [true_bearings([b], _truth(), aps, [0.2, 0.0, 0.0, 0.0, 0.0, 0.3])[0] for b in bearings]
    assert np.isnan(together[4]) and np.isnan(alone[4])  # after the ground truth ends
    assert np.array_equal(together, np.array(alone), equal_nan=True)
    assert together[0] != together[2]  # one stamp, two APs


def test_figures_per_ap_overall_and_the_share_of_windows():
    other = bytes([2, 0, 0, 0, 0, 8])
    aps = [
        AccessPointEstimate(AP, np.array([3.0, 4.0, 0.0])),
        AccessPointEstimate(other, np.zeros(3)),
    ]
    truth = _truth()
    bearings = []
    for k in range(10):  # AP: errors 0..9 deg at t = 0.5 .. 9.5 s (robot at x = t, yaw 9 t)
        t = k + 0.5
        yaw = np.radians(9.0 * t)
        aoa = np.arctan2(4.0, 3.0 - t) - yaw + np.radians(k)
        bearings.append(BearingMeasurement(round(t * 1e9), AP, float(np.angle(np.exp(1j * aoa)))))
    bearings.append(BearingMeasurement(20 * 10**9, AP, 0.0))  # after the ground truth ends
    stamps = {AP: np.arange(0, 10 * 10**9, 10**8), other: np.arange(0, 10**9, 10**8)}
    figures = bearing_figures(bearings, truth, aps, [0.0] * 6, frame_stamps=stamps, hop_s=0.5)
    assert figures["bearing_n"] == 10
    assert figures["bearing_without_truth"] == 1
    assert figures["bearing_median_deg"] == pytest.approx(4.5, abs=1e-6)
    assert figures["bearing_p90_deg"] == pytest.approx(8.1, abs=1e-6)
    per_ap = figures["bearing_per_ap"]
    assert per_ap["02:00:00:00:00:09"]["window_fraction"] == pytest.approx(11 / 20)
    assert per_ap["02:00:00:00:00:08"] == {
        "n": 0,
        "median_deg": None,
        "p90_deg": None,
        "window_fraction": 0.0,
    }
    assert figures["bearing_window_fraction"] == pytest.approx(11 / 40)
    assert figures["bearing_uncalibrated_share"] == 0.0


def test_window_fraction_counts_only_slots_with_frames():
    stamps = np.array([0, 1, 2, 10, 11]) * 10**9  # slots of 1 s: 0, 1, 2, 10, 11 -> 5 slots
    assert window_fraction(4, stamps, 1.0) == pytest.approx(0.8)
    assert window_fraction(9, stamps, 1.0) == 1.0
