"""The main loop every node shares: init with ``--ros-args``, spin, shut down cleanly on SIGINT."""

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from wais_ros.core.errors import WaisError


def close_node(node: Node) -> None:
    """Let a node finish its work (``close()``: save state, flush) and destroy it."""
    close = getattr(node, "close", None)
    if close is not None:
        close()
    node.destroy_node()


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Run one node until SIGINT or shutdown; exit status 0 on a clean stop, 2 on bad config."""
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except WaisError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            close_node(node)
        rclpy.try_shutdown()
    return 0
