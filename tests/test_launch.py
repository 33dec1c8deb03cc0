"""``wais launch`` starts the nodes, forwards signals, and says which node died."""

import os
import signal
import subprocess
import sys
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
