"""`wais run` with the graph's walls on the simulated room (the UWB paper's Fig. 7/8): the
walls come from the CIRs' reflections, through uwb_node's chain, into the graph; the run
writes them on /uwb/walls beside uwb_node's, and `wais eval` scores each."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from wais_ros.core.bags.io import read_messages
from wais_ros.core.config import read_params_file
from wais_ros.tools.evaluation.report import evaluate, read_reference, read_run
from wais_ros.tools.evaluation.uwb import graph_wall_map, walls_from_msg
from wais_ros.tools.pipeline import run_pipeline

BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def room(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("walls_room") / "uwb-room"
    sim = [str(BIN / "wais"), "sim", "--scenario", "uwb-room", "--seed", "2", "--duration", "60"]
    subprocess.run([*sim, "--out", str(out)], check=True, capture_output=True)
    return out


def _params(room: Path, tmp_path: Path, walls: bool) -> Path:
    """The simulation's params, with the graph given uwb_node's anchors and tag."""
    params = yaml.safe_load((room / "params.yaml").read_text())
    uwb = read_params_file(room / "params.yaml", "uwb_node")
    graph = params["wifi_graph_node"]["ros__parameters"]
    graph.update(anchors=list(uwb["anchors"]), tag_pose=list(uwb["tag_pose"]))
    graph["use_uwb_walls"] = walls
    path = tmp_path / f"params_{walls}.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


def test_wais_run_maps_the_rooms_walls_in_the_graph(room, tmp_path):
    reference = read_reference(room)
    figures = {}
    for walls in (True, False):
        out = tmp_path / f"run_{walls}"
        run_pipeline(room, _params(room, tmp_path, walls), out, progress=False, batch=False)
        figures[walls] = evaluate(read_run(out), reference)
        maps = [walls_from_msg(m.msg) for m in read_messages(out, ["/uwb/walls"])]
        assert any(graph_wall_map(m) for m in maps) == walls
        assert any(m and not graph_wall_map(m) for m in maps)  # uwb_node's, as before
    on, off = figures[True], figures[False]
    assert on["graph_walls_found"] == 3 and on["graph_walls_mapped"] == 3
    assert on["graph_wall_error_median_m"] < 0.05  # the target: 0.3 m
    assert "graph_wall_error_median_m" not in off
    # uwb_node's walls do not depend on the graph's
    assert on["wall_error_median_m"] == off["wall_error_median_m"]
    assert on["ate_median_m"] < 0.1 and abs(on["ate_median_m"] - off["ate_median_m"]) < 0.02
