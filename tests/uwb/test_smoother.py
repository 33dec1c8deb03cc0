"""The fixed-lag RTS smoother behind the Kalman tracker: the real-time track unchanged, each
state released with at least the lag of later ranges behind it, the smoothed track closer to the
truth, and a restart ends the smoothing chain; ``wais run`` writes it on ``/uwb/pose_smoothed``
and ``wais eval`` scores it."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.uwb.test_tracker import ANCHORS, HEIGHT, _errors, _ranges
from uwb_node.localiser import LocaliserConfig, UwbLocaliser
from uwb_node.smoother import FixedLagSmoother
from wais_ros.core.bags.io import read_messages, topics_of
from wais_ros.core.messages import odometry_from_msg
from wais_ros.tools.evaluation.report import evaluate, read_reference, read_run
from wais_ros.tools.pipeline import run_pipeline

LAG_S = 1.0
#: the lag of the published smoothed track on the simulated room (as bench.uwb's Hanyang rows)
ROOM_LAG_S = 2.0
BIN = Path(sys.executable).parent


def _run(ranges: list, **config: float) -> tuple[list, list, list[int]]:
    """Real-time poses, smoothed poses, and per smoothed pose the newest range stamp when it
    was released."""
    localiser = UwbLocaliser(LocaliserConfig(**config), ANCHORS, HEIGHT)
    poses, smoothed, released_at = [], [], []
    for r in ranges:
        poses += localiser.range(r)
        ready = localiser.smoothed()
        smoothed += ready
        released_at += [r.stamp_ns] * len(ready)
    return poses, smoothed, released_at


def test_the_real_time_track_is_unchanged_and_the_smoothed_one_is_closer() -> None:
    ranges, _ = _ranges(seed=3)
    plain, none, _ = _run(ranges)
    poses, smoothed, released_at = _run(ranges, track_smooth_lag_s=LAG_S)
    assert none == []  # no lag, no smoothed track
    assert len(poses) == len(plain)
    for a, b in zip(plain, poses, strict=True):
        assert a.stamp_ns == b.stamp_ns and np.array_equal(a.position, b.position)
    # released in stamp order, each with at least the lag of later ranges behind it
    stamps = np.array([p.stamp_ns for p in smoothed])
    assert np.all(np.diff(stamps) > 0)
    assert np.all(np.array(released_at) - stamps >= LAG_S * 1e9)
    assert len(smoothed) > 0.9 * len({p.stamp_ns for p in poses}) - 2 * LAG_S / 0.06
    real = {p.stamp_ns: p for p in poses}
    common = [s for s in smoothed[50:] if s.stamp_ns in real]
    rt = _errors(
        np.array([s.stamp_ns for s in common]),
        np.array([real[s.stamp_ns].position for s in common]),
    )
    sm = _errors(np.array([s.stamp_ns for s in common]), np.array([s.position for s in common]))
    assert np.sqrt(np.mean(sm**2)) < 0.8 * np.sqrt(np.mean(rt**2))
    # the later ranges add information: the smoothed position covariance is smaller
    assert np.mean([np.trace(s.covariance[:2, :2]) for s in common]) < np.mean(
        [np.trace(real[s.stamp_ns].covariance[:2, :2]) for s in common]
    )


def test_the_last_states_leave_at_the_end_and_a_restart_ends_the_chain() -> None:
    ranges, _ = _ranges(seed=4)
    localiser = UwbLocaliser(LocaliserConfig(track_smooth_lag_s=LAG_S), ANCHORS, HEIGHT)
    for r in ranges:
        localiser.range(r)
    held = localiser.smoothed()
    rest = localiser.smoothed(final=True)
    assert rest and rest[-1].stamp_ns == localiser.tracker.stamp_ns
    np.testing.assert_array_equal(rest[-1].position[:2], localiser.tracker.position)
    assert held[-1].stamp_ns < rest[0].stamp_ns
    # a new track: the states held leave then, smoothed only by what came before the restart
    tracker = localiser.tracker
    before = tracker.stamp_ns
    tracker.predict(before + 100_000_000)
    tracker.start(before + 200_000_000, np.array([1.0, 1.0, HEIGHT]), np.eye(3))
    out = localiser.smoothed()
    assert [s.stamp_ns for s in out] == [before, before + 100_000_000]


def test_a_lag_of_zero_is_refused_by_the_smoother() -> None:
    with pytest.raises(ValueError, match="track_smooth_lag_s"):
        FixedLagSmoother(0.0, 2)


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The simulated room (the UWB paper's Fig. 7/8), 60 s."""
    out = tmp_path_factory.mktemp("smoothed_room") / "uwb-room"
    sim = [str(BIN / "wais"), "sim", "--scenario", "uwb-room", "--seed", "2", "--duration", "60"]
    subprocess.run([*sim, "--out", str(out)], check=True, capture_output=True)
    return out


def test_wais_run_writes_the_smoothed_track_and_wais_eval_scores_it(
    room: Path, tmp_path: Path
) -> None:
    params = yaml.safe_load((room / "params.yaml").read_text())
    params["uwb_node"]["ros__parameters"]["track_smooth_lag_s"] = ROOM_LAG_S
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params))
    out = tmp_path / "run"
    run_pipeline(room, path, out, progress=False, batch=False)
    messages = list(read_messages(out, ["/uwb/pose", "/uwb/pose_smoothed"]))
    real = [odometry_from_msg(m.msg) for m in messages if m.topic == "/uwb/pose"]
    smoothed = [m for m in messages if m.topic == "/uwb/pose_smoothed"]
    assert len(smoothed) > 0.9 * len(real)
    poses = [odometry_from_msg(m.msg) for m in smoothed]
    assert all(p.frame_id == "map" and p.child_frame_id == "uwb_tag" for p in poses)
    stamps = np.array([p.stamp_ns for p in poses])
    assert np.all(np.diff(stamps) > 0)
    # written when a later range released it: the lag to twice the lag (and one range's
    # interval) behind; the last ones at the run's end
    lag = (np.array([m.stamp_ns for m in smoothed]) - stamps) / 1e9
    last_range = max(m.stamp_ns for m in read_messages(out, ["/uwb/range"]))
    ended = np.array([m.stamp_ns for m in smoothed]) >= last_range
    assert np.all(lag[~ended] >= ROOM_LAG_S) and np.all(lag <= 2 * ROOM_LAG_S + 0.2)
    assert stamps[-1] == real[-1].stamp_ns  # the last state too, at the end
    figures = evaluate(read_run(out), read_reference(room))
    assert figures["uwb_smoothed_ate_rmse_m"] < 0.9 * figures["uwb_ate_rmse_m"]
    assert figures["uwb_smoothed_ate_median_m"] < figures["uwb_ate_median_m"]
    # the real-time track is the one without smoothing
    plain = tmp_path / "plain"
    run_pipeline(room, room / "params.yaml", plain, progress=False, batch=False)
    assert "/uwb/pose_smoothed" not in topics_of(plain)
    unsmoothed = [odometry_from_msg(m.msg) for m in read_messages(plain, ["/uwb/pose"])]
    assert [p.stamp_ns for p in unsmoothed] == [p.stamp_ns for p in real]
    for a, b in zip(unsmoothed, real, strict=True):
        assert np.array_equal(a.position, b.position)
