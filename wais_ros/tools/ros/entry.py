"""Console entry points of the nodes, safe against an early Ctrl-C.

Importing a node (rclpy, numpy, scipy, gtsam) takes seconds on a small computer. A SIGINT in
that time would end it with a KeyboardInterrupt traceback and a failure status; here it ends it
quietly with status 0, as a SIGINT after start-up does. rclpy installs its own handler at init.
"""

import importlib
import os
import signal
import sys
from collections.abc import Callable

#: Entry name -> the module whose ``main()`` runs it.
MODULES = {
    "csi_node": "csi_node.node",
    "processing_node": "processing_node.node",
    "wifi_graph_node": "wifi_graph_node.node",
    "uwb_node": "uwb_node.node",
    "composed": "wais_ros.tools.ros.composed",
}


def _rclpy_started() -> bool:
    """Whether rclpy.init ran (its context has a handle, also once SIGINT shut it down)."""
    context = getattr(sys.modules.get("rclpy"), "get_default_context", None)
    return context is not None and context().handle is not None


def _quit(signum: int, frame: object) -> None:
    if _rclpy_started():
        # rclpy's handler (which shut the context down) chains to this one: stop as rclpy
        # does, so that the node's close() runs (wifi_graph_node saves its AP map).
        raise KeyboardInterrupt
    # Not SystemExit: raised inside a C extension's import it becomes an ImportError.
    # Nothing is open yet that needs closing.
    os._exit(0)


def _main(name: str) -> int:
    signal.signal(signal.SIGINT, _quit)
    main: Callable[[], int] = importlib.import_module(MODULES[name]).main
    return main()


def csi_node() -> int:
    return _main("csi_node")


def processing_node() -> int:
    return _main("processing_node")


def wifi_graph_node() -> int:
    return _main("wifi_graph_node")


def uwb_node() -> int:
    return _main("uwb_node")


if __name__ == "__main__":
    # ``python -m wais_ros.tools.ros.entry NAME ARGS...``: run NAME with ARGS as its command line.
    name = sys.argv.pop(1)
    sys.exit(_main(name))
