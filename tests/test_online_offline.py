"""One implementation, two transports: the nodes over DDS give what ``wais run`` writes.

A ``small`` recording is replayed at real time (``/clock``, ``use_sim_time``, RELIABLE +
KEEP_ALL) into processing_node and wifi_graph_node started by ``wais launch``, while
``wais record`` records ``/wais/odometry``; that recording must equal ``wais run``'s output on
the same recording: the same count, the same stamps, poses within 1 mm.
"""

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wais_ros.core.bags.io import read_messages
from wais_ros.core.messages import odometry_from_msg

WAIS = str(Path(sys.executable).parent / "wais")


def _poses(bag: Path) -> dict[int, np.ndarray]:
    out = {}
    for m in read_messages(bag, ["/wais/odometry"]):
        o = odometry_from_msg(m.msg)
        out[o.stamp_ns] = np.concatenate([o.position, o.orientation])
    return out


def _wait_for_line(proc: subprocess.Popen, text: str, timeout_s: float = 60.0) -> None:
    """Block until ``proc`` prints a line containing ``text`` (the recorder is subscribed)."""
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
        seen.append(line)
        if text in line:
            return
    raise AssertionError(f"never saw {text!r}: {''.join(seen)}")


@pytest.mark.ros
def test_nodes_over_dds_equal_wais_run(tmp_path):
    bag, offline, online = tmp_path / "small", tmp_path / "offline", tmp_path / "online"
    subprocess.run([WAIS, "sim", "--scenario", "small", "--seed", "2", "--out", bag], check=True)
    params = bag / "params.yaml"
    subprocess.run([WAIS, "run", bag, "--params", params, "--out", offline, "--quiet"], check=True)

    launch = subprocess.Popen(
        [
            WAIS,
            "launch",
            "--params",
            params,
            "--nodes",
            "processing_node",
            "wifi_graph_node",
            "--",
            "-p",
            "use_sim_time:=true",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    recorder = subprocess.Popen(
        [WAIS, "record", online, "--topics", "/wais/odometry", "--use-sim-time", "--idle", "15"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        _wait_for_line(recorder, "subscribed to /wais/odometry")  # the first poses are recorded
        replay = subprocess.run(
            [WAIS, "replay", bag, "--topics", "/csi", "/odom", "--wait-for", "/csi", "/odom"],
            capture_output=True,
            text=True,
            timeout=240,
        )
        assert replay.returncode == 0, replay.stderr
        # The recorder stops itself once the graph has been quiet for 15 s: however far
        # behind a loaded machine makes the nodes, their last outputs are recorded.
        recorder_out, _ = recorder.communicate(timeout=300)
    finally:
        if recorder.poll() is None:
            recorder.send_signal(signal.SIGINT)
            recorder_out, _ = recorder.communicate(timeout=60)
        launch.send_signal(signal.SIGINT)
        launch_out, _ = launch.communicate(timeout=60)
    assert recorder.returncode == 0, recorder_out
    assert launch.returncode == 0, launch_out

    want, got = _poses(offline), _poses(online)
    assert len(want) > 500
    assert sorted(got) == sorted(want), f"{len(got)} online vs {len(want)} offline poses"
    worst = max(np.max(np.abs(got[t][:3] - want[t][:3])) for t in want)
    assert worst <= 1e-3, f"online and offline positions differ by up to {worst:.4f} m"
    worst_q = max(np.max(np.abs(got[t][3:] - want[t][3:])) for t in want)
    assert worst_q <= 1e-4
