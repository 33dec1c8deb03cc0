"""What the tests of a node run as a process share: a subscriber node, the node's start and
SIGINT stop, and a listener that collects its topics and its diagnostics counters."""

import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from wais_ros.core.ros.qos import STREAM

BIN = Path(sys.executable).parent


@contextmanager
def subscriber_node(name: str) -> Iterator[Node]:
    """rclpy up with one node of the test's own, shut down after."""
    rclpy.init()
    node = rclpy.create_node(name)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown()


def start_node(executable: str, ros_args: list[str], **params: Any) -> subprocess.Popen:
    """The node's console script with ``ros_args`` and each ``params`` item as ``-p``."""
    args = [str(BIN / executable), "--ros-args", *ros_args]
    for name, value in params.items():
        args += ["-p", f"{name}:={value}"]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop_node(proc: subprocess.Popen) -> str:
    """SIGINT, and the node's output; it must have stopped cleanly."""
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "Traceback" not in out
    return out


class Listener:
    """Collects /diagnostics of one node run, and the topics :meth:`subscribe` adds."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.diagnostics: list[Any] = []
        self.subs = [
            node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        ]

    def subscribe(self, msg_type: Any, topic: str, callback: Callable[[Any], None]) -> Any:
        sub = self.node.create_subscription(msg_type, topic, callback, STREAM)
        self.subs.append(sub)
        return sub

    def spin_until(self, done: Callable[[], Any], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def counted(self, status: str) -> dict[str, str]:
        """The counters of the latest diagnostics status whose name starts with ``status``."""
        statuses = [s for d in self.diagnostics for s in d.status if s.name.startswith(status)]
        return {v.key: v.value for v in statuses[-1].values} if statuses else {}

    def close(self) -> None:
        for sub in self.subs:
            self.node.destroy_subscription(sub)
