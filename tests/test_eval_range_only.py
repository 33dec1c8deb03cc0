"""``wais eval`` of a run that placed the robot by UWB ranges alone (issue 15): nothing observed
its orientation, so the orientation figures are "not observed" (None, "n/a"), not the 56 deg
median uwb-room gave; with the odometry fused they are figures again."""

import json

import pytest
import yaml

from tests.uwb.labyrinth import write_labyrinth
from wais_ros.tools.cli.main import main
from wais_ros.tools.pipeline import read_summary

ORIENTATION = "orientation median, real time (deg)"


@pytest.mark.parametrize(
    ("wheels", "range_only", "observed"),
    [
        (True, True, False),  # range_only: the wheels are not read
        (False, False, False),  # a recording of ranges alone
        (True, False, True),  # the wheels fused: the yaw is observed
    ],
)
def test_a_range_only_run_reports_its_orientation_as_not_observed(
    tmp_path, capsys, wheels, range_only, observed
):
    bag = tmp_path / "labyrinth"
    anchors, _ = write_labyrinth(bag, wheels=wheels)
    graph = {"anchors": anchors, "keyframe_interval": 0.25, "fixed_lag": 0.0}
    graph |= {"initial_pose_sigma": [10.0, 10.0, 0.01, 0.01, 0.01, 3.0], "bearing_delay": 0.3}
    graph |= {"range_only": True} if range_only else {}
    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump(
            {
                "uwb_node": {"ros__parameters": {"anchors": anchors}},
                "wifi_graph_node": {"ros__parameters": graph},
            }
        )
    )
    run = tmp_path / "run"
    assert main(["run", str(bag), "--params", str(params), "--out", str(run), "--quiet"]) == 0
    summary = read_summary(run)
    assert summary is not None and summary.range_only is not observed
    capsys.readouterr()
    figures_file = tmp_path / "figures.json"
    assert main(["eval", str(run), "--reference", str(bag), "--json", str(figures_file)]) == 0
    table = {line[:50].strip(): line[50:].strip() for line in capsys.readouterr().out.splitlines()}
    figures = json.loads(figures_file.read_text())
    assert figures["ate_median_m"] < 0.5  # the position is still measured
    orientation = [k for k in figures if "orientation" in k and not k.startswith("odom_")]
    assert {k.split("orientation")[0] for k in orientation} == {"", "smoothed_", "batch_"}
    if observed:
        assert all(isinstance(figures[k], float) for k in orientation)
        assert table[ORIENTATION] == f"{figures['orientation_median_deg']:.3f}"
    else:
        assert all(figures[k] is None for k in orientation)
        assert table[ORIENTATION] == "n/a"
    if wheels:  # the odometry alone is a trajectory with an orientation either way
        assert isinstance(figures["odom_orientation_median_deg"], float)
