"""``wais launch`` starts the nodes, forwards signals, and says which node died."""

import importlib.util
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WAIS = [str(Path(sys.executable).parent / "wais")]
PARAMS = str(ROOT / "config" / "wais.yaml")
# csi_node binds UDP 5500 by default; give each test run its own port.
PORT_ARGS = ["--", "-p", f"port:={20000 + os.getpid() % 20000}"]


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _wait_children(pid: int, n: int, timeout: float = 30.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kids = _children(pid)
        if len(kids) >= n:
            return kids
        time.sleep(0.1)
    raise AssertionError(f"launch started {len(_children(pid))} of {n} processes")


@pytest.mark.ros
@pytest.mark.parametrize("composed", [False, True])
def test_launch_stops_cleanly_on_sigint(composed):
    args = [*WAIS, "launch", "--params", PARAMS, *(["--composed"] if composed else [])]
    proc = subprocess.Popen(
        [*args, *PORT_ARGS], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    _wait_children(proc.pid, 1 if composed else 3)
    time.sleep(3.0)  # let the nodes come up fully
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "Traceback" not in out


@pytest.mark.ros
def test_a_dying_node_stops_the_others_and_is_named():
    proc = subprocess.Popen(
        [*WAIS, "launch", "--params", PARAMS, *PORT_ARGS],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    kids = _wait_children(proc.pid, 3)
    time.sleep(2.0)
    victim = next(k for k in kids if "processing_node" in Path(f"/proc/{k}/cmdline").read_text())
    os.kill(victim, signal.SIGKILL)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "processing_node exited with status -9; stopping the others" in out
    for kid in kids:
        assert (
            not Path(f"/proc/{kid}").exists() or "zombie" in Path(f"/proc/{kid}/status").read_text()
        )


def test_a_corrupt_params_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("processing_node: {ros__parameters: [")
    result = subprocess.run(
        [*WAIS, "launch", "--params", str(bad)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2
    assert "not valid YAML" in result.stderr


# --- uwb_node with the others (--uwb) --------------------------------------------------------

UWB_LOG = ROOT.parent / "shared" / "data" / "uwb" / "kolakowski-2018" / "1.log.gz"
CSI_PORT = [f"csi_node:{PORT_ARGS[-1]}"]  # csi_node's port: uwb_node has a 'port' of its own
UWB_ARGS = ["-p", "uwb_node:source:=log", "-p", f"uwb_node:path:={UWB_LOG}"]
UWB_ARGS += ["-p", "uwb_node:loop:=true"]


def _program(pid: int) -> str:
    """A node process's command line before its --ros-args (which name other nodes too)."""
    line = Path(f"/proc/{pid}/cmdline").read_text(errors="replace").replace("\0", " ")
    return line.split(" --ros-args")[0]


class _Launch:
    """``wais launch --uwb`` with its output (the nodes' too) collected as it comes."""

    def __init__(self, *extra: str) -> None:
        args = [*WAIS, "launch", "--params", PARAMS, "--uwb", *extra, "--", "-p", *CSI_PORT]
        self.proc = subprocess.Popen(
            [*args, *UWB_ARGS], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, text: str, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            assert time.monotonic() < deadline, f"no {text!r} in:\n{self.output()}"
            time.sleep(0.1)

    def output(self) -> str:
        return "".join(self.lines)

    def finish(self, timeout: float = 60.0) -> str:
        self.proc.wait(timeout=timeout)
        self._reader.join(timeout=10)
        return self.output()


@pytest.mark.ros
@pytest.mark.skipif(not UWB_LOG.exists(), reason="Kolakowski logs not present")
@pytest.mark.parametrize("composed", [False, True])
def test_launch_with_uwb_starts_uwb_node_too_and_stops_cleanly(composed):
    launch = _Launch(*(["--composed"] if composed else []))
    proc = launch.proc
    try:
        kids = _wait_children(proc.pid, 1 if composed else 4)
        for said in ("uwb_node: log", "csi_node: udp", "wifi_graph_node: "):  # up
            launch.wait_for(said)
        commands = [_program(k) for k in kids]
        assert all(_running(k) for k in kids), commands
        assert composed or any(c.endswith("uwb_node") for c in commands), commands
        proc.send_signal(signal.SIGINT)
        out = launch.finish()
    finally:
        if proc.poll() is None:
            proc.kill()
            launch.finish()
    assert proc.returncode == 0, out
    assert "Traceback" not in out


@pytest.mark.ros
@pytest.mark.skipif(not UWB_LOG.exists(), reason="Kolakowski logs not present")
def test_a_killed_launch_takes_uwb_node_with_it():
    launch = _Launch()
    kids = _wait_children(launch.proc.pid, 4)
    try:
        assert len([k for k in kids if _program(k).endswith("uwb_node")]) == 1
        launch.wait_for("uwb_node: log")
        launch.proc.kill()
        launch.finish()
        deadline = time.monotonic() + 20
        while any(_running(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_running(k) for k in kids), "nodes outlived their launcher"
    finally:
        for k in kids:
            if _running(k):
                os.kill(k, signal.SIGKILL)


def _running(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False


@pytest.mark.ros
def test_uwb_node_failing_at_start_stops_the_launch_and_is_named():
    """No DWM1001 on the default /dev/ttyACM0 here: uwb_node exits 2, the others are stopped."""
    port = ["-p", "uwb_node:port:=/dev/nonexistent-dwm1001"]
    proc = subprocess.run(
        [*WAIS, "launch", "--params", PARAMS, "--uwb", "--", "-p", *CSI_PORT, *port],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert "uwb_node exited with status 2; stopping the others" in out
    assert "port: cannot open /dev/nonexistent-dwm1001" in out


def test_a_parameter_of_both_radios_front_ends_must_name_its_node():
    result = subprocess.run(
        [*WAIS, "launch", "--params", PARAMS, "--uwb", "--", "-p", "port:=5501"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "-p csi_node:port:=5501 or -p uwb_node:port:=5501" in result.stderr


def test_the_launch_file_starts_uwb_node_on_its_argument():
    launch = pytest.importorskip("launch")
    pytest.importorskip("launch_ros")
    spec = importlib.util.spec_from_file_location("wais_launch", ROOT / "launch" / "wais.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for uwb, expected in (("false", 3), ("true", 4)):
        context = launch.LaunchContext()
        context.launch_configurations.update({"uwb": uwb, "params_file": PARAMS})
        nodes = [
            entity
            for entity in module.generate_launch_description().entities
            if type(entity).__name__ == "Node"
            and (entity.condition is None or entity.condition.evaluate(context))
        ]
        assert len(nodes) == expected
