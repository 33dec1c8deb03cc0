"""``colcon build`` of this repository works, and its install runs the nodes, ``wais`` and
``wais launch`` (the README's "In a full ROS 2 install (colcon)").

The build tests make a fresh venv from the pinned wheels (colcon-requirements.txt,
rf_msgs/build-requirements.txt and setup.py's dependencies, not wais-ros itself), build the
README's three base paths on one core and run everything from ``source install/setup.bash``:
about 2 minutes on a 2-core machine with pip's cache warm (by ``make setup``), most of it
compiling rf_msgs.
"""

import ast
import contextlib
import functools
import os
import re
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

import pytest
from packaging.requirements import Requirement

from wais_ros.tools.launcher import executables_dir

ROOT = Path(__file__).resolve().parents[1]
EXEC_DEPENDS = {e.text for e in ET.parse(ROOT / "package.xml").getroot().iter("exec_depend")}
NODES = ("csi_node", "processing_node", "wifi_graph_node")
PARAMS = str(ROOT / "config" / "wais.yaml")
# csi_node binds UDP 5500 by default; give each test run its own port.
#: csi_node's UDP port, targeted at it (the other nodes refuse a parameter they do not declare)
PORT_ARGS = ["-p", f"csi_node:port:={20000 + os.getpid() % 20000}"]
# The rosdep key under which package.xml names each runtime dependency of setup.py.
ROSDEP_KEYS = {
    "ros-jazzy-rclpy": "rclpy",
    "ros-jazzy-common-interfaces": None,  # its message packages: see the imports test
    "gtsam": "gtsam",
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "rosbags": "python3-rosbags-pip",
    "mcap": "mcap-ros2-support",  # no key of its own; mcap-ros2-support's pip install pulls it in
    "mcap-ros2-support": "mcap-ros2-support",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "PyYAML": "python3-yaml",
    "pyserial": "python3-serial",
}
# What the build must not inherit from the suite's own environment (.venv, a sourced ROS).
FOREIGN_ENV = (
    "VIRTUAL_ENV",
    "PYTHONPATH",
    "PYTHONHOME",
    "LD_LIBRARY_PATH",
    "AMENT_PREFIX_PATH",
    "CMAKE_PREFIX_PATH",
    "COLCON_PREFIX_PATH",
    "_ROS_WHEELS_BOOTSTRAP_COMPLETE",
)
# setup.py's configuration as colcon reads it back: the repr of its metadata, parsed with
# ast.literal_eval (here: the fields that would fail), then the PKG-INFO that pip's metadata is.
SETUP_CONFIG = """
import ast, io
from distutils.core import run_setup

def readable(value):
    try:
        return ast.literal_eval(repr(value)) == value
    except (SyntaxError, ValueError):
        return False

d = run_setup("setup.py", stop_after="config")
skip = ("license_files", "provides_extras")  # colcon skips them too
unreadable = [k for k, v in vars(d.metadata).items() if k not in skip and not readable(v)]
requires = d.metadata.install_requires
scripts = d.entry_points["console_scripts"]
data = d.data_files
print(repr(dict(unreadable=unreadable, requires=requires, scripts=scripts, packages=d.packages,
                data_files=data)))
pkg_info = io.StringIO()
d.metadata.write_pkg_file(pkg_info)
print(pkg_info.getvalue())
"""


@functools.cache
def setup_config() -> tuple[dict, str]:
    out = subprocess.run(
        [sys.executable, "-c", SETUP_CONFIG], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    config, pkg_info = out.split("\n", 1)
    return ast.literal_eval(config), pkg_info


def scripts() -> list[str]:
    return [entry.split("=")[0].strip() for entry in setup_config()[0]["scripts"]]


def test_setup_gives_colcon_literals_and_pip_the_metadata():
    config, pkg_info = setup_config()
    assert config["unreadable"] == []
    assert {"wais", *NODES} <= set(scripts())
    assert "\nRequires-Python: >=3.11\n" in pkg_info
    assert "\nLicense: MIT\n" in pkg_info
    assert "\nRequires-Dist: gtsam==4.3.0\n" in pkg_info


def test_setup_installs_every_file_of_config():
    """Params, RViz, scenario and dataset configs with their compensation files, in the same
    folders under share/wais_ros (a dataset config names its files relative to itself)."""
    installed = {
        f"{folder}/{Path(file).name}"
        for folder, files in setup_config()[0]["data_files"]
        for file in files
    }
    shipped = (ROOT / "config").rglob("*")
    wanted = {f"share/wais_ros/{p.relative_to(ROOT)}" for p in shipped if p.is_file()}
    assert wanted - installed == set()


def test_package_xml_names_every_runtime_dependency():
    for dependency in setup_config()[0]["requires"]:
        name = Requirement(dependency).name
        assert name in ROSDEP_KEYS, f"{name}: add its rosdep key to package.xml and ROSDEP_KEYS"
        key = ROSDEP_KEYS[name]
        assert key is None or key in EXEC_DEPENDS, f"package.xml lacks <exec_depend>{key}"


def _imported_top_level(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_package_xml_names_every_ros_package_the_code_imports():
    # The ROS packages of this environment (PyPI's ROS 2 registers them all in its ament index),
    # and the launch file's, which PyPI lacks.
    index = Path(sys.prefix) / "share" / "ament_index" / "resource_index" / "packages"
    ros_packages = {p.name for p in index.iterdir()} | {"launch", "launch_ros"}
    packages = setup_config()[0]["packages"]
    sources = [p for name in packages for p in (ROOT / name.replace(".", "/")).glob("*.py")]
    sources += ROOT.glob("launch/*.py")
    imported = set().union(*(_imported_top_level(p) for p in sources))
    missing = (imported & ros_packages) - EXEC_DEPENDS - {"wais_ros"}
    assert not missing, f"package.xml lacks <exec_depend> for {sorted(missing)}"


def test_wais_launch_finds_the_nodes_in_the_ament_prefix_that_holds_them(tmp_path, monkeypatch):
    beside_python = Path(sys.executable).parent
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert executables_dir() == beside_python  # pip, no ROS sourced
    marker = tmp_path / "share" / "ament_index" / "resource_index" / "packages" / "wais_ros"
    marker.parent.mkdir(parents=True)
    marker.touch()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert executables_dir() == beside_python  # a pip install's marker: no lib/wais_ros
    (tmp_path / "lib" / "wais_ros").mkdir(parents=True)
    assert executables_dir() == tmp_path / "lib" / "wais_ros"  # colcon


def _run(argv: list, env: dict, cwd: Path, timeout: float) -> None:
    result = subprocess.run(
        [str(a) for a in argv],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=timeout,
    )
    assert result.returncode == 0, f"{' '.join(map(str, argv))}:\n{result.stdout[-6000:]}"


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> tuple[Path, dict]:
    """A colcon workspace built from this repository, and the environment to source it in."""
    ws = tmp_path_factory.mktemp("colcon")
    env = {k: v for k, v in os.environ.items() if k not in FOREIGN_ENV}
    suite_bin = Path(sys.prefix) / "bin"
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep) if Path(p) != suite_bin)
    env["MAKEFLAGS"] = "-j1"  # leave a core to the rest of the machine
    _run([sys.executable, "-m", "venv", ws / "venv"], env, ws, 120)
    pip = [ws / "venv" / "bin" / "python", "-m", "pip", "install", "-q"]
    _run([*pip, "--upgrade", "pip>=24"], env, ws, 300)
    requirements = ["-r", ROOT / "colcon-requirements.txt"]
    requirements += ["-r", ROOT / "rf_msgs" / "build-requirements.txt"]
    dependencies = setup_config()[0]["requires"]
    _run([*pip, *requirements, *dependencies], env, ws, 600)
    base_paths = [ROOT, ROOT / "rf_msgs", ROOT / "third_party" / "tf2_msgs"]
    colcon = ["colcon", "build", "--parallel-workers", "1", "--base-paths", *base_paths]
    _run(["bash", "-c", 'source venv/bin/activate && exec "$@"', "-", *colcon], env, ws, 900)
    return ws, env


def _sourced(ws: Path, *argv: str) -> list[str]:
    """``argv`` run in a shell that sourced the venv and the workspace, as the README says."""
    script = 'source venv/bin/activate && source install/setup.bash && exec "$@"'
    return ["bash", "-c", script, "-", *map(str, argv)]


class _Started:
    """A process whose output a thread collects, so that a test can wait for a line of it."""

    def __init__(self, argv: list[str], ws: Path, env: dict) -> None:
        self.proc = subprocess.Popen(
            argv, cwd=ws, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, *texts: str, timeout: float = 60.0) -> None:
        """Until each text is in the output (each node logs its topics once it is up)."""
        deadline = time.monotonic() + timeout
        while not all(any(t in line for line in self.lines) for t in texts):
            assert self.proc.poll() is None, f"exited {self.proc.returncode}:\n{self.output()}"
            assert time.monotonic() < deadline, f"no {texts} in:\n{self.output()}"
            time.sleep(0.1)

    def output(self) -> str:
        return "".join(self.lines)

    def stop(self) -> None:
        """SIGINT, then a clean exit."""
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(timeout=60)
        self._reader.join()
        assert self.proc.returncode == 0, self.output()
        assert "Traceback" not in self.output(), self.output()


def _up(name: str) -> str:
    return f"[{name}]: {name}: "  # the first line a node logs once it is up


def _stop_all(started: Iterable[_Started]) -> None:
    """Stop every process, each checked, none left running by another's failure."""
    failures = []
    for process in started:
        try:
            process.stop()
        except AssertionError as exc:
            failures.append(exc)
    if failures:
        raise failures[0]


@pytest.mark.ros
def test_each_node_runs_from_lib_wais_ros_and_stops_on_sigint(workspace):
    ws, env = workspace
    lib = ws / "install" / "wais_ros" / "lib" / "wais_ros"
    assert {p.name for p in lib.iterdir()} == set(scripts())
    argv = ["--ros-args", "--params-file", PARAMS, *PORT_ARGS]
    nodes = {name: _Started(_sourced(ws, lib / name, *argv), ws, env) for name in NODES}
    try:
        for name, node in nodes.items():
            node.wait_for(_up(name))
    finally:  # a node that failed must not leave the others holding the port
        _stop_all(nodes.values())


@pytest.mark.ros
def test_wais_is_on_path(workspace):
    ws, env = workspace
    result = subprocess.run(
        _sourced(ws, "bash", "-c", "command -v wais && wais --help"),
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    where, usage = result.stdout.split("\n", 1)
    assert where == str(ws / "install" / "wais_ros" / "lib" / "wais_ros" / "wais")
    assert re.search(r"\blaunch\b", usage)


@pytest.mark.ros
def test_an_installed_dataset_config_finds_its_compensation_files(workspace):
    """The muTrack config as installed in share/wais_ros, read in the workspace (no clone
    beside it): its compensation_dir is the installed folder beside the file, and loads."""
    ws, env = workspace
    share = ws / "install" / "wais_ros" / "share" / "wais_ros" / "config" / "datasets" / "mutrack"
    code = (
        "from processing_node.compensation import load_compensation_dir\n"
        "from processing_node.config import ProcessingConfig\n"
        "from wais_ros.core.config import load_config\n"
        f"c = load_config(ProcessingConfig, {str(share / 'AP2.yaml')!r}, 'processing_node')\n"
        "print(c.compensation_dir, sorted(load_compensation_dir(c.compensation_dir, 3)))"
    )
    result = subprocess.run(
        _sourced(ws, "python", "-c", code),
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    folder, loaded = result.stdout.strip().split(" ", 1)
    assert folder == str(share / "compensation")
    assert loaded == "[('mutrack-AP2', 6), ('mutrack-AP3', 6), ('mutrack-AP5', 6)]"


def _node_scripts(pid: int) -> list[str]:
    """The script each child of ``pid`` runs (``python SCRIPT --ros-args ...``), sorted."""
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    scripts = []
    for kid in out.stdout.split():
        with contextlib.suppress(FileNotFoundError):  # it has just exited
            argv = Path(f"/proc/{kid}/cmdline").read_text().split("\0")
            scripts.append(argv[1] if len(argv) > 1 else argv[0])
    return sorted(scripts)


@pytest.mark.ros
def test_wais_launch_starts_the_nodes_from_lib_wais_ros(workspace):
    ws, env = workspace
    launch = _Started(_sourced(ws, "wais", "launch", "--params", PARAMS, "--", *PORT_ARGS), ws, env)
    lib = ws / "install" / "wais_ros" / "lib" / "wais_ros"
    expected = sorted(str(lib / name) for name in NODES)
    deadline = time.monotonic() + 30.0
    try:
        while (started := _node_scripts(launch.proc.pid)) != expected:
            assert time.monotonic() < deadline, f"started {started}:\n{launch.output()}"
            time.sleep(0.2)
        launch.wait_for(*map(_up, NODES))
    finally:
        _stop_all([launch])


@pytest.mark.ros
def test_a_symlink_install_runs_the_source_tree(workspace):
    # Last in this file: it turns the install into a symlink one, which the tests above pass on
    # too. colcon then runs setup.py in its build folder, without pyproject.toml beside it.
    ws, env = workspace
    colcon = ["colcon", "build", "--symlink-install", "--packages-select", "wais_ros"]
    base_paths = ["--base-paths", ROOT, ROOT / "rf_msgs", ROOT / "third_party" / "tf2_msgs"]
    _run(_sourced(ws, *colcon, *base_paths), env, ws, 300)
    code = "import wais_ros.tools.launcher as m; print(m.__file__, m.executables_dir())"
    result = subprocess.run(
        _sourced(ws, "python", "-c", code), cwd=ws, env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    module, executables = result.stdout.split()
    assert Path(module).resolve() == ROOT / "wais_ros" / "tools" / "launcher.py"
    assert executables == str(ws / "install" / "wais_ros" / "lib" / "wais_ros")
