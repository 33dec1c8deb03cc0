"""A real rf_msgs/Wifi (4x4x256 CSI) crosses DDS from one process to another unchanged."""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parent / "ros_scripts" / "wifi_pubsub.py"


@pytest.mark.ros
def test_wifi_crosses_processes_exactly():
    receiver = subprocess.Popen(
        [sys.executable, str(SCRIPT), "receive", "30"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    publisher = subprocess.Popen([sys.executable, str(SCRIPT), "publish", "30"])
    try:
        out, err = receiver.communicate(timeout=60)
    finally:
        publisher.terminate()
        publisher.wait(timeout=30)
    assert receiver.returncode == 0, err
    assert "received 4096 CSI values, all fields equal" in out
