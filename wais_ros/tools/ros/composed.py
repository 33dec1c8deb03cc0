"""The nodes in one process on one executor, as a ROS 2 component container runs them.

For small computers: one Python interpreter, one DDS participant set, one copy of numpy and
gtsam in memory. ``python -m wais_ros.tools.ros.entry composed [NODE ...] --ros-args ...``.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from wais_ros.core.errors import WaisError
from wais_ros.core.ros.run import FAILED, NodeThreadError, close_node
from wais_ros.tools.launcher import WIFI_NODES


def _node_classes() -> dict[str, type]:
    from csi_node.node import CsiNode
    from processing_node.node import ProcessingNode
    from uwb_node.node import UwbNode
    from wifi_graph_node.node import WifiGraphNode

    return {
        "csi_node": CsiNode,
        "processing_node": ProcessingNode,
        "wifi_graph_node": WifiGraphNode,
        "uwb_node": UwbNode,
    }


def main() -> int:
    argv = sys.argv
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    classes = _node_classes()
    names = argv[1:split] or list(WIFI_NODES)
    rclpy.init(args=argv)
    executor = SingleThreadedExecutor()
    nodes = []
    try:
        nodes = [classes[name]() for name in names]
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except WaisError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except NodeThreadError as exc:  # a node's own thread died: the process must not half-live
        print(f"error: {exc}", file=sys.stderr)
        return FAILED
    finally:
        for node in nodes:
            close_node(node)
        rclpy.utilities.try_shutdown()
    return 0
