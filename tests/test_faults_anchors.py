"""Surveyed UWB anchors that are no place (1e300 m, NaN, infinite, not x,y,z) and a tag pose that
is none: one check (``core/uwb.py: parse_anchors``), the same line from uwb_node and
wifi_graph_node, at start-up, on both paths (``wais run --params``, the live nodes) (issue 15).
"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.faults import ODOM, odom
from uwb_node.config import UwbConfig
from uwb_node.ingest import UwbIngest
from wais_ros.core.bags.io import BagWriter
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.errors import ConfigError
from wais_ros.core.messages import odometry_msg
from wais_ros.core.uwb import UWB_RANGE, UwbRangeMeasurement, uwb_range_msg
from wais_ros.tools.cli.main import main
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph

BIN = Path(sys.executable).parent
BAD_ANCHORS = {
    "A=1e300,0,1": "is more than 1e+06 m from the map origin",
    "A=0,-2e6,1": "is more than 1e+06 m from the map origin",
    "A=nan,0,1": "is not 'ID=x,y,z' (metres)",
    "A=inf,0,1": "is not 'ID=x,y,z' (metres)",
    "A=1,2": "is not 'ID=x,y,z' (metres)",
    "A=1,2,3,4": "is not 'ID=x,y,z' (metres)",
}


@pytest.mark.parametrize("entry", BAD_ANCHORS)
def test_an_anchor_that_is_no_place_is_the_same_error_on_both_nodes(entry):
    said = []
    for make in (
        lambda: WifiGraph(GraphConfig(anchors=[entry])),
        lambda: UwbIngest(UwbConfig(source="log", path="x.log", anchors=[entry])),
    ):
        with pytest.raises(ConfigError) as error:
            make()
        said.append(str(error.value))
    assert said[0] == said[1] == f"anchors: {entry!r} {BAD_ANCHORS[entry]}"


def test_a_far_but_real_anchor_is_accepted():
    WifiGraph(GraphConfig(anchors=["A=999999,0,1"]))
    UwbIngest(UwbConfig(source="log", path="x.log", anchors=["A=-999999,0,1"]))


@pytest.mark.parametrize("tag_pose", [[0.0, 0.0, math.nan, 0.0, 0.0, 0.0], [0.0] * 5])
def test_uwb_node_refuses_a_tag_pose_the_graph_refuses(tag_pose):
    with pytest.raises(ConfigError, match="tag_pose"):
        WifiGraph(GraphConfig(tag_pose=tag_pose))
    with pytest.raises(ConfigError, match=r"tag_pose: needs 6 finite values"):
        UwbIngest(UwbConfig(source="log", path="x.log", tag_pose=tag_pose))


def _ranges_and_odometry(path: Path) -> Path:
    kit = RosbagsKit()
    with BagWriter(path) as writer:
        for i in range(50):
            stamp, sample = odom(i)
            writer.write("/odom", ODOM, stamp, odometry_msg(kit, sample))
            measured = UwbRangeMeasurement(stamp, "A", "T", 2.0, 0.1, np.ones(3))
            writer.write("/uwb/range", UWB_RANGE, stamp, uwb_range_msg(kit, measured))
    return path


@pytest.mark.parametrize("node", ["wifi_graph_node", "uwb_node"])
def test_wais_run_refuses_such_an_anchor_in_one_line_and_writes_nothing(tmp_path, capsys, node):
    bag = _ranges_and_odometry(tmp_path / "bag")
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({node: {"ros__parameters": {"anchors": ["A=1e300,0,1"]}}}))
    assert main(["run", str(bag), "--params", str(params), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"wais run: error: anchors: 'A=1e300,0,1' {BAD_ANCHORS['A=1e300,0,1']}"
    assert not (tmp_path / "o").exists()


@pytest.mark.ros
@pytest.mark.parametrize("node", ["wifi_graph_node", "uwb_node"])
def test_a_live_node_refuses_such_an_anchor_at_start_up(node):
    proc = subprocess.run(
        [str(BIN / node), "--ros-args", "-p", 'anchors:=["A=1e300,0,1"]'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert f"error: anchors: 'A=1e300,0,1' {BAD_ANCHORS['A=1e300,0,1']}" in out
    assert "Traceback" not in out
