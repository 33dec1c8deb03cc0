"""``wais ingest --format librsf`` and ``wais run`` on libRSF's Labyrinth (real UWB + wheels).

The data (84 KB, CC BY-SA 4.0, ``data/librsf-labyrinth/SOURCE.md``) is the CI fixture of range
+ odometry fusion: a small robot, 4 surveyed anchors, 30 s, ground truth.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.uwb.labyrinth import DATA, write_labyrinth
from wais_ros.core.bags.io import read_messages, topics_of
from wais_ros.core.errors import WaisError
from wais_ros.core.messages import odometry_from_msg
from wais_ros.tools.evaluation.trajectory import trajectory_errors
from wais_ros.tools.evaluation.uwb import uwb_truth
from wais_ros.tools.ingest_librsf import ingest_librsf
from wais_ros.tools.pipeline import run_pipeline


@pytest.fixture(scope="module")
def labyrinth(tmp_path_factory):
    root = tmp_path_factory.mktemp("librsf")
    bag = root / "labyrinth"
    counts, notes = ingest_librsf(DATA, bag)
    summary = run_pipeline(bag, bag / "params.yaml", root / "run", progress=False, batch=False)
    return bag, root / "run", counts, notes, summary


def _odometry(bag: Path, topic: str) -> list:
    return [odometry_from_msg(m.msg) for m in read_messages(bag, [topic])]


def test_the_labyrinth_is_ingested_with_its_anchors(labyrinth):
    bag, _, counts, notes, _ = labyrinth
    assert counts == {"/odom": 233, "/ground_truth": 233, "/uwb/range": 233} and notes == []
    assert set(topics_of(bag)) == {"/odom", "/ground_truth", "/uwb/range"}
    anchors, _ = uwb_truth(bag / "params.yaml")
    assert sorted(anchors) == ["A105", "A107", "A108", "A109"]
    assert np.allclose(anchors["A108"], [2.385, 2.36, 0.0])
    # the wheel speeds read as the half-track model: odometry alone fits the truth's shape
    odometry = trajectory_errors(_odometry(bag, "/odom"), _odometry(bag, "/ground_truth"))
    assert odometry["ate_se2_median_m"] < 0.1


def test_ranges_and_odometry_track_the_robot_in_the_anchors_frame(labyrinth):
    bag, run, _, _, summary = labyrinth
    truth = _odometry(bag, "/ground_truth")
    ours = trajectory_errors(_odometry(run, "/wais/odometry"), truth)
    odometry = trajectory_errors(_odometry(bag, "/odom"), truth)
    # measured: 0.048 m median in the anchors' frame (odometry alone: metres off, its own frame)
    assert ours["ate_median_m"] < 0.1 < odometry["ate_median_m"]
    graph = summary.counters["wifi_graph_node"]
    assert graph["ranges"] == 233 and graph["anchors_discovered"] == 4
    assert summary.uwb_ranges == 233


def test_ranges_alone_track_the_robot_with_a_random_walk_between_keyframes(tmp_path):
    """No odometry: the ranges and truth alone, keyframes every 0.25 s of range stamps."""
    bag = tmp_path / "ranges-only"
    anchors, truth = write_labyrinth(bag, wheels=False)
    graph = {
        "anchors": anchors,
        "keyframe_interval": 0.25,
        "bearing_delay": 0.3,
        "fixed_lag": 0.0,
        "initial_pose_sigma": [10.0, 10.0, 0.01, 0.01, 0.01, 3.0],
        "range_only_walk": 0.5,
    }
    params = {
        "uwb_node": {"ros__parameters": {"anchors": anchors}},
        "wifi_graph_node": {"ros__parameters": graph},
    }
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    summary = run_pipeline(
        bag, tmp_path / "params.yaml", tmp_path / "run", progress=False, batch=False
    )
    ours = trajectory_errors(_odometry(tmp_path / "run", "/wais/odometry"), truth)
    # measured: 0.22 m median (with the wheels, 0.05 m); keyframes at 4 Hz over 30 s
    assert ours["ate_median_m"] < 0.4
    assert 100 < summary.counters["wifi_graph_node"]["keyframes"] < 130


def test_a_file_without_ranges_is_an_error(tmp_path):
    source = tmp_path / "X_Input.txt"
    source.write_text("odom2diff 0.1 0 0 0 0.0785 0.0001 0.0001 0.0001\n")
    with pytest.raises(WaisError, match="no odom2diff and range2"):
        ingest_librsf(source, tmp_path / "out")
    source.write_text("range2 0.1 two 0.01 0 0 105 0\n")
    with pytest.raises(WaisError, match="not a range2 line"):
        ingest_librsf(source, tmp_path / "out")
