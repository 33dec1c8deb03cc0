"""The Kalman tracker (the paper's F, B, Q) and the localiser: a moving tag followed, from
fixes and from ranges, NLOS ranges refused, the running bias found."""

import numpy as np
import pytest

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


def _papers_matrices(dims: int, dt: float, accel_sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The paper's F and Q = B B^T accel_sigma^2 (eqs. 5-6), B = [dt^2 / 2 I, dt I]."""
    F = np.eye(2 * dims)
    F[:dims, dims:] = dt * np.eye(dims)
    B = np.vstack([0.5 * dt**2 * np.eye(dims), dt * np.eye(dims)])
    return F, B @ B.T * accel_sigma**2


@pytest.mark.parametrize("dims", [2, 3])
def test_the_prediction_is_the_papers_f_and_q(dims: int) -> None:
    tracker = KalmanTracker(TrackerConfig(track_accel_sigma=2.0), dims=dims)
    rng = np.random.default_rng(dims)
    root = rng.normal(size=(2 * dims, 2 * dims))
    covariance = root @ root.T  # correlated axes: the block form must not assume a diagonal P
    tracker.start(0, rng.normal(size=3), covariance)
    tracker.x[dims:] = rng.normal(size=dims)
    tracker.P = covariance.copy()
    x0 = tracker.x.copy()
    assert tracker.predict(300_000_000)  # dt = 0.3 s
    F, Q = _papers_matrices(dims, 0.3, 2.0)
    np.testing.assert_allclose(tracker.x, F @ x0, rtol=1e-12)
    np.testing.assert_allclose(tracker.P, F @ covariance @ F.T + Q, rtol=1e-12, atol=1e-12)
    if dims == 2:  # eqs. 3-4 with u = 0, and B's column [dt^2 / 2, dt]
        np.testing.assert_allclose(F @ [1.0, 2.0, 0.5, -1.0], [1.15, 1.7, 0.5, -1.0])
        np.testing.assert_allclose(Q[:, 0], np.array([0.045**2, 0, 0.045 * 0.3, 0]) * 4.0)
    assert not tracker.predict(100_000_000)  # an older stamp is refused, the state kept


def test_link_offsets_walk_and_stay_out_of_the_motion() -> None:
    config = TrackerConfig(track_accel_sigma=2.0, track_link_sigma_m=0.05, track_link_walk=0.01)
    tracker = KalmanTracker(config, dims=2, links=3)
    tracker.start(0, np.array([1.0, 2.0, 0.0]), np.eye(3) * 0.01)
    tracker.x[4:] = [0.02, -0.01, 0.03]
    P0, x0 = tracker.P.copy(), tracker.x.copy()
    assert tracker.predict(500_000_000)
    F, Q = _papers_matrices(2, 0.5, 2.0)
    np.testing.assert_allclose(tracker.P[:4, :4], F @ P0[:4, :4] @ F.T + Q, rtol=1e-12)
    np.testing.assert_allclose(tracker.x[4:], x0[4:])  # offsets: a random walk, mean kept
    np.testing.assert_allclose(np.diag(tracker.P)[4:], 0.05**2 + 0.01**2 * 0.5)
    assert np.all(tracker.P[:4, 4:] == 0.0)
    # a range to link 1 reading 0.2 m long moves that link's offset, the others not
    anchor = np.array([5.0, 2.0, 0.0])
    assert tracker.update_range(600_000_000, anchor, 4.0 + 0.2, 0.03, 0.0, link=1)
    learnt = tracker.offsets
    assert learnt[1] > x0[5] and np.allclose(learnt[[0, 2]], [0.02, 0.03])
    tracker.start(700_000_000, np.array([1.0, 2.0, 0.0]), np.eye(3) * 0.01)
    np.testing.assert_allclose(tracker.offsets, learnt)  # a restarted track keeps the links'
    assert np.all(tracker.P[:4, 4:] == 0.0)


def _walk(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and the tag's (x, y) on a circle at 0.8 m/s."""
    t = np.arange(0, int(seconds * 1e9), PERIOD_NS)
    angle = 0.8 * (t / 1e9) / 2.0
    return t, np.column_stack([4.0 + 2.0 * np.cos(angle), 3.0 + 2.0 * np.sin(angle)])


def _ranges(
    bias: float = 0.0, nlos_every: int = 0, seed: int = 1, offsets: dict[str, float] | None = None
) -> tuple[list, np.ndarray]:
    rng = np.random.default_rng(seed)
    stamps, xy = _walk(30.0)
    offsets = offsets or {}
    names = list(ANCHORS)
    out = []
    for i, (t, p) in enumerate(zip(stamps, xy, strict=True)):
        name = names[i % len(names)]
        d = np.linalg.norm(ANCHORS[name] - np.append(p, HEIGHT)) + bias + rng.normal(0, 0.03)
        d += offsets.get(name, 0.0)
        if nlos_every and i % nlos_every == 0:
            d += 2.0
        out.append(UwbRangeMeasurement(int(t), name, "T0", d, 0.03, ANCHORS[name].copy()))
    return out, xy


def _track(mode: str, ranges: list, **config: float) -> tuple[UwbLocaliser, np.ndarray, np.ndarray]:
    localiser = UwbLocaliser(LocaliserConfig(track_mode=mode, **config), ANCHORS, HEIGHT)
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


def test_per_link_offsets_are_estimated_and_the_track_gains() -> None:
    # each anchor reads long or short by its own few cm (antenna delays), on top of a common bias
    truth = {"A1": 0.08, "A2": -0.06, "A3": 0.0, "A4": 0.05, "A5": -0.07}
    ranges, _ = _ranges(bias=0.1, offsets=truth)
    _, plain_stamps, plain = _track("range", ranges, track_link_sigma_m=0.0)
    localiser, stamps, tracked = _track("range", ranges, track_link_sigma_m=0.05)
    plain_error = np.median(_errors(plain_stamps[50:], plain[50:]))
    error = np.median(_errors(stamps[50:], tracked[50:]))
    assert error < 0.7 * plain_error, (error, plain_error)
    estimated = localiser.link_offsets
    assert set(estimated) == set(truth)
    names = sorted(truth)
    found = np.array([estimated[a] for a in names])
    wanted = np.array([truth[a] for a in names])
    # the common part is shared with the running bias: the differences are what is observable
    np.testing.assert_allclose(found - found.mean(), wanted - wanted.mean(), atol=0.02)
    assert _track("fix", ranges)[0].link_offsets == {}  # fixes as observations: no link states


def test_a_range_without_anchor_position_is_dropped() -> None:
    localiser = UwbLocaliser(LocaliserConfig(), ANCHORS, HEIGHT)
    assert localiser.range(UwbRangeMeasurement(0, "A9", "T0", 3.0)) == []
    assert localiser.counters.snapshot()["dropped/unknown_anchor"] == 1
