"""The Kalman tracker (the paper's F, B, Q) and the localiser: a moving tag followed, from
fixes and from ranges, NLOS ranges refused, the running bias found."""

import numpy as np

from uwb_node.localiser import LocaliserConfig, UwbLocaliser
from uwb_node.tracker import KalmanTracker, TrackerConfig
from wais_ros.core.uwb import UwbRangeMeasurement

ANCHORS = {
    "A1": np.array([0.8, 0.8, 1.5]),
    "A2": np.array([7.4, 0.8, 1.5]),
    "A3": np.array([7.4, 5.2, 1.5]),
    "A4": np.array([0.8, 5.2, 1.5]),
    "A5": np.array([4.0, 3.0, 2.5]),
}
HEIGHT = 1.2
PERIOD_NS = 60_000_000  # one range every 60 ms, anchors in turn (TDMA)


def test_the_papers_matrices() -> None:
    tracker = KalmanTracker(TrackerConfig(track_accel_sigma=2.0), dims=2)
    F, B, Q = tracker.matrices(0.3)
    x = np.array([1.0, 2.0, 0.5, -1.0])  # p, v
    np.testing.assert_allclose(F @ x, [1.15, 1.7, 0.5, -1.0])  # eqs. 3-4 with u = 0
    np.testing.assert_allclose(B[:, 0], [0.045, 0.0, 0.3, 0.0])  # [dt^2 / 2, dt]
    np.testing.assert_allclose(Q, B @ B.T * 4.0)


def _walk(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and the tag's (x, y) on a circle at 0.8 m/s."""
    t = np.arange(0, int(seconds * 1e9), PERIOD_NS)
    angle = 0.8 * (t / 1e9) / 2.0
    return t, np.column_stack([4.0 + 2.0 * np.cos(angle), 3.0 + 2.0 * np.sin(angle)])


def _ranges(bias: float = 0.0, nlos_every: int = 0, seed: int = 1) -> tuple[list, np.ndarray]:
    rng = np.random.default_rng(seed)
    stamps, xy = _walk(30.0)
    names = list(ANCHORS)
    out = []
    for i, (t, p) in enumerate(zip(stamps, xy, strict=True)):
        name = names[i % len(names)]
        d = np.linalg.norm(ANCHORS[name] - np.append(p, HEIGHT)) + bias + rng.normal(0, 0.03)
        if nlos_every and i % nlos_every == 0:
            d += 2.0
        out.append(UwbRangeMeasurement(int(t), name, "T0", d, 0.03, ANCHORS[name].copy()))
    return out, xy


def _track(mode: str, ranges: list) -> tuple[UwbLocaliser, np.ndarray, np.ndarray]:
    localiser = UwbLocaliser(LocaliserConfig(track_mode=mode), ANCHORS, HEIGHT)
    poses = [p for r in ranges for p in localiser.range(r)]
    localiser.speeds = np.array([np.linalg.norm(p.velocity) for p in poses])
    stamps = np.array([p.stamp_ns for p in poses])
    return localiser, stamps, np.array([p.position for p in poses])


def _errors(stamps: np.ndarray, positions: np.ndarray) -> np.ndarray:
    t, xy = _walk(30.0)
    truth = np.column_stack([np.interp(stamps, t, xy[:, 0]), np.interp(stamps, t, xy[:, 1])])
    return np.linalg.norm(positions[:, :2] - truth, axis=1)


def test_a_moving_tag_is_tracked_from_fixes_and_from_ranges() -> None:
    ranges, _ = _ranges()
    _, stamps, fixes = _track("fix", ranges)
    localiser, r_stamps, tracked = _track("range", ranges)
    assert len(r_stamps) > 3 * len(stamps)  # a pose per range, not per cycle
    from_fixes = np.median(_errors(stamps[10:], fixes[10:]))
    from_ranges = np.median(_errors(r_stamps[50:], tracked[50:]))
    # a cycle's fix smears 0.25 m of walk into one: ranges one by one do better
    assert from_ranges < 0.045 and from_fixes < 0.08 and from_ranges < from_fixes
    assert np.all(tracked[:, 2] == HEIGHT)
    assert abs(np.median(localiser.speeds[50:]) - 0.8) < 0.05


def test_nlos_ranges_are_refused_and_the_bias_found() -> None:
    ranges, _ = _ranges(bias=0.25, nlos_every=7)
    localiser, stamps, tracked = _track("range", ranges)
    assert abs(localiser.bias_m - 0.25) < 0.05
    refused = localiser.counters.snapshot()["dropped/gated_range"]
    assert refused >= 0.8 * len(ranges) / 7
    assert np.median(_errors(stamps[50:], tracked[50:])) < 0.045


def test_a_range_without_anchor_position_is_dropped() -> None:
    localiser = UwbLocaliser(LocaliserConfig(), ANCHORS, HEIGHT)
    assert localiser.range(UwbRangeMeasurement(0, "A9", "T0", 3.0)) == []
    assert localiser.counters.snapshot()["dropped/unknown_anchor"] == 1
