"""The house rules that keep the floors and rooms apart (docs/ARCHITECTURE.md).

Floors, bottom to top: the ground floor ``wais_ros.core`` (what every node shares), the node
packages (each an algorithm package plus one ``node.py``), and the tools (``wais_ros.tools``,
``bench``) above both. Imports point down only; a module name in a string (``importlib``,
``python -m``) counts as an import.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = {"csi_node", "processing_node", "wifi_graph_node", "uwb_node"}
GROUND = "wais_ros.core"
TOOLS = ("wais_ros.tools", "bench")
ROS = {"rclpy", "rf_msgs", "tf2_msgs", "launch", "launch_ros"}


def _modules(path: Path) -> set[str]:
    """Every module ``path`` imports, in statements or as a dotted name in a string."""
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            word = node.value.strip()
            if word.replace(".", "").replace("_", "").isalnum() and "." in word:
                names.add(word)
    return names


def _floor_of(module: str) -> str | None:
    top = module.split(".")[0]
    if top in NODES:
        return "node:" + top
    if module == GROUND or module.startswith(GROUND + "."):
        return "ground"
    if any(module == t or module.startswith(t + ".") for t in TOOLS):
        return "tools"
    return None


def _python_files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py")) if (ROOT / folder).exists() else []


def test_the_ground_floor_imports_no_node_and_no_tool():
    offenders = [
        f"{path.relative_to(ROOT)}: {module}"
        for path in [*_python_files("wais_ros/core"), ROOT / "wais_ros" / "__init__.py"]
        for module in _modules(path)
        if (_floor_of(module) or "ground") != "ground"
    ]
    assert offenders == []


def test_nodes_import_only_the_ground_floor_and_themselves():
    offenders = [
        f"{path.relative_to(ROOT)}: {module}"
        for node in sorted(NODES)
        for path in _python_files(node)
        for module in _modules(path)
        if _floor_of(module) not in (None, "ground", "node:" + node)
    ]
    assert offenders == []


def test_algorithms_do_not_import_rclpy():
    """Only a node's ``node.py`` and ``wais_ros.core.ros`` may touch rclpy or message packages."""
    algorithm_files = [
        path
        for folder in [*sorted(NODES), "wais_ros/core"]
        for path in _python_files(folder)
        if path.name != "node.py"
        and path.relative_to(ROOT).parts[:3] != ("wais_ros", "core", "ros")
    ]
    offenders = [
        str(path.relative_to(ROOT))
        for path in algorithm_files
        if {m.split(".")[0] for m in _modules(path)} & ROS
    ]
    assert offenders == []


def test_the_check_sees_a_string_import(tmp_path):
    """The checker itself: a node named in an importlib string is caught."""
    probe = tmp_path / "probe.py"
    probe.write_text('import importlib\nimportlib.import_module("wifi_graph_node.graph")\n')
    assert _floor_of(next(m for m in _modules(probe) if m.startswith("wifi"))) == (
        "node:wifi_graph_node"
    )


def test_every_python_file_lives_on_a_floor():
    """No loose module beside the floors: a newcomer knows where each file belongs."""
    loose = [
        str(path.relative_to(ROOT))
        for path in (ROOT / "wais_ros").glob("*.py")
        if path.name != "__init__.py"
    ]
    assert loose == []


def test_no_module_over_400_lines():
    """A module is one idea: past 400 lines it has become several (issue 12)."""
    packages = [*sorted(NODES), "wais_ros", "bench"]
    long = [
        f"{path.relative_to(ROOT)}: {n}"
        for folder in packages
        for path in _python_files(folder)
        if (n := len(path.read_text().splitlines())) > 400
    ]
    assert long == []
