"""The main loop every node shares: init with ``--ros-args``, spin, shut down cleanly on SIGINT.

A node's own worker (csi_node's and uwb_node's source) runs in a :class:`NodeThread`: if it
dies, the node ends with status 1 instead of staying up half-dead, so ``wais launch`` and a
user's supervisor see it. What it publishes goes through :func:`publish_or_drop`: a message the
middleware cannot take (a burst, a slow subscriber) is a counted drop, not the worker's death.
"""

import sys
import threading
from collections.abc import Callable

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.utilities import try_shutdown

from wais_ros.core.config import check_params_file
from wais_ros.core.errors import WaisError
from wais_ros.core.ros.parameters import params_files

#: exit status of a node whose own thread died
FAILED = 1


class NodeThreadError(Exception):
    """A node's own thread died; raised in the executor so that ``run_node`` ends the node."""


class NodeThread:
    """A node's worker thread: ``work(stop)`` runs until it returns or ``stop`` is set.

    An exception in it is logged and raised again in the node's executor (through a guard
    condition), so the node does not keep spinning without its worker.
    """

    def __init__(self, node: Node, name: str, work: Callable[[threading.Event], None]) -> None:
        self.node, self.name, self.work = node, name, work
        self.stop_event = threading.Event()
        self._error = ""
        self._guard = node.create_guard_condition(self._raise)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        try:
            self.work(self.stop_event)
        except Exception as exc:  # any death of the worker ends the node
            if self.stop_event.is_set():  # stopping: the context may be gone already
                return
            self._error = f"{self.name} thread died: {type(exc).__name__}: {exc}"
            self.node.get_logger().fatal(f"{self._error}; the node ends (status {FAILED})")
            self._guard.trigger()

    def _raise(self) -> None:
        raise NodeThreadError(self._error)

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the worker to stop and wait for it a while (it is a daemon thread)."""
        self.stop_event.set()
        self._thread.join(timeout=timeout_s)


def publish_or_drop(publisher: Publisher, msg: object, drop: Callable[[str], None]) -> bool:
    """Publish ``msg``; when rcl refuses ("cannot publish data": a burst, a slow reader), count
    ``drop("publish_failed")`` and go on. False when dropped."""
    try:
        publisher.publish(msg)
    except RCLError:
        drop("publish_failed")
        return False
    return True


def close_node(node: Node) -> None:
    """Let a node finish its work (``close()``: save state, flush) and destroy it."""
    close = getattr(node, "close", None)
    if close is not None:
        close()
    node.destroy_node()


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Run one node until SIGINT or shutdown; exit status 0 on a clean stop, 2 on bad config,
    1 when its own thread died.

    Its params files are checked before rcl reads them: rcl's own errors (a YAML alias) are a
    traceback, and ours say what to change.
    """
    argv = sys.argv if args is None else args
    try:
        for file in params_files(argv):
            check_params_file(file)
        rclpy.init(args=argv)
    except WaisError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RCLError as exc:  # what rcl refuses in the arguments, in its words
        words = " ".join(str(exc).split(", at ")[0].split())  # without rcl's source lines
        print(f"error: cannot start: {words}", file=sys.stderr)
        return 2
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except WaisError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except NodeThreadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return FAILED
    finally:
        if node is not None:
            close_node(node)
        try_shutdown()
    return 0
