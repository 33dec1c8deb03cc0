"""csi_node: publishes time-stamped ``rf_msgs/Wifi`` frames on ``/csi``."""

from rclpy.node import Node

from csi_node.config import CsiConfig
from wais_ros.ros.parameters import declare_config
from wais_ros.ros.run import run_node


class CsiNode(Node):
    """Wires the configured CSI source to the ``/csi`` publisher."""

    def __init__(self) -> None:
        super().__init__("csi_node")
        self.config = declare_config(self, CsiConfig)
        self.get_logger().info(f"csi_node: source={self.config.source}")


def main() -> int:
    return run_node(CsiNode)
