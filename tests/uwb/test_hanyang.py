"""Real DW1000 ranges with RTK truth (Hanyang 2024, Apache-2.0): the ingest, and our LS and KF
(with its per-link range offsets) against the authors' own LS and ESKF on Trajectory A case 1."""

from pathlib import Path

import numpy as np
import pytest

from uwb_node.localiser import LocaliserConfig, UwbLocaliser
from wais_ros.core.bags.io import read_messages
from wais_ros.core.config import read_params_file
from wais_ros.core.trajectory import PoseTrajectory
from wais_ros.core.uwb import parse_anchors, range_from_msg
from wais_ros.tools.ingest_hanyang import (
    AUTHORS_RMSE_2D,
    TAG_HEIGHT_M,
    ingest_hanyang,
    read_hanyang,
)

DYNAMIC = (
    Path(__file__).resolve().parents[3] / "shared" / "data" / "uwb" / "hanyang-2024" / "dynamic"
)
pytestmark = pytest.mark.skipif(not DYNAMIC.exists(), reason="the Hanyang dataset is not here")


def _rmse(poses: list, truth: PoseTrajectory) -> float:
    stamps, index = np.unique([p[0] for p in poses], return_index=True)
    xy = np.array([p[1] for p in poses])[index]
    covered = truth.covers(stamps)
    error = xy[covered, :2] - truth.at(stamps[covered]).matrices()[:, :2, 3]
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))


@pytest.mark.parametrize("case", ["LOS", "NLOS"])
def test_our_ls_and_kf_beat_the_authors(case: str) -> None:
    data = read_hanyang(DYNAMIC / f"{case}_Trajectory_A_Case_1")
    assert set(data.anchors) == {"A3", "A5", "A9", "A12"} and len(data.ranges) > 8000
    truth = PoseTrajectory.from_samples(data.truth)
    authors_ls, authors_eskf = AUTHORS_RMSE_2D[case]
    fixes = UwbLocaliser(LocaliserConfig(track_mode="fix"), data.anchors, TAG_HEIGHT_M)
    poses = [p for r in data.ranges for p in fixes.range(r)]
    ls = _rmse([(p.stamp_ns, p.fix.position) for p in poses if p.fix is not None], truth)
    ranges = UwbLocaliser(LocaliserConfig(track_mode="range"), data.anchors, TAG_HEIGHT_M)
    kf = _rmse([(p.stamp_ns, p.position) for r in data.ranges for p in ranges.range(r)], truth)
    assert ls < authors_ls and kf < authors_eskf, (ls, kf)
    # per-link range offsets, estimated near the anchors where the geometry separates them, keep
    # the far track straight (without them: 0.81 m LOS, 0.76 m NLOS; the 0.5 m target is missed)
    assert kf < 0.7, kf


def test_the_ingest_writes_ranges_truth_and_params(tmp_path: Path) -> None:
    folder = DYNAMIC / "NLOS_Trajectory_A_Case_1"
    counts, data = ingest_hanyang(folder, tmp_path / "bag")
    assert counts["/uwb/range"] == len(data.ranges) and counts["/ground_truth"] == len(data.truth)
    uwb = read_params_file(tmp_path / "bag" / "params.yaml", "uwb_node")
    anchors = parse_anchors(uwb["anchors"])
    np.testing.assert_allclose(anchors["A12"], [0.69, 0.87, 0.5])
    assert uwb["tag_pose"][2] == TAG_HEIGHT_M
    # the graph gets the same survey (as wais sim gives it): it fuses the same ranges
    graph = read_params_file(tmp_path / "bag" / "params.yaml", "wifi_graph_node")
    assert graph["anchors"] == uwb["anchors"] and graph["tag_pose"] == uwb["tag_pose"]
    first = range_from_msg(next(iter(read_messages(tmp_path / "bag", ["/uwb/range"]))).msg)
    assert first.stamp_ns == data.ranges[0].stamp_ns
    np.testing.assert_allclose(first.anchor_position, anchors[first.anchor_id])
