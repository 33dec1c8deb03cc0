"""wifi_graph_node: fuses ``/odom`` and ``/bearing`` into ``/wais/odometry`` and the AP map."""

from rclpy.node import Node

from wais_ros.ros.parameters import declare_config
from wais_ros.ros.run import run_node
from wifi_graph_node.config import GraphConfig


class WifiGraphNode(Node):
    """Wires odometry and bearings to the Wi-Fi graph and its outputs."""

    def __init__(self) -> None:
        super().__init__("wifi_graph_node")
        self.config = declare_config(self, GraphConfig)
        self.get_logger().info(f"wifi_graph_node: map_frame={self.config.map_frame}")


def main() -> int:
    return run_node(WifiGraphNode)
