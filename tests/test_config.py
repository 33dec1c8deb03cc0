"""Parameters: one declaration serves the nodes, the params files and the offline tools."""

import re
from pathlib import Path

import pytest
import yaml

from csi_node.config import CsiConfig
from processing_node.config import ProcessingConfig
from uwb_node.config import UwbConfig
from wais_ros.core.config import (
    config_from_mapping,
    load_config,
    parameter_specs,
    paths_beside_files,
    read_params_file,
)
from wais_ros.core.errors import ConfigError
from wifi_graph_node.config import GraphConfig

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PARAMS = ROOT / "config" / "wais.yaml"
NODES = {
    "csi_node": CsiConfig,
    "processing_node": ProcessingConfig,
    "wifi_graph_node": GraphConfig,
    "uwb_node": UwbConfig,
}


@pytest.mark.parametrize("node", sorted(NODES))
def test_default_params_file_lists_every_parameter_at_its_default(node):
    cls = NODES[node]
    values = read_params_file(DEFAULT_PARAMS, node)
    assert set(values) == {s.name for s in parameter_specs(cls)}
    assert load_config(cls, DEFAULT_PARAMS, node) == cls()


def _yaml_comments(node: str) -> dict[str, str]:
    """``{parameter: the comment line right above it}`` in the node's section of wais.yaml."""
    comments, section, previous = {}, None, ""
    for line in DEFAULT_PARAMS.read_text().splitlines():
        if line and not line.startswith((" ", "#")):
            section = line.rstrip(":")
        elif section == node and line.startswith("    ") and not line.strip().startswith("#"):
            comments[line.split(":", 1)[0].strip()] = previous
        previous = line.strip().removeprefix("# ") if line.strip().startswith("#") else ""
    return comments


@pytest.mark.ros
@pytest.mark.parametrize("node", sorted(NODES))
def test_every_parameter_has_a_description(node):
    """A user sees each parameter's description in wais.yaml and from `ros2 param describe`."""
    import rclpy

    from wais_ros.core.ros.parameters import declare_config

    specs = parameter_specs(NODES[node])
    comments = _yaml_comments(node)
    assert set(comments) == {s.name for s in specs}
    for spec in specs:
        assert len(spec.description.split()) >= 3, spec.name
        assert comments[spec.name] == spec.description, spec.name
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        ros_node = rclpy.create_node(f"{node}_described", context=context)
        declare_config(ros_node, NODES[node])
        described = ros_node.describe_parameters([s.name for s in specs])
        assert [d.description for d in described] == [s.description for s in specs]
        ros_node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_wildcard_section_and_node_section_merge(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "/**": {"ros__parameters": {"rssi_threshold": -70}},
                "processing_node": {"ros__parameters": {"algo": "fft"}},
            }
        )
    )
    config = load_config(ProcessingConfig, path, "processing_node")
    assert config.rssi_threshold == -70.0 and isinstance(config.rssi_threshold, float)
    assert config.algo == "fft"


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"algo": 3}, "parameter 'algo' must be str"),
        ({"rx_position": "0,0"}, "parameter 'rx_position' must be a list"),
        ({"rx_position": [0, "a"]}, "parameter 'rx_position' must be a list of numbers"),
        ({"no_such": 1}, "unknown parameter(s) for ProcessingConfig: no_such"),
        # the distance section names are checked with: a swap of neighbours is one edit
        ({"alog": "fft"}, "unknown parameter(s) for ProcessingConfig: alog (did you mean algo?)"),
        ({"rssi_thershold": -70}, "rssi_thershold (did you mean rssi_threshold?)"),
    ],
)
def test_bad_values_name_the_parameter(values, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        config_from_mapping(ProcessingConfig, values)


def test_bad_params_files_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="params file not found"):
        read_params_file(tmp_path / "missing.yaml", "csi_node")
    broken = tmp_path / "broken.yaml"
    broken.write_text("csi_node: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML") as error:
        read_params_file(broken, "csi_node")
    assert "\n" not in str(error.value) and "(line 1, column 20)" in str(error.value)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("csi_node: {ros__parameters: 3}")
    with pytest.raises(ConfigError, match="must hold a ros__parameters mapping"):
        read_params_file(wrong, "csi_node")


def _params_with_section(tmp_path: Path, section: str) -> Path:
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({section: {"ros__parameters": {"fixed_lag": 60.0}}}))
    return path


@pytest.mark.parametrize(
    ("section", "meant"),
    [
        ("wifi_graph_nod", "wifi_graph_node"),
        ("wifi_grpah_node", "wifi_graph_node"),
        ("Wifi-Graph-Node", "wifi_graph_node"),
        ("wifi_graph", "wifi_graph_node"),
        ("procesing_node", "processing_node"),
        ("csi_nodes", "csi_node"),
        ("ubw_node", "uwb_node"),
        ("/robot1/wifi_graph_nod", "/robot1/wifi_graph_node"),
    ],
)
def test_a_section_that_misspells_a_node_is_an_error(tmp_path, section, meant):
    path = _params_with_section(tmp_path, section)
    with pytest.raises(ConfigError, match=rf"section '{section}' .*\(did you mean {meant}\?\)"):
        read_params_file(path, "wifi_graph_node")


@pytest.mark.parametrize(
    "section",
    [
        "/**",
        "/*/wifi_graph_node",
        "/robot1/wifi_graph_node",
        "imu_node",
        "usb_node",
        "rsi_node",
        "graph_node",
        "wifi_node",
        "robot_state_publisher",
    ],
)
def test_sections_for_the_suite_wildcards_and_other_nodes_are_accepted(tmp_path, section):
    path = _params_with_section(tmp_path, section)
    expected = {"fixed_lag": 60.0} if section == "/**" else {}
    assert read_params_file(path, "wifi_graph_node") == expected


def _refused_at_start(node: str, params: Path) -> str:
    """What a live node says on stderr when it refuses its params file (from ``/``, so that
    nothing is found relative to the working folder); it must exit 2 without a traceback."""
    import subprocess
    import sys

    proc = subprocess.run(
        [str(Path(sys.executable).parent / node), "--ros-args", "--params-file", str(params)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd="/",
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    return proc.stderr


@pytest.mark.ros
def test_wais_run_and_a_live_node_refuse_a_misspelled_section_alike(tmp_path, capsys):
    from wais_ros.tools.cli.main import main

    path = _params_with_section(tmp_path, "wifi_graph_nod")
    bag = tmp_path / "bag"  # never read: the params are checked first
    assert main(["run", str(bag), "--params", str(path), "--out", str(tmp_path / "o")]) == 2
    said = capsys.readouterr().err.strip()
    assert "did you mean wifi_graph_node?" in said and len(said.splitlines()) == 1
    stderr = _refused_at_start("wifi_graph_node", path)
    assert "section 'wifi_graph_nod' is for no node of the suite" in stderr
    assert "did you mean wifi_graph_node?" in stderr


def _processing_params(path: Path, compensation_dir: str) -> Path:
    doc = {"processing_node": {"ros__parameters": {"compensation_dir": compensation_dir}}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc))
    return path


def test_a_relative_compensation_dir_is_taken_from_the_params_files_folder(tmp_path):
    """A dataset config travels with its compensation files (a clone, or share/wais_ros): the
    folder it names is found wherever the tool runs; absolute and empty stay as they are."""
    path = _processing_params(tmp_path / "configs" / "ap.yaml", "comp")
    assert load_config(ProcessingConfig, path, "processing_node").compensation_dir == str(
        tmp_path / "configs" / "comp"
    )
    for given in ("/abs/comp", ""):
        path = _processing_params(tmp_path / "other.yaml", given)
        assert load_config(ProcessingConfig, path, "processing_node").compensation_dir == given
    # parameters without the flag are left as the file gives them
    csi = tmp_path / "csi.yaml"
    csi.write_text(yaml.safe_dump({"csi_node": {"ros__parameters": {"path": "cap.pcap"}}}))
    assert load_config(CsiConfig, csi, "csi_node").path == "cap.pcap"


def test_a_live_node_finds_the_files_of_the_params_file_that_sets_them(tmp_path):
    """As rclpy merges them: the last file that sets the value wins; a value none of the files
    gives (a ``-p``) stays relative to the working folder."""
    first = _processing_params(tmp_path / "a" / "p.yaml", "comp")
    second = _processing_params(tmp_path / "b" / "p.yaml", "comp")
    files = [first, second]
    given = {"compensation_dir": "comp"}
    both = paths_beside_files(ProcessingConfig, files, "processing_node", given)
    assert both == {"compensation_dir": str(tmp_path / "b" / "comp")}
    given = {"compensation_dir": "from_p"}
    assert paths_beside_files(ProcessingConfig, files, "processing_node", given) == {}


@pytest.mark.ros
def test_a_live_node_reads_a_relative_compensation_dir_beside_its_params_file(tmp_path):
    path = _processing_params(tmp_path / "configs" / "ap.yaml", "missing_comp")
    missing = tmp_path / "configs" / "missing_comp"
    stderr = _refused_at_start("processing_node", path)
    assert f"compensation_dir '{missing}' is not a folder" in stderr
