"""processing_node: turns ``/csi`` into ``/bearing``."""

from rclpy.node import Node

from processing_node.config import ProcessingConfig
from wais_ros.ros.parameters import declare_config
from wais_ros.ros.run import run_node


class ProcessingNode(Node):
    """Wires ``/csi`` to the bearing estimator and ``/bearing``."""

    def __init__(self) -> None:
        super().__init__("processing_node")
        self.config = declare_config(self, ProcessingConfig)
        self.get_logger().info(f"processing_node: algo={self.config.algo}")


def main() -> int:
    return run_node(ProcessingNode)
