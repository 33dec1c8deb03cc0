"""The house rules that keep the rooms apart (DESIGN.md)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALGORITHM_PACKAGES = ["csi_node", "processing_node", "wifi_graph_node", "wais_ros"]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def _is_ros_adapter(path: Path) -> bool:
    """Node modules and the wais_ros.ros package are the only places rclpy may be used."""
    rel = path.relative_to(ROOT)
    return (
        rel.name == "node.py"
        or rel.parts[:2] == ("wais_ros", "ros")
        or rel.parts[:2]
        == (
            "wais_ros",
            "live",
        )
    )


def test_algorithms_do_not_import_rclpy():
    offenders = [
        str(p.relative_to(ROOT))
        for package in ALGORITHM_PACKAGES
        for p in (ROOT / package).rglob("*.py")
        if not _is_ros_adapter(p) and _imports(p) & {"rclpy", "rf_msgs", "tf2_msgs"}
    ]
    assert offenders == []


def test_nodes_do_not_import_each_other():
    nodes = {"csi_node", "processing_node", "wifi_graph_node"}
    for node in nodes:
        for path in (ROOT / node).rglob("*.py"):
            assert not (_imports(path) & (nodes - {node})), path
