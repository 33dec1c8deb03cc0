"""What probing the surfaces of session 4 (walls, range_only, launch --uwb, recover, ingest and
eval outputs) found, each fixed (issue 15): an output asked for inside a file, a recovery of a
recording that is still being written, and a params file with YAML aliases (which ``wais sim``
wrote for its UWB scenarios, and which no live node could start with)."""

import logging
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from tests.faults import ROOT, SHARED_PCAP, trajectory_bag
from tests.test_faults_damaged import _recording as odometry_and_csi
from wais_ros.core.bags.io import read_messages
from wais_ros.core.bags.recover import recover
from wais_ros.core.config import load_config, read_params_file
from wais_ros.core.errors import ConfigError, WaisError
from wais_ros.core.ros.run import run_node
from wais_ros.tools.cli.main import main
from wais_ros.tools.launcher import launch
from wais_ros.tools.outputs import write_params_output
from wais_ros.tools.sim.scenario import load_scenario
from wifi_graph_node.config import GraphConfig

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    "command",
    [
        ["ingest", str(SHARED_PCAP), "--out", "{file}/sub"],
        ["ingest", str(SHARED_PCAP), "--storage", "sqlite3", "--out", "{file}/sub"],
        ["run", "{bag}", "--out", "{file}/sub"],
        ["eval", "{run}", "--reference", "{bag}", "--json", "{file}/x.json"],
    ],
)
def test_an_output_inside_a_file_is_one_line(tmp_path, capsys, command):
    bag, run, file = tmp_path / "bag", tmp_path / "run", tmp_path / "file"
    if command[0] == "eval":
        trajectory_bag(run, "/wais/odometry")
        trajectory_bag(bag, "/ground_truth")
    else:
        odometry_and_csi(bag, {})
    file.write_text("not a folder\n")
    args = [a.format(bag=bag, run=run, file=file) for a in command]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "Not a directory" in err[-1] and err[-1].startswith(f"wais {command[0]}: error:"), err


def _writer_that_stays(path: Path) -> subprocess.Popen:
    """A process that writes 5,000 odometry messages (whole chunks reach the file) and then
    keeps the recording open, as a recorder does between messages."""
    script = textwrap.dedent(
        f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
        from tests.faults import ODOM, odom
        from wais_ros.core.bags.io import BagWriter
        from wais_ros.core.bags.kit import RosbagsKit
        from wais_ros.core.messages import odometry_msg
        kit = RosbagsKit()
        with BagWriter({str(path)!r}) as writer:
            for i in range(5000):
                stamp, sample = odom(i)
                writer.write("/odom", ODOM, stamp, odometry_msg(kit, sample))
            print("written", flush=True)
            time.sleep(120)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "written"
    return proc


def test_a_recording_still_being_written_is_not_recovered_under_its_writer(tmp_path, caplog):
    bag = tmp_path / "live"
    writer = _writer_that_stays(bag)
    try:
        with pytest.raises(WaisError, match=rf"still being written \(process {writer.pid}\)"):
            recover(bag)
        assert (bag / "INCOMPLETE").exists() and not (bag / "metadata.yaml").exists()
        with caplog.at_level(logging.WARNING):
            assert sum(1 for _ in read_messages(bag)) > 1000  # what it holds so far
        said = [r.getMessage() for r in caplog.records if "still being written" in r.getMessage()]
        assert len(said) == 1 and f"(process {writer.pid})" in said[0]
    finally:
        writer.kill()
        writer.wait(timeout=30)
    time.sleep(0.1)
    recovered, counts = recover(bag)  # its writer gone: a torn recording like any other
    assert recovered == bag and counts["/odom"] > 1000


ALIASED = """\
wifi_graph_node:
  ros__parameters:
    anchors: &anchors ['A1=0.8,0.8,1.5', 'A2=4,1,1.5']
uwb_node:
  ros__parameters:
    anchors: *anchors
"""


def test_params_written_for_a_recording_repeat_values_instead_of_aliasing_them(tmp_path):
    anchors = ["A1=0.8,0.8,1.5", "A2=4,1,1.5"]
    recording = tmp_path / "rec"
    recording.mkdir()
    params = {
        "wifi_graph_node": {"ros__parameters": {"anchors": anchors}},
        "uwb_node": {"ros__parameters": {"anchors": anchors}},  # the same list object
    }
    write_params_output(recording, recording / "params.yaml", "# head\n", params)
    text = (recording / "params.yaml").read_text()
    assert "&" not in text and "*" not in text
    assert yaml.safe_load(text) == params


def test_a_params_file_with_an_alias_is_refused_before_a_node_starts(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(ALIASED)
    with pytest.raises(ConfigError, match=r"uses a YAML alias \(\*anchors, line 6\)"):
        launch(params, ["uwb_node"], False)  # before it starts a node
    # wais run and wais eval read it as it stands (older `wais sim` params files hold aliases)
    assert read_params_file(params, "uwb_node") == {"anchors": ["A1=0.8,0.8,1.5", "A2=4,1,1.5"]}


def _never_made() -> None:
    raise AssertionError("the node was made although its params file cannot be read")


def test_a_node_refuses_an_aliased_params_file_before_rcl_reads_it(tmp_path, capsys):
    params = tmp_path / "params.yaml"
    params.write_text(ALIASED)
    assert run_node(_never_made, ["uwb_node", "--ros-args", "--params-file", str(params)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "uses a YAML alias (*anchors, line 6)" in err, err


@pytest.mark.ros
def test_a_live_node_given_an_aliased_params_file_exits_2_with_one_line(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(ALIASED)
    proc = subprocess.run(
        [str(BIN / "uwb_node"), "--ros-args", "--params-file", str(params)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert "uses a YAML alias" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("text, value", [("1e2", 100.0), ("1.5e2", 150.0), ("-2E-1", -0.2)])
def test_a_number_written_1e2_is_that_number_as_rcl_reads_it(tmp_path, text, value):
    params = tmp_path / "params.yaml"
    params.write_text(f"wifi_graph_node:\n  ros__parameters:\n    huber_k: {text}\n")
    assert load_config(GraphConfig, params, "wifi_graph_node").huber_k == value  # was a str


def test_a_scenario_number_written_5e1_is_that_number(tmp_path):
    small = (ROOT / "config" / "scenarios" / "small.yaml").read_text()
    scenario = tmp_path / "short.yaml"
    scenario.write_text(small.replace("duration_s: 55", "duration_s: 5e1"))
    assert load_scenario(str(scenario)).duration_s == 50.0
