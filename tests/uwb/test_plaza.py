"""``wais ingest --format plaza``: the gtsam wheel's Plaza range-only datasets as a recording."""

import json
from pathlib import Path

import gtsam
import numpy as np
import pytest

from wais_ros.core.bags.io import read_messages, topics_of
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import yaw_of_quaternion
from wais_ros.core.messages import odometry_from_msg
from wais_ros.core.uwb import range_from_msg
from wais_ros.tools.evaluation.uwb import range_errors, uwb_figures, uwb_truth
from wais_ros.tools.ingest_plaza import ingest_plaza, read_plaza


def _prefix(name: str) -> str:
    return gtsam.findExampleDataFile(f"{name}_TD.txt")[: -len("_TD.txt")]


@pytest.fixture(scope="module")
def plaza2(tmp_path_factory):
    out = tmp_path_factory.mktemp("plaza") / "plaza2"
    counts, notes = ingest_plaza(_prefix("Plaza2"), out)
    return out, counts, notes, list(read_messages(out))


def test_plaza2_topics_counts_and_anchors(plaza2):
    out, counts, notes, _ = plaza2
    assert topics_of(out) == {
        "/odom": "nav_msgs/msg/Odometry",
        "/ground_truth": "nav_msgs/msg/Odometry",
        "/uwb/range": "rf_msgs/msg/UwbRange",
    }
    # Plaza2: 4090 odometry steps (+ the start), 4091 RTK poses, 1,816 ranges to 4 beacons
    assert counts == {"/odom": 4091, "/ground_truth": 4091, "/uwb/range": 1816}
    anchors, tag_pose = uwb_truth(out / "params.yaml")
    assert sorted(anchors) == ["B0", "B1", "B5", "B6"]
    assert np.allclose(anchors["B1"], [-68.926537, 18.377797, 0.0])
    assert tag_pose == [0.0] * 6
    assert any("turned by pi" in n for n in notes)


def test_plaza2_ranges_read_long_by_the_hardware_bias(plaza2):
    out, _, _, messages = plaza2
    truth = [odometry_from_msg(m.msg) for m in messages if m.topic == "/ground_truth"]
    ranges = [range_from_msg(m.msg) for m in messages if m.topic == "/uwb/range"]
    assert {r.anchor_id for r in ranges} == {"B0", "B1", "B5", "B6"}
    assert all(np.all(np.isfinite(r.anchor_position)) for r in ranges)
    anchors, tag_pose = uwb_truth(out / "params.yaml")
    figures = uwb_figures(range_errors(ranges, truth, anchors, tag_pose))
    assert 2.5 < figures["range_bias_median_m"] < 3.1  # docs/FACTS.md section 7: ~2.8 m long


def test_plaza2_odometry_follows_the_ground_truth_over_a_stretch(plaza2):
    _, _, _, messages = plaza2
    odom = [odometry_from_msg(m.msg) for m in messages if m.topic == "/odom"]
    truth = [odometry_from_msg(m.msg) for m in messages if m.topic == "/ground_truth"]
    # over 100 steps (~10 s, tens of metres) from pose k, odometry moved as the truth did,
    # the truth's heading (turned) pointing the way the vehicle drove
    for k in (500, 1500, 3000):
        o0, o1, g0, g1 = odom[k], odom[k + 100], truth[k], truth[k + 100]
        dyaw = yaw_of_quaternion(g0.orientation) - yaw_of_quaternion(o0.orientation)
        c, s = np.cos(dyaw), np.sin(dyaw)
        step = o1.position[:2] - o0.position[:2]
        moved = np.array([c * step[0] - s * step[1], s * step[0] + c * step[1]])
        assert np.linalg.norm(g1.position[:2] - g0.position[:2]) > 10.0
        assert np.linalg.norm(moved - (g1.position[:2] - g0.position[:2])) < 1.5


def test_plaza1_heading_is_kept_and_a_bad_prefix_is_named(tmp_path):
    assert read_plaza(_prefix("Plaza1")).heading_turn == 0.0
    with pytest.raises(WaisError, match=r"nothing_\.mat"):
        ingest_plaza(Path(tmp_path) / "nothing", tmp_path / "out")


def test_plaza2_through_wais_ingest_run_eval(tmp_path):
    from wais_ros.tools.cli.main import main as wais

    bag, run, figures = tmp_path / "plaza2", tmp_path / "run", tmp_path / "figures.json"
    assert wais(["ingest", "--format", "plaza", _prefix("Plaza2"), "--out", str(bag)]) == 0
    assert wais(["run", str(bag), "--params", str(bag / "params.yaml"), "--out", str(run)]) == 0
    ranges = [range_from_msg(m.msg) for m in read_messages(run, ["/uwb/range"])]
    assert len(ranges) == 1816 and all(np.all(np.isfinite(r.anchor_position)) for r in ranges)
    bounds = ["range_error_median_m<=3.1", "range_error_median_m>=2.5"]
    status = wais(
        ["eval", str(run), "--reference", str(bag), "--json", str(figures), "--require", *bounds]
    )
    assert status == 0
    values = json.loads(figures.read_text())
    assert values["bearing_median_deg"] is None  # no Wi-Fi in Plaza
