"""Parameters: one declaration serves the nodes, the params files and the offline tools."""

from pathlib import Path

import pytest
import yaml

from csi_node.config import CsiConfig
from processing_node.config import ProcessingConfig
from uwb_node.config import UwbConfig
from wais_ros.core.config import config_from_mapping, load_config, parameter_specs, read_params_file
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
    ],
)
def test_bad_values_name_the_parameter(values, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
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


@pytest.mark.ros
def test_wais_run_and_a_live_node_refuse_a_misspelled_section_alike(tmp_path, capsys):
    import subprocess
    import sys

    from wais_ros.tools.cli.main import main

    path = _params_with_section(tmp_path, "wifi_graph_nod")
    bag = tmp_path / "bag"  # never read: the params are checked first
    assert main(["run", str(bag), "--params", str(path), "--out", str(tmp_path / "o")]) == 2
    said = capsys.readouterr().err.strip()
    assert "did you mean wifi_graph_node?" in said and len(said.splitlines()) == 1
    node = Path(sys.executable).parent / "wifi_graph_node"
    proc = subprocess.run(
        [str(node), "--ros-args", "--params-file", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "section 'wifi_graph_nod' is for no node of the suite" in proc.stderr
    assert "did you mean wifi_graph_node?" in proc.stderr
